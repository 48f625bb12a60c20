"""A corpus of bad inputs and faults driven through the CLI (issue 13, Done when).

Every case asserts: exit 0 or 2 (never 1, never a traceback), the words of its message,
and that the results trained before the case are intact (the training file verifies and
holds the same tables, bit for bit). Every CLI call of every case also asserts that it
wrote no file outside its output locations (issue 21): the test's folder, the trained
results' folder, the working directory (an empty folder per test) and the temporary
directory (one per test) are snapshot before and after the call (see `invoke`).
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from rlspaace import store
from rlspaace.cli import commands as cli

ROOT = Path(__file__).resolve().parents[1]
CASE1_TEXT = (ROOT / "scenarios" / "case1.yaml").read_text()
runner = CliRunner()


#: the folders every CLI call of a case is watched in (module: the trained results' base;
#: test: the test's tmp_path, which holds its working and temporary directories)
WATCHED: dict[str, list[Path]] = {"module": [], "test": []}
#: options whose value is an output location of the call (a folder or a file)
OUTPUT_OPTIONS = ("--results-dir", "--output", "-o", "--out")


def _snapshot(roots) -> dict[Path, tuple]:
    """Every file and folder below `roots`: (is a folder, size, mtime_ns, inode)."""
    seen = {}
    for root in roots:
        if not root.exists():
            continue
        for p in [root, *root.rglob("*")]:
            with contextlib.suppress(FileNotFoundError):
                st = p.lstat()
                seen[p] = (p.is_dir() and not p.is_symlink(), st.st_size, st.st_mtime_ns, st.st_ino)
    return seen


def _outputs(args: list[str]) -> list[Path]:
    """Where the call `args` may write: its output options, else the defaults they stand for."""
    out = [Path(args[i + 1]).absolute() for i, a in enumerate(args[:-1]) if a in OUTPUT_OPTIONS]
    if "--results-dir" not in args:
        out.append(Path.cwd() / "results")  # the default results folder
    positional = [Path(a).absolute() for a in args[1:] if not a.startswith("-") and Path(a).suffix == ".h5"]
    if args and args[0] in ("plot", "export") and "--out" not in args:
        for f in positional:  # figures/ and export/ beside the result file (or in its folder)
            out += [f.parent / "figures", f.parent / "export", f / "figures"]
    if args and args[0] == "migrate" and ("--in-place" in args or "-i" in args):
        out.append(Path(args[1]).absolute())
    return out


def _stray(before: dict, after: dict, allowed: list[Path]) -> list[str]:
    def inside(p: Path, is_dir: bool) -> bool:  # an output, or a folder made on the way to one
        return any(p == a or a in p.parents or (is_dir and p in a.parents) for a in allowed)

    found = []
    for p, (is_dir, *stat) in after.items():
        old = before.get(p)
        if inside(p, is_dir):
            continue
        if old is None:
            found.append(f"created {p}")
        elif not is_dir and (old[0] or list(old[1:]) != stat):
            found.append(f"changed {p}")
    return found


def invoke(*args, env=None):
    """The CLI call, which must write nothing outside its output locations (`_outputs`)."""
    args = [str(a) for a in args]
    roots = [*WATCHED["module"], *WATCHED["test"]]
    before = _snapshot(roots)
    r = runner.invoke(cli.app, args, env=env)
    stray = _stray(before, _snapshot(roots), _outputs(args))
    assert not stray, f"`rlspaace {' '.join(args)}` wrote outside its output locations:\n" + "\n".join(stray)
    return r


@pytest.fixture(autouse=True)
def _watched_folders(tmp_path, monkeypatch):
    """Each test runs in an empty working directory and temporary directory of its own,
    both below its tmp_path, which every CLI call watches."""
    cwd, tmp = tmp_path / "cwd", tmp_path / "tmp"
    cwd.mkdir()
    tmp.mkdir()
    monkeypatch.chdir(cwd)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    monkeypatch.setenv("TMPDIR", str(tmp))
    WATCHED["test"] = [tmp_path]
    yield
    WATCHED["test"] = []


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A results folder with case1 trained for one episode, and a snapshot of its tables."""
    base = tmp_path_factory.mktemp("corpus")
    WATCHED["module"] = [base]
    scen = base / "case1.yaml"
    scen.write_text(CASE1_TEXT)
    results = base / "results"
    r = invoke("train", scen, "--results-dir", results, "--max-episodes", 1)
    assert r.exit_code == 0, r.output
    path = store.training_file(results, "case1")
    return {
        "base": base,
        "scenario": scen,
        "results": results,
        "file": path,
        "tables": store.read_tables(path, extra_capacity=0).to_dict(),
    }


def variant(dest: Path, *pairs) -> Path:
    """case1.yaml with each (old, new) text replacement applied once (each must match)."""
    text = CASE1_TEXT
    for old, new in pairs:
        assert old in text, old
        text = text.replace(old, new, 1)
    dest.write_text(text)
    return dest


def check(r, code: int, *words: str):
    assert r.exit_code == code, f"exit {r.exit_code}, expected {code}:\n{r.output}"
    assert "Traceback" not in r.output
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        raise AssertionError(f"exception escaped: {r.exception!r}")
    for w in words:
        assert w in r.output, f"{w!r} not in:\n{r.output}"


def intact(t):
    assert store.verify(t["file"], "training") > 0
    now = store.read_tables(t["file"], extra_capacity=0).to_dict()
    assert now.keys() == t["tables"].keys()
    for k in now:
        assert np.array_equal(now[k], t["tables"][k]), k


# -- scenario files that must not validate (each command refuses before any work) -------------
BAD_SCENARIOS = {
    "name-dotdot": ([("name: case1", "name: '..'")], "name"),
    "name-last_scenario": ([("name: case1", "name: last_scenario")], "reserved"),
    "name-figures": ([("name: case1", "name: figures")], "reserved"),
    "name-300-chars": ([("name: case1", "name: " + "n" * 300)], "name"),
    "name-slash": ([("name: case1", "name: a/b")], "name"),
    "name-hidden": ([("name: case1", "name: .hidden")], "name"),
    "seed-bool": ([("seed: 1", "seed: true")], "seed"),
    "seed-2**64": ([("seed: 1", f"seed: {2**64}")], "seed"),
    "seed-negative": ([("seed: 1", "seed: -1")], "seed"),
    "seed-float": ([("seed: 1", "seed: 1.5")], "seed"),
    "seed-string": ([("seed: 1", "seed: '1'")], "seed"),
    "t_end-1e6": ([("t_end_s: 0.3", "t_end_s: 1.0e6")], "t_end_s"),
    "post_event-1e4": ([("post_event_s: 0.06", "post_event_s: 1.0e4")], "post_event_s"),
    "post_event-below-two-decisions": ([("post_event_s: 0.06", "post_event_s: 1.0e-4")], "post_event_s"),
    "metric_window-1e-9": (
        [("  comm_interval_s: 1.0e-4", "  comm_interval_s: 1.0e-4\n  metric_window_s: 1.0e-9")],
        "metric window",
    ),
    "record_interval-10s": (
        [("  comm_interval_s: 1.0e-4", "  comm_interval_s: 1.0e-4\n  record_interval_s: 10.0")],
        "record_interval_s",
    ),
    "record-not-on-decision-grid": (
        [("  comm_interval_s: 1.0e-4", "  comm_interval_s: 1.0e-4\n  record_interval_s: 3.0e-5")],
        "integer multiple",
    ),
    "comm_interval-1s": (
        [("  comm_interval_s: 1.0e-4        # RL-SPAACE and SPAACE, 100 us", "  comm_interval_s: 1.0")],
        "comm_interval_s",
    ),
    "comm-not-multiple-of-dt": ([("  comm_interval_s: 1.0e-4", "  comm_interval_s: 1.5e-5")], "integer multiple"),
    "event-after-end": ([("t_s: 0.25, inverter", "t_s: 0.4, inverter")], "t_end_s"),
    "unknown-event-kind": (
        [("{kind: setpoint_step, label: decrease", "{kind: setpoint_jump, label: decrease")],
        "setpoint_jump",
    ),
    "unknown-inverter-in-event": ([("t_s: 0.25, inverter: IBR1", "t_s: 0.25, inverter: IBR9")], "IBR9"),
    "unknown-bus": ([("  - name: IBR1                   # bus 1, 6 MVA", "  - name: IBR1\n    bus: 99")], "99"),
    "unknown-network": ([("network: cigre_mv_na", "network: cigre_hv_xx")], "cigre_hv_xx"),
    "unknown-switch": ([("S4: closed}", "S4: closed, S9: open}")], "S9"),
    "fault-resistance-1e-12": (
        [("events:\n", "events:\n  - {kind: fault, t_s: 0.28, bus: 5, resistance_ohm: 1.0e-12}\n")],
        "smallest fault resistance the EMT solver supports, 1e-06 ohm",
    ),
    "fault-distribution-resistance-1e-9": (
        [
            (
                "    - {kind: setpoint_decrease, from_pu: 1.0, to_min_pu: 0.1, to_max_pu: 1.0}",
                "    - {kind: setpoint_decrease, from_pu: 1.0, to_min_pu: 0.1, to_max_pu: 1.0}\n"
                "    - {kind: fault, bus: 5, resistance_min_ohm: 1.0e-9}",
            )
        ],
        "resistance_min_ohm",
    ),
    "negative-dt": ([("dt_s: 1.0e-5", "dt_s: -1.0e-5")], "dt_s"),
    "unknown-key": ([("  load_scale: 1.0", "  load_scal: 1.0")], "load_scale"),
    "yaml-syntax": ([("events:\n", "events: [\n")], ""),
    # issue 21: bounds the engine has, as validation rules with their field paths
    "actions-17": (
        [
            (
                "actions_m: [0.0, 0.2375, 0.475, 0.7125, 0.95]",
                "actions_m: [" + ", ".join(f"{0.05 * i:.2f}" for i in range(17)) + "]",
            )
        ],
        "controllers.rl_spaace.paradigms.increase.actions_m",
    ),
    "events-300": (
        [
            (
                "events:\n",
                "events:\n"
                + "".join(
                    f"  - {{kind: load_energisation, label: l{i}, t_s: 0.21, bus: 5, p_mw: 0.1}}\n" for i in range(300)
                ),
            )
        ],
        "at most 256",
    ),
    "duplicate-label": ([("label: decrease", "label: increase")], "events[1].label"),
    "setpoint-100pu": ([("variable: i_d, value_pu: 1.0", "variable: i_d, value_pu: 100.0")], "current_limit_pu"),
    "setpoint--1e6pu": ([("variable: i_d, value_pu: 0.2", "variable: i_d, value_pu: -1.0e6")], "events[1].value_pu"),
    "setpoint-with-iq-beyond-limit": ([("      i_q_pu: 0.0", "      i_q_pu: 1.0")], "|i| = 1.41421 pu"),
    "initial-beyond-limit": ([("      i_d_pu: 0.0", "      i_d_pu: 2.0")], "initial current set point"),
    "current_ti-1e-12": (
        [("current_ti_s: 1.0e-3", "current_ti_s: 1.0e-12")],
        "inverters[0].grid_following.current_ti_s",
    ),
    "distribution-beyond-limit": (
        [("to_min_pu: 0.1, to_max_pu: 1.1", "to_min_pu: 0.1, to_max_pu: 5.0")],
        "training.distributions[0].to_max_pu",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_SCENARIOS))
def test_bad_scenario_refused_by_train(trained, tmp_path, case):
    pairs, word = BAD_SCENARIOS[case]
    f = variant(tmp_path / "bad.yaml", *pairs)
    r = invoke("train", f, "--results-dir", trained["results"], "--max-episodes", 1)
    check(r, 2, "error:", word)
    assert str(f) in r.output or "bad.yaml" in r.output
    intact(trained)


@pytest.mark.parametrize(
    "content",
    [b"", b"\x00\xff\xfe garbage \x89HDF", b"- just\n- a list\n", b"name: [unclosed\n"],
    ids=["empty", "binary", "top-level-list", "unclosed-flow"],
)
def test_unreadable_scenario_file(trained, tmp_path, content):
    f = tmp_path / "odd.yaml"
    f.write_bytes(content)
    check(invoke("evaluate", f, "--results-dir", trained["results"]), 2, "error:")
    intact(trained)


# -- inputs that would exhaust the machine: bounded before parsing (issue 21) -------------------
def _alias_bomb(levels: int = 9) -> str:
    lines = ['a0: &a0 ["x", "x", "x", "x", "x", "x", "x", "x", "x"]']
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


def _fifo(tmp_path):
    f = tmp_path / "fifo.yaml"
    os.mkfifo(f)
    return f


BOUNDED = {
    "alias-bomb": (lambda d: (d / "bomb.yaml", _alias_bomb()), "YAML nodes"),
    "alias-bomb-in-a-scenario": (
        lambda d: (
            d / "bomb2.yaml",
            CASE1_TEXT.replace("description: IBR1", "x-bomb: &top ~\ndescription: IBR1")
            + _alias_bomb().replace("a0:", "extra_a0:"),
        ),
        "50000",
    ),
    "50MB-comment": (lambda d: (d / "big.yaml", CASE1_TEXT + "#" + "x" * (50 << 20) + "\n"), "bytes"),
    "dev-zero": (lambda d: (Path("/dev/zero"), None), "not a regular file"),
    "fifo": (lambda d: (_fifo(d), None), "not a regular file"),
}


@pytest.mark.parametrize("command", ["validate", "migrate", "train"])
@pytest.mark.parametrize("case", sorted(BOUNDED))
def test_scenario_reading_is_bounded(trained, tmp_path, case, command):
    make, word = BOUNDED[case]
    f, text = make(tmp_path)
    if text is not None:
        f.write_text(text)
    args = [command, f] + (["--results-dir", trained["results"], "--max-episodes", 1] if command == "train" else [])
    t0 = time.monotonic()
    check(invoke(*args), 2, "error:", word)
    assert time.monotonic() - t0 < 5.0
    intact(trained)


def test_missing_scenario_file(trained, tmp_path):
    check(invoke("simulate", tmp_path / "nope.yaml", "--results-dir", trained["results"]), 2, "nope.yaml")
    intact(trained)


def test_scenario_path_is_a_directory(trained, tmp_path):
    check(invoke("validate", tmp_path), 2, "error:")
    intact(trained)


# -- training files that do not fit, or were trained on another text -----------------------------
MISFITS = {
    "bins": ([("  rl_spaace:\n", "  rl_spaace:\n    n_e_bins: 7\n")], "e bins 25 in the file, 7 in the scenario"),
    "de-bins": ([("  rl_spaace:\n", "  rl_spaace:\n    n_de_bins: 50\n")], "de/dt bins 100 in the file, 50"),
    "onset": ([("  rl_spaace:\n", "  rl_spaace:\n    onset_state: true\n")], "onset state False in the file, True"),
    "actions": ([("actions_m: [0.0, 0.2375, 0.475, 0.7125, 0.95]", "actions_m: [0.0, 0.5, 0.95]")], "actions"),
    "e-range": ([("e_range: [-0.7, 1.05]", "e_range: [-0.5, 1.05]")], "e range"),
    "other-inverter": (
        [
            ("- name: IBR1                   # bus 1, 6 MVA", "- name: IBR2"),
            ("S2: open", "S2: closed"),
            ("inverter: IBR1, variable: i_d, value_pu: 1.0", "inverter: IBR2, variable: i_d, value_pu: 1.0"),
            ("inverter: IBR1, variable: i_d, value_pu: 0.2", "inverter: IBR2, variable: i_d, value_pu: 0.2"),
        ],
        "no agent for IBR2",
    ),
}


@pytest.mark.parametrize("case", sorted(MISFITS))
def test_training_file_that_does_not_fit_is_refused(trained, tmp_path, case):
    pairs, word = MISFITS[case]
    f = variant(tmp_path / "other.yaml", *pairs)
    r = invoke("compare", "baseline", "-s", f, "--results-dir", trained["results"])
    check(r, 2, "does not fit", str(trained["file"]), "other.yaml", word)
    intact(trained)


@pytest.mark.parametrize(
    "pairs",
    [[("seed: 1", "seed: 2")], [("description: IBR1", "description: another case under the same name, IBR1")]],
    ids=["other-seed", "other-case-same-name"],
)
def test_stale_training_file_refused_without_allow_stale(trained, tmp_path, pairs):
    f = variant(tmp_path / "stale.yaml", *pairs)
    check(invoke("evaluate", f, "--results-dir", trained["results"]), 2, "another scenario text", "--allow-stale")
    intact(trained)


def test_stale_training_file_with_allow_stale_warns(trained, tmp_path):
    f = variant(tmp_path / "stale.yaml", ("seed: 1", "seed: 3"))
    r = invoke(
        "simulate",
        f,
        "-c",
        "rl-spaace",
        "--allow-stale",
        "--results-dir",
        trained["results"],
        "-o",
        tmp_path / "sim.h5",
    )
    check(r, 0, "warning:", "another scenario text")
    assert store.verify(tmp_path / "sim.h5", "simulation") > 0
    intact(trained)


def test_last_scenario_changed_since_training(trained, tmp_path):
    results = tmp_path / "results"
    shutil.copytree(trained["results"], results)
    changed = variant(tmp_path / "case1.yaml", ("seed: 1", "seed: 5"))
    last = store.read_last_scenario(trained["results"])
    store.write_last_scenario(
        results,
        scenario_path=changed,
        scenario_name="case1",
        scenario_sha256=last.scenario_sha256,
        results_file=store.training_file(results, "case1"),
    )
    check(invoke("evaluate", "--results-dir", results), 2, "was trained on another scenario text", "--allow-stale")
    intact(trained)


# -- broken result files ---------------------------------------------------------------------------
def _broken_copy(trained, tmp_path, how: str) -> Path:
    results = tmp_path / "results"
    shutil.copytree(trained["results"], results)
    f = store.training_file(results, "case1")
    data = f.read_bytes()
    if how == "truncated":
        f.write_bytes(data[: len(data) // 2])
    elif how == "empty":
        f.write_bytes(b"")
    elif how == "garbage":
        f.write_bytes(np.random.default_rng(0).bytes(len(data)))
    elif how == "directory":
        f.unlink()
        f.mkdir()
    elif how == "bitflip-q":
        with h5py.File(f, "r") as h:
            info = h["agents/IBR1/increase/q"].id.get_chunk_info(0)
        raw = bytearray(data)
        raw[info.byte_offset + info.size // 2] ^= 0x40
        f.write_bytes(bytes(raw))
    elif how == "nan-in-q":
        with h5py.File(f, "r+") as h:
            q = h["agents/IBR1/increase/q"]
            a = q[()]
            a.flat[0] = np.nan
            q[...] = a
    return results


@pytest.mark.parametrize("how", ["truncated", "empty", "garbage", "directory", "bitflip-q", "nan-in-q"])
def test_broken_training_file_for_evaluate(trained, tmp_path, how):
    results = _broken_copy(trained, tmp_path, how)
    r = invoke("evaluate", trained["scenario"], "--results-dir", results)
    check(r, 2, "error:", "training.h5")
    intact(trained)


@pytest.mark.parametrize("how", ["truncated", "empty", "garbage", "directory"])
def test_broken_training_file_for_plot(trained, tmp_path, how):
    results = _broken_copy(trained, tmp_path, how)
    r = invoke("plot", store.training_file(results, "case1"), "--out", tmp_path / "figs")
    check(r, 2, "error:")
    intact(trained)


def test_plot_of_a_missing_file(trained, tmp_path):
    check(invoke("plot", tmp_path / "none.h5"), 2, "no such result file")
    intact(trained)


def test_plot_of_an_empty_hdf5_file(trained, tmp_path):
    f = tmp_path / "empty.h5"
    h5py.File(f, "w").close()
    check(invoke("plot", f, "--out", tmp_path / "figs"), 2, "error:", "empty.h5")
    intact(trained)


@pytest.mark.parametrize("pointer", ["directory", "garbage"])
def test_broken_last_scenario(trained, tmp_path, pointer):
    results = tmp_path / "results"
    shutil.copytree(trained["results"], results)
    p = results / store.LAST_SCENARIO_FILE
    p.unlink()
    if pointer == "directory":
        p.mkdir()
    else:
        p.write_text("{not json")
    check(invoke("evaluate", "--results-dir", results), 2, "last_scenario")
    intact(trained)


def test_evaluate_before_any_training(trained, tmp_path):
    check(invoke("evaluate", trained["scenario"], "--results-dir", tmp_path / "fresh"), 2, "no trained agent")
    intact(trained)


# -- resources and odd results folders -------------------------------------------------------------
def test_simulate_beyond_the_memory_limit(trained, tmp_path):
    # above the memory limit a run streams to disk (tests/test_streaming.py), but Case 1's
    # last metric window runs to the end of the run and is read back whole: refused first
    f = variant(tmp_path / "long.yaml", ("t_end_s: 0.3", "t_end_s: 3600.0"))
    r = invoke("simulate", f, "--results-dir", trained["results"])
    check(r, 2, "metric_window_s", "RLSPAACE_MEMORY_LIMIT_GB")
    assert not (trained["results"] / "case1" / "simulate-baseline.h5").exists()
    intact(trained)


def test_inverter_too_large_for_its_bus_names_it(trained, tmp_path):
    # 600 MVA at bus 1 (a 25 MVA substation): the steady-state fixed point diverges; the
    # message used to be a bare "did not converge" with nothing to act on
    f = variant(
        tmp_path / "big.yaml",
        ("  - name: IBR1                   # bus 1, 6 MVA\n", "  - name: IBR1\n    rating_mva: 600.0\n"),
        ("      i_d_pu: 0.0", "      i_d_pu: 1.0"),
    )
    for cmd in (("steady-state", f), ("simulate", f, "--results-dir", tmp_path)):
        check(invoke(*cmd), 2, "did not converge", "IBR1 (bus 1, 600 MVA)", "lower their rating")
    intact(trained)


def test_memory_limit_variable_that_is_not_a_number(trained, tmp_path):
    r = invoke("simulate", trained["scenario"], "--results-dir", tmp_path, env={"RLSPAACE_MEMORY_LIMIT_GB": "lots"})
    check(r, 2, "RLSPAACE_MEMORY_LIMIT_GB")
    intact(trained)


def test_train_tables_too_large_refused_before_the_first_episode(trained, tmp_path):
    f = variant(tmp_path / "huge.yaml", ("  rl_spaace:\n", "  rl_spaace:\n    n_e_bins: 1000\n    n_de_bins: 1000\n"))
    r = invoke("train", f, "--results-dir", tmp_path / "res")
    check(r, 2, "MiB", "n_e_bins")
    assert "episode 1" not in r.output
    intact(trained)


def test_results_folder_under_a_file(trained, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    r = invoke("train", trained["scenario"], "--results-dir", blocker / "results", "--max-episodes", 1)
    check(r, 2, "cannot be written")
    assert "episode 1" not in r.output
    intact(trained)


def test_simulate_output_is_a_directory(trained, tmp_path):
    r = invoke("simulate", trained["scenario"], "-o", tmp_path, "--results-dir", trained["results"])
    check(r, 2, "is a directory")
    intact(trained)


def test_unknown_controller(trained):
    check(
        invoke("simulate", trained["scenario"], "-c", "rl_spaaace", "--results-dir", trained["results"]),
        2,
        "did you mean",
    )
    intact(trained)


def test_zero_episodes_option(trained):
    check(invoke("train", trained["scenario"], "--results-dir", trained["results"], "--max-episodes", 0), 2)
    intact(trained)


def test_second_concurrent_run_of_the_same_name_is_refused(trained, tmp_path):
    folder = store.scenario_dir(trained["results"], "case1")
    ready = tmp_path / "ready"
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            (
                "import sys, time, pathlib\nfrom rlspaace import store\n"
                f"with store.results_lock({str(folder)!r}, 'rlspaace train (test holder)'):\n"
                f"    pathlib.Path({str(ready)!r}).write_text('1')\n    time.sleep(60)\n"
            ),
        ]
    )
    try:
        for _ in range(200):
            if ready.exists():
                break
            time.sleep(0.05)
        assert ready.exists()
        r = invoke("evaluate", trained["scenario"], "--results-dir", trained["results"])
        check(r, 2, "another rlspaace process", "test holder")
        r = invoke("train", trained["scenario"], "--results-dir", trained["results"], "--max-episodes", 1)
        check(r, 2, "another rlspaace process")
        assert "episode 1" not in r.output
    finally:
        holder.kill()
        holder.wait()
    intact(trained)


# -- every output through the one write layer, every read through the verifying reader (issue 21) --
def test_simulate_onto_a_training_file_is_refused(trained):
    r = invoke("simulate", trained["scenario"], "-o", trained["file"], "--results-dir", trained["results"])
    check(r, 2, "holds a training result", "will not replace it")
    intact(trained)


def test_simulate_onto_a_file_that_is_not_a_result_is_refused(trained, tmp_path):
    keep = tmp_path / "notes.txt"
    keep.write_text("my notes")
    check(
        invoke("simulate", trained["scenario"], "-o", keep, "--results-dir", trained["results"]),
        2,
        "not an rlspaace result file",
    )
    assert keep.read_text() == "my notes"
    intact(trained)


@pytest.mark.parametrize(
    "command",
    [("export", "--format", "json"), ("export", "--format", "c"), ("plot",), ("evaluate",)],
    ids=["export-json", "export-c", "plot", "evaluate"],
)
def test_a_flipped_bit_in_q_is_refused_by_every_reader(trained, tmp_path, command):
    results = _broken_copy(trained, tmp_path, "bitflip-q")
    f = store.training_file(results, "case1")
    out = tmp_path / "out"
    args = (
        ["evaluate", trained["scenario"], "--results-dir", results]
        if command[0] == "evaluate"
        else [*command, f, "--out", out]
    )
    check(invoke(*args), 2, "error:", "training.h5")
    assert not out.exists() or not any(p for p in out.rglob("*") if p.is_file())
    intact(trained)


def test_export_c_into_a_folder_with_non_ascii_characters(trained, tmp_path):
    out = tmp_path / "Übergabe-名前"
    check(invoke("export", trained["file"], "--format", "c", "--out", out), 0)
    (header,) = out.glob("*.h")
    assert "rlspaace" in header.read_text(encoding="utf-8")
    intact(trained)


def _blocker(tmp_path):
    b = tmp_path / "a-file"
    b.write_text("x")
    return b


OUTPUT_UNDER_A_FILE = {
    "simulate": lambda t, b: ("simulate", t["scenario"], "-o", b / "sim.h5", "--results-dir", t["results"]),
    "evaluate": lambda t, b: ("evaluate", t["scenario"], "--results-dir", b / "results"),
    "plot": lambda t, b: ("plot", t["file"], "--out", b / "figs"),
    "export-c": lambda t, b: ("export", t["file"], "--format", "c", "--out", b / "exp"),
    "export-json": lambda t, b: ("export", t["file"], "--format", "json", "--out", b / "exp"),
    "schema": lambda t, b: ("schema", "-o", b / "schema.json"),
}


@pytest.mark.parametrize("case", sorted(OUTPUT_UNDER_A_FILE))
def test_output_location_under_a_file(trained, tmp_path, case):
    blocker = _blocker(tmp_path)
    check(invoke(*OUTPUT_UNDER_A_FILE[case](trained, blocker)), 2, "error:", str(blocker))
    assert blocker.read_text() == "x"
    intact(trained)


def test_export_onto_a_directory_where_the_file_goes(trained, tmp_path):
    out = tmp_path / "exp"
    (out / "case1_policy.h").mkdir(parents=True)
    check(invoke("export", trained["file"], "--format", "c", "--out", out), 2, "is a directory")
    intact(trained)


def _chattr(path, flag):
    return subprocess.run(["chattr", flag, str(path)], capture_output=True).returncode == 0


@pytest.fixture
def immutable_results(trained, tmp_path):
    """A copy of the trained results whose scenario folder is immutable (chattr +i, root only)."""
    results = tmp_path / "results"
    shutil.copytree(trained["results"], results)
    folder = store.scenario_dir(results, "case1")
    if not _chattr(folder, "+i"):
        pytest.skip("chattr +i is not available here (needs root and a file system with attributes)")
    try:
        yield results
    finally:
        _chattr(folder, "-i")


@pytest.mark.parametrize("command", ["evaluate", "simulate", "plot"])
def test_immutable_results_folder(trained, immutable_results, command):
    results = immutable_results
    args = {
        "evaluate": ("evaluate", trained["scenario"], "--results-dir", results),
        "simulate": ("simulate", trained["scenario"], "--results-dir", results),
        "plot": ("plot", store.training_file(results, "case1")),
    }[command]
    check(invoke(*args), 2, "error:", "not permitted")
    assert store.verify(store.training_file(results, "case1"), "training") > 0
    intact(trained)


def test_migrate_in_place_on_an_immutable_file(trained, tmp_path):
    f = tmp_path / "old.yaml"
    f.write_text(
        CASE1_TEXT.replace("format_version: 2\n", "format_version: 1\n").replace(
            "pre_event_s: 0.001", "settle_time_s: 0.001"
        )
    )
    before = f.read_bytes()
    if not _chattr(f, "+i"):
        pytest.skip("chattr +i is not available here")
    try:
        check(invoke("migrate", f, "--in-place"), 2, "error:", str(f))
    finally:
        _chattr(f, "-i")
    assert f.read_bytes() == before
    intact(trained)


@pytest.fixture
def full_disk(tmp_path):
    """A 2 MiB tmpfs (root only), filled up but for a few kB."""
    mnt = tmp_path / "full"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def _fill(folder: Path, leave_bytes: int = 0) -> None:
    free = shutil.disk_usage(folder).free - leave_bytes
    with open(folder / "filler", "wb") as fh:
        with pytest.raises(OSError) if leave_bytes == 0 else contextlib.nullcontext():
            fh.write(b"\0" * max(free, 0) + (b"\0" * 65536 if leave_bytes == 0 else b""))


FULL_DISK = {
    "evaluate": lambda t, d: ("evaluate", t["scenario"], "--results-dir", d / "results"),
    "simulate": lambda t, d: ("simulate", t["scenario"], "--results-dir", d / "results"),
    "plot": lambda t, d: ("plot", t["file"], "--out", d / "figs"),
    "export-c": lambda t, d: ("export", t["file"], "--format", "c", "--out", d / "exp"),
    "export-comtrade": lambda t, d: ("export", t["sim"], "--format", "comtrade", "--out", d / "exp"),
    "schema": lambda t, d: ("schema", "-o", d / "schema.json"),
}


@pytest.mark.parametrize("case", sorted(FULL_DISK))
def test_full_disk(trained, tmp_path, full_disk, case):
    t = dict(trained)
    t["sim"] = tmp_path / "sim.h5"
    if case == "export-comtrade":
        check(invoke("simulate", trained["scenario"], "-o", t["sim"], "--results-dir", tmp_path / "r"), 0)
    if case == "evaluate":
        shutil.copytree(trained["results"], full_disk / "results")
    _fill(full_disk)
    check(invoke(*FULL_DISK[case](t, full_disk)), 2, "error:", "the disk is full")
    assert not [p for p in full_disk.rglob("*.tmp")]
    intact(trained)


# -- numbers at exit 0 that must not be wrong (issue 21) ---------------------------------------------
def _no_unflagged_large_pct(output: str):
    for tok in re.findall(r"(?<![\w.])-?\d+(?:\.\d+)?(?:e[+-]?\d+)?[*!]*", output):
        if abs(float(tok.rstrip("*!"))) > 1e4:
            assert tok.endswith("!"), f"{tok} printed without a flag:\n{output}"


def test_a_load_while_the_set_point_is_zero_is_relative_to_the_rating(trained, tmp_path):
    # the probe: 2 MW at bus 1 while IBR1 holds i_d = 0 printed a peak of 1.37e15 %
    f = variant(
        tmp_path / "load.yaml",
        (
            "  - {kind: setpoint_step, label: increase, t_s: 0.2, inverter: IBR1, variable: i_d, value_pu: 1.0}\n"
            "  - {kind: setpoint_step, label: decrease, t_s: 0.25, inverter: IBR1, variable: i_d, value_pu: 0.2}\n",
            "  - {kind: load_energisation, label: load, t_s: 0.2, bus: 1, p_mw: 2.0}\n",
        ),
    )
    r = invoke("simulate", f, "--results-dir", tmp_path / "r")
    check(r, 0, "relative to the inverter's rating")
    _no_unflagged_large_pct(r.output)
    rows = store.read_metrics(tmp_path / "r" / "case1" / "simulate-baseline.h5")
    (row,) = [r for r in rows if r["event"] == "load"]
    assert row["pct_reference"] == "rating" and row["peak_excursion_pct"] < 1e3
    intact(trained)


# -- workers and scheduler refused before any process starts (issue 21) -----------------------------
@pytest.mark.parametrize(
    "args,words",
    [
        (("--workers", "64"), ("--workers 64", "core")),
        (("--scheduler", "not an address"), ("--scheduler", "tcp://host:8786")),
        (("--scheduler", "tcp://localhost:99999"), ("port 1-65535",)),
    ],
    ids=["workers-64", "scheduler-garbage", "scheduler-port"],
)
def test_workers_and_scheduler_are_checked_up_front(trained, tmp_path, args, words):
    t0 = time.monotonic()
    r = invoke("train", trained["scenario"], "--results-dir", tmp_path / "r", "--max-episodes", 2, *args)
    check(r, 2, "error:", *words)
    assert time.monotonic() - t0 < 20.0 and "episode 1" not in r.output
    assert not (tmp_path / "r").exists()  # refused before any folder is made (one was left empty)
    intact(trained)


@pytest.mark.parametrize("command", [("train", "--seeds", 2), ("sweep", "--param", "seed=1,2")], ids=["seeds", "sweep"])
def test_too_many_workers_leave_no_folder_behind(trained, tmp_path, command):
    name, *extra = command
    out = ("--results-dir", tmp_path / "r") if name == "train" else ("--out", tmp_path / "r")
    r = invoke(name, trained["scenario"], *extra, *out, "--max-episodes", 2, "--workers", 64)
    check(r, 2, "error:", "--workers 64", "core")
    assert not (tmp_path / "r").exists()


def test_workers_beyond_memory_are_refused(monkeypatch):
    from rlspaace.workflows import parallel

    monkeypatch.setattr(parallel, "usable_cores", lambda: 64)
    monkeypatch.setattr(parallel, "_available_memory_bytes", lambda: 3 * parallel.WORKER_MEMORY_BYTES)
    parallel.check_workers(3)
    with pytest.raises(parallel.UserError, match="use at most 3"):
        parallel.check_workers(4)
    parallel.check_workers(4, processes=False)  # threads of one process: no memory per worker


def test_train_on_threads_is_not_refused_for_the_memory_of_worker_processes(monkeypatch, trained, tmp_path):
    """Memory for one worker process only: `train --workers 2` (threads) runs, `--processes`
    is refused before anything is written."""
    from rlspaace.workflows import parallel

    monkeypatch.setattr(parallel, "_available_memory_bytes", lambda: parallel.WORKER_MEMORY_BYTES + 1)
    args = ("train", trained["scenario"], "--max-episodes", 2, "--workers", 2)
    check(invoke(*args, "--results-dir", tmp_path / "threads"), 0)
    r = invoke(*args, "--processes", "--results-dir", tmp_path / "processes")
    check(r, 2, "error:", "--workers 2", "MiB")
    assert not (tmp_path / "processes").exists()


# -- seeds near the largest seed (issue 21: `train --seeds` overflowed an int64 column) -----------
@pytest.mark.parametrize(
    "args,words",
    [
        (("--seed", 2**63 - 2, "--seeds", 3), ("--seeds 3", "9223372036854775806", "1..2", "2**63 - 1")),
        (("--seed", 2**63, "--seeds", 1), ("--seed 9223372036854775808", "[0, 2**63 - 1]")),
    ],
    ids=["seeds-past-the-maximum", "seed-past-the-maximum"],
)
def test_train_seeds_past_the_largest_seed_are_refused_up_front(trained, tmp_path, args, words):
    t0 = time.monotonic()
    results = tmp_path / "r"
    r = invoke("train", trained["scenario"], "--results-dir", results, "--max-episodes", 1, *args)
    check(r, 2, "error:", *words)
    assert time.monotonic() - t0 < 20.0 and "trained:" not in r.output
    assert not results.exists() or not [p for p in results.rglob("*") if p.is_file()]
    intact(trained)


def test_train_seeds_up_to_the_largest_seed_run(trained, tmp_path):
    # the last allowed K: the seeds end exactly at 2**63 - 1, and the int64 seed column holds them
    results = tmp_path / "r"
    r = invoke(
        "train", trained["scenario"], "--results-dir", results, "--max-episodes", 1, "--seed", 2**63 - 2, "--seeds", 2
    )
    check(r, 0, f"seed {2**63 - 1}")
    rows = store.read_metrics(store.seed_evaluation_file(results, "case1", 2**63 - 1))
    assert {int(row["seed"]) for row in rows} == {2**63 - 1}
    intact(trained)


# -- the harness itself: a call that writes outside its outputs fails its case -------------------
def test_a_write_outside_the_outputs_fails_the_case(tmp_path, monkeypatch):
    from rlspaace.scenario import load

    real = load.scenario_json_schema_text

    def leaky():
        (Path(tempfile.gettempdir()) / "stray.json").write_text("{}")
        return real()

    monkeypatch.setattr(load, "scenario_json_schema_text", leaky)
    with pytest.raises(AssertionError, match=r"wrote outside its output locations:\n\s*created .*stray.json"):
        invoke("schema", "-o", tmp_path / "schema.json")
    monkeypatch.setattr(load, "scenario_json_schema_text", real)
    os.unlink(Path(tempfile.gettempdir()) / "stray.json")
    check(invoke("schema", "-o", tmp_path / "out" / "schema.json"), 0)  # into its -o: clean
