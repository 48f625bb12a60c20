"""Figures from result files: responses per controller (as the paper's Figs. 5-9),
decision matrices as heat maps (Fig. 4) and training curves. Matplotlib, Agg backend."""

from __future__ import annotations

from pathlib import Path

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rlspaace.store import atomic_path  # noqa: E402


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
    return path


def plot_file(path: Path, out_dir: Path) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    made = []
    with h5py.File(path, "r") as f:
        if "runs" in f:
            runs = list(f["runs"])
            invs = sorted({k.split("/")[0] for r in runs for k in _signal_keys(f["runs"][r])})
            for inv in invs:
                fig, axes = plt.subplots(len(runs), 1, figsize=(8, 2.6 * len(runs)), sharex=True, squeeze=False)
                for ax, r in zip(axes[:, 0], runs):
                    g = f["runs"][r]
                    t = g["time_s"][()]
                    ax.plot(t, g[f"{inv}/x"][()], label="x (response)")
                    ax.plot(t, g[f"{inv}/x_sp"][()], "--", label="x_sp (secondary)")
                    ax.plot(t, g[f"{inv}/x_sp_issued"][()], ":", label="x'_sp (issued)")
                    ax.set_title(f"{inv}: {r}")
                    ax.set_ylabel("pu")
                    ax.grid(True, alpha=0.3)
                axes[0, 0].legend(loc="best", fontsize=8)
                axes[-1, 0].set_xlabel("time (s)")
                made.append(_save(fig, out_dir / f"response_{inv}.png"))
        ranges = {}
        if "hyperparameters" in f and "rl_spaace" in f["hyperparameters"].attrs:
            import json

            paradigms = json.loads(f["hyperparameters"].attrs["rl_spaace"]).get("paradigms", {})
            ranges = {k: (v["e_range"], v["de_dt_range_per_s"]) for k, v in paradigms.items()}
        if "agents" in f:
            for inv in f["agents"]:
                for par in f["agents"][inv]:
                    g = f["agents"][inv][par]
                    dm = g["decision_matrix"][()]
                    m = g["actions_m"][()]
                    fig, ax = plt.subplots(figsize=(8, 3.5))
                    cmap = plt.get_cmap("viridis", len(m))
                    shown = np.ma.masked_less(dm, 0)
                    extent = None
                    if par in ranges:
                        (e_lo, e_hi), (de_lo, de_hi) = ranges[par]
                        extent = (de_lo, de_hi, e_lo, e_hi)
                    im = ax.imshow(shown, aspect="auto", origin="lower", cmap=cmap, vmin=-0.5, vmax=len(m) - 0.5,
                                   extent=extent)
                    cb = fig.colorbar(im, ax=ax, ticks=range(len(m)))
                    cb.ax.set_yticklabels([f"m={v:g}" for v in m])
                    ax.set_xlabel("d(e/scale)/dt (1/s)" if extent else "de/dt bin")
                    ax.set_ylabel("e / scale" if extent else "e bin")
                    ax.set_title(f"decision matrix {inv} {par} (blank: never visited)")
                    made.append(_save(fig, out_dir / f"decision_{inv}_{par}.png"))
        if "training_curve" in f:
            c = f["training_curve"]
            fig, ax = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
            ax[0].plot(c["episode"][()], c["ret"][()], lw=0.6)
            ax[0].set_ylabel("episode return")
            ax[1].plot(c["episode"][()], c["dm_changes"][()], lw=0.6)
            ax[1].set_ylabel("decision-matrix changes")
            ax[1].set_xlabel("episode")
            made.append(_save(fig, out_dir / "training_curve.png"))
    return made


def _signal_keys(g) -> list[str]:
    """`<inverter>/<signal>` dataset names of one run group."""
    return [f"{inv}/{sig}" for inv in g if isinstance(g[inv], h5py.Group) for sig in g[inv]]
