"""The figure recipes: what they draw, not only that a PNG has bytes.

The recipes close their figures; a fixture wraps `Figure.savefig` to keep each
figure for inspection (lines' data, contour levels, labels, titles). Each kind of
figure has one full test through `make_figure` (the PNG is written and its data
checked): loops (fig2), linear curves (fig7), frequency-response panels (one
column of fig8), time histories (fig10), records and spectra (fig11), maps (fig12).
The other recipes of a kind are checked on their data at minimal resolution: what
they ask for (the columns, designs and axes of NOTES.md), with a short synthetic
record standing in for the shared ones where only the plumbing is under test.
"""

import matplotlib


matplotlib.use("Agg")

from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from conftest import RECORDS, require  # noqa: E402
from matplotlib.contour import ContourSet  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from test_bouc_wen_closed_form import closed_form_z  # noqa: E402
from test_lagrangian import lagrangian_matrices  # noqa: E402

import tunnel_jax as tj  # noqa: E402
from tunnel_jax import figures  # noqa: E402
from tunnel_jax.studies import _maps  # noqa: E402
from tunnel_jax.studies._refine import PANEL_PX, fill, pass_size, refine_omegas  # noqa: E402


G = 9.81


def _need_records():
    require(RECORDS.is_dir(), f"the shared records {RECORDS}", "../shared/records")


@pytest.fixture
def drawn(monkeypatch):
    """[(file name, Figure)] of every figure a recipe saves (the PNG is written)."""
    figs = []
    real = Figure.savefig

    def keep(self, fname, *args, **kwargs):
        figs.append((Path(fname).name, self))
        return real(self, fname, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    return figs


@pytest.fixture
def drawn_only(monkeypatch):
    """As `drawn`, without rendering a PNG (data tests)."""
    figs = []
    monkeypatch.setattr(
        Figure, "savefig", lambda self, f, *a, **k: figs.append((Path(f).name, self))
    )
    return figs


@pytest.fixture
def short_records(monkeypatch):
    """`find_record` returns a 3 s synthetic record; the names asked for are kept."""
    asked = []

    def find(name, folder=None):
        asked.append(name)
        return tj.synthetic_record(duration=3.0, seed=3, name=f"synthetic {name}")

    monkeypatch.setattr(figures, "find_record", find)
    return asked


def _fake_map(structure, design, record, x, y, **kw):
    """A map Dataset with the recipe's axes and a known bowl-shaped surface: the
    drawing is under test, not the solver (test_maps checks the maps)."""
    import xarray as xr

    xv, yv = np.asarray(x[1], float), np.asarray(y[1], float)
    X, Y = np.meshgrid(
        (xv - xv.mean()) / np.ptp(xv), (yv - yv.mean()) / np.ptp(yv), indexing="ij"
    )
    ds = xr.Dataset(
        {
            "a_c_max_g": ((x[0], y[0]), 0.2 + (X - 0.2) ** 2 + 0.5 * (Y + 0.1) ** 2),
            "u2_norm": ((x[0], y[0]), 0.03 + 0.02 * (X + 0.3) ** 2 + 0.01 * Y),
            "failed": ((x[0], y[0]), np.zeros(X.shape, bool)),
            "ref_isolated_a_c_max_g": ((), 0.3),
            "ref_fixed_a_c_max_g": ((), 0.9),
            "ref_isolated_u2_norm": ((), 0.04),
        },
        coords={x[0]: xv, y[0]: yv},
    )
    return ds.assign(_maps.minima(ds, x[0], y[0]))


@pytest.fixture
def fake_maps(monkeypatch):
    """As `maps_made`, with `_fake_map` instead of computed maps."""
    made = []

    def fake(structure, design, record, x, y, **kw):
        ds = _fake_map(structure, design, record, x, y)
        made.append((design, structure, x, y, record.name, ds))
        return ds

    monkeypatch.setattr(_maps, "performance_map", fake)
    return made


@pytest.fixture
def maps_made(monkeypatch):
    """[(design, structure, x, y, record name, Dataset)] of every map drawn."""
    made = []
    real = _maps.performance_map

    def wrapped(structure, design, record, x, y, **kw):
        ds = real(structure, design, record, x, y, **kw)
        made.append((design, structure, x, y, record.name, ds))
        return ds

    monkeypatch.setattr(_maps, "performance_map", wrapped)
    return made


def _exact_a_c(s, d, system, omegas, a=0.981):
    """|a_c| of a linear system under a sin(Omega t), from the Lagrangian matrices
    of test_lagrangian (written from the paper, not from Model.matrices)."""
    m = {k: np.asarray(v) for k, v in lagrangian_matrices(s, d, system).items()}
    yc, out = float(s.y_c), []
    for w in omegas:
        q = np.linalg.solve(m["K"] - w**2 * m["M"] + 1j * w * m["C"], -m["r"] * a)
        u = q[0] if system == "fixed" else q[3]
        out.append(abs(-(w**2) * (u - yc * q[2]) + a))
    return np.asarray(out)


def _data_lines(ax):
    """The plotted curves (not the axvline of the resonance, whose x is constant)."""
    return [ln for ln in ax.lines if np.ptp(np.asarray(ln.get_xdata(), float)) > 0]


# ------------------------------------------------------------------- loops
def test_fig2_loops_are_the_closed_form(tmp_path, drawn):
    path = figures.make_figure("fig2", tmp_path, resolution=2)
    assert path.stat().st_size > 10_000
    [(name, fig)] = drawn
    assert name == "fig2.png"
    axes = fig.axes
    assert [len(ax.lines) for ax in axes] == [3, 3, 4]
    assert [ax.get_title() for ax in axes] == [
        "(a) hardening, beta = -0.75",
        "(b) softening, beta = +0.75",
        "(c) gamma = 0.25",
    ]
    cases = [
        [(-0.75, g) for g in (0.1, 0.25, 0.5)],
        [(0.75, g) for g in (0.1, 0.25, 0.5)],
        [(b, 0.25) for b in (-0.75, -0.25, 0.25, 0.75)],
    ]
    ts = np.linspace(0.0, 6 * np.pi, 300)  # the recipe's times at resolution 2
    keep = ts >= 4 * np.pi
    for ax, panel in zip(axes, cases, strict=True):
        assert ax.get_xlabel() == r"$\Delta_h/u_y$"
        assert ax.get_ylabel() == r"$F_h/F_y$"
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        for line, (beta, gamma), lab in zip(ax.lines, panel, labels, strict=True):
            x, y = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
            np.testing.assert_allclose(x, 2 * np.sin(ts[keep]), atol=1e-12)
            z, _ = closed_form_z(ts, 0.2, 1.0, 0.1, 1.0, beta, gamma)
            np.testing.assert_allclose(y, z[keep], rtol=0, atol=1e-5)  # F/F_y = z
            assert lab in (f"gamma = {gamma:g}", f"beta = {beta:g}")
    # softening saturates below z = A / (beta + gamma), hardening goes beyond 1.5 F_y
    for ln, (beta, gamma) in zip(axes[1].lines, cases[1], strict=True):
        assert 0.7 < np.max(ln.get_ydata()) < 1 / (beta + gamma)
    assert min(np.max(ln.get_ydata()) for ln in axes[0].lines) > 1.5


# ----------------------------------------------------------- linear curves
def test_fig7_curves_are_the_exact_transfer_functions(tmp_path, drawn):
    path = figures.make_figure("fig7", tmp_path, resolution=2)
    assert path.stat().st_size > 10_000
    [(_, fig)] = drawn
    [ax] = fig.axes
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    assert ax.get_xlabel() == r"$\Omega$ (rad/s)"
    lines = ax.lines
    assert len(lines) == 6
    labels = [ln.get_label() for ln in lines]
    Ks = (16_667e3, 166_667e3, 1_666_667e3)
    for k, K in enumerate(Ks):
        s = tj.Structure.content("c1", K=K)
        for j, system in enumerate(("fixed", "isolated")):
            line = lines[2 * k + j]
            assert f"K = {K / 1e3:,.0f} kN/m$^3$" in labels[2 * k + j]
            assert labels[2 * k + j].startswith(
                "non-isolated" if system == "fixed" else "isolated"
            )
            w = np.asarray(line.get_xdata())
            np.testing.assert_allclose(w, np.geomspace(0.5, 300.0, 15))
            ref = _exact_a_c(s, tj.Design(T_is=2.0), system, w) / G
            np.testing.assert_allclose(line.get_ydata(), ref, rtol=1e-8)
            # at low frequency the content moves with the ground: a_c -> a = 0.1 g
            assert abs(line.get_ydata()[0] - 0.1) < (
                0.01 if system == "fixed" else 0.02
            )
        # isolated lines are drawn thick, the non-isolated thin
        assert lines[2 * k + 1].get_linewidth() > lines[2 * k].get_linewidth()


# ------------------------------------------- frequency-response panels
def test_frf_panel_draws_the_steady_state_curves(tmp_path, drawn):
    """One column of Fig. 8a (T_is = 2 s, T_h = 1.5 s, hardening) at two
    frequencies: the recipe's drawing code in full."""
    out = tmp_path / "frf.png"
    figures._frf_panels(out, "Fig. 8a, hardening", 2.0, (1.5,), -0.5, 2)
    assert out.stat().st_size > 10_000
    [(_, fig)] = drawn
    top, bottom = fig.axes
    assert fig._suptitle.get_text() == "Fig. 8a, hardening"
    assert top.get_title() == "$T_h$ = 1.5 s"
    assert (
        top.get_ylabel() == r"max $a_c/g$" and bottom.get_ylabel() == r"max $u_2$ (m)"
    )
    curves = _data_lines(top)
    assert [ln.get_label() for ln in curves] == ["isolated only", "HMD", "HMDI"]
    assert [ln.get_linestyle() for ln in curves] == ["-", "--", "-"]
    assert len(_data_lines(bottom)) == 3
    for ln in curves:  # the Omega range of the figure, refined around the peaks
        x = np.asarray(ln.get_xdata())
        assert x[0] == pytest.approx(0.5) and x[-1] == pytest.approx(8.0)
        assert np.all(np.diff(x) > 0)
        assert np.all(np.isfinite(ln.get_ydata())) and np.all(ln.get_ydata() > 0)
    # The isolated-only curve is linear: the exact transfer function.
    s, d = tj.Structure.content("c1"), tj.Design(T_is=2.0, zeta_is=0.1)
    omegas = np.asarray(curves[0].get_xdata())
    ref = _exact_a_c(s, d, "isolated", omegas) / G
    np.testing.assert_allclose(curves[0].get_ydata(), ref, rtol=1e-3)
    # The dashed vertical line is the isolated resonance (3.111 rad/s for T_is = 2 s,
    # test_isolated_resonance), on both panels.
    for ax in (top, bottom):
        [vline] = [ln for ln in ax.lines if np.ptp(np.asarray(ln.get_xdata())) == 0]
        assert abs(float(vline.get_xdata()[0]) - 3.111) < 1e-3


def _resonance(w, wn=3.3, zeta=0.05):
    """|x / x_static| of a linear oscillator: a sharp peak in closed form."""
    return 1 / np.sqrt((1 - (w / wn) ** 2) ** 2 + (2 * zeta * w / wn) ** 2)


def _on_screen(w, y, top):
    """Frequencies and values in pixels of a printed panel (`PANEL_PX`)."""
    width, height = PANEL_PX
    return (w - 0.5) / 7.5 * width, y / top * height


def _distance_to_polyline(px, py, X, Y):
    """The distance (pixels) of each point (px, py) to the polyline (X, Y)."""
    best = np.full(px.shape, np.inf)
    for k in range(len(X) - 1):
        dx, dy = X[k + 1] - X[k], Y[k + 1] - Y[k]
        t = np.clip(((px - X[k]) * dx + (py - Y[k]) * dy) / (dx * dx + dy * dy), 0, 1)
        best = np.minimum(best, np.hypot(px - X[k] - t * dx, py - Y[k] - t * dy))
    return best


@pytest.mark.parametrize("zeta", [0.05, 0.08])
def test_refined_curve_shows_no_corner_at_print_size(zeta):
    """The passes of Figs. 8-9 (`_adaptive_frf`: a uniform pass, then one as large
    where the curve bends) on a resonance in closed form, drawn on a printed panel
    (7.2 in wide, three columns, 200 dpi): the polyline stays within 1.5 pixels of
    the curve everywhere (under a third of the HMDI line's width, 5 pixels); below
    half the top, where the curve bends gently, it turns by less than 10 degrees at
    every vertex (near the top the curve itself turns by over 120 degrees within a
    few pixels: the distance is the measure there); the top is reached to 1 %. The
    recipe before this one (21 uniform, then 20 around the peak) was 3.6 and 2.4
    pixels off and turned by up to 23 and 19 degrees below half the top."""
    size = pass_size(41)
    w = np.linspace(0.5, 8.0, size)
    new = refine_omegas(w, [_resonance(w, zeta=zeta)], size, max_peaks=2)
    assert new.size == size and not np.isin(new, w).any()
    w = np.union1d(w, fill(w, new, size))
    assert w.size == 2 * size
    fine = np.linspace(0.5, 8.0, 40_001)
    top = _resonance(fine, zeta=zeta).max()
    X, Y = _on_screen(w, _resonance(w, zeta=zeta), top)
    assert (
        _distance_to_polyline(
            *_on_screen(fine, _resonance(fine, zeta=zeta), top), X, Y
        ).max()
        < 1.5
    )
    seg = np.stack([np.diff(X), np.diff(Y)], axis=1)
    turn = np.degrees(
        np.abs(
            np.arctan2(
                seg[:-1, 0] * seg[1:, 1] - seg[:-1, 1] * seg[1:, 0],
                np.sum(seg[:-1] * seg[1:], axis=1),
            )
        )
    )
    assert turn[Y[1:-1] < 0.5 * PANEL_PX[1]].max() < 10.0
    assert Y.max() / PANEL_PX[1] > 0.99


def test_refine_omegas_spends_its_points_where_the_curve_bends():
    """The straight parts of a curve get no point while a bend is left; a jump is
    not split below `min_width` pixels; a curve that bends nowhere spreads them."""
    w = np.linspace(0.5, 8.0, 31)
    bend = np.where(w < 4.0, 1.0, 1.0 + (w - 4.0))  # a corner at 4 rad/s
    new = refine_omegas(w, [bend], 6, max_peaks=0)
    assert new.size == 6 and np.all(np.abs(new - 4.0) < 0.25 + 1e-9)
    jump = np.where(w < 4.1, 1.0, 2.0)
    new = refine_omegas(w, [jump], 40, max_peaks=0, min_width=4.0)
    inside = new[(new > 3.75) & (new < 4.25)]
    assert inside.size >= 1 and np.diff(np.union1d(w, new)).min() * 400 / 7.5 >= 4.0
    assert refine_omegas(w, [np.ones_like(w)], 5).size == 5


def test_frf_passes_share_one_compiled_size(monkeypatch):
    """Every call of `_adaptive_frf` runs the same number of frequencies (one
    compiled solve for all passes, columns and figures): `FRF_PASSES` calls per
    curve, the first uniform and with the marked point."""
    import xarray as xr

    from tunnel_jax.studies import _frequency

    sizes = []

    def fake(structure, design, omegas, systems):
        w = np.asarray(omegas)
        sizes.append(w.size)
        peak = 2.4 if float(design.eta_I) > 0 else 2.8
        a = 0.981 * _resonance(w, peak, 0.05)
        return xr.Dataset(
            {
                "a_c_max": (("system", "Omega"), a[None]),
                "u2_max": (("system", "Omega"), 0.1 * a[None]),
            },
            coords={"system": ["hmdi"], "Omega": w},
        ).assign(isolated_resonance=3.111)

    monkeypatch.setattr(_frequency, "frequency_response", fake)
    s, d = tj.Structure.content("c1"), tj.Design(T_is=2.0, eta_I=0.3, beta=-0.5)
    iso, hmdi, hmd, res = figures._adaptive_frf(s, d, 41, extra=[3.1])
    assert sizes == [pass_size(41)] * (2 * figures.FRF_PASSES)
    assert hmdi[0].size == figures.FRF_PASSES * sizes[0] and 3.1 in hmdi[0]
    assert np.all(np.diff(hmdi[0]) > 0) and np.all(np.diff(hmd[0]) > 0)
    assert res == 3.111


@pytest.mark.parametrize(
    "name, panels",
    [
        (
            "fig8",
            [
                ("fig8a.png", 2.0, (1.5, 2.0, 2.5), -0.5),
                ("fig8.png", 3.0, (2.5, 3.0, 3.5), -0.5),
            ],
        ),
        (
            "fig9",
            [
                ("fig9a.png", 2.0, (1.0, 1.5, 2.0), 0.5),
                ("fig9.png", 3.0, (2.0, 2.5, 3.0), 0.5),
            ],
        ),
    ],
)
def test_fig8_fig9_ask_for_the_columns_of_notes(name, panels, tmp_path, monkeypatch):
    """NOTES.md: the T_h columns of Figs. 8-9 and beta = -0.5 / +0.5 (Fig. 9's
    caption repeats -0.5, read +0.5)."""
    calls = []
    monkeypatch.setattr(
        figures,
        "_frf_panels",
        lambda out, title, T_is, T_hs, beta, n, structure=None, point=None, **kw: (
            calls.append((out.name, T_is, tuple(T_hs), beta, n, title))
        ),
    )
    figures.make_figure(name, tmp_path, resolution=2)
    assert [c[:4] for c in calls] == panels
    assert all(c[4] == 2 for c in calls)
    assert all(("hardening" if name == "fig8" else "softening") in c[5] for c in calls)
    assert [p.name for p in figures.figure_files(name, tmp_path)] == [
        p[0] for p in panels
    ]


# ----------------------------------------------------------- time histories
def test_fig10_time_histories(tmp_path, drawn):
    path = figures.make_figure("fig10", tmp_path, resolution=2)
    assert path.stat().st_size > 10_000
    [(_, fig)] = drawn
    axes = np.asarray(fig.axes).reshape(2, 3)
    s, omegas = tj.Structure.content("c1"), (3.1, 3.0)
    for row, omega, name in zip(axes, omegas, "AB", strict=True):
        assert row[0].get_title().startswith(rf"point {name}: $\Omega$ = {omega} rad/s")
        assert [ln.get_label() for ln in row[0].lines] == [
            "isolated only",
            "HMD",
            "HMDI",
        ]
        assert [ln.get_label() for ln in row[2].lines] == ["u2", "u_h"]
        lo, hi = row[0].get_xlim()
        assert hi == 60.0 and abs(lo - (60.0 - 12 * np.pi / omega)) < 1e-12
        # the isolated frame is linear: its steady amplitude is the transfer function
        iso = row[0].lines[0]
        t, a_c = np.asarray(iso.get_xdata()), np.asarray(iso.get_ydata())
        window = t >= lo
        ref = _exact_a_c(s, tj.Design(T_is=2.0), "isolated", [omega])[0] / G
        assert abs(np.abs(a_c[window]).max() - ref) / ref < 2e-3
        # u2 of the isolated run on the second panel: the same run's displacement
        assert len(row[1].lines) == 3
    assert [ax.get_xlabel() for ax in axes[-1]] == ["t (s)"] * 3


# ------------------------------------------------------- records, spectra
def test_fig11_records_and_spectra(tmp_path, drawn):
    _need_records()
    path = figures.make_figure("fig11", tmp_path, resolution=2, records_dir_=RECORDS)
    assert path.stat().st_size > 10_000
    [(_, fig)] = drawn
    axes = np.asarray(fig.axes).reshape(-1, 2)
    # Christchurch 2011 is not among the shared records: Kobe and Parkfield rows
    assert len(axes) == 2
    kobe = tj.ground.find_record("kobe", RECORDS)
    assert axes[0][0].get_title(loc="left") == kobe.name
    [line] = axes[0][0].lines
    np.testing.assert_allclose(line.get_ydata(), np.asarray(kobe.accel) / tj.G_RECORD)
    [sp] = axes[0][1].lines
    T, psa = np.asarray(sp.get_xdata()), np.asarray(sp.get_ydata())
    np.testing.assert_allclose(T, np.geomspace(0.02, 5.0, 200))
    # a stiff oscillator follows the ground: PSa(0.02 s) ~ PGA
    pga = np.abs(np.asarray(kobe.accel)).max() / tj.G_RECORD
    assert abs(psa[0] - pga) / pga < 0.05
    assert axes[-1][1].get_xlabel() == "T (s)"


# ------------------------------------------------------------------- maps
def _check_map_panels(fig, datasets, variables=("a_c_max_g", "u2_norm")):
    """Each map panel is a filled contour of its Dataset's variable, with the grid
    minimum marked and labelled and the axes named after the fields."""
    panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert len(panels) == 2 * len(datasets)
    for k, ds in enumerate(datasets):
        xname, yname = ds["a_c_max_g"].dims
        for ax, var in zip(panels[2 * k : 2 * k + 2], variables, strict=True):
            filled = [
                c for c in ax.collections if isinstance(c, ContourSet) and c.filled
            ]
            assert len(filled) == 1
            levels, Z = np.asarray(filled[0].levels), np.asarray(ds[var])
            # the levels, shared by the panels that compare and capped at a robust
            # upper limit (plot.colour_limits), cover the data's minimum
            assert np.all(np.diff(levels) > 0)
            assert levels[0] <= np.nanmin(Z) < levels[-1]
            i, j = np.unravel_index(np.nanargmin(Z), Z.shape)
            [marker] = [ln for ln in ax.lines if ln.get_marker() == "o"]
            assert marker.get_xdata()[0] == ds[xname].values[i]
            assert marker.get_ydata()[0] == ds[yname].values[j]
            assert any(t.get_text().startswith(f"min {Z[i, j]:.3g}") for t in ax.texts)
            assert xname in ax.get_xlabel() or ax.get_xlabel() != ""
    return panels


def test_fig12_maps_are_the_performance_maps(tmp_path, drawn, maps_made):
    _need_records()
    path = figures.make_figure("fig12", tmp_path, resolution=2, records_dir_=RECORDS)
    assert path.stat().st_size > 10_000
    [(_, fig)] = drawn
    assert len(maps_made) == 2
    datasets = [m[-1] for m in maps_made]
    panels = _check_map_panels(fig, datasets)
    assert panels[0].get_title(loc="left") == r"(a) hardening, $\beta = -0.5$"
    assert panels[2].get_title(loc="left") == r"(b) softening, $\beta = +0.5$"
    assert fig._suptitle.get_text() == r"Fig. 12: $T_h$–$\eta_I$, Kobe, $T_{is}$ = 2 s"
    for (d, s, x, y, rec, _), beta in zip(maps_made, (-0.5, 0.5), strict=True):
        assert float(d.beta) == beta and float(d.T_is) == 2.0
        assert float(s.m_c) == pytest.approx(4221.24)
        assert x[0] == "T_h" and list(x[1]) == [0.5, 3.0]
        assert y[0] == "eta_I" and list(y[1]) == [0.0, 0.5]
        assert "kobe" in rec.lower()


# The other map recipes: the maps they ask for (NOTES.md: content c2, eta_h = 0.1,
# u_y = 0.2 m where it is no axis, eta_I = 0.2 for Figs. 15-16, the axis ranges),
# drawn at 2 x 2 points (on a known surface) with a synthetic record.
MAP_RECIPES = {
    "fig13": (
        "kobe",
        [("T_h", 1.0, 4.0, "eta_I", 0.0, 0.5, 3.0, b) for b in (-0.5, 0.5)],
    ),
    "fig15": (
        "kobe",
        [
            ("T_h", lo, hi, "beta", -0.75, 0.75, T, None)
            for T, lo, hi in ((2.0, 0.5, 3.0), (3.0, 1.0, 4.0))
        ],
    ),
    "fig16": (
        "kobe",
        [("T_h", 0.5, 3.0, "u_y", 0.05, 0.5, 2.0, b) for b in (-0.5, 0.5)],
    ),
    "fig18": (
        "parkfield",
        [("T_h", 0.5, 3.0, "eta_I", 0.0, 0.5, 2.0, b) for b in (-0.5, 0.5)],
    ),
}


@pytest.mark.parametrize("name", sorted(MAP_RECIPES))
def test_map_recipes_on_their_data(
    name, tmp_path, drawn_only, short_records, fake_maps
):
    record, expected = MAP_RECIPES[name]
    maps_made = fake_maps
    figures.make_figure(name, tmp_path, resolution=2)
    assert short_records == [record]
    assert len(maps_made) == len(expected)
    for (d, s, x, y, rec, _), exp in zip(maps_made, expected, strict=True):
        xn, x0, x1, yn, y0, y1, T_is, beta = exp
        assert (x[0], list(x[1])) == (xn, [x0, x1])
        assert (y[0], list(y[1])) == (yn, [y0, y1])
        assert float(d.T_is) == T_is and float(d.eta_h) == 0.1
        if beta is not None:
            assert float(d.beta) == beta
        if "u_y" not in (xn, yn):
            assert float(d.u_y) == 0.2
        if name in ("fig15", "fig16"):
            assert float(d.eta_I) == 0.2
        assert float(s.m_c) == pytest.approx(4221.24) and float(s.x_c) == 1.0
        assert rec == f"synthetic {record}"
    [(fname, fig)] = drawn_only
    assert fname == f"{name}.png"
    _check_map_panels(fig, [m[-1] for m in maps_made])


def test_fig14_time_histories_at_the_map_minima(
    tmp_path, drawn_only, short_records, fake_maps
):
    maps_made = fake_maps
    figures.make_figure("fig14", tmp_path, resolution=3)
    assert short_records == ["kobe", "kobe"]
    (maps_name, maps_fig), (name, fig) = drawn_only
    assert (maps_name, name) == ("fig14_maps.png", "fig14.png")
    _check_map_panels(maps_fig, [m[-1] for m in maps_made])
    axes = np.asarray(fig.axes).reshape(4, 3)
    titles = [row[0].get_title(loc="left") for row in axes]
    expected = []
    for ds, label, names in zip(
        [m[-1] for m in maps_made],
        (r"hardening, $\beta = -0.5$", r"softening, $\beta = +0.5$"),
        (("A", "B"), ("C", "D")),
        strict=True,
    ):
        for var, nm in zip(("a_c_max_g", "u2_norm"), names, strict=True):
            T_h, eta_I = (
                float(ds[f"argmin_{var}_T_h"]),
                float(ds[f"argmin_{var}_eta_I"]),
            )
            expected.append(
                f"{nm}: {label}, $T_h$ = {T_h:.2f} s, " + rf"$\eta_I$ = {eta_I:.2f}"
            )
    assert titles == expected
    for row in axes:
        assert [ln.get_label() for ln in row[0].lines] == ["a_c", "a_h"]
        assert [ln.get_label() for ln in row[1].lines] == ["u2", "u_h"]
        t = np.asarray(row[0].lines[0].get_xdata())
        assert t[0] == 0.0 and abs(t[-1] - 3.0) < 1e-9  # the whole (short) record
        assert len(row[2].lines) >= 1  # the hysteresis loop
        assert np.all(np.isfinite(row[2].lines[0].get_ydata()))


# ------------------------------------------------------------------ errors
def test_missing_record_says_where_to_get_it(tmp_path):
    # the Christchurch 2011 record is not among the shared files (PROVENANCE.md)
    with pytest.raises(figures.RecordNotFound, match="RSN 8123"):
        figures.make_figure("fig17", tmp_path, resolution=2, records_dir_=tmp_path)
    assert not (tmp_path / "fig17.png").exists()


def test_every_recipe_is_tested():
    tested = {
        "fig2",
        "fig7",
        "fig8",
        "fig9",
        "fig10",
        "fig11",
        "fig12",
        "fig14",
        "fig17",
        *MAP_RECIPES,
    }
    assert tested == set(figures.FIGURES)


def test_unknown_figure():
    with pytest.raises(figures.ParameterError, match="fig99"):
        figures.make_figure("fig99")
