"""rlspaace: transient response shaping for microgrid inverters (RL-SPAACE, SPAACE, baseline)."""

import hashlib
import os
from pathlib import Path

__version__ = "0.1.0"


#: the one default of the Makefile and the plain CLI (RLSPAACE_NUMBA_CACHE overrides it)
DEFAULT_NUMBA_CACHE = os.path.join(Path.home(), ".cache", "rlspaace", "numba")


def _numba_cache_dir() -> str:
    """Cache directory keyed by a hash of the package sources.

    numba invalidates a cached function when its own file changes, but not when a module
    it takes constants from changes (e.g. a slot index in rlspaace/slots.py): a stale
    kernel then reads the wrong slots. Keying the directory on all sources rules that out.
    """
    h = hashlib.sha1()
    for p in sorted(Path(__file__).parent.rglob("*.py")):
        h.update(p.read_bytes())
    root = os.environ.get("RLSPAACE_NUMBA_CACHE", DEFAULT_NUMBA_CACHE)
    return os.path.join(root, h.hexdigest()[:16])


# must precede the first numba import; an explicit NUMBA_CACHE_DIR is respected
os.environ.setdefault("NUMBA_CACHE_DIR", _numba_cache_dir())


def numba_cache_cold() -> bool:
    """True when the compiled kernels of these sources are not cached yet (the next run
    compiles them, once): the cache directory holds no numba index file (*.nbi)."""
    if os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"):
        return False
    root = Path(os.environ["NUMBA_CACHE_DIR"])
    return not root.is_dir() or next(root.rglob("*.nbi"), None) is None
