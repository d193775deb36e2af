"""`frequency_response(measure="transient")`: the maxima of a run from rest over a
fixed duration, a reading of the paper's curves (docs/reproduction.md)."""

import warnings

import numpy as np
import pytest

import tunnel_jax as tj
from tunnel_jax import Design, Harmonic, Structure, frequency_response, simulate


S1 = Structure.content("c1")
HARD = Design(
    T_is=2.0,
    T_h=1.5,
    eta_h=0.2,
    eta_I=0.3,
    beta=-0.5,
    u_y=0.3,
    zeta_is=0.1,
    zeta_h=0.0,
    psi=0.0,
    gamma=0.25,
)


def test_transient_maxima_match_an_adaptive_solve_from_rest():
    """The kernel's maxima over [0, D] against diffrax's error-controlled Tsit5
    (rtol 1e-8), sampled at the same instants, on the hysteretic HMDI."""
    w = np.array([2.0, 3.1, 5.0])
    ds = frequency_response(
        S1, HARD, w, systems=("hmdi",), measure="transient", duration=12.0
    )
    assert ds.attrs["measure"] == "transient" and not ds["unsettled"].any()
    for k, om in enumerate(w):
        period = 2 * np.pi / om
        n = max(256, int(np.ceil(period / 0.004)))
        p = int(np.ceil(12.0 / period - 1e-9))
        assert float(ds["settle_time"][0, k]) == pytest.approx(p * period)
        ts = np.arange(p * n + 1) * period / n
        th = simulate(S1, HARD, Harmonic(om), "hmdi", t_end=float(ts[-1]), ts=ts)
        for key, out in (("a_c_max", "a_c"), ("u2_max", "u2"), ("u_h_max", "u_h")):
            ref = float(np.max(np.abs(np.asarray(th[out]))))
            got = float(ds[key][0, k])
            assert got == pytest.approx(ref, rel=2e-4), (om, key)


def test_a_long_transient_run_reaches_the_steady_state_peak():
    """Linear isolated frame: the maximum of a run from rest long past the decay
    is at least the steady-state amplitude, which the exact transfer function
    gives; below resonance a short run has not grown to it."""
    d = Design(T_is=2.0, zeta_is=0.1)
    w = np.array([1.0, np.pi, 6.0])
    exact = np.abs(
        np.asarray(tj.transfer(tj.Model(S1, d, "isolated"), w, 0.981)["a_c"])
    )
    long = frequency_response(
        S1, d, w, systems=("isolated",), measure="transient", duration=80.0
    )
    got = np.asarray(long["a_c_max"][0])
    assert np.all(got >= exact * (1 - 1e-3))
    # at resonance, with 10 % damping, the beating overshoot is small
    assert got[1] == pytest.approx(exact[1], rel=0.02)
    short = frequency_response(
        S1, d, w[1:2], systems=("isolated",), measure="transient", duration=2.0
    )
    # two periods from rest at resonance: the amplitude grows as 1 - e^(-zeta w t)
    assert float(short["a_c_max"][0, 0]) < 0.8 * exact[1]


@pytest.mark.parametrize(
    "kw, message",
    [
        (dict(measure="peak"), "measure = 'peak' is unknown"),
        (dict(measure="transient"), "duration = None s is out of range"),
        (dict(measure="transient", duration=-1.0), "duration = -1.0 s"),
        (dict(measure="transient", duration=10.0, sweep="up"), "sweep must be 'none'"),
        (dict(measure="transient", duration=10.0, settle_time=5.0), "does not settle"),
        (dict(duration=10.0), "give it with measure='transient'"),
    ],
)
def test_bad_measure_inputs(kw, message):
    with warnings.catch_warnings(), pytest.raises(tj.ParameterError, match=message):
        frequency_response(S1, HARD, [3.0], **kw)
