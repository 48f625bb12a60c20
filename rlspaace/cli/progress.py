"""Progress on stderr: a rich progress bar with ETA, or one line per report (``-v``).

Training reports dicts with ``episode`` and ``of`` (rlspaace.sim.library.train_tables); the tuner
and random evaluation report ``(done, total)``. Without a terminal (pipes, tests) the bar
is not drawn; with ``verbose`` every report is a line.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn


def progress_line(info: dict) -> str:
    """One progress report as `key value` pairs, floats shortened."""
    parts = []
    for key, value in info.items():
        if isinstance(value, float):
            value = f"{value:.4g}"
        parts.append(f"{key} {value}")
    return "  ".join(parts)


#: the bar is redrawn at most this often (at a step; there is no refresh thread)
REDRAW_S = 0.1


class ProgressBar:
    """Context manager; call ``episode(info)`` (training dicts) or ``step(done, total)``.

    `verbose` prints every report as a line (no bar); `echo(text)` prints a line (default:
    stderr)."""

    def __init__(
        self,
        label: str,
        *,
        verbose: bool = False,
        echo: Callable[[str], None] | None = None,
        console: Console | None = None,
    ):
        self.label = label
        self.verbose = verbose
        self.echo = echo or (lambda text: print(text, file=sys.stderr, flush=True))
        self.console = console or Console(stderr=True)
        self._progress: Progress | None = None
        self._task = None
        self._drawn_s = -float("inf")

    def __enter__(self) -> ProgressBar:
        if not self.verbose:
            self._progress = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                TextColumn("{task.fields[extra]}"),
                console=self.console,
                transient=False,
                disable=not self.console.is_terminal,
                # redrawn at each step, not by a thread of its own: no thread of ours runs
                # beside the episodes (the workers start from a fork server either way)
                auto_refresh=False,
            )
            self._progress.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        if self._progress is not None:
            self._progress.__exit__(*exc)
            self._progress = None

    def step(self, done: int, total: int, extra: str = "") -> None:
        """`done` of `total` finished."""
        if self.verbose:
            self.echo(f"{self.label} {done}/{total}" + (f"  {extra}" if extra else ""))
            return
        if self._progress is None:
            return
        if self._task is None:
            self._task = self._progress.add_task(self.label, total=total, extra=extra)
        self._progress.update(self._task, completed=done, total=total, extra=extra)
        now = time.monotonic()
        if now - self._drawn_s >= REDRAW_S or done >= total:
            self._progress.refresh()
            self._drawn_s = now

    def episode(self, info: dict) -> None:
        """A training report: a line with ``-v``, else the bar (with the episode return)."""
        if self.verbose:
            self.echo(progress_line(info))
            return
        if "episode" in info and "of" in info:
            ret = info.get("ret")
            extra = f"return {ret:.4g}" if isinstance(ret, (int, float)) else ""
            if "seed" in info:
                extra = f"seed {info['seed']}  " + extra
            self.step(int(info["episode"]), int(info["of"]), extra)
