"""The benchmark methods compute the same peaks (correctness only, never timing).

benchmarks/map_throughput.py compares tunnel-jax's map path with a numba RK4 loop and
a scipy solve_ivp loop (benchmarks/_reference_loops.py). A comparison is fair only at
equal accuracy, so here every method must land within 0.1 % of the adaptive
`tj.simulate` at tight tolerance on a tiny grid, and the numba/scipy transcription of
Eq. 16 must equal the model's matrices.
"""

import sys
from pathlib import Path

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import tunnel_jax as tj
from tunnel_jax import FsalRK4


BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(BENCH))

import _reference_loops as rl  # noqa: E402
import map_throughput as mt  # noqa: E402


DESIGNS = {
    "map": tj.Design(T_h=1.7, eta_I=0.3),
    "general": tj.Design(T_h=1.3, eta_I=0.2, psi=0.3, zeta_h=0.05, n=1.5, A=0.9),
}


@pytest.mark.parametrize("content", ["c1", "c2"])
@pytest.mark.parametrize("case", DESIGNS)
def test_transcription_equals_model_matrices(content, case):
    s, d = tj.Structure.content(content), DESIGNS[case]
    model = tj.Model(s, d, "hmdi")
    mine = rl.eq16_matrices(mt.reference_params(s, d, d.T_h, d.eta_I))
    theirs = model.matrices()
    for k in ("M", "C", "K", "r", "G", "b"):
        ref = np.asarray(theirs[k])
        np.testing.assert_allclose(
            mine[k], ref, rtol=1e-12, atol=1e-12 * abs(ref).max()
        )
    q0 = rl.equilibrium(mt.reference_params(s, d, d.T_h, d.eta_I))
    np.testing.assert_allclose(
        q0, [float(v) for v in model.equilibrium()[:5]], rtol=1e-12, atol=1e-18
    )


def test_transcription_broadcasts_over_a_grid():
    s, d = tj.Structure.content("c2"), tj.Design()
    T, E = np.array([0.7, 2.9]), np.array([0.05, 0.45])
    grid = rl.eq16_matrices(mt.reference_params(s, d, T, E))
    for i in range(2):
        one = tj.Model(s, d.replace(T_h=T[i], eta_I=E[i])).matrices()
        np.testing.assert_allclose(grid["M"][i], one["M"], rtol=1e-12)
        np.testing.assert_allclose(grid["K"][i], one["K"], rtol=1e-12)


def test_numba_kernel_refuses_matrices_outside_its_sparsity(monkeypatch):
    """The kernel keeps only the nonzero pattern of Eq. 16; anything else is refused
    rather than silently dropped."""
    p = mt.reference_params(tj.Structure.content("c2"), tj.Design(), 2.0, 0.2)
    table, q0 = rl.numba_prepare(p)  # the model's own matrices are accepted
    assert table.shape == (1, len(rl._COEFFS)) and q0.shape == (1, 5)
    original = rl.eq16_matrices

    def coupled(p):  # a soil spring coupling u1 and v1
        mats = original(p)
        mats["K"] = mats["K"].copy()
        mats["K"][..., 0, 1] = mats["K"][..., 1, 0] = 1e6
        return mats

    monkeypatch.setattr(rl, "eq16_matrices", coupled)
    with pytest.raises(ValueError, match="K0 has entries outside"):
        rl.numba_prepare(p)


@pytest.fixture(scope="module")
def tiny(kobe):
    """A 2 x 2 grid on the first 5 s of Kobe, and the tight adaptive reference."""
    s, d = tj.Structure.content("c2"), tj.Design(u_y=0.05)
    rec = kobe.window(5.0)
    T, E = mt.grid(2, 2, T_h=(0.8, 2.6), eta_I=(0.0, 0.5))
    ref = mt.reference_peaks(s, d, rec, T, E)
    return s, d, rec, T, E, ref


def _check(values, ref, tol=mt.ACCURACY):
    err = mt.max_rel_error(values, ref)
    assert np.all(err <= tol), err


@pytest.mark.parametrize("chunk", [None, 3])
def test_tunnel_jax_map_float64(tiny, chunk):
    s, d, rec, T, E, ref = tiny
    tjmap = mt.TunnelJaxMap(s, d, rec, dtype="float64", chunk=chunk)
    a, u, failed = tjmap(T, E)
    assert not failed.any()
    _check(np.stack([a, u], 1), ref)


def test_tunnel_jax_map_sharded_path(tiny):
    s, d, rec, T, E, ref = tiny
    n = len(jax.devices())
    tjmap = mt.TunnelJaxMap(s, d, rec, dtype="float64", chunk=1, devices=n, shard=True)
    assert tjmap.compile(T, E) > 0
    a, u, _ = tjmap(T, E)
    _check(np.stack([a, u], 1), ref)
    n_arr, shapes = mt.loop_carry_layout(tjmap.compiled.as_text())
    assert n_arr >= 11 and shapes == {"f64[1]"}  # one 1-D array per component


def test_tunnel_jax_map_float32(tiny):
    s, d, rec, T, E, ref = tiny
    tjmap = mt.TunnelJaxMap(s, d, rec, dtype="float32")
    a, u, failed = tjmap(T, E)
    assert a.dtype == np.float32 and not failed.any()
    _check(np.stack([a, u], 1), ref)
    a64, u64, _ = mt.TunnelJaxMap(s, d, rec, dtype="float64")(T, E)
    _check(np.stack([a, u], 1), np.stack([a64, u64], 1), mt.F32_ACCURACY)
    Tj, Ej, _ = tjmap.inputs(T, E)
    assert mt.float_dtypes(jax.vmap(tjmap.one), Tj, Ej) == {"float32"}
    f64 = mt.TunnelJaxMap(s, d, rec, dtype="float64")
    assert "float64" in mt.float_dtypes(jax.vmap(f64.one), *f64.inputs(T, E)[:2])


def test_numba_loop(tiny, numba):
    s, d, rec, T, E, ref = tiny
    out = rl.numba_peaks(
        rl.numba_prepare(mt.reference_params(s, d, T, E)),
        np.asarray(rec.accel),
        float(rec.dt),
    )
    _check(np.stack([out[:, 0] / float(s.g), out[:, 1] / (2 * float(s.l_x))], 1), ref)


def test_scipy_loop(tiny, scipy):
    s, d, rec, T, E, ref = tiny
    vals = []
    for i in range(len(T)):
        p = mt.reference_params(s, d, T[i], E[i])
        a, u, nfev = rl.scipy_peaks(
            p, np.asarray(rec.accel), float(rec.dt), method="RK45", rtol=1e-3, atol=1e-6
        )
        assert nfev > 0
        vals.append((a / float(s.g), u / (2 * float(s.l_x))))
    _check(np.array(vals), ref)


def test_fsal_rk4_is_the_classical_rk4():
    """FsalRK4 (the solver of tj.peaks) against tj.RK4 (the Butcher tableau)."""
    s, d = tj.Structure.content("c2"), tj.Design(T_h=1.4, u_y=0.02)
    dyn = tj.Model(s, d).prepare()
    term = diffrax.ODETerm(lambda t, y, args: dyn.rates(y, 3.0 * jnp.sin(7 * t))[0])
    rng = np.random.default_rng(1)
    y = tuple(jnp.asarray(v) for v in rng.normal(size=11) * 1e-2)
    f0 = FsalRK4().init(term, 0.3, 0.31, y, None)  # f(t0, y0)
    y1, _, dense, f1, _ = FsalRK4().step(term, 0.3, 0.31, y, None, f0, False)
    y1_ref, *_ = tj.RK4().step(term, 0.3, 0.31, y, None, None, False)
    for a, b in zip(y1, y1_ref, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)
    for a, b in zip(f1, term.vf(0.31, y1, None), strict=True):  # the carried f(t1, y1)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    # As a diffrax solver: constant steps through diffeqsolve, dense output included.
    sol = diffrax.diffeqsolve(
        term,
        FsalRK4(),
        0.0,
        0.5,
        0.01,
        y,
        saveat=diffrax.SaveAt(ts=jnp.array([0.5]), dense=True),
        stepsize_controller=diffrax.ConstantStepSize(),
    )
    ref = diffrax.diffeqsolve(
        term, tj.RK4(), 0.0, 0.5, 0.01, y, saveat=diffrax.SaveAt(ts=jnp.array([0.5]))
    )
    for a, b in zip(sol.ys, ref.ys, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-13)
    mid = sol.evaluate(0.255)
    assert np.all(np.isfinite(np.stack(mid)))


def test_store_scaling_runs_and_its_store_returns_the_map(tmp_path):
    """benchmarks/store_scaling.py end to end on a tiny map (parts 1 and 2): it
    runs, and the map it computes through the store has the same minimum as the
    one computed in memory (correctness only; the script prints the timings)."""
    import json
    import subprocess

    from conftest import KOBE, require_file

    require_file(KOBE)
    out = tmp_path / "res.json"
    p = subprocess.run(
        [
            sys.executable,
            str(BENCH / "store_scaling.py"),
            "--n",
            "5",
            "--layout-n",
            "40",
            "--parts",
            "1,2",
            "--json",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    res = json.loads(out.read_text())
    one = res["part1_one_process_all_cores"]
    assert one["n_points"] == 25 and one["store_calls"] > 0
    assert set(one["without_store"]) >= {"wall_s", "store_adds_s", "store_adds_share"}
    ds = tj.performance_map(
        tj.Structure(),
        tj.Design(),
        tj.Record(np.loadtxt(KOBE) * 0.01, 0.01, name="kobe"),
        ("T_h", np.linspace(0.5, 3.0, 5)),
        ("eta_I", np.linspace(0.0, 0.5, 5)),
        progress=False,
    )
    assert one["min_a_c_max_g"] == float(ds["min_a_c_max_g"])
    assert res["part2_store_alone"]["n_chunks"] == 2


def test_suite_throughput_runs(tmp_path, fema_p695):
    """benchmarks/suite_throughput.py end to end on a 2 x 2 grid: the 44-record
    suite compiles 3 functions (map + 2 references) and fails no point, and its
    step count is that of the records' intervals x substeps (correctness only)."""
    import json
    import subprocess

    out = tmp_path / "suite.json"
    p = subprocess.run(
        [
            sys.executable,
            str(BENCH / "suite_throughput.py"),
            "--n",
            "2",
            "--repeats",
            "1",
            "--old",
            "0",
            "--json",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    res = json.loads(out.read_text())
    assert res["suite"]["compiles"] == 3 and res["suite"]["failed_points"] == 0
    recs = tj.fema_p695_far_field()
    main = sum((int(r.n) - 1) * (2 if float(r.dt) == 0.02 else 1) for r in recs) * 4
    assert res["suite"]["steps"] >= main
    assert res["single"]["steps"] == 4095 * (4 + 3 + 1)  # map, fixed (3), isolated
