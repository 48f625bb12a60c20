"""Plain network data: buses, lines, transformers, loads, grid source (SI-friendly units)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class LineType:
    """Per-km sequence data of a three-phase line; C0 = C1 for screened cables."""

    name: str
    r1_ohm_per_km: float
    l1_mh_per_km: float
    c1_nf_per_km: float
    r0_ohm_per_km: float
    l0_mh_per_km: float
    c0_nf_per_km: float


@dataclass(frozen=True)
class Line:
    """Pi-section line between two buses; `in_service=False` for the open CIGRE tie lines."""

    name: str
    from_bus: int
    to_bus: int
    length_km: float
    line_type: LineType
    in_service: bool = True


@dataclass(frozen=True)
class Transformer:
    """Two-winding three-phase transformer, leakage impedance on its own rating.

    `connection` is "YNyn0" (grounded wye both sides) or "Dyn1" (HV delta, LV grounded
    wye, LV lags HV by 30 degrees). Magnetising branch neglected.
    """

    name: str
    hv_bus: int
    lv_bus: int
    rating_mva: float
    v_hv_kv: float
    v_lv_kv: float
    z_pu: float
    r_pu: float
    connection: str = "YNyn0"


@dataclass(frozen=True)
class Load:
    """Constant-impedance grounded-wye load, P/Q drawn at `v_rated_kv` (R parallel L)."""

    bus: int
    p_mw: float
    q_mvar: float
    v_rated_kv: float


@dataclass(frozen=True)
class GridSource:
    """Thevenin equivalent of the upstream grid: EMF behind R + jX (positive = zero sequence)."""

    bus: int
    v_kv: float
    v_pu: float
    sc_mva: float
    r_over_x: float
    angle_deg: float = 0.0


@dataclass(frozen=True)
class Bus:
    index: int
    name: str
    v_base_kv: float


@dataclass(frozen=True)
class NetworkData:
    """A whole test system: buses, branches, loads and the grid source."""

    name: str
    f_hz: float
    buses: tuple[Bus, ...]
    lines: tuple[Line, ...]
    transformers: tuple[Transformer, ...]
    loads: tuple[Load, ...]
    grid: GridSource
    notes: tuple[str, ...] = field(default_factory=tuple)

    def bus_indices(self) -> set[int]:
        return {b.index for b in self.buses}

    def v_base_kv(self, bus: int) -> float:
        for b in self.buses:
            if b.index == bus:
                return b.v_base_kv
        raise KeyError(bus)
