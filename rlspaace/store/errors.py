"""The store's exceptions: both are UserErrors (exit code 2 in the CLI, message, no traceback)."""

from __future__ import annotations

from pathlib import Path

from rlspaace.errors import UserError


class ResultFileError(UserError):
    """A result file (or the last_scenario pointer) that cannot be used; names the file."""

    def __init__(self, path: str | Path, problem: str, hint: str = ""):
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{path}: {problem}" + (f"; {hint}" if hint else ""))


class ResultsLocked(UserError):
    """Another live rlspaace process is writing into the same scenario results folder."""
