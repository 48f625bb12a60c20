"""EMT physics (numba): element-table assembly, elements, sparse LU, network step, inverter
control, steady state, plant."""

from rlspaace.runtime import configure_numba_cache

configure_numba_cache()  # before any kernel of this package is decorated (rlspaace.runtime)
