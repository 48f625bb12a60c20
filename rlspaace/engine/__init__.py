"""The closed loop: network step + primary control + supplementary control + recording.

Sits above the physics (rlspaace.emt, rlspaace.network) and the controllers
(rlspaace.control); `loop` is the numba time-step loop, `simulate` its Python driver.
"""
