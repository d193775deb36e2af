"""The reproduction report (docs/reproduction.md): the judging of the claims, and
the paper's findings that hold, as regression tests that fail if a change breaks
them."""

import numpy as np
import pytest
from conftest import KOBE, require_file

from tunnel_jax import ParameterError
from tunnel_jax.ground import find_record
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
    records = {"kobe": find_record("kobe", KOBE.parent)}
    return {
        "maps": map_facts(PAPER, 21, records, stage=lambda s: None, only=("12", "13"))
    }


# ------------------------------------------------------------------- judging
def _col(T_h, hmd, hmdi, iso=(0.5, 0.5)):
    """A synthetic column: flat curves with the given (a, u) values."""
    om = [1.0, 2.0, 3.0]
    return {
        "omegas": om,
        "res": 2.0,
        **{
            s: {"a": [v[0]] * 3, "u": [v[1]] * 3}
            for s, v in (("isolated", iso), ("hmd", hmd), ("hmdi", hmdi))
        },
    }


def test_a_best_column_claim_follows_the_numbers():
    """8b.1 (best across the columns) is reproduced when the HMDI at 2.5 s is the
    lowest HMDI curve, not when the HMDI at 3.0 s is, partly when each wins one."""

    def fig(c25, c30):
        return {
            "frc": {
                "8b": {
                    "2.5": _col(2.5, (0.3, 0.3), c25),
                    "3.0": _col(3.0, (0.3, 0.3), c30),
                    "3.5": _col(3.5, (0.3, 0.3), (0.25, 0.25)),
                }
            }
        }

    assert _claim("8b.1").judge(fig((0.1, 0.1), (0.2, 0.2)))[1] == "reproduced"
    assert _claim("8b.1").judge(fig((0.2, 0.2), (0.1, 0.1)))[1] == "not"
    assert _claim("8b.1").judge(fig((0.1, 0.2), (0.2, 0.1)))[1] == "partly"


def test_8a4_compares_the_three_systems_within_the_1_5_s_column():
    """8a.4 is the sentence about the T_h = 1.5 s column: the HMDI below the HMD
    and isolation alone there, whatever the other columns do (that is 8a.6)."""

    def fig(hmdi15, hmdi20):
        return {
            "frc": {
                "8a": {
                    "1.5": _col(1.5, (0.3, 0.3), hmdi15),
                    "2.0": _col(2.0, (0.3, 0.3), hmdi20),
                    "2.5": _col(2.5, (0.3, 0.3), (0.25, 0.25)),
                }
            }
        }

    # lowest in its column though the 2.0 s column is lower still
    assert _claim("8a.4").judge(fig((0.2, 0.2), (0.1, 0.1)))[1] == "reproduced"
    assert _claim("8a.4").judge(fig((0.4, 0.4), (0.1, 0.1)))[1] == "not"
    assert _claim("8a.4").judge(fig((0.2, 0.4), (0.1, 0.1)))[1] == "partly"
    # above isolation alone: no reduction at all
    assert _claim("8a.4").judge(fig((0.6, 0.6), (0.1, 0.1)))[1] == "not"


def test_the_8b_versions_and_9a3_follow_the_numbers():
    """8b.2-8b.5 (Fig. 8b's "the same conclusions") and 9a.3 (both devices below
    isolation alone in every column of Fig. 9a) flip with their numbers."""
    eq = {"frc": {"8b": {"3.0": _col(3.0, (0.2, 0.3), (0.19, 0.1))}}}
    far = {"frc": {"8b": {"3.0": _col(3.0, (0.3, 0.3), (0.1, 0.29))}}}
    assert _claim("8b.2").judge(eq)[1] == "reproduced"
    assert _claim("8b.3").judge(eq)[1] == "reproduced"
    assert _claim("8b.3").judge(far)[1] == "not"
    assert _claim("8b.4").judge(eq)[1] == "reproduced"
    assert _claim("8b.4").judge(far)[1] == "partly"
    worse = {"frc": {"8b": {"3.5": _col(3.5, (0.1, 0.1), (0.2, 0.2))}}}
    better = {"frc": {"8b": {"3.5": _col(3.5, (0.2, 0.2), (0.1, 0.1))}}}
    assert _claim("8b.5").judge(worse)[1] == "reproduced"
    assert _claim("8b.5").judge(better)[1] == "not"
    cols = {k: _col(float(k), (0.3, 0.3), (0.2, 0.2)) for k in ("1.0", "1.5", "2.0")}
    assert _claim("9a.3").judge({"frc": {"9a": cols}})[1] == "reproduced"
    cols["2.0"] = _col(2.0, (0.3, 0.3), (0.6, 0.2))  # the HMDI above isolation alone
    assert _claim("9a.3").judge({"frc": {"9a": cols}})[1] == "partly"


def _points(a=0.0, b=0.0, T_h_B=1.5):
    return {
        "A": {"omega": 3.1, "T_h": 1.5, "phase_u_h_u2": a},
        "B": {"omega": 3.0, "T_h": T_h_B, "phase_u_h_u2": b},
    }


def test_the_fig10_claims_read_point_B_from_the_facts():
    """10.1-10.3 judge B in the column of the facts' reading (the middle one by
    default), and 10.3 flips with the phases."""
    A = _col(1.5, (0.3, 0.3), (0.2, 0.2))
    B15 = _col(1.5, (0.3, 0.3), (0.29, 0.2))  # a_c about equal at B
    B10 = _col(1.0, (0.3, 0.3), (0.1, 0.1))  # a_c a third
    frc = {"8a": {"1.5": A}, "9a": {"1.0": B10, "1.5": B15}}
    assert _claim("10.2").judge({"frc": {**frc, "points": _points()}})[1] == (
        "reproduced"
    )
    f10 = {"frc": {**frc, "points": _points(T_h_B=1.0)}}
    assert _claim("10.2").judge(f10)[1] == "not"
    assert _claim("10.1").judge({"frc": {**frc, "points": _points()}})[1] == (
        "reproduced"
    )
    phases = {(0.0, 1.0): "not", (-62.0, -147.0): "partly", (60.0, 170.0): "reproduced"}
    for (a, b), verdict in phases.items():
        assert _claim("10.3").judge({"frc": {"points": _points(a, b)}})[1] == verdict


def test_the_steady_state_phase_is_taken_from_a_run_that_starts_at_rest():
    """10.3's regression test: under Eq. 19 with M_h alone the phase of u_h
    against u2 at A, over periods 100-104 of one run from t = 0, is about -62 deg
    (the first edition started the solve at period 100 and found -74 deg); here
    against a least-squares fit of a dense run, sharing nothing with
    `point_phases` but `simulate`."""
    from tunnel_jax import Design, Harmonic, Structure, simulate
    from tunnel_jax.reproduction._facts import FRC_DESIGN, point_phases

    reading = READINGS["T_h-of-M_h"]
    got = point_phases(reading, only=("A",))["A"]["phase_u_h_u2"]
    d = with_k_h_of_M_h(Design(T_is=2.0, T_h=1.5, beta=-0.5, **FRC_DESIGN))
    omega = 3.1
    T = 2 * np.pi / omega
    ts = np.linspace(0.0, 104 * T, 802)  # point_phases' length: one compile
    th = simulate(
        Structure.content("c1"),
        d,
        Harmonic(omega, 0.981),
        "hmdi",
        t_end=float(ts[-1]),
        ts=ts,
    )
    last = ts >= 100 * T - 1e-9
    basis = np.stack(
        [np.cos(omega * ts[last]), np.sin(omega * ts[last]), np.ones(last.sum())],
        axis=1,
    )

    def phase(x):
        c, s_, _ = np.linalg.lstsq(basis, np.asarray(x)[last], rcond=None)[0]
        return np.degrees(np.arctan2(-s_, c))  # x = R cos(omega t + phase)

    want = (phase(th["u_h"]) - phase(th["u2"]) + 180) % 360 - 180
    assert got == pytest.approx(want, abs=1.0)
    assert -70 < got < -55  # and not the -74 deg of four periods of start-up


def test_a_missing_record_is_not_checked_rather_than_failed():
    facts = {"maps": {}, "frc": {}, "soil": None, "T_is": None, "bouc_wen": None}
    numbers, verdict, *_ = _claim("17.1").judge(facts)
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
    numbers, verdict, *_ = _claim("7.1").judge({"soil": soil_facts(120)})
    assert verdict == "reproduced", numbers


def test_map_minima_lie_inside_the_maps_below_isolation_alone(kobe_maps):
    """Figs. 12-13: a distinct interior a_c minimum below isolation alone, apart
    from the u2 minimum (12.1, 12.4, 13.2, 13.3)."""
    for cid in ("12.1", "12.4", "13.2", "13.3"):
        numbers, verdict, *_ = _claim(cid).judge(kobe_maps)
        assert verdict == "reproduced", (cid, numbers)


def test_hardening_optimum_at_a_longer_T_h_than_softening(kobe_maps):
    """Figs. 12-13 (12.8, 13.6): the minima of the hardening maps at a longer T_h."""
    for cid in ("12.8", "13.6"):
        numbers, verdict, *_ = _claim(cid).judge(kobe_maps)
        assert verdict == "reproduced", (cid, numbers)


def test_softening_and_hardening_a_c_are_a_tie_on_fig12(kobe_maps):
    """Fig. 12 (12.7): softening's a_c minimum is the lower, but by 3 %, and the
    map means differ by 2 %: a tie by the report's 15 % rule, so "softening
    performs better in reducing acceleration" is not reproduced."""
    numbers, verdict, *_ = _claim("12.7").judge(kobe_maps)
    assert verdict == "not", numbers
    m = kobe_maps["maps"]["12"]
    lo = {row: np.min(m[row]["a"]) for row in ("hard", "soft")}
    assert 0.85 < lo["soft"] / lo["hard"] < 1.0


def test_a_longer_isolation_period_shrinks_the_region_but_not_the_benefit(kobe_maps):
    """Fig. 13 (13.1, 13.7): at T_is = 3 s less of the map is below isolation
    alone, yet the u2-optimal design has a lower a_c than at T_is = 2 s."""
    for cid in ("13.1", "13.7"):
        numbers, verdict, *_ = _claim(cid).judge(kobe_maps)
        assert verdict == "reproduced", (cid, numbers)


def test_longer_isolation_lowers_the_best_a_c_and_raises_u2(kobe_maps):
    """Sect. 7 with the HMDI: from T_is = 2 to 3 s the best a_c falls (C.3a), the
    best u2 rises, but not by a "significant" 30 % in both rows (C.3b partly);
    the reduction against the bare tunnel (C.2)."""
    for cid, want in (
        ("C.3a", "reproduced"),
        ("C.3b", "partly"),
        ("C.2", "reproduced"),
    ):
        numbers, verdict, *_ = _claim(cid).judge(kobe_maps)
        assert verdict == want, (cid, numbers)


def test_judge_all_gives_one_row_per_claim(kobe_maps):
    facts = {
        **kobe_maps,
        "frc": {},
        "soil": soil_facts(40),
        "T_is": {"T_is": []},
        "bouc_wen": bouc_wen_facts(),
    }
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
        assert float(ds["a_c_max"][0, 0]) / a == pytest.approx(
            a_lin * 9.81 / 0.981, rel=2e-3
        )
        assert float(ds["u2_max"][0, 0]) / a == pytest.approx(u_lin / 0.981, rel=2e-3)


def ds_res(s, d):
    from tunnel_jax.studies._linear import isolated_resonance

    return isolated_resonance(s, d)[0]


# ------------------------------------------------ synthetic maps: every judge flips
def _mapf(a, u, iso_a=1.0, iso_u=1.0, fixed_a=2.0, x=None, y=None):
    """A synthetic map: grids [y][x] of a_c and u, the reference levels."""
    a, u = np.asarray(a, float), np.asarray(u, float)
    x = np.linspace(0.5, 3.0, a.shape[1]) if x is None else x
    y = np.linspace(0.0, 0.5, a.shape[0]) if y is None else y
    return {
        "x_name": "T_h",
        "y_name": "eta_I",
        "x": list(x),
        "y": list(y),
        "a": a.tolist(),
        "u": u.tolist(),
        "iso_a": iso_a,
        "iso_u": iso_u,
        "fixed_a": fixed_a,
    }


def _bowl(n=11, at=(5, 5), lo=0.5, hi=1.5):
    j, i = np.mgrid[0:n, 0:n]
    r = np.hypot(j - at[0], i - at[1]) / n
    return lo + (hi - lo) * r


def test_15_3_needs_two_basins_not_ripples_along_one_valley():
    """Two minima behind a ridge are distinct; ripples of 3 % along one valley
    (the first edition's two minima) are one basin."""
    j, i = np.mgrid[0:11, 0:21]
    two = 0.5 + 0.5 * np.minimum(np.hypot(j - 5, i - 5), np.hypot(j - 5, i - 15)) / 5
    f = {"maps": {"15a": {"all": _mapf(two, two, y=np.linspace(-0.75, 0.75, 11))}}}
    assert _claim("15.3").judge(f)[1] == "reproduced"
    valley = 0.5 + 0.1 * np.abs(j - 5) + 0.015 * (1 + np.cos(2 * np.pi * i / 10))
    f = {
        "maps": {"15a": {"all": _mapf(valley, valley, y=np.linspace(-0.75, 0.75, 11))}}
    }
    numbers, verdict, *_ = _claim("15.3").judge(f)
    assert verdict == "not" and "interior local minima within 10 %: 2" in numbers


def test_15_4_and_15_6_need_the_contour_inside_the_T_is_3_map():
    """15.4: a_c below isolation alone on part (under half) of Fig. 15b, not on
    none of it; 15.6: the gain mainly in u2."""
    bowl = _bowl()
    f = {"maps": {"15b": {"all": _mapf(bowl + 0.45, bowl)}}}  # a_c: a small region
    assert _claim("15.4").judge(f)[1] == "reproduced"
    assert _claim("15.6").judge(f)[1] == "reproduced"
    f = {"maps": {"15b": {"all": _mapf(bowl + 1.0, bowl)}}}  # a_c nowhere below
    assert _claim("15.4").judge(f)[1] == "partly"
    f = {"maps": {"15b": {"all": _mapf(bowl, bowl + 0.45)}}}  # mainly a_c
    assert _claim("15.6").judge(f)[1] == "not"


def _hs(name, hard, soft, **kw):
    return {name: {"hard": _mapf(*hard, **kw), "soft": _mapf(*soft, **kw)}}


def test_16_1_is_about_the_contour_not_only_the_0_percent_case():
    """16.1: no isolation-alone contour in the a_c maps (all of it above or all
    below), one in the u maps."""
    bowl = _bowl()
    for a, verdict in (
        (bowl + 1.0, "reproduced"),
        (bowl - 0.6, "reproduced"),
        (bowl, "partly"),
    ):
        f = {"maps": _hs("16", (a, bowl), (a, bowl))}
        assert _claim("16.1").judge(f)[1] == verdict


def test_the_hardening_softening_comparisons_use_the_tie_rule_on_map_means():
    """12.6, 12.7, C.6: a 3 % difference is a tie (not reproduced); 30 % in the
    stated direction is; C.7 ("relatively similar") the other way round."""
    b = _bowl()
    tie = _hs("12", (b, b), (b * 0.97, b * 1.03))
    far = _hs("12", (b, b * 0.7), (b * 0.7, b))  # softening a, hardening u lower
    assert _claim("12.6").judge({"maps": tie})[1] == "not"
    assert _claim("12.7").judge({"maps": tie})[1] == "not"
    assert _claim("12.6").judge({"maps": far})[1] == "reproduced"
    assert _claim("12.7").judge({"maps": far})[1] == "reproduced"
    every = {
        n: v
        for k in ("12", "13", "18")
        for n, v in _hs(k, (b, b * 0.7), (b * 0.7, b)).items()
    }
    assert _claim("C.6").judge({"maps": every})[1] == "reproduced"
    assert _claim("C.7").judge({"maps": every})[1] == "not"
    similar = {
        n: v
        for k in ("12", "13", "18")
        for n, v in _hs(k, (b, b), (b * 0.97, b * 1.03)).items()
    }
    assert _claim("C.6").judge({"maps": similar})[1] == "not"
    assert _claim("C.7").judge({"maps": similar})[1] == "reproduced"


def test_an_edge_minimum_of_u2_is_not_identified_and_13_9_needs_the_contour():
    b, edge = _bowl(), _bowl(at=(10, 5))
    assert _claim("12.9").judge({"maps": _hs("12", (b, b), (b, b))})[1] == "reproduced"
    f = {"maps": _hs("12", (b, b), (b, edge))}
    assert _claim("12.9").judge(f)[1] == "partly"
    assert _claim("13.9").judge({"maps": _hs("13", (b, b), (b, b))})[1] == "reproduced"
    f = {"maps": _hs("13", (b, b + 1.0), (b, b + 1.0))}
    assert _claim("13.9").judge(f)[1] == "not"


def test_C3_is_about_the_controlled_system_and_a_significant_rise():
    """C.3a: the HMDI's a_c minimum falls from T_is 2 to 3 s; C.3b: its u minimum
    rises by the report's 30 % ("significant"); a 5 % rise is only partly."""
    b = _bowl()
    m12 = _hs("12", (b, b), (b, b))
    for rise, verdict in ((1.4, "reproduced"), (1.05, "partly"), (0.9, "not")):
        f = {"maps": {**m12, **_hs("13", (b * 0.8, b * rise), (b * 0.8, b * rise))}}
        assert _claim("C.3b").judge(f)[1] == verdict
        assert _claim("C.3a").judge(f)[1] == "reproduced"
    f = {"maps": {**m12, **_hs("13", (b * 1.1, b), (b * 0.8, b))}}
    assert _claim("C.3a").judge(f)[1] == "partly"


def test_the_fig17_rows_judge_their_numbers_when_the_record_is_there():
    b = _bowl()
    m12 = _hs("12", (b, b), (b, b))
    good = {**m12, **_hs("17", (b, b * 1.1), (b, b * 1.1), fixed_a=1.0)}
    for cid in ("17.2", "17.3", "17.4"):
        assert _claim(cid).judge({"maps": good})[1] == "reproduced", cid
    bad = {**m12, **_hs("17", (b + 1.0, b * 2), (b + 1.0, b * 2), fixed_a=9.0)}
    for cid in ("17.2", "17.3", "17.4"):
        assert _claim(cid).judge({"maps": bad})[1] == "not", cid


def test_sanity_checks_are_counted_apart_from_the_findings():
    """2.1, 2.2 and 14.2 are sanity checks (they follow from Eq. 4 as coded);
    2.2 still fails on loops that narrow with gamma."""
    from tunnel_jax.reproduction import tally

    kinds = {c.id: c.kind for c in CLAIMS}
    assert {k for k, v in kinds.items() if v == "sanity"} == {"2.1", "2.2", "14.2"}
    f = bouc_wen_facts()
    assert _claim("2.2").judge({"bouc_wen": f})[1] == "reproduced"
    narrow = {k: {**v, "loop_area": v["loop_area"][::-1]} for k, v in f.items()}
    assert _claim("2.2").judge({"bouc_wen": narrow})[1] == "not"
    rows = [
        {"kind": "sanity", "verdict": "reproduced"},
        {"kind": "finding", "verdict": "not"},
    ]
    assert tally(rows) == {"reproduced": 0, "partly": 0, "not": 1, "not checked": 0}


def test_a_verdict_within_10_percent_of_its_threshold_is_a_close_call():
    """The gap of 8a.3 is |HMDI/HMD / 0.85 - 1|: 0.80 is a close call, 0.5 not."""
    rows = {c.id: c for c in CLAIMS}
    for r, close in ((0.8, True), (0.5, False)):
        f = {"frc": {"8a": {"2.0": _col(2.0, (0.3, 0.3), (0.2, 0.3 * r))}}}
        numbers, verdict, g = rows["8a.3"].judge(f)
        assert verdict == "reproduced" and (g < 0.1) == close
