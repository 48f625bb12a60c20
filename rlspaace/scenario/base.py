"""Shared pieces of the scenario models: the strict base model, error helpers, number rules."""

from __future__ import annotations

import difflib

from pydantic import BaseModel, ConfigDict

from rlspaace.errors import ScenarioError

#: bounds on the sizes of a scenario's lists (checked at validation; the shipped cases use
#: at most 3 inverters, 2 events and 3 distributions)
MAX_INVERTERS = 32
MAX_EVENTS = 256
MAX_DISTRIBUTIONS = 64


class ScenarioConsistencyError(ScenarioError):
    """Cross-field validation failed; ``issues`` holds ``(field_path, message)`` pairs."""

    def __init__(self, issues: list[tuple[str, str]]):
        self.issues = issues
        super().__init__("; ".join(f"{p}: {m}" for p, m in issues))


class Model(BaseModel):
    """Frozen, no unknown keys, no NaN/inf, strict numbers (a bool is not an int or a float)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, populate_by_name=True, strict=True)


def nested_error(issues: list[tuple[str, str]]) -> ValueError:
    """Error for a rule inside a submodel: pydantic locates the submodel, the loader
    appends the field named before the first colon (see load._format_error)."""
    field, message = issues[0]
    return ValueError(f"{field}: {message}")


def unknown(value: object, valid: list[str], what: str) -> str:
    """'x' is not a <what>; expected one of [...]; did you mean ...?"""
    msg = f"{value!r} is not {what}; expected one of {valid}, received {value!r}"
    if isinstance(value, str):
        close = difflib.get_close_matches(value, [str(v) for v in valid], n=1, cutoff=0.5)
        if close:
            msg += f"; did you mean {close[0]!r}?"
    return msg


def multiple_of(interval_s: float, dt_s: float, rel_tol: float = 1e-9) -> int | None:
    """``interval_s / dt_s`` as an int if it is a positive integer within ``rel_tol``, else None."""
    ratio = interval_s / dt_s
    n = round(ratio)
    if n >= 1 and abs(ratio - n) <= rel_tol * ratio:
        return n
    return None


def linspace(a: float, b: float, n: int) -> list[float]:
    return [round(a + (b - a) * i / (n - 1), 10) for i in range(n)]
