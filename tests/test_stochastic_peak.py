"""Peak factors of the stationary response: the first spectral moment lambda_1
(closed form from the eigen-decomposition) against the SDOF formula and against a
numerical frequency integral; Vanmarcke's factor against an independent fine
quadrature, its limits, and against the Monte Carlo mean peak of the linear
isolated system on stationary records."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate

import tunnel_jax as tj
from tunnel_jax.solve._accumulators import RunningMax, Windowed
from tunnel_jax.solve._forcing import SampledForcing
from tunnel_jax.solve._kernel import integrate
from tunnel_jax.stochastic import (
    Davenport,
    KanaiTajimi,
    Vanmarcke,
    spectral_lambda1,
    stationary_record,
    stochastic_response,
)
from tunnel_jax.stochastic._response import _blocks, _fixed_point
from tunnel_jax.systems._model import Model


KT = KanaiTajimi(0.01, 5 * np.pi, 0.6)
S = tj.Structure.content("c2")


def _moments(d, N, T=10.0):
    """(lambda_0, lambda_1, lambda_2) with bandwidth d and 2 nu0 T = N."""
    lam2 = (2 * np.pi * N / (2 * T)) ** 2
    return 1.0, np.sqrt((1 - d**2) * lam2), lam2


def _simpson_peak(d, N, exponent=1.2):
    """E[max |x|] / sigma of Vanmarcke's distribution by a fine Simpson rule."""
    r = np.linspace(0, 30, 3_000_001)[1:]
    rate = -np.expm1(-np.sqrt(np.pi / 2) * d**exponent * r) / np.expm1(r**2 / 2)
    F = -np.expm1(-(r**2) / 2) * np.exp(-N * rate)
    return scipy.integrate.simpson(np.r_[1.0, 1 - F], x=np.r_[0.0, r])


def test_lambda1_sdof_closed_form():
    """Displacement of an SDOF oscillator under white noise (Vanmarcke 1972):
    lambda_1 = lambda_0 omega_n / sqrt(1 - zeta^2) (1 - (2/pi) atan(zeta /
    sqrt(1 - zeta^2))), lambda_0 = pi S0 / (2 zeta omega_n^3)."""
    for w, z in ((3.0, 0.05), (12.0, 0.3), (1.0, 0.7)):
        A = jnp.array([[0.0, 1.0], [-(w**2), -2 * z * w]])
        B, row = jnp.array([0.0, -1.0]), jnp.array([1.0, 0.0])
        lam0 = np.pi * 0.7 / (2 * z * w**3)
        q = np.sqrt(1 - z**2)
        ref = lam0 * w / q * (1 - 2 / np.pi * np.arctan(z / q))
        np.testing.assert_allclose(spectral_lambda1(A, B, row, 0.7), ref, rtol=1e-10)
        # the velocity (row . B != 0) decays as 1/omega: lambda_1 diverges
        assert np.isinf(spectral_lambda1(A, B, jnp.array([0.0, 1.0]), 0.7))


def _lambda1_quadrature(A, B, row, psd_S0):
    """2 int_0^inf omega S0 |row (i omega - A)^-1 B|^2 d omega by Gauss-Legendre
    on geometric panels (linear solves, no eigenvectors), tail by its power law."""
    x, wq = np.polynomial.legendre.leggauss(10)
    edges = np.geomspace(1e-5, 1e5, 4001)
    a, b = edges[:-1, None], edges[1:, None]
    w = (0.5 * (b - a) * x + 0.5 * (a + b)).ravel()
    wt = (0.5 * (b - a) * wq).ravel()
    A, B, row = np.asarray(A), np.asarray(B), np.asarray(row)
    n = A.shape[0]
    H = np.array([row @ np.linalg.solve(1j * wi * np.eye(n) - A, B) for wi in w])
    f = w * psd_S0 * np.abs(H) ** 2
    p = -np.log(f[-1] / f[-2]) / np.log(w[-1] / w[-2])
    return 2 * (f @ wt + f[-1] * w[-1] / (p - 1))


@pytest.mark.parametrize(
    "system, design",
    [
        ("isolated", tj.Design()),
        ("hmdi", tj.Design()),  # the equivalent-linear system (psi = 0, drift mode)
        ("hmdi", tj.Design(psi=0.5, T_h=1.5, eta_I=0.3)),
    ],
)
def test_lambda1_against_frequency_integral(system, design):
    model = Model(S, design, system)
    lin = None
    if model.system.n_hysteretic:
        lin, ok, _ = _fixed_point(model, KT, 256, 1e-10, 1e-12, 0.7, "iteration")
        assert bool(ok)
    A, B, rows, _, _ = _blocks(model, KT, lin)
    for k in ("a_c", "u2", "stroke") + (("z",) if lin is not None else ()):
        got = spectral_lambda1(A, B, rows[k], KT.S0)
        ref = _lambda1_quadrature(A, B, rows[k], float(KT.S0))
        np.testing.assert_allclose(got, ref, rtol=1e-6, err_msg=k)


def test_vanmarcke_quadrature_and_limits():
    V, Dv = Vanmarcke(), Davenport()
    for d in (1e-3, 0.05, 0.3, 0.7, 1.0):
        for N in (2.0, 30.0, 1e3, 1e6):
            np.testing.assert_allclose(
                V(*_moments(d, N), 10.0),
                _simpson_peak(d, N),
                rtol=1e-8,
                err_msg=f"{d}, {N}",
            )
    # delta -> 0: the envelope does not change over T: the Rayleigh mean
    for N in (2.0, 1e3, 1e6):
        np.testing.assert_allclose(
            V(*_moments(1e-9, N), 10.0), np.sqrt(np.pi / 2), rtol=1e-6
        )
    # narrow band: below Davenport (which ignores the clumping of crossings)
    for d in (0.05, 0.2, 0.5):
        for N in (10.0, 100.0, 1e4):
            assert float(V(*_moments(d, N), 10.0)) < float(Dv(*_moments(d, N), 10.0))
    # broad band, many crossings: Davenport's asymptote
    np.testing.assert_allclose(
        V(*_moments(1.0, 1e6), 10.0), Dv(*_moments(1.0, 1e6), 10.0), rtol=2e-3
    )
    # the original form (exponent 1) clumps less than delta^1.2 for delta < 1
    assert float(Vanmarcke(exponent=1.0)(*_moments(0.3, 100.0), 10.0)) > float(
        V(*_moments(0.3, 100.0), 10.0)
    )
    # white (lambda_2 = inf): no finite peak
    assert np.isinf(V(1.0, np.inf, np.inf, 10.0))
    with pytest.raises(tj.ParameterError, match="Vanmarcke.exponent = 0"):
        Vanmarcke(exponent=0)


@pytest.mark.wrong_types
def test_a_peak_factor_by_name_is_refused():
    with pytest.raises(tj.ParameterError, match="peak_factor = 'vanmarcke'"):
        stochastic_response(S, tj.Design(), KT, "hmdi", peak_factor="vanmarcke")


def test_response_with_vanmarcke():
    r = stochastic_response(S, tj.Design(), KT, "hmdi", peak_factor=Vanmarcke())
    d = stochastic_response(S, tj.Design(), KT, "hmdi")
    assert d.bandwidth == {}
    for k in ("a_c", "u2", "stroke", "z"):
        np.testing.assert_allclose(r.rms[k], d.rms[k], rtol=1e-12)
        assert 0 < float(r.bandwidth[k]) <= 1
        assert 1.0 < float(r.peak_factor[k]) <= float(d.peak_factor[k]) + 1e-3
        np.testing.assert_allclose(r.peak[k], r.peak_factor[k] * r.rms[k], rtol=1e-14)
    # jit and grad through it
    f = lambda T_h: stochastic_response(
        S, tj.Design(T_h=T_h), KT, "hmdi", peak_factor=Vanmarcke()
    ).peak["a_c"]
    g = jax.jit(jax.grad(f))(2.0)
    np.testing.assert_allclose(g, (f(2.0 + 1e-5) - f(2.0 - 1e-5)) / 2e-5, rtol=1e-5)


def test_expected_peaks_against_monte_carlo():
    """The mean over 1024 stationary records of max |x| over a 10 s window (after a
    15 s transient) of the linear isolated system (narrow band, delta ~ 0.25),
    against both peak factors. Measured: a_c 1.810 +- 0.015 m/s^2 (Vanmarcke
    +2.1 %, Davenport +18 %), u2 0.2846 +- 0.0023 m (+0.7 %, +18 %)."""
    design = tj.Design(T_is=2.5, zeta_is=0.05)
    keys = ("a_c", "u2")
    dt, n, start = 0.01, 2501, 1500
    el = {
        pf.name: stochastic_response(
            S, design, KT, "isolated", duration=10.0, peak_factor=pf
        )
        for pf in (Davenport(), Vanmarcke())
    }

    def one(i):
        rec = stationary_record(
            jax.random.fold_in(jax.random.key(3), i), KT, n, dt, np.pi / dt
        )
        model = Model(S, design, "isolated")
        acc = Windowed(RunningMax(keys), start, n)
        return integrate(model, SampledForcing(rec, dt), acc, substeps=2).result

    out = jax.jit(jax.vmap(one))(jnp.arange(1024))
    for k in keys:
        pk = np.asarray(out[k])
        mean, se = pk.mean(), pk.std(ddof=1) / np.sqrt(pk.size)
        v, dv = float(el["vanmarcke"].peak[k]), float(el["davenport"].peak[k])
        assert se < 0.01 * mean
        assert abs(v / mean - 1) < 0.04, (k, v, mean, se)
        assert abs(v - mean) < 0.5 * abs(dv - mean), (k, v, dv, mean)


def test_map_and_cli_with_vanmarcke(capsys):
    import json

    from tunnel_jax.cli import main

    T_h = np.array([1.5, 2.5])
    ds = tj.stochastic_map(
        S,
        tj.Design(),
        KT,
        ("T_h", T_h),
        ("eta_I", [0.0, 0.2]),
        peak_factor=Vanmarcke(),
        progress=False,
    )
    assert ds.attrs["peak_factor"] == "vanmarcke"
    r = stochastic_response(
        S, tj.Design(T_h=2.5, eta_I=0.2), KT, "hmdi", peak_factor=Vanmarcke()
    )
    np.testing.assert_allclose(
        ds["a_c_max_g"].values[1, 1], r.peak["a_c"] / S.g, rtol=1e-9
    )
    iso = stochastic_response(S, tj.Design(), KT, "isolated", peak_factor=Vanmarcke())
    np.testing.assert_allclose(
        ds["ref_isolated_a_c_max_g"], iso.peak["a_c"] / S.g, rtol=1e-9
    )
    rc = main(
        [
            "stochastic",
            "--S0",
            "0.01",
            "--omega-g",
            "15.707963267948966",
            "--peak-factor",
            "vanmarcke",
            "--json",
        ]
    )
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["peak_factor"] == "vanmarcke"
    ref = stochastic_response(S, tj.Design(), KT, "hmdi", peak_factor=Vanmarcke())
    np.testing.assert_allclose(out["expected_peak"]["a_c"], ref.peak["a_c"], rtol=1e-8)
