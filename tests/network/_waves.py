"""Waveform helpers shared by the network tests."""

from __future__ import annotations

import math

import numpy as np

A_OP = np.exp(2j * math.pi / 3.0)


def phasors(t_s: np.ndarray, x: np.ndarray, omega: float, with_dc: bool = False) -> np.ndarray:
    """Least-squares X per column of x(t) = Re{X e^{j omega t}} (+ a constant if with_dc)."""
    cols = [np.cos(omega * t_s), -np.sin(omega * t_s)] + ([np.ones_like(t_s)] if with_dc else [])
    c, *_ = np.linalg.lstsq(np.column_stack(cols), x, rcond=None)
    return c[0] + 1j * c[1]


def positive_sequence(x3: np.ndarray) -> complex:
    return complex((x3[0] + A_OP * x3[1] + A_OP**2 * x3[2]) / 3.0)
