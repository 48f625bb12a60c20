"""One inverter of a study: site, power stage, primary control and its supplementary controller.

Any number of inverters at any MV bus of the chosen network. A name the network knows
(the paper's IBR1..IBR3 in the CIGRE networks) takes its bus, rating and switch from the
network's definition unless given; the scenario root fills those defaults in.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, StrictInt, model_validator

from rlspaace.scenario.base import Model, nested_error
from rlspaace.scenario.controllers import RlSpaaceSettings, SpaaceSettings

GRID_FOLLOWING_VARIABLES = ("i_d", "i_q")
GRID_FORMING_VARIABLES = ("v_d", "v_q")
Variable = Literal["i_d", "i_q", "v_d", "v_q"]
#: inverter names: they become switch names, HDF5 group names and table labels
INVERTER_NAME_PATTERN = r"^[A-Za-z][A-Za-z0-9_-]{0,31}$"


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


class FilterSpec(Model):
    """LCL filter, per unit on the inverter rating and LV base; grid side is the transformer."""

    l1_pu: float = Field(0.08, gt=0, description="converter-side inductance, pu")
    r1_pu: float = Field(0.003, ge=0, description="converter-side inductor resistance, pu")
    c_pu: float = Field(0.074, gt=0, description="filter capacitance (as susceptance at 60 Hz), pu")


class TransformerSpec(Model):
    """480 V / 12.47 kV step-up transformer, the filter's grid-side inductance."""

    x_pu: float = Field(0.06, gt=0, description="leakage reactance at 60 Hz, pu on the inverter rating")
    r_pu: float = Field(0.005, ge=0, description="winding resistance, pu on the inverter rating")


class GridFollowingControl(Model):
    """Current-controlled VSC in the dq frame of a PLL."""

    current_kp_pu: float = Field(0.1, ge=0, description="current PI proportional gain, pu voltage per pu current")
    current_ki_given_pu_per_s: float | None = Field(
        None,
        ge=0,
        alias="current_ki_pu_per_s",
        description="current PI integral gain, pu voltage per pu current per s (or give current_ti_s)",
    )
    current_ti_s: float | None = Field(
        None, gt=0, description="current PI integral time constant, s (ki = kp/ti); the paper's kI is read as this"
    )
    voltage_feedforward: bool = Field(True, description="feed the measured grid voltage forward into the modulator")
    feedforward_filter_tau_s: float = Field(
        0.0,
        ge=0,
        le=0.1,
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


class GridFormingControl(Model):
    """Voltage-controlled VSC: outer dq voltage PI on the filter capacitor, inner current PI.

    Defaults are the paper's Case 5 (gains read as gain and time constant).
    """

    f_hz: float = Field(60.0, gt=0, description="preset frequency of the formed grid, Hz")
    v_d_pu: float = Field(0.1, description="initial d-axis voltage reference, pu (paper Case 5: 0.1)")
    v_q_pu: float = Field(0.0, description="initial q-axis voltage reference, pu")
    voltage_kp_d_pu: float = Field(
        0.01, ge=0, description="d-axis voltage PI proportional gain, pu current per pu voltage"
    )
    voltage_ki_d_given_pu_per_s: float | None = Field(
        None,
        ge=0,
        alias="voltage_ki_d_pu_per_s",
        description="d-axis voltage PI integral gain, pu/pu/s (or voltage_ti_d_s)",
    )
    voltage_ti_d_s: float | None = Field(None, gt=0, description="d-axis voltage PI integral time constant, s")
    voltage_kp_q_pu: float = Field(
        0.01, ge=0, description="q-axis voltage PI proportional gain, pu current per pu voltage"
    )
    voltage_ki_q_given_pu_per_s: float | None = Field(
        None,
        ge=0,
        alias="voltage_ki_q_pu_per_s",
        description="q-axis voltage PI integral gain, pu/pu/s (or voltage_ti_q_s)",
    )
    voltage_ti_q_s: float | None = Field(None, gt=0, description="q-axis voltage PI integral time constant, s")
    current_kp_pu: float = Field(
        1.0, ge=0, description="inner current PI proportional gain (d and q), pu voltage per pu current"
    )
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


class InverterSpec(Model):
    name: str = Field(
        pattern=INVERTER_NAME_PATTERN,
        description="inverter name (letters, digits, _ and -); IBR1, IBR2, IBR3 take the paper's bus and "
        "rating from the network (CIGRE: bus 1 6 MVA, bus 5 1 MVA, bus 6 0.5 MVA)",
    )
    bus: int | None = Field(
        None, description="MV bus of the step-up transformer (default from the network for IBR1..3)"
    )
    rating_mva: float | None = Field(
        None, gt=0, description="apparent power rating, MVA (default from the network for IBR1..3)"
    )
    switch: str | None = Field(
        None, description="name of the switch that connects it (default: the network's for IBR1..3, else S_<name>)"
    )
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
        None,
        description="variable the supplementary controller shapes: i_d/i_q (grid-following), v_d/v_q (grid-forming)",
    )
    supplementary: bool = Field(
        True, description="fit a supplementary controller (SPAACE / RL-SPAACE agent) to this inverter"
    )
    comm_interval_s: float | None = Field(
        None, gt=0, description="this inverter's communication interval, s (default simulation.comm_interval_s)"
    )
    delay_intervals: StrictInt = Field(
        0,
        ge=0,
        le=1000,
        description="communication delay: whole communication intervals between a decision and the issued "
        "set point reaching the primary controller (applies to every controller, baseline included)",
    )
    spaace: SpaaceSettings | None = Field(
        None, description="this inverter's SPAACE settings (default controllers.spaace)"
    )
    rl_spaace: RlSpaaceSettings | None = Field(
        None, description="this inverter's RL-SPAACE settings (default controllers.rl_spaace; same bin counts)"
    )

    @model_validator(mode="before")
    @classmethod
    def _mode_defaults(cls, data):
        # runs before type validation: `data` may hold anything (lists, None, ...)
        if isinstance(data, dict):
            data = dict(data)
            mode = data.get("mode", "grid_following")
            if mode == "grid_following" and data.get("grid_following") is None and "grid_forming" not in data:
                data["grid_following"] = {}
            if mode == "grid_forming" and data.get("grid_forming") is None and "grid_following" not in data:
                data["grid_forming"] = {}
            if data.get("tracked_variable") is None:
                data["tracked_variable"] = "v_q" if mode == "grid_forming" else "i_d"
            if data.get("switch") is None and isinstance(data.get("name"), str):
                data["switch"] = f"S_{data['name']}"
        return data

    @model_validator(mode="after")
    def _mode_consistency(self) -> InverterSpec:
        issues = []
        allowed = self.allowed_variables
        if self.tracked_variable not in allowed:
            issues.append(
                (
                    "tracked_variable",
                    f"tracked_variable {self.tracked_variable!r} does not match mode {self.mode!r}; expected one of "
                    f"{list(allowed)}",
                )
            )
        if self.mode == "grid_following":
            if self.grid_forming is not None:
                issues.append(("grid_forming", "grid_forming settings given but mode is 'grid_following'"))
        elif self.grid_following is not None:
            issues.append(("grid_following", "grid_following settings given but mode is 'grid_forming'"))
        if issues:
            raise nested_error(issues)
        return self

    @property
    def allowed_variables(self) -> tuple[str, ...]:
        return GRID_FORMING_VARIABLES if self.mode == "grid_forming" else GRID_FOLLOWING_VARIABLES

    @property
    def control(self) -> GridFollowingControl | GridFormingControl:
        return self.grid_forming if self.mode == "grid_forming" else self.grid_following  # type: ignore[return-value]

    @property
    def initial_tracked_pu(self) -> float:
        """The tracked variable's set point at t = 0."""
        return float(getattr(self.control, f"{self.tracked_variable}_pu"))
