"""CLI: exit codes (0 ok, 2 user error without traceback, 1 bug), did-you-mean, output formats."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from rlspaace import store, workflows
from rlspaace.cli import commands as cli
from rlspaace.report.tables import format_json, format_table
from rlspaace.store import provenance

ROOT = Path(__file__).resolve().parents[1]
CASE1 = ROOT / "scenarios" / "case1.yaml"
runner = CliRunner()

ROWS = [
    {
        "controller": "baseline",
        "inverter": "IBR1",
        "event": "increase",
        "peak_excursion_pct": 65.7,
        "s_e": 9.01,
        "settling_time_s": 0.0123,
        "rise_time_s": 4e-4,
        "limit_violation_count": 1,
    },
    {
        "controller": "rl-spaace",
        "inverter": "IBR1",
        "event": "increase",
        "peak_excursion_pct": 12.0,
        "s_e": 8.19,
        "settling_time_s": float("nan"),
        "rise_time_s": 5e-4,
        "limit_violation_count": 0,
    },
    {
        "controller": "spaace",
        "inverter": "IBR1",
        "event": "decrease",
        "peak_excursion_pct": 248.0,
        "s_e": 7.23,
        "settling_time_s": 0.02,
        "rise_time_s": float("nan"),
        "limit_violation_count": 3,
    },
]


def _invoke(*args):
    return runner.invoke(cli.app, [str(a) for a in args])


class _StandIn:
    """Attributes set here replace rlspaace.workflows' functions for one test (monkeypatch)."""

    def __init__(self, monkeypatch):
        object.__setattr__(self, "_mp", monkeypatch)

    def __setattr__(self, name, value):
        self._mp.setattr(workflows, name, value)


@pytest.fixture
def fake_workflows(monkeypatch, tmp_path):
    """Stand-ins for rlspaace.workflows' functions so the CLI is tested without the EMT engine
    (the CLI imports the module statically and calls its functions by attribute)."""
    mod = _StandIn(monkeypatch)
    calls = []

    def train(scenario, *, results_dir, max_episodes, progress, **options):
        calls.append(("train", scenario.name, max_episodes))
        progress({"episode": 1, "epsilon": 0.3, "return": -12.5, "n_changed": 40})
        out = Path(results_dir) / scenario.name / "training.h5"
        # a real (empty) training file: last_scenario may only name a complete one; the pointer
        # is the library's to write, as rlspaace.workflows.training does
        out = store.save_results(out, provenance=provenance.from_scenario(scenario, command="train"), kind="training")
        store.write_last_scenario(
            results_dir,
            scenario_path=scenario.source_path,
            scenario_name=scenario.name,
            scenario_sha256=scenario.source_sha256,
            results_file=out,
        )
        return out

    def evaluate(scenario, *, results_dir, controllers, progress, **stale):
        calls.append(("evaluate", scenario.name, tuple(controllers)))
        return [dict(r, controller=c) for c in controllers for r in ROWS[:1]]

    mod.train, mod.evaluate = train, evaluate
    mod.start_warnings = lambda scenario, **kw: []  # the start-feasibility check the commands print
    mod.parallel_notes = lambda scenario, workers, processes=True: []  # train's note on rounds per worker
    return mod, calls


def test_validate_ok():
    r = _invoke("validate", CASE1)
    assert r.exit_code == 0, r.output
    assert "ok:" in r.stdout and "IBR1" in r.stdout


def test_validate_dump_is_json():
    r = _invoke("validate", CASE1, "--dump")
    assert r.exit_code == 0
    assert json.loads(r.stdout)["name"] == "case1"


def test_validate_bad_file_exit_2_no_traceback(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(CASE1.read_text().replace("  load_scale: 1.0", "  load_scal: 1.0"))
    r = _invoke("validate", bad)
    assert r.exit_code == 2
    assert r.stderr.startswith("error: ")
    assert "did you mean 'load_scale'" in r.stderr and str(bad) in r.stderr
    assert "Traceback" not in r.output


def test_validate_missing_file_exit_2():
    r = _invoke("validate", "no/such.yaml")
    assert r.exit_code == 2 and "no such scenario file" in r.stderr


def test_schema_is_valid_json():
    r = _invoke("schema")
    assert r.exit_code == 0
    schema = json.loads(r.stdout)
    assert "simulation" in schema["properties"] and "$defs" in schema


def test_misspelt_controller_suggests(tmp_path):
    r = _invoke("compare", "spacae", "--results-dir", tmp_path)
    assert r.exit_code == 2 and "did you mean 'spaace'" in r.stderr
    r = _invoke("simulate", CASE1, "--controller", "rl-spac", "--results-dir", tmp_path)
    assert r.exit_code == 2 and "did you mean 'rl-spaace'" in r.stderr


def test_parse_controller_aliases():
    assert cli.parse_controller("RL_SPAACE") == "rl-spaace"
    assert cli.parse_controller("none") == "baseline"


def test_evaluate_without_training_is_a_user_error(tmp_path):
    r = _invoke("evaluate", "--results-dir", tmp_path)
    assert r.exit_code == 2 and "rlspaace train" in r.stderr


def test_the_cli_imports_its_workflows_statically():
    """No importlib lookup: every command's callee is a name an editor can follow."""
    text = (ROOT / "rlspaace" / "cli" / "commands.py").read_text()
    assert "importlib" not in text and "import_module" not in text and "getattr(workflows" not in text
    assert text.count("    from rlspaace import workflows\n") >= 8  # the commands' callee, by name


def test_workflow_train_then_evaluate_and_compare_without_arguments(fake_workflows, tmp_path):
    _, calls = fake_workflows
    r = _invoke("train", CASE1, "--results-dir", tmp_path, "--max-episodes", 3, "-v")
    assert r.exit_code == 0, r.output
    assert "episode 1" in r.stderr and "epsilon 0.3" in r.stderr  # progress lines (-v; else a bar)
    assert (tmp_path / "last_scenario").exists()
    r = _invoke("evaluate", "--results-dir", tmp_path, "--json")
    assert r.exit_code == 0, r.output
    rows = json.loads(r.stdout)
    assert rows[0]["controller"] == "rl-spaace" and rows[0]["inverter"] == "IBR1"
    r = _invoke("compare", "spaace", "baseline", "--results-dir", tmp_path)
    assert r.exit_code == 0, r.output
    assert "peak %" in r.stdout and "spaace" in r.stdout
    assert calls == [
        ("train", "case1", 3),
        ("evaluate", "case1", ("rl-spaace",)),
        ("evaluate", "case1", ("rl-spaace", "spaace", "baseline")),
    ]


def test_compare_spaace_on_a_case_without_spaace(fake_workflows, tmp_path):
    r = _invoke("compare", "spaace", "--scenario", ROOT / "scenarios" / "case2.yaml", "--results-dir", tmp_path)
    assert r.exit_code == 2 and "no SPAACE settings" in r.stderr


def test_a_bug_exits_1_with_traceback(fake_workflows, tmp_path):
    mod, _ = fake_workflows

    def evaluate(*a, **k):
        raise RuntimeError("engine bug")

    mod.evaluate = evaluate
    r = _invoke("evaluate", CASE1, "--results-dir", tmp_path)
    assert r.exit_code == 1
    assert isinstance(r.exception, RuntimeError)


def test_exit_codes_in_a_real_process(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    proc = subprocess.run(
        [sys.executable, "-m", "rlspaace.cli.commands", "validate", str(bad)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith("error: ") and str(bad) in proc.stderr
    assert "line 1" in proc.stderr or "line 2" in proc.stderr
    assert "Traceback" not in proc.stderr
    ok = subprocess.run(
        [sys.executable, "-m", "rlspaace.cli.commands", "validate", str(CASE1)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    assert ok.returncode == 0


def test_format_json_rows():
    rows = json.loads(format_json(ROWS))
    assert [r["controller"] for r in rows] == [
        "spaace",
        "baseline",
        "rl-spaace",
    ]  # no t_event_s: by inverter, event, then baseline, spaace, rl-spaace
    for r in rows:
        assert {"controller", "inverter", "event", "peak_excursion_pct", "s_e", "settling_time_s"} <= set(r)
    assert rows[2]["settling_time_s"] is None  # NaN -> null (valid JSON)
    with pytest.raises(ValueError, match="lacks"):
        format_json([{"controller": "baseline"}])


def test_format_table_rows():
    text = format_table(ROWS)
    lines = text.splitlines()
    assert lines[0].split()[:3] == ["inverter", "event", "controller"]
    assert "S_e / baseline" in lines[0]
    body = "\n".join(lines[2:])
    assert "65.7" in body and "248.0" in body and "n/a" in body
    rl = next(l for l in lines if "rl-spaace" in l)
    assert f"{8.19 / 9.01:.2f}" in rl  # S_e ratio against the baseline of the same event
    assert "12.30" in next(l for l in lines[2:] if "baseline" in l)  # settling in ms
    assert format_table([]) == "(no results)"


def test_a_failed_cluster_is_exit_3_with_the_message_and_no_traceback(fake_workflows, tmp_path):
    from rlspaace.errors import ClusterError

    mod, _ = fake_workflows

    def train(scenario, **kw):
        raise ClusterError(
            "the Dask cluster failed during the round of episodes 12-15 (worker lost); checkpoint "
            "x.h5 written after episode 12; run `rlspaace train case1.yaml --resume` to continue"
        )

    mod.train = train
    r = _invoke("train", CASE1, "--results-dir", tmp_path, "--workers", 2)
    assert r.exit_code == cli.EXIT_CLUSTER == 3
    assert "episodes 12-15" in r.stderr and "--resume" in r.stderr and "Traceback" not in r.output


def test_help_texts_keep_their_square_brackets():
    # rich reads "[deep]" as markup and drops it unless escaped
    out = runner.invoke(cli.app, ["train", "--help"], env={"COLUMNS": "200", "TERM": "dumb"})
    assert out.exit_code == 0, out.output
    assert "(the [deep] extra)" in out.output
