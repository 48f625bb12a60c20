"""Closed-form responses of series RL, RC and RLC circuits (SI units: V, A, ohm, H, F, s).

Step responses: a DC source of `v_step` volts is applied at t = 0 to the circuit at rest
(zero inductor current, zero capacitor voltage); every function returns 0 for t < 0 and is
vectorised over the array `t_s`. Sinusoidal responses use v(t) = V cos(omega t + phi).
"""

from __future__ import annotations

import math

import numpy as np

#: |zeta - 1| at or below which `rlc_damping` calls a series RLC critically damped.
CRITICAL_TOL = 1e-9


def _t(t_s) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t_s, dtype=float)
    return t, np.maximum(t, 0.0)


def rl_step_current(t_s, v_step: float, r_ohm: float, l_h: float) -> np.ndarray:
    """Series RL: i(t) = (V/R)(1 - exp(-R t / L)); i = V t / L if R = 0."""
    t, tt = _t(t_s)
    if r_ohm == 0.0:
        i = v_step * tt / l_h
    else:
        i = -v_step / r_ohm * np.expm1(-r_ohm * tt / l_h)
    return np.where(t >= 0.0, i, 0.0)


def rc_step_voltage(t_s, v_step: float, r_ohm: float, c_f: float) -> np.ndarray:
    """Series RC, capacitor voltage: v_C(t) = V (1 - exp(-t / RC)); requires R > 0."""
    t, tt = _t(t_s)
    return np.where(t >= 0.0, -v_step * np.expm1(-tt / (r_ohm * c_f)), 0.0)


def rc_step_current(t_s, v_step: float, r_ohm: float, c_f: float) -> np.ndarray:
    """Series RC, current: i(t) = (V/R) exp(-t / RC) for t >= 0 (V/R at t = 0+)."""
    t, tt = _t(t_s)
    return np.where(t >= 0.0, v_step / r_ohm * np.exp(-tt / (r_ohm * c_f)), 0.0)


def rlc_damping(r_ohm: float, l_h: float, c_f: float) -> str:
    """ "under", "critical" or "over" for a series RLC, from zeta = (R/2) sqrt(C/L).

    Critical when |zeta - 1| <= CRITICAL_TOL.
    """
    zeta = 0.5 * r_ohm * math.sqrt(c_f / l_h)
    if abs(zeta - 1.0) <= CRITICAL_TOL:
        return "critical"
    return "under" if zeta < 1.0 else "over"


def _rlc_parts(tt: np.ndarray, r_ohm: float, l_h: float, c_f: float) -> tuple[np.ndarray, np.ndarray]:
    """(g, h) with v_C = V (1 - g) and i = (V/L) h, where, for alpha = R/2L, w0 = 1/sqrt(LC):

    under (wd = sqrt(w0^2 - alpha^2)): g = e^{-alpha t}(cos wd t + alpha sin(wd t)/wd),
                                       h = e^{-alpha t} sin(wd t)/wd;
    critical:                          g = e^{-alpha t}(1 + alpha t), h = t e^{-alpha t};
    over (b = sqrt(alpha^2 - w0^2)):   g = e^{-alpha t}(cosh b t + alpha sinh(b t)/b),
                                       h = e^{-alpha t} sinh(b t)/b,
    the over-damped ones evaluated with s1 = -alpha + b = w0^2 / (-alpha - b) and expm1 to
    avoid cancellation and overflow.
    """
    alpha = r_ohm / (2.0 * l_h)
    w0sq = 1.0 / (l_h * c_f)
    kind = rlc_damping(r_ohm, l_h, c_f)
    if kind == "under":
        wd = math.sqrt(w0sq - alpha**2)
        e = np.exp(-alpha * tt)
        sin_over_wd = tt * np.sinc(wd * tt / math.pi)  # sin(wd t)/wd, exact as wd -> 0
        return e * (np.cos(wd * tt) + alpha * sin_over_wd), e * sin_over_wd
    if kind == "critical":
        e = np.exp(-alpha * tt)
        return e * (1.0 + alpha * tt), tt * e
    b = math.sqrt(alpha**2 - w0sq)
    s2 = -alpha - b
    s1 = w0sq / s2
    e1 = np.exp(s1 * tt)
    m = -np.expm1(-2.0 * b * tt)  # 1 - e^{-2bt}; e^{s2 t} = e^{s1 t} e^{-2bt}
    h = e1 * m / (2.0 * b)
    g = e1 * (1.0 - 0.5 * m) + alpha * h
    return g, h


def rlc_step_capacitor_voltage(t_s, v_step: float, r_ohm: float, l_h: float, c_f: float) -> np.ndarray:
    """Series RLC, capacitor voltage after a V step from rest: L i' + R i + v_C = V, C v_C' = i.

    v_C(t) = V (1 - g(t)); g per damping case in `_rlc_parts`; v_C(0) = 0, v_C'(0) = 0.
    """
    t, tt = _t(t_s)
    g, _ = _rlc_parts(tt, r_ohm, l_h, c_f)
    return np.where(t >= 0.0, v_step * (1.0 - g), 0.0)


def rlc_step_current(t_s, v_step: float, r_ohm: float, l_h: float, c_f: float) -> np.ndarray:
    """Series RLC, loop current after a V step from rest: i(t) = (V/L) h(t); i(0) = 0, i'(0) = V/L."""
    t, tt = _t(t_s)
    _, h = _rlc_parts(tt, r_ohm, l_h, c_f)
    return np.where(t >= 0.0, v_step / l_h * h, 0.0)


def rl_sine_steady_state_phasor(v_peak: float, r_ohm: float, l_h: float, omega: float, phi_rad: float = 0.0) -> complex:
    """Peak current phasor of series RL fed by V cos(omega t + phi): I = V e^{j phi} / (R + j omega L)."""
    return v_peak * complex(math.cos(phi_rad), math.sin(phi_rad)) / complex(r_ohm, omega * l_h)


def rl_sine_steady_state_current(
    t_s, v_peak: float, r_ohm: float, l_h: float, omega: float, phi_rad: float = 0.0
) -> np.ndarray:
    """Series RL, steady state of V cos(omega t + phi): i(t) = V/|Z| cos(omega t + phi - theta),

    |Z| = sqrt(R^2 + (omega L)^2), theta = atan2(omega L, R). Defined for all t (no switching).
    """
    t = np.asarray(t_s, dtype=float)
    zmag = math.hypot(r_ohm, omega * l_h)
    theta = math.atan2(omega * l_h, r_ohm)
    return v_peak / zmag * np.cos(omega * t + phi_rad - theta)


def rl_sine_switch_on_current(
    t_s, v_peak: float, r_ohm: float, l_h: float, omega: float, phi_rad: float = 0.0
) -> np.ndarray:
    """Series RL switched onto V cos(omega t + phi) at t = 0 from rest (R > 0):

    i(t) = V/|Z| [cos(omega t + phi - theta) - cos(phi - theta) e^{-R t / L}], 0 for t < 0.
    """
    t, tt = _t(t_s)
    zmag = math.hypot(r_ohm, omega * l_h)
    theta = math.atan2(omega * l_h, r_ohm)
    i = v_peak / zmag * (np.cos(omega * tt + phi_rad - theta) - math.cos(phi_rad - theta) * np.exp(-r_ohm * tt / l_h))
    return np.where(t >= 0.0, i, 0.0)
