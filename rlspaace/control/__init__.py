"""Supplementary controllers: baseline, SPAACE, paradigm classifier, RL-SPAACE decide (numba)."""

from rlspaace.runtime import configure_numba_cache

configure_numba_cache()  # before any kernel of this package is decorated (rlspaace.runtime)
