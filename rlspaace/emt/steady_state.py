"""Steady-state initial conditions: a phasor solution of the EMT element table itself.

Reactances and susceptances are those the trapezoidal rule realises at the time step,
X = (2L/dt) tan(w dt/2), B = (2C/dt) tan(w dt/2), so the sampled sinusoids are an exact
steady state of the discrete network and nothing but the scheduled events starts a
transient. (The independent 60 Hz reference used in the tests is built elsewhere, from
the network data, and knows nothing of this table.)

`SteadyPhasors` holds such a solution; `LimitCheck` compares one inverter quantity at the
start with the limit its primary control enforces (one wording for Plant.initial_state's
refusal and rlspaace.analysis.operating_point's verdict).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rlspaace.emt.elements import KIND_C, KIND_G, KIND_RL, FrozenElements
from rlspaace.errors import NetworkError

A_OP = np.exp(2j * math.pi / 3.0)


def element_admittances(el: FrozenElements, group_closed: np.ndarray, omega: float, dt_s: float | None):
    """Complex 3x3 port admittance of every element at `omega` (warped if dt_s is given)."""
    warp = 1.0 if dt_s is None else math.tan(omega * dt_s / 2.0) / (omega * dt_s / 2.0)
    w = omega * warp
    y = np.zeros((el.n, 3, 3), dtype=complex)
    for e in range(el.n):
        if el.kind[e] == KIND_RL:
            y[e] = np.linalg.inv(el.r_ohm[e] + 1j * w * el.l_h[e])
        elif el.kind[e] == KIND_C:
            y[e] = 1j * w * el.c_f[e]
        elif el.kind[e] == KIND_G:
            closed = el.group[e] < 0 or group_closed[el.group[e]]
            y[e] = el.g_on_s[e] if closed else el.g_off_s[e]
    return y


def positive_sequence(x3: np.ndarray) -> complex:
    return (x3[0] + A_OP * x3[1] + A_OP**2 * x3[2]) / 3.0


def balanced(x_a: complex) -> np.ndarray:
    return x_a * np.array([1.0, A_OP**-1, A_OP**-2])


def solve_phasors(
    el: FrozenElements,
    y: np.ndarray,
    e_src: np.ndarray,
    excluded: set[int],
    injections: dict[int, complex],
    fixed: dict[int, complex],
):
    """Node voltage phasors with some elements excluded, current injections into nodes
    and some node voltages fixed. Returns V (n_nodes,) complex."""
    n = el.n_nodes
    ybus = np.zeros((n, n), dtype=complex)
    j = np.zeros(n, dtype=complex)
    for e in range(el.n):
        if e in excluded:
            continue
        nodes = el.nodes[e]
        k = el.incidence[e]
        kyk = k.T @ y[e] @ k
        src = -(k.T @ (y[e] @ e_src[e]))
        for r in range(6):
            if nodes[r] < 0:
                continue
            j[nodes[r]] += src[r]
            for c in range(6):
                if nodes[c] >= 0:
                    ybus[nodes[r], nodes[c]] += kyk[r, c]
    for node, cur in injections.items():
        j[node] += cur
    free = np.array([i for i in range(n) if i not in fixed], dtype=int)
    fx = np.array(sorted(fixed), dtype=int)
    v = np.zeros(n, dtype=complex)
    if len(fx):
        v[fx] = [fixed[i] for i in fx]
    rhs = j[free] - (ybus[np.ix_(free, fx)] @ v[fx] if len(fx) else 0.0)
    a = ybus[np.ix_(free, free)]
    try:
        v[free] = np.linalg.solve(a, rhs)
    except np.linalg.LinAlgError as exc:
        raise NetworkError("the network matrix is singular: some nodes have no path to ground") from exc
    return v, ybus, j


@dataclass(frozen=True)
class SteadyPhasors:
    """The discrete steady state at t = 0 as peak phasors (cosine reference), SI units.

    Node and element indices are those of the element table (rlspaace.emt.elements), not
    the kernel's reordered nodes. Per-inverter dq quantities are complex (d + jq) in per
    unit on the inverter's own base, in its frame at t = 0 (PLL angle, or 0 for grid-forming).
    """

    group_closed: np.ndarray  # (n_groups,) bool: switch states the solution is for
    v_node_v: np.ndarray  # (n_nodes,) complex node voltages, phase to ground
    i_el_a: np.ndarray  # (n_el, 3) complex element port currents
    e_el_v: np.ndarray  # (n_el, 3) complex source EMFs (grid and converters, zero elsewhere)
    theta0_rad: np.ndarray  # (n_inv,) dq-frame angle at t = 0
    v_dq_pu: np.ndarray  # (n_inv,) complex filter-capacitor voltage
    i_dq_pu: np.ndarray  # (n_inv,) complex converter current (into the filter node)
    e_dq_pu: np.ndarray  # (n_inv,) complex converter EMF


#: Relative roundoff allowed above a limit before the start counts as over it (the phasor
#: solution is exact to ~1e-12; a set point equal to the limit is not a saturation).
LIMIT_REL_TOL = 1e-9


@dataclass(frozen=True)
class LimitCheck:
    """One inverter quantity at the start against the limit the primary control enforces."""

    inverter: str
    quantity: str  # "modulation" or "current"
    value: float
    limit: float
    settings: str  # the settings that fix the limit, for the message

    @property
    def exceeded(self) -> bool:
        """True when the limiter would act at t = 0: no steady-state start exists."""
        return self.value > self.limit * (1.0 + LIMIT_REL_TOL)

    def message(self, at: str = "at the start") -> str:
        """One line: the value `at` the operating point, the limit and how far apart they are."""
        if self.exceeded:
            rel = f"above its limit {self.limit:.3f}"
        else:
            rel = f"{100.0 * (1.0 - self.value / self.limit):.1f} % below its limit {self.limit:.3f}"
        what = "modulation index |e_conv|/(v_dc/2)" if self.quantity == "modulation" else "current |i| (pu)"
        return f"inverter {self.inverter}: {what} {at} {self.value:.3f}, {rel} ({self.settings})"


def limit_checks(
    inverter: str,
    current_pu: float,
    current_limit_pu: float,
    modulation_index: float,
    modulation_limit: float,
    v_dc_kv: float,
) -> tuple[LimitCheck, LimitCheck]:
    """The modulation and current checks of one inverter's start (see LimitCheck)."""
    return (
        LimitCheck(
            inverter,
            "modulation",
            modulation_index,
            modulation_limit,
            f"modulation_limit {modulation_limit:g}, v_dc_kv {v_dc_kv:g}",
        ),
        LimitCheck(inverter, "current", current_pu, current_limit_pu, f"current_limit_pu {current_limit_pu:g}"),
    )
