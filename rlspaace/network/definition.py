"""What a test system offers the scenario schema and the builder: `NetworkDefinition`.

A network module (e.g. rlspaace/network/cigre_mv_eu.py) holds its data and one
`DEFINITION = NetworkDefinition(...)`; rlspaace/network/registry.py lists it. The shared
helpers below turn the module's base data and the scenario's build options into the
`NetworkData` loads and grid source, with one validation for every network.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from rlspaace.errors import NetworkError
from rlspaace.network.data import Bus, GridSource, Load, NetworkData


@dataclass(frozen=True)
class GridDefaults:
    """Thevenin grid connection: EMF v_pu behind |Z| = v_kv^2 / sc_mva with X/R x_over_r."""

    bus: int
    v_kv: float
    v_pu: float
    sc_mva: float
    x_over_r: float


@dataclass(frozen=True)
class SiteDefault:
    """A default inverter site: name, bus, rating and the switch that connects it."""

    name: str
    bus: int
    rating_mva: float
    switch: str


@dataclass(frozen=True)
class NetworkDefinition:
    """A registered test system (see the module docstring).

    `builder(load_scale, load_overrides, grid_voltage_pu, grid_sc_mva, grid_x_over_r)` is
    called by `build` with every option resolved (None replaced by the default) and checked.
    """

    name: str
    description: str
    f_hz: float
    buses: tuple[Bus, ...]
    mv_buses: tuple[int, ...]
    grid: GridDefaults
    grid_switch: str
    inverter_sites: tuple[SiteDefault, ...]
    builder: Callable[..., NetworkData]

    @property
    def bus_indices(self) -> tuple[int, ...]:
        return tuple(b.index for b in self.buses)

    @property
    def switch_names(self) -> tuple[str, ...]:
        """Every switch the network knows: the grid switch and the inverter-site switches."""
        return (self.grid_switch,) + tuple(s.switch for s in self.inverter_sites)

    def site(self, name: str) -> SiteDefault:
        for s in self.inverter_sites:
            if s.name == name:
                return s
        raise NetworkError(
            f"network {self.name}: no inverter site {name!r}; sites: {', '.join(s.name for s in self.inverter_sites)}"
        )

    def v_base_kv(self, bus: int) -> float:
        for b in self.buses:
            if b.index == bus:
                return b.v_base_kv
        raise NetworkError(f"network {self.name}: bus {bus} does not exist; buses {list(self.bus_indices)}")

    def build(
        self,
        *,
        load_scale: float = 1.0,
        load_overrides: Mapping[int, tuple[float, float]] | None = None,
        grid_voltage_pu: float | None = None,
        grid_sc_mva: float | None = None,
        grid_x_over_r: float | None = None,
    ) -> NetworkData:
        """The network's data; None keeps the network's default for that option.

        `load_scale` multiplies every base load; `load_overrides` maps bus -> (p_mw, q_mvar)
        at the bus's base voltage and replaces that bus's load (0, 0 removes it).
        """
        g = self.grid
        v_pu = g.v_pu if grid_voltage_pu is None else float(grid_voltage_pu)
        sc = g.sc_mva if grid_sc_mva is None else float(grid_sc_mva)
        xr = g.x_over_r if grid_x_over_r is None else float(grid_x_over_r)
        checks = (
            ("load_scale", load_scale, load_scale >= 0 and math.isfinite(load_scale)),
            ("grid_voltage_pu", v_pu, 0 < v_pu <= 1.5),
            ("grid_sc_mva", sc, sc > 0 and math.isfinite(sc)),
            ("grid_x_over_r", xr, xr > 0),
        )
        for what, value, ok in checks:
            if not ok:
                expected = {
                    "load_scale": ">= 0",
                    "grid_voltage_pu": "in (0, 1.5]",
                    "grid_sc_mva": "> 0",
                    "grid_x_over_r": "> 0 (inf: lossless)",
                }[what]
                raise NetworkError(f"network {self.name}: {what} must be {expected}, got {value}")
        overrides: dict[int, tuple[float, float]] = {}
        for bus, pq in (load_overrides or {}).items():
            b = int(bus)
            if b not in self.bus_indices:
                raise NetworkError(
                    f"network {self.name}: load override at bus {bus}, which does not exist; "
                    f"buses {list(self.bus_indices)}"
                )
            p, q = float(pq[0]), float(pq[1])
            if p < 0 or q < 0:
                raise NetworkError(
                    f"network {self.name}: load override at bus {b} must have P, Q >= 0 "
                    f"(constant R parallel L), got {p} MW, {q} Mvar"
                )
            overrides[b] = (p, q)
        return self.builder(
            load_scale=float(load_scale),
            load_overrides=overrides,
            grid_voltage_pu=v_pu,
            grid_sc_mva=sc,
            grid_x_over_r=xr,
        )


def loads_of(
    base: Mapping[int, tuple[float, float]],
    load_scale: float,
    overrides: Mapping[int, tuple[float, float]],
    v_rated_kv: Mapping[int, float],
) -> tuple[Load, ...]:
    """Scaled base loads with overrides applied; buses with P = Q = 0 carry no load."""
    pq = {b: (p * load_scale, q * load_scale) for b, (p, q) in base.items()}
    pq.update(overrides)
    return tuple(Load(b, p, q, v_rated_kv[b]) for b, (p, q) in sorted(pq.items()) if p != 0.0 or q != 0.0)


def grid_source(g: GridDefaults, v_pu: float, sc_mva: float, x_over_r: float) -> GridSource:
    return GridSource(bus=g.bus, v_kv=g.v_kv, v_pu=v_pu, sc_mva=sc_mva, r_over_x=1.0 / x_over_r)


def bus_table(buses: tuple[Bus, ...]) -> dict[int, float]:
    return {b.index: b.v_base_kv for b in buses}


__all__ = ["GridDefaults", "SiteDefault", "NetworkDefinition", "loads_of", "grid_source", "bus_table", "NetworkData"]
