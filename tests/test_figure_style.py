"""The figures fit to print: shared robust colour ranges, labels inside the axes,
legends off the maps, peaks refined, the paper's points marked (no solver runs)."""

import matplotlib


matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import xarray as xr  # noqa: E402

from tunnel_jax import figures, plot  # noqa: E402
from tunnel_jax.studies._refine import refine_omegas  # noqa: E402


def _map(shift=0.0, strip=0.0, n=21):
    T = np.linspace(0.5, 3.0, n)
    e = np.linspace(0.0, 0.5, n)
    A = 0.2 + shift + 0.1 * (T[:, None] - 1.5) ** 2 + 0.2 * (e[None, :] - 0.2) ** 2
    A[:2] += strip  # a narrow strip of high values at the lowest T_h
    U = 0.03 + 0.01 * (T[:, None] - 2.9) ** 2 + 0.02 * (0.5 - e[None, :])
    return xr.Dataset(
        {
            "a_c_max_g": (("T_h", "eta_I"), A),
            "u2_norm": (("T_h", "eta_I"), U),
            "ref_isolated_a_c_max_g": ((), 0.3 + shift),
            "ref_fixed_a_c_max_g": ((), 0.45 + shift),
        },
        coords={"T_h": T, "eta_I": e},
    )


def test_colour_limits_are_shared_and_robust():
    a, b = _map(), _map(shift=0.1, strip=2.0)
    lo, hi, vmax = plot.colour_limits([a, b], "a_c_max_g")
    assert lo == pytest.approx(float(a["a_c_max_g"].min()))
    assert vmax == pytest.approx(float(b["a_c_max_g"].max()))
    assert hi < 0.5 * vmax  # the strip does not set the scale
    # a smooth map keeps nearly its whole range
    _, hi_a, vmax_a = plot.colour_limits(a, "a_c_max_g")
    assert hi_a >= 0.95 * vmax_a


def test_shared_limits_give_equal_colour_bars_and_say_where_they_stop():
    a, b = _map(), _map(shift=0.1, strip=2.0)
    limits = {v: plot.colour_limits([a, b], v) for v in ("a_c_max_g", "u2_norm")}
    fig, axes = plt.subplots(2, 2, figsize=(7.2, 6.3))
    for row, ds in zip(axes, (a, b), strict=True):
        plot.performance_map(ds, axes=row, limits=limits)
    bars = [ax for ax in fig.axes if ax not in axes.ravel()]
    assert len(bars) == 4
    assert bars[0].get_ylim() == pytest.approx(bars[2].get_ylim())  # a_c column
    assert bars[1].get_ylim() == pytest.approx(bars[3].get_ylim())  # u2 column
    assert "Q3 + 1.5 IQR" in bars[0].get_ylabel()
    assert "max" in bars[0].get_ylabel()
    plt.close(fig)


@pytest.mark.parametrize("corner", ["low", "high"])
def test_minimum_label_and_legend_stay_off_the_map(corner):
    ds = _map()
    if corner == "high":  # the minimum in the upper right corner
        ds["a_c_max_g"] = (("T_h", "eta_I"), ds["a_c_max_g"].values[::-1, ::-1])
    fig = plot.performance_map(ds)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    ax = fig.axes[0]
    box = ax.get_window_extent(renderer)
    label = [t for t in ax.texts if t.get_text().startswith("min")][0]
    tb = label.get_window_extent(renderer)
    assert box.x0 <= tb.x0 and tb.x1 <= box.x1 and box.y0 <= tb.y0 and tb.y1 <= box.y1
    assert "$T_h$ = " in label.get_text() and " s" in label.get_text()
    lb = ax.get_legend().get_window_extent(renderer)
    assert lb.y1 <= box.y0  # below the map, not over its contours
    plt.close(fig)


def test_refine_omegas_brackets_the_peaks():
    w = np.linspace(0.5, 8.0, 21)

    def resp(x, wn, z):
        return 1 / np.sqrt((1 - (x / wn) ** 2) ** 2 + (2 * z * x / wn) ** 2)

    curves = [resp(w, 3.3, 0.05), resp(w, 5.3, 0.1)]
    new = refine_omegas(w, curves, 20)
    assert 18 <= new.size <= 20
    assert np.all(np.diff(new) > 0) and not np.isin(new, w).any()
    for wn in (3.3, 5.3):
        near = new[np.abs(new - wn) < 0.75]
        assert near.size >= 5  # dense around each resonance
    # the refined curve reaches closer to the true peak than the coarse one
    ww = np.union1d(w, new)
    assert resp(ww, 3.3, 0.05).max() > 1.2 * resp(w, 3.3, 0.05).max()
    assert refine_omegas(w, [np.linspace(1, 2, 21)], 8).size == 8  # the end


def test_frequency_response_marks_points_and_uses_math_labels():
    om = np.linspace(0.5, 8, 40)
    curves = {
        "isolated": (om, 1 / (1 + (om - 3) ** 2), 0.1 / (1 + (om - 3) ** 2)),
        "hmdi": (om, 0.5 / (1 + (om - 2) ** 2), 0.05 / (1 + (om - 2) ** 2)),
    }
    fig = plot.frequency_response(curves, resonance=3.1, points={"A": 3.1})
    for ax in fig.axes[:2]:
        assert any(t.get_text() == "A" for t in ax.texts)
    assert fig.axes[0].get_ylabel() == r"max $a_c/g$"
    assert fig.axes[1].get_xlabel() == r"$\Omega$ (rad/s)"
    plt.close(fig)


def test_points_of_fig10_are_on_the_columns_of_figs_8a_and_9a():
    assert figures.POINTS["A"] == ("A", 3.1, 1.5)  # Fig. 8a, hardening
    # Fig. 9a, softening: the middle column, as Sect. 5.2 says and the report reads
    assert figures.POINTS["B"] == ("B", 3.0, 1.5)
    from tunnel_jax.reproduction import PAPER

    assert figures.POINTS["B"][2] == PAPER.point_B_T_h
