import matplotlib


matplotlib.use("Agg")
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402  (a core dependency: never skipped)

import tunnel_jax as tj  # noqa: E402
from tunnel_jax import plot  # noqa: E402


def _map():
    T = np.linspace(0.5, 3.0, 6)
    e = np.linspace(0.0, 0.5, 5)
    A = 0.2 + 0.1 * (T[:, None] - 1.5) ** 2 + 0.2 * (e[None, :] - 0.2) ** 2
    U = 0.03 + 0.01 * (T[:, None] - 2.0) ** 2 + 0.02 * e[None, :]
    ds = xr.Dataset(
        {
            "a_c_max_g": (("T_h", "eta_I"), A),
            "u2_norm": (("T_h", "eta_I"), U),
            "failed": (("T_h", "eta_I"), np.zeros_like(A, bool)),
            "ref_isolated_a_c_max_g": ((), 0.25),
            "ref_fixed_a_c_max_g": ((), 0.9),  # outside the range: not drawn
            "ref_isolated_u2_norm": ((), 0.05),
        },
        coords={"T_h": T, "eta_I": e},
    )
    return ds


def test_performance_map_draws_references_and_minimum(tmp_path):
    ds = _map()
    fig = plot.performance_map(ds, tmp_path / "m.png")
    ax = fig.axes[0]
    texts = [t.get_text() for t in ax.texts]
    assert any("min 0.2" in t for t in texts)  # minimum labelled
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("isolated only" in lab for lab in labels)
    assert not any("non-isolated" in lab for lab in labels)  # out of range
    assert (tmp_path / "m.png").stat().st_size > 5_000


def test_frequency_response_and_spectrum(tmp_path):
    om = np.linspace(0.5, 8, 20)
    curves = {
        "isolated": (om, 1 / (1 + (om - 3) ** 2), 0.1 / (1 + (om - 3) ** 2)),
        "hmdi": (om, 0.5 / (1 + (om - 3) ** 2), None),
    }
    fig = plot.frequency_response(curves, tmp_path / "f.png", resonance=3.1)
    assert len(fig.axes[0].lines) == 3  # two curves and the resonance line
    rec = tj.synthetic_record(duration=5.0)
    plot.record_and_spectrum(rec, tmp_path / "s.png", periods=np.geomspace(0.05, 3, 10))
    assert (tmp_path / "s.png").stat().st_size > 5_000
