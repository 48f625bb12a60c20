"""Continuous-time averaged model of ONE grid-following inverter on a Thevenin grid,
integrated with scipy's `solve_ivp`: the independent reference for the EMT inverter.

Written from the documented control law (rlspaace/emt/inverter_control.py docstrings) and
the circuit, WITHOUT importing rlspaace.emt or rlspaace.emt.assemble. Conventions:
SI inside, abc instantaneous quantities, peak phasors with cosine reference; the control
works in per unit of the inverter base (peak phase voltage V_b = V_LL sqrt(2/3), peak
current I_b = sqrt(2) S / (sqrt(3) V_LL), Z_b = V_LL^2 / S).

Circuit (all three phases, grounded-wye on the LV side)::

    e_g(t) --R_g--L_g--+-- [n A]  transformer --R_T--L_T--+-- v_c --R_1--L_1-- e_conv
    (MV Thevenin EMF)  | v_hv      (ideal ratio, leakage   |  C_f to ground
                       (MV bus)    on the LV side)         |

* R_g includes every series resistance between the EMF and the HV winding (switches).
* the LV winding of phase p sees u_p = n (A v_hv)_p: YNyn0 A = I, n = V_LV/V_HV (line to
  line); Dyn1 u_a = n (v_A - v_C), u_b = n (v_B - v_A), u_c = n (v_C - v_B) with
  n = (V_LV/sqrt 3)/V_HV (line-to-line HV across one delta winding; LV lags by 30 deg).
* the HV node has no capacitance, so the grid branch carries i_g = n A^T i_T and
  eliminating v_hv gives one series branch for the transformer current i_T (LV, into the
  filter capacitor):  (L_T I + n^2 L_g A A^T) di_T/dt = n A e_g - v_c - (R_T I + n^2 R_g A A^T) i_T
* C_f dv_c/dt = i_c + i_T;  L_1 di_c/dt = e_conv - v_c - R_1 i_c (i_c into the capacitor).

Control, continuous time (the EMT realises it with one sample of delay):

* Park (amplitude invariant): x_d + j x_q = (2/3)(x_a + a x_b + a^2 x_c) e^{-j theta};
* SRF-PLL: d theta/dt = omega, omega = omega_0 + clip(kp_pll v_q + x_pll, +-dmax),
  dx_pll/dt = ki_pll v_q (v in pu, omega in rad/s);
* current PI: e_d = kp (i_d* - i_d) + x_d + ff v_d - dec (omega/omega_0) x_1 i_q,
  e_q = kp (i_q* - i_q) + x_q + ff v_q + dec (omega/omega_0) x_1 i_d,
  dx_d/dt = ki (i_d* - i_d), dx_q/dt = ki (i_q* - i_q), x_1 = omega_0 L_1 / Z_b;
* e_conv,p = V_b (e_d cos(theta - p 2pi/3) - e_q sin(theta - p 2pi/3)).

Current and modulation limits are not modelled: `simulate` raises if a case reaches them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

A_OP = np.exp(2j * math.pi / 3.0)
_ROT = np.array([1.0, A_OP**-1, A_OP**-2])  # balanced abc from phase a


@dataclass(frozen=True)
class GflCase:
    """One inverter on a Thevenin grid; every value SI unless the name says pu."""

    f_hz: float
    emf_peak_v: float  # grid EMF, peak phase-to-ground, phase a at angle 0
    r_g_ohm: float  # MV series resistance (source + switches)
    l_g_h: float  # MV series inductance
    v_hv_kv: float  # transformer HV rated line-to-line
    v_lv_kv: float  # transformer LV rated line-to-line = inverter base
    connection: str  # "YNyn0" or "Dyn1"
    r_t_ohm: float  # transformer leakage, LV side
    l_t_h: float
    c_f_f: float  # filter capacitance per phase to ground
    r_1_ohm: float  # converter-side inductor
    l_1_h: float
    rating_mva: float
    kp_i_pu: float
    ki_i_pu_per_s: float
    kp_pll: float
    ki_pll: float
    pll_dmax_rad_s: float = 2.0 * math.pi * 10.0
    feedforward: bool = True
    decoupling: bool = True
    v_dc_v: float = 1200.0
    m_max: float = 1.0
    i_limit_pu: float = 1.2

    # -- derived ----------------------------------------------------------------------------
    @property
    def omega0(self) -> float:
        return 2.0 * math.pi * self.f_hz

    @property
    def v_base(self) -> float:
        return self.v_lv_kv * 1e3 * math.sqrt(2.0 / 3.0)

    @property
    def i_base(self) -> float:
        return math.sqrt(2.0) * self.rating_mva * 1e6 / (math.sqrt(3.0) * self.v_lv_kv * 1e3)

    @property
    def z_base(self) -> float:
        return (self.v_lv_kv * 1e3) ** 2 / (self.rating_mva * 1e6)

    def coupling(self) -> tuple[np.ndarray, float]:
        if self.connection == "YNyn0":
            return np.eye(3), self.v_lv_kv / self.v_hv_kv
        if self.connection == "Dyn1":
            a = np.array([[1.0, 0.0, -1.0], [-1.0, 1.0, 0.0], [0.0, -1.0, 1.0]])
            return a, (self.v_lv_kv / math.sqrt(3.0)) / self.v_hv_kv
        raise ValueError(f"connection {self.connection!r}")

    def series_rl(self) -> tuple[np.ndarray, np.ndarray]:
        """(R_s, L_s) 3x3 of the merged grid + transformer branch seen from the LV side."""
        a, n = self.coupling()
        aat = a @ a.T
        r = self.r_t_ohm * np.eye(3) + n * n * self.r_g_ohm * aat
        l_ = self.l_t_h * np.eye(3) + n * n * self.l_g_h * aat
        return r, l_


# -- dq helpers ----------------------------------------------------------------------------
def park(x_abc: np.ndarray, theta: float) -> tuple[float, float]:
    s = (2.0 / 3.0) * (x_abc[0] + A_OP * x_abc[1] + A_OP**2 * x_abc[2]) * np.exp(-1j * theta)
    return float(s.real), float(s.imag)


def steady_state(case: GflCase, i_d_pu: float, i_q_pu: float, tol: float = 1e-13):
    """Sinusoidal steady state at omega_0 with the current references met and the PLL locked.

    Returns (y0, info): the ODE state at t = 0 and a dict with the phasors (peak, phase a).
    """
    w = case.omega0
    a, n = case.coupling()
    r_s, l_s = case.series_rl()
    z_s = r_s + 1j * w * l_s
    y_c = 1j * w * case.c_f_f
    e_g = case.emf_peak_v * _ROT
    theta0 = 0.0
    for _ in range(200):
        i_c = case.i_base * complex(i_d_pu, i_q_pu) * np.exp(1j * theta0) * _ROT
        # cap node: y_c v = i_c + i_T,  z_s i_T = n A e_g - v  ->  (y_c I + z_s^-1) v = i_c + z_s^-1 n A e_g
        zinv = np.linalg.inv(z_s)
        v = np.linalg.solve(y_c * np.eye(3) + zinv, i_c + zinv @ (n * a @ e_g))
        v1 = (v[0] + A_OP * v[1] + A_OP**2 * v[2]) / 3.0
        new = math.atan2(v1.imag, v1.real)
        done = abs(new - theta0) < tol
        theta0 = new
        if done:
            break
    else:
        raise RuntimeError("steady state: PLL angle iteration did not converge")
    i_c = case.i_base * complex(i_d_pu, i_q_pu) * np.exp(1j * theta0) * _ROT
    zinv = np.linalg.inv(z_s)
    v = np.linalg.solve(y_c * np.eye(3) + zinv, i_c + zinv @ (n * a @ e_g))
    i_t = y_c * v - i_c
    e_c = v + (case.r_1_ohm + 1j * w * case.l_1_h) * i_c
    rot = np.exp(-1j * theta0)
    vdq = v[0] * rot / case.v_base
    idq = i_c[0] * rot / case.i_base
    edq = e_c[0] * rot / case.v_base
    x1 = w * case.l_1_h / case.z_base
    ff, dec = float(case.feedforward), float(case.decoupling)
    x_d = edq.real - ff * vdq.real + dec * x1 * idq.imag
    x_q = edq.imag - ff * vdq.imag - dec * x1 * idq.real
    y0 = np.concatenate([i_t.real, v.real, i_c.real, [theta0, 0.0, x_d, x_q]])
    return y0, {
        "v_c": v,
        "i_c": i_c,
        "i_t": i_t,
        "e_conv": e_c,
        "theta0": theta0,
        "v_dq": vdq,
        "i_dq": idq,
        "e_dq": edq,
    }


def _rhs_factory(case: GflCase, refs: tuple[float, float]):
    w0 = case.omega0
    a, n = case.coupling()
    r_s, l_s = case.series_rl()
    l_inv = np.linalg.inv(l_s)
    na = n * a
    e_pk = case.emf_peak_v
    vb, ib, zb = case.v_base, case.i_base, case.z_base
    x1 = w0 * case.l_1_h / zb
    kp, ki = case.kp_i_pu, case.ki_i_pu_per_s
    ff, dec = float(case.feedforward), float(case.decoupling)
    c_f, r1, l1 = case.c_f_f, case.r_1_ohm, case.l_1_h
    id_ref, iq_ref = refs
    tp = 2.0 * math.pi / 3.0
    sqrt3 = math.sqrt(3.0)

    def dq(xa, xb, xc, ct, st):
        al = (2.0 * xa - xb - xc) / 3.0
        be = (xb - xc) / sqrt3
        return al * ct + be * st, -al * st + be * ct

    def rhs(t, y):
        i_t = y[0:3]
        v_c = y[3:6]
        i_c = y[6:9]
        th, x_pll, x_d, x_q = y[9], y[10], y[11], y[12]
        ct, st = math.cos(th), math.sin(th)
        v_d, v_q = dq(v_c[0], v_c[1], v_c[2], ct, st)
        i_d, i_q = dq(i_c[0], i_c[1], i_c[2], ct, st)
        v_d /= vb
        v_q /= vb
        i_d /= ib
        i_q /= ib
        dev = case.kp_pll * v_q + x_pll
        dev = max(-case.pll_dmax_rad_s, min(case.pll_dmax_rad_s, dev))
        omega = w0 + dev
        xl = omega / w0 * x1
        err_d, err_q = id_ref - i_d, iq_ref - i_q
        e_d = kp * err_d + x_d + ff * v_d - dec * xl * i_q
        e_q = kp * err_q + x_q + ff * v_q + dec * xl * i_d
        ph = w0 * t
        e_g = np.array([e_pk * math.cos(ph), e_pk * math.cos(ph - tp), e_pk * math.cos(ph + tp)])
        e_c = np.array([vb * (e_d * math.cos(th - k * tp) - e_q * math.sin(th - k * tp)) for k in range(3)])
        d = np.empty(13)
        d[0:3] = l_inv @ (na @ e_g - v_c - r_s @ i_t)
        d[3:6] = (i_c + i_t) / c_f
        d[6:9] = (e_c - v_c - r1 * i_c) / l1
        d[9] = omega
        d[10] = case.ki_pll * v_q
        d[11] = ki * err_d
        d[12] = ki * err_q
        return d

    return rhs


def dq_signals(case: GflCase, y: np.ndarray) -> dict[str, np.ndarray]:
    """i_d, i_q (converter current), v_d, v_q (filter capacitor), pu, from states (13, m)."""
    th = y[9]
    ct, st = np.cos(th), np.sin(th)

    def dq(x):
        al = (2.0 * x[0] - x[1] - x[2]) / 3.0
        be = (x[1] - x[2]) / math.sqrt(3.0)
        return al * ct + be * st, -al * st + be * ct

    v_d, v_q = dq(y[3:6])
    i_d, i_q = dq(y[6:9])
    return {
        "i_d": i_d / case.i_base,
        "i_q": i_q / case.i_base,
        "v_d": v_d / case.v_base,
        "v_q": v_q / case.v_base,
        "theta": th,
    }


def simulate(
    case: GflCase,
    t_eval: np.ndarray,
    ref_steps: list[tuple[float, float, float]],
    i_d0_pu: float = 0.0,
    i_q0_pu: float = 0.0,
    rtol: float = 1e-10,
    method: str = "DOP853",
):
    """Integrate from the steady state at (i_d0, i_q0) through reference steps
    [(t_s, i_d*, i_q*), ...] (sorted), sampling at t_eval. Returns dq_signals plus "y".

    Each interval between steps is integrated separately so the discontinuity of the
    reference is hit exactly. Raises if a reference exceeds the current limit (limits are not modelled; the
    caller checks that the EMT never saturates).
    """
    y0, _ = steady_state(case, i_d0_pu, i_q0_pu)
    t_eval = np.asarray(t_eval, dtype=float)
    scale = np.concatenate(
        [np.full(3, case.i_base), np.full(3, case.v_base), np.full(3, case.i_base), [1.0, 1.0, 1.0, 1.0]]
    )
    bounds = [0.0] + [s[0] for s in ref_steps] + [float(t_eval[-1])]
    refs = [(i_d0_pu, i_q0_pu)] + [(s[1], s[2]) for s in ref_steps]
    out = np.empty((13, len(t_eval)))
    y = y0
    for k, (ta, tb) in enumerate(zip(bounds[:-1], bounds[1:])):
        if tb <= ta:
            continue
        ref = refs[k]
        if math.hypot(*ref) > case.i_limit_pu:
            raise ValueError("reference beyond the current limit: not modelled")
        sel = (t_eval >= ta) & (t_eval < tb)
        t_seg = np.append(t_eval[sel], tb)  # the end state starts the next interval
        sol = solve_ivp(
            _rhs_factory(case, ref), (ta, tb), y, method=method, rtol=rtol, atol=rtol * scale * 1e-2, t_eval=t_seg
        )
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed: {sol.message}")
        out[:, sel] = sol.y[:, :-1]
        y = sol.y[:, -1]
    out[:, t_eval >= bounds[-1]] = y[:, None]
    sig = dq_signals(case, out)
    sig["y"] = out
    return sig
