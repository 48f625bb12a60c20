"""The operating points a scenario commands, and their feasibility in the start check's words.

The start check (rlspaace.analysis.operating_point) looks at t = 0 only. A scenario also
commands the set point every set-point event moves to, and training starts and steps between
the extremes of its set-point distributions. Each of those is solved here as the discrete
phasor steady state of the plant with those set points (no EMT), and checked with the same
`feasibility` rule: a limit exceeded is "infeasible" (the plant cannot hold that point: the
limiter saturates), within LIMIT_MARGIN of it or a PCC outside the band is a "warning".

What is covered: set-point steps and ramps of `events` (their targets, cumulative in time
order) and the setpoint_increase / _decrease / _ramp distributions of `training` (from_pu,
from_max_pu, to_min_pu and to_max_pu, every inverter of the distribution at the same
extreme; an extreme equal to the start is the start check's). Loads and faults are
disturbances, not commanded points: not checked here.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from rlspaace.analysis import operating_point as op
from rlspaace.errors import NetworkError
from rlspaace.scenario.schema import Scenario
from rlspaace.sim.build import build_plant

#: distribution kinds whose set points are checked (their target and start fields)
_STEP_DISTRIBUTIONS = ("setpoint_increase", "setpoint_decrease", "setpoint_ramp")


@dataclass(frozen=True)
class CommandedPoint:
    """One operating point the scenario commands: where it comes from, its set points
    ((inverter, variable, value_pu), the ones that differ from the start) and its findings."""

    where: str  # e.g. "after event 'increase' (t = 0.2 s)", "at training.distributions[0].to_max_pu"
    setpoints: tuple[tuple[str, str, float], ...]
    findings: tuple[op.Finding, ...]

    @property
    def verdict(self) -> str:
        return op.verdict(list(self.findings))


def _with_setpoints(s: Scenario, setpoints: dict[tuple[str, str], float]) -> Scenario:
    """The scenario with those secondary set points at t = 0 (nothing else changed)."""
    invs = []
    for inv in s.inverters:
        mine = {f"{var}_pu": float(v) for (name, var), v in setpoints.items() if name == inv.name}
        if mine:
            inv = inv.model_copy(update={inv.mode: inv.control.model_copy(update=mine)})
        invs.append(inv)
    return s.model_copy(update={"inverters": invs})


def commanded_setpoints(
    s: Scenario, *, events: bool = True, distributions: bool = True
) -> list[tuple[str, dict[tuple[str, str], float]]]:
    """(where, {(inverter, variable): value_pu}) of every point the module docstring lists:
    the events' targets and/or the training distributions' extremes."""
    out: list[tuple[str, dict[tuple[str, str], float]]] = []
    now: dict[tuple[str, str], float] = {}
    for ev in sorted(s.events if events else (), key=lambda e: e.t_s):
        target = ev.setpoint_target()
        if target is None:
            continue
        now = {**now, target: float(ev.value_pu)}
        out.append((f"after event {ev.display_name!r} (t = {ev.t_s:g} s)", dict(now)))
    if distributions:
        out += [(where, sp) for _, where, sp in _distribution_points(s)]
    return out


def _distribution_points(s: Scenario):
    """(field, where, setpoints) of every distinct extreme of the set-point distributions
    that is not the start itself (the start check's)."""
    supervised = [inv.name for inv in s.supervised_inverters]
    for j, d in enumerate(s.training.distributions):
        if d.kind not in _STEP_DISTRIBUTIONS:
            continue
        names = d.inverters or supervised
        fields = [("from_pu", d.from_pu), ("from_max_pu", d.from_max_pu), ("to_min_pu", d.to_min_pu)]
        fields.append(("to_max_pu", d.to_max_pu))
        seen: set[float] = set()
        for field, value in fields:
            if value is None or float(value) in seen:
                continue
            seen.add(float(value))
            if all(float(value) == s.inverter(n).initial_tracked_pu for n in names):
                continue  # the start itself: the start check reports it
            where = f"at training.distributions[{j}].{field} = {value:g} ({d.kind})"
            yield field, where, {(n, s.inverter(n).tracked_variable): float(value) for n in names}


#: distribution fields whose value is where a training episode starts (the plant's t = 0)
START_FIELDS = ("from_pu", "from_max_pu")


def infeasible_training_starts(s: Scenario) -> list[op.Finding]:
    """The "infeasible" findings at the start of training episodes (a distribution's from_pu
    or from_max_pu): the plant refuses every run that starts there (no steady-state start),
    so training would stop at the first such episode."""
    out = []
    for field, where, sp in _distribution_points(s):
        if field in START_FIELDS:
            out += [f for f in check_point(s, where, sp).findings if f.level == "infeasible"]
    return out


def check_point(s: Scenario, where: str, setpoints: dict[tuple[str, str], float]) -> CommandedPoint:
    """The start check of the plant with `setpoints`; a network without a steady state there
    is an "infeasible" finding, not an error."""
    changed = tuple((n, v, float(x)) for (n, v), x in setpoints.items())
    try:
        plant = build_plant(_with_setpoints(s, setpoints))
        findings = op.check_start(plant, at=where)
    except NetworkError as exc:
        findings = [op.Finding("infeasible", changed[0][0] if changed else "", "steady_state", 0.0, 0.0, str(exc))]
    return CommandedPoint(where, changed, tuple(findings))


def check_targets(s: Scenario, *, events: bool = True, distributions: bool = True) -> list[CommandedPoint]:
    """check_point of every commanded operating point of `s` (commanded_setpoints)."""
    return [check_point(s, w, sp) for w, sp in commanded_setpoints(s, events=events, distributions=distributions)]


def target_findings(s: Scenario, *, events: bool = True, distributions: bool = True) -> list[op.Finding]:
    """The findings of every commanded point, infeasible first (one per point and quantity)."""
    out = [f for p in check_targets(s, events=events, distributions=distributions) for f in p.findings]
    return sorted(out, key=lambda f: -op.LEVELS.index(f.level))


def format_targets(points: list[CommandedPoint]) -> str:
    """The commanded points and their verdicts, for a terminal (after the start's tables)."""
    lines = ["Commanded operating points (phasor steady state with the set points each one commands)"]
    if not points:
        lines.append("(none: no set-point event or set-point training distribution)")
    for p in points:
        sps = ", ".join(f"{n} {v} = {x:g}" for n, v, x in p.setpoints)
        lines.append(f"  {p.where}: {sps}: {p.verdict}")
        lines += [f"    {f.level.upper()}: {f.message}" for f in p.findings]
    worst = op.verdict([f for p in points for f in p.findings])
    lines.append(f"Feasibility of the commanded points: {worst}")
    return "\n".join(lines)


def targets_as_dict(points: list[CommandedPoint]) -> list[dict]:
    """JSON-ready list of the commanded points."""
    return [
        {
            "where": p.where,
            "setpoints": [{"inverter": n, "variable": v, "value_pu": x} for n, v, x in p.setpoints],
            "verdict": p.verdict,
            "findings": [asdict(f) for f in p.findings],
        }
        for p in points
    ]
