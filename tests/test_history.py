"""The fixed-step time history (`simulate`'s default for a record: the one kernel
with the `Samples` accumulator) against the adaptive reference solve, under
refinement, against the running peaks, and as a program without host callbacks
(so the persistent compilation cache keeps it)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import tunnel_jax as tj
from tunnel_jax.solve._history import fixed_history
from tunnel_jax.systems import Model


S = tj.Structure()
D = tj.Design()


@pytest.fixture(scope="module")
def kobe10(kobe):
    return kobe.window(10.0)


@pytest.fixture(scope="module")
def reference(kobe10):
    return {
        s: tj.simulate(S, D, kobe10, s, method="adaptive")
        for s in ("fixed", "isolated", "hmdi")
    }


@pytest.mark.parametrize("system", ["fixed", "isolated", "hmdi"])
def test_the_default_history_agrees_with_the_adaptive_reference(
    system, kobe10, reference
):
    th = tj.simulate(S, D, kobe10, system)
    ref = reference[system]
    np.testing.assert_array_equal(np.asarray(th.t), np.asarray(ref.t))
    np.testing.assert_allclose(np.asarray(th.xdd_G), np.asarray(ref.xdd_G), rtol=1e-12)
    for k in ("a_c_max", "u2_max", "stroke_max", "u_h_max"):
        a, b = getattr(th.peaks, k), getattr(ref.peaks, k)
        if b is None:
            assert a is None
            continue
        assert abs(float(a) / float(b) - 1) < 1e-4, (k, float(a), float(b))
    for k in tj.Model(S, D, system).system.peak_outputs:
        scale = float(jnp.max(jnp.abs(ref.outputs[k])))
        err = float(jnp.max(jnp.abs(th.outputs[k] - ref.outputs[k])))
        assert err < 3e-4 * scale, (k, err / scale)
    assert set(th.state) == set(ref.state) and set(th.outputs) == set(ref.outputs)


def test_the_history_converges_at_fourth_order(kobe10, reference):
    ref = reference["isolated"].outputs["a_c"]
    model = Model(S, D, "isolated")
    errs = []
    for k in (1, 2):
        th = fixed_history(model, kobe10, kobe10.n, k)
        errs.append(float(jnp.max(jnp.abs(th.outputs["a_c"] - ref))))
    # halving the step cuts the error by ~2^4 (measured 21x on this record)
    assert errs[0] / errs[1] > 8, errs


def test_the_history_peaks_are_the_running_peaks(kobe10):
    th = tj.simulate(S, D, kobe10)
    pk = tj.peaks(S, D, kobe10)
    for k in ("a_c_max", "u2_max", "stroke_max", "u_h_max"):
        np.testing.assert_allclose(
            float(getattr(th.peaks, k)), float(getattr(pk, k)), rtol=1e-13
        )
    # the first sample is the static equilibrium at rest
    y0 = Model(S, D, "hmdi").equilibrium()
    for name, v in zip(Model(S, D, "hmdi").state_names, y0, strict=True):
        assert float(th.state[name][0]) == pytest.approx(float(v), abs=1e-15)


def test_t_end_keeps_the_first_samples(kobe10):
    th = tj.simulate(S, D, kobe10, t_end=2.0)
    assert th.t.shape == (201,) and float(th.t[-1]) == pytest.approx(2.0)
    full = tj.simulate(S, D, kobe10)
    np.testing.assert_allclose(
        np.asarray(th["u2"]), np.asarray(full["u2"][:201]), rtol=1e-12, atol=1e-15
    )


def test_the_fixed_program_has_no_host_callback(kobe10):
    """diffrax's adaptive solve calls back to the host (which JAX's persistent
    cache does not keep); the fixed-step history must not."""
    model = Model(S, D, "hmdi")
    fixed = jax.jit(lambda m, r: fixed_history(m, r, 101, 1)).lower(model, kobe10)
    assert "callback" not in fixed.as_text()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(method="fixed", ts=jnp.linspace(0.0, 1.0, 11)), "samples"),
        (dict(method="fixed", rtol=1e-6), "adaptive"),
        (dict(method="exact"), "method"),
        (dict(t_end=0.001), "at least 2"),
    ],
)
def test_bad_method_arguments(kobe10, kwargs, match):
    with pytest.raises(tj.ParameterError, match=match):
        tj.simulate(S, D, kobe10, **kwargs)


def test_a_harmonic_input_takes_the_adaptive_solve():
    with pytest.raises(tj.ParameterError, match="adaptive"):
        tj.simulate(S, D, tj.Harmonic(3.0), method="fixed", t_end=1.0)
    th = tj.simulate(S, D, tj.Harmonic(3.0), t_end=1.0)  # auto: adaptive
    assert th.t.shape[0] > 2


def test_a_diverging_history_raises(kobe10):
    with pytest.raises(tj.SolverError, match="non-finite"):
        tj.simulate(S, D, kobe10.scaled(1e12))
