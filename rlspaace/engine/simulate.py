"""Run a built plant: events in, recorded waveforms out (Python orchestration only).

The numba loop (rlspaace.engine.loop.run) is called in chunks of at most `chunk_steps`
steps; between chunks Python gets control back, so a caller's stop predicate can end
the run and Ctrl-C (KeyboardInterrupt) takes effect. Chunking changes no result.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rlspaace.control.supplementary import end_run
from rlspaace.emt.plant import TRACKED, Plant
from rlspaace.engine import loop as K
from rlspaace.errors import DivergenceError, NetworkError, UserError
from rlspaace.rl.tables import AgentTables
from rlspaace.slots import (
    ERR_BAD_KIND,
    ERR_NONE,
    ERR_NONFINITE,
    ERR_POOL_FULL,
    ERR_TABLE_SHAPE,
    P_COMM_INTERVAL_S,
    P_DELAY_INTERVALS,
    ST_ERROR,
    ST_STATE,
    make_baseline_par,
    new_state,
)
from rlspaace.slots import N_PAR as N_SUP_PAR

#: Steps per call of the numba loop: ~0.1 s of wall time, a negligible share of Python
#: overhead per call (measured in the branch report), and Ctrl-C is honoured within it.
CHUNK_STEPS = 16384
#: recorder buffer of a run with a sink (Simulation.run(sink=...)): its chunks are shortened
#: so one chunk's samples fit, and memory stays this size whatever the run's length
SINK_BUFFER_BYTES = 2 * 2**20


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


SIGNALS = (
    "x_sp",
    "x_sp_issued",
    "x",
    "i_d",
    "i_q",
    "v_d",
    "v_q",
    "p",
    "q",
    "omega",
    "m",
    "sat",
    "x_ref",
    "i_abc_max",
    "v_pcc",
    "v_pcc_min",
    "v_pcc_max",
    "v_pcc_a",
    "v_pcc_b",
    "v_pcc_c",
    "i_a",
    "i_b",
    "i_c",
)
SIGNAL_UNITS = (
    "pu",
    "pu",
    "pu",
    "pu",
    "pu",
    "pu",
    "pu",
    "pu",
    "pu",
    "rad/s",
    "1",
    "1",
    "pu",
    "pu",
    "pu",
    "pu",
    "pu",
    "pu",
    "pu",
    "pu",
    "pu",
    "pu",
    "pu",
)
assert len(SIGNALS) == len(SIGNAL_UNITS) == K.N_REC


@dataclass
class Trace:
    """Recorded waveforms. inv[:, k, SIGNALS.index(name)] per inverter (pu); v_node_v[:, node] (V).

    x_ref is the tracked variable's reference as the primary controller applies it
    (x_sp_issued after the channel delay); i_abc_max the largest |phase current| of the
    converter since the previous record (pu of the peak base current); v_pcc the space-vector
    magnitude of the inverter's MV bus voltage (pu of the bus's peak phase base) at the
    record instant, v_pcc_min / v_pcc_max its extremes since the previous record.
    """

    t_s: np.ndarray
    inv: np.ndarray
    v_node_v: np.ndarray
    inverter_names: list[str]
    wall_s: float = 0.0

    def signal(self, inverter: str, name: str) -> np.ndarray:
        return self.inv[:, self.inverter_names.index(inverter), SIGNALS.index(name)]


#: environment variable raising (or lowering) the recorder's memory limit, GiB
MEMORY_LIMIT_ENV = "RLSPAACE_MEMORY_LIMIT_GB"
#: default limit of one run's recorded waveforms: a quarter of a small 16 GiB machine
DEFAULT_MEMORY_LIMIT_GB = 4.0


class MemoryLimitError(UserError):
    """A run's recorded waveforms would exceed the memory limit (exit 2, before allocation)."""


class ControllerError(UserError):
    """A supplementary controller flagged an error the run cannot be trusted with (exit 2)."""


def memory_limit_bytes() -> int:
    """The recorder's limit: $RLSPAACE_MEMORY_LIMIT_GB GiB, else DEFAULT_MEMORY_LIMIT_GB."""
    raw = os.environ.get(MEMORY_LIMIT_ENV, "")
    if not raw.strip():
        return int(DEFAULT_MEMORY_LIMIT_GB * 2**30)
    try:
        gb = float(raw)
    except ValueError:
        gb = float("nan")
    if not (gb > 0 and math.isfinite(gb)):
        raise UserError(f"{MEMORY_LIMIT_ENV} = {raw!r}: expected a positive number of GiB")
    return int(gb * 2**30)


def record_bytes(n_rec: int, n_inv: int, n_nodes: int) -> int:
    """Bytes the recorder allocates: per sample the time, N_REC signals per inverter and one
    voltage per recorded node, 8 bytes each."""
    return 8 * int(n_rec) * (1 + int(n_inv) * K.N_REC + int(n_nodes))


def check_record_memory(n_rec: int, n_inv: int, n_nodes: int, record_interval_s: float, t_run_s: float) -> int:
    """record_bytes(...), or MemoryLimitError above memory_limit_bytes(): recording is never
    decimated silently; the message says how to make the run fit."""
    need = record_bytes(n_rec, n_inv, n_nodes)
    limit = memory_limit_bytes()
    if need > limit:
        raise MemoryLimitError(
            f"a run of {t_run_s:g} s recorded every {record_interval_s:g} s keeps {n_rec} samples of "
            f"{n_inv} inverter(s) x {K.N_REC} signals"
            + (f" and {n_nodes} node voltages" if n_nodes else "")
            + f": {need / 2**30:.2f} GiB, above the limit of {limit / 2**30:.2f} GiB; raise "
            f"simulation.record_interval_s, shorten the run, or set {MEMORY_LIMIT_ENV} higher"
        )
    return need


def steps_of(t_s: float, dt_s: float, what: str) -> int:
    """Integer number of steps in t_s; anything not a whole multiple of dt is an error."""
    n = round(t_s / dt_s)
    if abs(n * dt_s - t_s) > 1e-9 * max(abs(t_s), dt_s):
        raise UserError(f"{what} = {t_s} s is not an integer multiple of dt_s = {dt_s} s")
    return int(n)


class Simulation:
    """A plant with its state, events and one supplementary controller per inverter.

    `controllers` holds one settings row per inverter (rlspaace.slots.make_par; default:
    baseline at `comm_interval_s`, no channel delay); `tables` the RL-SPAACE agent tables.
    """

    def __init__(
        self,
        plant: Plant,
        events=(),
        comm_interval_s: float | None = None,
        record_interval_s: float | None = None,
        record_nodes: bool = True,
        from_rest: bool = False,
        controllers: np.ndarray | None = None,
        tables: AgentTables | None = None,
        initial_state=None,
    ):
        self.plant = plant
        self.from_rest = from_rest
        self._initial_state = initial_state  # copied at every reset
        dt = plant.dt_s
        self.inv_names = [s.site.name for s in plant.inverters]
        n_inv = len(plant.inverters)
        if controllers is None:
            comm = comm_interval_s if comm_interval_s is not None else dt
            controllers = np.array([make_baseline_par(comm_interval_s=comm, delay_intervals=0) for _ in range(n_inv)])
        self.sup_par = np.ascontiguousarray(np.asarray(controllers, dtype=np.float64).reshape(n_inv, N_SUP_PAR))
        self.sup_every = np.array(
            [steps_of(float(r[P_COMM_INTERVAL_S]), dt, "comm_interval_s") for r in self.sup_par], dtype=np.int64
        ).reshape(n_inv)
        self.sup_delay = np.array([int(r[P_DELAY_INTERVALS]) for r in self.sup_par], dtype=np.int64).reshape(n_inv)
        self.tables = tables if tables is not None else AgentTables.dummy()
        self.rec_every = steps_of(record_interval_s if record_interval_s is not None else dt, dt, "record_interval_s")
        self.sup_var = np.array([TRACKED.index(s.control.tracked) for s in plant.inverters], dtype=np.int64)
        self.record_nodes = record_nodes
        # uint32 node and element indices, as the plant's Net (see Plant: no negative-index
        # fix-up in the per-step code)
        self.inverters = K.Inverters(
            par=plant.inv_par,
            conv=plant.inv_conv.astype(np.uint32),
            cap=plant.inv_cap.astype(np.uint32),
            pcc=plant.inv_pcc.astype(np.uint32),
            pcc_v_base_v=np.array(
                [plant.asm.bus_v_base_kv[s.site.bus] * 1e3 * math.sqrt(2.0 / 3.0) for s in plant.inverters]
            ).reshape(n_inv),
        )
        rows = []
        for ev in events:
            step = max(1, int(math.ceil(ev.t_s / dt - 1e-9)))
            if isinstance(ev, SetpointEvent):
                if ev.inverter not in self.inv_names:
                    raise UserError(
                        f"event at {ev.t_s} s names inverter {ev.inverter!r}; the plant has {self.inv_names}"
                    )
                rows.append(
                    (step, K.EV_SETPOINT, self.inv_names.index(ev.inverter), TRACKED.index(ev.variable), ev.value_pu)
                )
            elif isinstance(ev, SwitchEvent):
                if ev.group not in plant.asm.groups:
                    raise UserError(f"event at {ev.t_s} s switches {ev.group!r}; known: {sorted(plant.asm.groups)}")
                rows.append((step, K.EV_GROUP, plant.asm.groups[ev.group], 0, float(ev.closed)))
            else:
                raise TypeError(ev)
        rows.sort(key=lambda r: (r[0], r[1]))
        self.ev_step = np.array([r[0] for r in rows], dtype=np.int64)
        self.ev_kind = np.array([r[1] for r in rows], dtype=np.int64)
        self.ev_i0 = np.array([r[2] for r in rows], dtype=np.int64)
        self.ev_i1 = np.array([r[3] for r in rows], dtype=np.int64)
        self.ev_val = np.array([r[4] for r in rows], dtype=np.float64)
        #: step of the last event (None without events)
        self.last_event_step = int(self.ev_step.max()) if len(self.ev_step) else None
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
        # the command channel starts full of the initial set point
        self.ring = np.repeat(self.issued[:, None], int(self.sup_delay.max(initial=0)) + 1, axis=1)
        self.n_dec = np.zeros(n_inv, dtype=np.int64)
        self.acc = np.zeros((n_inv, 3))
        K.reset_acc(self.acc)
        self.ev_next = np.zeros(1, dtype=np.int64)
        self.sup_st = new_state(n_inv)
        self.step = 1
        self.stopped_early = False
        self._lean = None  # advance()'s engine arguments, built on first use

    @property
    def step_done(self) -> int:
        """Index of the last simulated step (0 before the first)."""
        return self.step - 1

    def finish(self):
        """Close the supplementary controllers' bookkeeping (a running transient is truncated)."""
        for k in range(self.sup_st.shape[0]):
            end_run(self.sup_st[k])

    def run(
        self,
        t_end_s: float,
        rng: np.random.Generator | None = None,
        learn: bool = False,
        epsilon: float = 0.0,
        stop: Callable[[Simulation], bool] | None = None,
        chunk_steps: int = CHUNK_STEPS,
        sink: Callable[[np.ndarray, np.ndarray, np.ndarray], None] | None = None,
        buffer_bytes: int = SINK_BUFFER_BYTES,
    ) -> Trace:
        """Simulate from the present step to t_end_s; raises DivergenceError on blow-up.

        learn/epsilon/rng go to the supplementary controllers. `stop(sim)` is asked after
        every chunk of at most `chunk_steps` steps and after every decision that changed
        one of its `watch_slots` (an optional attribute: rlspaace.slots ST_* indices), and
        after `stop.steps_to_check(sim)` steps if it has that method and it gives a number; when
        it returns True the run ends there and `stopped_early` is set.

        `sink(t_s, inv, v_node_v)`, if given, receives each chunk's recorded samples (the
        Trace arrays of that chunk; views into a buffer reused afterwards, so copy what is
        kept) and the returned Trace is empty (wall_s set): the recorder then holds at most
        ~`buffer_bytes` (chunks are shortened to fit) and the memory limit does not apply.
        The samples are the in-memory run's, bit for bit (chunking changes no result).
        """
        if rng is None:
            rng = np.random.default_rng(0)  # drawn from only when learning with epsilon > 0
        if chunk_steps < 1:
            raise ValueError(f"chunk_steps must be >= 1, got {chunk_steps}")
        p = self.plant
        n_end = steps_of(t_end_s, p.dt_s, "t_end_s") if t_end_s > 0 else 0
        n_steps = n_end - self.step + 1
        if n_steps <= 0:
            raise UserError(f"t_end_s = {t_end_s} s is not after the present time")
        n_rec = n_steps // self.rec_every + 1
        n_nodes = p.net.n_nodes if self.record_nodes else 0
        if sink is None:
            check_record_memory(n_rec, len(p.inverters), n_nodes, self.rec_every * p.dt_s, n_steps * p.dt_s)
        else:
            # a chunk of n steps records at most n // every + 1 samples: the buffer never overflows
            rows = max(1, int(buffer_bytes) // record_bytes(1, len(p.inverters), n_nodes))
            chunk_steps = max(1, min(chunk_steps, (rows - 1) * self.rec_every if rows > 1 else 1))
            n_rec = min(n_rec, chunk_steps // self.rec_every + 1)
        rec = K.Recorder(
            every=self.rec_every,
            t=np.full(n_rec, np.nan),
            inv=np.zeros((n_rec, len(p.inverters), K.N_REC)),
            v=np.zeros((n_rec, p.net.n_nodes if self.record_nodes else 0)),
            next=np.zeros(1, dtype=np.int64),
            acc=self.acc,
        )
        watch = np.array(getattr(stop, "watch_slots", ()) if stop is not None else (), dtype=np.int64)
        sup = self.engine_supervision(watch)
        ev = self.engine_events()
        diag = np.zeros(4)
        guard = K.Guard(p.v_bound, K.I_BOUND_PU, diag)
        self.stopped_early = False
        t0 = time.perf_counter()
        try:
            while self.step <= n_end:
                # fetched per chunk: a caller may have reallocated the pool in between
                tab = K.Tables(*self.tables.arrays())
                n = min(chunk_steps, n_end - self.step + 1)
                due = getattr(stop, "steps_to_check", None)
                if due is not None and (k := due(self)) is not None:
                    n = min(n, k)  # the predicate asked to be called after k steps
                status = K.run(
                    p.net,
                    self.state,
                    self.inverters,
                    sup,
                    tab,
                    ev,
                    rec,
                    K.Learning(rng, bool(learn), float(epsilon)),
                    K.Span(self.step, n, p.dt_s, bool(self.from_rest and self.step == 1)),
                    guard,
                )
                if status in (K.STATUS_OK, K.STATUS_WATCH):
                    self.step = int(self.state.step[0])
                self._raise_on(status, diag)
                if sink is not None:
                    m = int(rec.next[0])
                    sink(rec.t[:m], rec.inv[:m], rec.v[:m])
                    rec.next[0] = 0
                if stop is not None and stop(self):
                    self.stopped_early = self.step <= n_end
                    break
        finally:
            self.wall_s = time.perf_counter() - t0
            m = int(rec.next[0])
            self._last_trace = Trace(
                t_s=rec.t[:m], inv=rec.inv[:m], v_node_v=rec.v[:m], inverter_names=self.inv_names, wall_s=self.wall_s
            )
        self.check_controller_errors(learn)
        return self._last_trace

    def check_controller_errors(self, learn: bool) -> list[str]:
        """The supplementary controllers' error flags (st[ST_ERROR]) after a run, per code:

        * ERR_TABLE_SHAPE: the tables do not fit the settings, so the controller passed set
          points through unchanged and its numbers would be the baseline's: ControllerError.
        * ERR_BAD_KIND: a settings row of no known controller kind (a build bug): RuntimeError.
        * ERR_NONFINITE: x or x_sp was NaN/inf at a decision: DivergenceError.
        * ERR_POOL_FULL: one observed transition was not recorded (learning only; greedy runs
          never write the pool). Benign for the run itself; returned as a report line, and
          the trainer, which sizes the pool, decides what to do with it.
        """
        reports = []
        for k, name in enumerate(self.inv_names):
            code = int(self.sup_st[k, ST_ERROR])
            if code == ERR_NONE:
                continue
            if code == ERR_TABLE_SHAPE:
                t = self.tables
                raise ControllerError(
                    f"inverter {name}: the agent tables ({t.n_agents} agent(s), {t.n_states} states, {t.n_actions} "
                    f"actions) do not fit its RL-SPAACE settings; its set points were passed through unchanged, "
                    f"so the run is refused (retrain on this scenario)"
                )
            if code == ERR_NONFINITE:
                raise DivergenceError(
                    f"inverter {name}: its tracked variable or set point became NaN or infinite "
                    f"before t = {self.step_done * self.plant.dt_s:.6f} s"
                )
            if code == ERR_POOL_FULL:
                reports.append(f"inverter {name}: the successor pool was full; a transition was not recorded")
                continue
            if code == ERR_BAD_KIND:
                raise RuntimeError(f"inverter {name}: its controller settings row has no known controller kind")
            raise RuntimeError(f"inverter {name}: unknown controller error code {code}")
        return reports

    # -- lean stepping (rlspaace.env): no recording, arguments built once per reset --------
    def engine_supervision(self, watch: np.ndarray | None = None) -> K.Supervision:
        """The engine's view of the supervisory state (the arrays themselves, not copies)."""
        if watch is None:
            watch = np.zeros(0, dtype=np.int64)
        return K.Supervision(
            var=self.sup_var,
            every=self.sup_every,
            delay=self.sup_delay,
            xsp=self.xsp,
            issued=self.issued,
            par=self.sup_par,
            st=self.sup_st,
            ring=self.ring,
            n_dec=self.n_dec,
            watch=watch,
        )

    def engine_events(self) -> K.Events:
        """The engine's view of the event schedule (the arrays themselves)."""
        return K.Events(
            step=self.ev_step, kind=self.ev_kind, i0=self.ev_i0, i1=self.ev_i1, val=self.ev_val, next=self.ev_next
        )

    def lean_recorder(self) -> K.Recorder:
        """A recorder with no rows: the divergence checks run, nothing is kept (training, envs)."""
        return K.Recorder(
            every=self.rec_every,
            t=np.zeros(0),
            inv=np.zeros((0, len(self.plant.inverters), K.N_REC)),
            v=np.zeros((0, 0)),
            next=np.zeros(1, dtype=np.int64),
            acc=self.acc,
        )

    def advance(self, n_steps: int, rng: np.random.Generator, learn: bool = False, epsilon: float = 0.0) -> None:
        """Simulate the next `n_steps` steps without recording; the divergence checks run
        at every record interval as in run(). Raises DivergenceError or NetworkError."""
        p = self.plant
        if self._lean is None:
            rec, sup, ev = self.lean_recorder(), self.engine_supervision(), self.engine_events()
            guard = K.Guard(p.v_bound, K.I_BOUND_PU, np.zeros(4))
            self._lean = (rec, sup, ev, K.Tables(*self.tables.arrays()), guard, None)
        rec, sup, ev, tab, guard, entry = self._lean
        diag = guard.diag
        args = (
            p.net,
            self.state,
            self.inverters,
            sup,
            tab,
            ev,
            rec,
            K.Learning(rng, bool(learn), float(epsilon)),
            K.Span(int(self.step), int(n_steps), float(p.dt_s), bool(self.from_rest and self.step == 1)),
            guard,
        )
        if entry is None:
            status = K.run(*args)
            # the compiled loop for exactly these argument types: calling it directly skips
            # the dispatcher's type resolution, half of a one-interval call's cost
            sig = tuple(K.run.typeof_pyval(a) for a in args)
            cres = K.run.overloads.get(sig)
            # (numba's CompileResult.entry_point; the dispatcher itself if a numba lacks it)
            self._lean = (rec, sup, ev, tab, guard, getattr(cres, "entry_point", None) or K.run)
        else:
            status = entry(*args)
        if status in (K.STATUS_OK, K.STATUS_WATCH):
            self.step = int(self.state.step[0])
        self._raise_on(status, diag)

    def awaits_action(self, k: int) -> bool:
        """True if inverter k's external controller (slots.KIND_EXTERNAL) classified a
        decision at the last decision step and waits for act_external."""
        return bool(self.sup_st[k, ST_STATE] >= 0.0)

    def act_external(self, k: int, m: float) -> float:
        """Answer inverter k's awaited decision with `m` (eq. 1): x'_sp goes on the command
        channel as if decide() had returned it; returns x'_sp. Call it between steps,
        right after the decision step (awaits_action(k) true)."""
        if not self.awaits_action(k):
            raise ValueError(f"inverter {self.inv_names[k]} awaits no decision at step {self.step_done}")
        return float(
            K.act_external(
                self.sup_par,
                self.sup_st,
                float(m),
                self.state.inv_st,
                self.issued,
                self.ring,
                self.n_dec,
                int(k),
                int(self.sup_var[k]),
                int(self.sup_delay[k]),
            )
        )

    def _raise_on(self, status: int, diag: np.ndarray) -> None:
        p = self.plant
        if status == K.STATUS_SINGULAR:
            # the LU's test is relative to the largest conductance: a floating node, or one
            # conductance (e.g. a near-zero fault resistance) that dwarfs the rest
            raise NetworkError(
                f"singular network matrix at t = {diag[0] * p.dt_s:.6f} s at node "
                f"{p._node_name(int(diag[2]))}: it has no path to ground, or the network's "
                f"conductances span more than the solver's range (1e14; a fault resistance "
                f"must be at least 1e-6 ohm)"
            )
        if status == K.STATUS_DIVERGED:
            t = diag[0] * p.dt_s
            if diag[1] == 0:
                what = f"node {p._node_name(int(diag[2]))} voltage {diag[3]:.4g} V"
            else:
                what = f"inverter {self.inv_names[int(diag[2])]} current {diag[3]:.4g} pu"
            raise DivergenceError(f"simulation diverged at t = {t:.6f} s: {what} (NaN or beyond bound)")
