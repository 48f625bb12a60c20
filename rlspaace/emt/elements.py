"""The EMT element table: every branch of the network as a three-port linear element.

An element e connects up to six nodes through an incidence matrix K (3 x 6): its port
voltages are u = K v + e_src (volts) and it carries port currents i (amperes) with one of
three constitutive laws (SI):

* RL:  R i + L di/dt = u          (series branches, transformer leakage, sources)
* C:   C du/dt = i                (shunt capacitance)
* G:   i = G u                    (resistors, switches, faults: switchable)

Node KCL reads sum_e K_e^T i_e = 0, so the trapezoidal companion i = Y u + h gives the
nodal matrix sum K^T Y K and right-hand side -sum K^T (Y e_src + h). Node index -1 is
ground. The table is built in Python once; the step kernel only reads it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

KIND_RL = 0
KIND_C = 1
KIND_G = 2

GROUND = -1


@dataclass
class ElementTable:
    """Growable element list; `freeze()` returns the float64/int arrays the kernel reads."""

    node_names: list[str] = field(default_factory=list)
    names: list[str] = field(default_factory=list)
    kinds: list[int] = field(default_factory=list)
    nodes: list[np.ndarray] = field(default_factory=list)  # (6,) int
    incidence: list[np.ndarray] = field(default_factory=list)  # (3, 6)
    r_ohm: list[np.ndarray] = field(default_factory=list)  # (3, 3)
    l_h: list[np.ndarray] = field(default_factory=list)  # (3, 3)
    c_f: list[np.ndarray] = field(default_factory=list)  # (3, 3)
    g_on_s: list[np.ndarray] = field(default_factory=list)  # (3, 3) conductance when closed/on
    g_off_s: list[np.ndarray] = field(default_factory=list)  # (3, 3) conductance when open/off
    group: list[int] = field(default_factory=list)  # switch group, -1 = fixed
    group_names: list[str] = field(default_factory=list)
    group_closed: list[bool] = field(default_factory=list)

    # -- nodes ---------------------------------------------------------------------------
    def add_node3(self, name: str) -> np.ndarray:
        """Three new nodes `name.a/b/c`; returns their indices."""
        start = len(self.node_names)
        self.node_names += [f"{name}.{p}" for p in "abc"]
        return np.arange(start, start + 3)

    def add_group(self, name: str, closed: bool) -> int:
        if name in self.group_names:
            raise ValueError(f"switch group {name!r} defined twice")
        self.group_names.append(name)
        self.group_closed.append(bool(closed))
        return len(self.group_names) - 1

    # -- elements ------------------------------------------------------------------------
    def _add(
        self, name, kind, nodes_a, nodes_b, k_a, k_b, r=None, l=None, c=None, g_on=None, g_off=None, group=-1
    ) -> int:
        nodes = np.full(6, GROUND, dtype=np.int64)
        k = np.zeros((3, 6))
        # ground terminals keep their incidence: the kernel gives ground a node of its own
        # held at 0 V, so every ordinary branch has the cheap form u = v_a - v_b
        nodes[:3] = nodes_a
        k[:, :3] = k_a
        k[:, 3:] = -np.eye(3) if k_b is None else k_b
        if nodes_b is not None:
            nodes[3:] = nodes_b
        z = np.zeros((3, 3))
        self.names.append(name)
        self.kinds.append(kind)
        self.nodes.append(nodes)
        self.incidence.append(k)
        self.r_ohm.append(z if r is None else np.asarray(r, float))
        self.l_h.append(z if l is None else np.asarray(l, float))
        self.c_f.append(z if c is None else np.asarray(c, float))
        self.g_on_s.append(z if g_on is None else np.asarray(g_on, float))
        self.g_off_s.append(z if g_off is None else np.asarray(g_off, float))
        self.group.append(group)
        return len(self.names) - 1

    def add_series_rl(self, name, nodes_a, nodes_b, r_ohm, l_h) -> int:
        """Coupled series R-L from node triple a to b (b None: to ground)."""
        eye = np.eye(3)
        return self._add(name, KIND_RL, nodes_a, nodes_b, eye, -eye, r=r_ohm, l=l_h)

    def add_source_rl(self, name, nodes, r_ohm, l_h) -> int:
        """EMF e_src behind R-L, feeding `nodes`: u = v_ground - v + e_src = e_src - v."""
        eye = np.eye(3)
        return self._add(name, KIND_RL, np.full(3, GROUND), nodes, eye, -eye, r=r_ohm, l=l_h)

    def add_shunt_c(self, name, nodes, c_f) -> int:
        return self._add(name, KIND_C, nodes, None, np.eye(3), None, c=c_f)

    def add_shunt_rl(self, name, nodes, r_ohm, l_h) -> int:
        return self._add(name, KIND_RL, nodes, None, np.eye(3), None, r=r_ohm, l=l_h)

    def add_conductance(self, name, nodes_a, nodes_b, g_on_s, g_off_s=None, group=-1) -> int:
        """Resistive element; switchable when `group` >= 0 (g_on when closed)."""
        eye = np.eye(3)
        g_off = np.zeros((3, 3)) if g_off_s is None else g_off_s
        return self._add(name, KIND_G, nodes_a, nodes_b, eye, -eye, g_on=g_on_s, g_off=g_off, group=group)

    def add_transformer(self, name, nodes_hv, nodes_lv, ratio_lv_per_hv, r_ohm_lv, l_h_lv, connection: str) -> int:
        """Two-winding transformer, leakage referred to the LV side.

        YNyn0: u_p = n v_HV,p - v_LV,p with n = V_LV/V_HV (phase to phase).
        Dyn1:  u_p = n (v_HV,p - v_HV,p-1) - v_LV,p with n = V_LV,phase / V_HV,line.
        """
        k_hv = np.zeros((3, 3))
        n = ratio_lv_per_hv
        if connection == "YNyn0":
            k_hv = n * np.eye(3)
        elif connection == "Dyn1":
            for p in range(3):
                k_hv[p, p] += n
                k_hv[p, (p + 2) % 3] -= n
        else:
            raise ValueError(f"transformer {name}: connection {connection!r}, expected YNyn0 or Dyn1")
        r = r_ohm_lv * np.eye(3)
        l = l_h_lv * np.eye(3)
        return self._add(name, KIND_RL, nodes_hv, nodes_lv, k_hv, -np.eye(3), r=r, l=l)

    # -- output --------------------------------------------------------------------------
    @property
    def n_nodes(self) -> int:
        return len(self.node_names)

    def freeze(self) -> FrozenElements:
        return FrozenElements(
            kind=np.array(self.kinds, dtype=np.int64),
            nodes=np.array(self.nodes, dtype=np.int64).reshape(-1, 6),
            incidence=np.array(self.incidence, dtype=np.float64).reshape(-1, 3, 6),
            r_ohm=np.array(self.r_ohm).reshape(-1, 3, 3),
            l_h=np.array(self.l_h).reshape(-1, 3, 3),
            c_f=np.array(self.c_f).reshape(-1, 3, 3),
            g_on_s=np.array(self.g_on_s).reshape(-1, 3, 3),
            g_off_s=np.array(self.g_off_s).reshape(-1, 3, 3),
            group=np.array(self.group, dtype=np.int64),
            group_closed=np.array(self.group_closed, dtype=np.bool_),
            names=list(self.names),
            node_names=list(self.node_names),
            group_names=list(self.group_names),
        )


@dataclass(frozen=True)
class FrozenElements:
    kind: np.ndarray
    nodes: np.ndarray
    incidence: np.ndarray
    r_ohm: np.ndarray
    l_h: np.ndarray
    c_f: np.ndarray
    g_on_s: np.ndarray
    g_off_s: np.ndarray
    group: np.ndarray
    group_closed: np.ndarray
    names: list
    node_names: list
    group_names: list

    @property
    def n(self) -> int:
        return len(self.kind)

    @property
    def n_nodes(self) -> int:
        return len(self.node_names)


def companion(el: FrozenElements, dt_s: float):
    """Trapezoidal companion matrices (Y, Hv, Hi, Hb) of every element, each (n, 3, 3).

    i_n = Y u_n + h_n,  h_{n+1} = Hv u_n + Hi i_n (trapezoidal step dt), or for RL
    elements h = Hb i_n before a backward-Euler half step (Hb = Y 2L/dt; same Y).
    G elements get Y from the closed/open state in the kernel (Hv = Hi = 0).
    """
    n = el.n
    y = np.zeros((n, 3, 3))
    hv = np.zeros((n, 3, 3))
    hi = np.zeros((n, 3, 3))
    hb = np.zeros((n, 3, 3))
    eye = np.eye(3)
    for e in range(n):
        if el.kind[e] == KIND_RL:
            a = el.r_ohm[e] + 2.0 * el.l_h[e] / dt_s
            ye = np.linalg.inv(a)
            y[e] = ye
            hv[e] = ye
            hi[e] = ye @ (2.0 * el.l_h[e] / dt_s - el.r_ohm[e])
            hb[e] = ye @ (2.0 * el.l_h[e] / dt_s)
        elif el.kind[e] == KIND_C:
            ye = 2.0 * el.c_f[e] / dt_s
            y[e] = ye
            hv[e] = -ye
            hi[e] = -eye
        else:
            y[e] = el.g_on_s[e] if (el.group[e] < 0 or el.group_closed[el.group[e]]) else el.g_off_s[e]
    return y, hv, hi, hb
