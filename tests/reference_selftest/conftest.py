"""Put the repository root on sys.path so `tests.reference` and `rlspaace` import under any pytest invocation."""

import sys
from pathlib import Path

_ROOT = str(Path(__file__).resolve().parents[2])
if _ROOT not in sys.path:
    sys.path.insert(0, _ROOT)
