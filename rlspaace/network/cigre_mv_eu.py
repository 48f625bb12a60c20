"""CIGRE MV benchmark, European version (110 kV / 20 kV, 50 Hz), as data.

Source: CIGRE Task Force C6.04.02, "Benchmark Systems for Network Integration of Renewable
and Distributed Energy Resources", Technical Brochure 575 (2014), medium-voltage network,
transcribed by hand; the same brochure data is in pandapower's `create_cigre_network_mv`,
against which the values were checked (and which tests/network compares in a power flow).
The package never imports pandapower.

From the brochure:

* 15 buses: bus 0 at 110 kV, buses 1-14 at 20 kV; feeder 1 (buses 1-11, cables) and
  feeder 2 (buses 12-14, overhead lines), each from its own 25 MVA 110/20 kV transformer;
* lines (positive sequence, 50 Hz): cable R 0.501, X 0.716 ohm/km, C 151.1749 nF/km;
  overhead R 0.510, X 0.366 ohm/km, C 10.09679 nF/km; topology and km in `TOPOLOGY`;
* transformers: 25 MVA, 110/20 kV, X 12 %, R 0.16 % on their rating (|z| 12.00107 %),
  30 degree shift (LV lags HV);
* loads: residential and commercial/industrial apparent power and power factor per bus
  (`_LOADS`), all lagging (inductive);
* grid: 110 kV, 1.03 pu, 5000 MVA short-circuit level, R/X 0.1.

Assumed (not in this model's source, or a modelling choice):

* cable zero sequence R0 0.817, X0 1.598 ohm/km (brochure's cable), C0 = C1 (individually
  screened cores); overhead zero sequence R0 = R1 + 3 pi^2 f 1e-4 ohm/km (Carson earth
  return at 50 Hz, 0.658 ohm/km), X0 = 3 X1, C0 = 0.6 C1 (typical MV line without earth
  wire). Only unbalanced faults to ground see these;
* transformers Dyn1 (HV delta, LV grounded wye, LV lags by 30 degrees: the brochure's
  shift), magnetising branch neglected;
* loads constant impedance, grounded wye, R parallel L at 20 kV;
* switches: the feeder tie lines 6-7, 11-4 and 14-8 (the brochure's S2, S3, S1) open,
  radial operation, each tie line disconnected at both ends (pandapower's version opens
  one end only, so its tie cables stay energised and their charging, up to 2.5e-4 pu of
  voltage at bus 11, differs from this model). The brochure's tie switch names are NOT this package's switch names:
  here, as in the paper, S1-S3 connect inverters and S4 the grid;
* inverter sites: the paper's (IBR1 bus 1 6 MVA via S1, IBR2 bus 5 1 MVA via S2, IBR3 bus 6
  0.5 MVA via S3), the same buses as in the North American variant; any bus 1-14 can carry
  an inverter, a switched load or a fault.
"""

from __future__ import annotations

import math

from rlspaace.network.data import Bus, Line, LineType, NetworkData, Transformer
from rlspaace.network.definition import GridDefaults, NetworkDefinition, SiteDefault, bus_table, grid_source, loads_of

F_HZ = 50.0
V_HV_KV = 110.0
V_MV_KV = 20.0
_W = 2.0 * math.pi * F_HZ


def _mh(x_ohm_per_km: float) -> float:
    """Inductance (mH/km) of a 50 Hz reactance."""
    return x_ohm_per_km / _W * 1e3


CABLE = LineType(
    name="CABLE_CIGRE_MV",
    r1_ohm_per_km=0.501,
    l1_mh_per_km=_mh(0.716),
    c1_nf_per_km=151.1749,
    r0_ohm_per_km=0.817,
    l0_mh_per_km=_mh(1.598),
    c0_nf_per_km=151.1749,
)
OVERHEAD = LineType(
    name="OHL_CIGRE_MV",
    r1_ohm_per_km=0.510,
    l1_mh_per_km=_mh(0.366),
    c1_nf_per_km=10.09679,
    r0_ohm_per_km=0.510 + 3.0 * math.pi**2 * F_HZ * 1e-4,
    l0_mh_per_km=3.0 * _mh(0.366),
    c0_nf_per_km=0.6 * 10.09679,
)

#: CIGRE MV topology, shared by the derived North American variant: (from, to, km, kind,
#: in_service), kind "cable" or "overhead"; the feeder tie lines are open (radial operation)
TOPOLOGY = (
    (1, 2, 2.82, "cable", True),
    (2, 3, 4.42, "cable", True),
    (3, 4, 0.61, "cable", True),
    (4, 5, 0.56, "cable", True),
    (5, 6, 1.54, "cable", True),
    (7, 8, 1.67, "cable", True),
    (8, 9, 0.32, "cable", True),
    (9, 10, 0.77, "cable", True),
    (10, 11, 0.33, "cable", True),
    (3, 8, 1.30, "cable", True),
    (12, 13, 4.89, "overhead", True),
    (13, 14, 2.99, "overhead", True),
    (6, 7, 0.24, "cable", False),
    (11, 4, 0.49, "cable", False),
    (14, 8, 2.00, "overhead", False),
)


#: the paper's inverter sites (Fig. 2), on the same buses in both variants, and the switch
#: between the Thevenin grid and bus 0 (open: islanded)
PAPER_SITES = (SiteDefault("IBR1", 1, 6.0, "S1"), SiteDefault("IBR2", 5, 1.0, "S2"), SiteDefault("IBR3", 6, 0.5, "S3"))
GRID_SWITCH = "S4"


def lines_of(cable: LineType, overhead: LineType) -> tuple[Line, ...]:
    """The CIGRE MV lines with the given line types."""
    types = {"cable": cable, "overhead": overhead}
    return tuple(Line(f"Line {a}-{b}", a, b, km, types[kind], ok) for (a, b, km, kind, ok) in TOPOLOGY)


# bus: ((residential MVA, pf), (commercial/industrial MVA, pf)); 0 MVA = none; all lagging
_LOADS = {
    1: ((15.3, 0.98), (5.10, 0.95)),
    3: ((0.285, 0.97), (0.265, 0.85)),
    4: ((0.445, 0.97), (0.0, 1.0)),
    5: ((0.750, 0.97), (0.0, 1.0)),
    6: ((0.565, 0.97), (0.0, 1.0)),
    7: ((0.0, 1.0), (0.090, 0.85)),
    8: ((0.605, 0.97), (0.0, 1.0)),
    9: ((0.0, 1.0), (0.675, 0.85)),
    10: ((0.490, 0.97), (0.080, 0.85)),
    11: ((0.340, 0.97), (0.0, 1.0)),
    12: ((15.3, 0.98), (5.28, 0.95)),
    13: ((0.0, 1.0), (0.040, 0.85)),
    14: ((0.215, 0.97), (0.390, 0.85)),
}


def base_loads() -> dict[int, tuple[float, float]]:
    """bus -> (P MW, Q Mvar) at 20 kV: residential plus commercial, S cos(phi), S sin(phi)."""
    out = {}
    for b, parts in _LOADS.items():
        p = sum(s * pf for s, pf in parts)
        q = sum(s * math.sqrt(1.0 - pf * pf) for s, pf in parts)
        out[b] = (p, q)
    return out


BUSES = (Bus(0, "Bus 0", V_HV_KV),) + tuple(Bus(i, f"Bus {i}", V_MV_KV) for i in range(1, 15))
GRID = GridDefaults(bus=0, v_kv=V_HV_KV, v_pu=1.03, sc_mva=5000.0, x_over_r=10.0)
#: |z| of the substation transformers from X 12 % and R 0.16 %
_Z_TRAFO_PU = math.hypot(0.12, 0.0016)


def _build(
    *,
    load_scale: float,
    load_overrides: dict[int, tuple[float, float]],
    grid_voltage_pu: float,
    grid_sc_mva: float,
    grid_x_over_r: float,
) -> NetworkData:
    lines = lines_of(CABLE, OVERHEAD)
    transformers = tuple(
        Transformer(f"Trafo 0-{lv}", 0, lv, 25.0, V_HV_KV, V_MV_KV, _Z_TRAFO_PU, 0.0016, "Dyn1") for lv in (1, 12)
    )
    loads = loads_of(base_loads(), load_scale, load_overrides, bus_table(BUSES))
    return NetworkData(
        name="cigre_mv_eu",
        f_hz=F_HZ,
        buses=BUSES,
        lines=lines,
        transformers=transformers,
        loads=loads,
        grid=grid_source(GRID, grid_voltage_pu, grid_sc_mva, grid_x_over_r),
        notes=(__doc__ or "",),
    )


DEFINITION = NetworkDefinition(
    name="cigre_mv_eu",
    description="CIGRE MV benchmark, European version (110/20 kV, 50 Hz; CIGRE TB 575 data)",
    f_hz=F_HZ,
    buses=BUSES,
    mv_buses=tuple(range(1, 15)),
    grid=GRID,
    grid_switch=GRID_SWITCH,
    inverter_sites=PAPER_SITES,
    builder=_build,
)


def cigre_mv_eu(**options) -> NetworkData:
    """The European CIGRE MV network; options as `NetworkDefinition.build`."""
    return DEFINITION.build(**options)
