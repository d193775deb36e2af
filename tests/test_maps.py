"""Performance maps and frequency-response curves (issue 3)."""

import json
import os
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import jax
import numpy as np
import pytest
from conftest import count_chunk_calls, is_hmdi_map

import tunnel_jax as tj
from tunnel_jax import frequency_response, performance_map, performance_map_suite
from tunnel_jax.model._peak_table import PEAK_VARIABLES
from tunnel_jax.runner import read_netcdf


S2 = tj.Structure.content("c2")
S1 = tj.Structure.content("c1")
D = tj.Design(T_is=2.0, eta_h=0.1, u_y=0.2, beta=-0.5)
X = ("T_h", np.array([0.8, 1.6, 2.4]))
Y = ("eta_I", np.array([0.0, 0.1, 0.25, 0.4]))
KOBE_FILE = "kobe_takarazuka_000.slammer_full_cmps2.txt"
PEAKS = jax.jit(tj.peaks, static_argnames=("system", "substeps"))
PEAK_VARS = PEAK_VARIABLES  # the one peak table


@pytest.fixture(scope="module")
def rec(kobe):
    return kobe.window(6.0)


@pytest.fixture(scope="module")
def base_map(rec):
    return performance_map(S2, D, rec, X, Y, progress=False)


def rel(a, b):
    return abs(float(a) - float(b)) / abs(float(b))


# ------------------------------------------------------------------ maps
def test_map_schema(base_map, rec):
    ds = base_map
    assert ds["a_c_max_g"].dims == ("T_h", "eta_I")
    np.testing.assert_array_equal(ds["T_h"], X[1])
    np.testing.assert_array_equal(ds["eta_I"], Y[1])
    for k in (*PEAK_VARS, "failed"):
        assert ds[k].shape == (3, 4), k
    assert ds["failed"].dtype == bool and not ds["failed"].any()
    a = ds.attrs
    assert "design.T_h" not in a and "design.eta_I" not in a
    assert a["design.T_is"] == 2.0 and a["design.beta"] == -0.5
    assert a["structure.m_c"] == pytest.approx(4221.24)
    assert a["system"] == "hmdi" and a["substeps"] == 1
    assert a["record_name"] == rec.name and a["record_sha256"] == rec.sha256()
    assert a["record_n"] == rec.n and a["record_dt"] == pytest.approx(0.01)
    assert a["tunnel_jax_version"] == tj.__version__ and "T" in a["created"]


def test_map_cells_equal_single_peaks(base_map, rec):
    """Sampled cells equal stand-alone `peaks` runs (1e-9) and the adaptive
    reference (0.1 %)."""
    for i, j in [(0, 0), (1, 2), (2, 3)]:
        d = D.replace(T_h=float(X[1][i]), eta_I=float(Y[1][j]))
        pk = PEAKS(S2, d, rec)
        for k in PEAK_VARS:
            assert rel(base_map[k].values[i, j], getattr(pk, k)) < 1e-9, (k, i, j)
    i, j = 1, 2
    ref = tj.simulate(
        S2, D.replace(T_h=X[1][i], eta_I=Y[1][j]), rec, method="adaptive"
    ).peaks
    for k in ("a_c_max", "u2_max", "stroke_max", "u_h_max"):
        assert rel(base_map[k].values[i, j], getattr(ref, k)) < 1e-3, k


def test_reference_levels_and_minima(base_map, rec):
    ds = base_map
    # the references take their own system's auto count (3 and 1 for dt = 0.01 s)
    assert (ds.attrs["ref_fixed_substeps"], ds.attrs["ref_isolated_substeps"]) == (3, 1)
    fixed = PEAKS(S2, D, rec, "fixed", substeps=3)
    iso = PEAKS(S2, D, rec, "isolated", substeps=1)
    assert ds["ref_fixed_a_c_max_g"].dims == ()
    assert rel(ds["ref_fixed_a_c_max_g"], fixed.a_c_max_g) < 1e-12
    assert rel(ds["ref_isolated_a_c_max_g"], iso.a_c_max_g) < 1e-12
    assert rel(ds["ref_isolated_u2_norm"], iso.u2_norm) < 1e-12
    # The isolated-only frame lowers the acceleration of the non-isolated tunnel.
    assert float(ds["ref_isolated_a_c_max_g"]) < float(ds["ref_fixed_a_c_max_g"])
    for k in ("a_c_max_g", "u2_norm"):
        v = ds[k].values
        i, j = np.unravel_index(np.argmin(v), v.shape)
        assert float(ds[f"min_{k}"]) == v.min()
        assert float(ds[f"argmin_{k}_T_h"]) == X[1][i]
        assert float(ds[f"argmin_{k}_eta_I"]) == Y[1][j]


def test_chunked_equals_unchunked(base_map, rec):
    calls = []
    chunked = performance_map(
        S2, D, rec, X, Y, chunk_size=5, progress=lambda done, total: calls.append(done)
    )
    assert calls == [0, 5, 10, 12]
    for k in PEAK_VARS:
        np.testing.assert_allclose(chunked[k], base_map[k], rtol=1e-12, atol=0)


class _Interrupt(Exception):
    pass


def test_resume_after_interruption(base_map, rec, tmp_path, request):
    out = tmp_path / "map.nc"
    partial = tmp_path / "map.nc.partial.zarr"
    computed = count_chunk_calls(request, is_hmdi_map)

    def stop(done, total):
        if done > 0:
            raise _Interrupt

    with pytest.raises(_Interrupt):
        performance_map(S2, D, rec, X, Y, chunk_size=5, out=out, progress=stop)
    # pipelined writes: the second chunk was dispatched before the first was
    # written (and the interruption came), so it ran but is not marked done
    assert computed == [5, 5] and partial.exists() and not out.exists()
    # Different arguments do not resume someone else's map.
    with pytest.raises(tj.ParameterError, match=r"differ in: y\)"):
        performance_map(
            S2, D, rec, X, ("eta_I", Y[1] + 0.01), chunk_size=5, out=out, progress=False
        )
    computed.clear()
    resumed = performance_map(S2, D, rec, X, Y, chunk_size=5, out=out, progress=False)
    assert computed == [5, 5]  # the 7 missing points, not the first chunk again
    assert out.exists() and not partial.exists()
    for k in PEAK_VARS:
        np.testing.assert_allclose(resumed[k], base_map[k], rtol=1e-12, atol=0)
    on_disk = read_netcdf(out)
    for k in (*PEAK_VARS, "failed", "ref_fixed_a_c_max_g", "min_u2_norm"):
        np.testing.assert_array_equal(on_disk[k], resumed[k])
    assert on_disk.attrs["record_sha256"] == rec.sha256()
    # A finished map is read back, not recomputed; a different one is refused.
    computed.clear()
    again = performance_map(S2, D, rec, X, Y, chunk_size=5, out=out, progress=False)
    assert computed == []
    np.testing.assert_array_equal(again["a_c_max_g"], resumed["a_c_max_g"])
    with pytest.raises(tj.ParameterError, match="different arguments.*record_sha256"):
        performance_map(
            S2, D, rec.scaled(0.5), X, Y, chunk_size=5, out=out, progress=False
        )


def test_failed_points_are_nan_and_flagged(rec):
    """An absurd hardening blows up (see test_solve): NaN + mask + warning."""
    bad = D.replace(beta=-200.0, u_y=0.01)
    with pytest.warns(RuntimeWarning, match="map points failed"):
        ds = performance_map(S2, bad, rec.scaled(5.0), X, Y, progress=False)
    failed = ds["failed"].values
    assert failed.any()
    for k in PEAK_VARS:
        assert np.all(np.isnan(ds[k].values[failed]))
        assert np.all(np.isfinite(ds[k].values[~failed]))
    if (~failed).any():
        assert float(ds["min_a_c_max_g"]) == ds["a_c_max_g"].values[~failed].min()
    else:
        assert np.isnan(float(ds["min_a_c_max_g"]))


def test_suite_dims_and_envelopes(rec, tmp_path):
    recs = [rec, rec.scaled(0.5)]
    out = tmp_path / "suite.nc"
    ds = performance_map_suite(S2, D, recs, X, Y, out=out, progress=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["suite.nc"]
    on_disk = read_netcdf(out)
    np.testing.assert_array_equal(
        on_disk["u2_norm_max_over_records"], ds["u2_norm_max_over_records"]
    )
    assert list(on_disk["record"].values) == [r.name for r in recs]
    assert ds["a_c_max_g"].dims == ("record", "T_h", "eta_I")
    assert list(ds["record"].values) == [r.name for r in recs]
    assert list(ds["record_sha256"].values) == [r.sha256() for r in recs]
    for k in PEAK_VARS:
        v = ds[k].values
        assert np.all(np.isfinite(v))
        np.testing.assert_array_equal(ds[f"{k}_max_over_records"], v.max(axis=0))
        np.testing.assert_allclose(ds[f"{k}_mean_over_records"], v.mean(axis=0))
    assert ds["ref_fixed_a_c_max_g"].dims == ("record",)
    assert ds["min_a_c_max_g"].dims == ("record",)
    assert not ds["failed_any_record"].any()
    # The reference systems are linear in the ground motion: half the record gives
    # half the peaks (the HMDI is not, so its map is no simple multiple).
    for k in ("ref_fixed_a_c_max_g", "ref_isolated_a_c_max_g", "ref_isolated_u2_norm"):
        np.testing.assert_allclose(ds[k].values[1], 0.5 * ds[k].values[0], rtol=1e-9)
    ratio = ds["a_c_max_g"].values[1] / ds["a_c_max_g"].values[0]
    assert np.ptp(ratio) > 1e-3


def test_references_vary_along_axes_that_enter_them(rec):
    """Isolated-system map over (T_is, K): the isolated reference varies over both
    axes (and equals the map), the fixed tunnel only over the soil's K."""
    x, y = ("T_is", np.array([1.8, 2.6])), ("K", np.array([1.2e8, 1.66667e8]))
    ds = performance_map(
        S2, D, rec, x, y, system="isolated", substeps=2, progress=False
    )
    assert ds["ref_isolated_a_c_max_g"].dims == ("T_is", "K")
    assert ds["ref_fixed_a_c_max_g"].dims == ("K",)
    assert np.all(np.isnan(ds["u_h_max"])) and "not applicable" in ds["u_h_max"].note
    np.testing.assert_array_equal(ds["ref_isolated_u2_norm"], ds["u2_norm"])
    for i, T in enumerate(x[1]):
        for j, K in enumerate(y[1]):
            iso = PEAKS(
                S2.replace(K=float(K)),
                D.replace(T_is=float(T)),
                rec,
                "isolated",
                substeps=2,
            )
            assert rel(ds["ref_isolated_a_c_max_g"].values[i, j], iso.a_c_max_g) < 1e-12
    k_fixed = int(ds.attrs["ref_fixed_substeps"])  # auto over the K axis, >= 2
    assert k_fixed == 3
    for j, K in enumerate(y[1]):
        fixed = PEAKS(S2.replace(K=float(K)), D, rec, "fixed", substeps=k_fixed)
        assert rel(ds["ref_fixed_a_c_max_g"].values[j], fixed.a_c_max_g) < 1e-12
    assert "design.T_is" not in ds.attrs and "structure.K" not in ds.attrs


_SHARD_SCRIPT = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    import jax
    import tunnel_jax as tj
    tj.configure(xla_cpu_flags=True)
    rec = tj.Record(np.loadtxt(sys.argv[1]) * 0.01, 0.01, name="kobe").window(2.0)
    d = tj.Design()
    x, y = ("m_c", np.array([3000.0, 4000.0, 5000.0])), ("K", np.array([1e8, 2e8]))
    s = tj.Structure.content("c2")
    kw = dict(system="fixed", substeps=2, chunk_size=3, progress=False)
    # The sharded part is the grid; the reference runs are not sharded.
    a = tj.performance_map(s, d, rec, x, y, shard=True, **kw)
    b = tj.performance_map(s, d, rec, x, y, shard=False, **kw)
    diff = max(float(np.max(np.abs(a[k].values / b[k].values - 1)))
               for k in ("a_c_max_g", "a_c_max"))
    sharding = tj.runner.batch_sharding()
    vals = jax.device_put((np.linspace(3e3, 5e3, 4), np.full(4, 1e8)), sharding)

    def fn(m_c, K):
        pk = tj.peaks(s.replace(m_c=m_c, K=K), d, rec, "fixed", substeps=2)
        return {"a_c_max": pk.a_c_max}

    r = jax.jit(jax.vmap(fn))(*vals)
    spread = len(r["a_c_max"].sharding.device_set)
    print(json.dumps({"devices": jax.device_count(), "spread": spread,
                      "diff": diff, "done": not bool(a["failed"].any()),
                      "finite": bool(np.isfinite(a["a_c_max_g"].values).all())}))
    """
)


def test_sharded_equals_unsharded(kobe):
    """Two host devices in a subprocess (the flag must precede JAX's start)."""
    root = Path(__file__).resolve().parents[1]
    kobe_file = root.parent / "shared" / "records" / KOBE_FILE
    env = dict(
        os.environ,
        XLA_FLAGS="--xla_force_host_platform_device_count=2",
        JAX_PLATFORMS="cpu",
    )
    proc = subprocess.run(
        [sys.executable, "-c", _SHARD_SCRIPT, str(kobe_file)],
        env=env,
        cwd=root,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    assert res["devices"] == 2 and res["spread"] == 2
    assert res["done"] and res["finite"]
    assert res["diff"] < 1e-12


# ------------------------------------------------------------ bad input
BAD_AXES = [
    (dict(x=("T_x", [1.0, 2.0])), "not a field.*Known fields.*T_h"),
    (dict(x=("k_h", [1.0, 2.0])), "not a batchable field.*T_h"),
    (dict(x=("system", [1.0, 2.0])), "not a batchable field"),
    (dict(x=("T_h", [])), "empty"),
    (
        dict(x=("T_h", [1.0, 1.0, 2.0])),
        r"strictly increasing.*value 1 \(1\.0\) follows 1\.0",
    ),
    (dict(x=("T_h", [0.5, np.nan])), "value 1 is nan; all values must be finite"),
    (dict(x=("T_h", [-1.0, 2.0])), r"x \(T_h\) runs out of range.*Design\.T_h = -1\.0"),
    (dict(y=("psi", [0.0, 1.5])), r"Design\.psi = 1\.5.*\[0, 1\]"),
    (dict(x=("m_c", [0.0, 100.0])), r"Structure\.m_c = 0\.0"),
    (dict(y=("T_h", [1.0, 2.0])), "same field 'T_h'"),
    (dict(x="T_h"), "pair"),
    (dict(max_points=10), "12 points.*max_points = 10"),
    (dict(system="isolated"), "does not enter system 'isolated'"),
    (dict(system="rigid"), "system = 'rigid' is unknown"),
    (dict(chunk_size=0), "chunk_size"),
]


@pytest.mark.wrong_types
@pytest.mark.parametrize("bad, message", BAD_AXES)
def test_bad_map_inputs_write_nothing(bad, message, synthetic, tmp_path):
    rec = synthetic  # any record: the checks come before any run
    args = {**dict(x=X, y=Y, out=tmp_path / "m.nc", progress=False), **bad}
    x, y = args.pop("x"), args.pop("y")
    with pytest.raises(tj.ParameterError, match=message):
        performance_map(S2, D, rec, x, y, **args)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.wrong_types
def test_bad_suite_and_record_inputs(synthetic):
    rec = synthetic  # any record: the checks come before any run
    with pytest.raises(tj.ParameterError, match="duplicate names"):
        performance_map_suite(S2, D, [rec, rec], X, Y, progress=False)
    with pytest.raises(tj.ParameterError, match="empty"):
        performance_map_suite(S2, D, [], X, Y)
    with pytest.raises(tj.ParameterError, match="Record"):
        performance_map(S2, D, tj.Harmonic(3.0), X, Y)
    with pytest.raises(tj.ParameterError, match="shape"):
        performance_map(S2, D.replace(T_is=np.array([2.0, 3.0])), rec, X, Y)


# --------------------------------------------------- frequency response
def _exact(structure, design, system, omegas, a):
    """(|a_c|, |u2|) of the linear system from (K - W^2 M + i W C)^-1 (-r a)."""
    m = {
        k: np.asarray(v)
        for k, v in tj.Model(structure, design, system).matrices().items()
    }
    iu = 0 if system == "fixed" else 3
    y_c = float(structure.y_c)
    acc, u2 = [], []
    for w in omegas:
        Q = np.linalg.solve(m["K"] - w**2 * m["M"] + 1j * w * m["C"], -m["r"] * a)
        acc.append(abs(-(w**2) * (Q[iu] - y_c * Q[2]) + a))
        u2.append(abs(Q[3]) if system != "fixed" else np.nan)
    return np.array(acc), np.array(u2)


def test_linear_frequency_response_matches_transfer_function():
    """TMD benchmark (psi = 1): the "isolated" and "hmdi" systems are linear."""
    d = tj.Design.tmd_benchmark()
    w = np.array([2.0, 3.1, 4.5])
    ds = frequency_response(S1, d, w, systems=("isolated", "hmdi", "fixed"))
    assert ds["a_c_max"].dims == ("system", "Omega")
    assert not ds["failed"].any() and not ds["unsettled"].any()
    for system in ("isolated", "hmdi", "fixed"):
        acc, u2 = _exact(S1, d, system, w, 0.981)
        got = ds.sel(system=system)
        np.testing.assert_allclose(got["a_c_max"], acc, rtol=1e-3)
        np.testing.assert_allclose(got["a_c_max_g"], acc / 9.81, rtol=1e-3)
        if system == "fixed":
            assert np.all(np.isnan(got["u2_max"])) and np.all(np.isnan(got["u2_norm"]))
        else:
            np.testing.assert_allclose(got["u2_max"], u2, rtol=1e-3)
    # The dashed line of Figs. 8-9: the peak of the isolated frame's |a_c / a|.
    fine = np.linspace(2.0, 4.5, 2501)
    acc, _ = _exact(S1, d, "isolated", fine, 1.0)
    assert abs(float(ds["isolated_resonance"]) - fine[np.argmax(acc)]) < 2e-3
    assert ds.attrs["isolated_resonance"] == float(ds["isolated_resonance"])
    assert float(ds["isolated_resonance"]) == pytest.approx(2 * np.pi / 2.0, rel=0.03)
    # Too short a settle time leaves the transient near resonance: flagged.
    with pytest.warns(RuntimeWarning, match="did not settle"):
        short = frequency_response(S1, d, w, systems=("isolated",), settle_time=3.0)
    assert short["unsettled"].values[0, 1] and not short["failed"].any()


def test_sweeps_on_hysteretic_case():
    """Hardening HMDI of Fig. 8: up/down sweeps run and stay finite; the first
    point of each sweep starts from rest, so it equals the independent run."""
    d = tj.Design(T_h=1.5, eta_h=0.2, eta_I=0.3, u_y=0.3, beta=-0.5)
    w = np.array([2.8, 3.1, 3.4])
    kw = dict(systems=("hmdi",), settle_time=5.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # unsettled after 5 s is fine
        up = frequency_response(S1, d, w, sweep="up", **kw)
        down = frequency_response(S1, d, w, sweep="down", **kw)
        none = frequency_response(S1, d, w, sweep="none", **kw)
    for ds in (up, down, none):
        assert not ds["failed"].any()
        assert np.all(np.isfinite(ds["a_c_max"])) and np.all(np.isfinite(ds["u_h_max"]))
    a = lambda ds: ds["a_c_max"].values[0]
    assert rel(a(up)[0], a(none)[0]) < 1e-12
    assert rel(a(down)[-1], a(none)[-1]) < 1e-12
    # Later points start from the previous state, which changes the transient.
    assert abs(a(up)[1] - a(none)[1]) > 0 or abs(a(down)[1] - a(none)[1]) > 0


@pytest.mark.wrong_types
@pytest.mark.parametrize(
    "bad, message",
    [
        (dict(omegas=[-1.0, 2.0]), r"omegas\[0\] = -1\.0"),
        (dict(omegas=[2.0, 1.0]), "strictly increasing"),
        (dict(omegas=[]), "non-empty"),
        (dict(sweep="sideways"), "sweep = 'sideways'"),
        (dict(systems=("tmd",)), "systems"),
        (dict(a=0.0), "a = 0.0"),
        (dict(h_max=-1.0), "h_max"),
    ],
)
def test_bad_frequency_inputs(bad, message):
    args = {"omegas": [2.0, 3.0], **bad}
    with pytest.raises(tj.ParameterError, match=message):
        frequency_response(S1, tj.Design(), args.pop("omegas"), **args)
