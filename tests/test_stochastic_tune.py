"""Tuning on the stationary random response through the tuner `tune` (a
`StationaryLoad` as its load case): the optimum against the brute-force minimum
of a stochastic map, without and with an active u2 limit."""

import numpy as np
import pytest

import tunnel_jax as tj
from tunnel_jax.stochastic import KanaiTajimi, StationaryLoad, stochastic_tune


KT = KanaiTajimi(0.01, 5 * np.pi, 0.6)
S = tj.Structure.content("c2")
D = tj.Design()
BOUNDS = {"T_h": (1.5, 3.0), "zeta_h": (0.0, 0.3)}
T_H, ZETA = np.linspace(1.5, 3.0, 31), np.linspace(0.0, 0.3, 31)


@pytest.fixture(scope="module")
def grid():
    return tj.stochastic_map(S, D, KT, ("T_h", T_H), ("zeta_h", ZETA), progress=False)


def _grid_min(ds, limit=None):
    a = ds["a_c_rms_g"].values.copy()
    if limit is not None:
        a[ds["u2_norm"].values > limit] = np.inf
    i, j = np.unravel_index(np.argmin(a), a.shape)
    return a[i, j], T_H[i], ZETA[j]


def test_tune_with_stationary_load_against_map(grid):
    load = StationaryLoad(KT, duration=20.0)
    r = tj.tune(S, D, load, "single", ("T_h", "zeta_h"), BOUNDS, starts=3)
    a_min, t, z = _grid_min(grid)
    assert r.converged and r.records == ("stationary",)
    assert r.a_c_max_g <= a_min + 1e-12  # no grid point is better
    assert abs(r.values["T_h"] - t) <= T_H[1] - T_H[0]
    assert abs(r.values["zeta_h"] - z) <= ZETA[1] - ZETA[0]
    # the reported value is stochastic_response's at the optimum
    ref = tj.stochastic_response(r.structure, r.design, KT, "hmdi")
    np.testing.assert_allclose(r.a_c_max_g, ref.rms["a_c"] / S.g, rtol=1e-12)
    np.testing.assert_allclose(r.u2_norm, ref.peak["u2"] / (2 * S.l_x), rtol=1e-12)


def test_stochastic_tune_active_u2_limit_against_map(grid):
    free = _grid_min(grid)
    i = np.argmin(np.abs(T_H - free[1]))
    j = np.argmin(np.abs(ZETA - free[2]))
    # a limit 3 % below the unconstrained optimum's expected peak u2
    limit = 0.97 * float(grid["u2_norm"].values[i, j])
    r = stochastic_tune(
        S, D, KT, ("T_h", "zeta_h"), BOUNDS, limit_u2=limit, grid_points=5
    )
    a_min, t, z = _grid_min(grid, limit)
    assert r.feasible and r.converged
    assert abs(r.u2_norm / limit - 1) < 2e-3  # the limit is active
    assert any(s.startswith("u2_norm <=") for s in r.result.active)
    assert r.a_c_g <= a_min + 1e-12
    assert r.a_c_g > free[0]
    assert abs(r.values["T_h"] - t) <= 2 * (T_H[1] - T_H[0])
    assert abs(r.values["zeta_h"] - z) <= 2 * (ZETA[1] - ZETA[0])


@pytest.mark.wrong_types
def test_stationary_load_checks():
    with pytest.raises(tj.ParameterError, match="statistic = 'max'"):
        StationaryLoad(KT, statistic="max")
    with pytest.raises(tj.ParameterError, match="duration = -1.0"):
        StationaryLoad(KT, duration=-1.0)
    with pytest.raises(tj.ParameterError, match="psd must be"):
        StationaryLoad("kt")
