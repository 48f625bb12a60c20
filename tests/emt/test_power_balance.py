"""Power balance of the full CIGRE network with IBR1 injecting i_d = 1.0 pu (6 MVA).

Over 3 cycles (5000 steps of 10 us: an integer number of steps per 3 cycles), the mean of
the grid EMF's and the converter EMF's instantaneous power sum_p e_p i_p equals the mean
dissipation: i^T R i of every R-L element (lines, transformers, sources, filter L, load
L with R = 0) plus u^T G u of every G element (load resistors, closed and open switches),
u = K v from the node voltages. Inductors and capacitors store no net energy over a
period of the discrete steady state: for the trapezoidal rule the sampled u and i of an
L or a C are exactly 90 degrees apart (U = j (2L/dt) tan(w dt/2) I), so their sample
mean power is zero, and the balance holds to roundoff, not only to O(dt^2).
"""

from __future__ import annotations

import numpy as np

from rlspaace.emt.assemble import InverterSite, assemble
from rlspaace.emt.elements import KIND_G, KIND_RL
from rlspaace.emt.plant import InverterControl, Plant, PlantInverter
from rlspaace.engine.simulate import Simulation
from rlspaace.network.cigre_mv_na import IBR_SITES, cigre_mv_na

DT = 1e-5


def test_cigre_power_balance_with_ibr1_rel_err_2e11():
    """Measured: grid EMF 11.78 MW + IBR1 converter EMF 6.17 MW = 17.947 MW; dissipation
    17.819 MW in G elements (loads) + 0.128 MW in R-L elements; relative mismatch 2.3e-11.

    Bound 1e-8: the balance is exact for the discrete steady state (module docstring), so
    only roundoff remains (powers ~1e7 W from voltages ~1e5 V, 5000 samples) plus the
    1e-9 convergence tolerance of the engine's steady-state iteration. An O(dt^2)
    modelling slip would show as ~(w dt)^2/12 = 1e-6 and leaving out any one R-L
    element (the series losses are 7e-3 of the total) far more, so 1e-8 discriminates.
    """
    bus, mva, sw = IBR_SITES["IBR1"]
    site = InverterSite("IBR1", bus, mva, sw)
    asm = assemble(cigre_mv_na(), {"S1": True, "S4": True}, [site])
    plant = Plant(asm, [PlantInverter(site, InverterControl(i_d_pu=1.0))], DT, 60.0)
    sim = Simulation(plant, record_nodes=False)
    el, net, st = plant.el, plant.net, sim.state
    conv = asm.converter_element["IBR1"]
    grid = asm.grid_element
    rl = [e for e in range(el.n) if el.kind[e] == KIND_RL]
    g = [e for e in range(el.n) if el.kind[e] == KIND_G]
    n_steps = 5000
    p_src = np.zeros((n_steps, 2))
    p_rl = np.zeros(n_steps)
    p_g = np.zeros(n_steps)
    for k in range(n_steps):
        e_conv = st.e_src[conv].copy()  # the EMF the coming step applies (set by control)
        sim.run((k + 1) * DT)
        p_src[k, 0] = st.e_src[grid] @ st.i_el[grid]
        p_src[k, 1] = e_conv @ st.i_el[conv]
        i = st.i_el[rl]
        p_rl[k] = np.einsum("ep,epq,eq->", i, el.r_ohm[rl], i)
        # u = K v, kernel node order, the ground triple (last) held at 0 V
        u = np.einsum("epr,er->ep", net.incidence[g], st.v[net.nodes[g]])
        closed = (el.group[g] < 0) | st.group_closed[np.maximum(el.group[g], 0)]
        gm = np.where(closed[:, None, None], el.g_on_s[g], el.g_off_s[g])
        p_g[k] = np.einsum("ep,epq,eq->", u, gm, u)
    src = p_src.mean(axis=0)
    diss = p_rl.mean() + p_g.mean()
    rel = abs(src.sum() - diss) / src.sum()
    # the inverter delivers its 6 MW (1 pu at ~1 pu voltage, minus its own losses) and the
    # grid the rest: a wrong sign or element would break these, not only the balance
    assert 5.5e6 < src[1] < 6.5e6
    assert src[0] > 0
    assert rel < 1e-8, (src, diss, rel)
