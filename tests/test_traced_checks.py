"""Range checks that hold under jit, vmap and grad: a traced out-of-range parameter
makes its point failed, with NaN peaks and NaN gradients (the constructors' eager
checks cannot see traced values)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import tunnel_jax as tj
from tunnel_jax.model import in_range


S, D = tj.Structure(), tj.Design()
REC = tj.synthetic_record(duration=4.0, seed=2)
PEAK_FIELDS = ("a_c_max", "a_c_max_g", "u2_max", "u2_norm", "stroke_max", "u_h_max")


@pytest.mark.parametrize(
    "field, bad, good",
    [
        ("T_h", -1.75, 1.75),
        ("u_y", -0.2, 0.2),
        ("eta_I", -0.05, 0.05),
        ("zeta_is", -0.1, 0.1),
        ("psi", 1.5, 0.5),
        ("T_is", 0.0, 2.0),
    ],
)
def test_a_traced_out_of_range_design_fails(field, bad, good):
    f = jax.jit(jax.vmap(lambda v: tj.peaks(S, D.replace(**{field: v}), REC)))
    pk = f(jnp.array([bad, good]))
    assert list(np.asarray(pk.failed)) == [True, False]
    for k in PEAK_FIELDS:
        v = np.asarray(getattr(pk, k))
        assert np.isnan(v[0]) and np.isfinite(v[1]), k
    eager = tj.peaks(S, D.replace(**{field: good}), REC)
    np.testing.assert_allclose(
        float(pk.a_c_max_g[1]), float(eager.a_c_max_g), rtol=1e-12
    )
    with pytest.raises(tj.ParameterError, match=field):
        D.replace(**{field: bad})  # the eager check, with concrete values


def test_a_traced_out_of_range_structure_fails():
    pk = jax.jit(lambda m: tj.peaks(S.replace(m_c=m), D, REC))(-1.0)
    assert bool(pk.failed) and np.isnan(float(pk.a_c_max_g))


def test_peak_function_and_its_gradient_are_nan_out_of_range():
    f = jax.jit(tj.peak_function(S, D, REC, ("eta_I",)))
    df = jax.jit(jax.grad(f))
    assert np.isnan(float(f(jnp.array([-0.05]))))
    assert np.isnan(float(df(jnp.array([-0.05]))[0]))
    assert np.isfinite(float(df(jnp.array([0.05]))[0]))
    g = jax.grad(lambda T: tj.peaks(S, D.replace(T_h=T), REC).a_c_max_g)
    assert np.isnan(float(g(-1.0))) and np.isfinite(float(g(1.5)))


def test_ida_point_with_a_traced_bad_scale_field_is_checked():
    """The record-axis path (suites, IDA) builds its peaks with the same check."""
    from tunnel_jax.solve._peaks import make_peaks
    from tunnel_jax.systems import Model

    model = Model(S, D, "hmdi")
    running = {
        "a_c": jnp.asarray(1.0),
        "u2": jnp.asarray(0.1),
        "stroke": jnp.asarray(0.1),
        "u_h": jnp.asarray(0.1),
    }
    bad = jax.jit(
        lambda T: make_peaks(
            Model(S, D.replace(T_h=T), "hmdi"), running, jnp.asarray(False)
        )
    )(-2.0)
    assert bool(bad.failed) and np.isnan(float(bad.a_c_max))
    good = make_peaks(model, running, jnp.asarray(False))
    assert not bool(good.failed) and float(good.a_c_max) == 1.0


def test_in_range_is_the_constructors_rule():
    assert bool(in_range(S, D))
    for field, bad in (("T_h", -1.0), ("psi", 1.01), ("beta", np.nan), ("u_y", 0.0)):
        ok = jax.jit(lambda v, f=field: in_range(S, D.replace(**{f: v})))(bad)
        assert not bool(ok), field
    assert bool(jax.jit(lambda v: in_range(S, D.replace(beta=v)))(-3.0))


@pytest.fixture
def error_if():
    """`configure(error_if=True)` for one test, the default restored after it."""
    tj.configure(error_if=True)
    yield
    tj.configure(error_if=False)


def test_error_if_flag_raises_naming_the_field(error_if):
    f = jax.jit(jax.vmap(lambda v: tj.peaks(S, D.replace(T_h=v), REC).a_c_max_g))
    ok = f(jnp.array([1.5, 1.75]))  # in range: the same numbers as without the flag
    tj.configure(error_if=False)
    plain = jax.jit(jax.vmap(lambda v: tj.peaks(S, D.replace(T_h=v), REC).a_c_max_g))
    np.testing.assert_array_equal(
        np.asarray(ok), np.asarray(plain(jnp.array([1.5, 1.75])))
    )
    tj.configure(error_if=True)
    with pytest.raises(Exception, match=r"Design\.T_h is out of range .* must be > 0"):
        jax.block_until_ready(f(jnp.array([1.5, -1.0])))
    g = jax.jit(jax.grad(lambda m: tj.peaks(S.replace(m_c=m), D, REC).a_c_max_g))
    with pytest.raises(Exception, match=r"Structure\.m_c is out of range"):
        jax.block_until_ready(g(-1.0))
    h = jax.jit(tj.peak_function(S, D, REC, ("psi",)))
    with pytest.raises(Exception, match=r"Design\.psi is out of range .* in \[0, 1\]"):
        jax.block_until_ready(h(jnp.array([1.5])))


def test_error_if_flag_is_off_by_default_and_reported():
    assert tj.configure(x64=False)["error_if"] is False
    pk = jax.jit(lambda T: tj.peaks(S, D.replace(T_h=T), REC))(-1.0)
    assert bool(pk.failed)
