"""rlspaace: transient response shaping for microgrid inverters (RL-SPAACE, SPAACE, baseline)."""

import hashlib
import os
from pathlib import Path

__version__ = "0.1.0"


def _numba_cache_dir() -> str:
    """Cache directory keyed by a hash of the package sources.

    numba invalidates a cached function when its own file changes, but not when a module
    it takes constants from changes (e.g. a slot index in rlspaace/slots.py): a stale
    kernel then reads the wrong slots. Keying the directory on all sources rules that out.
    """
    h = hashlib.sha1()
    for p in sorted(Path(__file__).parent.rglob("*.py")):
        h.update(p.read_bytes())
    root = os.environ.get("RLSPAACE_NUMBA_CACHE", os.path.join(Path.home(), ".cache", "rlspaace", "numba"))
    return os.path.join(root, h.hexdigest()[:16])


# must precede the first numba import; an explicit NUMBA_CACHE_DIR is respected
os.environ.setdefault("NUMBA_CACHE_DIR", _numba_cache_dir())
