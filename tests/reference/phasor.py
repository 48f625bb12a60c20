"""Three-phase phasor nodal reference solution of a `NetworkData` system.

Conventions (all of them, everywhere in this module):

* phasors are PEAK values, cosine reference: x(t) = Re{X exp(j omega t)};
* SI units: V, A, ohm, S, W / var / VA;
* node voltages are phase-to-ground; phases are "a", "b", "c" (integers 0, 1, 2 accepted);
* every element current is positive flowing FROM the bus INTO the element (line end,
  transformer terminal, load, extra shunt); the grid source current and the caller's
  `current_injections` are positive flowing INTO the bus;
* complex power S = (1/2) V conj(I) per phase (peak phasors), summed over the three phases.

Models: lines are nominal pi sections built from sequence data (phase matrices
Zs = (Z0 + 2 Z1)/3, Zm = (Z0 - Z1)/3, likewise for C, half the shunt C at each end);
transformers are three single-phase ideal transformers with the leakage R + jX on the LV
side (magnetising branch neglected), "YNyn0" or "Dyn1"; loads are constant R parallel L to
ground per phase (R = V_LL^2/P, X = V_LL^2/Q at the rated line-to-line voltage and the
three-phase P, Q); the grid is a positive-sequence EMF behind uncoupled R + jX, connected to
its bus only when switch "S4" is closed. Every inductance and capacitance is fixed from the
data at the network's nominal frequency `net.f_hz`; `omega` and `trapezoidal_dt_s` change
only the frequency at which they are evaluated.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from rlspaace.network.data import Line, NetworkData, Transformer

PHASES = ("a", "b", "c")
#: The operator a = exp(j 2 pi / 3).
A_OP = np.exp(2j * math.pi / 3)
#: Switch names accepted by `solve_network`; only "S4" (grid source to its bus) has an effect.
KNOWN_SWITCHES = ("S1", "S2", "S3", "S4")
GRID_SWITCH = "S4"


def phase_index(phase: str | int) -> int:
    """0, 1, 2 for phase "a"/"A"/0, "b"/"B"/1, "c"/"C"/2; ValueError otherwise."""
    if isinstance(phase, (int, np.integer)) and 0 <= int(phase) <= 2:
        return int(phase)
    if isinstance(phase, str) and phase.lower() in PHASES:
        return PHASES.index(phase.lower())
    raise ValueError(f"phase must be one of 'a', 'b', 'c' (or 0, 1, 2), got {phase!r}")


def sequence_components(v_abc: np.ndarray) -> np.ndarray:
    """[zero, positive, negative] sequence phasors of the abc phasors `v_abc` (same units).

    V0 = (Va + Vb + Vc)/3, V1 = (Va + a Vb + a^2 Vc)/3, V2 = (Va + a^2 Vb + a Vc)/3.
    """
    va, vb, vc = np.asarray(v_abc, dtype=complex)
    return np.array(
        [
            (va + vb + vc) / 3.0,
            (va + A_OP * vb + A_OP**2 * vc) / 3.0,
            (va + A_OP**2 * vb + A_OP * vc) / 3.0,
        ]
    )


def sequence_to_phase_matrix(x0: complex, x1: complex) -> np.ndarray:
    """3x3 symmetric phase matrix with self (x0 + 2 x1)/3 and mutual (x0 - x1)/3."""
    xs = (x0 + 2.0 * x1) / 3.0
    xm = (x0 - x1) / 3.0
    return np.full((3, 3), xm, dtype=complex) + np.eye(3) * (xs - xm)


def trapezoidal_omega(omega: float, dt_s: float) -> float:
    """(2/dt) tan(omega dt/2): the frequency at which the trapezoidal rule's discrete steady
    state sees an L (X = omega' L) or a C (B = omega' C) driven at `omega`."""
    return 2.0 / dt_s * math.tan(omega * dt_s / 2.0)


# ---------------------------------------------------------------- element parameters


def line_series_z(line: Line, omega_elem: float) -> np.ndarray:
    """3x3 series phase impedance matrix of the whole line (ohm) at `omega_elem`."""
    lt = line.line_type
    z1 = (lt.r1_ohm_per_km + 1j * omega_elem * lt.l1_mh_per_km * 1e-3) * line.length_km
    z0 = (lt.r0_ohm_per_km + 1j * omega_elem * lt.l0_mh_per_km * 1e-3) * line.length_km
    return sequence_to_phase_matrix(z0, z1)


def line_half_shunt_y(line: Line, omega_elem: float) -> np.ndarray:
    """3x3 shunt admittance matrix (S) placed at EACH end: j omega_elem C_phase * km / 2."""
    lt = line.line_type
    c = sequence_to_phase_matrix(lt.c0_nf_per_km * 1e-9, lt.c1_nf_per_km * 1e-9) * line.length_km
    return 1j * omega_elem * c / 2.0


def transformer_lv_z(tr: Transformer, omega_nom: float, omega_elem: float) -> complex:
    """Per-phase leakage impedance referred to the LV side (ohm), base v_lv_kv^2 / rating_mva.

    X = sqrt(z_pu^2 - r_pu^2) Z_base at the nominal frequency defines L; evaluated at omega_elem.
    """
    z_base = tr.v_lv_kv**2 / tr.rating_mva
    r = tr.r_pu * z_base
    x_nom = math.sqrt(tr.z_pu**2 - tr.r_pu**2) * z_base
    return r + 1j * omega_elem * (x_nom / omega_nom)


def transformer_coupling(tr: Transformer) -> tuple[np.ndarray, float]:
    """(A, n): LV phase p's winding sees the HV voltage u_p = A[p] @ V_HV, and u_p = n e_p with
    e_p the LV internal EMF (phase-to-ground).

    YNyn0: A = identity, n = v_hv_kv / v_lv_kv. Dyn1: u_a = V_A - V_C, u_b = V_B - V_A,
    u_c = V_C - V_B, n = V_HV_line-to-line / V_LV_phase = v_hv_kv / (v_lv_kv / sqrt 3).
    """
    if tr.connection == "YNyn0":
        return np.eye(3), tr.v_hv_kv / tr.v_lv_kv
    if tr.connection == "Dyn1":
        a = np.array([[1.0, 0.0, -1.0], [-1.0, 1.0, 0.0], [0.0, -1.0, 1.0]])
        return a, tr.v_hv_kv / (tr.v_lv_kv / math.sqrt(3.0))
    raise ValueError(f"transformer {tr.name!r}: connection must be 'YNyn0' or 'Dyn1', got {tr.connection!r}")


def grid_emf(net: NetworkData) -> np.ndarray:
    """Grid source EMF phasors [a, b, c] (V peak): v_pu v_kv sqrt(2/3) kV at angle_deg, abc."""
    g = net.grid
    mag = g.v_pu * g.v_kv * 1e3 * math.sqrt(2.0 / 3.0)
    ang = math.radians(g.angle_deg)
    return mag * np.exp(1j * (ang - 2.0 * math.pi / 3.0 * np.arange(3)))


def grid_z(net: NetworkData, omega_nom: float, omega_elem: float) -> complex:
    """Grid source impedance per phase (ohm): |Z| = v_kv^2/sc_mva at f_hz, R/X = r_over_x."""
    g = net.grid
    zmag = g.v_kv**2 / g.sc_mva
    x_nom = zmag / math.sqrt(1.0 + g.r_over_x**2)
    return g.r_over_x * x_nom + 1j * omega_elem * (x_nom / omega_nom)


def load_y(p_mw: float, q_mvar: float, v_rated_kv: float, omega_nom: float, omega_elem: float) -> complex:
    """Per-phase admittance to ground (S) of an R parallel L load: R = V^2/P, X_nom = V^2/Q.

    V is the line-to-line rated voltage and P, Q the three-phase values; a zero P or Q omits
    that element. Q < 0 is rejected (the load is R parallel L).
    """
    if q_mvar < 0.0:
        raise ValueError("load q_mvar must be >= 0 (R parallel L model)")
    v2 = (v_rated_kv * 1e3) ** 2
    y = 0j
    if p_mw != 0.0:
        y += p_mw * 1e6 / v2
    if q_mvar != 0.0:
        l_h = v2 / (q_mvar * 1e6) / omega_nom
        y += 1.0 / (1j * omega_elem * l_h)
    return y


# ---------------------------------------------------------------- solution containers


@dataclass(frozen=True)
class PowerBalance:
    """Three-phase complex powers (VA), each computed from element quantities.

    Sources: `grid_va` = delivered by the grid source into its bus (after the source
    impedance), `injections_va` = delivered by the caller's current injections.
    Sinks: `loads_va`, `shunts_va` (extra shunts), `line_losses_va` (series I^T Z conj(I)/2
    plus shunt charging V^T conj(Y V)/2; its Q is negative for cables), `trafo_losses_va`.
    `source_emf_va` = grid EMF power, `source_loss_va` = loss in the source impedance.
    """

    grid_va: complex
    injections_va: complex
    loads_va: complex
    shunts_va: complex
    line_losses_va: complex
    trafo_losses_va: complex
    source_emf_va: complex
    source_loss_va: complex

    @property
    def losses_va(self) -> complex:
        """Line plus transformer losses (VA)."""
        return self.line_losses_va + self.trafo_losses_va

    @property
    def mismatch_va(self) -> complex:
        """(grid + injections) - (loads + shunts + losses): zero for a correct solution."""
        return (self.grid_va + self.injections_va) - (self.loads_va + self.shunts_va + self.losses_va)


@dataclass(frozen=True)
class PhasorSolution:
    """Result of `solve_network`. Arrays of length 3 are phases [a, b, c]; see module docstring.

    Fields:
      omega_rad_s: source angular frequency the solution is for.
      omega_elem_rad_s: frequency at which L and C were evaluated (= omega, or the trapezoidal
        warp (2/dt) tan(omega dt/2)).
      trapezoidal_dt_s: the dt of the trapezoidal option, or None.
      grid_connected: whether S4 was closed.
      v: bus -> node voltages (V peak, phase-to-ground).
      line_i_from / line_i_to: line name -> current from the from-/to-bus into the line (A peak).
        Only in-service lines appear.
      line_i_series: line name -> series-branch current, from-bus to to-bus (A peak).
      trafo_i_hv / trafo_i_lv: transformer name -> current from the HV / LV bus into the
        transformer terminal (A peak; HV values are line currents of the delta for Dyn1).
      grid_i: grid source current into its bus (A peak; zeros when S4 is open).
      grid_emf_v: grid EMF (V peak; the source is absent when S4 is open).
      load_i: tuple aligned with net.loads, current from the bus into the load (A peak).
      shunt_i: (bus, phase index) -> current from the node into the extra shunt (A peak).
      injections: (bus, phase index) -> the caller's injected current (A peak, into the bus).
      nodes: node order of `ybus`, tuples (bus, phase index).
      ybus: the dense nodal admittance matrix (S) that was solved.
      used_lstsq: True if Y was singular (a node group with no ground path, e.g. the delta
        side bus with S4 open) and the minimum-norm least-squares solution was taken, which
        sets the undetermined zero-sequence voltage of that group to zero.
    """

    net: NetworkData
    omega_rad_s: float
    omega_elem_rad_s: float
    trapezoidal_dt_s: float | None
    grid_connected: bool
    v: dict[int, np.ndarray]
    line_i_from: dict[str, np.ndarray]
    line_i_to: dict[str, np.ndarray]
    line_i_series: dict[str, np.ndarray]
    trafo_i_hv: dict[str, np.ndarray]
    trafo_i_lv: dict[str, np.ndarray]
    grid_i: np.ndarray
    grid_emf_v: np.ndarray
    load_i: tuple[np.ndarray, ...]
    shunt_i: dict[tuple[int, int], complex]
    injections: dict[tuple[int, int], complex]
    nodes: tuple[tuple[int, int], ...]
    ybus: np.ndarray
    used_lstsq: bool
    power: PowerBalance = field(repr=False)

    def v_node(self, bus: int, phase: str | int) -> complex:
        """Node voltage (V peak) of `bus`, `phase`."""
        return complex(self.v[bus][phase_index(phase)])

    def v_seq(self, bus: int) -> np.ndarray:
        """[zero, positive, negative] sequence voltages of `bus` (V peak, phase-to-ground)."""
        return sequence_components(self.v[bus])

    def v_pos_pu(self, bus: int) -> complex:
        """Positive-sequence voltage of `bus` in per unit of v_base_kv sqrt(2/3) kV peak."""
        return complex(self.v_seq(bus)[1] / (self.net.v_base_kv(bus) * 1e3 * math.sqrt(2.0 / 3.0)))

    def element_currents_into_bus(self, bus: int) -> np.ndarray:
        """Sum of currents leaving `bus` into all its elements minus injections into it (A
        peak, per phase): KCL says this is zero. Built from element currents, not from Y."""
        out = np.zeros(3, dtype=complex)
        for ln in self.net.lines:
            if ln.name in self.line_i_from:
                if ln.from_bus == bus:
                    out += self.line_i_from[ln.name]
                if ln.to_bus == bus:
                    out += self.line_i_to[ln.name]
        for tr in self.net.transformers:
            if tr.hv_bus == bus:
                out += self.trafo_i_hv[tr.name]
            if tr.lv_bus == bus:
                out += self.trafo_i_lv[tr.name]
        for ld, i in zip(self.net.loads, self.load_i):
            if ld.bus == bus:
                out += i
        for (b, p), i in self.shunt_i.items():
            if b == bus:
                out[p] += i
        if self.net.grid.bus == bus:
            out -= self.grid_i
        for (b, p), i in self.injections.items():
            if b == bus:
                out[p] -= i
        return out


# ---------------------------------------------------------------- the solver


def _s3(v: np.ndarray, i: np.ndarray) -> complex:
    """Three-phase complex power (1/2) sum v conj(i) for peak phasors."""
    return complex(0.5 * np.sum(np.asarray(v) * np.conj(np.asarray(i))))


def solve_network(
    net: NetworkData,
    switches: Mapping[str, bool] | None = None,
    omega: float | None = None,
    current_injections: Mapping[tuple[int, str | int], complex] | None = None,
    extra_shunts_ohm: Mapping[tuple[int, str | int], float] | None = None,
    trapezoidal_dt_s: float | None = None,
) -> PhasorSolution:
    """Solve the sinusoidal steady state of `net` (dense Y-bus, np.linalg.solve).

    switches: name -> closed; only "S4" (grid source to its bus) acts, default closed. "S1"-"S3"
      (inverters) are accepted and ignored: model an inverter with `current_injections`.
    omega: angular frequency (rad/s) of the source; default 2 pi net.f_hz.
    current_injections: (bus, phase) -> current injected into that node (A peak phasor).
    extra_shunts_ohm: (bus, phase) -> resistance (ohm, > 0) from that node to ground.
    trapezoidal_dt_s: if given, every X = omega L becomes (2L/dt) tan(omega dt/2) and every
      B = omega C becomes (2C/dt) tan(omega dt/2): the trapezoidal rule's discrete steady state.
    """
    switches = dict(switches or {})
    for name in switches:
        if name not in KNOWN_SWITCHES:
            raise ValueError(f"unknown switch {name!r}; valid: {', '.join(KNOWN_SWITCHES)}")
    grid_on = bool(switches.get(GRID_SWITCH, True))

    omega_nom = 2.0 * math.pi * net.f_hz
    w = omega_nom if omega is None else float(omega)
    if trapezoidal_dt_s is not None:
        if not (trapezoidal_dt_s > 0.0 and w * trapezoidal_dt_s < math.pi):
            raise ValueError("trapezoidal_dt_s must be > 0 with omega dt < pi")
        w_el = trapezoidal_omega(w, trapezoidal_dt_s)
    else:
        w_el = w

    bus_ids = sorted(net.bus_indices())
    pos = {b: k for k, b in enumerate(bus_ids)}
    nodes = tuple((b, p) for b in bus_ids for p in range(3))
    n = len(nodes)

    def idx(bus: int) -> np.ndarray:
        if bus not in pos:
            raise ValueError(f"bus {bus} is not in the network; buses: {bus_ids}")
        return 3 * pos[bus] + np.arange(3)

    ybus = np.zeros((n, n), dtype=complex)
    rhs = np.zeros(n, dtype=complex)

    def stamp(rows: np.ndarray, cols: np.ndarray, block: np.ndarray) -> None:
        ybus[np.ix_(rows, cols)] += block

    # lines: nominal pi
    active_lines = [ln for ln in net.lines if ln.in_service]
    line_par = {}
    for ln in active_lines:
        zs = line_series_z(ln, w_el)
        ys = np.linalg.inv(zs)
        ysh = line_half_shunt_y(ln, w_el)
        f, t = idx(ln.from_bus), idx(ln.to_bus)
        stamp(f, f, ys + ysh)
        stamp(t, t, ys + ysh)
        stamp(f, t, -ys)
        stamp(t, f, -ys)
        line_par[ln.name] = (zs, ys, ysh)

    # transformers: current out of the LV internal EMF i_p = y (u_p/n - V_Lp), HV draws A^T i / n
    trafo_par = {}
    for tr in net.transformers:
        amat, ratio = transformer_coupling(tr)
        z = transformer_lv_z(tr, omega_nom, w_el)
        y = 1.0 / z
        h, lv = idx(tr.hv_bus), idx(tr.lv_bus)
        stamp(lv, lv, y * np.eye(3))
        stamp(lv, h, -y / ratio * amat)
        stamp(h, lv, -y / ratio * amat.T)
        stamp(h, h, y / ratio**2 * amat.T @ amat)
        trafo_par[tr.name] = (amat, ratio, z)

    # loads
    load_ys = []
    for ld in net.loads:
        yl = load_y(ld.p_mw, ld.q_mvar, ld.v_rated_kv, omega_nom, w_el)
        load_ys.append(yl)
        stamp(idx(ld.bus), idx(ld.bus), yl * np.eye(3))

    # extra shunts
    shunts: dict[tuple[int, int], float] = {}
    for (b, p), r in (extra_shunts_ohm or {}).items():
        if not r > 0.0:
            raise ValueError(f"extra shunt at {(b, p)!r} must have resistance > 0 ohm, got {r!r}")
        key = (int(b), phase_index(p))
        # two shunts on one node combine in parallel
        shunts[key] = float(r) if key not in shunts else 1.0 / (1.0 / shunts[key] + 1.0 / r)
        k = idx(key[0])[key[1]]
        ybus[k, k] += 1.0 / r

    # grid source (Norton form)
    emf = grid_emf(net)
    zg = grid_z(net, omega_nom, w_el)
    if grid_on:
        g = idx(net.grid.bus)
        stamp(g, g, np.eye(3) / zg)
        rhs[g] += emf / zg

    # injections
    inj: dict[tuple[int, int], complex] = {}
    for (b, p), i in (current_injections or {}).items():
        key = (int(b), phase_index(p))
        inj[key] = inj.get(key, 0j) + complex(i)
        rhs[idx(key[0])[key[1]]] += complex(i)

    # solve
    sv = np.linalg.svd(ybus, compute_uv=False)
    used_lstsq = bool(sv[-1] <= 1e-13 * sv[0])
    if used_lstsq:
        vvec = np.linalg.lstsq(ybus, rhs, rcond=1e-12)[0]
    else:
        vvec = np.linalg.solve(ybus, rhs)
    v = {b: vvec[idx(b)].copy() for b in bus_ids}

    # element currents, each from its own element equation
    line_i_from, line_i_to, line_i_series = {}, {}, {}
    s_lines = 0j
    for ln in active_lines:
        zs, ys, ysh = line_par[ln.name]
        vf, vt = v[ln.from_bus], v[ln.to_bus]
        i_ser = ys @ (vf - vt)
        line_i_series[ln.name] = i_ser
        line_i_from[ln.name] = i_ser + ysh @ vf
        line_i_to[ln.name] = -i_ser + ysh @ vt
        s_lines += 0.5 * complex(i_ser @ zs @ np.conj(i_ser))
        s_lines += _s3(vf, ysh @ vf) + _s3(vt, ysh @ vt)

    trafo_i_hv, trafo_i_lv = {}, {}
    s_trafos = 0j
    for tr in net.transformers:
        amat, ratio, z = trafo_par[tr.name]
        u = amat @ v[tr.hv_bus]
        i_out = (u / ratio - v[tr.lv_bus]) / z
        trafo_i_lv[tr.name] = -i_out
        trafo_i_hv[tr.name] = amat.T @ i_out / ratio
        s_trafos += 0.5 * z * complex(np.sum(np.abs(i_out) ** 2))

    load_i = tuple(yl * v[ld.bus] for ld, yl in zip(net.loads, load_ys))
    s_loads = sum((_s3(v[ld.bus], i) for ld, i in zip(net.loads, load_i)), 0j)

    shunt_i = {key: complex(v[key[0]][key[1]] / r) for key, r in shunts.items()}
    s_shunts = sum((0.5 * v[key[0]][key[1]] * np.conj(i) for key, i in shunt_i.items()), 0j)

    if grid_on:
        grid_i = (emf - v[net.grid.bus]) / zg
    else:
        grid_i = np.zeros(3, dtype=complex)
    s_grid = _s3(v[net.grid.bus], grid_i)
    s_emf = _s3(emf, grid_i) if grid_on else 0j
    s_src_loss = 0.5 * zg * complex(np.sum(np.abs(grid_i) ** 2))
    s_inj = sum((0.5 * v[b][p] * np.conj(i) for (b, p), i in inj.items()), 0j)

    power = PowerBalance(
        grid_va=complex(s_grid),
        injections_va=complex(s_inj),
        loads_va=complex(s_loads),
        shunts_va=complex(s_shunts),
        line_losses_va=complex(s_lines),
        trafo_losses_va=complex(s_trafos),
        source_emf_va=complex(s_emf),
        source_loss_va=complex(s_src_loss),
    )
    return PhasorSolution(
        net=net,
        omega_rad_s=w,
        omega_elem_rad_s=w_el,
        trapezoidal_dt_s=trapezoidal_dt_s,
        grid_connected=grid_on,
        v=v,
        line_i_from=line_i_from,
        line_i_to=line_i_to,
        line_i_series=line_i_series,
        trafo_i_hv=trafo_i_hv,
        trafo_i_lv=trafo_i_lv,
        grid_i=grid_i,
        grid_emf_v=emf,
        load_i=load_i,
        shunt_i=shunt_i,
        injections=inj,
        nodes=nodes,
        ybus=ybus,
        used_lstsq=used_lstsq,
        power=power,
    )


def load_power_at_rated(net: NetworkData) -> complex:
    """Sum of the loads' nominal P + jQ (VA) as given in the data (at their rated voltage)."""
    return complex(sum(ld.p_mw for ld in net.loads), sum(ld.q_mvar for ld in net.loads)) * 1e6
