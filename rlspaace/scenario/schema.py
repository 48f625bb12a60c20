"""The scenario format: the root model and its cross-field rules (the only validation point).

Conventions
-----------
* Units are in field names (``dt_s``, ``rating_mva``, ``resistance_ohm``). Per-unit
  quantities of an inverter (``*_pu``) are on the inverter's own rating and its
  low-voltage base (``v_lv_kv``), except where a description says otherwise.
* PI gains: a proportional gain ``*_kp_pu`` and exactly one of ``*_ki_pu_per_s`` (integral
  gain) or ``*_ti_s`` (integral time constant, ``ki = kp / ti``); neither given reads the
  paper's number as a time constant (rlspaace.scenario.inverters).
* The parts live in their own modules: system (network, switches, grid, loads), inverters,
  events (the event vocabulary and training distributions), controllers, training.
* Cross-field rules (names against the chosen network, events within the run, intervals)
  are checked here; violations raise :class:`ScenarioConsistencyError` with field paths.
"""

from __future__ import annotations

from pydantic import Field, PrivateAttr, StrictInt, model_validator

from rlspaace.scenario.base import (
    MAX_EVENTS,
    MAX_INVERTERS,
    Model,
    ScenarioConsistencyError,
    multiple_of,
    nested_error,
    unknown,
)
from rlspaace.scenario.controllers import (
    PARADIGMS,
    ControllerSettings,
    Paradigms,
    ParadigmSettings,
    RlSpaaceSettings,
    SpaaceSettings,
)
from rlspaace.scenario.events import DISTRIBUTION_MODELS, EVENT_MODELS, Event, event_buses
from rlspaace.scenario.inverters import (
    GRID_FOLLOWING_VARIABLES,
    GRID_FORMING_VARIABLES,
    FilterSpec,
    GridFollowingControl,
    GridFormingControl,
    InverterSpec,
    TransformerSpec,
)
from rlspaace.scenario.system import LoadOverride, SystemSpec, network_definition
from rlspaace.scenario.training import TrainingSpec

__all__ = [
    "PARADIGMS",
    "ControllerSettings",
    "ParadigmSettings",
    "Paradigms",
    "RlSpaaceSettings",
    "SpaaceSettings",
    "DISTRIBUTION_MODELS",
    "EVENT_MODELS",
    "Event",
    "GRID_FOLLOWING_VARIABLES",
    "GRID_FORMING_VARIABLES",
    "FilterSpec",
    "GridFollowingControl",
    "GridFormingControl",
    "InverterSpec",
    "TransformerSpec",
    "LoadOverride",
    "SystemSpec",
    "TrainingSpec",
    "Scenario",
    "SimulationSpec",
    "ScenarioConsistencyError",
    "multiple_of",
    "FORMAT_VERSION",
]

FORMAT_VERSION = 2
#: scenario names: they become folder names under results/ (see rlspaace.store)
NAME_PATTERN = r"^[A-Za-z0-9_-][A-Za-z0-9_.-]{0,63}$"
#: names the results folder uses itself
RESERVED_NAMES = ("last_scenario", "figures", "sweeps")
#: largest seed numpy and HDF5 attributes both take (int64)
MAX_SEED = 2**63 - 1


class SimulationSpec(Model):
    dt_s: float = Field(1e-5, gt=0, le=1e-4, description="EMT time step, s")
    t_end_s: float = Field(gt=0, le=3600.0, description="end of the simulated run, s")
    comm_interval_s: float = Field(
        1e-4,
        gt=0,
        le=1.0,
        description="supplementary controller communication interval, s (integer multiple of dt_s)",
    )
    record_interval_s: float | None = Field(
        None, gt=0, description="waveform decimation interval, s (integer multiple of dt_s; default comm_interval_s)"
    )
    metric_window_s: float | None = Field(
        None, gt=0, description="metric window after each event, s (default: until the next event or t_end_s)"
    )

    @model_validator(mode="after")
    def _intervals(self) -> SimulationSpec:
        issues = []
        for name in ("comm_interval_s", "record_interval_s"):
            value = getattr(self, name)
            if value is not None and multiple_of(value, self.dt_s) is None:
                issues.append((name, f"{name} = {value!r} is not an integer multiple of dt_s = {self.dt_s!r}"))
            if value is not None and value > self.t_end_s:
                issues.append((name, f"{name} = {value!r} is longer than the run t_end_s = {self.t_end_s!r}"))
        if self.t_end_s < self.dt_s:
            issues.append(("t_end_s", f"t_end_s = {self.t_end_s!r} is shorter than one step dt_s = {self.dt_s!r}"))
        if issues:
            raise nested_error(issues)
        return self

    @property
    def record_interval_effective_s(self) -> float:
        return self.record_interval_s if self.record_interval_s is not None else self.comm_interval_s

    @property
    def n_steps(self) -> int:
        return int(round(self.t_end_s / self.dt_s))


class Scenario(Model):
    format_version: StrictInt = Field(
        FORMAT_VERSION,
        ge=1,
        le=FORMAT_VERSION,
        description="scenario format version (2; files of format 1 are rewritten by `rlspaace migrate`)",
    )
    name: str = Field(
        min_length=1,
        pattern=NAME_PATTERN,
        description="short name, used as the results folder name: letters, digits, '_', '-', '.', "
        "not leading with '.', at most 64 characters",
    )
    description: str = Field("", description="free text: what the scenario reproduces and what is assumed")
    seed: StrictInt = Field(ge=0, le=MAX_SEED, description="seed of the one numpy Generator used for all randomness")
    system: SystemSpec = Field(default_factory=SystemSpec, description="test system, switch states, grid and loads")
    simulation: SimulationSpec = Field(description="time step, run length, communication and recording intervals")
    inverters: list[InverterSpec] = Field(
        min_length=1,
        max_length=MAX_INVERTERS,
        description=f"inverters in the study and their primary control (at most {MAX_INVERTERS})",
    )
    events: list[Event] = Field(
        default_factory=list,
        max_length=MAX_EVENTS,
        description=f"evaluation events, in any order (at most {MAX_EVENTS})",
    )
    controllers: ControllerSettings = Field(
        default_factory=ControllerSettings,
        description="supplementary controller settings (defaults for every inverter)",
    )
    training: TrainingSpec = Field(
        default_factory=TrainingSpec, description="RL-SPAACE training distribution and budget"
    )

    _source_text: str | None = PrivateAttr(default=None)
    _source_sha256: str | None = PrivateAttr(default=None)
    _source_path: str | None = PrivateAttr(default=None)

    # -- network defaults, before the inverters validate ---------------------------------
    @model_validator(mode="before")
    @classmethod
    def _site_defaults(cls, data):
        if not isinstance(data, dict) or not isinstance(data.get("inverters"), list):
            return data
        system = data.get("system") if isinstance(data.get("system"), dict) else {}
        name = system.get("network", SystemSpec.model_fields["network"].default)
        try:
            net = network_definition(name) if isinstance(name, str) else None
        except Exception:  # an unknown network is reported by SystemSpec
            net = None
        if net is None:
            return data
        data = dict(data)
        invs = []
        for inv in data["inverters"]:
            sites = {site.name: site for site in net.inverter_sites}
            if isinstance(inv, dict) and isinstance(inv.get("name"), str) and inv["name"] in sites:
                site = sites[inv["name"]]
                inv = dict(inv)
                for key, value in (("bus", site.bus), ("rating_mva", site.rating_mva), ("switch", site.switch)):
                    if inv.get(key) is None:
                        inv[key] = value
            invs.append(inv)
        data["inverters"] = invs
        return data

    # -- cross-field rules -------------------------------------------------------------
    @model_validator(mode="after")
    def _consistency(self) -> Scenario:
        net = self.system.definition
        mv = sorted(net.mv_buses)
        issues, by_name, switch_names = self._inverter_issues(net, mv)
        issues += self._system_issues(net, by_name, switch_names)
        issues += self._event_issues(net, mv, by_name)
        issues += self._controller_and_training_issues(net, mv, by_name)
        issues.extend(self._sampling_issues())
        issues.extend(self._label_issues())
        issues.extend(self._reach_issues())
        if self.name in RESERVED_NAMES:
            issues.append(
                ("name", f"{self.name!r} is reserved by the results folder (reserved: {list(RESERVED_NAMES)})")
            )
        if issues:
            raise ScenarioConsistencyError(issues)
        return self

    def _inverter_issues(self, net, mv: list[int]) -> tuple[list[tuple[str, str]], dict[str, InverterSpec], set]:
        """Each inverter's name, switch, site, bus and communication interval; (issues, the
        inverters by name, every switch name of the study)."""
        issues: list[tuple[str, str]] = []
        sim = self.simulation
        by_name: dict[str, InverterSpec] = {}
        switch_names = set(net.switch_names)
        for i, inv in enumerate(self.inverters):
            if inv.name in by_name:
                issues.append((f"inverters[{i}].name", f"inverter {inv.name!r} is listed twice"))
            by_name[inv.name] = inv
            if inv.switch == net.grid_switch or inv.switch in {o.switch for o in by_name.values() if o is not inv}:
                issues.append(
                    (
                        f"inverters[{i}].switch",
                        (
                            f"switch {inv.switch!r} already connects "
                            f"{'the grid' if inv.switch == net.grid_switch else 'another inverter'}; "
                            "every inverter needs its own switch"
                        ),
                    )
                )
            switch_names.add(inv.switch)
            missing = [k for k in ("bus", "rating_mva") if getattr(inv, k) is None]
            for k in missing:
                issues.append(
                    (
                        f"inverters[{i}].{k}",
                        (
                            f"{k} is required for inverter {inv.name!r}: {net.name} has default sites only for "
                            f"{sorted(site.name for site in net.inverter_sites)}"
                        ),
                    )
                )
            if missing:
                continue
            if inv.bus not in mv:
                issues.append((f"inverters[{i}].bus", unknown(inv.bus, mv, f"an MV bus of {net.name}")))
            if not self.system.is_closed(inv.switch):
                issues.append(
                    (
                        f"inverters[{i}].name",
                        (
                            f"{inv.name} is in the study but its switch {inv.switch} is open "
                            f"(set system.switches.{inv.switch}: closed or remove the inverter)"
                        ),
                    )
                )
            comm = self.comm_interval_of(inv.name)
            if multiple_of(comm, sim.dt_s) is None:
                issues.append(
                    (
                        f"inverters[{i}].comm_interval_s",
                        f"comm_interval_s = {comm!r} is not an integer multiple of simulation.dt_s = {sim.dt_s!r}",
                    )
                )
        return issues, by_name, switch_names

    def _system_issues(self, net, by_name: dict[str, InverterSpec], switch_names: set) -> list[tuple[str, str]]:
        """Switch states and load overrides name what exists; something is supervised; the
        bins agree; an island has a grid-forming inverter."""
        issues: list[tuple[str, str]] = []
        buses = sorted(b.index for b in net.buses)
        for sw in self.system.switches:
            if sw not in switch_names:
                issues.append((f"system.switches[{sw!r}]", unknown(sw, sorted(switch_names), "a switch of this study")))
        for b in self.system.load_overrides:
            if b not in buses:
                issues.append((f"system.load_overrides[{b}]", unknown(b, buses, f"a bus of {net.name}")))
        sup = self.supervised_inverters
        if not sup:
            issues.append(("inverters", "no inverter has supplementary: true; nothing to control"))
        rls = [self.rl_spaace_of(inv.name) for inv in sup]
        bins = {(rl.n_e_bins, rl.n_de_bins, rl.onset_state) for rl in rls}  # one table shape for all
        if len(bins) > 1:
            issues.append(
                (
                    "inverters",
                    "every supervised inverter's RL-SPAACE needs the same bin counts and onset_state, received "
                    f"{sorted(bins)} (n_e_bins, n_de_bins, onset_state)",
                )
            )
        if self.system.islanded and not any(inv.mode == "grid_forming" for inv in self.inverters):
            issues.append(
                (
                    f"system.switches.{net.grid_switch}",
                    (
                        f"{net.grid_switch} is open (islanded) but no connected inverter is grid_forming: nothing "
                        "sets the voltage"
                    ),
                )
            )

        return issues

    def _event_issues(self, net, mv: list[int], by_name: dict[str, InverterSpec]) -> list[tuple[str, str]]:
        """Every event's own time rule, buses, inverter and variable; no two changes of one
        set point at one instant; every metric window holds two records."""
        issues: list[tuple[str, str]] = []
        sim = self.simulation
        names = sorted(by_name)
        record = sim.record_interval_effective_s
        for i, ev in enumerate(self.events):
            p = f"events[{i}]"
            issues.extend((f"{p}.{field}", msg) for field, msg in ev.time_issues(sim.t_end_s))
            for b in event_buses(ev):
                if b not in mv:
                    issues.append((f"{p}.bus", unknown(b, mv, f"an MV bus of {net.name}")))
            target = ev.setpoint_target()
            if target is not None:
                inv = by_name.get(target[0])
                if inv is None:
                    issues.append((f"{p}.inverter", unknown(target[0], names, "an inverter in `inverters`")))
                elif target[1] not in inv.allowed_variables:
                    issues.append(
                        (
                            f"{p}.variable",
                            (
                                f"{target[0]} is {inv.mode}: its set points are {list(inv.allowed_variables)}, "
                                f"received {target[1]!r}"
                            ),
                        )
                    )
        seen: dict[tuple, int] = {}
        for i, ev in enumerate(self.events):
            if ev.setpoint_target() is not None:
                key = (*ev.setpoint_target(), ev.t_s)
                if key in seen:
                    issues.append(
                        (
                            f"events[{i}]",
                            (
                                f"second change of {key[0]}.{key[1]} at t_s = {ev.t_s!r} (events[{seen[key]}] is the "
                                "first)"
                            ),
                        )
                    )
                seen.setdefault(key, i)
        for ev, window in self.evaluation_run().windows():
            # the metrics need at least two samples of the response inside each window
            if window < 2 * record:
                issues.append(
                    (
                        "simulation.metric_window_s" if sim.metric_window_s else "events",
                        (
                            f"{ev.display_name}: its metric window is {window:g} s, shorter than two record intervals "
                            f"({2 * record:g} s); the response cannot be measured"
                        ),
                    )
                )
        return issues

    def _controller_and_training_issues(
        self, net, mv: list[int], by_name: dict[str, InverterSpec]
    ) -> list[tuple[str, str]]:
        """SPAACE's interval, the training window and the distributions' inverters and buses."""
        issues: list[tuple[str, str]] = []
        sim = self.simulation
        names = sorted(by_name)
        spaace = self.controllers.spaace
        if (
            spaace is not None
            and spaace.comm_interval_s is not None
            and multiple_of(spaace.comm_interval_s, sim.dt_s) is None
        ):
            issues.append(
                (
                    "controllers.spaace.comm_interval_s",
                    (
                        f"comm_interval_s = {spaace.comm_interval_s!r} is not an integer multiple of simulation.dt_s "
                        f"= {sim.dt_s!r}"
                    ),
                )
            )
        tr = self.training
        if tr.pre_event_s < 2 * max(self.comm_interval_of(inv.name) for inv in self.inverters):
            issues.append(
                (
                    "training.pre_event_s",
                    (
                        f"pre_event_s = {tr.pre_event_s!r} leaves the controllers fewer than two communication "
                        "intervals "
                        "before the event"
                    ),
                )
            )
        if multiple_of(tr.pre_event_s, sim.dt_s) is None or multiple_of(tr.t_end_s, sim.dt_s) is None:
            issues.append(
                (
                    "training.pre_event_s",
                    (
                        f"pre_event_s = {tr.pre_event_s!r} and pre_event_s + post_event_s = {tr.t_end_s!r} must be "
                        "integer "
                        f"multiples of dt_s = {sim.dt_s!r}"
                    ),
                )
            )
        for i, d in enumerate(tr.distributions):
            for name in getattr(d, "inverters", None) or []:
                if name not in by_name:
                    issues.append(
                        (f"training.distributions[{i}].inverters", unknown(name, names, "an inverter in `inverters`"))
                    )
                elif not by_name[name].supplementary:
                    issues.append(
                        (f"training.distributions[{i}].inverters", f"{name} has no supplementary controller to train")
                    )
            for b in event_buses(d):
                if b not in mv:
                    issues.append((f"training.distributions[{i}].bus", unknown(b, mv, f"an MV bus of {net.name}")))
        return issues

    def _sampling_issues(self) -> list[tuple[str, str]]:
        """Relations between the intervals that the engine and the metrics rely on."""
        issues: list[tuple[str, str]] = []
        sim = self.simulation
        record = sim.record_interval_effective_s
        windows = self.evaluation_run().windows()
        tr = self.training
        for i, inv in enumerate(self.inverters):
            if inv.comm_interval_s is not None and inv.comm_interval_s > sim.t_end_s:
                issues.append(
                    (
                        f"inverters[{i}].comm_interval_s",
                        (f"comm_interval_s = {inv.comm_interval_s!r} is longer than the run t_end_s = {sim.t_end_s!r}"),
                    )
                )
        for inv in self.supervised_inverters:
            comm = self.comm_interval_of(inv.name)
            # S_e and the actuator metrics read the samples at t = j * comm: the recorded grid
            # must contain them (one interval a whole multiple of the other)
            if multiple_of(record, comm) is None and multiple_of(comm, record) is None:
                issues.append(
                    (
                        "simulation.record_interval_s",
                        (
                            f"record_interval_s = {record!r} and {inv.name}'s comm_interval_s = {comm!r}: one must "
                            "be an "
                            f"integer multiple of the other, or no recorded sample falls on the decision instants"
                        ),
                    )
                )
            for ev, window in windows:
                if window < 2 * comm and window >= 2 * record:
                    issues.append(
                        (
                            "simulation.metric_window_s" if sim.metric_window_s else "events",
                            (
                                f"{ev.display_name}: its metric window is {window:g} s, shorter than two of "
                                f"{inv.name}'s "
                                f"communication intervals ({2 * comm:g} s); the controller cannot act in it"
                            ),
                        )
                    )
            # training episodes (and the tuner's runs) are recorded at simulation.comm_interval_s
            # and scored over post_event_s
            need = 2 * max(comm, sim.comm_interval_s)
            if tr.post_event_s < need:
                issues.append(
                    (
                        "training.post_event_s",
                        (
                            f"post_event_s = {tr.post_event_s!r} is shorter than two communication intervals "
                            f"({need:g} s): "
                            "an episode would end before its controller decides twice"
                        ),
                    )
                )
        return issues

    def _label_issues(self) -> list[tuple[str, str]]:
        """Result rows are keyed by (inverter, event name): two events of one name scored for
        the same inverter would be compared with each other's rows."""
        issues: list[tuple[str, str]] = []
        run = self.evaluation_run()
        index = {id(ev): i for i, ev in enumerate(self.events)}
        for inv in self.supervised_inverters:
            first: dict[str, int] = {}
            for ev in self.events:
                if ev.paradigm(run, inv.name, inv.tracked_variable) is None:
                    continue
                i, name = index[id(ev)], ev.display_name
                if name in first:
                    issues.append(
                        (
                            f"events[{i}].label",
                            (
                                f"event name {name!r} is also the name of events[{first[name]}], and both are scored "
                                "for "
                                f"{inv.name}; result tables key rows by (inverter, event name), so give each event "
                                "its own label"
                            ),
                        )
                    )
                first.setdefault(name, i)
        return issues

    def _reach_issues(self) -> list[tuple[str, str]]:
        """Set points the primary control cannot reach: a grid-following current set point
        beyond the current limit (with the other axis's set point at that time), and PI
        integral time constants shorter than one EMT step (not integrable at dt_s)."""
        issues: list[tuple[str, str]] = []
        dt = self.simulation.dt_s
        index = {inv.name: i for i, inv in enumerate(self.inverters)}
        for i, inv in enumerate(self.inverters):
            ctl = inv.control
            for ti in ("current_ti_s", "voltage_ti_d_s", "voltage_ti_q_s"):
                value = getattr(ctl, ti, None)
                if value is not None and value < dt:
                    issues.append(
                        (
                            f"inverters[{i}].{inv.mode}.{ti}",
                            (
                                f"{ti} = {value!r} is shorter than one EMT step simulation.dt_s = {dt!r}: the "
                                "integrator "
                                "cannot follow it (use a time constant of at least dt_s)"
                            ),
                        )
                    )
            for ki, kp in (("current_ki_pu_per_s", "current_kp_pu"),):
                if getattr(ctl, ki.replace("_pu_per_s", "_given_pu_per_s"), None) is not None:
                    if getattr(ctl, ki) * dt > max(getattr(ctl, kp), 1.0):
                        issues.append(
                            (
                                f"inverters[{i}].{inv.mode}.{ki}",
                                (
                                    f"{ki} = {getattr(ctl, ki)!r} integrates more than max(kp, 1) per EMT step "
                                    f"dt_s = {dt!r}: an integral time constant below one step"
                                ),
                            )
                        )
            if inv.mode == "grid_following":
                mag = (ctl.i_d_pu**2 + ctl.i_q_pu**2) ** 0.5
                if mag > ctl.current_limit_pu * (1 + 1e-9):
                    issues.append(
                        (
                            f"inverters[{i}].grid_following.i_d_pu",
                            (
                                f"{inv.name}'s initial current set point (i_d {ctl.i_d_pu:g}, i_q {ctl.i_q_pu:g} pu) "
                                "is "
                                f"|i| = {mag:g} pu, beyond its current_limit_pu = {ctl.current_limit_pu:g}: the plant "
                                "cannot reach it"
                            ),
                        )
                    )
        now = {
            inv.name: {"i_d": inv.control.i_d_pu, "i_q": inv.control.i_q_pu}
            for inv in self.inverters
            if inv.mode == "grid_following"
        }
        for i, ev in sorted(enumerate(self.events), key=lambda p: p[1].t_s):
            name = getattr(ev, "inverter", None)
            if name not in now or getattr(ev, "variable", None) not in ("i_d", "i_q"):
                continue
            inv = self.inverters[index[name]]
            limit = inv.control.current_limit_pu
            other = "i_q" if ev.variable == "i_d" else "i_d"
            mag = (ev.value_pu**2 + now[name][other] ** 2) ** 0.5
            if mag > limit * (1 + 1e-9):
                issues.append(
                    (
                        f"events[{i}].value_pu",
                        (
                            f"{ev.display_name}: {name}.{ev.variable} = {ev.value_pu:g} pu with {other} "
                            f"{now[name][other]:g} pu "
                            f"is |i| = {mag:g} pu, beyond {name}'s current_limit_pu = {limit:g}: the plant cannot "
                            "reach "
                            "this set point"
                        ),
                    )
                )
            now[name][ev.variable] = ev.value_pu
        for j, d in enumerate(self.training.distributions):
            fields = [
                f
                for f in ("from_pu", "from_max_pu", "to_min_pu", "to_max_pu", "operating_point_pu")
                if getattr(d, f, None) is not None
            ]
            names = getattr(d, "inverters", None) or [inv.name for inv in self.supervised_inverters]
            for name in names:
                if name not in now or name not in index:
                    continue
                inv = self.inverters[index[name]]
                if inv.tracked_variable not in ("i_d", "i_q"):
                    continue
                limit = inv.control.current_limit_pu
                other = inv.control.i_q_pu if inv.tracked_variable == "i_d" else inv.control.i_d_pu
                for f in fields:
                    v = getattr(d, f)
                    mag = (v**2 + other**2) ** 0.5
                    if mag > limit * (1 + 1e-9):
                        issues.append(
                            (
                                f"training.distributions[{j}].{f}",
                                (
                                    f"{f} = {v:g} pu for {name}.{inv.tracked_variable} is |i| = {mag:g} pu, beyond "
                                    f"{name}'s current_limit_pu = {limit:g}: training would step to a set point the "
                                    "plant cannot reach"
                                ),
                            )
                        )
        return issues

    # -- conveniences for the engine and the CLI --------------------------------------
    @property
    def source_text(self) -> str | None:
        """The YAML text the scenario was loaded from (None if built in code)."""
        return self._source_text

    @property
    def source_sha256(self) -> str | None:
        return self._source_sha256

    @property
    def source_path(self) -> str | None:
        return self._source_path

    def inverter(self, name: str) -> InverterSpec:
        for inv in self.inverters:
            if inv.name == name:
                return inv
        raise KeyError(name)

    @property
    def supervised_inverters(self) -> list[InverterSpec]:
        return [inv for inv in self.inverters if inv.supplementary]

    def comm_interval_of(self, inverter: str) -> float:
        inv = self.inverter(inverter)
        return inv.comm_interval_s if inv.comm_interval_s is not None else self.simulation.comm_interval_s

    def spaace_of(self, inverter: str) -> SpaaceSettings | None:
        inv = self.inverter(inverter)
        return inv.spaace if inv.spaace is not None else self.controllers.spaace

    def rl_spaace_of(self, inverter: str) -> RlSpaaceSettings:
        inv = self.inverter(inverter)
        return inv.rl_spaace if inv.rl_spaace is not None else self.controllers.rl_spaace

    def sorted_events(self) -> list:
        return sorted(self.events, key=lambda e: e.t_s)

    def evaluation_run(self):
        """The scenario's evaluation events as a run (rlspaace.scenario.runs.Run)."""
        from rlspaace.scenario.runs import Run

        return Run(self, tuple(self.events), self.simulation.t_end_s, metric_window_s=self.simulation.metric_window_s)

    def event_windows(self) -> list[tuple[object, float]]:
        return self.evaluation_run().windows()
