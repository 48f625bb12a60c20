"""The test system of a scenario: which network, its switches, grid strength and loads.

Bus numbers and switch names are validated against the chosen network's definition
(rlspaace.network.registry); the scenario root checks the inverters' and events' buses.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, field_validator

from rlspaace.scenario.base import Model, unknown

SwitchState = Literal["closed", "open"]


def network_definition(name: str):
    """The registered network `name` (raises a UserError listing the valid names)."""
    from rlspaace.network.registry import get_network

    return get_network(name)


def network_names() -> list[str]:
    from rlspaace.network.registry import NETWORKS

    return sorted(NETWORKS)


class LoadOverride(Model):
    p_mw: float = Field(ge=0, description="active power of the constant-impedance load at rated voltage, MW")
    q_mvar: float = Field(
        0.0, ge=0, description="reactive power at rated voltage, Mvar, inductive (a fixed load is R parallel L)"
    )


class SystemSpec(Model):
    network: str = Field(
        "cigre_mv_na",
        description="test system, a name from the network registry (rlspaace.network.registry): "
        "cigre_mv_na (CIGRE MV, North American variant, derived data) or cigre_mv_eu (European, 20 kV, 50 Hz)",
    )
    switches: dict[str, SwitchState] = Field(
        default_factory=dict,
        description="switch name -> state. The grid switch (S4 in the CIGRE networks; open = islanded) is "
        "closed unless given; every inverter's own switch (IBR1..IBR3: S1..S3, others S_<name>) is closed "
        "unless given",
    )
    load_scale: float = Field(1.0, ge=0, description="factor applied to every network load (P and Q)")
    load_overrides: dict[Annotated[int, Field(strict=False)], LoadOverride] = Field(
        default_factory=dict,
        description="bus -> constant-impedance load replacing the (scaled) network load at that bus; "
        "not scaled by load_scale",
    )
    grid_voltage_pu: float | None = Field(
        None, gt=0, le=1.5, description="grid source voltage, pu (default: the network's, 1.03 for CIGRE MV)"
    )
    grid_sc_mva: float | None = Field(
        None, gt=0, description="grid short-circuit power at the connection, MVA (default: the network's, 5000)"
    )
    grid_x_over_r: float | None = Field(
        None, gt=0, description="grid Thevenin X/R ratio (default: the network's, 10 for CIGRE MV)"
    )

    @field_validator("network")
    @classmethod
    def _known_network(cls, v: str) -> str:
        names = network_names()
        if v not in names:
            raise ValueError(unknown(v, names, "a registered network"))
        return v

    @property
    def definition(self):
        return network_definition(self.network)

    @property
    def grid_switch(self) -> str:
        return self.definition.grid_switch

    def is_closed(self, switch: str) -> bool:
        """State of `switch`; switches not listed are closed (see `switches`)."""
        return self.switches.get(switch, "closed") == "closed"

    @property
    def islanded(self) -> bool:
        return not self.is_closed(self.grid_switch)
