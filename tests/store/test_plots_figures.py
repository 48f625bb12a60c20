"""Paper figures, checked from the matplotlib objects: labelled axes, a legend, the target
and settle band drawn, shared y limits, zoom to the event, trained paradigms only, formats."""

import numpy as np
import pytest

from rlspaace import store
from rlspaace.analysis.metrics import event_metrics
from rlspaace.errors import UserError
from rlspaace.report import plots
from rlspaace.sim.runner import METRIC_SETTLE_BAND


@pytest.fixture(autouse=True)
def _close_figures():
    """These tests inspect the figures plots.figures returns and keep them open; pyplot holds
    every one until closed, and the suite's process warned of more than 20 open figures."""
    yield
    import matplotlib.pyplot as plt

    plt.close("all")


DT = 1e-4


def _response(t, t_ev, before, after, zeta):
    """Second-order step response from `before` to `after` at t_ev (a hand-made trace)."""
    tau = np.clip(t - t_ev, 0, None)
    wn = 2 * np.pi * 60
    wd = wn * np.sqrt(1 - zeta**2)
    y = 1 - np.exp(-zeta * wn * tau) * (np.cos(wd * tau) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * tau))
    return before + (after - before) * np.where(t >= t_ev, y, 0.0)


def _evaluation_file(tmp_path):
    t = np.arange(0, 0.3, DT)
    x_sp = np.where(t >= 0.1, 1.0, 0.2)
    x_sp = np.where(t >= 0.2, 0.5, x_sp)
    runs, rows = [], []
    for c, zeta in (("baseline", 0.15), ("rl-spaace", 0.7)):
        x = np.where(t < 0.2, _response(t, 0.1, 0.2, 1.0, zeta), _response(t, 0.2, 1.0, 0.5, zeta))
        runs.append(
            store.RunRecord(
                c,
                t,
                {
                    "IBR1/x": store.Signal(x, "pu"),
                    "IBR1/x_sp": store.Signal(x_sp, "pu"),
                    "IBR1/i_d": store.Signal(x.copy(), "pu"),
                    "IBR1/i_q": store.Signal(np.zeros_like(x), "pu"),
                },
            )
        )
        for t_ev, name in ((0.1, "increase"), (0.2, "decrease")):
            m = event_metrics(
                t,
                x,
                x_sp,
                t_event_s=t_ev,
                window_s=0.1,
                paradigm=name,
                comm_interval_s=DT,
                settle_band=METRIC_SETTLE_BAND,
            )
            rows.append({"controller": c, "inverter": "IBR1", "event": name, "t_event_s": t_ev, **m.as_dict()})
    from store_helpers import prov

    path = store.save_results(tmp_path / "evaluation.h5", provenance=prov(), kind="evaluation", runs=runs, metrics=rows)
    return path, rows


def _assert_labelled(fig):
    for ax in fig.axes:
        if ax.get_label() == "<colorbar>":
            assert ax.get_ylabel(), "colour bar without a label"
            continue
        assert ax.get_xlabel() and ax.get_ylabel(), ax.get_title()
    assert any(ax.get_legend() is not None for ax in fig.axes), "figure without a legend"


def test_response_figure_one_axis_per_event_shared_limits_target_band_zoom(tmp_path):
    path, rows = _evaluation_file(tmp_path)
    figs = plots.figures(path)
    assert [name for name, _ in figs] == ["evaluation_response_IBR1_baseline+rl-spaace"]
    fig = figs[0][1]
    _assert_labelled(fig)
    axes = fig.axes
    assert len(axes) == 2  # one per event
    assert axes[0].get_ylim() == axes[1].get_ylim()  # shared y limits
    assert axes[0].get_ylabel() == "IBR1 i_d (pu)"  # the tracked variable, found from the recorded signals
    labels = [h.get_label() for h in axes[-1].get_legend().legend_handles]
    # the registry's display names (rlspaace.sim.controllers), in its order
    assert labels[:3] == ["baseline", "RL-SPAACE", "target x_sp"] and labels[3].startswith("settle band")
    for ax, ev in zip(axes, ("increase", "decrease")):
        mine = [r for r in rows if r["event"] == ev]
        band = [p for p in ax.patches if p.get_label().startswith("settle band")]
        assert len(band) == 1, "settle band not drawn"
        # in (axes x, data y): the band spans the axis' width at the band's data heights
        ys = band[0].get_patch_transform().transform(band[0].get_path().vertices)[:, 1]
        target, step = mine[0]["target"], abs(mine[0]["step"])
        assert np.isclose(ys.min(), target - METRIC_SETTLE_BAND * step) and np.isclose(
            ys.max(), target + METRIC_SETTLE_BAND * step
        )
        # zoom: up to the slower controller's settling plus the margin, inside this event's window
        slow = max(r["settling_time_s"] for r in mine)
        x_end = max(line.get_xdata().max() for line in ax.get_lines() if len(line.get_xdata()))
        assert 1e3 * slow < x_end <= 1e3 * slow * (1 + plots.MARGIN_FRAC) + 0.2
        assert x_end < 100.0  # never into the next event's window
    fig2 = plots.figures(path, span_s=0.02)[0][1]
    assert all(max(l.get_xdata().max() for l in ax.get_lines()) <= 20.0 + 1e-9 for ax in fig2.axes)


def test_decision_and_training_figures_are_labelled_and_only_trained_paradigms(tmp_path, training_h5):
    figs = plots.figures(training_h5)
    trained = {(d.inverter, d.paradigm) for d in store.read_decision_matrices(training_h5) if (d.matrix >= 0).any()}
    names = [n for n, _ in figs]
    assert sorted(n for n in names if "_decision_" in n) == sorted(f"training_decision_{i}_{p}" for i, p in trained)
    for _, fig in figs:
        _assert_labelled(fig)
    dm = dict(figs)[next(n for n in names if "_decision_" in n)]
    bar = next(ax for ax in dm.axes if ax.get_label() == "<colorbar>")
    assert bar.get_ylabel().startswith("action m")
    # violation episodes are marked, not drawn as their -1000 returns
    n = 40
    ret = np.linspace(-500.0, -100.0, n)
    viol = np.zeros(n, dtype=int)
    viol[[3, 17, 30]] = 1
    ret[viol > 0] = -1000.0
    curve = {"episode": np.arange(n), "ret": ret, "violations": viol, "dm_changes": np.arange(n)[::-1]}
    ((_, fig),) = plots.training_figures(training_h5, curve)
    _assert_labelled(fig)
    ret_ax = fig.axes[0]
    marks = [l for l in ret_ax.get_lines() if l.get_label().startswith("limit violation")]
    assert len(marks) == 1 and list(marks[0].get_xdata()) == [4, 18, 31]  # episodes count from 1
    lo, hi = ret_ax.get_ylim()
    assert lo > -600.0  # no -1000 spike sets the scale
    values = np.concatenate([np.asarray(l.get_ydata(), float) for l in ret_ax.get_lines() if l not in marks])
    assert not np.any(values == -1000.0)


def test_rolling_mean_and_std_by_hand():
    mean, std = plots.rolling(np.array([1.0, 3.0, np.nan, 5.0]), 2)
    assert np.allclose(mean, [1.0, 2.0, 3.0, 5.0]) and np.allclose(std, [0.0, 1.0, 0.0, 0.0])


def test_png_and_pdf_formats_and_unique_names(tmp_path):
    path, _ = _evaluation_file(tmp_path)
    png = plots.plot_file(path, tmp_path / "fig", fmt="png")
    pdf = plots.plot_file(path, tmp_path / "fig", fmt="pdf")
    assert png[0].read_bytes()[:4] == b"\x89PNG" and pdf[0].read_bytes()[:4] == b"%PDF"
    assert png[0].stem == pdf[0].stem and png[0] != pdf[0]
    from PIL import Image

    with Image.open(png[0]) as im:
        assert round(im.info["dpi"][0]) == plots.DPI
    with pytest.raises(UserError, match="--format 'svg'"):
        plots.plot_file(path, tmp_path / "fig", fmt="svg")


def test_sweep_figure_takes_the_registry_styles_and_keeps_the_legend_off_the_data():
    from matplotlib.colors import to_rgba

    from rlspaace.sim import controllers as registry

    col = "param:simulation.comm_interval_s"
    rows = [
        {"controller": c, "inverter": "IBR1", "event": ev, col: x, "peak_excursion_pct": 10.0 * k + x * 1e4 + s}
        for k, c in enumerate(("rl-spaace", "baseline", "spaace"))
        for ev in ("increase", "decrease")
        for x in (1e-5, 1e-4)
        for s in (0, 1)
    ]
    fig = plots.sweep_figure(rows, param="simulation.comm_interval_s", metric="peak_excursion_pct")
    axes = fig.axes
    assert len(axes) == 2 and all(ax.get_ylabel() == "peak %" for ax in axes)  # the table's header, not the key
    lines = {ln.get_label(): ln for ln in axes[0].get_lines()}
    assert list(lines) == ["baseline", "SPAACE", "RL-SPAACE"]  # the registry's order and display names
    for name in ("baseline", "spaace", "rl-spaace"):
        st = registry.style(name)
        ln = lines[registry.display_name(name)]
        assert to_rgba(ln.get_color()) == to_rgba(st.color) and ln.get_linestyle() == st.linestyle
    legend = axes[-1].get_legend()
    assert legend is not None and all(ax.get_legend() is None for ax in axes[:-1])
    fig.canvas.draw()  # the legend sits right of the last panel, outside every axis
    box = legend.get_window_extent()
    assert all(box.x0 >= ax.get_window_extent().x1 for ax in axes)
    plots.plt.close(fig)


def test_sweep_figure_with_a_panel_of_no_finite_value_draws_and_says_so(tmp_path):
    """A sweep point whose policy never reached the decrease's target has no peak (NaN): a
    panel of only such points had a log axis over no data, and `rlspaace sweep` ended in a
    matplotlib traceback after its table was written (found with `sweep --param seed=1 -c
    rl-spaace --max-episodes 16`)."""
    col = "param:seed"
    rows = [
        {"controller": "rl-spaace", "inverter": "IBR1", "event": ev, col: 1.0, "peak_excursion_pct": v}
        for ev, v in (("increase", 55.0), ("decrease", float("nan")))
    ]
    fig = plots.sweep_figure(rows, param="seed", metric="peak_excursion_pct")
    fig.savefig(tmp_path / "sweep.png")  # drew (it raised in tight_layout)
    empty = [ax for ax in fig.axes if "decrease" in ax.get_title()][0]
    assert "no finite peak %" in " ".join(t.get_text() for t in empty.texts)
    plots.plt.close(fig)
