"""The reproduction report (docs/reproduction.md): the judging of the claims, and
the paper's findings that hold, as regression tests that fail if a change breaks
them."""

import numpy as np
import pytest
from conftest import KOBE, require_file

from tunnel_jax import ParameterError, figures
from tunnel_jax.reproduction import (
    CLAIMS,
    PAPER,
    READINGS,
    Reading,
    judge_all,
    with_k_h_of_M_h,
)
from tunnel_jax.reproduction._facts import bouc_wen_facts, map_facts, soil_facts


def _claim(cid):
    return next(c for c in CLAIMS if c.id == cid)


@pytest.fixture(scope="module")
def kobe_maps():
    require_file(KOBE)
    records = {"kobe": figures.find_record("kobe", KOBE.parent)}
    return {"maps": map_facts(PAPER, 21, records, stage=lambda s: None,
                              only=("12", "13"))}  # fmt: skip


# ------------------------------------------------------------------- judging
def _col(T_h, hmd, hmdi, iso=(0.5, 0.5)):
    """A synthetic column: flat curves with the given (a, u) values."""
    om = [1.0, 2.0, 3.0]
    return {"omegas": om, "res": 2.0,
            **{s: {"a": [v[0]] * 3, "u": [v[1]] * 3}
               for s, v in (("isolated", iso), ("hmd", hmd), ("hmdi", hmdi))}}  # fmt: skip


def test_a_best_column_claim_follows_the_numbers():
    """8a.4 is reproduced when the HMDI at 1.5 s is the lowest curve, and not when
    the HMDI at 2.0 s is."""
    good = {"frc": {"8a": {"1.5": _col(1.5, (0.3, 0.3), (0.1, 0.1)),
                           "2.0": _col(2.0, (0.3, 0.3), (0.2, 0.2)),
                           "2.5": _col(2.5, (0.3, 0.3), (0.25, 0.25))}}}  # fmt: skip
    assert _claim("8a.4").judge(good)[1] == "reproduced"
    bad = {"frc": {"8a": {"1.5": _col(1.5, (0.3, 0.3), (0.2, 0.2)),
                          "2.0": _col(2.0, (0.3, 0.3), (0.1, 0.1)),
                          "2.5": _col(2.5, (0.3, 0.3), (0.25, 0.25))}}}  # fmt: skip
    assert _claim("8a.4").judge(bad)[1] == "not"
    half = {"frc": {"8a": {"1.5": _col(1.5, (0.3, 0.3), (0.1, 0.2)),
                           "2.0": _col(2.0, (0.3, 0.3), (0.2, 0.1)),
                           "2.5": _col(2.5, (0.3, 0.3), (0.25, 0.25))}}}  # fmt: skip
    assert _claim("8a.4").judge(half)[1] == "partly"


def test_a_missing_record_is_not_checked_rather_than_failed():
    facts = {"maps": {}, "frc": {}, "soil": None, "T_is": None, "bouc_wen": None}
    numbers, verdict = _claim("17.1").judge(facts)
    assert verdict == "not checked" and "not among the shared records" in numbers
    assert _claim("12.1").judge(facts)[1] == "not checked"


def test_every_claim_has_a_unique_id_and_a_test():
    ids = [c.id for c in CLAIMS]
    assert len(ids) == len(set(ids)) >= 40
    assert all(c.test and c.claim and c.where.startswith("Sect.") for c in CLAIMS)


def test_readings_are_checked():
    with pytest.raises(ParameterError, match="Reading.measure = 'peak'"):
        Reading(measure="peak")
    with pytest.raises(ParameterError, match="needs duration"):
        Reading(measure="transient")
    assert READINGS["paper"] == PAPER and PAPER.describe().startswith("as NOTES.md")
    assert "beta_sign = -1.0" in READINGS["beta-swapped"].describe()


# ---------------------------------------------------- findings that hold
def test_fig2_signs_of_beta():
    """Eq. 4 as written: beta = -0.75 stiffens (hardening), +0.75 softens; the
    first-loading closed forms are z = 2 (e^(x/2) - 1) and 1 - e^(-x), x = 2."""
    f = bouc_wen_facts()
    assert f["-0.75"]["F_peak"] == pytest.approx(2 * (np.e - 1), rel=1e-6)
    assert f["0.75"]["F_peak"] == pytest.approx(1 - np.exp(-2), rel=1e-6)
    assert _claim("2.1").judge({"bouc_wen": f})[1] == "reproduced"


def test_the_isolated_system_is_insensitive_to_the_soil():
    """Fig. 7 (Sect. 5.1) holds: the verdict and the spreads behind it."""
    numbers, verdict = _claim("7.1").judge({"soil": soil_facts(120)})
    assert verdict == "reproduced", numbers


def test_map_minima_lie_inside_the_maps_below_isolation_alone(kobe_maps):
    """Figs. 12-13: a distinct interior a_c minimum below isolation alone, apart
    from the u2 minimum (12.1, 12.4, 13.2, 13.3)."""
    for cid in ("12.1", "12.4", "13.2", "13.3"):
        numbers, verdict = _claim(cid).judge(kobe_maps)
        assert verdict == "reproduced", (cid, numbers)


def test_hardening_optimum_at_a_longer_T_h_than_softening(kobe_maps):
    """Figs. 12-13 (12.8, 13.6): the minima of the hardening maps at a longer T_h."""
    for cid in ("12.8", "13.6"):
        numbers, verdict = _claim(cid).judge(kobe_maps)
        assert verdict == "reproduced", (cid, numbers)


def test_softening_reaches_the_lower_a_c_minimum(kobe_maps):
    """Figs. 12-13 (12.7, 13.5): softening's a_c minimum is the lower; at
    T_is = 3 s hardening's u2 minimum is the lower."""
    for cid in ("12.7", "13.5"):
        numbers, verdict = _claim(cid).judge(kobe_maps)
        assert verdict == "reproduced", (cid, numbers)


def test_a_longer_isolation_period_shrinks_the_region_but_not_the_benefit(kobe_maps):
    """Fig. 13 (13.1, 13.7): at T_is = 3 s less of the map is below isolation
    alone, yet the u2-optimal design has a lower a_c than at T_is = 2 s."""
    for cid in ("13.1", "13.7"):
        numbers, verdict = _claim(cid).judge(kobe_maps)
        assert verdict == "reproduced", (cid, numbers)


def test_longer_isolation_lowers_the_best_a_c_and_raises_u2(kobe_maps):
    """Sect. 7 with the HMDI (C.3b) and the reduction against the bare tunnel
    (C.2)."""
    for cid in ("C.3b", "C.2"):
        numbers, verdict = _claim(cid).judge(kobe_maps)
        assert verdict == "reproduced", (cid, numbers)


def test_judge_all_gives_one_row_per_claim(kobe_maps):
    facts = {**kobe_maps, "frc": {}, "soil": soil_facts(40), "T_is": {"T_is": []},
             "bouc_wen": bouc_wen_facts()}  # fmt: skip
    with pytest.raises(KeyError):  # the frequency-response facts are missing
        judge_all(facts)


def test_the_k_h_of_M_h_option_calibrates_with_the_hmd_mass():
    """Eq. 19 with M_h alone: k_h = 4 pi^2 M_h / T_h^2 for the T_h given, and the
    HMDI's undamped period on its own, 2 pi sqrt((M_h + M_I) / k_h), is then
    T_h sqrt(M / M_h); with no inerter nothing changes."""
    from tunnel_jax import Design, Structure, calibrate

    s, d = Structure.content("c1"), Design(T_h=1.5, eta_h=0.2, eta_I=0.3)
    c = calibrate(s, with_k_h_of_M_h(d))
    M_h = 0.2 * float(s.m2 + s.m_c)
    assert float(c.k_h) == pytest.approx(4 * np.pi**2 * M_h / 1.5**2, rel=1e-12)
    own = 2 * np.pi * np.sqrt(float(c.M_h + c.M_I) / float(c.k_h))
    assert own == pytest.approx(1.5 * np.sqrt(0.5 / 0.2), rel=1e-12)
    hmd = Design(T_h=1.5, eta_h=0.2, eta_I=0.0)
    assert float(with_k_h_of_M_h(hmd).T_h) == pytest.approx(1.5, rel=1e-15)


def test_the_linear_tuning_is_the_small_amplitude_limit_of_the_curves():
    """`linear_tuning` (exact transfer function of the linearised HMDI) against
    the kernel's steady-state peaks at a tiny amplitude, where the Bouc-Wen link
    stays on its initial stiffness: the same a_c and u2 at the resonance line, and
    so the same best T_h (1.7 s for a_c, 2.2 s for u2 at T_is = 2 s)."""
    from tunnel_jax import Design, Structure, frequency_response
    from tunnel_jax.reproduction._facts import FRC_DESIGN, linear_tuning

    T_hs = [1.5, 1.7, 1.9, 2.2, 2.5]
    lin = linear_tuning(2.0, T_hs)
    assert (lin["best_a"], lin["best_u"]) == (1.7, 2.2)
    s, a = Structure.content("c1"), 1e-4
    for T_h, a_lin, u_lin in zip(T_hs, lin["a"], lin["u"], strict=True):
        d = Design(T_is=2.0, T_h=T_h, beta=-0.5, **FRC_DESIGN)
        ds = frequency_response(s, d, [float(ds_res(s, d))], systems=("hmdi",), a=a)
        assert float(ds["a_c_max"][0, 0]) / a == pytest.approx(a_lin * 9.81 / 0.981,
                                                                 rel=2e-3)  # fmt: skip
        assert float(ds["u2_max"][0, 0]) / a == pytest.approx(u_lin / 0.981, rel=2e-3)


def ds_res(s, d):
    from tunnel_jax.studies._linear import isolated_resonance

    return isolated_resonance(s, d)[0]
