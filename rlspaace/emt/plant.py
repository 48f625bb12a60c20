"""Build the numba arrays of a plant and its steady-state initial condition.

`build_plant` turns an element table (rlspaace.emt.assemble) and inverter settings
into the `Net` tuple the kernel reads (nodes renumbered by a block minimum-degree order
so the LU has no fill on a radial network) and `Plant.initial_state()` gives a `State` in
exact discrete steady state (rlspaace.emt.steady_state).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rlspaace.emt import inverter_control as ic
from rlspaace.emt.assemble import Assembly, InverterSite
from rlspaace.emt.elements import KIND_C, KIND_G, KIND_RL, companion
from rlspaace.emt.kernel import EMF_TABLE_STEPS, TRANSFORMER_PATTERN, Net, State, emf_table, rhs_from_history, stamp
from rlspaace.emt.simd import element_columns
from rlspaace.emt.sparse_lu import minimum_degree_order, symbolic
from rlspaace.emt.steady_state import (
    LimitCheck,
    SteadyPhasors,
    balanced,
    element_admittances,
    limit_checks,
    positive_sequence,
    solve_phasors,
)
from rlspaace.errors import NetworkError, UserError

TRACKED = ("i_d", "i_q", "v_d", "v_q")


@dataclass(frozen=True)
class InverterControl:
    """Primary-control settings of one averaged inverter (gains in per unit, SI time)."""

    mode: str = "grid_following"
    v_dc_kv: float = 1.2
    current_kp_pu: float = 0.1
    current_ki_pu_per_s: float = 100.0
    voltage_feedforward: bool = True
    decoupling: bool = True
    current_limit_pu: float = 1.2
    modulation_limit: float = 1.0
    pll_kp_rad_per_s_per_pu: float = 50.0
    pll_ki_rad_per_s2_per_pu: float = 2000.0
    pll_max_deviation_rad_s: float = 2.0 * math.pi * 10.0
    feedforward_filter_tau_s: float = 0.0
    voltage_kp_d_pu: float = 1.0
    voltage_ki_d_pu_per_s: float = 100.0
    voltage_kp_q_pu: float = 1.0
    voltage_ki_q_pu_per_s: float = 100.0
    i_d_pu: float = 0.0
    i_q_pu: float = 0.0
    v_d_pu: float = 1.0
    v_q_pu: float = 0.0
    tracked: str = "i_d"


@dataclass(frozen=True)
class PlantInverter:
    """One inverter of a plant: where it connects (site) and its primary control. The
    scenario's inverter model is rlspaace.scenario.inverters.InverterSpec; build translates."""

    site: InverterSite
    control: InverterControl


def _param_vector(site: InverterSite, c: InverterControl, omega0: float, dt_s: float) -> np.ndarray:
    p = np.zeros(ic.N_PAR)
    v_ll = site.v_lv_kv * 1e3
    p[ic.P_MODE] = ic.MODE_GRID_FOLLOWING if c.mode == "grid_following" else ic.MODE_GRID_FORMING
    p[ic.P_V_BASE_PEAK_V] = v_ll * math.sqrt(2.0 / 3.0)
    p[ic.P_I_BASE_PEAK_A] = math.sqrt(2.0) * site.rating_mva * 1e6 / (math.sqrt(3.0) * v_ll)
    p[ic.P_OMEGA0_RAD_S] = omega0
    p[ic.P_L1_PU] = site.l1_pu
    p[ic.P_C_PU] = site.c_pu
    p[ic.P_V_DC_V] = c.v_dc_kv * 1e3
    p[ic.P_M_MAX] = c.modulation_limit
    p[ic.P_KP_I] = c.current_kp_pu
    p[ic.P_KI_I] = c.current_ki_pu_per_s
    p[ic.P_FEEDFORWARD] = float(c.voltage_feedforward)
    p[ic.P_DECOUPLE] = float(c.decoupling)
    p[ic.P_I_LIMIT_PU] = c.current_limit_pu
    p[ic.P_KP_PLL] = c.pll_kp_rad_per_s_per_pu
    p[ic.P_KI_PLL] = c.pll_ki_rad_per_s2_per_pu
    p[ic.P_KP_VD] = c.voltage_kp_d_pu
    p[ic.P_KI_VD] = c.voltage_ki_d_pu_per_s
    p[ic.P_KP_VQ] = c.voltage_kp_q_pu
    p[ic.P_KI_VQ] = c.voltage_ki_q_pu_per_s
    p[ic.P_OMEGA_DEV_MAX] = c.pll_max_deviation_rad_s
    p[ic.P_FF_TAU_S] = c.feedforward_filter_tau_s
    # computed here once (Python's math.exp is the same libm exp the kernel would call)
    p[ic.P_FF_ALPHA] = 1.0 - math.exp(-dt_s / c.feedforward_filter_tau_s) if c.feedforward_filter_tau_s > 0 else 0.0
    return p


class Plant:
    """A built plant: kernel arrays, name maps and the steady-state initial condition."""

    def __init__(self, asm: Assembly, inverters: list[PlantInverter], dt_s: float, f_hz: float):
        if not dt_s > 0:
            raise UserError(f"dt_s must be > 0, got {dt_s}")
        self.dt_s = float(dt_s)
        self.omega0 = 2.0 * math.pi * f_hz
        self.asm = asm
        self.inverters = list(inverters)
        el = asm.table.freeze()
        self.el = el
        n = el.n_nodes
        if n % 3:
            raise NetworkError("node count is not a multiple of three")
        for spec in inverters:
            if spec.control.tracked not in TRACKED:
                raise UserError(
                    f"inverter {spec.site.name}: tracked variable {spec.control.tracked!r}, expected one of {TRACKED}"
                )
        # block (bus triple) minimum-degree order keeps the phases of a bus adjacent
        nb = n // 3
        bpat = np.eye(nb, dtype=bool)
        for e in range(el.n):
            blocks = {int(x) // 3 for x in el.nodes[e] if x >= 0}
            for a in blocks:
                for b in blocks:
                    bpat[a, b] = True
        self._check_connected(bpat)
        border = minimum_degree_order(bpat)
        order = np.concatenate([3 * border[:, None] + np.arange(3)[None, :]]).ravel()
        new_of_old = np.empty(n, dtype=np.int64)
        new_of_old[order] = np.arange(n)
        self.new_of_old = new_of_old
        gnd = n  # ground triple n, n+1, n+2
        nodes = np.empty_like(el.nodes)
        for e in range(el.n):
            for r in range(6):
                old = el.nodes[e, r]
                nodes[e, r] = new_of_old[old] if old >= 0 else gnd + (r % 3)
        eye = np.eye(3)
        simple = np.zeros(el.n, dtype=np.bool_)
        na = np.zeros(el.n, dtype=np.int64)
        nbk = np.zeros(el.n, dtype=np.int64)
        for e in range(el.n):
            k = el.incidence[e]
            contiguous = all(nodes[e, r] == nodes[e, 0] + r for r in range(3)) and all(
                nodes[e, 3 + r] == nodes[e, 3] + r for r in range(3)
            )
            if contiguous and np.array_equal(k[:, :3], eye) and np.array_equal(k[:, 3:], -eye):
                simple[e] = True
                na[e] = nodes[e, 0]
                nbk[e] = nodes[e, 3]
        y, hv, hi, hb = companion(el, self.dt_s)
        # fixed part of G (every element without a switch group); block pattern of G
        g_fixed = np.zeros((n, n))
        bpat_new = np.eye(nb, dtype=bool)
        for e in range(el.n):
            kyk = el.incidence[e].T @ y[e] @ el.incidence[e]
            live = [r for r in range(6) if nodes[e, r] < n and el.incidence[e, :, r].any()]
            for r in live:
                for c in live:
                    if el.group[e] < 0:
                        g_fixed[nodes[e, r], nodes[e, c]] += kyk[r, c]
                    bpat_new[nodes[e, r] // 3, nodes[e, c] // 3] = True
        lu = symbolic(bpat_new)
        self.lu_pattern = lu
        kinds = el.kind

        def diagonal(e):
            off = ~np.eye(3, dtype=bool)
            return not (y[e][off].any() or hv[e][off].any() or hi[e][off].any())

        rl_el = [e for e in range(el.n) if kinds[e] == KIND_RL and simple[e]]
        c_el = [e for e in range(el.n) if kinds[e] == KIND_C and simple[e]]
        gen_el = [e for e in range(el.n) if kinds[e] != KIND_G and not simple[e]]
        if any(kinds[e] == KIND_C for e in gen_el):
            raise NetworkError("a capacitor with general incidence is not supported")
        tr_el = [e for e in gen_el if self._transformer_like(e, nodes)]
        gen_el = [e for e in gen_el if e not in tr_el]
        for e in tr_el:
            na[e] = nodes[e, 0]
            nbk[e] = nodes[e, 3]
        g_el = [e for e in range(el.n) if kinds[e] == KIND_G]
        src_el = [asm.grid_element] + [asm.converter_element[s.site.name] for s in inverters]
        if not all(simple[e] for e in src_el):
            raise NetworkError("source elements must have simple incidence")
        src_amp = [asm.grid_emf_peak_v] + [0.0] * len(inverters)
        src_phase = [asm.grid_angle_rad] + [0.0] * len(inverters)
        if n + 3 >= 2**31:
            raise NetworkError(f"{n} nodes: the kernel's uint32 node indices hold fewer than 2**31")
        # uint32 indices: numba adds a negative-index fix-up (~3 instructions, and the array's
        # length kept live) to every access through a signed index; one through an index
        # zero-extended from uint32 is provably non-negative, so the step kernels have none
        as_i = lambda x: np.array(x, dtype=np.uint32)  # noqa: E731
        self.net = Net(
            n_nodes=n,
            nodes=nodes.astype(np.uint32),
            incidence=el.incidence.copy(),
            y=y,
            hv=hv,
            hi=hi,
            hb=hb,
            cols=element_columns(y, hv, hi),
            na=na.astype(np.uint32),
            nb=nbk.astype(np.uint32),
            rl_full=as_i([e for e in rl_el if not diagonal(e)]),
            rl_diag=as_i([e for e in rl_el if diagonal(e)]),
            c_full=as_i([e for e in c_el if not diagonal(e)]),
            c_diag=as_i([e for e in c_el if diagonal(e)]),
            tr_el=as_i(tr_el),
            gen_el=as_i(gen_el),
            g_on=el.g_on_s.copy(),
            g_off=el.g_off_s.copy(),
            group=el.group.copy(),
            g_el=as_i(g_el),
            g_fixed=g_fixed,
            l_ptr=as_i(lu.l_ptr),
            l_col=as_i(lu.l_col),
            u_ptr=as_i(lu.u_ptr),
            u_col=as_i(lu.u_col),
            src_el=as_i(src_el),
            src_amp=np.array(src_amp),
            src_phase=np.array(src_phase),
            # the grid EMF of the first steps, once per plant: the sin / cos it saves were half
            # the engine's libm time
            src_emf=emf_table(self.omega0, float(src_amp[0]), float(src_phase[0]), self.dt_s, EMF_TABLE_STEPS),
            emf_dt_s=self.dt_s,
            omega0=self.omega0,
        )
        self.inv_par = np.array([_param_vector(s.site, s.control, self.omega0, self.dt_s) for s in inverters]).reshape(
            -1, ic.N_PAR
        )
        self.inv_conv = np.array([asm.converter_element[s.site.name] for s in inverters], dtype=np.int64)
        self.inv_cap = np.array([new_of_old[asm.inverter_cap_nodes[s.site.name][0]] for s in inverters], dtype=np.int64)
        self.inv_pcc = np.array([new_of_old[asm.bus_nodes[s.site.bus]] for s in inverters], dtype=np.int64).reshape(
            -1, 3
        )
        # node voltage bounds for divergence detection: 10x the peak phase base of each node
        self.v_bound = np.empty(n)
        for old, name in enumerate(el.node_names):
            self.v_bound[new_of_old[old]] = 10.0 * self._node_base_peak_v(name)

    # -- helpers ---------------------------------------------------------------------------
    def _transformer_like(self, e: int, nodes: np.ndarray) -> bool:
        """Element e fits kernel._transformer: two contiguous node triples, K nonzero only
        within TRANSFORMER_PATTERN."""
        k = self.el.incidence[e]
        off = np.ones((3, 6), dtype=bool)
        for p, r in TRANSFORMER_PATTERN:
            off[p, r] = False
        contiguous = all(nodes[e, r] == nodes[e, 0] + r for r in range(3)) and all(
            nodes[e, 3 + r] == nodes[e, 3] + r for r in range(3)
        )
        return contiguous and not k[off].any()

    def _node_base_peak_v(self, name: str) -> float:
        base, _ = name.rsplit(".", 1)
        for s in self.inverters:
            if base == f"{s.site.name}.cap":
                return s.site.v_lv_kv * 1e3 * math.sqrt(2.0 / 3.0)
        return self.asm.grid_emf_peak_v  # the highest voltage in the system bounds the rest

    def _check_connected(self, bpat: np.ndarray) -> None:
        """Every block must reach a block with a shunt path to ground."""
        el = self.el
        grounded = set()
        for e in range(el.n):
            nd = el.nodes[e]
            if (nd < 0).any():
                grounded |= {int(x) // 3 for x in nd if x >= 0}
        seen = set(grounded)
        stack = list(grounded)
        while stack:
            a = stack.pop()
            for b in np.flatnonzero(bpat[a]):
                if b not in seen:
                    seen.add(int(b))
                    stack.append(int(b))
        floating = [el.node_names[3 * b].rsplit(".", 1)[0] for b in range(bpat.shape[0]) if b not in seen]
        if floating:
            raise NetworkError(f"floating network: {', '.join(floating)} have no path to ground")

    def node_index(self, name: str) -> int:
        """Kernel index of node `name` (e.g. 'bus5.a')."""
        return int(self.new_of_old[self.el.node_names.index(name)])

    def bus_node_indices(self, bus: int) -> np.ndarray:
        return self.new_of_old[self.asm.bus_nodes[bus]]

    # -- initial condition -----------------------------------------------------------------
    def steady_phasors(self, group_closed: np.ndarray | None = None, max_iter: int = 50) -> SteadyPhasors:
        """Phasor solution of the discrete steady state at t = 0 with the given (default:
        initial) switch states. Limits are not applied: see `start_limit_checks`."""
        el = self.el
        gc = el.group_closed.copy() if group_closed is None else np.asarray(group_closed, dtype=np.bool_)
        yph = element_admittances(el, gc, self.omega0, self.dt_s)
        e_ph = np.zeros((el.n, 3), dtype=complex)
        e_ph[self.asm.grid_element] = balanced(self.asm.grid_emf_peak_v * np.exp(1j * self.asm.grid_angle_rad))
        excluded = set(int(x) for x in self.inv_conv)
        cap_old = [self.asm.inverter_cap_nodes[s.site.name] for s in self.inverters]
        fixed: dict[int, complex] = {}
        theta0 = np.zeros(len(self.inverters))
        for k, s in enumerate(self.inverters):
            c = s.control
            if c.mode == "grid_forming":
                vb = self.inv_par[k, ic.P_V_BASE_PEAK_V]
                va = vb * complex(c.v_d_pu, c.v_q_pu)  # theta0 = 0 at t = 0
                for p, node in enumerate(cap_old[k]):
                    fixed[int(node)] = balanced(va)[p]
        inj: dict[int, complex] = {}
        for _ in range(max_iter):
            v, ybus, jsrc = solve_phasors(el, yph, e_ph, excluded, inj, fixed)
            new_inj: dict[int, complex] = {}
            for k, s in enumerate(self.inverters):
                c = s.control
                if c.mode != "grid_following":
                    continue
                v1 = positive_sequence(v[cap_old[k]])
                if abs(v1) < 1e-9:
                    raise NetworkError(
                        f"inverter {s.site.name}: no voltage at its terminals in steady state "
                        "(is its switch open with nothing to follow?)"
                    )
                theta0[k] = math.atan2(v1.imag, v1.real)
                ib = self.inv_par[k, ic.P_I_BASE_PEAK_A]
                ia = ib * complex(c.i_d_pu, c.i_q_pu) * np.exp(1j * theta0[k])
                for p, node in enumerate(cap_old[k]):
                    new_inj[int(node)] = balanced(ia)[p]
            delta = max([abs(new_inj[i] - inj.get(i, 0.0)) for i in new_inj] + [0.0])
            inj = new_inj
            if delta < 1e-9 * max(1.0, max([abs(x) for x in inj.values()] + [1.0])):
                break
        else:
            # the fixed point (current injections follow their PLL angle) diverges when an
            # injection turns its own terminal voltage too far: name the inverters and the cause
            gf = [
                (s.site.name, s.site.bus, s.site.rating_mva)
                for s in self.inverters
                if s.control.mode == "grid_following"
            ]
            raise NetworkError(
                f"steady-state initialisation did not converge in {max_iter} iterations: the grid-following "
                f"inverters {', '.join(f'{n} (bus {b}, {r:g} MVA)' for n, b, r in gf)} move their own terminal "
                "voltage too much for a steady start; lower their rating or initial current, or strengthen the "
                "network at their bus"
            )
        v, ybus, jsrc = solve_phasors(el, yph, e_ph, excluded, inj, fixed)
        # converter currents and EMFs
        for k, s in enumerate(self.inverters):
            cn = cap_old[k]
            if s.control.mode == "grid_following":
                i_c = np.array([inj[int(x)] for x in cn])
            else:
                i_c = (ybus[cn] @ v) - jsrc[cn]
                theta0[k] = 0.0
            e = self.inv_conv[k]
            e_ph[e] = v[cn] + np.linalg.inv(yph[e]) @ i_c
        i_ph = np.zeros((el.n, 3), dtype=complex)
        for e in range(el.n):
            u = el.incidence[e] @ np.where(el.nodes[e] >= 0, v[np.maximum(el.nodes[e], 0)], 0.0) + e_ph[e]
            i_ph[e] = yph[e] @ u
        n_inv = len(self.inverters)
        vdq, idq, edq = (np.zeros(n_inv, dtype=complex) for _ in range(3))
        for k in range(n_inv):
            vb, ib = self.inv_par[k, ic.P_V_BASE_PEAK_V], self.inv_par[k, ic.P_I_BASE_PEAK_A]
            rot = np.exp(-1j * theta0[k])
            e = self.inv_conv[k]
            vdq[k] = positive_sequence(v[cap_old[k]]) * rot / vb
            idq[k] = positive_sequence(i_ph[e]) * rot / ib
            edq[k] = positive_sequence(e_ph[e]) * rot / vb
        return SteadyPhasors(
            group_closed=gc,
            v_node_v=v,
            i_el_a=i_ph,
            e_el_v=e_ph,
            theta0_rad=theta0,
            v_dq_pu=vdq,
            i_dq_pu=idq,
            e_dq_pu=edq,
        )

    def modulation_index(self, k: int, e_pu: complex) -> float:
        """|e_conv| / (v_dc/2) of inverter k for a converter EMF e_pu (pu of its LV peak base)."""
        par = self.inv_par[k]
        return abs(e_pu) * par[ic.P_V_BASE_PEAK_V] / (0.5 * par[ic.P_V_DC_V])

    def start_limit_checks(self, sp: SteadyPhasors) -> list[LimitCheck]:
        """Modulation and current of every inverter at the start against their limits."""
        out: list[LimitCheck] = []
        for k, s in enumerate(self.inverters):
            c = s.control
            out += limit_checks(
                s.site.name,
                abs(sp.i_dq_pu[k]),
                c.current_limit_pu,
                self.modulation_index(k, sp.e_dq_pu[k]),
                c.modulation_limit,
                c.v_dc_kv,
            )
        return out

    def initial_state(self, group_closed: np.ndarray | None = None, max_iter: int = 50):
        """Discrete steady state at t = 0 with the given (default: initial) switch states.

        Raises UserError when the start needs a current or converter voltage beyond the
        primary control's limits: the limiter would act, so no steady-state start exists.
        """
        sp = self.steady_phasors(group_closed, max_iter)
        over = [chk for chk in self.start_limit_checks(sp) if chk.exceeded]
        if over:
            raise UserError("no steady-state start: " + "; ".join(chk.message() for chk in over))
        return self._state_of_phasors(sp)

    def _state_of_phasors(self, sp: SteadyPhasors):
        """Instantaneous values at t = 0 and controller states consistent with `sp`."""
        el, net = self.el, self.net
        n = el.n_nodes
        v, i_ph, e_ph = sp.v_node_v, sp.i_el_a, sp.e_el_v
        # phasors are peak, cosine reference: the value at t = 0 is the real part
        v0 = np.zeros(n + 3)
        v0[self.new_of_old] = v.real
        i0 = i_ph.real.copy()
        e0 = e_ph.real.copy()
        h1 = np.zeros((el.n, 3))
        for e in range(el.n):
            u0 = el.incidence[e] @ np.where(el.nodes[e] >= 0, v.real[np.maximum(el.nodes[e], 0)], 0.0) + e0[e]
            h1[e] = net.hv[e] @ u0 + net.hi[e] @ i0[e]
        # converter EMFs for step 1 and controller states consistent with them
        inv_st = np.zeros((len(self.inverters), ic.N_STATE))
        e_src = np.zeros((el.n, 3))
        step_phase = np.exp(1j * self.omega0 * self.dt_s)
        for k, s in enumerate(self.inverters):
            c = s.control
            par = self.inv_par[k]
            st = inv_st[k]
            e = self.inv_conv[k]
            e_src[e] = (e_ph[e] * step_phase).real
            vdq, idq, edq = sp.v_dq_pu[k], sp.i_dq_pu[k], sp.e_dq_pu[k]
            st[ic.S_THETA] = sp.theta0_rad[k] + self.omega0 * self.dt_s
            st[ic.S_OMEGA] = self.omega0
            st[ic.S_REF_ID], st[ic.S_REF_IQ] = c.i_d_pu, c.i_q_pu
            st[ic.S_REF_VD], st[ic.S_REF_VQ] = c.v_d_pu, c.v_q_pu
            st[ic.S_ID], st[ic.S_IQ] = idq.real, idq.imag
            st[ic.S_VD], st[ic.S_VQ] = vdq.real, vdq.imag
            st[ic.S_VFF_D], st[ic.S_VFF_Q] = vdq.real, vdq.imag
            x_l = par[ic.P_L1_PU]
            ff = float(c.voltage_feedforward)
            dec = float(c.decoupling)
            st[ic.S_X_ID] = edq.real - ff * vdq.real + dec * x_l * idq.imag
            st[ic.S_X_IQ] = edq.imag - ff * vdq.imag - dec * x_l * idq.real
            if c.mode == "grid_forming":
                st[ic.S_X_VD] = idq.real + dec * par[ic.P_C_PU] * vdq.imag
                st[ic.S_X_VQ] = idq.imag - dec * par[ic.P_C_PU] * vdq.real
        return self._state(v0, i0, h1, e_src, sp.group_closed, inv_st)

    def set_fault(self, name: str, fault_type: str, phases: str, resistance_ohm: float) -> None:
        """Make the switched fault `name` a `fault_type` fault of `phases` through resistance_ohm.

        Only its closed conductance changes, so a cached steady state (fault open) stays
        exact; the next switch event re-stamps the matrix with the new value.
        """
        if name not in self.asm.faults:
            raise UserError(f"set_fault: {name!r} is not a switched fault; faults: {sorted(self.asm.faults)}")
        from rlspaace.emt.assemble import FaultShunt, fault_conductance, normalise_phases

        g = fault_conductance(fault_type, phases, resistance_ohm, who=f"fault {name}")
        e = self.asm.element_of[name]
        self.net.g_on[e] = g
        self.el.g_on_s[e] = g
        old = self.asm.faults[name]
        self.asm.faults[name] = FaultShunt(
            name, old.bus, fault_type, normalise_phases(fault_type, phases), float(resistance_ohm)
        )

    def set_switched_load(self, name: str, p_mw: float, q_mvar: float) -> None:
        """Make the switched load `name` draw p_mw, q_mvar at its bus's base voltage.

        Updates the G, L or C element values, their trapezoidal companion coefficients
        (Y, Hv, Hi, Hb) and the fixed nodal matrix by the change of K^T Y K. The load must
        be open in any cached state: its internal node is then decoupled from the network
        (open switch = 0 S) with zero voltage, current and history, which the new values
        keep exact; the stale diagonal of that decoupled node in a cached factorisation does
        not change any solution, and the next switch event re-stamps and re-factorises.
        The kind (resistive Q = 0, inductive Q > 0, capacitive Q < 0) is fixed at assembly.
        """
        if name not in self.asm.switched_loads:
            raise UserError(
                f"set_switched_load: {name!r} is not a switched load; loads: {sorted(self.asm.switched_loads)}"
            )
        from rlspaace.emt.assemble import load_admittance_parts

        parts = self.asm.switched_loads[name]
        who = f"switched load {name}"
        g, l_h, c_f = load_admittance_parts(p_mw, q_mvar, parts.v_base_kv, self.omega0, who)
        kind = "resistive" if parts.resistive else "inductive" if parts.l_element >= 0 else "capacitive"
        new = "resistive" if q_mvar == 0.0 else "inductive" if q_mvar > 0 else "capacitive"
        if kind != new:
            raise UserError(f"{who}: was assembled {kind}; q_mvar {q_mvar} makes it {new}: rebuild the plant")
        eye = np.eye(3)
        if parts.resistive:  # the switched conductance itself: only its closed value changes
            self.net.g_on[parts.switch_element] = g * eye
            self.el.g_on_s[parts.switch_element] = g * eye
            return
        dt = self.dt_s
        e = parts.g_element
        self.el.g_on_s[e] = g * eye
        self.net.g_on[e] = g * eye
        self.net.y[e] = g * eye
        if parts.l_element >= 0:
            e = parts.l_element
            self.el.l_h[e] = l_h * eye
            y = eye / (2.0 * l_h / dt)  # R = 0: Y = (2L/dt)^-1, Hv = Y, Hi = Hb = Y 2L/dt = I
            self.net.hv[e] = y
            self.net.hi[e] = eye
            self.net.hb[e] = eye
            self.net.y[e] = y
        else:
            e = parts.c_element
            self.el.c_f[e] = c_f * eye
            y = 2.0 * c_f / dt * eye
            self.net.hv[e] = -y
            self.net.y[e] = y
        changed = [parts.g_element, max(parts.l_element, parts.c_element)]
        self._refresh_columns(changed)
        self._restamp_fixed(changed)

    def _refresh_columns(self, elements: list[int]) -> None:
        """Net.cols of `elements` after a change of their y, hv, hi."""
        net = self.net
        for e in elements:
            net.cols[e] = element_columns(net.y[e : e + 1], net.hv[e : e + 1], net.hi[e : e + 1])[0]

    def _restamp_fixed(self, elements: list[int]) -> None:
        """Rebuild g_fixed on the nodes only `elements` touch (a switched load's internal node)
        from their present companion Y, summed from zero in element order as __init__ does.

        An increment (g_fixed += K^T dY K) would carry the rounding of every value the
        cached plant held before, so tables would depend on which episodes a worker ran."""
        net = self.net
        n = net.n_nodes
        elements = sorted(elements)

        def live(e):
            return [r for r in range(6) if net.nodes[e, r] < n and net.incidence[e, :, r].any()]

        idx = sorted({int(net.nodes[e, r]) for e in elements for r in live(e)})
        others = [
            e
            for e in range(len(net.y))
            if e not in elements and self.el.group[e] < 0 and any(int(net.nodes[e, r]) in idx for r in live(e))
        ]
        if others:
            raise RuntimeError(f"switched-load nodes shared with fixed elements {others}: cannot restamp")
        net.g_fixed[np.ix_(idx, idx)] = 0.0
        for e in elements:
            kyk = net.incidence[e].T @ net.y[e] @ net.incidence[e]
            for r in live(e):
                for c in live(e):
                    net.g_fixed[net.nodes[e, r], net.nodes[e, c]] += kyk[r, c]

    def rest_state(self, group_closed: np.ndarray | None = None):
        """All currents and voltages zero at t = 0, sources at their t = 0 values.

        For step-response checks: a source of value V at t = 0 acts as a step applied at
        t = 0- (the first trapezoidal interval sees V on both ends).
        """
        el, net = self.el, self.net
        n = el.n_nodes
        gc = el.group_closed.copy() if group_closed is None else np.asarray(group_closed, dtype=np.bool_)
        e_src = np.zeros((el.n, 3))
        for s_i, e in enumerate(net.src_el):
            amp = net.src_amp[s_i]
            if amp != 0.0:
                e_src[e] = [amp * math.cos(net.src_phase[s_i] - p * 2.0 * math.pi / 3.0) for p in range(3)]
        h1 = np.zeros((el.n, 3))
        for e in range(el.n):
            h1[e] = net.hv[e] @ e_src[e]  # u_0 = e_src (all node voltages zero), i_0 = 0
        inv_st = np.zeros((len(self.inverters), ic.N_STATE))
        for k in range(len(self.inverters)):
            inv_st[k, ic.S_OMEGA] = self.omega0
        return self._state(np.zeros(n + 3), np.zeros((el.n, 3)), h1, e_src, gc, inv_st)

    def _state(self, v, i_el, h_el, e_src, group_closed, inv_st):
        """A State with work arrays allocated, the matrix factorised and rhs from the histories."""
        net = self.net
        n = net.n_nodes
        st = State(
            v=v,
            i_el=i_el,
            h_el=h_el,
            e_src=e_src,
            rhs=np.zeros(n + 3),
            group_closed=group_closed.copy(),
            g_work=np.zeros((n, n)),
            lu_work=np.zeros((n, n)),
            l_val=np.zeros((len(net.l_col), 3, 4)),  # blocks by columns (sparse_lu.factor)
            u_val=np.zeros((len(net.u_col), 3, 4)),
            d_inv=np.zeros((n // 3, 3, 4)),
            inv_st=inv_st,
            step=np.zeros(1, dtype=np.int64),
        )
        bad = stamp(net, st)
        if bad >= 0:
            raise NetworkError(f"singular network matrix at node {self._node_name(bad)}")
        rhs_from_history(net, st)
        return st

    def _node_name(self, new_index: int) -> str:
        old = int(np.flatnonzero(self.new_of_old == new_index)[0])
        return self.el.node_names[old]
