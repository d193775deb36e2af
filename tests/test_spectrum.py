"""Tests of tunnel_jax.ground._spectrum: the Nigam-Jennings SDOF recurrence and spectra."""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path

import jax
import numpy as np
import pytest
import scipy.linalg
from conftest import require_file
from scipy.integrate import solve_ivp

import tunnel_jax  # noqa: F401  (enables float64)
from tunnel_jax.ground._motion import G_RECORD, Record
from tunnel_jax.ground._spectrum import (
    Spectrum,
    _closed_form_coefficients,
    _series_coefficients,
    nigam_jennings_coefficients,
    response_spectrum,
    sdof_response,
)
from tunnel_jax.model._params import ParameterError


RECORDS = Path(__file__).resolve().parents[2] / "shared" / "records"
KOBE = RECORDS / "kobe_takarazuka_000.slammer_full_cmps2.txt"

# Most tests use records of N samples and 3 periods so that the jitted functions
# compile only a few times (compilation dominates the runtime).
N = 300


def _random_record(n=N, dt=0.02, seed=0):
    """A random piecewise-linear record (m/s^2) with zero start."""
    rng = np.random.default_rng(seed)
    a = rng.normal(scale=2.0, size=n)
    a[0] = 0.0
    return a, dt


def _ivp_response(accel, dt, periods, zeta, rtol=1e-12):
    """u(t_i) for each period by solve_ivp (DOP853), one segment at a time.

    Integrating each interval separately keeps the kinks of the piecewise-linear
    input at segment ends, where the integrator restarts, so the tight tolerance
    is actually reached.
    """
    w = 2 * np.pi / np.asarray(periods, dtype=float)
    m = w.size
    y = np.zeros(2 * m)
    out = np.zeros((m, accel.size))
    for i in range(accel.size - 1):
        a0, slope, ti = accel[i], (accel[i + 1] - accel[i]) / dt, i * dt

        def rhs(t, y, a0=a0, slope=slope, ti=ti):
            u, v = y[:m], y[m:]
            ag = a0 + slope * (t - ti)
            return np.concatenate([v, -2 * zeta * w * v - w * w * u - ag])

        sol = solve_ivp(rhs, (ti, ti + dt), y, method="DOP853", rtol=rtol, atol=1e-14)
        y = sol.y[:, -1]
        out[:, i + 1] = y[:m]
    return out


# --------------------------------------------------------------------------------------
# Coefficients
# --------------------------------------------------------------------------------------


def _expm_coefficients(omega, zeta, dt):
    """A, B from the exponential of the augmented (u, v, a_g, a_g') system."""
    M = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-(omega**2), -2 * zeta * omega, -1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [0.0, 0.0, 0.0, 0.0],
        ]
    )
    E = scipy.linalg.expm(M * dt)
    A = E[:2, :2]
    B = np.stack([E[:2, 2] - E[:2, 3] / dt, E[:2, 3] / dt], axis=1)
    return A, B


def _exact_B(omega_dt: Fraction, zeta: Fraction, dt: Fraction, terms=60):
    """B in exact rational arithmetic from the phi-function Taylor series."""
    w = omega_dt / dt
    X = [[Fraction(0), dt], [-w * w * dt, -2 * zeta * w * dt]]

    def mm(a, b):
        return [
            [sum(a[i][k] * b[k][j] for k in range(2)) for j in range(2)] for i in (0, 1)
        ]

    eye = [[Fraction(int(i == j)) for j in range(2)] for i in range(2)]
    p2 = [[e / math.factorial(terms + 1) for e in row] for row in eye]
    for j in range(terms - 2, -1, -1):
        xp = mm(X, p2)
        p2 = [
            [eye[i][k] / math.factorial(j + 2) + xp[i][k] for k in range(2)]
            for i in (0, 1)
        ]
    xp = mm(X, p2)
    p1 = [[eye[i][k] + xp[i][k] for k in range(2)] for i in range(2)]
    return np.array(
        [[float(-dt * (p1[i][1] - p2[i][1])), float(-dt * p2[i][1])] for i in range(2)]
    )


@pytest.mark.parametrize("omega_dt", [0.3, 1.0, 2.5, 6.0])
@pytest.mark.parametrize("zeta", [0.0, 0.05, 0.5, 0.95])
def test_coefficients_match_matrix_exponential(omega_dt, zeta):
    dt = 0.01
    omega = omega_dt / dt
    A, B = map(np.asarray, nigam_jennings_coefficients(omega, zeta, dt))
    A_ref, B_ref = _expm_coefficients(omega, zeta, dt)
    np.testing.assert_allclose(A, A_ref, rtol=1e-12, atol=1e-14 * np.abs(A_ref).max())
    np.testing.assert_allclose(B, B_ref, rtol=1e-11, atol=1e-14 * np.abs(B_ref).max())


@pytest.mark.parametrize(
    "omega_dt", [Fraction(1, 1000), Fraction(1, 100), Fraction(1, 5), Fraction(99, 100)]
)
@pytest.mark.parametrize("zeta", [Fraction(0), Fraction(1, 20), Fraction(19, 20)])
def test_small_step_coefficients_are_exact(omega_dt, zeta):
    # Where the closed form cancels (omega dt << 1) the series branch is used; it
    # must agree with exact rational arithmetic to a few ulp.
    dt = Fraction(1, 100)
    B = np.asarray(
        nigam_jennings_coefficients(float(omega_dt / dt), float(zeta), float(dt))[1]
    )
    np.testing.assert_allclose(B, _exact_B(omega_dt, zeta, dt), rtol=5e-15)


@pytest.mark.parametrize("zeta", [0.0, 0.05, 0.95])
def test_branches_agree_at_switch(zeta):
    dt, omega = 0.01, 1.0 / 0.01  # omega dt = 1, the switch point
    for closed, series in zip(
        jax.jit(_closed_form_coefficients)(omega, zeta, dt),
        jax.jit(_series_coefficients)(omega, zeta, dt),
        strict=True,
    ):
        np.testing.assert_allclose(np.asarray(closed), np.asarray(series), rtol=1e-13)


# --------------------------------------------------------------------------------------
# Closed-form SDOF cases
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("T", [0.3, 2.0, 20.0])
@pytest.mark.parametrize("zeta", [0.0, 0.05, 0.3, 0.9])
def test_step_response(T, zeta):
    a0, dt, n = 0.7, 0.05, N
    u, v, a_abs = map(np.asarray, sdof_response(np.full(n, a0), dt, T, zeta))
    t = np.arange(n) * dt
    w = 2 * np.pi / T
    sq = np.sqrt(1 - zeta**2)
    wd = w * sq
    e = np.exp(-zeta * w * t)
    u_ref = -(a0 / w**2) * (1 - e * (np.cos(wd * t) + zeta / sq * np.sin(wd * t)))
    v_ref = -(a0 / w**2) * e * (w / sq) * np.sin(wd * t)
    scale_u = np.abs(u_ref).max()
    scale_v = np.abs(v_ref).max()
    assert np.abs(u - u_ref).max() <= 1e-10 * scale_u
    assert np.abs(v - v_ref).max() <= 1e-10 * scale_v
    # absolute acceleration = u'' + a_g = -(2 zeta w v + w^2 u)
    np.testing.assert_allclose(a_abs, -2 * zeta * w * v_ref - w**2 * u_ref, atol=1e-9)
    assert u[0] == v[0] == a_abs[0] == 0.0


@pytest.mark.parametrize("T", [0.25, 0.5, 3.0])
@pytest.mark.parametrize("zeta", [0.0, 0.05, 0.5])
def test_ramp_response_exact_with_coarse_dt(T, zeta):
    # a_g = c t, sampled at dt = 0.1 s (omega dt from 0.21 to 2.5): the recurrence
    # is exact for piecewise-linear input, so the coarse dt must not matter.
    c, dt, n = 0.3, 0.1, N
    t = np.arange(n) * dt
    u, v, _ = map(np.asarray, sdof_response(c * t, dt, T, zeta))
    w = 2 * np.pi / T
    wd = w * np.sqrt(1 - zeta**2)
    # u = alpha t + beta + e^{-zeta w t} (C1 cos wd t + C2 sin wd t), from rest
    alpha = -c / w**2
    beta = 2 * zeta * c / w**3
    C1 = -beta
    C2 = c * (1 - 2 * zeta**2) / (w**2 * wd)
    e = np.exp(-zeta * w * t)
    cs, sn = np.cos(wd * t), np.sin(wd * t)
    u_ref = alpha * t + beta + e * (C1 * cs + C2 * sn)
    v_ref = alpha + e * (
        (-zeta * w * C1 + wd * C2) * cs - (zeta * w * C2 + wd * C1) * sn
    )
    if zeta == 0.0:  # the textbook undamped form
        np.testing.assert_allclose(
            u_ref, -(c / w**2) * (t - np.sin(w * t) / w), atol=1e-15
        )
    assert np.abs(u - u_ref).max() <= 1e-10 * np.abs(u_ref).max()
    assert np.abs(v - v_ref).max() <= 1e-10 * np.abs(v_ref).max()


@pytest.mark.parametrize(
    "T, f, zeta",
    [(0.5, 1.5, 0.05), (0.5, 1.9, 0.05), (1.0, 2.5, 0.2), (0.2, 1.0, 0.02)],
)
def test_harmonic_steady_state(T, f, zeta):
    dt, n = 0.002, 25_001  # 50 s
    w, W = 2 * np.pi / T, 2 * np.pi * f
    assert zeta * w * 40.0 >= 20.0  # transient down by e^-20 when the fit starts
    t = np.arange(n) * dt
    u = np.asarray(sdof_response(np.sin(W * t), dt, T, zeta)[0])
    # least-squares fit u = p sin(W t) + q cos(W t) over the last 10 forcing cycles
    sel = t >= t[-1] - 10.0 / f
    G = np.stack([np.sin(W * t[sel]), np.cos(W * t[sel])], axis=1)
    (p, q), *_ = np.linalg.lstsq(G, u[sel], rcond=None)
    amp = np.hypot(p, q)
    amp_ref = 1 / np.sqrt((w**2 - W**2) ** 2 + (2 * zeta * w * W) ** 2)
    assert abs(amp / amp_ref - 1) < 1e-3
    # u_ss = -amp sin(W t - phi), tan(phi) = 2 zeta w W / (w^2 - W^2)
    phi = np.arctan2(2 * zeta * w * W, w**2 - W**2)
    np.testing.assert_allclose(
        [p, q], [-amp_ref * np.cos(phi), amp_ref * np.sin(phi)], atol=1e-3 * amp_ref
    )
    # and the fit is a steady state: residual tiny
    assert np.abs(G @ [p, q] - u[sel]).max() < 1e-3 * amp_ref


# --------------------------------------------------------------------------------------
# Against scipy
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("zeta", [0.0, 0.05])
def test_against_solve_ivp_random_record(zeta):
    a, dt = _random_record()
    periods = np.array([0.1, 0.5, 2.0])  # omega dt = 1.26, 0.25, 0.063
    u_ref = _ivp_response(a, dt, periods, zeta)
    sd_ref = np.abs(u_ref).max(axis=1)
    # the sample peaks of both (the continuous peak is tested in
    # test_spectrum_short_periods)
    sp = response_spectrum(a, periods, zeta, dt=dt, points_per_period=None)
    np.testing.assert_allclose(np.asarray(sp.Sd), sd_ref, rtol=1e-6)
    for k, T in enumerate(periods):
        u = np.asarray(sdof_response(a, dt, T, zeta)[0])
        assert np.abs(u - u_ref[k]).max() <= 1e-6 * sd_ref[k]


# --------------------------------------------------------------------------------------
# Spectrum
# --------------------------------------------------------------------------------------


def test_short_period_limit_is_pga():
    dt = 0.01
    t = np.arange(N) * dt
    a = 3.0 * np.sin(2 * np.pi * t) * np.sin(np.pi * t / t[-1]) ** 2  # smooth
    pga = np.abs(a).max()
    sp = response_spectrum(Record(a, dt), [0.01, 0.015, 0.02])
    np.testing.assert_allclose(np.asarray(sp.Sa), pga, rtol=0.02)
    np.testing.assert_allclose(np.asarray(sp.PSa_g), pga / G_RECORD, rtol=0.02)
    # and a stiff oscillator's absolute acceleration follows the ground
    a_abs = np.asarray(sdof_response(a, dt, 0.01, 0.05)[2])
    assert np.abs(a_abs - a).max() < 0.02 * pga


def test_vmap_equals_loop():
    a, dt = _random_record(seed=1)
    periods = np.geomspace(0.02, 10.0, 25)
    sp = response_spectrum(a, periods, 0.05, dt=dt, points_per_period=None)
    loop_hist = np.array(
        [np.abs(np.asarray(sdof_response(a, dt, T, 0.05)[0])).max() for T in periods]
    )
    loop_spec = np.array(
        [
            float(
                response_spectrum(
                    a, np.array([T]), 0.05, dt=dt, points_per_period=None
                ).Sd[0]
            )
            for T in periods
        ]
    )
    np.testing.assert_allclose(np.asarray(sp.Sd), loop_hist, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(sp.Sd), loop_spec, rtol=1e-12)


def test_spectrum_fields_and_inputs():
    a, dt = _random_record(seed=2)
    periods = np.array([0.1, 0.3, 3.0])
    sp = response_spectrum(Record(a, dt, name="rnd"), periods, zeta=0.02)
    assert isinstance(sp, Spectrum)
    w = 2 * np.pi / periods
    Sd = np.asarray(sp.Sd)
    assert Sd.shape == periods.shape and np.all(Sd > 0)
    np.testing.assert_allclose(np.asarray(sp.periods), periods)
    assert float(sp.zeta) == 0.02
    np.testing.assert_allclose(np.asarray(sp.Sv), w * Sd, rtol=1e-15)
    np.testing.assert_allclose(np.asarray(sp.Sa), w**2 * Sd, rtol=1e-15)
    np.testing.assert_allclose(np.asarray(sp.PSa_g), w**2 * Sd / 9.80665, rtol=1e-15)
    # bare samples + dt give the same; a matching dt with a Record is accepted
    bare = response_spectrum(a, periods, zeta=0.02, dt=dt)
    np.testing.assert_array_equal(np.asarray(bare.Sd), Sd)
    same = response_spectrum(Record(a, dt), periods, zeta=0.02, dt=dt)
    np.testing.assert_array_equal(np.asarray(same.Sd), Sd)
    # works under an outer jit (checks are skipped for traced values)
    Sa = jax.jit(lambda x: response_spectrum(x, periods, 0.02, dt=dt).Sa)(a)
    np.testing.assert_allclose(np.asarray(Sa), np.asarray(sp.Sa), rtol=1e-14)


@pytest.mark.parametrize(
    "periods, T, zeta, match",
    [
        ([0.5, 0.0, 1.0], 0.0, 0.05, r"T = 0\.0 s"),
        ([-1.0], -1.0, 0.05, r"T = -1\.0 s"),
        ([0.5, np.nan], np.nan, 0.05, r"T = nan s"),
        ([0.5], 0.5, 1.0, r"zeta = 1\.0 .*\[0, 1\)"),
        ([0.5], 0.5, 1.5, r"zeta = 1\.5"),
        ([0.5], 0.5, -0.1, r"zeta = -0\.1"),
    ],
)
def test_bad_input_raises(periods, T, zeta, match):
    a, dt = _random_record()
    with pytest.raises(ParameterError, match=match):
        response_spectrum(a, periods, zeta, dt=dt)
    with pytest.raises(ParameterError, match=match):
        sdof_response(a, dt, T, zeta)


@pytest.mark.wrong_types
def test_bad_dt_raises():
    a, dt = _random_record()
    with pytest.raises(ParameterError, match="dt .* required"):
        response_spectrum(a, [1.0])
    with pytest.raises(ParameterError, match=r"dt = 0\.0 s must be > 0"):
        response_spectrum(a, [1.0], dt=0.0)
    with pytest.raises(ParameterError, match="disagrees"):
        response_spectrum(Record(a, dt), [1.0], dt=2 * dt)
    with pytest.raises(ParameterError, match="scalar period"):
        sdof_response(a, dt, [1.0, 2.0], 0.05)


# --------------------------------------------------------------------------------------
# A real record
# --------------------------------------------------------------------------------------


def test_kobe_spectrum_against_solve_ivp():
    require_file(KOBE)
    accel = np.loadtxt(KOBE) / 100.0  # cm/s^2 -> m/s^2
    dt = 0.01
    assert accel.shape == (4096,)
    periods = np.array([0.2, 1.0, 3.0])
    sp = response_spectrum(
        Record(accel, dt, name=KOBE.name), periods, zeta=0.05, points_per_period=None
    )
    sd_ref = np.abs(_ivp_response(accel, dt, periods, 0.05, rtol=1e-10)).max(axis=1)
    np.testing.assert_allclose(np.asarray(sp.Sd), sd_ref, rtol=1e-4)
    np.testing.assert_allclose(
        np.asarray(sp.PSa_g), (2 * np.pi / periods) ** 2 * sd_ref / G_RECORD, rtol=1e-4
    )
