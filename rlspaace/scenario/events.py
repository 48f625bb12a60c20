"""The event vocabulary: evaluation events and training distributions, normalised once.

Every event kind is one model that
* validates itself (`kind` is the discriminator; the registry below is exhaustive),
* knows which paradigm it is for an inverter (`paradigm`),
* translates itself to engine terms (`translate`): the switchable shunts the plant needs
  and the timed actions (set point changes, switch operations) of the run.
Every training distribution is one model whose `sample(rng, ctx)` draws concrete events from
the one seeded generator. A training episode and an evaluation run are then the same thing,
a `Run` (rlspaace.scenario.runs) of concrete events, run and scored by one path
(rlspaace.sim.runner).

Adding an event kind: write its model here (fields with units, `display_name`, and either
`translate` or, for a switched shunt, `shunt_key` and `shunt` on a `_ShuntEvent`), add it to
`Event` and `EVENT_MODELS`; a training distribution the same with `sample`,
`DISTRIBUTION_MODELS`. An event owns its time-consistency rule (`later_times`), its shunt
and the refresh of a cached plant with this run's shunt values (`refresh`).
docs/extending.md has a worked example, run by a test.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated, Any, ClassVar, Literal, Protocol

import numpy as np
from pydantic import Field, field_validator, model_validator

from rlspaace.scenario.base import Model, nested_error
from rlspaace.scenario.inverters import Variable

FaultType = Literal["three_phase", "single_line_to_ground", "line_to_line", "double_line_to_ground"]
#: phases a fault type may name, in the order a random draw picks from
FAULT_PHASES: dict[str, tuple[str, ...]] = {
    "three_phase": ("abc",),
    "single_line_to_ground": ("a", "b", "c"),
    "line_to_line": ("ab", "bc", "ca"),
    "double_line_to_ground": ("ab", "bc", "ca"),
}


# --------------------------------------------------------------------------------------
# Engine terms
# --------------------------------------------------------------------------------------


@dataclass
class Terms:
    """What a run's events ask of the engine: shunts to build, timed actions to apply."""

    shunts: list = field(default_factory=list)
    actions: list = field(default_factory=list)

    def extend(self, other: Terms) -> None:
        self.shunts.extend(other.shunts)
        self.actions.extend(other.actions)


class Context(Protocol):
    """What an event needs to know of the run it belongs to (rlspaace.scenario.runs.Run)."""

    def setpoint_before(self, inverter: str, variable: str, t_s: float) -> float: ...

    def comm_interval_s(self, inverter: str) -> float: ...


def _setpoint_action(t_s: float, inverter: str, variable: str, value_pu: float):
    from rlspaace.engine.simulate import SetpointEvent

    return SetpointEvent(t_s, inverter, variable, value_pu)


def _switch_action(t_s: float, group: str, closed: bool):
    from rlspaace.engine.simulate import SwitchEvent

    return SwitchEvent(t_s, group, closed)


# --------------------------------------------------------------------------------------
# Evaluation events
# --------------------------------------------------------------------------------------


class _Event(Model):
    t_s: float = Field(ge=0, description="time of the event, s")
    label: str | None = Field(None, description="name used in tables and result files (default generated)")

    def targets(self, inverter: str, variable: str) -> bool:
        """True if this event changes `inverter`'s set point of `variable`."""
        return False

    def paradigm(self, ctx: Context, inverter: str, variable: str) -> str | None:
        """increase / decrease / disturbance for the inverter's tracked variable, None if the
        event is no transient of that inverter (another inverter's set point)."""
        return "disturbance"

    @property
    def end_s(self) -> float:
        """When the event has fully happened (a ramp's end; the instant otherwise)."""
        return self.t_s

    def shunt_key(self) -> tuple | None:
        """The plant structure this event needs (None: none); events with equal keys share a plant."""
        return None

    def later_times(self) -> list[tuple[str, float]]:
        """(field, offset after t_s) of what the event does later (a clearing, a ramp's end):
        each must fall before the end of the run, as t_s itself."""
        return []

    def time_issues(self, t_end_s: float) -> list[tuple[str, str]]:
        """(field, message) of each time of the event not before the end of the run."""
        issues = []
        if self.t_s >= t_end_s:
            issues.append(
                ("t_s", f"event at t_s = {self.t_s!r} is not before the end of the run t_end_s = {t_end_s!r}")
            )
        for name, later in self.later_times():
            if self.t_s + later >= t_end_s:
                issues.append((name, f"t_s + {name} = {self.t_s + later!r} is not before t_end_s = {t_end_s!r}"))
        return issues

    def setpoint_target(self) -> tuple[str, str] | None:
        """(inverter, variable) whose set point this event changes, None for a disturbance."""
        return None

    def refresh(self, plant, name: str) -> None:
        """Set this run's values of the event's shunt `name` on a cached plant built for an
        equal `shunt_key` (nothing for an event without a shunt)."""

    @property
    def metric_target_pu(self) -> float | None:
        """The set point the metrics judge the response against, if not x_sp at the event."""
        return None


class _SetpointEvent(_Event):
    inverter: str = Field(description="inverter receiving the new set point")
    variable: Variable = Field(description="set point changed: i_d/i_q (grid-following) or v_d/v_q (grid-forming)")
    value_pu: float = Field(description="new set point, pu")

    def targets(self, inverter: str, variable: str) -> bool:
        return inverter == self.inverter and variable == self.variable

    def setpoint_target(self) -> tuple[str, str]:
        return self.inverter, self.variable

    def paradigm(self, ctx: Context, inverter: str, variable: str) -> str | None:
        if not self.targets(inverter, variable):
            return None
        before = ctx.setpoint_before(inverter, variable, self.t_s)
        return paradigm_of_step(before, self.value_pu)


class SetpointStep(_SetpointEvent):
    kind: Literal["setpoint_step"] = Field(description="the secondary controller changes one set point in a step")

    @property
    def display_name(self) -> str:
        return self.label or f"{self.inverter}.{self.variable}->{self.value_pu:g}@{self.t_s:g}s"

    def translate(self, ctx: Context, name: str) -> Terms:
        return Terms(actions=[_setpoint_action(self.t_s, self.inverter, self.variable, self.value_pu)])


class SetpointRamp(_SetpointEvent):
    kind: Literal["setpoint_ramp"] = Field(
        description="the secondary controller moves one set point linearly to value_pu over duration_s"
    )
    duration_s: float = Field(gt=0, description="ramp duration, s")

    @property
    def display_name(self) -> str:
        return self.label or f"{self.inverter}.{self.variable}~>{self.value_pu:g}@{self.t_s:g}s"

    @property
    def end_s(self) -> float:
        return self.t_s + self.duration_s

    def later_times(self) -> list[tuple[str, float]]:
        return [("duration_s", self.duration_s)]

    @property
    def metric_target_pu(self) -> float:
        return self.value_pu  # x_sp at the ramp's start is still the old value

    def translate(self, ctx: Context, name: str) -> Terms:
        # the secondary controller's set point moves once per communication interval of the
        # inverter (the rate at which it reaches the supplementary controller), the last
        # update landing exactly on value_pu at the end of the ramp
        start = ctx.setpoint_before(self.inverter, self.variable, self.t_s)
        comm = ctx.comm_interval_s(self.inverter)
        n = max(1, int(np.ceil(self.duration_s / comm - 1e-9)))
        actions = []
        for k in range(1, n + 1):
            frac = min(1.0, k * comm / self.duration_s)
            t = self.t_s + min(k * comm, self.duration_s)
            actions.append(_setpoint_action(t, self.inverter, self.variable, start + frac * (self.value_pu - start)))
        return Terms(actions=actions)


class _ShuntEvent(_Event):
    """An event that switches a shunt in at t_s (and out again after `open_after_s()`, if
    not None): the plant is built with the shunt (`shunt`), runs with equal `shunt_key`
    share a built plant, and `refresh` sets this run's shunt values on a cached one."""

    def shunt_key(self) -> tuple:
        raise NotImplementedError(f"{type(self).__name__}: a switched-shunt event names its plant structure")

    def shunt(self, name: str):
        """The switched shunt (rlspaace.emt.assemble: FaultShunt, SwitchedLoad) of this event."""
        raise NotImplementedError(f"{type(self).__name__}: a switched-shunt event builds its shunt")

    def open_after_s(self) -> float | None:
        """Time after t_s the shunt is switched out again (None: never)."""
        return None

    def later_times(self) -> list[tuple[str, float]]:
        later = self.open_after_s()
        return [] if later is None else [(self.OPEN_FIELD, later)]

    OPEN_FIELD: ClassVar[str] = "open_after_s"  # the field open_after_s() reads, named in messages

    def refresh(self, plant, name: str) -> None:
        self.shunt(name).refresh(plant)

    def translate(self, ctx: Context, name: str) -> Terms:
        acts = [_switch_action(self.t_s, name, True)]
        if self.open_after_s() is not None:
            acts.append(_switch_action(self.t_s + self.open_after_s(), name, False))
        return Terms(shunts=[self.shunt(name)], actions=acts)


class LoadEnergisation(_ShuntEvent):
    kind: Literal["load_energisation"] = Field(description="a constant-impedance load is switched in")
    bus: int = Field(description="bus of the load")
    p_mw: float = Field(gt=0, description="active power at the bus's rated voltage, MW")
    q_mvar: float = Field(
        0.0, description="reactive power at rated voltage, Mvar (positive inductive, negative capacitive)"
    )
    off_after_s: float | None = Field(
        None, gt=0, description="time after t_s the load is switched out again, s (default never)"
    )

    @property
    def display_name(self) -> str:
        q = f"+{self.q_mvar:g}Mvar" if self.q_mvar else ""
        return self.label or f"load{self.p_mw:g}MW{q}@bus{self.bus}@{self.t_s:g}s"

    def shunt_key(self) -> tuple:
        return ("load", self.bus, int(np.sign(self.q_mvar)))

    def shunt(self, name: str):
        from rlspaace.emt.assemble import SwitchedLoad

        return SwitchedLoad(name, self.bus, self.p_mw, self.q_mvar)

    OPEN_FIELD: ClassVar[str] = "off_after_s"

    def open_after_s(self) -> float | None:
        return self.off_after_s


#: Smallest fault resistance the EMT solver supports, ohm. Its LU declares a 3 x 3 pivot block
#: singular when det <= (1e-14 * max|G|)^3 (rlspaace.emt.kernel, sparse_lu.factor): a fault
#: conductance 1/R sets max|G|, so below some R every ordinary block looks singular, which the
#: solver reports as "no path to ground". Measured on cigre_mv_eu at dt 10 us: 1e-12 ohm fails,
#: 1e-9 ohm runs; 1e-6 ohm keeps a factor 1000 of margin and is far below any real bolted
#: fault (milliohms).
FAULT_MIN_RESISTANCE_OHM = 1e-6


def _fault_resistance(value: float) -> float:
    if value < FAULT_MIN_RESISTANCE_OHM:
        raise ValueError(
            f"{value!r} ohm is below the smallest fault resistance the EMT solver supports, "
            f"{FAULT_MIN_RESISTANCE_OHM:g} ohm: its conductance would exceed the solver's range (its pivot test "
            f"would report the network singular, 'no path to ground'); use {FAULT_MIN_RESISTANCE_OHM:g} ohm or more "
            "for a bolted fault"
        )
    return value


class Fault(_ShuntEvent):
    kind: Literal["fault"] = Field(description="a shunt fault through a resistance")
    bus: int = Field(description="faulted bus")
    fault_type: FaultType = Field(
        "three_phase", description="three_phase, single_line_to_ground, line_to_line or double_line_to_ground"
    )
    phases: str | None = Field(
        None,
        description="faulted phases: a/b/c (single_line_to_ground), ab/bc/ca (line_to_line, "
        "double_line_to_ground); default a, ab; three_phase: abc",
    )
    resistance_ohm: float = Field(
        gt=0, description="fault resistance per faulted phase, ohm (at least 1e-6: the solver's conductance range)"
    )
    _min_resistance = field_validator("resistance_ohm")(_fault_resistance)
    clear_after_s: float | None = Field(
        None, gt=0, description="time after t_s the fault is cleared, s (default never)"
    )

    @model_validator(mode="after")
    def _phases(self) -> Fault:
        valid = FAULT_PHASES[self.fault_type]
        if self.phases is not None and self.phases not in valid:
            raise nested_error(
                [("phases", f"a {self.fault_type} fault names phases {list(valid)}, received {self.phases!r}")]
            )
        return self

    @property
    def faulted_phases(self) -> str:
        return self.phases or FAULT_PHASES[self.fault_type][0]

    @property
    def display_name(self) -> str:
        return self.label or f"fault-{self.fault_type}-{self.faulted_phases}@bus{self.bus}@{self.t_s:g}s"

    def shunt_key(self) -> tuple:
        return ("fault", self.bus)

    def shunt(self, name: str):
        from rlspaace.emt.assemble import FaultShunt

        return FaultShunt(name, self.bus, self.fault_type, self.faulted_phases, self.resistance_ohm)

    OPEN_FIELD: ClassVar[str] = "clear_after_s"

    def open_after_s(self) -> float | None:
        return self.clear_after_s


Event = Annotated[SetpointStep | SetpointRamp | LoadEnergisation | Fault, Field(discriminator="kind")]
#: kind -> model; a test checks it against the `Event` union
EVENT_MODELS: dict[str, type] = {
    "setpoint_step": SetpointStep,
    "setpoint_ramp": SetpointRamp,
    "load_energisation": LoadEnergisation,
    "fault": Fault,
}


def paradigm_of_step(before_pu: float, target_pu: float, rel_tol: float = 1e-9) -> str:
    """'increase' if the target is above the set point before, 'decrease' if below,
    'disturbance' if unchanged (within rel_tol)."""
    if abs(target_pu - before_pu) <= rel_tol * max(1.0, abs(before_pu)):
        return "disturbance"
    return "increase" if target_pu > before_pu else "decrease"


# --------------------------------------------------------------------------------------
# Training distributions
# --------------------------------------------------------------------------------------


class SampleContext(Protocol):
    """What a distribution needs to draw an episode (rlspaace.scenario.runs)."""

    t_event_s: float
    supervised: list[str]

    def tracked_variable(self, inverter: str) -> str: ...


@dataclass(frozen=True)
class Draw:
    """A sampled episode: concrete events and the tracked set points at t = 0."""

    events: tuple
    initial_pu: tuple[tuple[str, float], ...]
    distribution: int


def _pick(rng: np.random.Generator, options: list | tuple):
    """One of `options`; a single option draws nothing, so adding a choice that is not
    randomised leaves the generator's stream (and old results) unchanged."""
    if len(options) == 1:
        return options[0]
    return options[int(rng.integers(len(options)))]


def _uniform(rng: np.random.Generator, lo: float, hi: float | None) -> float:
    """U(lo, hi); a fixed value (hi None or equal) draws nothing (see _pick)."""
    if hi is None or hi == lo:
        return float(lo)
    return float(rng.uniform(lo, hi))


class _Distribution(Model):
    weight: float = Field(1.0, gt=0, description="relative probability that an episode draws this distribution")

    def bounds(self) -> list[tuple[str, float, float]]:
        """(field, lower, upper) pairs that must be ordered."""
        return []


class _StepDistribution(_Distribution):
    from_pu: float = Field(description="set point before the step, pu (lower end if from_max_pu is given)")
    from_max_pu: float | None = Field(
        None, description="upper end of a uniform starting set point, pu (staircases; default: from_pu fixed)"
    )
    inverters: list[str] | None = Field(None, description="inverters stepped together (default: all supervised)")

    def _draw(self, rng, ctx: SampleContext, j: int, lo: float, hi: float, ramp: float | None = None) -> Draw:
        names = self.inverters or ctx.supervised
        start = _uniform(rng, self.from_pu, self.from_max_pu)
        targets = [float(rng.uniform(lo, hi)) for _ in names]
        if ramp is None:
            events = tuple(
                SetpointStep(
                    kind="setpoint_step", t_s=ctx.t_event_s, inverter=n, variable=ctx.tracked_variable(n), value_pu=v
                )
                for n, v in zip(names, targets)
            )
        else:
            events = tuple(
                SetpointRamp(
                    kind="setpoint_ramp",
                    t_s=ctx.t_event_s,
                    inverter=n,
                    duration_s=ramp,
                    variable=ctx.tracked_variable(n),
                    value_pu=v,
                )
                for n, v in zip(names, targets)
            )
        return Draw(events, tuple((n, start) for n in names), j)

    @property
    def from_upper_pu(self) -> float:
        return self.from_pu if self.from_max_pu is None else self.from_max_pu


class IncreaseDistribution(_StepDistribution):
    kind: Literal["setpoint_increase"] = Field(description="tracked set point steps up by a random amount")
    from_pu: float = Field(0.0, description="set point before the step, pu (lower end if from_max_pu is given)")
    to_min_pu: float = Field(0.1, description="lower end of the uniform new set point, pu")
    to_max_pu: float = Field(1.1, description="upper end of the uniform new set point, pu")

    def bounds(self):
        return [("to_min_pu", self.to_min_pu, self.to_max_pu), ("from_max_pu", self.from_pu, self.from_upper_pu)]

    def order_issues(self) -> list[tuple[str, str]]:
        if self.to_min_pu <= self.from_upper_pu:
            return [
                (
                    "to_min_pu",
                    f"an increase must end above the highest start {self.from_upper_pu!r}, "
                    f"received to_min_pu = {self.to_min_pu!r}",
                )
            ]
        return []

    def sample(self, rng, ctx: SampleContext, j: int) -> Draw:
        return self._draw(rng, ctx, j, self.to_min_pu, self.to_max_pu)


class DecreaseDistribution(_StepDistribution):
    kind: Literal["setpoint_decrease"] = Field(description="tracked set point steps down by a random amount")
    from_pu: float = Field(1.0, description="set point before the step, pu (lower end if from_max_pu is given)")
    to_min_pu: float = Field(0.1, description="lower end of the uniform new set point, pu")
    to_max_pu: float = Field(1.0, description="upper end of the uniform new set point, pu")

    def bounds(self):
        return [("to_min_pu", self.to_min_pu, self.to_max_pu), ("from_max_pu", self.from_pu, self.from_upper_pu)]

    def order_issues(self) -> list[tuple[str, str]]:
        if self.to_max_pu > self.from_pu:
            return [
                (
                    "to_max_pu",
                    f"a decrease must end at or below the lowest start from_pu = {self.from_pu!r}, "
                    f"received to_max_pu = {self.to_max_pu!r}",
                )
            ]
        return []

    def sample(self, rng, ctx: SampleContext, j: int) -> Draw:
        return self._draw(rng, ctx, j, self.to_min_pu, self.to_max_pu)


class RampDistribution(_StepDistribution):
    kind: Literal["setpoint_ramp"] = Field(description="tracked set point ramps to a random value")
    from_pu: float = Field(0.0, description="set point before the ramp, pu (lower end if from_max_pu is given)")
    to_min_pu: float = Field(0.1, description="lower end of the uniform final set point, pu")
    to_max_pu: float = Field(1.1, description="upper end of the uniform final set point, pu")
    duration_min_s: float = Field(1e-3, gt=0, description="lower end of the uniform ramp duration, s")
    duration_max_s: float = Field(1e-2, gt=0, description="upper end of the uniform ramp duration, s")

    def bounds(self):
        return [
            ("to_min_pu", self.to_min_pu, self.to_max_pu),
            ("from_max_pu", self.from_pu, self.from_upper_pu),
            ("duration_min_s", self.duration_min_s, self.duration_max_s),
        ]

    def order_issues(self) -> list[tuple[str, str]]:
        return []

    def sample(self, rng, ctx: SampleContext, j: int) -> Draw:
        duration = _uniform(rng, self.duration_min_s, self.duration_max_s)
        return self._draw(rng, ctx, j, self.to_min_pu, self.to_max_pu, ramp=duration)


class _DisturbanceDistribution(_Distribution):
    bus: int | Annotated[list[int], Field(min_length=1)] = Field(description="bus, or a list of buses drawn uniformly")
    operating_point_pu: float = Field(1.0, description="tracked set point held during the episode, pu")

    @property
    def buses(self) -> list[int]:
        return [self.bus] if isinstance(self.bus, int) else list(self.bus)

    def _initial(self, ctx: SampleContext) -> tuple:
        return tuple((n, self.operating_point_pu) for n in ctx.supervised)

    def order_issues(self) -> list[tuple[str, str]]:
        return []


class LoadDistribution(_DisturbanceDistribution):
    kind: Literal["load_energisation"] = Field(description="a random constant-impedance load is energised")
    p_min_mw: float = Field(1.0, gt=0, description="lower end of the uniform load, MW")
    p_max_mw: float = Field(10.0, gt=0, description="upper end of the uniform load, MW")
    q_min_mvar: float = Field(0.0, description="lower end of the uniform reactive load, Mvar (positive inductive)")
    q_max_mvar: float = Field(0.0, description="upper end of the uniform reactive load, Mvar (same sign as q_min_mvar)")

    def bounds(self):
        return [("p_min_mw", self.p_min_mw, self.p_max_mw), ("q_min_mvar", self.q_min_mvar, self.q_max_mvar)]

    def order_issues(self) -> list[tuple[str, str]]:
        if self.q_min_mvar < 0 < self.q_max_mvar:
            return [
                (
                    "q_max_mvar",
                    "the reactive range must not change sign (an inductive and a capacitive load "
                    f"are different plants); received {self.q_min_mvar!r} .. {self.q_max_mvar!r}",
                )
            ]
        return []

    def sample(self, rng, ctx: SampleContext, j: int) -> Draw:
        bus = _pick(rng, self.buses)
        p = float(rng.uniform(self.p_min_mw, self.p_max_mw))
        q = _uniform(rng, self.q_min_mvar, self.q_max_mvar)
        ev = LoadEnergisation(kind="load_energisation", t_s=ctx.t_event_s, bus=bus, p_mw=p, q_mvar=q)
        return Draw((ev,), self._initial(ctx), j)


class FaultDistribution(_DisturbanceDistribution):
    kind: Literal["fault"] = Field(description="a fault with random resistance (and type, phases, bus if listed)")
    fault_type: FaultType | Annotated[list[FaultType], Field(min_length=1)] = Field(
        "three_phase", description="fault type, or a list drawn uniformly"
    )
    phases: str | None = Field(
        None,
        description="faulted phases; default: drawn uniformly from the type's (a/b/c, ab/bc/ca); "
        "a single-line-to-ground default before format 2 was phase a",
    )
    resistance_min_ohm: float = Field(
        0.01, gt=0, description="lower end of the uniform fault resistance, ohm (at least 1e-6)"
    )
    _min_resistance = field_validator("resistance_min_ohm")(_fault_resistance)
    resistance_max_ohm: float = Field(10.0, gt=0, description="upper end of the uniform fault resistance, ohm")
    clear_after_min_s: float | None = Field(
        None, gt=0, description="lower end of a uniform clearing time after the fault, s (default never cleared)"
    )
    clear_after_max_s: float | None = Field(None, gt=0, description="upper end of the uniform clearing time, s")

    @property
    def fault_types(self) -> list[str]:
        return [self.fault_type] if isinstance(self.fault_type, str) else list(self.fault_type)

    def bounds(self):
        out = [("resistance_min_ohm", self.resistance_min_ohm, self.resistance_max_ohm)]
        if self.clear_after_min_s is not None and self.clear_after_max_s is not None:
            out.append(("clear_after_min_s", self.clear_after_min_s, self.clear_after_max_s))
        return out

    def order_issues(self) -> list[tuple[str, str]]:
        issues = []
        if self.phases is not None:
            for ft in self.fault_types:
                if self.phases not in FAULT_PHASES[ft]:
                    issues.append(
                        ("phases", f"a {ft} fault names phases {list(FAULT_PHASES[ft])}, received {self.phases!r}")
                    )
        if (self.clear_after_min_s is None) != (self.clear_after_max_s is None):
            issues.append(("clear_after_max_s", "give both clear_after_min_s and clear_after_max_s, or neither"))
        return issues

    def sample(self, rng, ctx: SampleContext, j: int) -> Draw:
        bus = _pick(rng, self.buses)
        ft = _pick(rng, self.fault_types)
        phases = self.phases or _pick(rng, FAULT_PHASES[ft])
        r = float(rng.uniform(self.resistance_min_ohm, self.resistance_max_ohm))
        clear = (
            None if self.clear_after_min_s is None else _uniform(rng, self.clear_after_min_s, self.clear_after_max_s)
        )
        ev = Fault(
            kind="fault",
            t_s=ctx.t_event_s,
            bus=bus,
            fault_type=ft,
            phases=phases,
            resistance_ohm=r,
            clear_after_s=clear,
        )
        return Draw((ev,), self._initial(ctx), j)


TrainingDistribution = Annotated[
    IncreaseDistribution | DecreaseDistribution | RampDistribution | LoadDistribution | FaultDistribution,
    Field(discriminator="kind"),
]
#: kind -> model; a test checks it against the `TrainingDistribution` union
DISTRIBUTION_MODELS: dict[str, type] = {
    "setpoint_increase": IncreaseDistribution,
    "setpoint_decrease": DecreaseDistribution,
    "setpoint_ramp": RampDistribution,
    "load_energisation": LoadDistribution,
    "fault": FaultDistribution,
}


def event_buses(ev: Any) -> list[int]:
    """Buses an event or distribution names (for validation against the network)."""
    if isinstance(ev, _DisturbanceDistribution):
        return ev.buses
    bus = getattr(ev, "bus", None)
    return [] if bus is None else [bus]
