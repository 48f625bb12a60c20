"""The scenario format: pydantic v2 models, the only place a scenario is validated.

Conventions
-----------
* Units are in field names (``dt_s``, ``rating_mva``, ``resistance_ohm``). Per-unit
  quantities of an inverter (``*_pu``) are on the inverter's own rating and its
  low-voltage base (``v_lv_kv``), except where a description says otherwise.
* PI gains. PSCAD PI blocks are often parameterised by a gain and an integral *time
  constant*; the paper quotes "kP, kI" without units. Every PI loop therefore takes a
  proportional gain ``*_kp_pu`` and exactly one of ``*_ki_pu_per_s`` (integral gain, pu
  output per pu error per second) or ``*_ti_s`` (integral time constant, s; then
  ``ki = kp / ti``). When neither is given the paper's number is read as a time constant.
  The effective integral gain is always available as the property of the same name
  (``current_ki_pu_per_s`` ...), whichever form was written.
* Cross-field rules (events within the run, inverter names, switch states, buses) are
  checked in :class:`Scenario`'s model validator; violations raise
  :class:`ScenarioConsistencyError`, which carries the offending field paths.
"""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, model_validator

from rlspaace.errors import ScenarioError

# --------------------------------------------------------------------------------------
# Fixed facts about the test system (DESIGN.md section 4)
# --------------------------------------------------------------------------------------

#: Buses of the CIGRE MV North American benchmark: 0 is the 115 kV grid bus.
BUSES: tuple[int, ...] = tuple(range(15))
#: Default bus and rating of each inverter, and the switch that connects it.
INVERTER_DEFAULTS: dict[str, dict[str, float | int | str]] = {
    "IBR1": {"bus": 1, "rating_mva": 6.0, "switch": "S1"},
    "IBR2": {"bus": 5, "rating_mva": 1.0, "switch": "S2"},
    "IBR3": {"bus": 6, "rating_mva": 0.5, "switch": "S3"},
}
GRID_FOLLOWING_VARIABLES = ("i_d", "i_q")
GRID_FORMING_VARIABLES = ("v_d", "v_q")
PARADIGMS = ("increase", "decrease", "disturbance")

InverterName = Literal["IBR1", "IBR2", "IBR3"]
SwitchState = Literal["closed", "open"]
Variable = Literal["i_d", "i_q", "v_d", "v_q"]
Bus = Annotated[int, Field(ge=0, le=14, description="CIGRE MV bus number, 0..14")]
PositiveFloat = Annotated[float, Field(gt=0)]


class ScenarioConsistencyError(ScenarioError):
    """Cross-field validation failed; ``issues`` holds ``(field_path, message)`` pairs."""

    def __init__(self, issues: list[tuple[str, str]]):
        self.issues = issues
        super().__init__("; ".join(f"{p}: {m}" for p, m in issues))


class _Model(BaseModel):
    model_config = ConfigDict(
        extra="forbid", frozen=True, allow_inf_nan=False, populate_by_name=True
    )


def _nested_error(issues: list[tuple[str, str]]) -> ValueError:
    """Error for a rule inside a submodel: pydantic locates the submodel, the loader
    appends the field named before the first colon (see load._format_error)."""
    field, message = issues[0]
    return ValueError(f"{field}: {message}")


def _effective_ki(kp: float, ki: float | None, ti: float | None) -> float:
    if ki is not None:
        return ki
    assert ti is not None  # filled by the before-validator
    return kp / ti


def _fill_pi(data: dict, prefix_ki: str, prefix_ti: str, default_ti: float) -> dict:
    """At most one of the two integral forms; none given -> the paper's time constant."""
    if prefix_ki in data and data[prefix_ki] is not None and prefix_ti in data and data[prefix_ti] is not None:
        raise ValueError(
            f"give exactly one of '{prefix_ki}' (integral gain) or '{prefix_ti}' "
            f"(integral time constant), not both (received {data[prefix_ki]!r} and {data[prefix_ti]!r})"
        )
    if data.get(prefix_ki) is None and data.get(prefix_ti) is None:
        data[prefix_ti] = default_ti
    return data


# --------------------------------------------------------------------------------------
# System
# --------------------------------------------------------------------------------------


class Switches(_Model):
    """Switches of the paper's Fig. 2 (not the CIGRE feeder tie switches, which stay open)."""

    S1: SwitchState = Field("open", description="connects IBR1 at bus 1")
    S2: SwitchState = Field("open", description="connects IBR2 at bus 5")
    S3: SwitchState = Field("open", description="connects IBR3 at bus 6")
    S4: SwitchState = Field("closed", description="connects the feeders to the 115 kV grid; open = islanded")

    def is_closed(self, switch: str) -> bool:
        return getattr(self, switch) == "closed"


class LoadOverride(_Model):
    p_mw: float = Field(ge=0, description="active power of the constant-impedance load at rated voltage, MW")
    q_mvar: float = Field(0.0, description="reactive power at rated voltage, Mvar (positive = inductive)")


class SystemSpec(_Model):
    network: Literal["cigre_mv_na"] = Field(
        "cigre_mv_na", description="test system: CIGRE MV benchmark, North American variant (derived data)"
    )
    switches: Switches = Field(default_factory=Switches, description="states of switches S1..S4")
    load_scale: float = Field(1.0, ge=0, description="factor applied to every CIGRE load (P and Q)")
    load_overrides: dict[Bus, LoadOverride] = Field(
        default_factory=dict,
        description="bus -> load replacing the (scaled) CIGRE load at that bus; not scaled by load_scale",
    )
    grid_voltage_pu: float = Field(1.03, gt=0, le=1.5, description="115 kV grid source voltage, pu")


# --------------------------------------------------------------------------------------
# Simulation
# --------------------------------------------------------------------------------------


def multiple_of(interval_s: float, dt_s: float, rel_tol: float = 1e-9) -> int | None:
    """``interval_s / dt_s`` as an int if it is a positive integer within ``rel_tol``, else None."""
    ratio = interval_s / dt_s
    n = round(ratio)
    if n >= 1 and abs(ratio - n) <= rel_tol * ratio:
        return n
    return None


class SimulationSpec(_Model):
    dt_s: float = Field(1e-5, gt=0, le=1e-4, description="EMT time step, s")
    t_end_s: float = Field(gt=0, description="end of the simulated run, s")
    comm_interval_s: float = Field(
        1e-4, gt=0, description="supplementary controller communication interval, s (integer multiple of dt_s)"
    )
    record_interval_s: float | None = Field(
        None, gt=0, description="waveform decimation interval, s (integer multiple of dt_s; default comm_interval_s)"
    )
    metric_window_s: float | None = Field(
        None, gt=0, description="metric window after each event, s (default: until the next event or t_end_s)"
    )

    @model_validator(mode="after")
    def _intervals(self) -> "SimulationSpec":
        issues = []
        for name in ("comm_interval_s", "record_interval_s"):
            value = getattr(self, name)
            if value is not None and multiple_of(value, self.dt_s) is None:
                issues.append(
                    (name, f"{name} = {value!r} is not an integer multiple of dt_s = {self.dt_s!r}")
                )
        if self.t_end_s < self.dt_s:
            issues.append(("t_end_s", f"t_end_s = {self.t_end_s!r} is shorter than one step dt_s = {self.dt_s!r}"))
        if issues:
            raise _nested_error(issues)
        return self

    @property
    def record_interval_effective_s(self) -> float:
        return self.record_interval_s if self.record_interval_s is not None else self.comm_interval_s

    @property
    def n_steps(self) -> int:
        return int(round(self.t_end_s / self.dt_s))


# --------------------------------------------------------------------------------------
# Inverters
# --------------------------------------------------------------------------------------


class FilterSpec(_Model):
    """LCL filter, per unit on the inverter rating and LV base; grid side is the transformer."""

    l1_pu: float = Field(0.08, gt=0, description="converter-side inductance, pu")
    r1_pu: float = Field(0.003, ge=0, description="converter-side inductor resistance, pu")
    c_pu: float = Field(0.074, gt=0, description="filter capacitance (as susceptance at 60 Hz), pu")


class TransformerSpec(_Model):
    """480 V / 12.47 kV step-up transformer, the filter's grid-side inductance."""

    x_pu: float = Field(0.06, gt=0, description="leakage reactance at 60 Hz, pu on the inverter rating")
    r_pu: float = Field(0.005, ge=0, description="winding resistance, pu on the inverter rating")


class GridFollowingControl(_Model):
    """Current-controlled VSC in the dq frame of a PLL."""

    current_kp_pu: float = Field(0.1, ge=0, description="current PI proportional gain, pu voltage per pu current")
    current_ki_given_pu_per_s: float | None = Field(
        None, ge=0, alias="current_ki_pu_per_s",
        description="current PI integral gain, pu voltage per pu current per s (or give current_ti_s)",
    )
    current_ti_s: float | None = Field(
        None, gt=0, description="current PI integral time constant, s (ki = kp/ti); the paper's kI is read as this"
    )
    voltage_feedforward: bool = Field(True, description="feed the measured grid voltage forward into the modulator")
    feedforward_filter_tau_s: float = Field(
        0.0, ge=0, le=0.1,
        description="time constant of the first-order low-pass on the feed-forward voltage, s (0 = unfiltered)",
    )
    decoupling: bool = Field(True, description="cancel the dq cross-coupling omega*L*i terms")
    current_limit_pu: float = Field(1.2, gt=0, description="magnitude limit of the current reference, pu")
    modulation_limit: float = Field(
        1.0, gt=0, le=1.2, description="limit of peak phase voltage / (v_dc/2) (1.0 = linear modulation)"
    )
    pll_kp_rad_per_s_per_pu: float = Field(50.0, ge=0, description="PLL PI proportional gain, rad/s per pu v_q")
    pll_ki_rad_per_s2_per_pu: float = Field(2000.0, ge=0, description="PLL PI integral gain, rad/s^2 per pu v_q")
    i_d_pu: float = Field(0.0, description="initial d-axis current set point, pu")
    i_q_pu: float = Field(0.0, description="initial q-axis current set point, pu")

    @model_validator(mode="before")
    @classmethod
    def _pi_form(cls, data):
        if isinstance(data, dict):
            data = _fill_pi(dict(data), "current_ki_pu_per_s", "current_ti_s", 0.001)
        return data

    @property
    def current_ki_pu_per_s(self) -> float:
        """Effective integral gain, pu/s, whichever form was written."""
        return _effective_ki(self.current_kp_pu, self.current_ki_given_pu_per_s, self.current_ti_s)


class GridFormingControl(_Model):
    """Voltage-controlled VSC: outer dq voltage PI on the filter capacitor, inner current PI.

    Defaults are the paper's Case 5 (gains read as gain and time constant).
    """

    f_hz: float = Field(60.0, gt=0, description="preset frequency of the formed grid, Hz")
    v_d_pu: float = Field(0.1, description="initial d-axis voltage reference, pu (paper Case 5: 0.1)")
    v_q_pu: float = Field(0.0, description="initial q-axis voltage reference, pu")
    voltage_kp_d_pu: float = Field(0.01, ge=0, description="d-axis voltage PI proportional gain, pu current per pu voltage")
    voltage_ki_d_given_pu_per_s: float | None = Field(
        None, ge=0, alias="voltage_ki_d_pu_per_s", description="d-axis voltage PI integral gain, pu/pu/s (or voltage_ti_d_s)"
    )
    voltage_ti_d_s: float | None = Field(None, gt=0, description="d-axis voltage PI integral time constant, s")
    voltage_kp_q_pu: float = Field(0.01, ge=0, description="q-axis voltage PI proportional gain, pu current per pu voltage")
    voltage_ki_q_given_pu_per_s: float | None = Field(
        None, ge=0, alias="voltage_ki_q_pu_per_s", description="q-axis voltage PI integral gain, pu/pu/s (or voltage_ti_q_s)"
    )
    voltage_ti_q_s: float | None = Field(None, gt=0, description="q-axis voltage PI integral time constant, s")
    current_kp_pu: float = Field(1.0, ge=0, description="inner current PI proportional gain (d and q), pu voltage per pu current")
    current_ki_given_pu_per_s: float | None = Field(
        None, ge=0, alias="current_ki_pu_per_s", description="inner current PI integral gain, pu/pu/s (or current_ti_s)"
    )
    current_ti_s: float | None = Field(None, gt=0, description="inner current PI integral time constant, s")
    current_limit_pu: float = Field(1.2, gt=0, description="magnitude limit of the current reference, pu")
    modulation_limit: float = Field(1.0, gt=0, le=1.2, description="limit of peak phase voltage / (v_dc/2)")

    @model_validator(mode="before")
    @classmethod
    def _pi_form(cls, data):
        if isinstance(data, dict):
            data = dict(data)
            data = _fill_pi(data, "voltage_ki_d_pu_per_s", "voltage_ti_d_s", 0.0005)
            data = _fill_pi(data, "voltage_ki_q_pu_per_s", "voltage_ti_q_s", 0.0003)
            data = _fill_pi(data, "current_ki_pu_per_s", "current_ti_s", 0.003)
        return data

    @property
    def voltage_ki_d_pu_per_s(self) -> float:
        return _effective_ki(self.voltage_kp_d_pu, self.voltage_ki_d_given_pu_per_s, self.voltage_ti_d_s)

    @property
    def voltage_ki_q_pu_per_s(self) -> float:
        return _effective_ki(self.voltage_kp_q_pu, self.voltage_ki_q_given_pu_per_s, self.voltage_ti_q_s)

    @property
    def current_ki_pu_per_s(self) -> float:
        return _effective_ki(self.current_kp_pu, self.current_ki_given_pu_per_s, self.current_ti_s)


class InverterSpec(_Model):
    name: InverterName = Field(description="IBR1 (bus 1, 6 MVA), IBR2 (bus 5, 1 MVA) or IBR3 (bus 6, 0.5 MVA)")
    bus: Bus | None = Field(None, description="MV bus of the step-up transformer (default from name)")
    rating_mva: float | None = Field(None, gt=0, description="apparent power rating, MVA (default from name)")
    v_dc_kv: float = Field(1.2, gt=0, description="ideal DC source voltage, kV")
    v_lv_kv: float = Field(0.48, gt=0, description="line-to-line rms voltage of the converter side, kV")
    mode: Literal["grid_following", "grid_forming"] = Field("grid_following", description="primary control mode")
    filter: FilterSpec = Field(default_factory=FilterSpec, description="LCL filter, converter side")
    transformer: TransformerSpec = Field(default_factory=TransformerSpec, description="step-up transformer")
    grid_following: GridFollowingControl | None = Field(
        None, description="grid-following control settings (mode grid_following only; defaults if omitted)"
    )
    grid_forming: GridFormingControl | None = Field(
        None, description="grid-forming control settings (mode grid_forming only; defaults if omitted)"
    )
    tracked_variable: Variable | None = Field(
        None, description="variable the supplementary controller shapes: i_d/i_q (grid-following), v_d/v_q (grid-forming)"
    )
    supplementary: bool = Field(True, description="fit a supplementary controller (SPAACE / RL-SPAACE agent) to this inverter")

    @model_validator(mode="before")
    @classmethod
    def _defaults_from_name(cls, data):
        # runs before type validation: `data` may hold anything (lists, None, ...)
        if isinstance(data, dict) and isinstance(data.get("name"), str) and data["name"] in INVERTER_DEFAULTS:
            data = dict(data)
            d = INVERTER_DEFAULTS[data["name"]]
            if data.get("bus") is None:
                data["bus"] = d["bus"]
            if data.get("rating_mva") is None:
                data["rating_mva"] = d["rating_mva"]
            mode = data.get("mode", "grid_following")
            if mode == "grid_following" and data.get("grid_following") is None and "grid_forming" not in data:
                data["grid_following"] = {}
            if mode == "grid_forming" and data.get("grid_forming") is None and "grid_following" not in data:
                data["grid_forming"] = {}
            if data.get("tracked_variable") is None:
                data["tracked_variable"] = "v_q" if mode == "grid_forming" else "i_d"
        return data

    @model_validator(mode="after")
    def _mode_consistency(self) -> "InverterSpec":
        issues = []
        allowed = self.allowed_variables
        if self.tracked_variable not in allowed:
            issues.append((
                "tracked_variable",
                f"tracked_variable {self.tracked_variable!r} does not match mode {self.mode!r}; expected one of {list(allowed)}",
            ))
        if self.mode == "grid_following":
            if self.grid_forming is not None:
                issues.append(("grid_forming", "grid_forming settings given but mode is 'grid_following'"))
        elif self.grid_following is not None:
            issues.append(("grid_following", "grid_following settings given but mode is 'grid_forming'"))
        if issues:
            raise _nested_error(issues)
        return self

    @property
    def allowed_variables(self) -> tuple[str, ...]:
        return GRID_FORMING_VARIABLES if self.mode == "grid_forming" else GRID_FOLLOWING_VARIABLES

    @property
    def switch(self) -> str:
        return str(INVERTER_DEFAULTS[self.name]["switch"])

    @property
    def control(self) -> GridFollowingControl | GridFormingControl:
        return self.grid_forming if self.mode == "grid_forming" else self.grid_following  # type: ignore[return-value]


# --------------------------------------------------------------------------------------
# Events
# --------------------------------------------------------------------------------------


class _Event(_Model):
    t_s: float = Field(ge=0, description="time of the event, s")
    label: str | None = Field(None, description="name used in tables and result files (default generated)")


class SetpointStep(_Event):
    kind: Literal["setpoint_step"] = Field(description="secondary controller changes one set point in a step")
    inverter: InverterName = Field(description="inverter receiving the new set point")
    variable: Variable = Field(description="set point changed: i_d/i_q (grid-following) or v_d/v_q (grid-forming)")
    value_pu: float = Field(description="new set point, pu")

    @property
    def display_name(self) -> str:
        return self.label or f"{self.inverter}.{self.variable}->{self.value_pu:g}@{self.t_s:g}s"


class LoadEnergisation(_Event):
    kind: Literal["load_energisation"] = Field(description="a resistive load is switched in")
    bus: Bus = Field(description="bus of the load")
    p_mw: float = Field(gt=0, description="active power at rated voltage, MW (purely resistive)")
    t_off_s: float | None = Field(None, description="time the load is switched out again, s (default never)")

    @property
    def display_name(self) -> str:
        return self.label or f"load{self.p_mw:g}MW@bus{self.bus}@{self.t_s:g}s"


class Fault(_Event):
    kind: Literal["fault"] = Field(description="a shunt fault through a resistance")
    bus: Bus = Field(description="faulted bus")
    fault_type: Literal["three_phase", "single_line_to_ground"] = Field("three_phase", description="fault type")
    phase: Literal["a", "b", "c"] = Field("a", description="faulted phase (single_line_to_ground only)")
    resistance_ohm: float = Field(gt=0, description="fault resistance per phase (to ground), ohm")
    clear_t_s: float | None = Field(None, description="time the fault is cleared, s (default never)")

    @property
    def display_name(self) -> str:
        return self.label or f"fault-{self.fault_type}@bus{self.bus}@{self.t_s:g}s"


Event = Annotated[Union[SetpointStep, LoadEnergisation, Fault], Field(discriminator="kind")]
EVENT_KINDS = ("setpoint_step", "load_energisation", "fault")


# --------------------------------------------------------------------------------------
# Supplementary controllers
# --------------------------------------------------------------------------------------


class SpaaceSettings(_Model):
    """SPAACE with a linear predictor (paper eq. 4). Defaults are Case 1."""

    m: float = Field(0.4, ge=0, le=2.0, description="set point scaling factor")
    t_pred_s: float = Field(400e-6, ge=0, description="prediction horizon of the linear predictor, s")
    x_min_pu: float = Field(0.8, description="lower limit: x' = x_sp(1+m) when the prediction is below it, pu")
    x_max_pu: float = Field(1.2, description="upper limit: x' = x_sp(1-m) when the prediction is above it, pu")
    limits_relative: bool = Field(
        False, description="if true, x_min_pu/x_max_pu are multiples of the current x_sp instead of absolute pu"
    )
    comm_interval_s: float | None = Field(
        None, gt=0, description="SPAACE's own communication interval, s (default simulation.comm_interval_s)"
    )

    @model_validator(mode="after")
    def _limits(self) -> "SpaaceSettings":
        if self.x_min_pu >= self.x_max_pu:
            raise _nested_error(
                [("x_min_pu", f"x_min_pu = {self.x_min_pu!r} must be below x_max_pu = {self.x_max_pu!r}")]
            )
        return self


def _linspace(a: float, b: float, n: int) -> list[float]:
    return [round(a + (b - a) * i / (n - 1), 10) for i in range(n)]


class ParadigmSettings(_Model):
    """Action set and state discretisation of one paradigm's Q-table."""

    actions_m: list[float] = Field(min_length=1, description="discrete values of m (eq. 1)")
    e_range: tuple[float, float] = Field(description="range of the (normalised) error covered by the e bins")
    de_dt_range_per_s: tuple[float, float] = Field(
        description="range of the (normalised) error rate covered by the de/dt bins, 1/s"
    )
    normalise_by: Literal["step_size", "setpoint", "none"] = Field(
        description="divide e and de/dt by |step size|, by |x_sp|, or not at all"
    )
    action_reference: Literal["setpoint", "scale"] = Field(
        "setpoint",
        description="setpoint: x' = (1 -/+ m) x_sp (eq. 1); scale: x' = x_sp -/+ m * scale, m in units of "
        "the normalisation scale (the step size for set point steps), so one table serves every target",
    )

    @model_validator(mode="after")
    def _ranges(self) -> "ParadigmSettings":
        issues = []
        for name in ("e_range", "de_dt_range_per_s"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                issues.append((name, f"{name} must be increasing, received ({lo!r}, {hi!r})"))
        if issues:
            raise _nested_error(issues)
        return self


def _default_paradigms() -> "Paradigms":
    return Paradigms()


class Paradigms(_Model):
    """Defaults: DESIGN.md section 2 (increase pulls x_sp back, decrease and disturbance push)."""

    increase: ParadigmSettings = Field(
        default_factory=lambda: ParadigmSettings(
            actions_m=_linspace(0.0, 0.95, 5), e_range=(-0.3, 1.05),
            de_dt_range_per_s=(-5000.0, 5000.0), normalise_by="step_size",
        ),
        description="set point increase: x' = (1 - m) x_sp",
    )
    decrease: ParadigmSettings = Field(
        default_factory=lambda: ParadigmSettings(
            actions_m=_linspace(0.0, 1.75, 5), e_range=(-1.05, 0.3),
            de_dt_range_per_s=(-5000.0, 5000.0), normalise_by="step_size",
        ),
        description="set point decrease: x' = (1 + m) x_sp",
    )
    disturbance: ParadigmSettings = Field(
        default_factory=lambda: ParadigmSettings(
            actions_m=_linspace(-0.8, 0.8, 7), e_range=(-0.3, 0.3),
            de_dt_range_per_s=(-2000.0, 2000.0), normalise_by="setpoint",
        ),
        description="external disturbance (x_sp unchanged): x' = (1 + m) x_sp",
    )


class RlSpaaceSettings(_Model):
    paradigms: Paradigms = Field(default_factory=Paradigms, description="per paradigm actions and state ranges")
    n_e_bins: int = Field(25, ge=2, description="number of error bins")
    n_de_bins: int = Field(100, ge=2, description="number of error-rate bins")
    penalty_lambda: float = Field(0.1, ge=0, description="penalty on |delta m| in the reward (eq. 2, lambda)")
    gamma: float = Field(
        0.99, ge=0, lt=1,
        description="discount factor (eq. 3); near 1 so a held offset (-|e| forever) costs more than settling",
    )
    epsilon_start: float = Field(0.3, ge=0, le=1, description="exploration rate at the first episode")
    epsilon_end: float = Field(0.1, ge=0, le=1, description="exploration rate after the decay")
    epsilon_decay_episodes: int = Field(200, ge=1, description="episodes over which epsilon decays linearly")
    settle_band: float = Field(
        0.02, gt=0, lt=1, description="|e| below this fraction (of |step| or |x_sp|) counts as settled"
    )
    trigger_band: float = Field(
        0.05, gt=0, lt=1,
        description="a disturbance transient starts when |e| exceeds this fraction of |x_sp| (above settle_band)",
    )
    settle_hold_decisions: int = Field(10, ge=1, description="decisions inside the band before the transient ends")
    limit_band: float = Field(0.2, gt=0, description="overshoot/undershoot limit beyond the target, fraction of |x_sp|")
    pass_through_in_band: bool = Field(
        True, description="inside the settle band issue x_sp unchanged (eq. 1 'otherwise'); false: the agent acts until settled",
    )
    limit_reference: Literal["setpoint", "setpoint_or_step"] = Field(
        "setpoint",
        description="the limit band is a fraction of |x_sp| (paper) or, for set point steps, of max(|x_sp|, |step|)",
    )
    violation_reward: float = Field(-1000.0, lt=0, description="reward for a decision beyond the limit band")
    violation_terminal: bool = Field(
        True, description="a limit violation ends the training transient (paper); false: it is only penalised",
    )

    @model_validator(mode="after")
    def _eps(self) -> "RlSpaaceSettings":
        if self.trigger_band <= self.settle_band:
            raise _nested_error([(
                "trigger_band", f"trigger_band = {self.trigger_band!r} must exceed settle_band = {self.settle_band!r}"
            )])
        if self.epsilon_end > self.epsilon_start:
            raise _nested_error([(
                "epsilon_end", f"epsilon_end = {self.epsilon_end!r} exceeds epsilon_start = {self.epsilon_start!r}"
            )])
        return self


class ControllerSettings(_Model):
    spaace: SpaaceSettings | None = Field(
        default_factory=SpaaceSettings, description="SPAACE settings (null: SPAACE not evaluated in this case)"
    )
    rl_spaace: RlSpaaceSettings = Field(default_factory=RlSpaaceSettings, description="RL-SPAACE settings")


# --------------------------------------------------------------------------------------
# Training
# --------------------------------------------------------------------------------------


class _Distribution(_Model):
    weight: float = Field(1.0, gt=0, description="relative probability that an episode draws this distribution")


class IncreaseDistribution(_Distribution):
    kind: Literal["setpoint_increase"] = Field(description="tracked set point steps up by a random amount")
    from_pu: float = Field(0.0, description="set point before the step, pu")
    to_min_pu: float = Field(0.1, description="lower end of the uniform new set point, pu")
    to_max_pu: float = Field(1.1, description="upper end of the uniform new set point, pu")
    inverters: list[InverterName] | None = Field(None, description="inverters stepped together (default: all supervised)")


class DecreaseDistribution(_Distribution):
    kind: Literal["setpoint_decrease"] = Field(description="tracked set point steps down by a random amount")
    from_pu: float = Field(1.0, description="set point before the step, pu")
    to_min_pu: float = Field(0.1, description="lower end of the uniform new set point, pu")
    to_max_pu: float = Field(1.0, description="upper end of the uniform new set point, pu")
    inverters: list[InverterName] | None = Field(None, description="inverters stepped together (default: all supervised)")


class LoadDistribution(_Distribution):
    kind: Literal["load_energisation"] = Field(description="a random resistive load is energised")
    bus: Bus = Field(description="bus of the load")
    p_min_mw: float = Field(1.0, gt=0, description="lower end of the uniform load, MW")
    p_max_mw: float = Field(10.0, gt=0, description="upper end of the uniform load, MW")
    operating_point_pu: float = Field(1.0, description="tracked set point held during the episode, pu")


class FaultDistribution(_Distribution):
    kind: Literal["fault"] = Field(description="a fault with random resistance")
    bus: Bus = Field(description="faulted bus")
    fault_type: Literal["three_phase", "single_line_to_ground"] = Field("three_phase", description="fault type")
    resistance_min_ohm: float = Field(0.01, gt=0, description="lower end of the uniform fault resistance, ohm")
    resistance_max_ohm: float = Field(10.0, gt=0, description="upper end of the uniform fault resistance, ohm")
    operating_point_pu: float = Field(1.0, description="tracked set point held during the episode, pu")


TrainingDistribution = Annotated[
    Union[IncreaseDistribution, DecreaseDistribution, LoadDistribution, FaultDistribution],
    Field(discriminator="kind"),
]
DISTRIBUTION_PARADIGM = {
    "setpoint_increase": "increase",
    "setpoint_decrease": "decrease",
    "load_energisation": "disturbance",
    "fault": "disturbance",
}


def _default_distributions() -> list:
    return [IncreaseDistribution(kind="setpoint_increase"), DecreaseDistribution(kind="setpoint_decrease")]


class TrainingSpec(_Model):
    distributions: list[TrainingDistribution] = Field(
        default_factory=_default_distributions, min_length=1,
        description="what a training episode does; each episode draws one (by weight) from the seeded generator",
    )
    max_episodes: int = Field(2000, ge=1, description="episode budget")
    patience_episodes: int = Field(
        50, ge=1, description="stop when the decision matrix is unchanged for this many successive episodes"
    )
    convergence_tolerance_states: int = Field(
        0, ge=0,
        description="an episode counts as unchanged when at most this many states changed their greedy action "
                    "(0: the strict reading; with epsilon > 0 exploration keeps adding states)",
    )
    episode_length_s: float = Field(0.3, gt=0, description="simulated time of one episode, s")
    settle_time_s: float = Field(0.2, gt=0, description="time from the start of an episode to its event, s")

    @model_validator(mode="after")
    def _times(self) -> "TrainingSpec":
        issues = []
        if self.settle_time_s >= self.episode_length_s:
            issues.append(("settle_time_s", (
                f"settle_time_s = {self.settle_time_s!r} must be before the end of the episode "
                f"(episode_length_s = {self.episode_length_s!r})"
            )))
        for i, d in enumerate(self.distributions):
            lo, hi = (
                (d.to_min_pu, d.to_max_pu) if d.kind in ("setpoint_increase", "setpoint_decrease")
                else (d.p_min_mw, d.p_max_mw) if d.kind == "load_energisation"
                else (d.resistance_min_ohm, d.resistance_max_ohm)
            )
            if lo > hi:
                issues.append((f"distributions[{i}]", f"lower end {lo!r} exceeds upper end {hi!r}"))
            if d.kind == "setpoint_increase" and d.to_min_pu <= d.from_pu:
                issues.append((f"distributions[{i}].to_min_pu", (
                    f"an increase must end above from_pu = {d.from_pu!r}, received to_min_pu = {d.to_min_pu!r}"
                )))
            if d.kind == "setpoint_decrease" and d.to_max_pu > d.from_pu:
                issues.append((f"distributions[{i}].to_max_pu", (
                    f"a decrease must end at or below from_pu = {d.from_pu!r}, received to_max_pu = {d.to_max_pu!r}"
                )))
        if issues:
            raise _nested_error(issues)
        return self


# --------------------------------------------------------------------------------------
# Scenario
# --------------------------------------------------------------------------------------


class Scenario(_Model):
    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$", description="short name, used for result paths")
    description: str = Field("", description="free text: what the scenario reproduces and what is assumed")
    seed: int = Field(ge=0, description="seed of the one numpy Generator used for all randomness")
    system: SystemSpec = Field(default_factory=SystemSpec, description="test system and switch states")
    simulation: SimulationSpec = Field(description="time step, run length, communication and recording intervals")
    inverters: list[InverterSpec] = Field(min_length=1, description="inverters in the study and their primary control")
    events: list[Event] = Field(default_factory=list, description="evaluation events, in any order")
    controllers: ControllerSettings = Field(
        default_factory=ControllerSettings, description="supplementary controller settings"
    )
    training: TrainingSpec = Field(default_factory=TrainingSpec, description="RL-SPAACE training distribution and budget")

    _source_text: str | None = PrivateAttr(default=None)
    _source_sha256: str | None = PrivateAttr(default=None)
    _source_path: str | None = PrivateAttr(default=None)

    # -- cross-field rules -------------------------------------------------------------
    @model_validator(mode="after")
    def _consistency(self) -> "Scenario":
        issues: list[tuple[str, str]] = []
        sim = self.simulation
        by_name: dict[str, InverterSpec] = {}
        for i, inv in enumerate(self.inverters):
            if inv.name in by_name:
                issues.append((f"inverters[{i}].name", f"inverter {inv.name!r} is listed twice"))
            by_name[inv.name] = inv
            if not self.system.switches.is_closed(inv.switch):
                issues.append((f"inverters[{i}].name", (
                    f"{inv.name} is in the study but its switch {inv.switch} is open "
                    f"(set system.switches.{inv.switch}: closed or remove the inverter)"
                )))
        names = sorted(by_name)
        if not any(inv.supplementary for inv in self.inverters):
            issues.append(("inverters", "no inverter has supplementary: true; nothing to control"))
        if not self.system.switches.is_closed("S4") and not any(
            inv.mode == "grid_forming" and self.system.switches.is_closed(inv.switch) for inv in self.inverters
        ):
            issues.append(("system.switches.S4", (
                "S4 is open (islanded) but no connected inverter is grid_forming: nothing sets the voltage"
            )))

        for i, ev in enumerate(self.events):
            p = f"events[{i}]"
            if ev.t_s >= sim.t_end_s:
                issues.append((f"{p}.t_s", f"event at t_s = {ev.t_s!r} is not before the end of the run t_end_s = {sim.t_end_s!r}"))
            later = getattr(ev, "t_off_s", None) if ev.kind == "load_energisation" else getattr(ev, "clear_t_s", None)
            later_name = "t_off_s" if ev.kind == "load_energisation" else "clear_t_s"
            if later is not None:
                if later <= ev.t_s:
                    issues.append((f"{p}.{later_name}", f"{later_name} = {later!r} must be after t_s = {ev.t_s!r}"))
                elif later >= sim.t_end_s:
                    issues.append((f"{p}.{later_name}", f"{later_name} = {later!r} is not before t_end_s = {sim.t_end_s!r}"))
            if ev.kind == "setpoint_step":
                inv = by_name.get(ev.inverter)
                if inv is None:
                    issues.append((f"{p}.inverter", _unknown(ev.inverter, names, "inverter in `inverters`")))
                elif ev.variable not in inv.allowed_variables:
                    issues.append((f"{p}.variable", (
                        f"{ev.inverter} is {inv.mode}: its set points are {list(inv.allowed_variables)}, received {ev.variable!r}"
                    )))

        seen_steps: dict[tuple, int] = {}
        for i, ev in enumerate(self.events):
            if ev.kind == "setpoint_step":
                key = (ev.inverter, ev.variable, ev.t_s)
                if key in seen_steps:
                    issues.append((f"events[{i}]", (
                        f"second step of {ev.inverter}.{ev.variable} at t_s = {ev.t_s!r} (events[{seen_steps[key]}] is the first)"
                    )))
                seen_steps.setdefault(key, i)

        spaace = self.controllers.spaace
        if spaace is not None and spaace.comm_interval_s is not None and multiple_of(spaace.comm_interval_s, sim.dt_s) is None:
            issues.append(("controllers.spaace.comm_interval_s", (
                f"comm_interval_s = {spaace.comm_interval_s!r} is not an integer multiple of simulation.dt_s = {sim.dt_s!r}"
            )))
        if self.training.settle_time_s < sim.dt_s:
            issues.append(("training.settle_time_s", "settle_time_s is shorter than one time step"))
        for i, d in enumerate(self.training.distributions):
            for name in getattr(d, "inverters", None) or []:
                if name not in by_name:
                    issues.append((f"training.distributions[{i}].inverters", _unknown(name, names, "inverter in `inverters`")))
        if issues:
            raise ScenarioConsistencyError(issues)
        return self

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

    def sorted_events(self) -> list:
        return sorted(self.events, key=lambda e: e.t_s)

    def event_windows(self) -> list[tuple[object, float]]:
        """``(event, window_s)`` in time order: the metric window of each event runs until
        the next later event (of any kind), the end of the run, or
        ``simulation.metric_window_s``, whichever comes first."""
        events = self.sorted_events()
        out = []
        for ev in events:
            end = self.simulation.t_end_s
            later = [e.t_s for e in events if e.t_s > ev.t_s]
            if later:
                end = min(end, later[0])
            window = end - ev.t_s
            if self.simulation.metric_window_s is not None:
                window = min(window, self.simulation.metric_window_s)
            out.append((ev, window))
        return out


def _unknown(value: str, valid: list[str], what: str) -> str:
    import difflib

    msg = f"{value!r} is not an {what}; expected one of {valid}"
    close = difflib.get_close_matches(value, valid, n=1, cutoff=0.5)
    if close:
        msg += f"; did you mean {close[0]!r}?"
    return msg
