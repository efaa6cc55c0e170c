"""Figure edges: fig6's disturbance legends above the curves, the robustness colour bars'
ticks, the sweep heat map's colour scales."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from jibsway.scenario import load

SCEN = Path(__file__).resolve().parents[1] / "scenarios"


def _covered_points(fig, ax) -> int:
    """Points of the panel's curves that fall inside its legend or outside its y limits."""
    fig.canvas.draw()
    box = ax.get_legend().get_window_extent()
    lo, hi = ax.get_ylim()
    bad = 0
    for line in ax.get_lines():
        xy = np.column_stack([line.get_xdata(), line.get_ydata()])
        bad += int(np.sum((xy[:, 1] < lo) | (xy[:, 1] > hi)))
        px = ax.transData.transform(xy)
        in_x = (px[:, 0] >= box.x0) & (px[:, 0] <= box.x1)
        inside = in_x & (px[:, 1] >= box.y0) & (px[:, 1] <= box.y1)
        bad += int(np.sum(inside))
    return bad


def test_fig6_disturbance_legends_leave_every_curve_visible():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from jibsway.plotting import legend_above_curves

    sc = load(SCEN / "paper" / "fig6.toml")
    t = np.linspace(0.0, 15.0, 3001)
    D = sc.system.disturbance.evaluate(t)
    assert D[:, 0].max() == pytest.approx(1.5)  # the slew torque step the legend hid
    # the figure of plot_reproduction: 5 x 2 panels of 12 x 12 in, these two at the bottom
    fig, axes = plt.subplots(5, 2, figsize=(12, 12), sharex=True, layout="constrained")
    for i, sym in ((1, "x"), (2, "l")):
        axes[3, 1].plot(t, D[:, i], lw=1, label=f"$D_{sym}$")
    for i, sym in ((0, r"\alpha"), (3, r"\theta_1"), (4, r"\theta_2")):
        axes[4, 1].plot(t, D[:, i], lw=1, label=f"${{D_{{{sym}}}}}$")
    for ax in axes[3:, 1]:
        legend_above_curves(ax)
    try:
        assert _covered_points(fig, axes[4, 1]) == 0
        assert _covered_points(fig, axes[3, 1]) == 0
    finally:
        plt.close(fig)


@pytest.mark.parametrize(
    ("low", "high"), [(4.26, 13.1), (0.0924, 22.0), (1.19e-5, 44.9), (4.3, 6.0), (0.5, 0.51)]
)
def test_log_ticks_give_a_readable_number_inside_the_range(low, high):
    from jibsway.reproduce.robustness import log_ticks

    ticks = log_ticks(low, high)
    assert 4 <= len(ticks) <= 9, ticks
    assert all(low * 0.99 <= t <= high * 1.01 for t in ticks), ticks
    assert len({f"{t:g}" for t in ticks}) == len(ticks)  # labels that differ


def _labels(colorbar) -> list[str]:
    colorbar.ax.figure.canvas.draw()
    axis = colorbar.ax.yaxis
    low, high = colorbar.ax.get_ylim()
    out = []
    for tick in (*axis.get_major_ticks(), *axis.get_minor_ticks()):
        for label in (tick.label1, tick.label2):  # a vertical bar labels its right side
            text = label.get_text()
            if text and label.get_visible() and low <= tick.get_loc() <= high:
                out.append(text)
    return out


def test_the_robustness_colour_bar_of_a_range_under_two_decades_has_readable_ticks():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    from jibsway.reproduce.robustness import label_log_colorbar

    # the reaching-time panel: 4.26 s to 13.1 s, labelled "6 x 10^0" and "10^1" by default
    fig, ax = plt.subplots()
    norm = LogNorm(4.26, 13.1)
    image = ax.imshow(np.array([[4.26, 13.1], [6.0, 8.0]]), norm=norm)
    bar = fig.colorbar(image, ax=ax)
    label_log_colorbar(bar, norm.vmin, norm.vmax)
    try:
        assert _labels(bar) == ["5", "6", "7", "8", "9", "10"]
    finally:
        plt.close(fig)


@pytest.mark.parametrize("samples", [400, 6])  # binned, and too few runs: points
def test_the_sweep_heat_map_gives_each_controller_its_own_colour_scale(
    tmp_path, monkeypatch, samples
):
    from jibsway.sweep import figures

    rng = np.random.default_rng(5)
    m, rope = rng.uniform(0.5, 2.0, samples), rng.uniform(0.6, 1.4, samples)
    # one controller swings a hundred times more: a shared scale left the other flat
    swing = {"calm": 0.02 + 0.01 * m * rope, "wild": 2.0 + 1.0 * m * rope}
    d = pd.DataFrame(
        [
            {"controller": n, "plant.m": m[i], "rope": rope[i], "largest_swing_deg": swing[n][i]}
            for i in range(samples)
            for n in swing
        ]
    )
    seen: dict[str, object] = {}

    def keep(fig, path, plt):
        seen["fig"] = fig
        return path

    monkeypatch.setattr(figures, "save_figure", keep)
    figures._heat(plt_module(), d, ["calm", "wild"], "plant.m", "rope", ("m", "l"), tmp_path)
    fig = seen["fig"]
    try:
        panels = [ax for ax in fig.axes if ax.get_title() in swing]
        assert [ax.get_title() for ax in panels] == ["calm", "wild"]
        for ax in panels:
            image = ax.collections[0]
            shown = np.asarray(image.get_array(), dtype=float)
            shown = shown[np.isfinite(shown)]
            lo, hi = image.norm.vmin, image.norm.vmax
            assert (lo, hi) == (shown.min(), shown.max())  # its own range, whole
            own = swing[ax.get_title()]
            assert own.min() <= lo < hi <= own.max()
        assert len(fig.axes) == 4  # a colour bar beside each panel
    finally:
        plt_module().close(fig)


def plt_module():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
