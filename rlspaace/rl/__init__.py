"""Tabular RL: state discretisation, sparse model statistics, RTDP backup, the trainer (numba)."""

from rlspaace.runtime import configure_numba_cache

configure_numba_cache()  # before any kernel of this package is decorated (rlspaace.runtime)
