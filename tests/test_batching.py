"""Records and parameters as batches: record names out of the traced structure,
`Record.stack` (zero padding and lengths), a padded record, `Design.stack` and
`Design.in_axes` for `jax.vmap`, and dtypes that follow the inputs (`astype`)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import tunnel_jax as tj
from tunnel_jax import Record


S, D = tj.Structure(), tj.Design()
R1 = tj.synthetic_record(duration=6.0, dt=0.01, seed=1)
# a record of another length and sample interval (dt = 0.02 s takes 2 substeps)
R2 = Record(tj.synthetic_record(duration=4.0, dt=0.02, seed=2).accel, 0.02, name="r2")
FIELDS = ("a_c_max", "u2_max", "stroke_max", "u_h_max")


def test_a_renamed_record_shares_one_trace():
    traces = []

    @jax.jit
    def f(record):
        traces.append(record.name)
        return tj.peaks(S, D, record).a_c_max_g

    a = f(R1)
    b = f(Record(R1.accel, R1.dt, name="the same samples, another name"))
    assert len(traces) == 1
    assert float(a) == float(b)
    # the name is metadata: not a leaf of the pytree
    assert all(not isinstance(x, str) for x in jax.tree.leaves(R1))


def test_record_stack_equals_each_record_run_alone():
    stack = Record.stack([R1, R2])
    assert stack.accel.shape == (2, R1.n)
    assert list(np.asarray(stack.n_valid)) == [R1.n, R2.n]
    assert stack.label.names == (R1.name, "r2")
    together = tj.peaks(S, D, stack)
    assert together.a_c_max.shape == (2,)
    for i, r in enumerate([R1, R2]):
        alone = tj.peaks(S, D, r)
        for k in FIELDS:
            np.testing.assert_allclose(
                float(getattr(together, k)[i]), float(getattr(alone, k)), rtol=1e-12
            )
        assert not bool(together.failed[i])
    # and under the user's own vmap, one record per lane
    vm = jax.vmap(lambda r: tj.peaks(S, D, r).u2_max)(stack)
    np.testing.assert_allclose(np.asarray(vm), np.asarray(together.u2_max), rtol=1e-12)


def test_the_padding_of_a_record_never_enters_its_peaks():
    k = 301
    junk = np.concatenate([np.asarray(R1.accel)[:k], np.full(R1.n - k, 50.0)])
    padded = tj.peaks(S, D, Record(junk, R1.dt, n_valid=k))
    cut = tj.peaks(S, D, Record(np.asarray(R1.accel)[:k], R1.dt))
    full = tj.peaks(S, D, Record(junk, R1.dt))
    for f in FIELDS:
        np.testing.assert_allclose(
            float(getattr(padded, f)), float(getattr(cut, f)), rtol=1e-12
        )
    assert float(full.a_c_max) > 2 * float(cut.a_c_max)  # the junk would show


def test_stacked_records_of_a_padded_record_keep_their_interpolation():
    r = Record(np.asarray(R1.accel)[:101], R1.dt, n_valid=51)
    # zero after the record's own end, not after the padding
    assert float(r.acceleration(0.5)) == pytest.approx(float(R1.accel[50]), rel=1e-12)
    assert float(r.acceleration(0.6)) == 0.0
    assert float(r.duration) == pytest.approx(0.5)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: Record.stack([]), "at least one"),
        (lambda: Record.stack([R1, "x"]), r"records\[1\]"),
        (lambda: Record.stack([Record.stack([R1, R2])]), "single"),
        (lambda: Record(np.zeros(10), 0.01, n_valid=11), "n_valid"),
        (lambda: Record(np.zeros(10), 0.01, n_valid=1), "n_valid"),
        (
            lambda: Record(np.zeros((2, 10)), np.array([0.01, 0.01, 0.01])),
            "dt has shape",
        ),
        (lambda: Record(np.array([0.0, np.nan, 1.0]), 0.01), "finite"),
    ],
)
def test_bad_stacks_and_padded_records_are_refused(make, match):
    with pytest.raises(tj.ParameterError, match=match):
        make()


def test_a_stack_is_refused_where_one_record_is_needed():
    with pytest.raises(tj.ParameterError, match="one record"):
        tj.simulate(S, D, Record.stack([R1, R2]))


def test_design_stack_and_in_axes_vmap_like_a_loop():
    T_h, eta_I = np.array([1.5, 2.0, 2.5]), np.array([0.1, 0.2, 0.4])
    designs = [D.replace(T_h=a, eta_I=b) for a, b in zip(T_h, eta_I, strict=True)]
    loop = [float(tj.peaks(S, d, R1).a_c_max_g) for d in designs]

    def f(structure, design):
        return tj.peaks(structure, design, R1).a_c_max_g

    stacked = jax.vmap(f, in_axes=(None, 0))(S, tj.Design.stack(designs))
    axes = (None, tj.Design.in_axes("T_h", "eta_I"))
    partial = jax.vmap(f, in_axes=axes)(S, D.replace(T_h=T_h, eta_I=eta_I))
    np.testing.assert_allclose(np.asarray(stacked), loop, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(partial), loop, rtol=1e-12)
    with pytest.raises(tj.ParameterError, match="T_x"):
        tj.Design.in_axes("T_x")
    with pytest.raises(tj.ParameterError, match="not a Design"):
        tj.Design.stack([D, S])


def test_float32_inputs_compute_in_float32():
    f32 = jnp.float32
    s32, d32, r32 = S.astype(f32), D.astype(f32), R1.astype(f32)
    assert {x.dtype for x in jax.tree.leaves((s32, d32, r32))} == {jnp.dtype(f32)}
    p32, p64 = tj.peaks(s32, d32, r32), tj.peaks(S, D, R1)
    for k in FIELDS:
        v32, v64 = getattr(p32, k), getattr(p64, k)
        assert v32.dtype == jnp.float32 and v64.dtype == jnp.float64, k
        np.testing.assert_allclose(float(v32), float(v64), rtol=1e-5)
    # one float64 input promotes the run to float64 (JAX's rules), never a crash
    mixed = tj.peaks(S, D.replace(T_h=np.float32(1.75)), R1)
    assert mixed.a_c_max.dtype == jnp.float64
    with pytest.raises(tj.ParameterError, match="floating"):
        D.astype(jnp.int32)
