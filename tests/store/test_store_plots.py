"""plots reads only through the store: foreign or empty files are errors, not silent no-ops."""

import h5py
import numpy as np
import pytest
from store_helpers import prov
from typer.testing import CliRunner

from rlspaace import store
from rlspaace.cli.commands import app
from rlspaace.report import plots


def test_plot_of_a_foreign_or_empty_hdf5_file_is_the_store_error(tmp_path):
    with h5py.File(tmp_path / "foreign.h5", "w") as f:
        f.create_dataset("x", data=np.arange(3))
    with h5py.File(tmp_path / "blank.h5", "w"):
        pass
    (tmp_path / "zero.h5").write_bytes(b"")
    for name, problem in (
        ("foreign.h5", "not an rlspaace result"),
        ("blank.h5", "not an rlspaace result"),
        ("zero.h5", "is empty"),
    ):
        with pytest.raises(store.ResultFileError, match=problem):
            plots.plot_file(tmp_path / name, tmp_path / "fig")
        r = CliRunner().invoke(app, ["plot", str(tmp_path / name), "--out", str(tmp_path / "fig")])
        assert r.exit_code == 2 and "error:" in r.output and problem.split()[-1] in r.output, r.output
        assert "Traceback" not in r.output
    nothing = store.save_results(tmp_path / "e.h5", provenance=prov(), kind="evaluation")
    with pytest.raises(store.ResultFileError, match="nothing to plot"):
        plots.plot_file(nothing, tmp_path / "fig")
    assert not (tmp_path / "fig").exists()


def test_plot_of_a_training_and_an_evaluation_file(tmp_path, training_h5):
    made = plots.plot_file(training_h5, tmp_path / "fig")
    trained = [(d.inverter, d.paradigm) for d in store.read_decision_matrices(training_h5) if (d.matrix >= 0).any()]
    assert trained  # only trained paradigms get a figure
    assert sorted(p.name for p in made) == sorted(
        [f"{training_h5.stem}_decision_{i}_{p}.png" for i, p in trained] + [f"{training_h5.stem}_training_curve.png"]
    )
    t = np.arange(300) * 1e-4
    run = store.RunRecord(
        "baseline", t, {f"IBR1/{k}": store.Signal(np.sin(t * 1e3), "pu") for k in ("x", "x_sp", "x_sp_issued")}
    )
    ev = store.save_results(tmp_path / "evaluation.h5", provenance=prov(), kind="evaluation", runs=[run])
    made = plots.plot_file(ev, tmp_path / "fig2")
    assert [p.name for p in made] == ["evaluation_response_IBR1_baseline.png"]
    assert all(p.stat().st_size > 5000 for p in made)
