"""Discretisation of (e_norm, de_norm/dt) into the RL-SPAACE state index."""

from __future__ import annotations

import numba


@numba.njit(cache=True)
def bin_index(v, lo, hi, n):
    """Bin of `v` among `n` equal half-open bins [lo + i w, lo + (i+1) w), w = (hi-lo)/n.

    Values below lo (and NaN) go to bin 0, values at or above hi to bin n-1.
    """
    if not (v > lo):
        return 0
    if v >= hi:
        return n - 1
    i = int((v - lo) / (hi - lo) * n)
    # rounding can put v just below hi into bin n
    if i > n - 1:
        i = n - 1
    return i


@numba.njit(cache=True)
def state_index(e_norm, de_norm_per_s, e_lo, e_hi, de_lo, de_hi, n_e, n_de):
    """s = ie * n_de + ide, both bins clipped to the edges."""
    ie = bin_index(e_norm, e_lo, e_hi, n_e)
    ide = bin_index(de_norm_per_s, de_lo, de_hi, n_de)
    return ie * n_de + ide
