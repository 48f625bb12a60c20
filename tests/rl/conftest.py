"""Make the repo importable without installation and keep numba's cache in the repo."""

import os
import pathlib
import sys

ROOT = str(pathlib.Path(__file__).resolve().parents[2])
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)
os.environ.setdefault("RLSPAACE_NUMBA_CACHE", os.path.join(ROOT, ".numba_cache"))
