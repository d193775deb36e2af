"""Tests of tunnel_jax.assess._fragility: MSA fragility MLE, bootstrap, risk."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize
from scipy.stats import norm

import tunnel_jax  # noqa: F401
from tunnel_jax.assess import (
    Fragility,
    HazardCurve,
    bootstrap_fragility,
    fit_fragility,
    mean_annual_frequency,
    probability_of_exceedance,
    read_hazard_curve,
)
from tunnel_jax.model._params import ParameterError


THETA, BETA = 0.6, 0.4
IM = np.geomspace(0.2, 1.5, 10)


def _stripes(seed, n=40):
    rng = np.random.default_rng(seed)
    return rng.binomial(n, Fragility(THETA, BETA)(IM))


def _records(seed, r=30):
    """records x levels booleans from lognormal record capacities (IDA-like)."""
    rng = np.random.default_rng(seed)
    cap = np.exp(math.log(THETA) + BETA * rng.normal(size=r))
    return IM[None, :] >= cap[:, None]


def test_mle_is_the_likelihood_maximum():
    z = _stripes(1)
    fit = fit_fragility(IM, z, 40)

    def nll(p):
        u = (np.log(IM) - p[0]) / p[1]
        return -np.sum(z * norm.logcdf(u) + (40 - z) * norm.logsf(u))

    ref = minimize(
        nll,
        [0.0, 1.0],
        method="Nelder-Mead",
        options=dict(xatol=1e-11, fatol=1e-13, maxiter=10000),
    )
    assert fit.theta == pytest.approx(math.exp(ref.x[0]), rel=1e-6)
    assert fit.beta == pytest.approx(ref.x[1], rel=1e-6)
    assert fit.loglik == pytest.approx(-ref.fun, abs=1e-8)
    assert fit.n_levels == 10 and fit.n_records == 40


def test_mle_recovers_truth_within_sampling_error():
    fits = [fit_fragility(IM, _stripes(s), 40) for s in range(300)]
    lt = np.log([f.theta for f in fits])
    b = np.array([f.beta for f in fits])
    # unbiased median (in logs) within 4 standard errors of the mean
    assert abs(lt.mean() - math.log(THETA)) < 4 * lt.std() / math.sqrt(lt.size)
    # beta: small-sample bias of the MLE is O(1/n); within 2 %
    assert b.mean() == pytest.approx(BETA, rel=0.02)
    # and each fit scatters as expected: ~95 % within 2 sd
    assert np.mean(np.abs(lt - math.log(THETA)) < 2 * lt.std()) > 0.9


def test_counts_and_boolean_input_agree():
    E = _records(5)
    a = fit_fragility(IM, E)
    b = fit_fragility(IM, E.sum(axis=0), E.shape[0])
    assert a == b


def test_bootstrap_ci_covers_truth():
    # one data set (a 90 % event for any seed; data seed 0, the first tried) ...
    ci = bootstrap_fragility(IM, _records(0), n_boot=500, level=0.9, seed=3)
    lo, hi = ci.theta_ci
    assert lo < THETA < hi and lo < ci.fit.theta < hi
    assert ci.beta_ci[0] < BETA < ci.beta_ci[1]
    assert ci.thetas.size + ci.n_failed == 500
    # seeded: the same interval again
    again = bootstrap_fragility(IM, _records(0), n_boot=500, level=0.9, seed=3)
    assert again.theta_ci == ci.theta_ci
    # ... and the statistical check: coverage over independent data sets is near
    # the nominal 90 % (binomial(40, 0.9): P(hits < 30) < 1 %)
    hits = 0
    for s in range(40):
        c = bootstrap_fragility(IM, _records(100 + s), n_boot=200, seed=s)
        hits += c.theta_ci[0] < THETA < c.theta_ci[1]
    assert 30 <= hits <= 40


@pytest.mark.parametrize(
    "k0, k, theta, beta", [(1e-4, 2.5, 0.8, 0.5), (3e-3, 1.8, 0.3, 0.3)]
)
def test_risk_closed_form_power_law(k0, k, theta, beta, tmp_path):
    im = np.geomspace(0.01, 5.0, 40)
    path = tmp_path / "hazard.txt"
    np.savetxt(path, np.stack([im, k0 * im**-k], axis=1), header="im [g]  rate [1/yr]")
    hazard = read_hazard_curve(path)
    frag = Fragility(theta, beta)
    lam = mean_annual_frequency(frag, hazard)
    exact = k0 * theta**-k * math.exp(k**2 * beta**2 / 2)
    assert lam == pytest.approx(exact, rel=1e-8)
    # only the table: a lower bound, and close here (the table spans the fragility)
    inside = mean_annual_frequency(frag, hazard, extrapolate=False)
    assert inside <= lam and inside == pytest.approx(exact, rel=1e-3)
    p50 = probability_of_exceedance(lam, 50)
    assert p50 == pytest.approx(1 - math.exp(-50 * exact), rel=1e-8)
    np.testing.assert_allclose(
        probability_of_exceedance(np.array([0.0, lam]), 50), [0.0, p50]
    )


def test_hazard_interpolation():
    h = HazardCurve([0.1, 1.0], [1e-2, 1e-4])
    assert h(0.316227766016838) == pytest.approx(1e-3, rel=1e-12)
    with pytest.raises(ParameterError, match="outside"):
        h(2.0)
    assert h(10.0, extrapolate=True) == pytest.approx(1e-6, rel=1e-12)


@pytest.mark.parametrize(
    "text, match",
    [
        (
            "0.1 1e-2\n0.2 2e-2\n",
            r"hazard\.txt:2: rate = 0\.02 is not below .*line 1.*non-monotone",
        ),
        (
            "# c\n0.1 1e-2\n\n0.2 1e-3\n0.3 1e-3\n",
            r"hazard\.txt:5: rate = 0\.001 is not below .*line 4",
        ),
        ("0.2 1e-2\n0.1 1e-3\n", r"hazard\.txt:2: im = 0\.1 does not exceed"),
        ("0.1 1e-2\n0.2 x\n", r"hazard\.txt:2: expected two numbers"),
        ("0.1 1e-2\n0.2 -1\n", r"hazard\.txt:2: .*rate = -1\.0"),
        ("0.1 1e-2\n", r"hazard\.txt: at least two rows"),
    ],
)
def test_bad_hazard_file(tmp_path, text, match):
    path = tmp_path / "hazard.txt"
    path.write_text(text)
    with pytest.raises(ParameterError, match=match):
        read_hazard_curve(path)


def test_bad_fragility_input():
    with pytest.raises(ParameterError, match="no finite maximum-likelihood"):
        fit_fragility(IM, np.zeros(10), 20)
    with pytest.raises(ParameterError, match="no finite maximum-likelihood"):
        fit_fragility(IM, np.full(10, 20), 20)
    with pytest.raises(ParameterError, match="perfectly separated"):
        fit_fragility(IM, np.r_[np.zeros(5), np.full(5, 20)], 20)
    with pytest.raises(ParameterError, match=r"im\[1\] = -0\.5"):
        fit_fragility([0.1, -0.5], [1, 2], 5)
    with pytest.raises(ParameterError, match=r"exceed\[1\] = 7\.0 .*\[0, 5\]"):
        fit_fragility([0.1, 0.5], [1, 7], 5)
    with pytest.raises(ParameterError, match="n .* required"):
        fit_fragility([0.1, 0.5], [1, 2])
    with pytest.raises(ParameterError, match="boolean"):
        fit_fragility(IM, np.ones((3, 10)))
    with pytest.raises(ParameterError, match="4 levels"):
        fit_fragility(IM, np.ones((3, 4), bool))
    with pytest.raises(ParameterError, match=r"Fragility\.beta = 0\.0"):
        Fragility(0.5, 0.0)
    with pytest.raises(ParameterError, match=r"n_boot = 5"):
        bootstrap_fragility(IM, _records(1), n_boot=5)
    with pytest.raises(ParameterError, match=r"years = 0"):
        probability_of_exceedance(1e-3, 0)
    with pytest.raises(ParameterError, match=r"rate\[1\] .*decrease"):
        HazardCurve([0.1, 0.2], [1e-3, 1e-3])
