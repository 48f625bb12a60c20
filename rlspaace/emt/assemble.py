"""Network data + inverter sites + switchable events -> EMT element table (SI units)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rlspaace.emt.elements import ElementTable
from rlspaace.errors import NetworkError
from rlspaace.network.data import NetworkData

#: Closed-switch resistance (ohm); PSCAD's breaker default is 0.005 ohm.
SWITCH_R_ON_OHM = 1e-3
#: Open-switch resistance (ohm): keeps the node pattern fixed and no node floating.
SWITCH_R_OFF_OHM = 1e6


@dataclass(frozen=True)
class InverterSite:
    """Where an averaged inverter sits and its power stage (per unit on its own base)."""

    name: str
    bus: int
    rating_mva: float
    switch: str
    v_lv_kv: float = 0.48
    l1_pu: float = 0.08
    r1_pu: float = 0.003
    c_pu: float = 0.074
    xfmr_x_pu: float = 0.06
    xfmr_r_pu: float = 0.005
    xfmr_connection: str = "YNyn0"

    def z_base_ohm(self) -> float:
        return (self.v_lv_kv * 1e3) ** 2 / (self.rating_mva * 1e6)


#: fault_type -> number of faulted phases
FAULT_TYPES = {"three_phase": 3, "single_line_to_ground": 1, "line_to_line": 2, "double_line_to_ground": 2}


def normalise_phases(fault_type: str, phases: str, who: str = "fault") -> str:
    """`phases` as sorted lower-case letters ("a", "bc", "abc"), checked against `fault_type`."""
    if fault_type not in FAULT_TYPES:
        raise NetworkError(f"{who}: fault_type {fault_type!r}, expected one of {', '.join(FAULT_TYPES)}")
    text = str(phases).lower()
    if not text or any(ch not in "abc" for ch in text) or len(set(text)) != len(text):
        raise NetworkError(f"{who}: phases {phases!r} must name distinct phases from 'a', 'b', 'c' (e.g. 'bc')")
    need = FAULT_TYPES[fault_type]
    if len(text) != need:
        raise NetworkError(f"{who}: a {fault_type} fault needs {need} phase(s), got {phases!r}")
    return "".join(sorted(text))


def fault_conductance(fault_type: str, phases: str, resistance_ohm: float, who: str = "fault") -> np.ndarray:
    """3x3 conductance (S) of a closed fault seen from the bus to ground, i = G v_bus.

    three_phase / single_line_to_ground / double_line_to_ground: every faulted phase to
    ground through its own `resistance_ohm` (for DLG: R_f in each phase, no common earth
    resistance); line_to_line: the two phases joined through one `resistance_ohm`, no ground.
    """
    ph = normalise_phases(fault_type, phases, who)
    if not (resistance_ohm > 0 and math.isfinite(resistance_ohm)):
        raise NetworkError(f"{who}: resistance_ohm must be > 0 and finite, got {resistance_ohm}")
    g = np.zeros((3, 3))
    idx = ["abc".index(p) for p in ph]
    if fault_type == "line_to_line":
        x, y = idx
        g[x, x] = g[y, y] = 1.0 / resistance_ohm
        g[x, y] = g[y, x] = -1.0 / resistance_ohm
    else:
        for k in idx:
            g[k, k] = 1.0 / resistance_ohm
    return g


@dataclass(frozen=True)
class FaultShunt:
    """A switched fault at a bus (starts open); see `fault_conductance` for the kinds."""

    name: str
    bus: int
    fault_type: str
    phases: str
    resistance_ohm: float

    def stamp(self, t: ElementTable, asm: Assembly, n3: np.ndarray, gid: int, omega: float) -> None:
        """Add this fault to the element table as switch group `gid` at bus nodes `n3`."""
        g = fault_conductance(self.fault_type, self.phases, self.resistance_ohm, who=f"fault {self.name}")
        asm.faults[self.name] = FaultShunt(
            self.name,
            self.bus,
            self.fault_type,
            normalise_phases(self.fault_type, self.phases),
            float(self.resistance_ohm),
        )
        asm.element_of[self.name] = t.add_conductance(self.name, n3, None, g, None, gid)

    def refresh(self, plant) -> None:
        """Set this fault's values on a plant assembled with a fault of this name (a cached one)."""
        plant.set_fault(self.name, self.fault_type, self.phases, self.resistance_ohm)


@dataclass(frozen=True)
class SwitchedLoad:
    """A switched constant-impedance grounded-wye load (starts open).

    Draws p_mw and q_mvar (three-phase) at the bus's base voltage: Q > 0 inductive (G
    parallel L), Q < 0 capacitive (G parallel C), Q = 0 resistive. A resistive load is the
    switched conductance itself (to ground, open exactly 0 S). With Q it is a switch
    conductance (closed 1/SWITCH_R_ON_OHM, open exactly 0 S) to an internal node `name.n`
    with G and L or C from that node to ground (an inductor cannot be switched directly);
    that closed switch adds SWITCH_R_ON_OHM in series, as every switch here does.
    """

    name: str
    bus: int
    p_mw: float
    q_mvar: float

    def stamp(self, t: ElementTable, asm: Assembly, n3: np.ndarray, gid: int, omega: float) -> None:
        """Add this load to the element table as switch group `gid` at bus nodes `n3`."""
        v_kv = asm.bus_v_base_kv[self.bus]
        g, l_h, c_f = load_admittance_parts(self.p_mw, self.q_mvar, v_kv, omega, f"switched load {self.name}")
        if self.q_mvar == 0.0:
            # resistive: the conductance itself is the switched element (no internal node,
            # no series switch resistance), exactly as a three-phase shunt to ground
            sw = t.add_conductance(self.name, n3, None, g * np.eye(3), None, gid)
            asm.element_of[self.name] = sw
            asm.switched_loads[self.name] = SwitchedLoadParts(self.bus, v_kv, sw, sw, -1, -1)
            return
        inner = t.add_node3(f"{self.name}.n")
        sw = t.add_conductance(self.name, n3, inner, np.eye(3) / SWITCH_R_ON_OHM, None, gid)  # open: exactly 0 S
        ge = t.add_conductance(f"{self.name}.G", inner, None, g * np.eye(3))
        le = ce = -1
        if l_h is not None:
            le = t.add_shunt_rl(f"{self.name}.L", inner, np.zeros((3, 3)), l_h * np.eye(3))
        else:
            ce = t.add_shunt_c(f"{self.name}.C", inner, c_f * np.eye(3))
        asm.element_of[self.name] = sw
        asm.switched_loads[self.name] = SwitchedLoadParts(self.bus, v_kv, sw, ge, le, ce)

    def refresh(self, plant) -> None:
        """Set this load's values on a plant assembled with a load of this name (a cached one)."""
        plant.set_switched_load(self.name, self.p_mw, self.q_mvar)


@dataclass(frozen=True)
class SwitchedLoadParts:
    """Element indices of an assembled SwitchedLoad; l_element / c_element is -1 if absent.

    Three kinds, fixed at assembly (Plant.set_switched_load changes values only): resistive
    (Q = 0: the switched conductance is the load, g_element == switch_element), inductive
    (Q > 0: switch, internal node, G and L) and capacitive (Q < 0: switch, node, G and C).
    """

    @property
    def resistive(self) -> bool:
        return self.g_element == self.switch_element

    bus: int
    v_base_kv: float
    switch_element: int
    g_element: int
    l_element: int
    c_element: int


def load_admittance_parts(p_mw: float, q_mvar: float, v_ll_kv: float, omega: float, who: str):
    """(G S, L H or None, C F) per phase of a grounded-wye load drawing P, Q at v_ll_kv."""
    if not (p_mw >= 0 and math.isfinite(p_mw) and math.isfinite(q_mvar)):
        raise NetworkError(f"{who}: p_mw must be >= 0 and q_mvar finite, got {p_mw} MW, {q_mvar} Mvar")
    if p_mw == 0 and q_mvar == 0:
        raise NetworkError(f"{who}: p_mw and q_mvar are both 0: no load")
    v2 = (v_ll_kv * 1e3) ** 2
    g = p_mw * 1e6 / v2
    l_h = v2 / (q_mvar * 1e6 * omega) if q_mvar > 0 else None
    c_f = -q_mvar * 1e6 / (v2 * omega) if q_mvar < 0 else 0.0
    return g, l_h, c_f


@dataclass
class Assembly:
    table: ElementTable
    bus_nodes: dict[int, np.ndarray] = field(default_factory=dict)
    bus_v_base_kv: dict[int, float] = field(default_factory=dict)
    inverter_cap_nodes: dict[str, np.ndarray] = field(default_factory=dict)
    inverter_hv_nodes: dict[str, np.ndarray] = field(default_factory=dict)
    converter_element: dict[str, int] = field(default_factory=dict)
    grid_element: int = -1
    grid_emf_peak_v: float = 0.0
    grid_angle_rad: float = 0.0
    groups: dict[str, int] = field(default_factory=dict)
    element_of: dict[str, int] = field(default_factory=dict)
    faults: dict[str, FaultShunt] = field(default_factory=dict)
    switched_loads: dict[str, SwitchedLoadParts] = field(default_factory=dict)


def _seq_to_phase(z1: float, z0: float) -> np.ndarray:
    zs = (z0 + 2.0 * z1) / 3.0
    zm = (z0 - z1) / 3.0
    return np.full((3, 3), zm) + np.eye(3) * (zs - zm)


def _turns_ratio(v_lv_kv: float, v_hv_kv: float, connection: str) -> float:
    """Winding ratio of the incidence in ElementTable.add_transformer: LV phase voltage per
    HV winding voltage (phase for YNyn0, line-to-line for the Dyn1 delta)."""
    if connection == "Dyn1":
        return (v_lv_kv / math.sqrt(3.0)) / v_hv_kv
    return v_lv_kv / v_hv_kv


def assemble(
    net: NetworkData,
    switches: dict[str, bool],
    sites: list[InverterSite],
    shunt_events: list[FaultShunt | SwitchedLoad] = (),
    grid_switch: str = "S4",
) -> Assembly:
    """Build the element table. `switches` maps the grid switch and the site switches -> closed;
    `shunt_events` are switched shunts (faults, loads: anything with `bus`, `name` and
    `stamp`), each its own switch group, open at start. The order of the elements is fixed:
    grid, lines, transformers, merged bus shunts, inverter sites, switched shunts."""
    w = 2.0 * math.pi * net.f_hz
    b = _Builder(net, switches, Assembly(table=ElementTable()))
    b.grid(grid_switch, w)
    c_bus = b.lines()
    b.transformers(w)
    b.bus_shunts(c_bus, w)
    for s in sites:
        b.site(s, w)
    for ev in shunt_events:
        b.switched_shunt(ev, w)
    return b.asm


class _Builder:
    """The steps of `assemble`, sharing the element table, the bus nodes and the switch groups."""

    def __init__(self, net: NetworkData, switches: dict[str, bool], asm: Assembly):
        self.net, self.switches, self.asm, self.t = net, switches, asm, asm.table
        self.known = net.bus_indices()
        for b in sorted(self.known):
            asm.bus_nodes[b] = self.t.add_node3(f"bus{b}")
            asm.bus_v_base_kv[b] = net.v_base_kv(b)

    def bus_nodes(self, bus: int, who: str) -> np.ndarray:
        if bus not in self.asm.bus_nodes:
            raise NetworkError(f"{who}: bus {bus} does not exist (buses {min(self.known)}..{max(self.known)})")
        return self.asm.bus_nodes[bus]

    def group(self, name: str) -> int:
        if name not in self.asm.groups:
            if name not in self.switches:
                raise NetworkError(f"switch {name!r} has no state; give it in `switches`")
            self.asm.groups[name] = self.t.add_group(name, self.switches[name])
        return self.asm.groups[name]

    def grid(self, grid_switch: str, w: float) -> None:
        """The grid: EMF behind R-L at its terminal, the grid switch between terminal and bus."""
        t, asm, gs = self.t, self.asm, self.net.grid
        z = gs.v_kv**2 / gs.sc_mva
        x = z / math.sqrt(1.0 + gs.r_over_x**2)
        term = t.add_node3("grid.t")
        asm.grid_element = t.add_source_rl("grid", term, gs.r_over_x * x * np.eye(3), x / w * np.eye(3))
        asm.grid_emf_peak_v = gs.v_pu * gs.v_kv * 1e3 * math.sqrt(2.0 / 3.0)
        asm.grid_angle_rad = math.radians(gs.angle_deg)
        asm.element_of[grid_switch] = t.add_conductance(
            grid_switch,
            term,
            self.bus_nodes(gs.bus, "grid"),
            np.eye(3) / SWITCH_R_ON_OHM,
            np.eye(3) / SWITCH_R_OFF_OHM,
            self.group(grid_switch),
        )

    def lines(self) -> dict[int, np.ndarray]:
        """Series R-L of every line in service; the half line capacitances per bus (merged later)."""
        c_bus = {b: np.zeros((3, 3)) for b in self.known}
        for ln in self.net.lines:
            if not ln.in_service:
                continue
            lt = ln.line_type
            if ln.length_km <= 0:
                raise NetworkError(f"{ln.name}: length_km must be > 0, got {ln.length_km}")
            r = _seq_to_phase(lt.r1_ohm_per_km, lt.r0_ohm_per_km) * ln.length_km
            l = _seq_to_phase(lt.l1_mh_per_km, lt.l0_mh_per_km) * 1e-3 * ln.length_km
            c = _seq_to_phase(lt.c1_nf_per_km, lt.c0_nf_per_km) * 1e-9 * ln.length_km
            a, b = self.bus_nodes(ln.from_bus, ln.name), self.bus_nodes(ln.to_bus, ln.name)
            self.asm.element_of[ln.name] = self.t.add_series_rl(ln.name, a, b, r, l)
            c_bus[ln.from_bus] += c / 2.0
            c_bus[ln.to_bus] += c / 2.0
        return c_bus

    def transformers(self, w: float) -> None:
        for tr in self.net.transformers:
            zb_lv = (tr.v_lv_kv * 1e3) ** 2 / (tr.rating_mva * 1e6)
            x_pu = math.sqrt(max(tr.z_pu**2 - tr.r_pu**2, 0.0))
            n = _turns_ratio(tr.v_lv_kv, tr.v_hv_kv, tr.connection)
            self.asm.element_of[tr.name] = self.t.add_transformer(
                tr.name,
                self.bus_nodes(tr.hv_bus, tr.name),
                self.bus_nodes(tr.lv_bus, tr.name),
                n,
                tr.r_pu * zb_lv,
                x_pu * zb_lv / w,
                tr.connection,
            )

    def bus_shunts(self, c_bus: dict[int, np.ndarray], w: float) -> None:
        """Shunts merged per bus: line capacitance, load conductance, load inverse inductance."""
        g_bus = {b: np.zeros((3, 3)) for b in self.known}
        gamma_bus = {b: np.zeros((3, 3)) for b in self.known}
        for ld in self.net.loads:
            v2 = (ld.v_rated_kv * 1e3) ** 2
            self.bus_nodes(ld.bus, f"load at bus {ld.bus}")
            if ld.p_mw < 0 or ld.q_mvar < 0:
                raise NetworkError(
                    f"load at bus {ld.bus}: P and Q must be >= 0 (constant impedance), "
                    f"got {ld.p_mw} MW, {ld.q_mvar} Mvar"
                )
            g_bus[ld.bus] += np.eye(3) * ld.p_mw * 1e6 / v2
            gamma_bus[ld.bus] += np.eye(3) * (ld.q_mvar * 1e6 / v2) * w  # 1/L = w / X
        t, asm = self.t, self.asm
        for b in sorted(self.known):
            n3 = asm.bus_nodes[b]
            if np.any(c_bus[b]):
                asm.element_of[f"C{b}"] = t.add_shunt_c(f"C{b}", n3, c_bus[b])
            if np.any(g_bus[b]):
                asm.element_of[f"GL{b}"] = t.add_conductance(f"GL{b}", n3, None, g_bus[b])
            if np.any(gamma_bus[b]):
                asm.element_of[f"LL{b}"] = t.add_shunt_rl(f"LL{b}", n3, np.zeros((3, 3)), np.linalg.inv(gamma_bus[b]))

    def site(self, s: InverterSite, w: float) -> None:
        """An inverter: converter R-L, filter capacitor, transformer, its switch to the bus."""
        t, asm = self.t, self.asm
        zb = s.z_base_ohm()
        for fld in ("rating_mva", "v_lv_kv", "l1_pu", "c_pu", "xfmr_x_pu"):
            if getattr(s, fld) <= 0:
                raise NetworkError(f"inverter {s.name}: {fld} must be > 0, got {getattr(s, fld)}")
        for fld in ("r1_pu", "xfmr_r_pu"):
            if getattr(s, fld) < 0:
                raise NetworkError(f"inverter {s.name}: {fld} must be >= 0, got {getattr(s, fld)}")
        cap = t.add_node3(f"{s.name}.cap")
        hv = t.add_node3(f"{s.name}.hv")
        asm.inverter_cap_nodes[s.name] = cap
        asm.inverter_hv_nodes[s.name] = hv
        asm.converter_element[s.name] = t.add_source_rl(
            f"{s.name}.L1", cap, s.r1_pu * zb * np.eye(3), s.l1_pu * zb / w * np.eye(3)
        )
        asm.element_of[f"{s.name}.Cf"] = t.add_shunt_c(f"{s.name}.Cf", cap, np.eye(3) * s.c_pu / (w * zb))
        self.bus_nodes(s.bus, f"inverter {s.name}")
        n = _turns_ratio(s.v_lv_kv, self.net.v_base_kv(s.bus), s.xfmr_connection)
        asm.element_of[f"{s.name}.T"] = t.add_transformer(
            f"{s.name}.T", hv, cap, n, s.xfmr_r_pu * zb, s.xfmr_x_pu * zb / w, s.xfmr_connection
        )
        asm.element_of[s.switch] = t.add_conductance(
            s.switch,
            hv,
            asm.bus_nodes[s.bus],
            np.eye(3) / SWITCH_R_ON_OHM,
            np.eye(3) / SWITCH_R_OFF_OHM,
            self.group(s.switch),
        )

    def switched_shunt(self, ev, w: float) -> None:
        """A switched shunt, its own switch group (open), stamped by the shunt itself."""
        n3 = self.bus_nodes(ev.bus, ev.name)
        if ev.name in self.asm.groups or ev.name in self.asm.element_of:
            raise NetworkError(f"switched shunt {ev.name!r}: the name is already used")
        gid = self.t.add_group(ev.name, False)
        self.asm.groups[ev.name] = gid
        ev.stamp(self.t, self.asm, n3, gid, w)
