"""A tiny training file and a Case 1 simulation file, made once per session through the CLI."""

import pathlib

import pytest
from typer.testing import CliRunner

from rlspaace.cli.commands import app

ROOT = pathlib.Path(__file__).resolve().parents[2]
CASE1 = ROOT / "scenarios" / "case1.yaml"


@pytest.fixture(scope="session")
def results(tmp_path_factory):
    d = tmp_path_factory.mktemp("export_results")
    r = CliRunner()
    out = r.invoke(app, ["train", str(CASE1), "--max-episodes", "12", "--results-dir", str(d)])
    assert out.exit_code == 0, out.output
    out = r.invoke(
        app, ["simulate", str(CASE1), "-c", "spaace", "--results-dir", str(d), "--output", str(d / "sim.h5")]
    )
    assert out.exit_code == 0, out.output
    return {"training": d / "case1" / "training.h5", "simulation": d / "sim.h5", "dir": d}
