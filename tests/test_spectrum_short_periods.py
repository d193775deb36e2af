"""Short-period response spectra: sub-stepped peaks (`points_per_period`).

The reference is independent of the Nigam-Jennings code: scipy's DOP853 on each
sample interval (where the input is linear) with its dense output evaluated 200
times per interval, and the largest values refined by a bounded scalar maximiser.
"""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

import tunnel_jax  # noqa: F401  (enables float64)
from tunnel_jax.ground._motion import Record
from tunnel_jax.ground._spectrum import response_spectra, response_spectrum
from tunnel_jax.model._params import ParameterError


RECORDS = Path(__file__).resolve().parents[2] / "shared" / "records"
KOBE = RECORDS / "kobe_takarazuka_000.slammer_full_cmps2.txt"
PERIODS = np.array([0.02, 0.03, 0.05, 0.07, 0.1])


def _continuous_peaks(accel, dt, periods, zeta):
    """max_t |u(t)| of the linearly interpolated record, by solve_ivp."""
    w = 2 * np.pi / periods
    m = w.size
    y = np.zeros(2 * m)
    s = np.linspace(0.0, 1.0, 201)
    best = np.zeros(m)
    where = [[] for _ in range(m)]  # (value, sol, t) of each interval's max
    for i in range(accel.size - 1):
        a0, slope, ti = accel[i], (accel[i + 1] - accel[i]) / dt, i * dt

        def rhs(t, y, a0=a0, slope=slope, ti=ti):
            u, v = y[:m], y[m:]
            return np.concatenate(
                [v, -2 * zeta * w * v - w * w * u - a0 - slope * (t - ti)]
            )

        sol = solve_ivp(
            rhs,
            (ti, ti + dt),
            y,
            method="DOP853",
            rtol=1e-11,
            atol=1e-13,
            dense_output=True,
        )
        U = np.abs(sol.sol(ti + s * dt)[:m])
        k = U.argmax(axis=1)
        for j in range(m):
            if U[j, k[j]] >= 0.99 * best[j]:
                where[j].append((U[j, k[j]], sol.sol, ti + s[k[j]] * dt, ti))
        best = np.maximum(best, U.max(axis=1))
        y = sol.y[:, -1]
    out = np.zeros(m)
    for j in range(m):
        for val, f, t, ti in where[j]:
            if val < 0.99 * best[j]:
                continue
            lo, hi = max(ti, t - dt / 200), min(ti + dt, t + dt / 200)
            r = minimize_scalar(
                lambda x, f=f, j=j: -abs(f(x)[j]),
                bounds=(lo, hi),
                method="bounded",
                options={"xatol": 1e-12},
            )
            out[j] = max(out[j], val, -r.fun)
    return out


@pytest.fixture(scope="module")
def kobe_12s():
    if not KOBE.exists():
        pytest.skip(f"shared record {KOBE.name} not found in {RECORDS}")
    return np.loadtxt(KOBE)[:1201] / 100.0  # first 12 s (the strong part), m/s^2


def test_kobe_short_periods_against_continuous_peak(kobe_12s):
    ref = _continuous_peaks(kobe_12s, 0.01, PERIODS, 0.05)
    fixed = np.asarray(
        response_spectrum(kobe_12s, PERIODS, 0.05, dt=0.01, points_per_period=100).Sd
    )
    samples = np.asarray(
        response_spectrum(kobe_12s, PERIODS, 0.05, dt=0.01, points_per_period=None).Sd
    )
    # the default is the sub-stepped peak (100 points per period)
    default = np.asarray(response_spectrum(kobe_12s, PERIODS, 0.05, dt=0.01).Sd)
    np.testing.assert_array_equal(default, fixed)
    # sub-stepped: within 2e-5 of the continuous peak (and never above it)
    np.testing.assert_allclose(fixed, ref, rtol=2e-5)
    assert np.all(fixed <= ref * (1 + 1e-9))
    # sample peaks: the defect being fixed (T = 0.05 s about 0.8 % low)
    assert samples[2] < 0.995 * ref[2]
    # 10 points per period already gets within 0.1 %
    coarse = np.asarray(
        response_spectrum(kobe_12s, PERIODS, 0.05, dt=0.01, points_per_period=10).Sd
    )
    np.testing.assert_allclose(coarse, ref, rtol=1e-3)


@pytest.mark.parametrize("T", [0.031, 0.047, 0.083])
def test_step_response_peak_closed_form(T):
    # a_g = a0 from t = 0, zeta = 0: u = -(a0 / w^2)(1 - cos w t), peak 2 a0 / w^2
    # at t = T / 2, between samples of dt = 0.01 s.
    a0, dt = 1.3, 0.01
    accel = np.full(100, a0)
    w = 2 * np.pi / T
    exact = 2 * a0 / w**2
    sd = float(response_spectrum(accel, [T], 0.0, dt=dt, points_per_period=100).Sd[0])
    # worst case for 100 points per period: 1 - cos(pi / 100) = 4.9e-4
    assert exact * (1 - 4.9e-4) <= sd <= exact * (1 + 1e-12)
    sd0 = float(response_spectrum(accel, [T], 0.0, dt=dt, points_per_period=None).Sd[0])
    assert sd0 < sd


def test_batched_equals_single_and_long_periods_unchanged():
    rng = np.random.default_rng(3)
    recs = [
        Record(rng.normal(size=400), 0.01, name="a"),
        Record(rng.normal(size=250), 0.02, name="b"),
        Record(rng.normal(size=333), 0.005, name="c"),
        Record(rng.normal(size=123), 0.01, name="d"),  # padded within its dt batch
    ]
    periods = np.array([0.02, 0.05, 0.3, 2.0])
    batch = np.asarray(response_spectra(recs, periods, 0.05, points_per_period=50).Sd)
    assert batch.shape == (4, 4)
    for i, r in enumerate(recs):
        one = np.asarray(response_spectrum(r, periods, 0.05, points_per_period=50).Sd)
        np.testing.assert_allclose(batch[i], one, rtol=1e-12)
        # periods with >= 50 samples per period are not sub-stepped
        plain = np.asarray(
            response_spectrum(r, periods, 0.05, points_per_period=None).Sd
        )
        long = periods >= 50 * float(r.dt)
        np.testing.assert_allclose(one[long], plain[long], rtol=1e-12)
        assert np.all(one >= plain * (1 - 1e-12))
    # without sub-steps the batch equals the sample-peak spectrum
    batch0 = np.asarray(
        response_spectra(recs, periods, 0.05, points_per_period=None).Sd
    )
    for i, r in enumerate(recs):
        np.testing.assert_allclose(
            batch0[i],
            np.asarray(response_spectrum(r, periods, 0.05, points_per_period=None).Sd),
            rtol=1e-12,
        )
    # the defaults agree: both sub-stepped (100 points per period)
    default = np.asarray(response_spectra(recs, periods, 0.05).Sd)
    for i, r in enumerate(recs):
        np.testing.assert_allclose(
            default[i], np.asarray(response_spectrum(r, periods, 0.05).Sd), rtol=1e-12
        )


def test_vmap_and_jit_over_records():
    rng = np.random.default_rng(4)
    A = rng.normal(size=(3, 300))
    periods = np.array([0.02, 0.05, 0.5])

    def sd(a):
        return response_spectrum(a, periods, 0.05, dt=0.01, points_per_period=50).Sd

    loop = np.array([np.asarray(sd(a)) for a in A])
    np.testing.assert_allclose(np.asarray(jax.vmap(sd)(A)), loop, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(jax.jit(sd)(A[1])), loop[1], rtol=1e-12)
    with pytest.raises(ParameterError, match="concrete"):
        jax.jit(lambda T: response_spectrum(A[0], T, dt=0.01, points_per_period=50).Sd)(
            periods
        )


@pytest.mark.wrong_types
@pytest.mark.parametrize("ppp", [1, 0, 2.5, True])
def test_bad_points_per_period(ppp):
    with pytest.raises(ParameterError, match="points_per_period"):
        response_spectrum(np.ones(10), [0.1], 0.05, dt=0.01, points_per_period=ppp)
    with pytest.raises(ParameterError, match="non-empty list"):
        response_spectra([], [0.1])
