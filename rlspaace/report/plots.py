"""Figures from result files, for a paper: event responses with every controller overlaid
(as the paper's Figs. 5-9), decision matrices on physical axes (Fig. 4) and training curves.
Matplotlib, Agg backend; PNG at 300 dpi or vector PDF.

Reads only through rlspaace.store: a missing, foreign or damaged file is the store's
ResultFileError (exit 2), and a result file with nothing to plot is one too. File names
start with the result file's stem and name the controllers drawn, so `simulate` and
`evaluate` never overwrite each other's figures.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rlspaace import store  # noqa: E402
from rlspaace.errors import UserError  # noqa: E402
from rlspaace.report.tables import COLUMNS  # noqa: E402
from rlspaace.sim import controllers as registry  # noqa: E402
from rlspaace.sim.runner import METRIC_SETTLE_BAND  # noqa: E402

FORMATS = ("png", "pdf")
DPI = 300
#: zoom after the last controller settles, as a fraction of that settling time
MARGIN_FRAC = 0.25
#: before the event, as a fraction of the shown span after it
PRE_FRAC = 0.1
#: rolling window of the training curves, as a fraction of the episodes (at least 5 episodes)
ROLL_FRAC = 0.05
_TRACKED = ("i_d", "i_q", "v_d", "v_q")
#: metric key -> its table header (docs/metrics.md), the axis label of a sweep figure
_HEADERS = {key: header for key, header, _, _ in COLUMNS}


def _save(fig, path: Path, fmt: str) -> Path:
    fig.tight_layout()
    with store.atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=DPI, format=fmt)
    plt.close(fig)
    return path


def _controller(run: store.RunRecord) -> str:
    """The controller a run belongs to (``spaace-tuned-2`` is one of spaace-tuned's runs)."""
    name = run.name
    if name.startswith("spaace-tuned-") and name.rsplit("-", 1)[1].isdigit():
        return "spaace-tuned"
    return name


def _rank(c: str) -> tuple:
    """Legend order: the controller registry's (rlspaace.sim.controllers), others after."""
    return (registry.rank(c), c)


def _plot_style(c: str) -> dict:
    """Line keywords of controller `c` from the registry: colour, style, z-order, label."""
    st = registry.style(c)
    return {"color": st.color, "ls": st.linestyle, "zorder": 2 + st.zorder, "label": registry.display_name(c)}


def tracked_name(run: store.RunRecord, inv: str) -> str:
    """The tracked variable's name: the recorded signal x equals (i_d, i_q, v_d or v_q)."""
    x = run.signals[f"{inv}/x"].data
    for name in _TRACKED:
        sig = run.signals.get(f"{inv}/{name}")
        if sig is not None and np.array_equal(sig.data, x):
            return name
    return "x"


def _settle_ref(row: dict) -> float:
    """The settle band's reference: |step| for a set point change, |target| for a disturbance."""
    if row.get("paradigm") == "disturbance" or not _finite(row.get("step")) or row["step"] == 0:
        return abs(float(row.get("target", 0.0)))
    return abs(float(row["step"]))


def _finite(v) -> bool:
    try:
        return math.isfinite(float(v))
    except (TypeError, ValueError):
        return False


def _span(rows: list[dict], window_s: float, span_s: float | None) -> float:
    """Shown span after the event: `span_s`, else the latest settling time plus a margin
    (the whole window if a controller never settles), never past the window."""
    if span_s is not None:
        return min(float(span_s), window_s)
    settle = [float(r["settling_time_s"]) for r in rows]
    if not settle or not all(_finite(v) for v in settle):
        return window_s
    return min(window_s, max(max(settle) * (1 + MARGIN_FRAC), 10 * 1e-4, window_s * 0.02))


def _uses(run: store.RunRecord, row: dict) -> bool:
    """A spaace-tuned run is drawn only on the events whose row came from its setting."""
    if "spaace_m" not in run.attrs or "spaace_m" not in row:
        return True
    return math.isclose(float(run.attrs["spaace_m"]), float(row["spaace_m"])) and math.isclose(
        float(run.attrs["spaace_t_pred_s"]), float(row["spaace_t_pred_s"])
    )


def response_figures(
    path: Path, runs: list[store.RunRecord], metrics: list[dict], span_s: float | None = None
) -> list[tuple[str, object]]:
    """(file stem, Figure) per inverter: one axis per event, every controller overlaid on
    shared y limits, the target and the settle band drawn, zoomed to the event."""
    out = []
    invs = sorted({k.rsplit("/", 1)[0] for r in runs for k in r.signals if k.endswith("/x")})
    for inv in invs:
        shown = sorted([r for r in runs if f"{inv}/x" in r.signals], key=lambda r: _rank(_controller(r)))
        events = sorted(
            {
                (float(m["t_event_s"]), str(m["event"]))
                for m in metrics
                if m.get("inverter") == inv and _finite(m.get("t_event_s"))
            }
        )
        if not events:  # no metric rows (a file written without them): the whole run, one axis
            t = shown[0].time_s
            events = [(float(t[0]), "run")]
        fig, axes = plt.subplots(1, len(events), figsize=(3.6 * len(events) + 1.2, 3.2), squeeze=False, sharey=True)
        var = tracked_name(shown[0], inv)
        unit = shown[0].signals[f"{inv}/x"].units
        for ax, (t_ev, ev_name) in zip(axes[0], events):
            rows = [
                m
                for m in metrics
                if m.get("inverter") == inv
                and m.get("event") == ev_name
                and _finite(m.get("t_event_s"))
                and float(m["t_event_s"]) == t_ev
            ]
            dt = float(np.median(np.diff(shown[0].time_s))) if shown[0].time_s.size > 1 else 1.0
            window = max((int(r.get("n_samples", 0)) for r in rows), default=0) * dt
            if window <= 0:
                window = float(shown[0].time_s[-1]) - t_ev
            span = _span(rows, window, span_s)
            lo, hi = t_ev - PRE_FRAC * span, t_ev + span
            drawn = set()
            for run in shown:
                c = _controller(run)
                row = next((m for m in rows if m.get("controller") == c), None)
                if c in drawn or (row is not None and not _uses(run, row)):
                    continue
                drawn.add(c)
                sel = (run.time_s >= lo) & (run.time_s <= hi)
                ax.plot(1e3 * (run.time_s[sel] - t_ev), run.signals[f"{inv}/x"].data[sel], lw=1.2, **_plot_style(c))
            ref_run = shown[0]
            sel = (ref_run.time_s >= lo) & (ref_run.time_s <= hi)
            ax.plot(
                1e3 * (ref_run.time_s[sel] - t_ev),
                ref_run.signals[f"{inv}/x_sp"].data[sel],
                color="black",
                lw=0.8,
                ls=":",
                label="target x_sp",
            )
            if rows:
                target = float(rows[0]["target"])
                band = METRIC_SETTLE_BAND * _settle_ref(rows[0])
                ax.axhspan(
                    target - band,
                    target + band,
                    color="tab:olive",
                    alpha=0.2,
                    lw=0,
                    label=f"settle band ±{100 * METRIC_SETTLE_BAND:g} %",
                )
            ax.set_title(f"{inv}: {ev_name} at {t_ev:.4g} s", fontsize=9)
            ax.set_xlabel("time after the event (ms)")
            ax.set_ylabel(f"{inv} {var} ({unit})")
            ax.grid(True, alpha=0.3)
        # one legend, outside the data: the axes share controllers and styles
        axes[0, -1].legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7, borderaxespad=0.0)
        controllers = sorted({_controller(r) for r in shown}, key=_rank)
        out.append((f"{path.stem}_response_{inv}_{'+'.join(controllers)}", fig))
    return out


def _axis_label(normalise_by: str, which: str) -> str:
    ref = {"step_size": "|step|", "setpoint": "|x_sp|"}.get(normalise_by)
    if which == "e":
        return f"error e = x_sp - x over {ref} (1)" if ref else "error e = x_sp - x (pu)"
    return f"de/dt over {ref} (1/s)" if ref else "de/dt (pu/s)"


def _action_label(paradigm: str, action_reference: str) -> str:
    """The colour bar's label: what m does to the issued set point (eq. 1)."""
    sign = "-" if paradigm == "increase" else "+"
    if action_reference == "scale":
        return f"action m (x'_sp = x_sp {sign} m * scale)"
    return f"action m (x'_sp = (1 {sign} m) x_sp)"


def decision_figures(
    path: Path, matrices: list[store.DecisionMatrix], metas: dict[tuple[str, str], object]
) -> list[tuple[str, object]]:
    """(file stem, Figure) per trained (inverter, paradigm): the greedy action's m over the
    state's error and its rate; never-visited states blank. Untrained paradigms are skipped."""
    out = []
    for d in matrices:
        if not (np.asarray(d.matrix) >= 0).any():
            continue
        m = np.asarray(d.actions_m, dtype=float)
        fig, ax = plt.subplots(figsize=(6.5, 3.6))
        cmap = plt.get_cmap("viridis", len(m))
        extent = None
        ranges_known = d.e_range is not None and d.de_dt_range_per_s is not None
        if ranges_known and all(map(_finite, d.e_range + d.de_dt_range_per_s)):
            extent = (d.de_dt_range_per_s[0], d.de_dt_range_per_s[1], d.e_range[0], d.e_range[1])
        im = ax.imshow(
            np.ma.masked_less(d.matrix, 0),
            aspect="auto",
            origin="lower",
            cmap=cmap,
            vmin=-0.5,
            vmax=len(m) - 0.5,
            extent=extent,
            interpolation="nearest",
        )
        cb = fig.colorbar(im, ax=ax, ticks=range(len(m)))
        cb.ax.set_yticklabels([f"{v:.3g}" for v in m])
        meta = metas.get((d.inverter, d.paradigm))
        nb = getattr(meta, "normalise_by", "")
        cb.set_label(_action_label(d.paradigm, getattr(meta, "action_reference", "setpoint")))
        ax.set_xlabel(_axis_label(nb, "de") if extent else "de/dt bin")
        ax.set_ylabel(_axis_label(nb, "e") if extent else "e bin")
        ax.set_title(f"decision matrix {d.inverter}, {d.paradigm} (blank: never visited)", fontsize=9)
        visited = (np.asarray(d.matrix) >= 0).sum()
        ax.plot([], [], " ", label=f"{visited} of {np.asarray(d.matrix).size} states visited")
        ax.legend(loc="upper right", fontsize=7)
        out.append((f"{path.stem}_decision_{d.inverter}_{d.paradigm}", fig))
    return out


def rolling(y: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Trailing rolling mean and standard deviation over `n` samples (fewer at the start);
    NaN samples are left out."""
    y = np.asarray(y, dtype=float)
    mean, std = np.full(y.size, np.nan), np.full(y.size, np.nan)
    for k in range(y.size):
        w = y[max(0, k - n + 1) : k + 1]
        w = w[np.isfinite(w)]
        if w.size:
            mean[k], std[k] = w.mean(), w.std()
    return mean, std


def training_figures(path: Path, curve: dict[str, np.ndarray]) -> list[tuple[str, object]]:
    """(file stem, Figure): the episode return of episodes without a limit violation as a
    rolling mean with a ±1 std band, violation episodes marked; decision-matrix changes."""
    if "episode" not in curve or "ret" not in curve:
        return []
    ep = np.asarray(curve["episode"]) + 1
    n = max(5, int(round(ROLL_FRAC * ep.size)))
    viol = np.asarray(curve.get("violations", np.zeros(ep.size))) > 0
    panels = 2 if "dm_changes" in curve else 1
    fig, axes = plt.subplots(panels, 1, figsize=(6.5, 2.8 * panels), squeeze=False)
    ax = axes[0, 0]
    ret = np.where(viol, np.nan, np.asarray(curve["ret"], dtype=float))
    mean, std = rolling(ret, n)
    ax.plot(ep, ret, ".", ms=2, color="tab:gray", alpha=0.4, label="episode (no violation)")
    ax.plot(ep, mean, color="tab:red", lw=1.2, label=f"rolling mean ({n} episodes)")
    ax.fill_between(ep, mean - std, mean + std, color="tab:red", alpha=0.2, lw=0, label="±1 std")
    if viol.any():
        ax.plot(
            ep[viol],
            np.zeros(int(viol.sum())),
            "|",
            color="black",
            ms=8,
            transform=ax.get_xaxis_transform(),
            label=f"limit violation ({int(viol.sum())} episodes)",
        )
    ax.set_ylabel("episode return (eq. 2)")
    ax.legend(loc="best", fontsize=7)
    ax.grid(True, alpha=0.3)
    if panels == 2:
        ax2 = axes[1, 0]
        dm = np.asarray(curve["dm_changes"], dtype=float)
        m2, s2 = rolling(dm, n)
        ax2.plot(ep, dm, ".", ms=2, color="tab:gray", alpha=0.4, label="episode")
        ax2.plot(ep, m2, color="tab:blue", lw=1.2, label=f"rolling mean ({n} episodes)")
        ax2.fill_between(ep, np.maximum(m2 - s2, 0), m2 + s2, color="tab:blue", alpha=0.2, lw=0, label="±1 std")
        ax2.set_ylabel("decision-matrix changes (states)")
        ax2.legend(loc="best", fontsize=7)
        ax2.grid(True, alpha=0.3)
    for a in axes[:, 0]:
        a.set_xlabel("episode")
    return [(f"{path.stem}_training_curve", fig)]


def figures(path: Path, span_s: float | None = None) -> list[tuple[str, object]]:
    """Every figure the result file supports as (file stem, Figure); ResultFileError if none."""
    path = Path(path)
    kind = store.read_provenance(path)["kind"]
    runs = store.read_runs(path)
    metrics = store.read_metrics(path)
    matrices = store.read_decision_matrices(path)
    curve = store.read_training_curve(path, missing_ok=True) if kind == "training" else {}
    if not runs and not matrices and not curve:
        raise store.ResultFileError(path, f"is a {kind} file with nothing to plot (no runs, agents or training curve)")
    metas = {}
    if matrices and kind == "training":
        metas = {(m.inverter, m.paradigm): m for m in store.read_agent_metas(path)}
    return (
        response_figures(path, runs, metrics, span_s)
        + decision_figures(path, matrices, metas)
        + training_figures(path, curve)
    )


def plot_file(path: Path, out_dir: Path, *, fmt: str = "png", span_s: float | None = None) -> list[Path]:
    """Write every figure of the result file into `out_dir` as `fmt` (png at 300 dpi, or pdf)."""
    if fmt not in FORMATS:
        raise UserError(f"--format {fmt!r}: expected one of {', '.join(FORMATS)}")
    if span_s is not None and not span_s > 0:
        raise UserError(f"--span-ms: expected a positive span, got {span_s * 1e3:g} ms")
    figs = figures(Path(path), span_s)
    out_dir = store.make_folder(out_dir)
    return [_save(fig, out_dir / f"{stem}.{fmt}", fmt) for stem, fig in figs]


def plot_sweep(path: Path, out: Path, *, param: str, metric: str = "peak_excursion_pct") -> Path:
    """`metric` of a sweep file against swept `param`: one panel per (inverter, event), one
    line per controller (mean over seeds) with the seeds' min-max as a band."""
    rows = store.read_sweep(path)["rows"]
    col = f"param:{param}"
    if not rows or col not in rows[0] or metric not in rows[0]:
        raise ValueError(f"{path}: no column {col!r} or {metric!r} in the sweep table")
    out = Path(out)
    return _save(sweep_figure(rows, param=param, metric=metric), out, out.suffix.lstrip(".") or "png")


def sweep_figure(rows: list[dict], *, param: str, metric: str):
    """The Figure of plot_sweep from the sweep table's rows."""
    col = f"param:{param}"
    values = sorted({r[col] for r in rows}, key=lambda v: (isinstance(v, str), v))
    numeric = all(isinstance(v, (int, float, np.number)) and np.isfinite(v) for v in values)
    # a string axis (`--param name=a,b`): the values in order, evenly spaced
    pos = {v: (float(v) if numeric else float(k)) for k, v in enumerate(values)}
    panels = sorted({(r["inverter"], r["event"]) for r in rows})
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels) + 1.4, 3.6), squeeze=False)
    for ax, (inv, ev) in zip(axes[0], panels):
        finite = False
        for c in sorted({r["controller"] for r in rows}, key=_rank):
            sel = [r for r in rows if r["inverter"] == inv and r["event"] == ev and r["controller"] == c]
            if not sel:
                continue
            xs = [x for x in values if any(r[col] == x for r in sel)]
            vals = [np.array([r[metric] for r in sel if r[col] == x], dtype=float) for x in xs]
            mean = np.array([v.mean() for v in vals])
            finite = finite or bool(np.isfinite(mean).any())
            style = _plot_style(c)
            at = [pos[x] for x in xs]
            (line,) = ax.plot(at, mean, marker="o", **style)
            ax.fill_between(
                at,
                [v.min() for v in vals],
                [v.max() for v in vals],
                color=line.get_color(),
                alpha=0.2,
                lw=0,
                zorder=style["zorder"] - 0.5,
            )
        if not finite:
            # every point NaN (e.g. a target never reached): a log axis over no data raises
            msg = f"no finite {_HEADERS.get(metric, metric)} at any point"
            ax.text(0.5, 0.5, msg, transform=ax.transAxes, ha="center", va="center", fontsize=8)
        if numeric:
            ax.set_xscale("log" if finite and min(values) > 0 else "linear")
        else:
            ax.set_xticks([pos[v] for v in values], [str(v) for v in values])
        ax.set_xlabel(param)
        ax.set_ylabel(_HEADERS.get(metric, metric))
        ax.set_title(f"{inv}: {ev}", fontsize=9)
        ax.grid(True, alpha=0.3)
    # one legend, outside the data (as the response figures): the panels share controllers and styles
    axes[0, -1].legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7, borderaxespad=0.0)
    return fig


_DEEP_STYLE = {"dqn": "tab:purple", "ppo": "tab:orange", "sac": "tab:cyan"}


def deep_curve_figures(runs: list[dict], refs: dict[tuple[str, str], dict[str, float]]) -> list[tuple[str, object]]:
    """(file stem, Figure) per scenario: the evaluation peak of each deep agent's greedy policy
    against env steps and against training wall time, one panel pair per event, every seed
    drawn (thin) with the seeds' mean (thick); refs[(scenario, event)] = {controller: peak}
    as horizontal lines (RL-SPAACE, SPAACE, baseline)."""
    out = []
    for scen in sorted({Path(r["path"]).parent.name for r in runs}):
        mine = [r for r in runs if Path(r["path"]).parent.name == scen and r["curve"]]
        events = []
        for r in mine:
            for e in r["curve"][0]["events"]:
                if e["event"] not in events:
                    events.append(e["event"])
        if not events:
            continue
        fig, axes = plt.subplots(len(events), 2, figsize=(10, 3.0 * len(events)), squeeze=False)
        for row, ev in enumerate(events):
            for col, xkey in enumerate(("env_steps", "train_wall_s")):
                ax = axes[row, col]
                for agent in sorted({r["agent"] for r in mine}):
                    colour = _DEEP_STYLE.get(agent, "tab:brown")
                    seeds = []  # per seed: env steps -> (x, peak)
                    for r in (r for r in mine if r["agent"] == agent):
                        pts = {
                            int(p["env_steps"]): (
                                float(p[xkey]),
                                next((float(e["peak_excursion_pct"]) for e in p["events"] if e["event"] == ev), np.nan),
                            )
                            for p in r["curve"]
                        }
                        xy = np.array([pts[k] for k in sorted(pts)])
                        ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=0.6, alpha=0.5)
                        seeds.append(pts)
                    # the mean only at the env steps every seed was scored at (runs of different
                    # budgets share the eval grid, not their last point)
                    common = sorted(set.intersection(*(set(p) for p in seeds)))
                    label = f"{agent.upper()} ({len(seeds)} seed{'s' if len(seeds) > 1 else ''}, mean)"
                    if common:
                        mean = np.array([[np.mean([p[k][j] for p in seeds]) for j in (0, 1)] for k in common])
                        ax.plot(mean[:, 0], mean[:, 1], color=colour, lw=1.8, marker="o", ms=3, label=label)
                for c, peak in sorted(refs.get((scen, ev), {}).items(), key=lambda kv: _rank(kv[0])):
                    st = _plot_style(c)
                    ax.axhline(peak, color=st["color"], ls=st["ls"], lw=1.2, label=f"{c} ({peak:.1f} %)")
                ax.set_xlabel("environment steps" if xkey == "env_steps" else "training wall time (s)")
                ax.set_ylabel(f"{ev}: peak (%)")
                ax.grid(True, alpha=0.3)
                if row == 0 and col == 0:
                    ax.legend(loc="best", fontsize=7)
        fig.suptitle(f"{scen}: greedy deep-RL policies on the evaluation events during training", fontsize=9)
        out.append((f"{scen}_deep_curves", fig))
    return out


def plot_deep_curves(root: Path, out_dir: Path, *, fmt: str = "png") -> list[Path]:
    """The learning curves of every deep-RL policy below `root` (rlspaace.store.read_deep_runs),
    with the peaks of `evaluate`'s result files below `root` as references."""
    if fmt not in FORMATS:
        raise UserError(f"--format {fmt!r}: expected one of {', '.join(FORMATS)}")
    try:
        runs = store.read_deep_runs(root)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if not runs:
        raise UserError(
            f"{root}: no deep-RL policy provenance (policy-<agent>.json) below this directory "
            "(train one with `rlspaace train --agent dqn|ppo|sac`)"
        )
    refs: dict[tuple[str, str], dict[str, float]] = {}
    for ev_file in sorted(Path(root).rglob("evaluation.h5")):
        scen = ev_file.parent.name
        for r in store.read_metrics(ev_file):
            if r.get("controller") in ("rl-spaace", "spaace", "baseline") and _finite(r.get("peak_excursion_pct")):
                refs.setdefault((scen, r["event"]), {})[r["controller"]] = float(r["peak_excursion_pct"])
    out_dir = store.make_folder(out_dir)
    return [_save(fig, out_dir / f"{stem}.{fmt}", fmt) for stem, fig in deep_curve_figures(runs, refs)]
