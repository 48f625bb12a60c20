"""Run a built plant: events in, recorded waveforms out (Python orchestration only)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rlspaace.control.layout import N_PAR as N_SUP_PAR
from rlspaace.control.layout import P_COMM_INTERVAL_S, make_par, new_state
from rlspaace.control.supplementary import end_run
from rlspaace.emt import kernel as K
from rlspaace.rl.tables import AgentTables
from rlspaace.emt.plant import TRACKED, Plant
from rlspaace.errors import DivergenceError, NetworkError, UserError


@dataclass(frozen=True)
class SetpointEvent:
    t_s: float
    inverter: str
    variable: str
    value_pu: float


@dataclass(frozen=True)
class SwitchEvent:
    """Close (closed=True) or open a switch group: S1..S4, a fault or a switched load."""

    t_s: float
    group: str
    closed: bool


@dataclass
class Trace:
    """Recorded waveforms. inv[:, k, K.R_*] per inverter (pu); v_node_v[:, node] (V)."""

    t_s: np.ndarray
    inv: np.ndarray
    v_node_v: np.ndarray
    inverter_names: list[str]
    wall_s: float = 0.0

    def signal(self, inverter: str, name: str) -> np.ndarray:
        return self.inv[:, self.inverter_names.index(inverter), SIGNALS.index(name)]


SIGNALS = ("x_sp", "x_sp_issued", "x", "i_d", "i_q", "v_d", "v_q", "p", "q", "omega", "m", "sat")
SIGNAL_UNITS = ("pu", "pu", "pu", "pu", "pu", "pu", "pu", "pu", "pu", "rad/s", "1", "1")


def steps_of(t_s: float, dt_s: float, what: str) -> int:
    """Integer number of steps in t_s; anything not a whole multiple of dt is an error."""
    n = round(t_s / dt_s)
    if abs(n * dt_s - t_s) > 1e-9 * max(abs(t_s), dt_s):
        raise UserError(f"{what} = {t_s} s is not an integer multiple of dt_s = {dt_s} s")
    return int(n)


class Simulation:
    """A plant with its state, events and one supplementary controller per inverter.

    `controllers` holds one settings row per inverter (rlspaace.control.layout.make_par;
    default: baseline at `comm_interval_s`); `tables` the RL-SPAACE agent tables.
    """

    def __init__(self, plant: Plant, events=(), comm_interval_s: float | None = None,
                 record_interval_s: float | None = None, record_nodes: bool = True,
                 from_rest: bool = False, controllers: np.ndarray | None = None,
                 tables: AgentTables | None = None, initial_state=None):
        self.plant = plant
        self.from_rest = from_rest
        self._initial_state = initial_state  # copied at every reset
        dt = plant.dt_s
        self.inv_names = [s.site.name for s in plant.inverters]
        n_inv = len(plant.inverters)
        if controllers is None:
            comm = comm_interval_s if comm_interval_s is not None else dt
            controllers = np.array([make_par("baseline", comm_interval_s=comm) for _ in range(n_inv)])
        self.sup_par = np.ascontiguousarray(np.asarray(controllers, dtype=np.float64).reshape(n_inv, N_SUP_PAR))
        self.sup_every = np.array([steps_of(float(r[P_COMM_INTERVAL_S]), dt, "comm_interval_s")
                                   for r in self.sup_par], dtype=np.int64).reshape(n_inv)
        self.tables = tables if tables is not None else AgentTables.dummy()
        self.rec_every = steps_of(record_interval_s if record_interval_s is not None else dt, dt,
                                  "record_interval_s")
        self.sup_var = np.array([TRACKED.index(s.control.tracked) for s in plant.inverters], dtype=np.int64)
        self.record_nodes = record_nodes
        rows = []
        for ev in events:
            step = max(1, int(math.ceil(ev.t_s / dt - 1e-9)))
            if isinstance(ev, SetpointEvent):
                if ev.inverter not in self.inv_names:
                    raise UserError(f"event at {ev.t_s} s names inverter {ev.inverter!r}; "
                                    f"the plant has {self.inv_names}")
                rows.append((step, K.EV_SETPOINT, self.inv_names.index(ev.inverter),
                             TRACKED.index(ev.variable), ev.value_pu))
            elif isinstance(ev, SwitchEvent):
                if ev.group not in plant.asm.groups:
                    raise UserError(f"event at {ev.t_s} s switches {ev.group!r}; "
                                    f"known: {sorted(plant.asm.groups)}")
                rows.append((step, K.EV_GROUP, plant.asm.groups[ev.group], 0, float(ev.closed)))
            else:
                raise TypeError(ev)
        rows.sort(key=lambda r: (r[0], r[1]))
        self.ev_step = np.array([r[0] for r in rows], dtype=np.int64)
        self.ev_kind = np.array([r[1] for r in rows], dtype=np.int64)
        self.ev_i0 = np.array([r[2] for r in rows], dtype=np.int64)
        self.ev_i1 = np.array([r[3] for r in rows], dtype=np.int64)
        self.ev_val = np.array([r[4] for r in rows], dtype=np.float64)
        self.reset()

    def reset(self):
        p = self.plant
        if self._initial_state is not None:
            self.state = type(self._initial_state)(*[a.copy() for a in self._initial_state])
        else:
            self.state = p.rest_state() if self.from_rest else p.initial_state()
        n_inv = len(p.inverters)
        self.xsp = np.zeros((n_inv, 4))
        for k, s in enumerate(p.inverters):
            c = s.control
            self.xsp[k] = (c.i_d_pu, c.i_q_pu, c.v_d_pu, c.v_q_pu)
        self.issued = np.array([self.xsp[k, self.sup_var[k]] for k in range(n_inv)])
        self.ev_next = np.zeros(1, dtype=np.int64)
        self.sup_st = new_state(n_inv)
        self.step = 1
        self.stopped_early = False

    def finish(self):
        """Close the supplementary controllers' bookkeeping (a running transient is truncated)."""
        for k in range(self.sup_st.shape[0]):
            end_run(self.sup_st[k])

    def run(self, t_end_s: float, rng: np.random.Generator | None = None, learn: bool = False,
            epsilon: float = 0.0, stop_when_done: bool = False) -> Trace:
        """Simulate from the present step to t_end_s; raises DivergenceError on blow-up.

        learn/epsilon/rng go to RL-SPAACE; stop_when_done ends a training episode once
        every RL agent's transient after the last event has ended.
        """
        import time

        if rng is None:
            rng = np.random.default_rng(0)  # drawn from only when learning with epsilon > 0
        p = self.plant
        n_end = steps_of(t_end_s, p.dt_s, "t_end_s") if t_end_s > 0 else 0
        n_steps = n_end - self.step + 1
        if n_steps <= 0:
            raise UserError(f"t_end_s = {t_end_s} s is not after the present time")
        n_rec = n_steps // self.rec_every + 1
        rec_t = np.full(n_rec, np.nan)
        rec_inv = np.zeros((n_rec, len(p.inverters), K.N_REC))
        rec_v = np.zeros((n_rec, p.net.n_nodes if self.record_nodes else 0))
        rec_next = np.zeros(1, dtype=np.int64)
        diag = np.zeros(4)
        t0 = time.perf_counter()
        stop_step = int(self.ev_step.max()) if (stop_when_done and len(self.ev_step)) else -1
        status = K.run(p.net, self.state, p.inv_par, p.inv_conv, p.inv_cap, self.sup_var,
                       self.sup_every, self.xsp, self.issued, self.sup_par, self.sup_st,
                       *self.tables.arrays(), rng, bool(learn), float(epsilon), stop_step,
                       bool(self.from_rest and self.step == 1),
                       self.ev_step, self.ev_kind, self.ev_i0,
                       self.ev_i1, self.ev_val, self.ev_next, self.step, n_steps, p.dt_s,
                       self.rec_every, rec_t, rec_inv, rec_v, rec_next, p.v_bound, 50.0, diag)
        wall = time.perf_counter() - t0
        if status == K.STATUS_SINGULAR:
            raise NetworkError(f"singular network matrix at t = {diag[0] * p.dt_s:.6f} s, "
                               f"node {p._node_name(int(diag[2]))} has no path to ground")
        if status == K.STATUS_DIVERGED:
            t = diag[0] * p.dt_s
            if diag[1] == 0:
                what = f"node {p._node_name(int(diag[2]))} voltage {diag[3]:.4g} V"
            else:
                what = f"inverter {self.inv_names[int(diag[2])]} current {diag[3]:.4g} pu"
            raise DivergenceError(f"simulation diverged at t = {t:.6f} s: {what} (NaN or beyond bound)")
        self.stopped_early = status == K.STATUS_EARLY_STOP
        self.step = int(self.state.step[0])
        m = int(rec_next[0])
        return Trace(t_s=rec_t[:m], inv=rec_inv[:m], v_node_v=rec_v[:m], inverter_names=self.inv_names,
                     wall_s=wall)
