"""Averaged VSC primary control (per unit on the inverter base), numba kernels.

dq frame: amplitude-invariant Park transform, d axis on the PLL (grid-following) or the
fixed-frequency reference angle (grid-forming); a phasor X e^{j theta} maps to
x_d + j x_q = X. Positive i_d delivers active power; P = v_d i_d + v_q i_q and
Q = v_q i_d - v_d i_q in per unit of the rating.

Parameter vector slots (P_*) and state slots (S_*) are listed below with their units.
"""

from __future__ import annotations

import math

from numba import njit

MODE_GRID_FOLLOWING = 0
MODE_GRID_FORMING = 1

# -- parameter slots ---------------------------------------------------------------------
P_MODE = 0  # 0 grid-following, 1 grid-forming
P_V_BASE_PEAK_V = 1  # peak phase voltage base (V), LV side
P_I_BASE_PEAK_A = 2  # peak phase current base (A)
P_OMEGA0_RAD_S = 3  # nominal angular frequency
P_L1_PU = 4  # converter-side inductance (pu)
P_C_PU = 5  # filter capacitance (pu), for grid-forming decoupling
P_V_DC_V = 6  # DC source (V)
P_M_MAX = 7  # modulation limit: peak phase voltage / (Vdc/2)
P_KP_I = 8  # current PI proportional gain (pu V / pu A)
P_KI_I = 9  # current PI integral gain (pu V / (pu A s))
P_FEEDFORWARD = 10  # 1: add measured v_dq to the current controller output
P_DECOUPLE = 11  # 1: add the omega L1 cross terms (and omega C for the voltage loop)
P_I_LIMIT_PU = 12  # magnitude limit of the current reference (pu)
P_KP_PLL = 13  # PLL proportional gain (rad/s per pu v_q)
P_KI_PLL = 14  # PLL integral gain (rad/s^2 per pu v_q)
P_KP_VD = 15  # voltage PI (grid-forming), d axis (pu A / pu V)
P_KI_VD = 16  # (pu A / (pu V s))
P_KP_VQ = 17
P_KI_VQ = 18
P_OMEGA_DEV_MAX = 19  # PLL frequency excursion limit (rad/s)
P_FF_TAU_S = 20  # time constant of the first-order low-pass on the feed-forward voltage (s), 0 = none
P_FF_ALPHA = 21  # its exact discrete gain for one step: 1 - exp(-dt / tau) (0 without the filter)
N_PAR = 22

# -- state slots ----------------------------------------------------------------------------
S_THETA = 0  # angle of the dq frame for the NEXT converter voltage (rad)
S_OMEGA = 1  # frame angular frequency (rad/s)
S_X_PLL = 2  # PLL integrator (rad/s)
S_X_ID = 3  # current PI integrators (pu V)
S_X_IQ = 4
S_X_VD = 5  # voltage PI integrators (pu A), grid-forming
S_X_VQ = 6
S_REF_ID = 7  # references applied to the primary control (pu): i_d, i_q, v_d, v_q
S_REF_IQ = 8
S_REF_VD = 9
S_REF_VQ = 10
S_ID = 11  # last measurements (pu)
S_IQ = 12
S_VD = 13
S_VQ = 14
S_P = 15  # active / reactive power at the filter capacitor (pu)
S_Q = 16
S_M = 17  # modulation magnitude of the last output
S_SAT = 18  # 1 when the voltage or current limit was active
S_IDREF_USED = 19  # current references after the limit (pu)
S_IQREF_USED = 20
S_VFF_D = 21  # low-pass filtered feed-forward voltage (pu)
S_VFF_Q = 22
S_TRIG_THETA = 23  # the angle whose cos / sin the next two slots hold (valid when S_TRIG_VALID = 1)
S_TRIG_COS = 24  # (the next step starts at the angle this step ends with: one sincos per step)
S_TRIG_SIN = 25
S_TRIG_VALID = 26
N_STATE = 27

TWO_PI_3 = 2.0 * math.pi / 3.0
COS_120 = -0.5
SIN_120 = math.sqrt(3.0) / 2.0
SQRT3 = math.sqrt(3.0)


@njit(inline="always")
def abc_to_dq_cs(a, b, c, ct, st):
    """Amplitude-invariant Park transform, cos/sin of the frame angle given (one sincos
    serves v and i)."""
    alpha = (2.0 * a - b - c) / 3.0
    beta = (b - c) / SQRT3
    return alpha * ct + beta * st, -alpha * st + beta * ct


@njit(inline="always")
def dq_to_abc_cs(d, q, ct, st, out):
    """Inverse Park, cos / sin of the frame angle given: phases b, c by rotating phase a's
    angle by -120 and +120 degrees."""
    out[0] = d * ct - q * st
    cb = ct * COS_120 + st * SIN_120  # cos(theta - 120)
    sb = st * COS_120 - ct * SIN_120  # sin(theta - 120)
    out[1] = d * cb - q * sb
    cc = ct * COS_120 - st * SIN_120  # cos(theta + 120)
    sc = st * COS_120 + ct * SIN_120  # sin(theta + 120)
    out[2] = d * cc - q * sc


@njit(inline="always")
def _current_loop(par, st, v_d, v_q, i_d, i_q, id_ref, iq_ref, omega, dt_s):
    """dq current PI with feed-forward, decoupling, modulation limit and anti-windup.

    Returns (e_d, e_q) in pu of the LV peak phase voltage.
    """
    # current reference limit (magnitude, direction kept)
    mag = math.sqrt(id_ref * id_ref + iq_ref * iq_ref)
    lim = par[P_I_LIMIT_PU]
    sat = 0.0
    if mag > lim:
        id_ref *= lim / mag
        iq_ref *= lim / mag
        sat = 1.0
    st[S_IDREF_USED] = id_ref
    st[S_IQREF_USED] = iq_ref
    err_d = id_ref - i_d
    err_q = iq_ref - i_q
    w_pu = omega / par[P_OMEGA0_RAD_S]
    x_l = w_pu * par[P_L1_PU]
    e_d = par[P_KP_I] * err_d + st[S_X_ID]
    e_q = par[P_KP_I] * err_q + st[S_X_IQ]
    if par[P_FEEDFORWARD] != 0.0:
        if par[P_FF_TAU_S] > 0.0:
            # exact discretisation of 1/(1 + s tau) for a input held over the step
            a = par[P_FF_ALPHA]
            st[S_VFF_D] += a * (v_d - st[S_VFF_D])
            st[S_VFF_Q] += a * (v_q - st[S_VFF_Q])
        else:
            st[S_VFF_D] = v_d
            st[S_VFF_Q] = v_q
        e_d += st[S_VFF_D]
        e_q += st[S_VFF_Q]
    if par[P_DECOUPLE] != 0.0:
        e_d -= x_l * i_q
        e_q += x_l * i_d
    e_max = par[P_M_MAX] * 0.5 * par[P_V_DC_V] / par[P_V_BASE_PEAK_V]
    e_mag = math.sqrt(e_d * e_d + e_q * e_q)
    if e_mag > e_max:
        e_d *= e_max / e_mag
        e_q *= e_max / e_mag
        sat = 1.0
    else:
        # conditional integration: hold the integrators while the modulator saturates
        st[S_X_ID] += par[P_KI_I] * err_d * dt_s
        st[S_X_IQ] += par[P_KI_I] * err_q * dt_s
    st[S_M] = min(e_mag, e_max) / (0.5 * par[P_V_DC_V] / par[P_V_BASE_PEAK_V])
    st[S_SAT] = sat
    return e_d, e_q


@njit(inline="always")
def control_step(par, st, v_abc, i_abc, dt_s, e_out):
    """One primary-control step: measurements at t_n -> converter EMF (V) for t_{n+1}.

    This module's kernels are inlined into the engine's reference-count-free step loop
    (rlspaace.engine.loop._steps), where inlining costs no counting."""
    vb = par[P_V_BASE_PEAK_V]
    ib = par[P_I_BASE_PEAK_A]
    theta = st[S_THETA]
    if st[S_TRIG_VALID] == 1.0 and st[S_TRIG_THETA] == theta:
        ct = st[S_TRIG_COS]
        sn = st[S_TRIG_SIN]
    else:
        ct = math.cos(theta)
        sn = math.sin(theta)
    v_d, v_q = abc_to_dq_cs(v_abc[0], v_abc[1], v_abc[2], ct, sn)
    i_d, i_q = abc_to_dq_cs(i_abc[0], i_abc[1], i_abc[2], ct, sn)
    v_d /= vb
    v_q /= vb
    i_d /= ib
    i_q /= ib
    st[S_ID] = i_d
    st[S_IQ] = i_q
    st[S_VD] = v_d
    st[S_VQ] = v_q
    st[S_P] = v_d * i_d + v_q * i_q
    st[S_Q] = v_q * i_d - v_d * i_q
    w0 = par[P_OMEGA0_RAD_S]
    if par[P_MODE] == MODE_GRID_FOLLOWING:
        # SRF-PLL: drive v_q to zero
        st[S_X_PLL] += par[P_KI_PLL] * v_q * dt_s
        dev = par[P_KP_PLL] * v_q + st[S_X_PLL]
        dmax = par[P_OMEGA_DEV_MAX]
        if dev > dmax:
            dev = dmax
        elif dev < -dmax:
            dev = -dmax
        omega = w0 + dev
        id_ref = st[S_REF_ID]
        iq_ref = st[S_REF_IQ]
    else:
        omega = w0
        err_d = st[S_REF_VD] - v_d
        err_q = st[S_REF_VQ] - v_q
        id_ref = par[P_KP_VD] * err_d + st[S_X_VD]
        iq_ref = par[P_KP_VQ] * err_q + st[S_X_VQ]
        if par[P_DECOUPLE] != 0.0:
            id_ref -= par[P_C_PU] * v_q
            iq_ref += par[P_C_PU] * v_d
        # anti-windup: hold the voltage integrators while the current reference is limited
        if id_ref * id_ref + iq_ref * iq_ref <= par[P_I_LIMIT_PU] * par[P_I_LIMIT_PU]:
            st[S_X_VD] += par[P_KI_VD] * err_d * dt_s
            st[S_X_VQ] += par[P_KI_VQ] * err_q * dt_s
    st[S_OMEGA] = omega
    e_d, e_q = _current_loop(par, st, v_d, v_q, i_d, i_q, id_ref, iq_ref, omega, dt_s)
    theta_next = theta + omega * dt_s
    if theta_next > math.pi:
        theta_next -= 2.0 * math.pi
    elif theta_next < -math.pi:
        theta_next += 2.0 * math.pi
    st[S_THETA] = theta_next
    c_next = math.cos(theta_next)
    s_next = math.sin(theta_next)
    st[S_TRIG_THETA] = theta_next
    st[S_TRIG_COS] = c_next
    st[S_TRIG_SIN] = s_next
    st[S_TRIG_VALID] = 1.0
    dq_to_abc_cs(e_d * vb, e_q * vb, c_next, s_next, e_out)
