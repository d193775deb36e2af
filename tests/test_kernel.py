"""The one integration kernel: forcings, accumulators, continuation, gradients.

Each check compares the kernel with something it does not share: the adaptive
time history of `simulate` (Tsit5, its own forcing), the linearity of the TMD,
exact sums over samples, and finite differences.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import tunnel_jax as tj


S2 = tj.Structure.content("c2")
D = tj.Design(T_h=1.6, eta_I=0.15, beta=-0.5, u_y=0.2)
KEYS = ("a_c", "u2", "stroke", "u_h")


@pytest.fixture(scope="module")
def rec():
    return tj.synthetic_record().window(6.0)


@pytest.fixture(scope="module")
def history(rec):
    return tj.simulate(S2, D, rec, "hmdi", rtol=1e-10, atol=1e-12)


def _run(rec, acc, **kw):
    model = tj.Model(S2, D, "hmdi")
    return tj.integrate(model, tj.SampledForcing.from_record(rec), acc, **kw)


def test_running_max_is_peaks(rec):
    run = _run(rec, tj.RunningMax(KEYS))
    pk = tj.peaks(S2, D, rec)
    assert not bool(run.failed)
    for k, name in zip(
        KEYS, ("a_c_max", "u2_max", "stroke_max", "u_h_max"), strict=True
    ):
        assert float(run.result[k]) == float(getattr(pk, name))


def test_peak_time_matches_the_adaptive_history(rec, history):
    """The time of the peak is the sample at which the adaptive solve peaks too,
    and the value agrees with it within the fixed step's error."""
    run = _run(rec, tj.PeakTime(("a_c", "u2")))
    for k in ("a_c", "u2"):
        peak, t_peak = (float(v) for v in run.result[k])
        trace = np.abs(np.asarray(history[k]))
        i = int(np.argmax(trace))
        # h = dt on this record: the fixed step is within ~5e-4 of the adaptive one
        assert peak == pytest.approx(trace[i], rel=2e-3)
        assert t_peak == pytest.approx(float(history.t[i]), abs=1e-9)


def test_windowed_max_matches_the_samples_in_the_window(rec, history):
    """A window [i0, i1] of samples keeps the maximum over exactly those samples."""
    i0, i1 = 150, 320
    run = _run(
        rec, (tj.Windowed(tj.RunningMax(("a_c",)), i0, i1), tj.RunningMax(("a_c",)))
    )
    window, whole = run.result
    trace = np.abs(np.asarray(history["a_c"]))
    assert float(window["a_c"]) == pytest.approx(trace[i0 : i1 + 1].max(), rel=2e-3)
    assert float(whole["a_c"]) == pytest.approx(trace.max(), rel=2e-3)
    assert float(window["a_c"]) < float(whole["a_c"])


def test_smooth_max_is_the_p_norm_over_the_samples(rec, history):
    p = 16.0
    run = _run(rec, tj.SmoothMax(("a_c",), p))
    x = np.abs(np.asarray(history["a_c"]))
    m = x.max()
    expected = m * np.sum((x / m) ** p) ** (1 / p)
    assert float(run.result["a_c"]) == pytest.approx(expected, rel=2e-4)


def test_continued_run_equals_one_run(rec):
    """Two segments (y0 and first carried over) give the run of one segment."""
    model = tj.Model(S2, D, "hmdi")
    forcing = tj.SampledForcing.from_record(rec)
    n = forcing.n_intervals
    whole = tj.integrate(model, forcing, None)
    half = tj.integrate(model, forcing, None, n_steps=n // 2)
    rest = tj.integrate(
        model, forcing, None, y0=half.y, first=n // 2, n_steps=n - n // 2
    )
    for a, b in zip(whole.y, rest.y, strict=True):
        assert float(a) == pytest.approx(float(b), rel=1e-12, abs=1e-15)


def test_scale_is_exact_for_the_linear_tmd(rec):
    """With psi = 1 (the TMD) the system is linear about its equilibrium: the
    dynamic peaks scale exactly with the forcing's amplitude factor. (Not u_h: it
    carries the static offset phi1 l_y* of the gravity equilibrium.)"""
    tmd = tj.Design.tmd_benchmark()
    base = tj.peaks(S2, tmd, rec)
    for f in (0.5, 2.5):
        pk = tj.peaks(S2, tmd, rec, scale=f)
        for k in ("a_c_max", "u2_max", "stroke_max"):
            assert float(getattr(pk, k)) == pytest.approx(
                f * float(getattr(base, k)), rel=1e-9
            ), (f, k)


def test_scale_is_batchable(rec):
    scales = jnp.array([0.5, 1.0, 1.5])
    batched = jax.vmap(lambda s: tj.peaks(S2, D, rec, scale=s).a_c_max)(scales)
    for s, v in zip(scales, batched, strict=True):
        assert float(v) == pytest.approx(
            float(tj.peaks(S2, D, rec, scale=s).a_c_max), rel=1e-12
        )


def test_reverse_and_forward_mode_agree_through_the_kernel(rec):
    def f(T_h):
        d = D.replace(T_h=T_h)
        run = tj.integrate(
            tj.Model(S2, d, "hmdi"),
            tj.SampledForcing.from_record(rec),
            tj.SmoothMax(("a_c",), 64.0),
        )
        return run.result["a_c"]

    rev = jax.grad(f)(1.6)
    fwd = jax.jacfwd(f)(1.6)
    h = 1e-4
    fd = (f(1.6 + h) - f(1.6 - h)) / (2 * h)
    assert float(rev) == pytest.approx(float(fwd), rel=1e-10)
    assert float(rev) == pytest.approx(float(fd), rel=1e-4)


def test_harmonic_forcing_samples_a_sine():
    """The harmonic forcing's samples are a sin(Omega t) with the phase wrapped."""
    f = tj.HarmonicForcing(2.0, 0.5, 64, periods=3)
    assert int(f.n_intervals) == 192
    for i in (0, 5, 63, 64, 130):
        args = f.interval(i)
        t = i * float(f.dt)
        assert float(f.at(args, 0.0)) == pytest.approx(0.5 * np.sin(2.0 * t), abs=1e-12)
        assert float(f.end(args)) == pytest.approx(
            0.5 * np.sin(2.0 * (t + float(f.dt))), abs=1e-12
        )


def test_a_blow_up_is_flagged(rec):
    bad = D.replace(beta=-200.0, u_y=0.01)
    model = tj.Model(S2, bad, "hmdi")
    run = tj.integrate(
        model, tj.SampledForcing.from_record(rec, 5.0), tj.RunningMax(KEYS)
    )
    assert bool(run.failed)
