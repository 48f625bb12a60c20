"""Small hand-built circuits and helpers shared by the EMT tests."""

from __future__ import annotations

import numpy as np

from rlspaace.emt.assemble import Assembly
from rlspaace.emt.elements import ElementTable
from rlspaace.emt.plant import Plant
from rlspaace.engine.simulate import Simulation

EYE = np.eye(3)


def dc_plant(kind: str, v_step: float, r_ohm: float, l_h: float, c_f: float, dt_s: float, r_load_ohm: float = 0.0):
    """DC (f_hz = 0) source stepping into a series circuit, from rest.

    kind "rl":  EMF behind R-L into node n, n to ground through r_load (series R+r_load, L);
    kind "rc":  EMF behind R (L = 0) into n, n to ground through C;
    kind "rlc": EMF behind R-L into n, n to ground through C.
    Phase a sees +V, phases b and c -V/2: three independent circuits.
    Returns (plant, source element, node indices (kernel order) of n).
    """
    t = ElementTable()
    n = t.add_node3("n")
    if kind == "rl":
        src = t.add_source_rl("src", n, r_ohm * EYE, l_h * EYE)
        t.add_conductance("rload", n, None, EYE / r_load_ohm)
    elif kind == "rc":
        src = t.add_source_rl("src", n, r_ohm * EYE, 0.0 * EYE)
        t.add_shunt_c("c", n, c_f * EYE)
    elif kind == "rlc":
        src = t.add_source_rl("src", n, r_ohm * EYE, l_h * EYE)
        t.add_shunt_c("c", n, c_f * EYE)
    else:
        raise ValueError(kind)
    asm = Assembly(table=t, grid_element=src, grid_emf_peak_v=v_step, grid_angle_rad=0.0)
    plant = Plant(asm, [], dt_s, 0.0)
    nodes = np.array([plant.node_index(f"n.{p}") for p in "abc"])
    return plant, src, nodes


def run_sampled(sim: Simulation, t_samples, element: int):
    """Run `sim` to each time in t_samples (multiples of dt), returning the element's
    current (n, 3) at those instants (sim.state.i_el is only the present state)."""
    out = np.empty((len(t_samples), 3))
    for k, t in enumerate(t_samples):
        sim.run(float(t))
        out[k] = sim.state.i_el[element]
    return out


#: Plants without inverters run in the plain Simulation (the reset bug is fixed).
PassiveSimulation = Simulation


# -- CIGRE helpers -----------------------------------------------------------------------------
def with_breaker_in_source(net, r_series_ohm: float):
    """The same NetworkData with `r_series_ohm` added to the grid source resistance.

    The EMT closes S4 with SWITCH_R_ON_OHM in series with the Thevenin source; the phasor
    reference has no breaker model, so the breaker is folded into its source R (X kept):
    R' = R + r, then r_over_x' = R'/X and sc_mva' = V^2 / (X sqrt(1 + r_over_x'^2)).
    """
    import dataclasses
    import math

    g = net.grid
    x = (g.v_kv**2 / g.sc_mva) / math.sqrt(1.0 + g.r_over_x**2)
    rx = (g.r_over_x * x + r_series_ohm) / x
    grid = dataclasses.replace(g, r_over_x=rx, sc_mva=g.v_kv**2 / (x * math.sqrt(1.0 + rx**2)))
    return dataclasses.replace(net, grid=grid)


def fundamental_fit(t_s: np.ndarray, x: np.ndarray, omega: float, dt_s: float):
    """Least-squares fit x(t) = Re{X e^{j omega t}} + a + b (t - tm) + c (-1)^n per column.

    Returns (X complex phasors, dict of the other coefficients, max residual). The DC and
    ramp terms absorb the slowly decaying DC offsets a switching leaves in the load
    inductors; (-1)^n is the trapezoidal rule's two-step numerical oscillation. Sample
    with an odd step spacing so (-1)^n is not collinear with the constant.
    """
    n = np.round(t_s / dt_s)
    m = np.column_stack([np.cos(omega * t_s), -np.sin(omega * t_s), np.ones_like(t_s), t_s - t_s.mean(), (-1.0) ** n])
    c, *_ = np.linalg.lstsq(m, x, rcond=None)
    resid = np.abs(x - m @ c).max(axis=0)
    return c[0] + 1j * c[1], {"dc": c[2], "ramp": c[3], "alt": c[4]}, resid
