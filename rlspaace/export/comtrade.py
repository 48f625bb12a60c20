"""IEEE C37.111 (COMTRADE, 1999 or 2013) .cfg/.dat of one run of an evaluation or
simulation result file (rlspaace export --format comtrade).

Every recorded analog channel of every inverter goes out in primary units: currents
(i_d, i_q, i_abc_max and a tracked current's x, x_sp, x_sp_issued, x_ref, error) times
the inverter's peak phase current base (A), LV voltages (v_d, v_q, or a tracked voltage)
times its peak phase voltage base (V), v_pcc* times the MV bus's peak phase base (V),
p and q times the rating (W, var); omega (rad/s), m and sat as recorded. Samples are
16-bit integers with value = a * sample + b (a = (max - min) / 65534, b = (max + min) / 2),
so each channel is exact to a / 2. Time stamps are in microseconds from the first sample;
the trigger (event) instant is the scenario's first event. The bases come from the
result's own scenario (its provenance), rebuilt with rlspaace.sim.build.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rlspaace import store
from rlspaace.emt import inverter_control as ic
from rlspaace.errors import UserError
from rlspaace.scenario.load import parse_scenario
from rlspaace.sim.build import build_plant

#: the date of t = 0 s written into the files (a simulation has no wall-clock time)
EPOCH = "01/01/2000,00:00:00.000000"
REVISIONS = ("1999", "2013")
_SAMPLE_MAX = 32767  # -32768 marks a missing sample (C37.111-1999 section 7)


@dataclass(frozen=True)
class Channel:
    name: str
    unit: str
    primary: np.ndarray  # float64, primary units
    a: float
    b: float
    raw: np.ndarray  # int16 samples


def bases(scenario_text: str, where: str):
    """(per inverter: peak current base A, LV and MV peak phase voltage bases V, rating VA;
    the scenario; the network frequency Hz)."""
    s = parse_scenario(scenario_text, where)
    plant = build_plant(s)
    out = {}
    for k, spec in enumerate(plant.inverters):
        out[spec.site.name] = {
            "i_base_peak_a": float(plant.inv_par[k, ic.P_I_BASE_PEAK_A]),
            "v_base_peak_v": float(plant.inv_par[k, ic.P_V_BASE_PEAK_V]),
            "v_mv_base_peak_v": float(plant.asm.bus_v_base_kv[spec.site.bus] * 1e3 * math.sqrt(2.0 / 3.0)),
            "s_base_va": float(spec.site.rating_mva * 1e6),
            "tracked": spec.control.tracked,
        }
    return out, s, plant.omega0 / (2.0 * math.pi)


def _factor(signal: str, b: dict) -> tuple[float, str]:
    tracked_current = b["tracked"] in ("i_d", "i_q")
    if signal in ("i_d", "i_q", "i_abc_max", "i_a", "i_b", "i_c"):
        return b["i_base_peak_a"], "A"
    if signal in ("v_d", "v_q"):
        return b["v_base_peak_v"], "V"
    if signal in ("v_pcc", "v_pcc_min", "v_pcc_max", "v_pcc_a", "v_pcc_b", "v_pcc_c"):
        return b["v_mv_base_peak_v"], "V"
    if signal == "p":
        return b["s_base_va"], "W"
    if signal == "q":
        return b["s_base_va"], "var"
    if signal in ("x", "x_sp", "x_sp_issued", "x_ref", "error"):
        return (b["i_base_peak_a"], "A") if tracked_current else (b["v_base_peak_v"], "V")
    if signal == "omega":
        return 1.0, "rad/s"
    return 1.0, "1"  # m, sat


def quantise(values: np.ndarray) -> tuple[float, float, np.ndarray]:
    """(a, b, int16 samples) with value = a * sample + b over the channel's range."""
    lo, hi = float(np.min(values)), float(np.max(values))
    b = (hi + lo) / 2.0
    a = (hi - lo) / (2 * _SAMPLE_MAX) if hi > lo else 1.0
    raw = np.clip(np.rint((values - b) / a), -_SAMPLE_MAX, _SAMPLE_MAX).astype(np.int16)
    return a, b, raw


def _timestamp(t_s: float) -> str:
    us = int(round(t_s * 1e6))
    sec, usec = divmod(us, 1_000_000)
    minute, sec = divmod(sec, 60)
    hour, minute = divmod(minute, 60)
    return f"01/01/2000,{hour:02d}:{minute:02d}:{sec:02d}.{usec:06d}"


def export_comtrade(
    result: Path, out_dir: Path, *, run: str | None = None, revision: str = "1999", binary: bool = True
) -> tuple[Path, Path]:
    """Write <scenario>_<run>.cfg and .dat into out_dir; (cfg, dat)."""
    result = Path(result)
    if revision not in REVISIONS:
        raise UserError(f"COMTRADE revision must be one of {REVISIONS}, received {revision!r}")
    runs = store.list_runs(result, ("evaluation", "simulation"))
    if not runs:
        raise UserError(f"{result}: holds no run to export")
    name = run if run is not None else runs[0]
    if name not in runs:
        raise UserError(f"{result}: has no run {name!r} (runs: {runs})")
    rec = store.read_run(result, name, ("evaluation", "simulation"))
    prov = store.read_provenance(result)
    if "scenario_text" not in prov:
        raise UserError(f"{result}: its provenance holds no scenario_text, the bases cannot be found")
    base, s, f_hz = bases(str(prov["scenario_text"]), f"{result} (provenance scenario_text)")
    t = np.asarray(rec.time_s, dtype=np.float64)
    if t.size < 2:
        raise UserError(f"{result}: run {name!r} has {t.size} sample(s); COMTRADE needs at least 2")
    dt = np.diff(t)
    if not np.allclose(dt, dt[0], rtol=1e-6, atol=1e-12):
        raise UserError(f"{result}: run {name!r} is not uniformly sampled")
    channels = []
    for key in sorted(rec.signals):
        inv, _, sig = key.partition("/")
        if inv not in base or rec.signals[key].units not in ("pu", "rad/s", "1"):
            continue
        f, unit = _factor(sig, base[inv])
        if rec.signals[key].units != "pu":
            f = 1.0
        values = np.asarray(rec.signals[key].data, dtype=np.float64) * f
        if not np.all(np.isfinite(values)):
            raise UserError(f"{result}: channel {key} holds NaN or inf")
        a, b, raw = quantise(values)
        channels.append(Channel(key.replace("/", "_"), unit, values, a, b, raw))
    t_event = min((ev.t_s for ev in s.events), default=float(t[0]))
    stem = f"{s.name}_{name}"
    out_dir = store.make_folder(out_dir)
    cfg, dat = out_dir / f"{stem}.cfg", out_dir / f"{stem}.dat"
    n = t.size
    stamps = np.rint((t - t[0]) * 1e6).astype(np.int64)
    lines = [f"{s.name},rlspaace,{revision}", f"{len(channels)},{len(channels)}A,0D"]
    for i, c in enumerate(channels, 1):
        lo, hi = int(c.raw.min()), int(c.raw.max())
        lines.append(f"{i},{c.name},,,{c.unit},{c.a!r},{c.b!r},0,{lo},{hi},1,1,P")
    lines += [
        f"{f_hz:g}",
        "1",
        f"{1.0 / float(dt[0]):.6f},{n}",
        _timestamp(float(t[0])),
        _timestamp(t_event),
        "BINARY" if binary else "ASCII",
        "1",
    ]
    if revision == "2013":
        lines += ["+0h00,+0h00", "0,0"]
    store.write_text(cfg, "\r\n".join(lines) + "\r\n")
    if binary:
        fmt = struct.Struct(f"<II{len(channels)}h")
        buf = bytearray()
        for j in range(n):
            buf += fmt.pack(j + 1, int(stamps[j]), *(int(c.raw[j]) for c in channels))
        store.write_bytes(dat, bytes(buf))
    else:
        rows = (",".join([str(j + 1), str(int(stamps[j]))] + [str(int(c.raw[j])) for c in channels]) for j in range(n))
        store.write_text(dat, "\r\n".join(rows) + "\r\n")
    return cfg, dat
