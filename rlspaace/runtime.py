"""The package's version and its numba cache: nothing here runs at import.

The numba cache is keyed by a hash of the package sources. numba invalidates a cached
function when its own file changes, but not when a module it takes constants from changes
(e.g. a slot index in rlspaace/slots.py): a stale kernel would then read the wrong slots.
Keying the directory on all sources rules that out. `configure_numba_cache` runs where
numba first compiles: the __init__ of every package holding kernels (rl, control, emt,
engine) calls it before its modules decorate anything.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

__version__ = "0.1.0"

#: the one default of the Makefile and the plain CLI (RLSPAACE_NUMBA_CACHE overrides it)
DEFAULT_NUMBA_CACHE = os.path.join(Path.home(), ".cache", "rlspaace", "numba")


def numba_cache_dir() -> str:
    """Cache directory of these sources: <RLSPAACE_NUMBA_CACHE or the default>/<source hash>."""
    h = hashlib.sha1()
    for p in sorted(Path(__file__).parent.rglob("*.py")):
        h.update(p.read_bytes())
    root = os.environ.get("RLSPAACE_NUMBA_CACHE", DEFAULT_NUMBA_CACHE)
    return os.path.join(root, h.hexdigest()[:16])


def configure_numba_cache() -> str:
    """Point numba's cache at numba_cache_dir() unless NUMBA_CACHE_DIR is set already (an
    explicit choice is respected); the directory in use. Set in os.environ so that Dask
    workers and subprocesses inherit it; once per process (the sources are hashed once)."""
    if "NUMBA_CACHE_DIR" not in os.environ:
        os.environ["NUMBA_CACHE_DIR"] = numba_cache_dir()
        if "numba" in sys.modules:  # numba read its configuration already: make it read it again
            from numba.core import config

            config.reload_config()
    return os.environ["NUMBA_CACHE_DIR"]


def numba_cache_cold() -> bool:
    """True when the compiled kernels of these sources are not cached yet (the next run
    compiles them, once): the cache directory holds no numba index file (*.nbi)."""
    if os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"):
        return False
    root = Path(configure_numba_cache())
    return not root.is_dir() or next(root.rglob("*.nbi"), None) is None
