"""The progress bar draws on a terminal without a thread of its own (no thread of ours runs
beside the episodes)."""

from __future__ import annotations

import io
import threading

from rich.console import Console

from rlspaace.cli.progress import ProgressBar


def test_the_bar_draws_on_a_terminal_without_a_thread():
    out = io.StringIO()
    before = threading.active_count()
    with ProgressBar("training", console=Console(file=out, force_terminal=True, width=100)) as bar:
        assert threading.active_count() == before
        for k in range(1, 51):
            bar.step(k, 50)
    text = out.getvalue()
    assert "training" in text and "50/50" in text
