"""Repository root on sys.path (for `tests.reference`) and numba's cache inside the repo."""

import os
import pathlib
import sys

ROOT = str(pathlib.Path(__file__).resolve().parents[2])
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)
os.environ.setdefault("RLSPAACE_NUMBA_CACHE", os.path.join(ROOT, ".numba_cache"))
