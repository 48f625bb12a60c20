"""Case 1 fingerprint: baseline and SPAACE traces are the pre-restructure engine's, bit for
bit; the training entries (tables, curve, RL-SPAACE traces) were re-recorded when training
moved to rounds (issue 11), so for them this guards against unintended change only.
Computed with the pinned kernels of tests.bitexact.PINNED_ENV, so any x86-64 gives the
recorded bits."""

import json
import os
import pathlib
import platform
import sys

import pytest

ROOT = str(pathlib.Path(__file__).resolve().parents[1])
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)
os.environ.setdefault("RLSPAACE_NUMBA_CACHE", os.path.join(ROOT, ".numba_cache"))

from tests import bitexact  # noqa: E402


def _flat(d, prefix=""):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _flat(v, f"{prefix}{k}/")
        else:
            yield f"{prefix}{k}", v


@pytest.mark.skipif(
    platform.machine() not in ("x86_64", "AMD64"), reason="the pinned OpenBLAS kernels (Nehalem) exist on x86-64 only"
)
def test_case1_traces_and_tables_are_bit_identical_to_the_recorded_fingerprint():
    want = dict(_flat(json.loads(bitexact.DATA.read_text())))
    got = dict(_flat(bitexact.compute_pinned()))
    assert want["episodes"] == 30 and len(want) > 50
    differ = sorted(k for k in want if got.get(k) != want[k])
    assert not differ, f"changed against the pre-restructure engine: {differ}"
