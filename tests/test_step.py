"""The step the model can take (`solve._step`): RK4's stability radius, the spectral
bound against an independent eigen-solve, the auto count against the adaptive
solve at and beyond the margin, refusals of unstable counts, traced parameters."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import two_device_env

import tunnel_jax as tj
from tunnel_jax.solve._step import (
    ACCURATE_RATIO,
    RK4_RADIUS,
    STABLE_RATIO,
    spectral_bound,
    stable_substeps,
)
from tunnel_jax.studies._linear import linear_matrices


S = tj.Structure()
D = tj.Design()


def _rk4_radius_min() -> float:
    """min over arg(z) in [90, 180] deg of the first |z| where |R(z)| > 1, by
    bisection on each ray (R the RK4 stability polynomial)."""
    R = lambda z: abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)
    best = np.inf
    for th in np.linspace(np.pi / 2, np.pi, 721):
        e = np.exp(1j * th)
        r = np.linspace(1e-3, 3.5, 3501)
        bad = np.flatnonzero(
            np.abs(1 + r * e + (r * e) ** 2 / 2 + (r * e) ** 3 / 6 + (r * e) ** 4 / 24)
            > 1
        )
        lo, hi = r[bad[0] - 1], r[bad[0]]
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if R(mid * e) <= 1 else (lo, mid)
        best = min(best, lo)
    return best


def test_rk4_radius_is_the_smallest_of_the_left_half_plane():
    r = _rk4_radius_min()
    assert r == pytest.approx(RK4_RADIUS, abs=2e-4)
    assert RK4_RADIUS <= r + 1e-5  # the constant never overstates the region
    assert STABLE_RATIO == pytest.approx(0.9 * RK4_RADIUS)


def _first_order_max(structure, design, system) -> float:
    """max |eig| of the first-order matrix, by numpy's general eigen-solver."""
    m = {
        k: np.asarray(v)
        for k, v in linear_matrices(tj.Model(structure, design, system)).items()
    }
    n = m["M"].shape[0]
    Minv = np.linalg.inv(m["M"])
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ m["K"], -Minv @ m["C"]]])
    return float(np.max(np.abs(np.linalg.eigvals(A))))


@pytest.mark.parametrize("system", ["fixed", "isolated", "hmdi"])
def test_bound_equals_the_soil_mode_of_table_1(system):
    exact = _first_order_max(S, D, system)
    assert 198 < exact < 203
    assert spectral_bound(S, D, system) == pytest.approx(exact, rel=1e-9)


def test_bound_is_safe_over_random_configurations():
    rng = np.random.default_rng(3)
    for _ in range(40):
        s = S.replace(
            K=float(S.K) * 10 ** rng.uniform(-1, 1.5), zeta_s=rng.uniform(0.02, 0.6)
        )
        d = D.replace(
            T_h=rng.uniform(0.05, 3.0),
            eta_I=rng.uniform(0, 2.0),
            zeta_h=rng.uniform(0, 0.5),
            T_is=rng.uniform(0.5, 4.0),
            zeta_is=rng.uniform(0.0, 0.5),
            psi=rng.uniform(0, 1),
        )
        for system in ("fixed", "isolated", "hmdi"):
            exact = _first_order_max(s, d, system)
            bound = spectral_bound(s, d, system)
            assert bound >= exact * (1 - 1e-9), (system, s, d)
            assert bound <= 3 * exact  # a bound that is useful


def test_batched_bound_is_the_max_over_the_points():
    T_h = np.array([0.02, 0.5, 2.0])
    b = spectral_bound(S, D, "hmdi", {"T_h": T_h})
    each = [spectral_bound(S, D.replace(T_h=t), "hmdi") for t in T_h]
    assert b == pytest.approx(max(each), rel=1e-12)
    assert each[0] > each[1]  # a very short T_h beats the soil mode


def _coarse(rec, dt):
    """The record resampled at dt (the same piecewise-linear motion where dt is a
    multiple of rec.dt, an interpolation otherwise)."""
    a = np.asarray(rec.accel)
    t = np.arange(a.size) * float(rec.dt)
    tt = np.arange(0.0, t[-1], dt)
    return tj.Record(np.interp(tt, t, a), dt, name=f"resampled {dt:g} s")


def _peaks_vs_adaptive(structure, design, rec, system, substeps):
    pk = tj.peaks(structure, design, rec, system, substeps=substeps)
    th = tj.simulate(structure, design, rec, system, method="adaptive")
    keys = ("a_c", "u2") if system != "fixed" else ("a_c",)
    out = {}
    for k in keys:
        ref = float(np.max(np.abs(np.asarray(th.outputs[k]))))
        out[k] = abs(float(getattr(pk, k + "_max")) / ref - 1)
    assert not bool(pk.failed)
    return out


@pytest.mark.parametrize("system", ["hmdi", "isolated"])
def test_margin_of_the_isolated_systems(kobe, system):
    """h B = 2.5 (beyond the auto ratio 2.354, inside RK4's 2.616): the peaks of
    the isolated systems stay within 1e-4 of the adaptive solve, since the
    isolators filter the soil mode from a_c and u2."""
    B = spectral_bound(S, D, system)
    rec = _coarse(kobe.window(20.0), 2.5 / B)
    err = _peaks_vs_adaptive(S, D, rec, system, substeps=1)
    assert max(err.values()) < 1e-4, err


def test_margin_of_the_non_isolated_tunnel(kobe):
    """The tunnel's a_c is the soil mode: auto takes h B <= 0.8, within 1e-4 of
    the adaptive solve; h B = 2 (one step per 0.01 s sample) is ~1e-3 off."""
    rec = kobe.window(20.0)
    B = spectral_bound(S, D, "fixed")
    k = stable_substeps(0.01, B, ACCURATE_RATIO)
    assert k == 3 and 0.01 / k * B <= ACCURATE_RATIO
    assert max(_peaks_vs_adaptive(S, D, rec, "fixed", "auto").values()) < 1e-4
    assert max(_peaks_vs_adaptive(S, D, rec, "fixed", 1).values()) > 5e-4


def test_a_dt_of_0_02_s_runs_with_the_default(kobe):
    rec = _coarse(kobe.window(20.0), 0.02)  # every other sample
    err = _peaks_vs_adaptive(S, D, rec, "hmdi", "auto")
    assert max(err.values()) < 1e-4, err


def test_a_soil_ten_times_stiffer_runs_with_the_default(kobe):
    s = S.replace(K=10 * float(S.K))
    B = spectral_bound(s, D, "hmdi")
    assert 600 < B < 660  # sqrt(10) x the soil mode
    err = _peaks_vs_adaptive(s, D, kobe.window(20.0), "hmdi", "auto")
    assert max(err.values()) < 1e-4, err
    with pytest.raises(
        tj.ParameterError, match="smallest stable value is substeps = 3"
    ):
        tj.peaks(s, D, kobe, substeps=1)


@pytest.mark.wrong_types
def test_an_unstable_count_is_refused_before_computing(kobe):
    rec = _coarse(kobe.window(10.0), 0.02)
    with pytest.raises(tj.ParameterError) as e:
        tj.peaks(S, D, rec, substeps=1)
    msg = str(e.value)
    for part in (
        "substeps = 1 is unstable",
        "'resampled 0.02 s'",
        "dt = 0.02 s",
        "200.7 rad/s",
        "substeps = 2",
    ):
        assert part in msg, (part, msg)
    calls = []
    with pytest.raises(tj.ParameterError, match="unstable"):
        tj.performance_map(
            S,
            D,
            rec,
            ("T_h", [1.0, 2.0]),
            ("eta_I", [0.1, 0.2]),
            substeps=1,
            progress=lambda d, n: calls.append(d),
        )
    assert calls == []  # refused in the plan, before the first chunk
    for bad in (0, -1, 1.5, True, "three"):
        with pytest.raises(tj.ParameterError, match="substeps"):
            tj.peaks(S, D, rec, substeps=bad)


def test_traced_parameters_and_records(kobe):
    rec = _coarse(kobe.window(8.0), 0.02)
    f = jax.jit(lambda T: tj.peaks(S, D.replace(T_h=T), rec).a_c_max_g)
    np.testing.assert_allclose(
        float(f(1.5)), float(tj.peaks(S, D.replace(T_h=1.5), rec).a_c_max_g), rtol=1e-14
    )
    # the record itself traced: the count is computed in the graph
    g = jax.jit(lambda r: tj.peaks(S, D, r).a_c_max_g)
    np.testing.assert_allclose(
        float(g(rec)), float(tj.peaks(S, D, rec).a_c_max_g), rtol=1e-13
    )
    # grad through the stand-in's static count (reverse mode works)
    dg = jax.grad(lambda T: tj.peaks(S, D.replace(T_h=T), rec).a_c_max_g)(1.5)
    h = 1e-5
    fd = (float(f(1.5 + h)) - float(f(1.5 - h))) / (2 * h)
    assert float(dg) == pytest.approx(fd, rel=1e-4)
    # a traced design whose own mode needs more steps than the stand-in's count
    pk = jax.jit(jax.vmap(lambda T: tj.peaks(S, D.replace(T_h=T), rec)))(
        jnp.array([0.003, 1.5])
    )
    assert list(np.asarray(pk.failed)) == [True, False]
    assert np.isnan(float(pk.a_c_max_g[0])) and np.isfinite(float(pk.a_c_max_g[1]))


_SHARDED_TRACED = """
import json
import jax
import jax.numpy as jnp
import numpy as np
import tunnel_jax as tj
from jax.sharding import NamedSharding, PartitionSpec
tj.configure()
S, D = tj.Structure.content("c2"), tj.Design()
R = tj.synthetic_record(duration=2.0, seed=1)
one = lambda T, E: tj.peaks(S, D.replace(T_h=T, eta_I=E), R).a_c_max_g
mesh = jax.make_mesh((2,), ("p",))
spec = PartitionSpec("p")
f = jax.jit(jax.shard_map(jax.vmap(one), mesh=mesh, in_specs=(spec, spec),
                          out_specs=spec))
n = 10202  # 5101 points a device: the batch the deadlock needed
T = jax.device_put(jnp.linspace(0.5, 3.0, n), NamedSharding(mesh, spec))
E = jax.device_put(jnp.linspace(0.0, 0.5, n), NamedSharding(mesh, spec))
out = np.asarray(f(T, E))
idx = [0, 4321, n - 1]
Tn, En = np.linspace(0.5, 3.0, n), np.linspace(0.0, 0.5, n)
eager = [float(one(Tn[i], En[i])) for i in idx]
print(json.dumps({"devices": jax.device_count(), "sharded": out[idx].tolist(),
                  "eager": eager, "finite": bool(np.isfinite(out).all())}))
"""


def test_traced_substeps_under_the_users_shard_map_do_not_deadlock():
    """`peaks` with traced parameters bounds its step in the graph; under a
    `shard_map` over two host devices, jaxlib's batched LAPACK kernels (eigh of the
    pencils) waited on XLA:CPU's busy intra-op pool and the process hung. The
    bound now runs one configuration at a time. In a subprocess, under a timeout."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    env = two_device_env()
    proc = subprocess.run(
        [sys.executable, "-c", _SHARDED_TRACED],
        env=env,
        cwd=root,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["devices"] == 2 and out["finite"]
    np.testing.assert_allclose(out["sharded"], out["eager"], rtol=1e-12)


_NAMED_SHARDING = """
import json
import jax
import jax.numpy as jnp
import numpy as np
import tunnel_jax as tj
from jax.sharding import NamedSharding, PartitionSpec
tj.configure()
S, D = tj.Structure.content("c2"), tj.Design(beta=-0.5, gamma=0.25, u_y=0.2)
R = tj.synthetic_record(duration=1.0, seed=2)
out = {"devices": jax.device_count()}
mesh = jax.make_mesh((2,), ("p",))
sharding = NamedSharding(mesh, PartitionSpec("p"))
for dtype in ("float64", "float32"):
    cast = lambda t: jax.tree.map(
        lambda x: x.astype(dtype) if jnp.issubdtype(x.dtype, jnp.floating) else x, t)
    s, d, r = (cast(t) for t in (S, D, R))
    def one(T, E):
        pk = tj.peaks(s, d.replace(T_h=T, eta_I=E), r)
        return pk.a_c_max_g, pk.u2_norm
    Tn = np.linspace(0.5, 3.0, 6).astype(dtype)
    En = np.linspace(0.0, 0.5, 6).astype(dtype)
    T, E = jax.device_put(Tn, sharding), jax.device_put(En, sharding)
    a, u = jax.jit(jax.vmap(one))(T, E)
    jaxpr = jax.make_jaxpr(jax.vmap(one))(T, E)  # the benchmark's dtype check
    a0, u0 = jax.jit(jax.vmap(one))(jnp.asarray(Tn), jnp.asarray(En))
    out[dtype] = [np.asarray(a).tolist(), np.asarray(a0).tolist(),
                  np.asarray(u).tolist(), np.asarray(u0).tolist(),
                  str(a.dtype), len(jaxpr.eqns) > 0]
print(json.dumps(out))
"""


def test_peaks_over_inputs_placed_with_a_named_sharding():
    """`jit(vmap(peaks))` over inputs placed with a `NamedSharding` (explicit mesh
    axes): `Model.matrices` concatenated sharded and unsharded entries and the
    step's bound ran `lax.map` over a sharded batch ("Resource axis: p ... not found
    in mesh: ()", issue #22). Both precisions equal the unsharded run."""
    from conftest import run_two_devices

    out = run_two_devices(_NAMED_SHARDING, timeout=300)
    assert out["devices"] == 2
    for dtype, rtol in (("float64", 1e-12), ("float32", 1e-6)):
        a, a0, u, u0, kind, traced = out[dtype]
        assert kind == dtype and traced
        assert np.all(np.isfinite(a)) and np.all(np.isfinite(u))
        np.testing.assert_allclose(a, a0, rtol=rtol, err_msg=dtype)
        np.testing.assert_allclose(u, u0, rtol=rtol, err_msg=dtype)


def test_dense_matrices_equal_asarray():
    """`systems._model.dense` gives what `jnp.asarray` of the nested list gave:
    values, the entries' dtype (float32 stays float32) and batch axes last."""
    from tunnel_jax.systems._model import dense

    x = jnp.array([1.0, 2.0, 3.0], jnp.float32)
    nested = [[x, 0.0 * x], [2.0 + 0 * x, -x]]
    got = dense(nested)
    assert got.dtype == jnp.float32 and got.shape == (2, 2, 3)
    np.testing.assert_array_equal(got, jnp.asarray(nested))
    v = dense([1.0, 2.5, -3.0])
    assert v.shape == (3,)
    np.testing.assert_array_equal(v, [1.0, 2.5, -3.0])
    model = tj.Model(S, D)
    nested = model.system.matrices(S, model.coefficients(), D)
    for k, got in model.matrices().items():
        np.testing.assert_array_equal(got, jnp.asarray(nested[k]), err_msg=k)
