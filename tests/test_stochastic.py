"""Random vibration: spectra, the Lyapunov response of the linear systems against
the frequency-domain integral of the exact transfer functions, the equivalent-
linear HMDI (fixed point, implicit gradients) against central differences and a
small Monte Carlo, stochastic maps and the CLI."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg

import tunnel_jax as tj
from tunnel_jax.stochastic import (
    CloughPenzien,
    KanaiTajimi,
    WhiteNoise,
    lyapunov,
    lyapunov_kron,
    pga_to_S0,
    stochastic_response,
)
from tunnel_jax.studies._linear import transfer


KT = KanaiTajimi(0.01, 5 * np.pi, 0.6)
CP = CloughPenzien(0.01, 5 * np.pi, 0.6, 0.5 * np.pi, 0.6)
WN = WhiteNoise(0.01)
S = tj.Structure.content("c2")


def _gauss_panels(lo=1e-4, hi=1e5, panels=6000, order=10):
    """Nodes and weights of composite Gauss-Legendre on geometric panels."""
    x, w = np.polynomial.legendre.leggauss(order)
    edges = np.geomspace(lo, hi, panels + 1)
    a, b = edges[:-1, None], edges[1:, None]
    nodes = 0.5 * (b - a) * x + 0.5 * (a + b)
    weights = 0.5 * (b - a) * w
    return nodes.ravel(), weights.ravel()


def _frequency_rms(model, psd):
    """sqrt(int_-inf^inf |H(omega)|^2 S(omega) d omega) of every output of
    `transfer`, independent of the Lyapunov code: Gauss-Legendre over
    [1e-4, 1e5] rad/s plus the two ends (the tail by its local power law)."""
    w, wt = _gauss_panels()
    H = transfer(model, w)
    s = np.asarray(psd.psd(w))
    out = {}
    for k, h in H.items():
        f = np.abs(np.asarray(h)) ** 2 * s
        p = -np.log(f[-1] / f[-2]) / np.log(w[-1] / w[-2])
        tail = f[-1] * w[-1] / (p - 1)
        out[k] = float(np.sqrt(2 * (f @ wt + f[0] * w[0] + tail)))
    return out


def test_kanai_tajimi_spectrum_and_variance():
    w = np.linspace(0, 80, 9)
    wg, zg = 5 * np.pi, 0.6
    ref = (
        0.01
        * (wg**4 + 4 * zg**2 * wg**2 * w**2)
        / ((wg**2 - w**2) ** 2 + 4 * zg**2 * wg**2 * w**2)
    )
    np.testing.assert_allclose(KT.psd(w), ref, rtol=1e-12)
    var = np.pi * 0.01 * wg * (1 + 4 * zg**2) / (2 * zg)
    np.testing.assert_allclose(KT.variance(), var, rtol=1e-12)
    # the filter's Lyapunov variance (the generic method) agrees
    np.testing.assert_allclose(
        tj.stochastic.AbstractGroundSpectrum.variance(KT), var, rtol=1e-10
    )
    wq, wt = _gauss_panels(1e-4, 1e6)
    num = 2 * np.asarray(KT.psd(wq)) @ wt + 2 * 0.01 * 4 * zg**2 * wg**2 / 1e6
    num += 2 * 0.01 * 1e-4  # [0, 1e-4], S = S0 there
    np.testing.assert_allclose(num, var, rtol=1e-6)


def test_clough_penzien_and_white_noise():
    w = np.array([0.3, 2.0, 15.0, 60.0])
    wf, zf = 0.5 * np.pi, 0.6
    hp = w**4 / ((wf**2 - w**2) ** 2 + 4 * zf**2 * wf**2 * w**2)
    np.testing.assert_allclose(CP.psd(w), KT.psd(w) * hp, rtol=1e-12)
    np.testing.assert_allclose(WN.psd(w), 0.01, rtol=1e-14)
    assert np.isinf(WN.variance())
    wq, wt = _gauss_panels(1e-4, 1e6)
    tail = 2 * 0.01 * 4 * 0.6**2 * (5 * np.pi) ** 2 / 1e6
    np.testing.assert_allclose(2 * np.asarray(CP.psd(wq)) @ wt + tail, CP.variance(),
                               rtol=1e-6)  # fmt: skip


def test_pga_relation():
    S0 = pga_to_S0(0.3 * 9.81, 20.0, KT)
    kt = KanaiTajimi(S0, KT.omega_g, KT.zeta_g)
    # E[PGA] = p sigma, sigma^2 over |omega| <= 25 Hz
    w = np.linspace(0, 2 * np.pi * 25, 200001)
    lam0 = 2 * np.trapezoid(np.asarray(kt.psd(w)), w)
    lam2 = 2 * np.trapezoid(w**2 * np.asarray(kt.psd(w)), w)
    N = 2 * np.sqrt(lam2 / lam0) / (2 * np.pi) * 20.0
    p = np.sqrt(2 * np.log(N)) + 0.5772156649 / np.sqrt(2 * np.log(N))
    np.testing.assert_allclose(p * np.sqrt(lam0), 0.3 * 9.81, rtol=1e-4)
    assert 2.5 < p < 4.5


def test_lyapunov_against_scipy():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(9, 9)) - 6 * np.eye(9)
    Bm = rng.normal(size=(9, 2))
    Q = Bm @ Bm.T
    ref = scipy.linalg.solve_continuous_lyapunov(A, -Q)
    np.testing.assert_allclose(lyapunov(A, Q), ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(lyapunov_kron(A, Q), ref, rtol=1e-9, atol=1e-12)
    # the custom derivative against central differences
    dA = rng.normal(size=(9, 9))
    f = lambda t: lyapunov(A + t * dA, Q)
    _, jvp = jax.jvp(f, (0.0,), (1.0,))
    fd = (f(1e-6) - f(-1e-6)) / 2e-6
    np.testing.assert_allclose(jvp, fd, rtol=1e-6, atol=1e-9)
    g = jax.grad(lambda t: jnp.sum(f(t) ** 2))(0.0)
    np.testing.assert_allclose(g, np.sum(np.asarray(jvp) * 2 * np.asarray(f(0.0))),
                               rtol=1e-10)  # fmt: skip


LINEAR = [
    ("fixed", tj.Design()),
    ("isolated", tj.Design()),
    ("isolated", tj.Design(T_is=3.0, zeta_is=0.05)),
    ("hmdi", tj.Design(psi=1.0, zeta_h=0.05, T_h=1.5, eta_I=0.3)),
    ("hmdi", tj.Design.tmd_benchmark()),
]


@pytest.mark.parametrize("psd", [KT, CP, WN], ids=["KT", "CP", "WN"])
@pytest.mark.parametrize("system, design", LINEAR)
def test_linear_rms_equals_frequency_integral(system, design, psd):
    res = stochastic_response(S, design, psd, system)
    ref = _frequency_rms(tj.Model(S, design, system), psd)
    assert bool(res.converged) and bool(res.stable)
    for k, v in ref.items():
        np.testing.assert_allclose(res.rms[k], v, rtol=1e-6, err_msg=k)
    assert set(ref) <= set(res.rms)
