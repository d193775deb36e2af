"""Maps where only some cells fail: absurd hardening (beta = -200 with u_y = 0.01 m)
blows up under a strong record and not under a weak one (see test_solve's
test_failed_solve_is_flagged_not_silent). The failed cells are NaN and flagged, the
minima ignore them, and the suite envelopes skip the records that failed at a
point instead of turning NaN there."""

import warnings

import jax
import numpy as np
import pytest

import tunnel_jax as tj
from tunnel_jax import performance_map, performance_map_suite
from tunnel_jax.model._peak_table import PEAK_VARIABLES


S2 = tj.Structure.content("c2")
D = tj.Design(u_y=0.01, eta_h=0.1)
X = ("beta", np.array([-200.0, -20.0, -5.0, -0.5]))
Y = ("eta_I", np.array([0.1, 0.2]))
PEAK_VARS = PEAK_VARIABLES  # the one peak table
PEAKS = jax.jit(tj.peaks, static_argnames=("system", "substeps"))


@pytest.fixture(scope="module")
def strong():
    return tj.synthetic_record(duration=6.0, seed=1).scaled(5.0)


@pytest.fixture(scope="module")
def weak(strong):
    return strong.scaled(0.01)  # 0.05 x the unscaled record: nothing blows up


@pytest.fixture(scope="module")
def strong_map(strong):
    with pytest.warns(RuntimeWarning, match="map points failed") as caught:
        ds = performance_map(S2, D, strong, X, Y, progress=False)
    # the warning points at the user's call, not inside the package (warn_user)
    assert {w.filename for w in caught if "failed" in str(w.message)} == {__file__}
    return ds


def test_some_cells_fail_and_the_rest_are_exact(strong_map, strong):
    ds = strong_map
    failed = ds["failed"].values
    # beta = -200 and -20 blow up, -5 and -0.5 do not (whatever eta_I).
    np.testing.assert_array_equal(
        failed, np.array([[1, 1], [1, 1], [0, 0], [0, 0]]) > 0
    )
    assert int(ds.attrs["n_failed"]) == 4
    for k in PEAK_VARS:
        assert np.all(np.isnan(ds[k].values[failed])), k
        assert np.all(np.isfinite(ds[k].values[~failed])), k
    # a surviving cell is the stand-alone run, unaffected by its failed neighbours
    # (beta = -0.5: at beta = -5 the stiff hardening amplifies round-off to ~1 %)
    i, j = 3, 1
    pk = PEAKS(S2, D.replace(beta=X[1][i], eta_I=Y[1][j]), strong)
    assert not bool(pk.failed)
    np.testing.assert_allclose(ds["a_c_max_g"].values[i, j], pk.a_c_max_g, rtol=1e-9)


def test_minima_ignore_the_failed_cells(strong_map):
    ds = strong_map
    for k in ("a_c_max_g", "u2_norm"):
        v = ds[k].values
        ok = ~ds["failed"].values
        assert np.isfinite(float(ds[f"min_{k}"]))
        assert float(ds[f"min_{k}"]) == v[ok].min()
        i, j = np.argwhere(v == v[ok].min())[0]
        assert float(ds[f"argmin_{k}_beta"]) == X[1][i]
        assert float(ds[f"argmin_{k}_eta_I"]) == Y[1][j]
        assert float(ds[f"argmin_{k}_beta"]) in (-5.0, -0.5)


def test_suite_envelopes_skip_failed_records(strong, weak, strong_map):
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "map points failed", RuntimeWarning)
        ds = performance_map_suite(S2, D, [strong, weak], X, Y, progress=False)
    failed = ds["failed"].values  # (record, beta, eta_I)
    np.testing.assert_array_equal(failed[0], strong_map["failed"].values)
    assert not failed[1].any()
    np.testing.assert_array_equal(ds["n_records_ok"].values, 2 - failed.sum(axis=0))
    assert ds["n_records_ok"].dtype == np.int32
    np.testing.assert_array_equal(ds["failed_any_record"].values, failed.any(axis=0))
    for k in PEAK_VARS:
        v = ds[k].values
        env_max = ds[f"{k}_max_over_records"].values
        env_mean = ds[f"{k}_mean_over_records"].values
        # finite everywhere: at every point at least the weak record succeeded
        assert np.all(np.isfinite(env_max)), k
        assert np.all(np.isfinite(env_mean)), k
        both = ~failed.any(axis=0)
        np.testing.assert_array_equal(env_max[both], v[:, both].max(axis=0))
        np.testing.assert_allclose(env_mean[both], v[:, both].mean(axis=0), rtol=1e-14)
        # where the strong record failed, the envelopes are the weak record alone
        one = failed[0]
        np.testing.assert_array_equal(env_max[one], v[1][one])
        np.testing.assert_array_equal(env_mean[one], v[1][one])


def test_suite_envelope_is_nan_only_where_every_record_failed(strong):
    x = ("beta", np.array([-200.0, -0.5]))
    y = ("eta_I", np.array([0.2, 0.3]))
    recs = [strong, strong.scaled(1.2)]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        ds = performance_map_suite(S2, D, recs, x, y, progress=False)
    assert any("map points failed" in str(w.message) for w in caught)
    assert {w.filename for w in caught if "failed" in str(w.message)} == {__file__}
    failed = ds["failed"].values
    assert failed[:, 0].all() and not failed[:, 1].any()
    np.testing.assert_array_equal(ds["n_records_ok"].values, [[0, 0], [2, 2]])
    env = ds["a_c_max_g_max_over_records"].values
    assert np.all(np.isnan(env[0])) and np.all(np.isfinite(env[1]))
    env = ds["u2_norm_mean_over_records"].values
    assert np.all(np.isnan(env[0])) and np.all(np.isfinite(env[1]))
