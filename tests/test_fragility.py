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


# ---------------------------------------------------------------------------------
# Per-record IDA capacities (the IDA way) and the Dataset wrapper
# ---------------------------------------------------------------------------------

from tunnel_jax.assess import (  # noqa: E402
    bootstrap_capacities,
    fit_capacities,
    fragilities,
    ida_capacities,
)


def _synthetic_ida(theta, beta, r, levels, seed, threshold=0.3):
    """An IDA whose record i crosses `threshold` exactly at a capacity c_i drawn
    from the lognormal (theta, beta): a_c/g = threshold * IM / c_i (linear)."""
    rng = np.random.default_rng(seed)
    cap = np.exp(math.log(theta) + beta * rng.normal(size=r))
    values = threshold * levels[None, :] / cap[:, None]
    return cap, values


def _dataset(values, levels, failed=None):
    import xarray as xr

    failed = np.zeros(values.shape, bool) if failed is None else failed
    return xr.Dataset(
        {
            "a_c_max_g": (("record", "level"), values),
            "failed": (("record", "level"), failed),
        },
        coords={"level": levels, "record": np.arange(values.shape[0])},
        attrs={"system": "hmdi"},
    )


def test_ida_capacities_interpolate_between_levels():
    im = np.array([0.1, 0.2, 0.4])
    v = np.array(
        [
            [0.1, 0.2, 0.5],  # crosses 0.3 between 0.2 and 0.4: 0.2 + 0.1/0.3*0.2
            [0.5, 0.9, 1.2],  # above at the first level: through the origin, 0.06
            [0.1, 0.2, 0.25],  # never: censored at 0.4
            [
                0.1,
                0.35,
                0.2,
            ],  # first exceedance counts (not the last): 0.1+0.2/0.25*0.1
            [0.1, np.nan, 0.1],  # failed at 0.2: that level
        ]
    )
    cap, cen = ida_capacities(im, v, 0.3)
    np.testing.assert_allclose(
        cap,
        [0.2 + 0.1 / 0.3 * 0.2, 0.1 * 0.3 / 0.5, 0.4, 0.1 + 0.2 / 0.25 * 0.1, 0.2],
        rtol=1e-14,
    )
    assert cen.tolist() == [False, False, True, False, False]
    with pytest.raises(ParameterError, match=r"threshold = -1 is out of range"):
        ida_capacities(im, v, -1)


def test_capacity_fit_recovers_a_drawn_lognormal():
    # 400 records, theta = 0.6, beta = 0.4, 10 levels up to 1.0: ~10 % censored.
    # Tolerances: 4 standard errors (beta / sqrt(r) = 0.02 in ln theta, about
    # beta / sqrt(2 r) = 0.014 in beta, a little more with the censoring).
    levels = np.geomspace(0.1, 1.0, 10)
    cap, values = _synthetic_ida(0.6, 0.4, 400, levels, seed=5)
    c, cen = ida_capacities(levels, values, 0.3)
    np.testing.assert_allclose(c[~cen], cap[~cen], rtol=1e-12)  # exact: linear
    assert np.array_equal(cen, cap > 1.0) and 0.05 < cen.mean() < 0.2
    fit = fit_capacities(c, cen)
    assert abs(math.log(fit.theta / 0.6)) < 4 * 0.4 / math.sqrt(400)
    assert abs(fit.beta - 0.4) < 4 * 0.4 / math.sqrt(2 * 400) * 1.2
    # the censoring matters: dropping the censored records biases theta low
    naive = math.exp(np.log(c[~cen]).mean())
    assert naive < 0.6 * 0.95 and abs(fit.theta - 0.6) < abs(naive - 0.6)


def test_capacity_fit_is_the_censored_likelihood_maximum():
    rng = np.random.default_rng(2)
    c = np.exp(math.log(0.5) + 0.3 * rng.normal(size=30))
    cen = c > 0.6
    c = np.where(cen, 0.6, c)
    fit = fit_capacities(c, cen)

    def nll(p):
        z = (np.log(c) - p[0]) / p[1]
        return -np.sum(np.where(cen, norm.logsf(z), norm.logpdf(z) - math.log(p[1])))

    ref = minimize(
        nll,
        [math.log(0.5), 0.3],
        method="Nelder-Mead",
        options=dict(xatol=1e-12, fatol=1e-14, maxiter=20000),
    )
    assert fit.theta == pytest.approx(math.exp(ref.x[0]), rel=1e-7)
    assert fit.beta == pytest.approx(ref.x[1], rel=1e-7)
    # without censoring: the mean and the population standard deviation of ln c
    plain = fit_capacities(c[~cen])
    assert math.log(plain.theta) == pytest.approx(np.log(c[~cen]).mean(), rel=1e-12)
    assert plain.beta == pytest.approx(np.log(c[~cen]).std(), rel=1e-10)


def test_capacity_bootstrap_covers_truth_and_bad_input():
    # 90 % intervals over 30 independent synthetic IDAs of 40 records: at least
    # 23 cover the truth (P(<= 22 | p = 0.9) = 0.8 %)
    levels = np.geomspace(0.1, 1.2, 12)
    hit_theta = hit_beta = 0
    for seed in range(30):
        _, values = _synthetic_ida(0.6, 0.4, 40, levels, seed=100 + seed)
        c, cen = ida_capacities(levels, values, 0.3)
        ci = bootstrap_capacities(c, cen, n_boot=200, seed=seed)
        assert ci.theta_ci[0] < ci.fit.theta < ci.theta_ci[1]
        hit_theta += ci.theta_ci[0] < 0.6 < ci.theta_ci[1]
        hit_beta += ci.beta_ci[0] < 0.4 < ci.beta_ci[1]
    assert hit_theta >= 23 and hit_beta >= 23, (hit_theta, hit_beta)
    with pytest.raises(ParameterError, match=r"capacity\[1\] = -1\.0"):
        fit_capacities([0.5, -1.0])
    with pytest.raises(ParameterError, match="no finite capacity fit"):
        fit_capacities([0.5, 0.6, 0.7], [True, True, False])


def test_fragilities_default_to_capacities_with_stripes_beside():
    levels = np.geomspace(0.1, 1.2, 12)
    cap, values = _synthetic_ida(0.6, 0.4, 80, levels, seed=3)
    (r,) = fragilities(_dataset(values, levels), ["a_c_max_g=0.3"], n_boot=50)
    assert r.method == "capacities" and r.fragility == r.capacities
    assert r.stripes is not None and r.stripes_ci is not None
    d = r.as_dict()
    assert d["median"] == r.capacities.theta and d["stripes"]["median"] > 0
    assert d["n_censored"] == int((cap > 1.2).sum())
    assert not d["warnings"]
    (s,) = fragilities(
        _dataset(values, levels), ["a_c_max_g=0.3"], n_boot=50, method="stripes"
    )
    assert s.fragility == s.stripes


def test_transition_within_one_step_warns():
    # every record crosses between the same two levels: the stripe MLE is
    # (quasi-)separated, the capacity fit resolves the spread inside the step
    levels = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0])
    rng = np.random.default_rng(0)
    cap = rng.uniform(0.42, 0.48, size=20)
    values = 0.3 * levels[None, :] / cap[:, None]
    (r,) = fragilities(_dataset(values, levels), ["a_c_max_g=0.3"], n_boot=20)
    w = " ".join(r.warnings)
    assert "within one level step" in w
    assert "beta" in w and "< 0.05" in w  # beta of ~0.04 from the capacities
    assert r.capacities.theta == pytest.approx(math.exp(np.log(cap).mean()), rel=1e-9)


@pytest.mark.parametrize(
    "thr, what",
    [
        (30.0, "no point of the IDA reaches it"),
        (1e-4, "every point of the IDA exceeds it"),
    ],
)
def test_limit_outside_the_data_is_refused_with_the_range(thr, what):
    levels = np.geomspace(0.1, 1.2, 5)
    _, values = _synthetic_ida(0.6, 0.4, 10, levels, seed=1)
    lo, hi = values.min(), values.max()
    with pytest.raises(ParameterError, match=what) as e:
        fragilities(_dataset(values, levels), [f"a_c_max_g={thr}"], n_boot=20)
    assert f"spans {lo:.4g} g .. {hi:.4g} g" in str(e.value)
    assert "IM 0.1 .. 1.2" in str(e.value)


def test_power_law_hazard_file_and_closed_form_risk(tmp_path):
    # lambda = k0 im^-k with a lognormal fragility: lambda_LS = k0 theta^-k
    # exp(k^2 beta^2 / 2) (Cornell et al. 2002), written out here
    from tunnel_jax.assess import power_law_hazard

    k0, k, theta, beta = 0.3**3 / 475, 3.0, 0.45, 0.35
    curve = power_law_hazard(k0, k)
    assert curve(np.array([0.3]))[0] == pytest.approx(1 / 475, rel=1e-12)
    back = read_hazard_curve(curve.save(tmp_path / "curve.csv"))
    np.testing.assert_allclose(back.rate, curve.rate, rtol=1e-9)
    rate = mean_annual_frequency(Fragility(theta, beta), back)
    assert rate == pytest.approx(
        k0 * theta**-k * math.exp(k * k * beta * beta / 2), rel=1e-4
    )
    with pytest.raises(ParameterError, match=r"k = -1 is out of range"):
        power_law_hazard(k0, -1)
