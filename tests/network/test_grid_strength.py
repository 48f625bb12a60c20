"""Grid strength and voltage as build options: the Thevenin source the assembly produces.

A bolted three-phase fault at the grid bus of the whole network (no inverter), solved by
the plant's own phasor solution (rlspaace.emt.steady_state, unwarped) with the fault
closed. Analytic: |I_sc| = v_pu S_sc / (sqrt(3) V) RMS at angle -atan(X/R) from the EMF,
i.e. E / Z with |Z| = V^2 / S_sc; the assembly adds the closed S4 breaker
(SWITCH_R_ON_OHM) and the fault resistance in series, which the exact check includes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rlspaace.emt.assemble import SWITCH_R_ON_OHM, FaultShunt, assemble
from rlspaace.emt.plant import Plant
from rlspaace.emt.steady_state import balanced, element_admittances, solve_phasors
from rlspaace.network.registry import NETWORKS, get_network
from tests.network._waves import positive_sequence

R_F_OHM = 1e-6


def _short_circuit(name, **options):
    d = get_network(name)
    net = d.build(**options)
    asm = assemble(net, {"S4": True}, [], [FaultShunt("F", d.grid.bus, "three_phase", "abc", R_F_OHM)])
    plant = Plant(asm, [], 1e-5, d.f_hz)
    el = plant.el
    closed = el.group_closed.copy()
    closed[asm.groups["F"]] = True
    y = element_admittances(el, closed, plant.omega0, None)
    e_ph = np.zeros((el.n, 3), dtype=complex)
    e_ph[asm.grid_element] = balanced(asm.grid_emf_peak_v)
    v, _, _ = solve_phasors(el, y, e_ph, set(), {}, {})
    v_bus = v[asm.bus_nodes[d.grid.bus]]
    i_f = positive_sequence(v_bus / R_F_OHM)
    return net, i_f


CASES = [
    dict(),
    dict(grid_sc_mva=250.0, grid_x_over_r=3.0, grid_voltage_pu=0.97),
    dict(grid_sc_mva=50.0, grid_x_over_r=20.0, grid_voltage_pu=1.05),
]


@pytest.mark.parametrize("options", CASES, ids=["default", "sc250_xr3", "sc50_xr20"])
@pytest.mark.parametrize("name", sorted(NETWORKS))
def test_short_circuit_current_at_grid_bus(name, options):
    """Exact: I = E / (Z_g + R_on + R_f) to 1e-6 relative (the faulted bus keeps
    |I| R_f ~ 1e-2 V, and the dead network behind it draws ~1e-9 of I). Textbook
    S_sc / (sqrt 3 V): relative error bounded by (R_on + R_f) / |Z_g| (4e-4 at 5000 MVA,
    2e-5 at 50 MVA), angle within the same in rad."""
    net, i_f = _short_circuit(name, **options)
    g = net.grid
    z_mag = g.v_kv**2 / g.sc_mva
    x = z_mag / math.sqrt(1.0 + g.r_over_x**2)
    e_peak = g.v_pu * g.v_kv * 1e3 * math.sqrt(2.0 / 3.0)
    exact = e_peak / complex(g.r_over_x * x + SWITCH_R_ON_OHM + R_F_OHM, x)
    assert abs(i_f - exact) < 1e-6 * abs(exact)
    i_rms_ka = abs(i_f) / math.sqrt(2.0) / 1e3
    textbook_ka = g.v_pu * g.sc_mva / (math.sqrt(3.0) * g.v_kv)
    bound = (SWITCH_R_ON_OHM + R_F_OHM) / z_mag
    assert abs(i_rms_ka / textbook_ka - 1.0) < bound
    x_over_r = options.get("grid_x_over_r", 10.0)
    assert abs(np.angle(i_f) + math.atan(x_over_r)) < bound
    # the options reached the source: the current moved with them
    if options:
        _, i_default = _short_circuit(name)
        assert abs(abs(i_f) / abs(i_default) - 1.0) > 0.5
