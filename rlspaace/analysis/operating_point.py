"""The initial operating point of a plant and its feasibility verdict.

`operating_point(plant)` reads the discrete steady state the EMT starts from
(`Plant.steady_phasors`, solved without applying any limit) and reports every bus's
positive-sequence voltage and every inverter's powers, current and modulation;
`feasibility` says whether that start saturates a limiter or puts a PCC outside the
normal voltage band. Phasors are peak, cosine reference; angles are relative to the grid
EMF's phase a. Powers are three-phase, per unit of the inverter's rating, positive when
the inverter generates (delivers into the network).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

from rlspaace.emt.steady_state import limit_checks, positive_sequence

if TYPE_CHECKING:
    from rlspaace.emt.plant import Plant

#: Normal PCC voltage band (pu of the bus base). +-10 % is the supply-voltage band of
#: EN 50160 and the upper edge of IEEE 1547-2018's continuous-operation range (1.10 pu);
#: outside it a real inverter would ride through or trip, so the start is not a normal
#: operating point even if no limiter acts.
PCC_BAND_PU = (0.9, 1.1)
#: A modulation index or current within this fraction below its limit is warned about:
#: the start is steady, but the first set-point step overshoots (the baseline overshoots
#: Case 1's step by ~57 %) and the disturbances of Cases 3-4 move the converter voltage by
#: several per cent, so less headroom than this saturates the limiter at the first event.
LIMIT_MARGIN = 0.05

LEVELS = ("warning", "infeasible")


@dataclass(frozen=True)
class BusPoint:
    """Positive-sequence voltage of one bus at the start."""

    bus: int
    name: str
    v_base_kv: float  # line-to-line rms base
    v_pu: float  # magnitude, pu of v_base_kv
    angle_deg: float


@dataclass(frozen=True)
class InverterPoint:
    """One inverter at the start; powers and current per unit of its rating."""

    name: str
    bus: int
    mode: str
    rating_mva: float
    p_pcc_pu: float  # delivered into the MV bus through the site switch (the PCC side)
    q_pcc_pu: float
    p_conv_pu: float  # delivered by the converter EMF (the converter side, before L1 and C)
    q_conv_pu: float
    current_pu: float  # |converter current|, positive sequence
    current_limit_pu: float
    modulation_index: float  # |e_conv| / (v_dc/2), peak phase voltage
    modulation_limit: float
    modulation_ratio: float  # modulation_index / modulation_limit: 1 is the limiter's edge
    v_pcc_pu: float  # voltage of the MV bus of its site, pu of the bus base
    tracked: str  # the set point the supplementary controller shapes
    setpoint_pu: float  # its value at the start


@dataclass(frozen=True)
class OperatingPoint:
    f_hz: float
    dt_s: float
    buses: tuple[BusPoint, ...]
    inverters: tuple[InverterPoint, ...]


@dataclass(frozen=True)
class Finding:
    """One problem of the start: level "warning" or "infeasible" (no steady start exists)."""

    level: str
    inverter: str
    quantity: str  # "modulation", "current" or "pcc_voltage"
    value: float
    limit: float
    message: str


def _power_pu(v3: np.ndarray, i3: np.ndarray, rating_mva: float) -> complex:
    """Three-phase complex power (1/2) sum V conj(I) of peak phasors, pu of rating_mva."""
    return complex(0.5 * np.sum(v3 * np.conj(i3))) / (rating_mva * 1e6)


def operating_point(plant: Plant, group_closed: np.ndarray | None = None) -> OperatingPoint:
    """The start of `plant` with the given (default: initial) switch states; never raises
    for saturation (NetworkError if the network itself has no steady state)."""
    sp = plant.steady_phasors(group_closed)
    asm = plant.asm
    v = sp.v_node_v
    bus_v1 = {}
    buses = []
    for b in sorted(asm.bus_nodes):
        v1 = positive_sequence(v[asm.bus_nodes[b]]) / (asm.bus_v_base_kv[b] * 1e3 * math.sqrt(2.0 / 3.0))
        bus_v1[b] = v1
        buses.append(
            BusPoint(
                bus=int(b),
                name=f"bus{b}",
                v_base_kv=float(asm.bus_v_base_kv[b]),
                v_pu=float(abs(v1)),
                angle_deg=float(math.degrees(math.atan2(v1.imag, v1.real))),
            )
        )
    invs = []
    for k, s in enumerate(plant.inverters):
        site, c = s.site, s.control
        sw = asm.element_of[site.switch]  # current from the site's HV node into the bus
        s_pcc = _power_pu(v[asm.bus_nodes[site.bus]], sp.i_el_a[sw], site.rating_mva)
        conv = int(plant.inv_conv[k])  # current from the converter EMF into the filter node
        s_conv = _power_pu(sp.e_el_v[conv], sp.i_el_a[conv], site.rating_mva)
        m = plant.modulation_index(k, sp.e_dq_pu[k])
        invs.append(
            InverterPoint(
                name=site.name,
                bus=int(site.bus),
                mode=c.mode,
                rating_mva=float(site.rating_mva),
                p_pcc_pu=s_pcc.real,
                q_pcc_pu=s_pcc.imag,
                p_conv_pu=s_conv.real,
                q_conv_pu=s_conv.imag,
                current_pu=float(abs(sp.i_dq_pu[k])),
                current_limit_pu=float(c.current_limit_pu),
                modulation_index=float(m),
                modulation_limit=float(c.modulation_limit),
                modulation_ratio=float(m / c.modulation_limit),
                v_pcc_pu=float(abs(bus_v1[site.bus])),
                tracked=c.tracked,
                setpoint_pu=float(getattr(c, f"{c.tracked}_pu")),
            )
        )
    # 12 digits: omega0 = 2 pi f does not round-trip to the f_hz the plant was built with
    f_hz = float(f"{plant.omega0 / (2.0 * math.pi):.12g}")
    return OperatingPoint(f_hz=f_hz, dt_s=plant.dt_s, buses=tuple(buses), inverters=tuple(invs))


def feasibility(op: OperatingPoint, plant: Plant, at: str = "at the start") -> list[Finding]:
    """Findings of the start, infeasible ones first: modulation or current above its limit
    (infeasible; Plant.initial_state refuses with the same message), within LIMIT_MARGIN
    of it (warning), PCC voltage outside PCC_BAND_PU (warning). `at` names the operating
    point in the messages (rlspaace.sim.targets checks the points a scenario commands)."""
    controls = {s.site.name: s.control for s in plant.inverters}
    out: list[Finding] = []
    lo, hi = PCC_BAND_PU
    for ip in op.inverters:
        for chk in limit_checks(
            ip.name,
            ip.current_pu,
            ip.current_limit_pu,
            ip.modulation_index,
            ip.modulation_limit,
            controls[ip.name].v_dc_kv,
        ):
            if chk.exceeded:
                level = "infeasible"
            elif chk.value >= (1.0 - LIMIT_MARGIN) * chk.limit:
                level = "warning"
            else:
                continue
            out.append(Finding(level, ip.name, chk.quantity, chk.value, chk.limit, chk.message(at)))
        if not lo <= ip.v_pcc_pu <= hi:
            edge = hi if ip.v_pcc_pu > hi else lo
            side = "above" if edge == hi else "below"
            c = controls[ip.name]
            why = (
                f" (it forms this voltage: v_d_pu {c.v_d_pu:g}, v_q_pu {c.v_q_pu:g})"
                if c.mode == "grid_forming"
                else ""
            )
            out.append(
                Finding(
                    "warning",
                    ip.name,
                    "pcc_voltage",
                    ip.v_pcc_pu,
                    edge,
                    f"inverter {ip.name}: PCC voltage (bus {ip.bus}) {at} {ip.v_pcc_pu:.3f} pu, "
                    f"{side} the {lo:g}-{hi:g} pu band{why}",
                )
            )
    return sorted(out, key=lambda f: -LEVELS.index(f.level))


def check_start(plant: Plant, at: str = "at the start") -> list[Finding]:
    """feasibility(operating_point(plant), plant, at): the start's findings in one call."""
    return feasibility(operating_point(plant), plant, at)


def verdict(findings: list[Finding]) -> str:
    """ "infeasible", "warning" or "ok": the worst level among `findings`."""
    levels = {f.level for f in findings}
    return next((lv for lv in reversed(LEVELS) if lv in levels), "ok")


def as_dict(op: OperatingPoint, findings: list[Finding]) -> dict:
    """JSON-ready dict (plain floats, ints, strings) of the operating point and its verdict."""
    return {
        "f_hz": float(op.f_hz),
        "dt_s": float(op.dt_s),
        "buses": [asdict(b) for b in op.buses],
        "inverters": [asdict(i) for i in op.inverters],
        "verdict": verdict(findings),
        "findings": [asdict(f) for f in findings],
        "pcc_band_pu": list(PCC_BAND_PU),
        "limit_margin": LIMIT_MARGIN,
    }


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    """Right-aligned columns, the first left-aligned."""
    cols = [header] + rows
    w = [max(len(r[j]) for r in cols) for j in range(len(header))]
    fmt = lambda r: "  ".join(c.ljust(w[j]) if j == 0 else c.rjust(w[j]) for j, c in enumerate(r))  # noqa: E731
    return [fmt(header), fmt(["-" * x for x in w])] + [fmt(r) for r in rows]


def format_text(op: OperatingPoint, findings: list[Finding]) -> str:
    """Aligned tables of the buses, the inverters and the verdict, for a terminal."""
    lines = [
        f"Initial operating point (discrete steady state at t = 0, {op.f_hz:g} Hz, dt {op.dt_s:g} s)",
        "",
        "Buses (positive sequence; angle relative to the grid EMF)",
    ]
    lines += _table(
        ["bus", "base kV", "|V| pu", "angle deg"],
        [[b.name, f"{b.v_base_kv:.2f}", f"{b.v_pu:.4f}", f"{b.angle_deg:.3f}"] for b in op.buses],
    )
    lines += ["", "Inverters (pu of rating, generation positive; PCC = MV bus side, conv = converter EMF)"]
    if op.inverters:
        lines += _table(
            [
                "inverter",
                "bus",
                "mode",
                "P pcc",
                "Q pcc",
                "P conv",
                "Q conv",
                "|i| pu",
                "i limit",
                "m",
                "m limit",
                "m/limit",
                "V pcc pu",
                "set point",
            ],
            [
                [
                    i.name,
                    str(i.bus),
                    i.mode,
                    f"{i.p_pcc_pu:.4f}",
                    f"{i.q_pcc_pu:.4f}",
                    f"{i.p_conv_pu:.4f}",
                    f"{i.q_conv_pu:.4f}",
                    f"{i.current_pu:.4f}",
                    f"{i.current_limit_pu:g}",
                    f"{i.modulation_index:.4f}",
                    f"{i.modulation_limit:g}",
                    f"{i.modulation_ratio:.4f}",
                    f"{i.v_pcc_pu:.4f}",
                    f"{i.tracked} = {i.setpoint_pu:g}",
                ]
                for i in op.inverters
            ],
        )
    else:
        lines.append("(none)")
    v = verdict(findings)
    lines += [
        "",
        f"Feasibility: {v}"
        + (
            ""
            if findings
            else f" (no limit within {100 * LIMIT_MARGIN:g} %, every PCC within "
            f"{PCC_BAND_PU[0]:g}-{PCC_BAND_PU[1]:g} pu)"
        ),
    ]
    lines += [f"  {f.level.upper()}: {f.message}" for f in findings]
    return "\n".join(lines)
