"""Incremental dynamic analysis: records of different lengths in one batched call,
exact scaling of a linear system, the factors, bad input."""

import numpy as np
import pytest

import tunnel_jax as tj
from tunnel_jax.studies._ida import intensity_measures


def _records():
    rec = tj.synthetic_record(seed=0)
    a = np.asarray(rec.accel)
    return [
        tj.Record(a[:400], rec.dt, name="short"),
        tj.Record(0.7 * a[150:750], rec.dt, name="long"),
        tj.Record(a[100:500:2], 2 * rec.dt, name="coarse"),  # dt 0.02: 2 substeps
    ]


S = tj.Structure.content("c2")
LEVELS = [0.05, 0.1, 0.2]


@pytest.fixture(scope="module")
def linear():
    # psi = 1: the Bouc-Wen element is a linear spring, the whole model is linear.
    return tj.ida(S, tj.Design(psi=1.0), _records(), LEVELS, progress=False)


def test_linear_peaks_scale_exactly_with_the_factor(linear):
    ds = linear
    assert not ds["failed"].any()
    # u_h_max is left out: it is measured from the HMD's place at rest, and the
    # static equilibrium under gravity is not at u_h = 0 (a 4e-6 m offset).
    for k in ("a_c_max_g", "a_c_max", "u2_norm", "u2_max", "stroke_max"):
        per_unit = ds[k] / ds["factor"]
        np.testing.assert_allclose(
            per_unit.values,
            per_unit.values[:, :1] * np.ones((1, len(LEVELS))),
            rtol=1e-10,
        )


def test_factors_bring_every_record_to_the_level(linear):
    ds = linear
    im = intensity_measures(_records(), "sa", period=2.0)
    np.testing.assert_allclose(ds["im_record"].values, im)
    np.testing.assert_allclose(
        ds["factor"].values, np.asarray(LEVELS)[None, :] / im[:, None], rtol=1e-12
    )
    assert ds.attrs["im"] == "sa" and "T = 2 s" in ds.attrs["im_definition"]
    assert list(ds["record_n"].values) == [400, 600, 200]


def test_padded_records_give_the_peaks_of_each_record_alone():
    """The stacked, zero-padded batch equals `peaks` record by record (the padded
    tail of the shorter records never enters), the hysteretic system included."""
    d = tj.Design()
    recs = _records()
    ds = tj.ida(S, d, recs, [0.1], progress=False)
    assert list(ds["substeps"].values) == [1, 1, 2]
    for i, r in enumerate(recs):
        pk = tj.peaks(S, d, r, scale=float(ds["factor"][i, 0]))
        for k in ("a_c_max_g", "u2_norm", "stroke_max", "u_h_max"):
            np.testing.assert_allclose(
                float(ds[k][i, 0]), float(getattr(pk, k)), rtol=1e-12
            )


def test_ida_honours_an_explicit_substeps():
    """ida(..., substeps=2) equals peaks(..., substeps=2) record by record, and
    differs from the default (1 substep on the dt = 0.01 s records)."""
    d = tj.Design()
    recs = _records()
    ds = tj.ida(S, d, recs, [0.1], substeps=2, progress=False)
    auto = tj.ida(S, d, recs, [0.1], progress=False)
    assert list(ds["substeps"].values) == [2, 2, 2]
    for i, r in enumerate(recs):
        pk = tj.peaks(S, d, r, substeps=2, scale=float(ds["factor"][i, 0]))
        np.testing.assert_allclose(
            float(ds["a_c_max_g"][i, 0]), float(pk.a_c_max_g), rtol=1e-12
        )
    assert float(ds["a_c_max_g"][0, 0]) != float(auto["a_c_max_g"][0, 0])


def test_design_grid_and_pga(linear):
    recs = _records()[:2]
    ds = tj.ida(
        S,
        tj.Design(),
        recs,
        [0.1, 0.3],
        im="pga",
        designs=[("T_h", [1.5, 2.5]), ("eta_I", [0.1, 0.3])],
        progress=False,
    )
    assert ds["a_c_max_g"].dims == ("record", "level", "T_h", "eta_I")
    assert ds["a_c_max_g"].shape == (2, 2, 2, 2)
    pga = [float(np.max(np.abs(r.accel))) / tj.G_RECORD for r in recs]
    np.testing.assert_allclose(ds["im_record"].values, pga)
    d = tj.Design(T_h=2.5, eta_I=0.1)
    pk = tj.peaks(S, d, recs[1], scale=float(ds["factor"][1, 1]))
    np.testing.assert_allclose(
        float(ds["a_c_max_g"].sel(T_h=2.5, eta_I=0.1)[1, 1]),
        float(pk.a_c_max_g),
        rtol=1e-12,
    )


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(im="pgv"), "im = 'pgv' is unknown"),
        (dict(levels=[0.1, 0.1, 0.2]), "strictly increasing"),
        (dict(levels=[0.2, 0.1]), "strictly increasing"),
        (dict(levels=[0.0, 0.1]), "levels\\[0\\]"),
        (dict(period=-1.0), "period = -1.0"),
        (dict(designs=[("nope", [1.0, 2.0])]), "nope"),
        (dict(substeps=1), "substeps = 1 is unstable for record 'coarse'"),
        (dict(substeps="many"), "substeps = 'many'"),
    ],
)
def test_bad_input(kwargs, match):
    levels = kwargs.pop("levels", LEVELS)
    with pytest.raises(tj.ParameterError, match=match):
        tj.ida(S, tj.Design(), _records(), levels, progress=False, **kwargs)


def test_scaled_map_is_one_call_over_records_and_grid():
    recs = _records()
    f = [1.5, 0.5, 2.0]
    ds = tj.scaled_map(
        S,
        tj.Design(),
        recs,
        f,
        ("T_h", [1.5, 2.5]),
        ("eta_I", [0.1, 0.3]),
        progress=False,
    )
    assert ds["a_c_max_g"].dims == ("record", "T_h", "eta_I")
    np.testing.assert_allclose(ds["factor"].values, f)
    pk = tj.peaks(S, tj.Design(T_h=1.5, eta_I=0.3), recs[2], scale=2.0)
    np.testing.assert_allclose(
        float(ds["a_c_max_g"].sel(T_h=1.5, eta_I=0.3)[2]),
        float(pk.a_c_max_g),
        rtol=1e-12,
    )
    np.testing.assert_allclose(
        ds["a_c_max_g_mean_over_records"].values, ds["a_c_max_g"].mean("record")
    )


@pytest.mark.parametrize("n", [0, 5, 16, 37])
def test_blocked_loop_equals_the_plain_loop(n):
    import jax
    import jax.numpy as jnp

    from tunnel_jax.solve._accumulators import RunningMax

    rec = _records()[0]
    model = tj.Model(S, tj.Design(), "hmdi")
    forcing = tj.SampledForcing.from_record(rec, 1.3)
    acc = RunningMax(model.system.peak_outputs)
    ref = tj.integrate(model, forcing, acc, n_steps=n)
    run = jax.jit(lambda k: tj.integrate(model, forcing, acc, n_steps=k, block=16))
    got = run(jnp.asarray(n))
    # rounding differences of the two loops are last bits, relative to the largest
    # value of the run (a state component near 0 differs by 1e-23 on 6.8e-11)
    scale = max(float(np.max(np.abs(x))) for x in jax.tree.leaves(ref))
    for a, b in zip(jax.tree.leaves(ref), jax.tree.leaves(got), strict=True):
        np.testing.assert_allclose(
            np.asarray(a), np.asarray(b), rtol=1e-13, atol=1e-15 * scale
        )


def test_records_of_different_sample_intervals_in_one_call():
    """dt 0.01 and 0.005 s in one batch (a traced dt), each as `peaks` alone."""
    rec = tj.synthetic_record(seed=1)
    a = np.asarray(rec.accel)
    t = np.arange(300) * float(rec.dt)
    fine = tj.Record(np.interp(np.arange(599) * 0.005, t, a[:300]), 0.005, name="x")
    recs = [
        tj.Record(a[:500], rec.dt, name="a"),
        tj.Record(fine.accel, 0.005, name="b"),
    ]
    ds = tj.ida(S, tj.Design(), recs, [0.1, 0.2], progress=False)
    for i, r in enumerate(recs):
        pk = tj.peaks(S, tj.Design(), r, scale=float(ds["factor"][i, 1]))
        np.testing.assert_allclose(
            float(ds["a_c_max_g"][i, 1]), float(pk.a_c_max_g), rtol=1e-12
        )
