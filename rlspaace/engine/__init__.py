"""The closed loop: network step + primary control + supplementary control + recording.

Sits above the physics (rlspaace.emt, rlspaace.network) and the controllers
(rlspaace.control); `loop` is the numba time-step loop, `simulate` its Python driver.
"""

from rlspaace.runtime import configure_numba_cache

configure_numba_cache()  # before any kernel of this package is decorated (rlspaace.runtime)
