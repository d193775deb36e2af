"""Tests of tunnel_jax.ground._scaling: record selection and amplitude scaling."""

from __future__ import annotations

import numpy as np
import pytest

import tunnel_jax as tj
from tunnel_jax.ground import ASCE7Spectrum, EC8Spectrum, load_suite, response_spectrum
from tunnel_jax.ground._scaling import (
    ScaledSuite,
    code_period_range,
    load_scaled_suite,
    scale_records,
)
from tunnel_jax.model._params import ParameterError


EC8_C = EC8Spectrum(a_gR=0.30, ground="C", spectrum_type=1)


@pytest.fixture(scope="module")
def fema():
    return load_suite("fema-p695-far-field")


@pytest.fixture(scope="module")
def ec8_suite(fema):
    return scale_records(fema, EC8_C, 7, period_range=(0.4, 4.0))


def _independent_mean(suite, records, periods):
    """Scaled mean Sa (g) recomputed record by record with response_spectrum."""
    by_name = {r.name: r for r in records}
    rows = [
        s.factor
        * np.asarray(
            response_spectrum(
                by_name[s.name], periods, 0.05, points_per_period=100
            ).PSa_g
        )
        for s in suite.records
    ]
    return np.mean(rows, axis=0)


def test_ec8_fema_meets_90_percent_rule(ec8_suite, fema):
    s = ec8_suite
    assert len(s.records) == 7
    assert s.period_range == (0.4, 4.0)
    assert s.periods.size >= 100
    np.testing.assert_allclose(s.periods[[0, -1]], [0.4, 4.0])
    assert np.all(np.diff(np.log(s.periods)) > 0)
    np.testing.assert_allclose(s.target, np.asarray(EC8_C(s.periods)), rtol=1e-14)
    # the rule on the result's grid, spectra recomputed independently
    mean = _independent_mean(s, fema, s.periods)
    np.testing.assert_allclose(mean, s.mean, rtol=2e-3)
    ratio = mean / s.target
    assert ratio.min() >= 0.9 * (1 - 2e-3)
    # no more overshoot than needed: the minimum sits on the bound
    assert s.mean_to_target_min == pytest.approx(0.9, abs=1e-9)
    assert (s.mean / s.target).min() == pytest.approx(0.9, abs=1e-9)
    # and between the grid points (a 4x denser grid) it stays within 1 %
    dense = np.geomspace(0.4, 4.0, 4 * s.periods.size)
    assert (_independent_mean(s, fema, dense) / np.asarray(EC8_C(dense))).min() > 0.89
    # factor limits and one record per station (FEMA: one component per RSN)
    f = s.factors
    assert np.all((f >= 0.25) & (f <= 4.0))
    rsns = [r.rsn for r in s.records]
    assert None not in rsns and len(set(rsns)) == 7
    assert all(r.component and r.component in r.name for r in s.records)
    # shape misfit: the mean spectrum follows the target closely
    assert s.misfit < 0.05


def test_scaled_records_and_round_trip(ec8_suite, fema, tmp_path):
    s = ec8_suite
    scaled = s.scaled_records(fema)
    by_name = {r.name: r for r in fema}
    for rec, sr in zip(scaled, s.records, strict=True):
        np.testing.assert_allclose(
            np.asarray(rec.accel), sr.factor * np.asarray(by_name[sr.name].accel)
        )
    path = s.save(tmp_path / "ec8.nc")
    back = load_scaled_suite(path)
    assert isinstance(back, ScaledSuite)
    assert back.records == s.records
    assert back.period_range == s.period_range
    assert back.mean_to_target_min == s.mean_to_target_min
    np.testing.assert_array_equal(back.mean, s.mean)
    np.testing.assert_array_equal(back.spectra, s.spectra)
    ds = s.to_dataset()
    assert ds.sizes == {"record": 7, "period": s.periods.size}
    assert list(ds["rsn"].values) == [r.rsn for r in s.records]
    with pytest.raises(ParameterError, match="not found"):
        ScaledSuite.load(tmp_path / "nope.nc")


def test_factor_limits_hold_and_bind(fema):
    subset = fema[:16]  # 8 stations
    s = scale_records(
        subset, EC8_C, 4, period_range=(0.4, 4.0), factor_limits=(0.8, 1.25)
    )
    f = s.factors
    assert np.all((f >= 0.8 - 1e-12) & (f <= 1.25 + 1e-12))
    assert s.mean_to_target_min >= 0.9 - 1e-9
    assert len({r.rsn for r in s.records}) == 4


def test_asce7_default_range_from_T1(fema):
    target = ASCE7Spectrum(S_DS=1.0, S_D1=0.6, T_L=8.0)
    s = scale_records(fema[:20], target, 5, T1=2.5)
    assert s.period_range == pytest.approx((0.75 * 2.5, 1.25 * 2.5))
    assert s.mean_to_target_min == pytest.approx(0.9, abs=1e-9)
    assert np.all((s.factors >= 0.25) & (s.factors <= 4.0))


def test_code_period_range():
    assert code_period_range("EC8", 2.0) == pytest.approx((0.4, 4.0))
    assert code_period_range("ASCE7", 2.0) == pytest.approx((1.5, 2.5))
    assert code_period_range("ASCE 7-22", 2.0, isolated=False) == pytest.approx(
        (0.4, 4.0)
    )
    with pytest.raises(ParameterError, match=r"code = 'NZS'"):
        code_period_range("NZS", 2.0)
    with pytest.raises(ParameterError, match=r"T1 = -1\.0 s"):
        code_period_range("EC8", -1.0)


def test_impossible_target_refused(fema):
    huge = EC8Spectrum(a_gR=10.0, ground="D")  # plateau 34 g
    with pytest.raises(ParameterError, match=r"no 4 records .*f_max = 4 reach only"):
        scale_records(fema[:10], huge, 4, period_range=(0.4, 4.0))


def test_one_per_station_with_shared_records(kobe):
    # Kobe 000 and a rescaled copy as a second "component" of the same station,
    # and a third station: with n = 2 the two stations must both appear.
    rng = np.random.default_rng(0)
    other = tj.Record(rng.normal(scale=2.0, size=2000), 0.01, name="noise")
    twin = tj.Record(np.asarray(kobe.accel) * 0.9, kobe.dt, name="kobe-twin")
    s = scale_records(
        [kobe, twin, other],
        EC8_C,
        2,
        period_range=(0.4, 4.0),
        stations=["TAZ", "TAZ", "X"],
        factor_limits=(0.1, 10.0),
    )
    assert sorted(r.station for r in s.records) == ["TAZ", "X"]
    assert s.mean_to_target_min == pytest.approx(0.9, abs=1e-9)
    with pytest.raises(ParameterError, match="only 2 stations"):
        scale_records(
            [kobe, twin, other],
            EC8_C,
            3,
            period_range=(0.4, 4.0),
            stations=["TAZ", "TAZ", "X"],
        )


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(n=0), r"n = 0"),
        (dict(n_periods=50), r"n_periods = 50 .*>= 100"),
        (dict(factor_limits=(2.0, 1.0)), r"factor_limits = \(2\.0, 1\.0\)"),
        (dict(factor_limits=(0.0, 1.0)), r"factor_limits"),
        (dict(fraction=1.5), r"fraction = 1\.5"),
        (dict(period_range=(2.0, 1.0)), r"period_range = \(2\.0, 1\.0\)"),
        (dict(period_range=None), r"period_range=.*or T1"),
    ],
)
def test_bad_input(kobe, kwargs, match):
    args = dict(n=1, period_range=(0.4, 4.0))
    args.update(kwargs)
    with pytest.raises(ParameterError, match=match):
        scale_records([kobe], EC8_C, **args)


@pytest.mark.wrong_types
def test_bad_records_and_target(kobe):
    with pytest.raises(ParameterError, match="non-empty list"):
        scale_records([], EC8_C, 1, period_range=(0.4, 4.0))
    with pytest.raises(ParameterError, match="AbstractTargetSpectrum"):
        scale_records([kobe], lambda T: T, 1, period_range=(0.4, 4.0))
    with pytest.raises(ParameterError, match="unique"):
        scale_records([kobe, kobe], EC8_C, 1, period_range=(0.4, 4.0))


def test_greedy_fallback_when_best_shape_is_too_weak(kobe, parkfield):
    # G: the record of better spectral shape, scaled down so that even at the
    # factor limit 1.0 it reaches only 0.85 of the target somewhere; O: the other,
    # scaled up to 1.5 x. With n = 1 the shape-best choice cannot meet the rule,
    # and the selection must fall back to O.
    from tunnel_jax.ground import response_spectra

    periods = np.geomspace(0.4, 4.0, 200)  # the grid scale_records uses
    tgt = np.asarray(EC8_C(periods))
    L = np.log(np.asarray(response_spectra([kobe, parkfield], periods).PSa_g) / tgt)
    var = L.var(axis=1)
    g, o = (0, 1) if var[0] < var[1] else (1, 0)
    recs = [kobe, parkfield]
    G = tj.Record(recs[g].accel * 0.85 / np.exp(L[g].min()), recs[g].dt, name="G")
    O = tj.Record(recs[o].accel * 1.5 / np.exp(L[o].min()), recs[o].dt, name="O")
    s = scale_records(
        [G, O], EC8_C, 1, period_range=(0.4, 4.0), factor_limits=(0.25, 1.0)
    )
    assert [r.name for r in s.records] == ["O"]
    assert s.mean_to_target_min == pytest.approx(0.9, abs=1e-9)
    assert s.factors[0] == pytest.approx(0.9 / 1.5, rel=1e-3)
    # with a looser limit the shape-best record is taken again
    s2 = scale_records(
        [G, O], EC8_C, 1, period_range=(0.4, 4.0), factor_limits=(0.25, 2.0)
    )
    assert [r.name for r in s2.records] == ["G"]


# ---------------------------------------------------------------------------------
# The clauses: EN 1998-1 3.2.3.1.2(4) (a), (b), (c); ASCE 7-22 16.2.3
# ---------------------------------------------------------------------------------


def _by_clause(suite):
    return {c["clause"]: c for c in suite.clauses}


def _hand_mean_pga(suite, records):
    """Mean PGA (g) of the scaled records, from the samples (not the code's)."""
    by_name = {r.name: r for r in records}
    return np.mean(
        [
            s.factor * np.abs(np.asarray(by_name[s.name].accel)).max() / 9.80665
            for s in suite.records
        ]
    )


def test_ec8_every_clause_checked_against_hand_values(fema, tmp_path):
    # EC8 Type 2, ground B (Table 3.3: S = 1.35), a_gR = 0.20 g, gamma_I = 1:
    # (b) asks for a mean PGA >= a_g S = 0.27 g; (c) 90 % over 0.2 T1 - 2 T1.
    target = EC8Spectrum(a_gR=0.20, ground="B", spectrum_type=2)
    s = scale_records(fema, target, 7, T1=2.0)
    c = _by_clause(s)
    assert list(c) == [
        "EN 1998-1 3.2.3.1.2(4)(a)",
        "EN 1998-1 3.2.3.1.2(4)(b)",
        "EN 1998-1 3.2.3.1.2(4)(c)",
    ]
    assert c["EN 1998-1 3.2.3.1.2(4)(a)"]["achieved"] == 7
    assert all(x["ok"] for x in s.clauses) and s.clauses_ok
    b = c["EN 1998-1 3.2.3.1.2(4)(b)"]
    assert b["required"] == pytest.approx(0.20 * 1.35, rel=1e-15)
    assert s.required_mean_pga_g == pytest.approx(0.27, rel=1e-15)
    hand = _hand_mean_pga(s, fema)
    assert s.mean_pga_g == pytest.approx(hand, rel=1e-12) == b["achieved"]
    assert hand >= 0.27 * (1 - 1e-9)
    # (c): the range and the rule, spectra recomputed record by record
    assert s.period_range == pytest.approx((0.4, 4.0))
    mean = _independent_mean(s, fema, s.periods)
    ratio_hand = (mean / _ec8_by_hand(s.periods, 0.20, 1.35, 0.05, 0.25, 1.2)).min()
    assert ratio_hand >= 0.9 * (1 - 2e-3)
    cc = c["EN 1998-1 3.2.3.1.2(4)(c)"]
    assert cc["required"] == 0.9
    assert cc["achieved"] == pytest.approx(ratio_hand, rel=2e-3)
    # the clauses survive the file
    back = ScaledSuite.load(s.save(tmp_path / "s.nc"))
    assert back.clauses == s.clauses and back.mean_pga_g == s.mean_pga_g
    assert back.required_mean_pga_g == s.required_mean_pga_g
    assert back.target_parameters["S"] == 1.35


def _ec8_by_hand(T, ag, S, TB, TC, TD):
    """EN 1998-1 Eqs. (3.2)-(3.5), eta = 1, written out."""
    out = []
    for t in T:
        if t <= TB:
            out.append(ag * S * (1 + t / TB * 1.5))
        elif t <= TC:
            out.append(2.5 * ag * S)
        elif t <= TD:
            out.append(2.5 * ag * S * TC / t)
        else:
            out.append(2.5 * ag * S * TC * TD / t**2)
    return np.array(out)


def test_ec8_pga_clause_that_cannot_be_met_says_why(fema):
    # a_g S = 0.5 * 1.35 = 0.675 g with factors <= 1: out of reach of the suite
    target = EC8Spectrum(a_gR=0.50, ground="B", spectrum_type=2)
    s = scale_records(fema, target, 7, T1=4.0, factor_limits=(0.1, 1.0))
    b = _by_clause(s)["EN 1998-1 3.2.3.1.2(4)(b)"]
    assert b["ok"] is False and not s.clauses_ok
    assert "cannot be met" in b["note"] and "0.675 g" in b["note"]
    assert _hand_mean_pga(s, fema) < 0.675
    # the 90 % rule is still met and reported
    assert _by_clause(s)["EN 1998-1 3.2.3.1.2(4)(c)"]["ok"] is True


def test_ec8_fewer_than_three_records_is_reported(fema):
    s = scale_records(fema, EC8_C, 2, period_range=(0.4, 4.0))
    a = _by_clause(s)["EN 1998-1 3.2.3.1.2(4)(a)"]
    assert (a["required"], a["achieved"], a["ok"]) == (3, 2, False)


def test_ec8_range_short_of_0_2_to_2_T1_is_reported(fema):
    # T1 = 2 s asks for 0.4-4 s; checking 0.5-3 s meets the 90 % there only
    s = scale_records(fema, EC8_C, 7, period_range=(0.5, 3.0), T1=2.0)
    c = _by_clause(s)["EN 1998-1 3.2.3.1.2(4)(c)"]
    assert c["achieved"] >= 0.9 * (1 - 1e-9) and c["ok"] is False
    assert "0.4-4 s" in c["note"] and "does not cover" in c["note"]


def test_asce7_clause_and_maximum_direction_note(fema):
    target = ASCE7Spectrum(S_DS=1.2, S_D1=0.7, T_L=6.0)
    s = scale_records(fema, target, 11, T1=1.0, isolated=False)
    (c,) = s.clauses
    assert c["clause"] == "ASCE 7-22 16.2.3" and c["ok"] is True
    assert c["required"] == 0.9
    assert c["achieved"] == pytest.approx(s.mean_to_target_min)
    assert "maximum-direction" in c["note"]
    assert s.required_mean_pga_g is None


def _suite(n: int, code: str, description: str = "a target"):
    from tunnel_jax.ground import ScaledSuite
    from tunnel_jax.ground._scaled_suite import ScaledRecord

    m = 3
    return ScaledSuite(
        records=tuple(
            ScaledRecord(f"r{i}", None, None, f"s{i}", 1.0) for i in range(n)
        ),
        period_range=(0.5, 4.0),
        periods=np.geomspace(0.5, 4.0, m),
        target=np.ones(m),
        spectra=np.ones((n, m)),
        mean=np.ones(m),
        mean_to_target_min=1.0,
        fraction=0.9,
        factor_limits=(0.5, 2.0),
        misfit=0.0,
        record_misfit=0.0,
        zeta=0.05,
        description=description,
        code=code,
    )


@pytest.mark.parametrize(
    "n, code, rule, words",
    [
        (7, "EC8", "mean", "4.3.3.4.3: mean over the 7"),
        (5, "EC8", "worst", "most unfavourable of the 5"),
        (3, "ASCE7", "mean", "ASCE 7-22: mean over the 3"),
    ],
)
def test_the_combination_rule_follows_the_suites_code(n, code, rule, words, tmp_path):
    """EN 1998-1 4.3.3.4.3: the mean for >= 7 records, the most unfavourable for
    fewer; ASCE 7-22: the mean. The code is saved with the suite; a file without it
    (older versions) takes it from the target its description names."""
    from tunnel_jax.ground import ScaledSuite

    suite = _suite(n, code, "EN 1998-1 type 1" if code == "EC8" else "ASCE 7-22")
    got, text = suite.combination_rule
    assert got == rule and words in text
    back = ScaledSuite.load(suite.save(tmp_path / "s.nc"))
    assert back.code == code and back.combination_rule == suite.combination_rule
    ds = suite.to_dataset()
    del ds.attrs["code"]
    assert ScaledSuite.from_dataset(ds).code == code
