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
    np.testing.assert_allclose(
        2 * np.asarray(CP.psd(wq)) @ wt + tail, CP.variance(), rtol=1e-6
    )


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
    A, Q = jnp.asarray(A), jnp.asarray(Q)  # the solver's inputs are JAX arrays
    np.testing.assert_allclose(lyapunov(A, Q), ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(lyapunov_kron(A, Q), ref, rtol=1e-9, atol=1e-12)
    # the custom derivative against central differences
    dA = jnp.asarray(rng.normal(size=(9, 9)))
    f = lambda t: lyapunov(A + t * dA, Q)
    _, jvp = jax.jvp(f, (0.0,), (1.0,))
    fd = (f(1e-6) - f(-1e-6)) / 2e-6
    np.testing.assert_allclose(jvp, fd, rtol=1e-6, atol=1e-9)
    g = jax.grad(lambda t: jnp.sum(f(t) ** 2))(0.0)
    np.testing.assert_allclose(
        g, np.sum(np.asarray(jvp) * 2 * np.asarray(f(0.0))), rtol=1e-10
    )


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


HYST = tj.Design()  # c2 maps: hardening beta = -0.5, u_y = 0.2 m, psi = 0


def test_equivalent_linear_fixed_point():
    res = stochastic_response(S, HYST, KT, "hmdi", method="newton")
    assert bool(res.converged) and bool(res.stable)
    assert 2 <= int(res.n_steps) <= 10
    # the coefficients are Wen's closed form of the converged statistics
    from tunnel_jax.stochastic._equivalent import bouc_wen_equivalent
    from tunnel_jax.stochastic._response import _link_statistics

    st = _link_statistics(tj.Model(S, HYST, "hmdi"), KT, (res.c_eq, res.k_eq))
    c, k = bouc_wen_equivalent(*st, HYST.u_y, HYST.A, HYST.beta, HYST.gamma)
    np.testing.assert_allclose([c, k], [res.c_eq, res.k_eq], rtol=1e-9)
    # the plain (relaxed) iteration reaches the same fixed point
    it = stochastic_response(S, HYST, KT, "hmdi", method="iteration")
    for key in ("a_c", "u2", "stroke", "z"):
        np.testing.assert_allclose(it.rms[key], res.rms[key], rtol=1e-8)
    # psi = 0: the link has no elastic stiffness, Delta_h and u_h drift
    assert np.isinf(res.rms["u_h"]) and np.isinf(res.rms["Delta_h"])
    assert all(np.isfinite(res.rms[k]) for k in ("a_c", "u2", "stroke", "z"))
    # expected peaks: Davenport's factor of the output's own crossing rate
    p = res.peak_factor["a_c"]
    assert 2.0 < float(p) < 4.5
    np.testing.assert_allclose(res.peak["a_c"], p * res.rms["a_c"], rtol=1e-14)


def test_equivalent_linear_hysteresis_direction():
    """Equivalent linearisation of Wen's n = 1 law: softening (beta > 0) lowers
    the secant stiffness c_eq (z per Delta_h) below the tangent A / u_y,
    hardening raises it."""
    soft = stochastic_response(S, HYST.replace(beta=0.5), KT, "hmdi")
    hard = stochastic_response(S, HYST.replace(beta=-0.5), KT, "hmdi")
    a = float(HYST.A / HYST.u_y)
    assert float(soft.c_eq) < a < float(hard.c_eq)
    assert float(soft.k_eq) < 0 and float(hard.k_eq) < 0


def _a_c(T_h, eta_I, beta, method="newton"):
    d = HYST.replace(T_h=T_h, eta_I=eta_I, beta=beta)
    return stochastic_response(S, d, KT, "hmdi", method=method).rms["a_c"]


@pytest.mark.parametrize("method", ["newton", "iteration"])
def test_implicit_gradients_against_central_differences(method):
    x = (2.0, 0.2, -0.5)
    g = jax.jit(jax.grad(lambda *a: _a_c(*a, method), argnums=(0, 1, 2)))(*x)
    h = 1e-5
    for i in range(3):
        xp, xm = list(x), list(x)
        xp[i] += h
        xm[i] -= h
        fd = (_a_c(*xp, method) - _a_c(*xm, method)) / (2 * h)
        np.testing.assert_allclose(g[i], fd, rtol=1e-5, err_msg=str(i))
    # and through the spectrum's parameters
    gs = jax.grad(
        lambda S0: stochastic_response(
            S, HYST, KanaiTajimi(S0, 5 * np.pi, 0.6), "hmdi"
        ).rms["u2"]
    )(0.01)
    f = lambda S0: stochastic_response(
        S, HYST, KanaiTajimi(S0, 5 * np.pi, 0.6), "hmdi"
    ).rms["u2"]
    np.testing.assert_allclose(gs, (f(0.01 + 1e-7) - f(0.01 - 1e-7)) / 2e-7, rtol=1e-5)


def test_jit_vmap():
    T = jnp.linspace(1.0, 3.0, 5)
    v = jax.jit(jax.vmap(lambda t: _a_c(t, 0.2, -0.5)))(T)
    for t, vi in zip(T, v, strict=True):
        np.testing.assert_allclose(vi, _a_c(float(t), 0.2, -0.5), rtol=1e-9)


@pytest.mark.wrong_types
def test_bad_inputs():
    with pytest.raises(tj.ParameterError, match="KanaiTajimi.S0 = -1.0"):
        KanaiTajimi(-1.0, 5.0, 0.6)
    with pytest.raises(tj.ParameterError, match="zeta_f"):
        CloughPenzien(0.01, 5.0, 0.6, 1.0, 0.0)
    with pytest.raises(tj.ParameterError, match="psd must be"):
        stochastic_response(S, HYST, "kanai-tajimi", "hmdi")
    with pytest.raises(tj.ParameterError, match="peak_factor"):
        stochastic_response(S, HYST, KT, "hmdi", peak_factor="gumbel")
    with pytest.raises(tj.ParameterError, match="duration = -1.0"):
        stochastic_response(S, HYST, KT, "hmdi", duration=-1.0)
    with pytest.raises(tj.ParameterError, match="Design.n = 2.0"):
        stochastic_response(S, HYST.replace(n=2.0), KT, "hmdi")
    with pytest.raises(tj.ParameterError, match="pga = 0.0"):
        pga_to_S0(0.0, 20.0, KT)
    with pytest.raises(tj.ParameterError, match="system"):
        stochastic_response(S, HYST, KT, "tmd")


def test_monte_carlo_small():
    """A few designs against 256 stationary records each (the full 5 x 5 check
    with 10^4 records is benchmarks/stochastic_monte_carlo.py)."""
    from tunnel_jax.stochastic._montecarlo import monte_carlo

    for d in (HYST.replace(psi=1.0, zeta_h=0.05), HYST, HYST.replace(T_h=1.0)):
        el = stochastic_response(S, d, KT, "hmdi")
        mc = monte_carlo(S, d, KT, "hmdi", n_records=256, duration=25.0, skip=12.0)
        assert mc["failed"] == 0
        for k in ("a_c", "u2", "stroke", "z"):
            m = mc[k]
            assert abs(float(el.rms[k]) / m["rms"] - 1) < 0.1, (k, m)
            assert m["se"] < 0.03 * m["rms"]


def test_stochastic_map_labels_references_minima():
    T_h, eta_I = np.linspace(1.0, 3.0, 4), np.array([0.0, 0.2, 0.4])
    ds = tj.stochastic_map(S, HYST, KT, ("T_h", T_h), ("eta_I", eta_I), progress=False)
    assert ds["a_c_max_g"].dims == ("T_h", "eta_I")
    assert int(ds["failed"].sum()) == 0
    # each point is stochastic_response
    r = stochastic_response(S, HYST.replace(T_h=T_h[2], eta_I=eta_I[1]), KT, "hmdi")
    np.testing.assert_allclose(ds["a_c_rms"].values[2, 1], r.rms["a_c"], rtol=1e-9)
    np.testing.assert_allclose(
        ds["a_c_max_g"].values[2, 1], r.peak["a_c"] / S.g, rtol=1e-9
    )
    np.testing.assert_allclose(
        ds["u2_norm"].values[2, 1], r.peak["u2"] / (2 * S.l_x), rtol=1e-9
    )
    # references: scalars (T_h, eta_I do not enter them)
    ref = stochastic_response(S, HYST, KT, "isolated")
    np.testing.assert_allclose(
        ds["ref_isolated_a_c_rms_g"], ref.rms["a_c"] / S.g, rtol=1e-9
    )
    assert ds["ref_fixed_a_c_max_g"].ndim == 0
    # minima as performance_map's
    v = ds["a_c_max_g"].values
    i, j = np.unravel_index(np.argmin(v), v.shape)
    assert float(ds["min_a_c_max_g"]) == v[i, j]
    assert float(ds["argmin_a_c_max_g_T_h"]) == T_h[i]
    assert ds.attrs["psd"] == "KanaiTajimi" and ds.attrs["system"] == "hmdi"
    with pytest.raises(tj.ParameterError, match="same field"):
        tj.stochastic_map(S, HYST, KT, ("T_h", T_h), ("T_h", T_h))
    with pytest.raises(tj.ParameterError, match="not a field"):
        tj.stochastic_map(S, HYST, KT, ("T_hh", T_h), ("eta_I", eta_I))


def test_stochastic_map_linear_system_axis_in_reference():
    ds = tj.stochastic_map(
        S,
        HYST,
        KT,
        ("T_is", [1.5, 2.5]),
        ("zeta_is", [0.05, 0.1, 0.2]),
        system="isolated",
        progress=False,
    )
    assert ds["ref_isolated_a_c_rms_g"].dims == ("T_is", "zeta_is")
    np.testing.assert_allclose(ds["ref_isolated_a_c_rms_g"], ds["a_c_rms_g"])
    assert np.isnan(ds["z_rms"]).all()


def test_cli_stochastic(capsys, tmp_path):
    import json

    from tunnel_jax.cli import main

    rc = main(
        [
            "stochastic",
            "--psd",
            "kanai-tajimi",
            "--S0",
            "0.01",
            "--omega-g",
            "15.707963267948966",
            "--zeta-g",
            "0.6",
            "--json",
        ]
    )
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    ref = stochastic_response(S, HYST, KT, "hmdi")
    np.testing.assert_allclose(out["rms"]["a_c"], ref.rms["a_c"], rtol=1e-8)
    assert out["rms"]["u_h"] is None  # inf: psi = 0 drifts
    rc = main(
        [
            "stochastic",
            "--pga",
            "0.3",
            "--system",
            "isolated",
            "--x",
            "T_is=1.5:3:3",
            "--y",
            "zeta_is=0.05:0.2:2",
            "--json",
            "--out",
            str(tmp_path / "m.nc"),
        ]
    )
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["points"] == 6 and summary["failed"] == 0
    assert (tmp_path / "m.nc").exists()
    assert main(["stochastic", "--S0", "0.01", "--pga", "0.3"]) == 2
    with pytest.raises(SystemExit):  # argparse: not a positive number
        main(["stochastic", "--S0", "-1"])


def test_stochastic_tune():
    from tunnel_jax.stochastic import stochastic_tune

    r = stochastic_tune(S, HYST, KT, grid_points=5)
    assert r.converged
    # no better point on a fine map around it
    ds = tj.stochastic_map(
        S,
        HYST,
        KT,
        ("T_h", np.linspace(2.3, 2.9, 13)),
        ("eta_I", [0.0, 0.02, 0.05]),
        progress=False,
    )
    assert r.a_c_g <= float(ds["min_a_c_rms_g"]) + 1e-9
    assert 2.4 < r.values["T_h"] < 2.8 and r.values["eta_I"] < 0.02
    # an active u2 limit (expected peak u2 / (2 l_x))
    c = stochastic_tune(S, HYST, KT, limit_u2=0.0355, grid_points=5)
    assert c.feasible and abs(c.u2_norm / 0.0355 - 1) < 2e-3
    assert c.a_c_g > r.a_c_g
    with pytest.raises(tj.ParameterError, match="objective"):
        stochastic_tune(S, HYST, KT, objective="max")
