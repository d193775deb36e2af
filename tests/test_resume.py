"""Resuming interrupted maps: a corrupt partial store or an old `.partial.npz`
sidecar is refused with a clear message, an interrupted suite resumes to the
uninterrupted result, and the CLI's `map --out X.nc`, killed (SIGKILL) once its
partial store exists, resumes on rerun.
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
from tunnel_jax.model._peak_table import PEAK_VARIABLES
from tunnel_jax.runner import read_netcdf


S2 = tj.Structure.content("c2")
D = tj.Design(u_y=0.05)
X = ("T_h", np.array([1.0, 1.6, 2.2]))
Y = ("eta_I", np.array([0.0, 0.2, 0.4]))
PEAK_VARS = PEAK_VARIABLES  # the one peak table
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


# ----------------------------------------------------- corrupt partial results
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


@pytest.mark.parametrize("content", [b"", b"PK\x03\x04 an old npz sidecar"])
def test_a_legacy_npz_sidecar_is_refused_with_what_to_do(rec, tmp_path, content):
    """An interrupted study of an older version (`<out>.partial.npz`) is not read:
    the message names the file, says why and what to do, and doing it works."""
    out = tmp_path / "map.nc"
    legacy = out.with_name(out.name + ".partial.npz")
    legacy.write_bytes(content)
    with pytest.raises(tj.ParameterError) as e:
        performance_map(S2, D, rec, X, Y, chunk_size=4, out=out, progress=False)
    msg = str(e.value)
    assert str(legacy) in msg, msg  # names the file
    assert "no longer reads" in msg and ".partial.zarr" in msg, msg  # says why
    assert "Delete it" in msg, msg  # and what to do
    assert not out.exists() and legacy.exists()  # nothing written or removed
    legacy.unlink()
    ds = performance_map(S2, D, rec, X, Y, chunk_size=4, out=out, progress=False)
    assert out.exists() and not ds["failed"].any()


# ------------------------------------------------------------- suites
def test_resumed_suite_equals_uninterrupted(rec, tmp_path):
    recs = [rec, rec.scaled(0.5)]
    full = performance_map_suite(S2, D, recs, X, Y, chunk_size=4, progress=False)
    out = tmp_path / "suite.nc"
    # 2 records x 9 points in chunks of 4: 5 chunks in one store; stop after the
    # 3rd chunk.
    with pytest.raises(_Interrupt):
        performance_map_suite(
            S2, D, recs, X, Y, chunk_size=4, out=out, progress=_stop_after(3)
        )
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["suite.nc.partial.zarr"]
    resumed = performance_map_suite(
        S2, D, recs, X, Y, chunk_size=4, out=out, progress=False
    )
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
    argv = [
        "map",
        "--record",
        str(path),
        "--dt",
        "0.01",
        "--units",
        "cm/s2",
        "--x",
        "T_h=1.0:2.2:3",
        "--y",
        "eta_I=0:0.4:3",
        "--set",
        "u_y=0.05",
        "--chunk-size",
        "2",
        "--no-progress",
        "--out",
        str(out),
    ]
    env = dict(os.environ, JAX_PLATFORMS="cpu", TUNNEL_JAX_CACHE_DIR="off")
    env["PYTHONPATH"] = os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", _SLOW_CLI, *argv],
        env=env,
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        t0 = time.monotonic()
        while not list(partial.glob("**/chunk_done/**/c*")):
            assert proc.poll() is None, proc.communicate()[1].decode()[-3000:]
            assert time.monotonic() - t0 < 300, "no partial store after 300 s"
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

    done = np.asarray(
        zarr.open_group(str(partial / "points"), mode="r")["chunk_done"][:]
    )
    assert 0 < done.sum() < done.size  # really interrupted in the middle
    # Rerun the plain CLI: it resumes and finishes.
    again = subprocess.run(
        [sys.executable, "-m", "tunnel_jax.cli", *argv],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert again.returncode == 0, again.stderr[-3000:]
    assert out.exists() and not partial.exists()
    got = read_netcdf(out)
    # ... and equals an uninterrupted run of the same map.
    r = tj.read_record(path, fmt="one-column", dt=0.01, units="cm/s2")
    ref = performance_map(
        S2,
        D,
        r,
        ("T_h", np.linspace(1.0, 2.2, 3)),
        ("eta_I", np.linspace(0.0, 0.4, 3)),
        chunk_size=2,
        progress=False,
    )
    np.testing.assert_allclose(got["T_h"], ref["T_h"], rtol=1e-15)
    np.testing.assert_allclose(got["eta_I"], ref["eta_I"], rtol=1e-15)
    for k in (*PEAK_VARS, "ref_fixed_a_c_max_g", "ref_isolated_u2_norm"):
        np.testing.assert_allclose(got[k], ref[k], rtol=1e-12, atol=0, err_msg=k)
    assert not got["failed"].any()
