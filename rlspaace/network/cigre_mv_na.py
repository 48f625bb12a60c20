"""CIGRE MV benchmark, North American variant (115 kV / 12.47 kV, 60 Hz), as data.

DERIVED, not the brochure's tables: CIGRE TB 575's North American tables are not
available here, so the variant is derived from the European version (the topology and
per-km data pandapower ships as `create_cigre_network_mv`) as ../shared/DESIGN.md section 4 says:

* topology, lengths and per-km R, L, C kept; reactances follow at 60 Hz from L;
* cable zero sequence R0 0.817 ohm/km, X0(50 Hz) 1.598 ohm/km -> L0 5.087 mH/km, C0 = C1
  (individually screened cores);
* overhead zero sequence is not in the source: assumed R0 = R1 + 3 pi^2 f 1e-4 ohm/km
  (Carson earth return at 60 Hz), L0 = 3 L1, C0 = 0.6 C1 (typical MV line without
  earth wire). Only single-line-to-ground faults on feeder 2 (buses 12-14) see this;
* substation transformers 25 MVA, 115/12.47 kV, z 12 %, r 0.16 %, Dyn1 (the European
  version's 30 degree shift);
* loads: the European MW/Mvar at 20 kV scaled by (12.47/20)^2, so per-unit voltage drops
  stay as in the original; constant impedance, grounded wye;
* grid: 115 kV, 1.03 pu, 5000 MVA short-circuit level, R/X 0.1.
"""

from __future__ import annotations

import math

from rlspaace.network.cigre_mv_eu import GRID_SWITCH, PAPER_SITES, lines_of
from rlspaace.network.data import Bus, LineType, NetworkData, Transformer
from rlspaace.network.definition import GridDefaults, NetworkDefinition, bus_table, grid_source, loads_of

F_HZ = 60.0
V_HV_KV = 115.0
V_MV_KV = 12.47
_LOAD_SCALE = (V_MV_KV / 20.0) ** 2

CABLE = LineType(
    name="CABLE_CIGRE_MV",
    r1_ohm_per_km=0.501,
    l1_mh_per_km=2.279,
    c1_nf_per_km=151.1749,
    r0_ohm_per_km=0.817,
    l0_mh_per_km=1.598 / (2.0 * math.pi * 50.0) * 1e3,
    c0_nf_per_km=151.1749,
)

OVERHEAD = LineType(
    name="OHL_CIGRE_MV",
    r1_ohm_per_km=0.510,
    l1_mh_per_km=1.165,
    c1_nf_per_km=10.09679,
    r0_ohm_per_km=0.510 + 3.0 * math.pi**2 * F_HZ * 1e-4,
    l0_mh_per_km=3.0 * 1.165,
    c0_nf_per_km=0.6 * 10.09679,
)

# European values, MW / Mvar at 20 kV (residential + commercial per bus)
_LOADS_20KV = {
    1: (19.839, 4.637),
    3: (0.502, 0.209),
    4: (0.432, 0.108),
    5: (0.728, 0.182),
    6: (0.548, 0.137),
    7: (0.076, 0.047),
    8: (0.587, 0.147),
    9: (0.574, 0.356),
    10: (0.543, 0.161),
    11: (0.330, 0.083),
    12: (20.010, 4.693),
    13: (0.034, 0.021),
    14: (0.540, 0.258),
}

#: Inverter sites of the paper: name -> (bus, rating_mva, switch)
IBR_SITES = {st.name: (st.bus, st.rating_mva, st.switch) for st in PAPER_SITES}

BUSES = (Bus(0, "Bus 0", V_HV_KV),) + tuple(Bus(i, f"Bus {i}", V_MV_KV) for i in range(1, 15))
GRID = GridDefaults(bus=0, v_kv=V_HV_KV, v_pu=1.03, sc_mva=5000.0, x_over_r=10.0)


def _build(
    *,
    load_scale: float,
    load_overrides: dict[int, tuple[float, float]],
    grid_voltage_pu: float,
    grid_sc_mva: float,
    grid_x_over_r: float,
) -> NetworkData:
    lines = lines_of(CABLE, OVERHEAD)  # the European topology and lengths
    transformers = tuple(
        Transformer(f"Trafo 0-{lv}", 0, lv, 25.0, V_HV_KV, V_MV_KV, 0.12, 0.0016, "Dyn1") for lv in (1, 12)
    )
    base = {b: (p * _LOAD_SCALE, q * _LOAD_SCALE) for b, (p, q) in _LOADS_20KV.items()}
    loads = loads_of(base, load_scale, load_overrides, bus_table(BUSES))
    return NetworkData(
        name="cigre_mv_na",
        f_hz=F_HZ,
        buses=BUSES,
        lines=lines,
        transformers=transformers,
        loads=loads,
        grid=grid_source(GRID, grid_voltage_pu, grid_sc_mva, grid_x_over_r),
        notes=(__doc__ or "",),
    )


DEFINITION = NetworkDefinition(
    name="cigre_mv_na",
    description="CIGRE MV benchmark, North American variant (115/12.47 kV, 60 Hz; data derived from the European one)",
    f_hz=F_HZ,
    buses=BUSES,
    mv_buses=tuple(range(1, 15)),
    grid=GRID,
    grid_switch=GRID_SWITCH,
    inverter_sites=PAPER_SITES,
    builder=_build,
)


def cigre_mv_na(
    load_scale: float = 1.0,
    load_overrides: dict[int, tuple[float, float]] | None = None,
    grid_voltage_pu: float | None = None,
    grid_sc_mva: float | None = None,
    grid_x_over_r: float | None = None,
) -> NetworkData:
    """The derived North American CIGRE MV network (`DEFINITION.build`; None = default).

    `load_scale` multiplies every load; `load_overrides` maps bus -> (p_mw, q_mvar) at 12.47 kV
    and replaces that bus's load (0, 0 removes it).
    """
    return DEFINITION.build(
        load_scale=load_scale,
        load_overrides=load_overrides,
        grid_voltage_pu=grid_voltage_pu,
        grid_sc_mva=grid_sc_mva,
        grid_x_over_r=grid_x_over_r,
    )
