"""The network registry, the definitions' consistency and the data each network builds.

The North American data is checked field by field against the literal numbers of
../shared/DESIGN.md section 4 (the values `cigre_mv_na()` had before the registry), the
European loads against the brochure's per-bus MW / Mvar of the same table.
"""

from __future__ import annotations

import math

import pytest

from rlspaace.errors import NetworkError, UserError
from rlspaace.network.cigre_mv_na import cigre_mv_na
from rlspaace.network.data import GridSource, Load, NetworkData
from rlspaace.network.registry import NETWORKS, UnknownNetworkError, get_network

# ../shared/DESIGN.md section 4: lines (from, to, km, cable?, in service), loads at 20 kV (MW, Mvar)
LINES = [
    (1, 2, 2.82, 1, 1),
    (2, 3, 4.42, 1, 1),
    (3, 4, 0.61, 1, 1),
    (4, 5, 0.56, 1, 1),
    (5, 6, 1.54, 1, 1),
    (7, 8, 1.67, 1, 1),
    (8, 9, 0.32, 1, 1),
    (9, 10, 0.77, 1, 1),
    (10, 11, 0.33, 1, 1),
    (3, 8, 1.30, 1, 1),
    (12, 13, 4.89, 0, 1),
    (13, 14, 2.99, 0, 1),
    (6, 7, 0.24, 1, 0),
    (11, 4, 0.49, 1, 0),
    (14, 8, 2.00, 0, 0),
]
LOADS_20KV = {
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


def test_registry_lists_both_networks():
    assert set(NETWORKS) == {"cigre_mv_na", "cigre_mv_eu"}
    assert get_network("cigre_mv_eu").f_hz == 50.0
    assert get_network("cigre_mv_na").f_hz == 60.0


def test_unknown_network_names_the_valid_ones_and_suggests():
    with pytest.raises(UnknownNetworkError) as exc:
        get_network("cigre_mv_e")
    assert isinstance(exc.value, UserError)
    msg = str(exc.value)
    assert "cigre_mv_na" in msg and "cigre_mv_eu" in msg and "did you mean 'cigre_mv_eu'" in msg
    with pytest.raises(UnknownNetworkError, match="expected one of"):
        get_network("ieee13")


@pytest.mark.parametrize("name", sorted(NETWORKS))
def test_definition_is_consistent_with_its_data(name):
    d = get_network(name)
    net = d.build()
    assert isinstance(net, NetworkData) and net.name == name and net.f_hz == d.f_hz
    assert net.buses == d.buses
    assert set(d.mv_buses) <= set(d.bus_indices) and d.grid.bus not in d.mv_buses
    for s in d.inverter_sites:
        assert s.bus in d.mv_buses and s.switch in d.switch_names
    assert len(set(d.switch_names)) == len(d.switch_names) and d.grid_switch == "S4"
    assert net.grid == GridSource(d.grid.bus, d.grid.v_kv, d.grid.v_pu, d.grid.sc_mva, 1.0 / d.grid.x_over_r)
    for ln in net.lines:
        assert ln.from_bus in d.bus_indices and ln.to_bus in d.bus_indices
    assert d.description and d.site("IBR2").bus == 5


def test_na_data_is_todays_field_by_field():
    net = cigre_mv_na()
    assert net.f_hz == 60.0
    assert [(b.index, b.name, b.v_base_kv) for b in net.buses] == [(0, "Bus 0", 115.0)] + [
        (i, f"Bus {i}", 12.47) for i in range(1, 15)
    ]
    assert [(ln.name, ln.from_bus, ln.to_bus, ln.length_km, ln.line_type.name, ln.in_service) for ln in net.lines] == [
        (f"Line {a}-{b}", a, b, km, "CABLE_CIGRE_MV" if c else "OHL_CIGRE_MV", bool(ok)) for a, b, km, c, ok in LINES
    ]
    cable = net.lines[0].line_type
    ohl = net.lines[10].line_type
    assert (cable.r1_ohm_per_km, cable.l1_mh_per_km, cable.c1_nf_per_km) == (0.501, 2.279, 151.1749)
    assert (cable.r0_ohm_per_km, cable.c0_nf_per_km) == (0.817, 151.1749)
    assert cable.l0_mh_per_km == pytest.approx(1.598 / (2 * math.pi * 50) * 1e3, rel=1e-15)
    assert (ohl.r1_ohm_per_km, ohl.l1_mh_per_km, ohl.c1_nf_per_km) == (0.510, 1.165, 10.09679)
    assert ohl.r0_ohm_per_km == pytest.approx(0.510 + 3 * math.pi**2 * 60 * 1e-4, rel=1e-15)
    assert (ohl.l0_mh_per_km, ohl.c0_nf_per_km) == (3 * 1.165, 0.6 * 10.09679)
    assert [
        (t.name, t.hv_bus, t.lv_bus, t.rating_mva, t.v_hv_kv, t.v_lv_kv, t.z_pu, t.r_pu, t.connection)
        for t in net.transformers
    ] == [(f"Trafo 0-{lv}", 0, lv, 25.0, 115.0, 12.47, 0.12, 0.0016, "Dyn1") for lv in (1, 12)]
    k = (12.47 / 20.0) ** 2
    assert net.loads == tuple(Load(b, p * k, q * k, 12.47) for b, (p, q) in sorted(LOADS_20KV.items()))
    assert net.grid == GridSource(bus=0, v_kv=115.0, v_pu=1.03, sc_mva=5000.0, r_over_x=0.1, angle_deg=0.0)


def test_na_options_scale_override_and_grid():
    net = cigre_mv_na(
        load_scale=0.5,
        load_overrides={5: (10.0, 1.0), 3: (0.0, 0.0)},
        grid_voltage_pu=1.0,
        grid_sc_mva=250.0,
        grid_x_over_r=4.0,
    )
    k = (12.47 / 20.0) ** 2
    loads = {ld.bus: (ld.p_mw, ld.q_mvar) for ld in net.loads}
    assert 3 not in loads and loads[5] == (10.0, 1.0)
    assert loads[1] == (19.839 * k * 0.5, 4.637 * k * 0.5)
    assert net.grid == GridSource(bus=0, v_kv=115.0, v_pu=1.0, sc_mva=250.0, r_over_x=0.25)


def test_eu_loads_are_the_brochures():
    """Residential + commercial S and power factor per bus against the brochure's per-bus
    MW / Mvar (../shared/DESIGN.md, 3 decimals: half a unit of the last digit, 5e-4, inclusive, as
    bus 7's 0.090 MVA x 0.85 = 0.0765 MW appears there as 0.076)."""
    tol = 5e-4 + 1e-12
    net = get_network("cigre_mv_eu").build()
    loads = {ld.bus: (ld.p_mw, ld.q_mvar) for ld in net.loads}
    assert sorted(loads) == sorted(LOADS_20KV)
    for b, (p, q) in LOADS_20KV.items():
        assert loads[b][0] == pytest.approx(p, abs=tol) and loads[b][1] == pytest.approx(q, abs=tol)
    assert all(ld.v_rated_kv == 20.0 for ld in net.loads)
    assert [t.v_hv_kv for t in net.transformers] == [110.0, 110.0]
    assert net.transformers[0].z_pu == pytest.approx(0.1200107, abs=1e-7)
    cable = net.lines[0].line_type
    assert 2 * math.pi * 50 * cable.l1_mh_per_km * 1e-3 == pytest.approx(0.716, rel=1e-14)


@pytest.mark.parametrize(
    "option, value, field",
    [
        ("grid_sc_mva", 0.0, "grid_sc_mva"),
        ("grid_sc_mva", -5.0, "grid_sc_mva"),
        ("grid_x_over_r", 0.0, "grid_x_over_r"),
        ("grid_voltage_pu", 0.0, "grid_voltage_pu"),
        ("grid_voltage_pu", 2.0, "grid_voltage_pu"),
        ("load_scale", -1.0, "load_scale"),
    ],
)
@pytest.mark.parametrize("name", sorted(NETWORKS))
def test_bad_build_options_name_the_field(name, option, value, field):
    with pytest.raises(NetworkError, match=f"{name}: {field} must be"):
        get_network(name).build(**{option: value})


@pytest.mark.parametrize("name", sorted(NETWORKS))
def test_bad_load_overrides_are_rejected(name):
    d = get_network(name)
    with pytest.raises(NetworkError, match="bus 99, which does not exist"):
        d.build(load_overrides={99: (1.0, 0.0)})
    with pytest.raises(NetworkError, match="P, Q >= 0"):
        d.build(load_overrides={5: (-1.0, 0.0)})
