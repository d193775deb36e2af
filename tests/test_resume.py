"""Resuming interrupted maps: a truncated or corrupt sidecar is refused with a
clear message, an interrupted suite resumes to the uninterrupted result, and the
CLI's `map --out X.nc`, killed (SIGKILL) once its sidecar exists, resumes on rerun.
"""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import tunnel_jax as tj
from tunnel_jax import performance_map, performance_map_suite
from tunnel_jax.runner import read_netcdf


S2 = tj.Structure.content("c2")
D = tj.Design(u_y=0.05)
X = ("T_h", np.array([1.0, 1.6, 2.2]))
Y = ("eta_I", np.array([0.0, 0.2, 0.4]))
PEAK_VARS = ("a_c_max_g", "u2_norm", "stroke_max", "u_h_max", "a_c_max", "u2_max")
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def rec():
    return tj.synthetic_record(duration=3.0, seed=2)


class _Interrupt(Exception):
    pass


def _stop_after(n_calls_with_progress):
    """A progress callback that raises once `n` chunks have finished (over every
    map it is handed to)."""
    seen = []

    def stop(done, total):
        if done > 0:
            seen.append(done)
            if len(seen) >= n_calls_with_progress:
                raise _Interrupt

    return stop


def _interrupted_map(rec, out):
    with pytest.raises(_Interrupt):
        performance_map(
            S2, D, rec, X, Y, chunk_size=4, out=out, progress=_stop_after(1)
        )
    partial = out.with_name(out.name + ".partial.zarr")
    assert partial.exists() and not out.exists()
    return partial


# ------------------------------------------------------- corrupt sidecars
@pytest.fixture(scope="module")
def sidecar_bytes(rec, tmp_path_factory):
    """A legacy `.partial.npz` sidecar of this map with its first chunk done, as
    the runner's `Sidecar` writes it (such a file still resumes)."""
    from tunnel_jax.runner import Sidecar
    from tunnel_jax.studies._maps import _MapPlan

    out = tmp_path_factory.mktemp("side") / "map.nc"
    plan = _MapPlan(S2, D, rec, X, Y, system="hmdi", substeps=1, chunk_size=4,
                    out=out, progress=False, shard=None, max_points=100)  # fmt: skip
    done = np.zeros(9, bool)
    done[:4] = True
    buffers = {"done": done, "failed": np.zeros(9, bool)}
    buffers.update({k: np.where(done, 0.1, np.nan) for k in PEAK_VARS})
    side = Sidecar(out, plan.fingerprint)
    side.save(buffers)
    return side.path.read_bytes()


def test_corrupt_partial_store_is_refused_clearly(rec, tmp_path):
    """The store a `.nc` map streams through, damaged after an interruption."""
    out = tmp_path / "map.nc"
    partial = _interrupted_map(rec, out)
    for mask in partial.rglob("chunk_done"):
        for f in [p for p in mask.rglob("*") if p.is_file()]:
            f.write_bytes(b"garbage")
    with pytest.raises(tj.ParameterError) as e:
        performance_map(S2, D, rec, X, Y, chunk_size=4, out=out, progress=False)
    msg = str(e.value)
    assert str(partial) in msg and "Delete it to start the study afresh" in msg, msg
    assert not out.exists()


@pytest.mark.parametrize("damage", ["truncated", "garbage", "empty", "no-fingerprint"])
def test_corrupt_sidecar_is_refused_clearly(rec, sidecar_bytes, tmp_path, damage):
    out = tmp_path / "map.nc"
    partial = out.with_name(out.name + ".partial.npz")
    if damage == "truncated":  # cut off mid-write
        partial.write_bytes(sidecar_bytes[: len(sidecar_bytes) // 2])
    elif damage == "garbage":
        partial.write_bytes(b"not a zip file at all" * 10)
    elif damage == "empty":
        partial.write_bytes(b"")
    else:  # a readable npz that is not a tunnel_jax sidecar
        with partial.open("wb") as f:
            np.savez(f, done=np.zeros(9, bool))
    with pytest.raises(tj.ParameterError) as e:
        performance_map(S2, D, rec, X, Y, chunk_size=4, out=out, progress=False)
    msg = str(e.value)
    assert str(partial) in msg, msg  # names the file
    assert "not a readable resume file" in msg, msg  # says what is wrong
    assert "Delete it to start the study afresh" in msg, msg  # and what to do
    assert not out.exists()  # nothing written over a corrupt sidecar
    if damage == "truncated":  # following the advice works: it starts afresh
        partial.unlink()
        ds = performance_map(S2, D, rec, X, Y, chunk_size=4, out=out, progress=False)
        assert out.exists() and not partial.exists() and not ds["failed"].any()


def test_sidecar_without_done_mask_is_refused(rec, sidecar_bytes, tmp_path):
    out = tmp_path / "map.nc"
    partial = out.with_name(out.name + ".partial.npz")
    partial.write_bytes(sidecar_bytes)
    with np.load(partial) as z:
        kept = {k: z[k] for k in z.files if k != "done"}
    with partial.open("wb") as f:
        np.savez(f, **kept)
    with pytest.raises(tj.ParameterError, match="has no 'done' mask") as e:
        performance_map(S2, D, rec, X, Y, chunk_size=4, out=out, progress=False)
    assert str(partial) in str(e.value) and "Delete it" in str(e.value)


# ------------------------------------------------------------- suites
def test_resumed_suite_equals_uninterrupted(rec, tmp_path):
    recs = [rec, rec.scaled(0.5)]
    full = performance_map_suite(S2, D, recs, X, Y, chunk_size=4, progress=False)
    out = tmp_path / "suite.nc"
    # 2 records x 9 points in chunks of 4: 5 chunks in one store; stop after the
    # 3rd chunk.
    with pytest.raises(_Interrupt):
        performance_map_suite(S2, D, recs, X, Y, chunk_size=4, out=out,
                              progress=_stop_after(3))  # fmt: skip
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["suite.nc.partial.zarr"]
    resumed = performance_map_suite(S2, D, recs, X, Y, chunk_size=4, out=out,
                                    progress=False)  # fmt: skip
    assert sorted(p.name for p in tmp_path.iterdir()) == ["suite.nc"]
    on_disk = read_netcdf(out)
    names = [k for k in full.data_vars if full[k].dtype.kind in "fb"]
    assert {f"{k}_max_over_records" for k in PEAK_VARS} <= set(names)
    for k in names:
        np.testing.assert_allclose(resumed[k], full[k], rtol=1e-12, atol=0, err_msg=k)
        np.testing.assert_array_equal(on_disk[k], resumed[k], err_msg=k)
    np.testing.assert_array_equal(resumed["n_records_ok"], full["n_records_ok"])


# --------------------------------------------------------------- the CLI
# The CLI itself, slowed down after its first checkpoint so that the kill lands in
# the middle of the map (a fast machine would otherwise finish first).
_SLOW_CLI = textwrap.dedent(
    """
    import sys, time
    from tunnel_jax.runner import _zarr
    write = _zarr.ZarrStore.write_chunk
    def slow_write(self, c, results):
        write(self, c, results)
        time.sleep(120)
    _zarr.ZarrStore.write_chunk = slow_write
    from tunnel_jax.cli import main
    sys.exit(main(sys.argv[1:]))
    """
)


def test_cli_map_resumes_after_sigkill(rec, tmp_path):
    path = tmp_path / "syn.txt"
    np.savetxt(path, np.asarray(rec.accel) * 100.0)
    out = tmp_path / "map.nc"
    partial = tmp_path / "map.nc.partial.zarr"
    argv = ["map", "--record", str(path), "--dt", "0.01", "--units", "cm/s2",
            "--x", "T_h=1.0:2.2:3", "--y", "eta_I=0:0.4:3", "--set", "u_y=0.05",
            "--chunk-size", "2", "--no-progress", "--out", str(out)]  # fmt: skip
    env = dict(os.environ, JAX_PLATFORMS="cpu", TUNNEL_JAX_CACHE_DIR="off")
    env["PYTHONPATH"] = os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]
    )
    proc = subprocess.Popen([sys.executable, "-c", _SLOW_CLI, *argv], env=env,
                            cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)  # fmt: skip
    try:
        t0 = time.monotonic()
        while not list(partial.glob("**/chunk_done/**/c*")):
            assert proc.poll() is None, proc.communicate()[1].decode()[-3000:]
            assert time.monotonic() - t0 < 300, "no sidecar after 300 s"
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert partial.exists() and not out.exists()
    import zarr

    done = np.asarray(zarr.open_group(str(partial / "points"), mode="r")
                      ["chunk_done"][:])  # fmt: skip
    assert 0 < done.sum() < done.size  # really interrupted in the middle
    # Rerun the plain CLI: it resumes and finishes.
    again = subprocess.run([sys.executable, "-m", "tunnel_jax.cli", *argv], env=env,
                           cwd=tmp_path, capture_output=True, text=True,
                           timeout=600)  # fmt: skip
    assert again.returncode == 0, again.stderr[-3000:]
    assert out.exists() and not partial.exists()
    got = read_netcdf(out)
    # ... and equals an uninterrupted run of the same map.
    r = tj.read_record(path, fmt="one-column", dt=0.01, units="cm/s2")
    ref = performance_map(S2, D, r, ("T_h", np.linspace(1.0, 2.2, 3)),
                          ("eta_I", np.linspace(0.0, 0.4, 3)), chunk_size=2,
                          progress=False)  # fmt: skip
    np.testing.assert_allclose(got["T_h"], ref["T_h"], rtol=1e-15)
    np.testing.assert_allclose(got["eta_I"], ref["eta_I"], rtol=1e-15)
    for k in (*PEAK_VARS, "ref_fixed_a_c_max_g", "ref_isolated_u2_norm"):
        np.testing.assert_allclose(got[k], ref[k], rtol=1e-12, atol=0, err_msg=k)
    assert not got["failed"].any()
