"""Every example scenario validates, trains (tiny budget) and compares, through the CLI."""

import json
import math
from pathlib import Path

import pytest
from typer.testing import CliRunner

from rlspaace.cli.commands import app

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "scenarios" / "examples").glob("*.yaml"))


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_validates_trains_and_compares(path, tmp_path):
    runner = CliRunner()
    r = runner.invoke(app, ["validate", str(path)])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["train", str(path), "--results-dir", str(tmp_path), "--max-episodes", "8"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["compare", "spaace", "baseline", "-s", str(path), "--results-dir", str(tmp_path), "--json"])
    assert r.exit_code == 0, r.output
    rows = json.loads(r.stdout[r.stdout.index("[") :])
    controllers = {x["controller"] for x in rows}
    assert controllers == {"baseline", "spaace", "rl-spaace"}
    for x in rows:
        assert math.isfinite(x["peak_excursion_pct"]) and x["s_e"] > 0, x
