"""Tests of tunnel_jax.ground._target: EN 1998-1 and ASCE 7-22 target spectra."""

from __future__ import annotations

import math

import numpy as np
import pytest

import tunnel_jax  # noqa: F401  (enables float64)
from tunnel_jax.ground import (
    ASCE7Spectrum,
    EC8Spectrum,
    TabulatedSpectrum,
    target_spectrum,
)
from tunnel_jax.model._params import ParameterError


def _f(sp, T):
    return float(sp(np.float64(T)))


# ---------------------------------------------------------------------------------
# EN 1998-1 3.2.2.2
# ---------------------------------------------------------------------------------

# Hand-computed from Tables 3.2/3.3 with a_g = 0.30 g, xi = 5 % (eta = 1):
# (type, ground, S, T_B, T_C, T_D); plateau = 2.5 * 0.30 * S.
CASES = [
    (1, "A", 1.00, 0.15, 0.40, 2.0),
    (1, "C", 1.15, 0.20, 0.60, 2.0),
    (1, "D", 1.35, 0.20, 0.80, 2.0),
    (1, "E", 1.40, 0.15, 0.50, 2.0),
    (2, "B", 1.35, 0.05, 0.25, 1.2),
    (2, "C", 1.50, 0.10, 0.25, 1.2),
    (2, "D", 1.80, 0.10, 0.30, 1.2),
]


@pytest.mark.parametrize("stype, ground, S, TB, TC, TD", CASES)
def test_ec8_branch_points(stype, ground, S, TB, TC, TD):
    sp = EC8Spectrum(a_gR=0.30, ground=ground, spectrum_type=stype)
    assert sp.parameters == (S, TB, TC, TD)
    plateau = 2.5 * 0.30 * S
    assert _f(sp, 0.0) == pytest.approx(0.30 * S, rel=1e-14)  # Se(0) = a_g S
    assert _f(sp, TB / 2) == pytest.approx(0.30 * S * (1 + 0.5 * 1.5), rel=1e-14)
    assert _f(sp, TB) == pytest.approx(plateau, rel=1e-14)
    assert _f(sp, (TB + TC) / 2) == pytest.approx(plateau, rel=1e-14)
    assert _f(sp, TC) == pytest.approx(plateau, rel=1e-14)
    assert _f(sp, 2 * TC if 2 * TC < TD else TD) == pytest.approx(
        plateau * TC / min(2 * TC, TD), rel=1e-14
    )
    assert _f(sp, TD) == pytest.approx(plateau * TC / TD, rel=1e-14)
    assert _f(sp, 3.0) == pytest.approx(plateau * TC * TD / 9.0, rel=1e-14)
    # continuity across each corner
    for Tk in (TB, TC, TD):
        lo, hi = _f(sp, Tk * (1 - 1e-9)), _f(sp, Tk * (1 + 1e-9))
        assert lo == pytest.approx(hi, rel=1e-7)


def test_ec8_hand_numbers():
    # Type 1, ground C, a_gR = 0.30 g, gamma_I = 1: S = 1.15 -> plateau 0.8625 g;
    # T = 1.0 s: 0.8625 * 0.6 / 1.0 = 0.5175 g; T = 4 s: 0.8625 * 0.6 * 2 / 16.
    sp = target_spectrum("EC8", a_gR=0.30, ground="C", spectrum_type=1)
    np.testing.assert_allclose(
        np.asarray(sp(np.array([0.1, 0.4, 1.0, 4.0]))),
        [0.345 * (1 + 0.5 * 1.5), 0.8625, 0.5175, 0.0646875],
        rtol=1e-14,
    )
    # importance factor and damping: gamma_I = 1.2, damping 0.10 (xi = 10 %) ->
    # a_g = 0.36 g, eta = sqrt(10/15) = 0.81650; plateau = 2.5 * 0.36 * 1.15 *
    # 0.81650 = 0.845076
    sp = EC8Spectrum(a_gR=0.30, importance=1.2, ground="C", damping=0.10)
    assert sp.a_g == pytest.approx(0.36)
    assert sp.eta == pytest.approx(math.sqrt(10 / 15))
    assert _f(sp, 0.3) == pytest.approx(0.845076, rel=1e-5)
    # eta floor 0.55 (xi >= 28.06 %)
    assert EC8Spectrum(a_gR=0.3, damping=0.40).eta == 0.55
    # a_g may be given instead of a_gR (gamma_I = 1 then)
    sp = target_spectrum("EC8", a_g=0.36, ground="C")
    assert sp.a_gR == pytest.approx(0.36) and sp.a_g == pytest.approx(0.36)


def test_ec8_importance_scales_in_the_api_and_the_cli_alike(capsys):
    """a_g = gamma_I a_gR (EN 1998-1 3.2.1(3)): Type 2, ground B (S = 1.35,
    T_B = 0.05 s, T_C = 0.25 s, T_D = 1.2 s), a_gR = 0.20 g, gamma_I = 1.4."""
    from tunnel_jax.cli import main

    ag, S = 0.20 * 1.4, 1.35
    hand = [2.5 * ag * S, 2.5 * ag * S * 0.25 / 0.5, 2.5 * ag * S * 0.25 * 1.2 / 4]
    api = EC8Spectrum(a_gR=0.20, importance=1.4, ground="B", spectrum_type=2)
    np.testing.assert_allclose(
        np.asarray(api(np.array([0.1, 0.5, 2.0]))), hand, rtol=1e-14
    )
    assert (
        main(
            [
                "target-spectrum",
                "--code",
                "ec8",
                "--spectrum-type",
                "2",
                "--ground",
                "B",
                "--agR",
                "0.2",
                "--importance",
                "1.4",
                "--periods",
                "0.1,0.5,2.0",
                "--json",
            ]
        )
        == 0
    )
    import json

    out = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(out["Sa_g"], hand, rtol=1e-14)
    t = out["target"]
    assert (t["a_gR_g"], t["importance"], t["S"], t["eta"]) == (0.2, 1.4, 1.35, 1.0)
    assert t["a_g_g"] == pytest.approx(ag, rel=1e-15)
    assert (t["T_B_s"], t["T_C_s"], t["T_D_s"]) == (0.05, 0.25, 1.2)
    # the text states them too
    assert (
        main(
            [
                "target-spectrum",
                "--code",
                "ec8",
                "--spectrum-type",
                "2",
                "--ground",
                "B",
                "--agR",
                "0.2",
                "--importance",
                "1.4",
                "--damping",
                "0.1",
                "--periods",
                "0.1",
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    for part in (
        "a_gR = 0.2 g",
        "gamma_I = 1.4",
        "a_g = 0.28 g",
        "S = 1.35",
        f"eta = {math.sqrt(10 / 15):.4g}",
        "T_B = 0.05 s",
        "T_C = 0.25 s",
        "T_D = 1.2 s",
    ):
        assert part in text, part


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--ag", "0.25", "--importance", "1.2"], "not --ag with --importance"),
        (["--ag", "0.25", "--agR", "0.2"], "not --ag with --agR"),
        (["--importance", "1.2"], "needs --agR"),
        (["--ag", "0.25", "--damping", "5"], r"--damping = 5\.0 .*5 % is 0\.05"),
        (["--ag", "0.25", "--damping", "-0.01"], r"--damping = -0\.01 .*\[0, 0\.5\]"),
    ],
)
def test_ec8_cli_inputs_refused(capsys, argv, match):
    import re

    from tunnel_jax.cli import main

    assert main(["target-spectrum", "--code", "ec8", *argv]) == 2
    err = capsys.readouterr().err
    assert re.search(match, err), err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(a_gR=-0.1), r"a_gR = -0\.1 .*>= 0"),
        (dict(a_gR=0.3, ground="F"), r"ground = 'F' .*'A', 'B'"),
        (dict(a_gR=0.3, spectrum_type=3), r"spectrum_type = 3 .*1 or 2"),
        (dict(a_gR=0.3, importance=0.0), r"importance = 0\.0 .*> 0"),
        (dict(a_gR=0.3, damping=-0.06), r"damping = -0\.06 .*\[0, 0\.5\]"),
        (dict(a_gR=0.3, damping=5.0), r"damping = 5\.0 .*not a percentage .*0\.05"),
        (dict(a_gR=float("nan")), r"a_gR = nan"),
    ],
)
def test_ec8_bad_input(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        EC8Spectrum(**kwargs)


# ---------------------------------------------------------------------------------
# ASCE 7-22 11.4.6
# ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "SDS, SD1, TL", [(1.0, 0.6, 8.0), (0.8, 0.32, 4.0), (1.5, 1.2, 12.0)]
)
def test_asce7_branch_points(SDS, SD1, TL):
    sp = ASCE7Spectrum(S_DS=SDS, S_D1=SD1, T_L=TL)
    T0, TS = 0.2 * SD1 / SDS, SD1 / SDS
    assert sp.T_0 == pytest.approx(T0) and sp.T_S == pytest.approx(TS)
    assert _f(sp, 0.0) == pytest.approx(0.4 * SDS, rel=1e-14)
    assert _f(sp, T0 / 2) == pytest.approx(SDS * (0.4 + 0.3), rel=1e-14)
    assert _f(sp, T0) == pytest.approx(SDS, rel=1e-14)
    assert _f(sp, TS) == pytest.approx(SDS, rel=1e-14)
    assert _f(sp, 2 * TS) == pytest.approx(SD1 / (2 * TS), rel=1e-14)
    assert _f(sp, TL) == pytest.approx(SD1 / TL, rel=1e-14)
    assert _f(sp, 2 * TL) == pytest.approx(SD1 * TL / (4 * TL**2), rel=1e-14)
    for Tk in (T0, TS, TL):
        lo, hi = _f(sp, Tk * (1 - 1e-9)), _f(sp, Tk * (1 + 1e-9))
        assert lo == pytest.approx(hi, rel=1e-7)


def test_asce7_hand_numbers():
    # S_DS = 1.0, S_D1 = 0.6, T_L = 8: T_0 = 0.12 s, T_S = 0.6 s.
    sp = target_spectrum("ASCE7", S_DS=1.0, S_D1=0.6, T_L=8.0)
    np.testing.assert_allclose(
        np.asarray(sp(np.array([0.0, 0.06, 0.12, 0.5, 1.0, 2.0, 8.0, 10.0]))),
        [0.4, 0.7, 1.0, 1.0, 0.6, 0.3, 0.075, 0.048],
        rtol=1e-14,
    )


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(S_DS=0.0, S_D1=0.6), r"S_DS = 0\.0 .*> 0"),
        (dict(S_DS=1.0, S_D1=-0.6), r"S_D1 = -0\.6"),
        (dict(S_DS=1.0, S_D1=0.6, T_L=0.5), r"T_L = 0\.5 .*T_S = S_D1 / S_DS = 0\.6"),
    ],
)
def test_asce7_bad_input(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        ASCE7Spectrum(**kwargs)


# ---------------------------------------------------------------------------------
# Tabulated and the factory
# ---------------------------------------------------------------------------------


def test_tabulated_loglog(tmp_path):
    f = tmp_path / "target.txt"
    f.write_text("# T [s]  Sa [g]\n0.1 1.0\n\n1.0, 0.1\n10.0 0.001  # tail\n")
    sp = target_spectrum("file", path=f)
    assert isinstance(sp, TabulatedSpectrum) and sp.source == "target.txt"
    # Sa ~ T^-1 between 0.1 and 1 s, T^-2 between 1 and 10 s
    np.testing.assert_allclose(
        np.asarray(sp(np.array([0.1, 0.316227766, 1.0, 3.16227766, 10.0]))),
        [1.0, 0.316227766, 0.1, 0.01, 0.001],
        rtol=1e-8,
    )
    with pytest.raises(ParameterError, match=r"T = 20\.0 s is outside .*target\.txt"):
        sp(np.array([20.0]))


@pytest.mark.parametrize(
    "text, match",
    [
        ("0.1 1.0\n0.2 abc\n", r"target\.txt:2: expected two numbers"),
        ("0.1 1.0\n0.2 0.5 7\n", r"target\.txt:2: expected two numbers"),
        ("0.1 1.0\n0.2 -0.5\n", r"target\.txt:2: .*Sa = -0\.5"),
        ("0.2 1.0\n0.1 0.5\n", r"target\.txt:2: period T = 0\.1 s does not exceed"),
        ("# only a comment\n0.2 1.0\n", r"target\.txt: at least two rows"),
    ],
)
def test_tabulated_bad_file(tmp_path, text, match):
    f = tmp_path / "target.txt"
    f.write_text(text)
    with pytest.raises(ParameterError, match=match):
        target_spectrum("file", path=f)


def test_factory_errors(tmp_path):
    with pytest.raises(ParameterError, match=r"code = 'NZS1170' is unknown"):
        target_spectrum("NZS1170", a_gR=0.3)
    with pytest.raises(ParameterError, match="not found"):
        target_spectrum("file", path=tmp_path / "missing.txt")
    with pytest.raises(ParameterError, match="target_spectrum"):
        target_spectrum("EC8", a_gR=0.3, zeta=0.05)
    with pytest.raises(ParameterError, match=r"xi = 5: give damping as a ratio"):
        target_spectrum("EC8", a_gR=0.3, xi=5)
    with pytest.raises(ParameterError, match="not a_g with importance"):
        target_spectrum("EC8", a_g=0.3, importance=1.2)
    with pytest.raises(ParameterError, match=r"period T = -1\.0 s"):
        EC8Spectrum(a_gR=0.3)(np.array([-1.0, 1.0]))
