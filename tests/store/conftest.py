"""Fixtures of the store tests (builders: store_helpers)."""

import pathlib
import sys

import pytest

HERE = str(pathlib.Path(__file__).resolve().parent)
if HERE not in sys.path:
    sys.path.insert(0, HERE)

from store_helpers import GAMMA, curve, grown_tables, metas, prov  # noqa: E402

from rlspaace import store  # noqa: E402


@pytest.fixture
def trained_tables():
    return grown_tables()


@pytest.fixture
def training_h5(tmp_path, trained_tables):
    path = tmp_path / "results" / "case2" / "training.h5"
    store.write_training(
        path,
        provenance=prov("train"),
        hyperparameters={"gamma": GAMMA, "episodes": 6},
        tables=trained_tables,
        agents=metas(),
        curve=curve(),
    )
    return path
