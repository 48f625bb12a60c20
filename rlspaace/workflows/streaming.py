"""Evaluation runs whose recording exceeds the memory limit: streamed to the result file.

The run goes chunk by chunk (Simulation.run(sink=...)) into resizable datasets of the
result file, inside its atomic write; the metrics are then computed per event window,
each window read back from the file alone. Memory is the recorder's buffer plus the
longest metric window, not the run. The numbers equal the in-memory path's bit for bit:
the samples are the same, and each window holds every sample the metrics look at (the
window, the sample before it and the decision samples before it).

Refused before the run (exit 2): a result that cannot fit the free disk space (checked
against the uncompressed size, an upper bound), and a metric window too long to read
back within the memory limit (simulation.metric_window_s shortens it).
"""

from __future__ import annotations

import contextlib
import math
import shutil
import signal
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from rlspaace import store
from rlspaace.engine import loop as K
from rlspaace.engine.simulate import (
    MEMORY_LIMIT_ENV,
    SIGNAL_UNITS,
    SIGNALS,
    MemoryLimitError,
    Trace,
    memory_limit_bytes,
    record_bytes,
)
from rlspaace.errors import UserError
from rlspaace.scenario.schema import Scenario
from rlspaace.sim.build import controller_rows
from rlspaace.sim.controllers import CONTROLLERS, controller
from rlspaace.sim.runner import Runner
from rlspaace.store import provenance
from rlspaace.store.errors import ResultFileError
from rlspaace.store.h5 import write_provenance
from rlspaace.store.results import write_metrics
from rlspaace.store.stream import RunWindow, RunWriter

#: free space kept beyond the estimate (the metric table, HDF5 metadata, other writers)
DISK_MARGIN_BYTES = 64 * 2**20
#: samples read before a window beyond the look-back the metrics need (float grid tolerance)
LOOKBACK_EXTRA = 4


#: controllers whose evaluation is one run of controller_rows(s, c): the ones that stream
STREAMED_CONTROLLERS = tuple(c for c in CONTROLLERS if controller(c).streamable)


class DiskSpaceError(UserError):
    """A streamed result would not fit the free disk space (exit 2, before the run)."""


def record_samples(s: Scenario) -> int:
    """Samples the recorder keeps of the evaluation run (the engine's count, one spare)."""
    sim = s.simulation
    every = int(round(sim.record_interval_effective_s / sim.dt_s))
    return sim.n_steps // every + 1


def record_estimate_bytes(s: Scenario) -> int:
    """What the in-memory recorder would allocate for the evaluation run (no node voltages)."""
    return record_bytes(record_samples(s), len(s.inverters), 0)


def needs_streaming(s: Scenario) -> bool:
    """True when the in-memory recording would exceed the memory limit."""
    return record_estimate_bytes(s) > memory_limit_bytes()


def _columns(inverter_names) -> dict[str, tuple[str, str]]:
    """The stored signals of a run, as workflows.run_record names them."""
    cols = {}
    for inv in inverter_names:
        for nm, un in zip(SIGNALS, SIGNAL_UNITS):
            cols[f"{inv}/{nm}"] = (un, "")
        cols[f"{inv}/error"] = ("pu", "x_sp - x")
    return cols


def _chunk_columns(inverter_names, inv: np.ndarray) -> dict[str, np.ndarray]:
    out = {}
    i_sp, i_x = SIGNALS.index("x_sp"), SIGNALS.index("x")
    for k, name in enumerate(inverter_names):
        for j, nm in enumerate(SIGNALS):
            out[f"{name}/{nm}"] = inv[:, k, j]
        out[f"{name}/error"] = inv[:, k, i_sp] - inv[:, k, i_x]
    return out


def _lookback_samples(s: Scenario) -> int:
    """Samples before an event the metrics read: the pre-event sample and the last
    decision before the event (one communication interval back)."""
    rec = s.simulation.record_interval_effective_s
    comm = max(s.comm_interval_of(inv.name) for inv in s.supervised_inverters) if s.supervised_inverters else rec
    return int(math.ceil(comm / rec - 1e-9)) + 1 + LOOKBACK_EXTRA


def window_bytes(s: Scenario) -> int:
    """Estimated peak of scoring the longest event window: its Trace and the metrics' own
    window-long temporaries (about as many arrays again)."""
    rec = s.simulation.record_interval_effective_s
    longest = max((w for _, w in s.evaluation_run().windows()), default=0.0)
    n = int(math.ceil(longest / rec)) + 2 + _lookback_samples(s)
    return 2 * record_bytes(n, max(1, len(s.supervised_inverters)), 0)


def _free_bytes(path: Path) -> int:
    p = path.parent
    while not p.exists() and p != p.parent:
        p = p.parent
    return shutil.disk_usage(p).free


def check_streaming(s: Scenario, out: Path, n_runs: int, controllers=()) -> None:
    """Refuse now what a streamed run would fail on later: a controller that cannot stream,
    disk space, the metric windows."""
    other = [c for c in controllers if c not in STREAMED_CONTROLLERS]
    if other:
        raise MemoryLimitError(
            f"scenario {s.name!r}: its runs exceed the memory limit ({record_estimate_bytes(s) / 2**30:.2f} GiB "
            f"> {memory_limit_bytes() / 2**30:.2f} GiB) and stream to disk, which controller(s) {other} do not "
            f"support (only {list(STREAMED_CONTROLLERS)}); shorten the run, raise simulation.record_interval_s, "
            f"or set {MEMORY_LIMIT_ENV} higher"
        )
    n = record_samples(s)
    raw = n_runs * 8 * n * (1 + len(s.inverters) * (K.N_REC + 1))  # time + signals + error per inverter
    free = _free_bytes(out)
    if free < raw + DISK_MARGIN_BYTES:
        raise DiskSpaceError(
            f"{out}: {n_runs} run(s) of {s.simulation.t_end_s:g} s recorded every "
            f"{s.simulation.record_interval_effective_s:g} s stream up to {raw / 2**30:.2f} GiB (uncompressed) to "
            f"disk, but {free / 2**30:.2f} GiB are free (+{DISK_MARGIN_BYTES / 2**20:.0f} MiB margin); raise "
            f"simulation.record_interval_s, shorten the run, or free space"
        )
    need, limit = window_bytes(s), memory_limit_bytes()
    if need > limit:
        raise MemoryLimitError(
            f"scenario {s.name!r}: the run streams to disk, but its longest metric window is read back whole: "
            f"{need / 2**20:.1f} MiB, above the limit of {limit / 2**20:.1f} MiB; set simulation.metric_window_s "
            f"(seconds scored after each event), raise simulation.record_interval_s, or set {MEMORY_LIMIT_ENV} higher"
        )


@contextlib.contextmanager
def _interrupts_between_writes() -> Iterator[Callable[[], None]]:
    """Ctrl-C / SIGTERM noted while a run streams, raised as KeyboardInterrupt only by the
    returned check, which the sink calls after each chunk is written: never inside an HDF5
    call. (A streamed simulate once ignored Ctrl-C for 30 s in a full test run; an exception
    cutting an HDF5 write is suspected, not reproduced.) Outside the main thread signals cannot be handled, and
    the check does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield lambda: None
        return
    noted: list[int] = []
    old = {
        sig: signal.signal(sig, lambda signum, frame: noted.append(signum)) for sig in (signal.SIGINT, signal.SIGTERM)
    }

    def check() -> None:
        if noted:
            raise KeyboardInterrupt

    try:
        yield check
        check()  # a signal during the last chunk
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


def stream_run(f, out: Path, runner: Runner, s: Scenario, controller: str, tables) -> RunWindow:
    """Run the evaluation events with `controller` straight into /runs/<controller> of `f`."""
    run = s.evaluation_run()
    sim = runner.simulation(
        run, controller_rows(s, controller), tables, record_interval_s=s.simulation.record_interval_effective_s
    )
    names = list(sim.inv_names)
    writer = RunWriter(f, controller, _columns(names), path=out)
    with _interrupts_between_writes() as check:

        def sink(t, inv, v):
            writer.append(t, _chunk_columns(names, inv))
            check()

        sim.run(run.t_end_s, sink=sink)
    sim.finish()
    writer.close({"wall_s": sim.wall_s})
    return RunWindow(writer.group)


def window_metrics(s: Scenario, runner: Runner, window: RunWindow, controller: str) -> list[dict]:
    """Runner.metrics of a stored run, each event's window read back on its own."""
    names = [inv.name for inv in s.supervised_inverters]
    keys = [f"{n}/{sig}" for n in names for sig in SIGNALS]
    back = _lookback_samples(s)

    def window_trace(ev, window_s: float) -> Trace:
        tol = 1e-9 * max(1.0, abs(ev.t_s))  # the metrics' own window test (rlspaace.analysis.metrics)
        i0 = window.index(ev.t_s - tol)
        i1 = window.index(ev.t_s + window_s - tol) + 1
        t, cols = window.read(i0 - back, i1, keys)
        inv = np.empty((t.shape[0], len(names), K.N_REC))
        for k, n in enumerate(names):
            for j, sig in enumerate(SIGNALS):
                inv[:, k, j] = cols[f"{n}/{sig}"]
        return Trace(t_s=t, inv=inv, v_node_v=np.zeros((t.shape[0], 0)), inverter_names=names)

    return runner.metrics(s.evaluation_run(), None, controller, window_trace=window_trace)


@contextlib.contextmanager
def _streamed_file(out: Path):
    """store.atomic_h5(out); an OSError of the streamed write (a full disk, also at the final
    flush) is a ResultFileError naming `out` (the temporary file is removed either way)."""
    try:
        with store.atomic_h5(out) as f:
            yield f
    except OSError as exc:
        raise ResultFileError(
            out,
            f"cannot be written while the run streams to it ({exc})",
            "free disk space, or choose another --output / --results-dir",
        ) from None


def simulate(s: Scenario, *, controller: str, tables, out: Path, t0: float) -> list[dict]:
    """workflows.simulate of a run above the memory limit: the result file and its metric rows."""
    check_streaming(s, out, 1, [controller])
    runner = Runner(s)
    with _streamed_file(out) as f:
        window = stream_run(f, out, runner, s, controller, tables)
        rows = window_metrics(s, runner, window, controller)
        write_provenance(
            f, provenance.from_scenario(s, command=f"simulate {controller}", wall_time_start_s=t0), "simulation"
        )
        write_metrics(f, rows)
    return rows


def evaluate(s: Scenario, *, controllers: list[str], tables, out: Path, t0: float, progress=None) -> list[dict]:
    """workflows.evaluate of runs above the memory limit: metric rows (the file is written)."""
    chosen = [c for c in CONTROLLERS if c in controllers and controller(c).available(s)]
    check_streaming(s, out, len(chosen), chosen)
    runner = Runner(s)
    rows: list[dict] = []
    with _streamed_file(out) as f:
        for c in chosen:
            t_c = time.perf_counter()
            window = stream_run(f, out, runner, s, c, tables if controller(c).needs_tables else None)
            rows.extend(window_metrics(s, runner, window, c))
            if progress is not None:
                progress({"controller": c, "wall_s": round(time.perf_counter() - t_c, 3)})
        write_provenance(f, provenance.from_scenario(s, command="evaluate", wall_time_start_s=t0), "evaluation")
        write_metrics(f, rows)
    return rows
