"""Figures from result files: responses per controller (as the paper's Figs. 5-9),
decision matrices as heat maps (Fig. 4) and training curves. Matplotlib, Agg backend.

Reads only through rlspaace.store: a missing, foreign or damaged file is the store's
ResultFileError (exit 2), and a result file with nothing to plot is one too.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rlspaace import store  # noqa: E402


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    with store.atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
    return path


def _responses(runs: list[store.RunRecord], out_dir: Path) -> list[Path]:
    made = []
    invs = sorted({k.rsplit("/", 1)[0] for r in runs for k in r.signals if k.endswith("/x")})
    for inv in invs:
        shown = [r for r in runs if f"{inv}/x" in r.signals]
        fig, axes = plt.subplots(len(shown), 1, figsize=(8, 2.6 * len(shown)), sharex=True, squeeze=False)
        for ax, r in zip(axes[:, 0], shown):
            for sig, style, label in (("x", "-", "x (response)"), ("x_sp", "--", "x_sp (secondary)"),
                                      ("x_sp_issued", ":", "x'_sp (issued)")):
                if f"{inv}/{sig}" in r.signals:
                    ax.plot(r.time_s, r.signals[f"{inv}/{sig}"].data, style, label=label)
            ax.set_title(f"{inv}: {r.name}")
            ax.set_ylabel(r.signals[f"{inv}/x"].units)
            ax.grid(True, alpha=0.3)
        axes[0, 0].legend(loc="best", fontsize=8)
        axes[-1, 0].set_xlabel("time (s)")
        made.append(_save(fig, out_dir / f"response_{inv}.png"))
    return made


def _decision_matrix(d: store.DecisionMatrix, out_dir: Path) -> Path:
    m = d.actions_m
    fig, ax = plt.subplots(figsize=(8, 3.5))
    cmap = plt.get_cmap("viridis", len(m))
    extent = None
    if d.e_range is not None and d.de_dt_range_per_s is not None:
        extent = (d.de_dt_range_per_s[0], d.de_dt_range_per_s[1], d.e_range[0], d.e_range[1])
    im = ax.imshow(np.ma.masked_less(d.matrix, 0), aspect="auto", origin="lower", cmap=cmap, vmin=-0.5,
                   vmax=len(m) - 0.5, extent=extent)
    cb = fig.colorbar(im, ax=ax, ticks=range(len(m)))
    cb.ax.set_yticklabels([f"m={v:g}" for v in m])
    ax.set_xlabel("d(e/scale)/dt (1/s)" if extent else "de/dt bin")
    ax.set_ylabel("e / scale" if extent else "e bin")
    ax.set_title(f"decision matrix {d.inverter} {d.paradigm} (blank: never visited)")
    return _save(fig, out_dir / f"decision_{d.inverter}_{d.paradigm}.png")


def _training_curve(curve: dict[str, np.ndarray], out_dir: Path) -> list[Path]:
    panels = [(k, label) for k, label in (("ret", "episode return"), ("dm_changes", "decision-matrix changes"))
              if k in curve]
    if "episode" not in curve or not panels:
        return []
    fig, ax = plt.subplots(len(panels), 1, figsize=(8, 2.5 * len(panels)), sharex=True, squeeze=False)
    for a, (k, label) in zip(ax[:, 0], panels):
        a.plot(curve["episode"], curve[k], lw=0.6)
        a.set_ylabel(label)
    ax[-1, 0].set_xlabel("episode")
    return [_save(fig, out_dir / "training_curve.png")]


def plot_file(path: Path, out_dir: Path) -> list[Path]:
    """Every figure the result file supports; ResultFileError if it supports none."""
    path, out_dir = Path(path), Path(out_dir)
    kind = store.read_provenance(path)["kind"]
    runs = store.read_runs(path)
    matrices = store.read_decision_matrices(path)
    curve = store.read_training_curve(path, missing_ok=True) if kind == "training" else {}
    if not runs and not matrices and not curve:
        raise store.ResultFileError(path, f"is a {kind} file with nothing to plot (no runs, agents or "
                                          "training curve)")
    out_dir.mkdir(parents=True, exist_ok=True)
    made = _responses(runs, out_dir)
    made += [_decision_matrix(d, out_dir) for d in matrices]
    return made + _training_curve(curve, out_dir)


def plot_sweep(path: Path, out: Path, *, param: str, metric: str = "peak_excursion_pct") -> Path:
    """`metric` of a sweep file against swept `param`: one panel per (inverter, event), one
    line per controller (mean over seeds) with the seeds' min-max as a band."""
    data = store.read_sweep(path)
    rows = data["rows"]
    col = f"param:{param}"
    if not rows or col not in rows[0] or metric not in rows[0]:
        raise ValueError(f"{path}: no column {col!r} or {metric!r} in the sweep table")
    panels = sorted({(r["inverter"], r["event"]) for r in rows})
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 3.6), squeeze=False)
    for ax, (inv, ev) in zip(axes[0], panels):
        for c in sorted({r["controller"] for r in rows}):
            sel = [r for r in rows if r["inverter"] == inv and r["event"] == ev and r["controller"] == c]
            xs = sorted({r[col] for r in sel})
            vals = [np.array([r[metric] for r in sel if r[col] == x], dtype=float) for x in xs]
            mean = np.array([v.mean() for v in vals])
            line, = ax.plot(xs, mean, "o-", label=c)
            ax.fill_between(xs, [v.min() for v in vals], [v.max() for v in vals], color=line.get_color(), alpha=0.2)
        ax.set_xscale("log" if min(r[col] for r in rows) > 0 else "linear")
        ax.set_xlabel(param)
        ax.set_ylabel(metric)
        ax.set_title(f"{inv} {ev}")
        ax.grid(True, alpha=0.3)
        ax.legend()
    fig.tight_layout()
    return _save(fig, Path(out))
