"""Maps over several processes (jax.distributed on 127.0.0.1): bit-identical to
one process, and resumable after a process is killed."""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import require_module

import tunnel_jax as tj


HERE = Path(__file__).resolve().parent
REPO = HERE.parent
DRIVER = HERE / "_distributed_driver.py"


@pytest.fixture(scope="module", autouse=True)
def _zarr():
    require_module("zarr", 'pip install ".[test]" (zarr is a dependency)')


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def env(devices: int | None = 1) -> dict:
    e = {
        **os.environ,
        "PYTHONPATH": f"{REPO}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
    }
    if devices is None:
        e.pop("XLA_FLAGS", None)
    else:  # one host device per process: the processes share this machine's cores
        e["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={devices}"
    return e


def start_all(cmd_of, n=2, **kw):
    """Start `n` processes, `cmd_of(i)` each; own process groups to kill them."""
    return [
        subprocess.Popen(
            cmd_of(i),
            env=env(),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
            **kw,
        )
        for i in range(n)
    ]


def finish(procs, timeout=120):
    outs = []
    for p in procs:
        try:
            out, err = p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            kill(procs)
            raise
        assert p.returncode == 0, err[-3000:]
        outs.append(out)
    return outs


def kill(procs):
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)  # jax traps SIGTERM (preemption)
    for p in procs:
        p.wait()


def open_map(path):
    import xarray as xr

    with xr.open_zarr(path, consolidated=False) as ds:
        return ds.load()


def assert_same_map(a, b):
    assert set(a.data_vars) == set(b.data_vars)
    for k in a.data_vars:
        np.testing.assert_array_equal(a[k].values, b[k].values, err_msg=k)


def test_two_processes_match_one_process(tmp_path):
    """`tunnel-jax map ... --out m.zarr --coordinator 127.0.0.1:PORT
    --num-processes 2 --process-id I` gives the map of the single-process run
    of the same command, bit for bit."""
    rec = tj.synthetic_record().window(3.0)
    a = np.asarray(rec.accel)
    csv = tmp_path / "rec.csv"
    np.savetxt(csv, np.c_[np.arange(a.size) * float(rec.dt), a], delimiter=",")
    cmd = [
        sys.executable,
        "-m",
        "tunnel_jax.cli",
        "map",
        "--record",
        str(csv),
        "--x",
        "T_h=0.5:3.0:6",
        "--y",
        "eta_I=0:0.5:5",
        "--chunk-size",
        "4",
        "--json",
    ]
    # One device per process in both runs: a device computes the same chunk shape,
    # so the numbers can agree bit for bit.
    single = subprocess.run(
        [*cmd, "--out", str(tmp_path / "one.zarr")],
        env=env(devices=1),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert single.returncode == 0, single.stderr[-3000:]
    port = free_port()
    two = tmp_path / "two.zarr"
    outs = finish(
        start_all(
            lambda i: [
                *cmd,
                "--out",
                str(two),
                "--coordinator",
                f"127.0.0.1:{port}",
                "--num-processes",
                "2",
                "--process-id",
                str(i),
            ]
        )
    )
    assert json.loads(outs[0]) == json.loads(single.stdout)
    assert json.loads(outs[1]) == json.loads(single.stdout)
    one, both = open_map(tmp_path / "one.zarr"), open_map(two)
    assert_same_map(one, both)
    assert both.attrs["fingerprint"] == one.attrs["fingerprint"]
    assert not (two / "points").exists()  # the chunk regions are gone when done


def test_killed_process_resumes(tmp_path):
    """Kill one process mid-run (then the other: jax would stop it when its
    peer's heartbeat stops, after 100 s); rerunning both resumes: the chunks
    that finished are not run again, and the map equals a one-process map."""
    import zarr

    out = tmp_path / "m.zarr"

    def run(slow):
        port = free_port()
        return start_all(
            lambda i: [
                sys.executable,
                str(DRIVER),
                str(out),
                f"127.0.0.1:{port}",
                "2",
                str(i),
                slow,
            ]
        )

    procs = run("0.5")  # slow chunks, so that the kill lands mid-run
    try:
        t0 = time.time()
        done = np.zeros(0, bool)
        while time.time() - t0 < 90:
            if (out / "points" / "chunk_done" / "zarr.json").exists():
                done = np.asarray(zarr.open_group(str(out / "points"))["chunk_done"][:])
                if done.sum() >= 4:
                    break
            time.sleep(0.1)
        os.killpg(procs[1].pid, signal.SIGKILL)
    finally:
        kill(procs)
    done = np.asarray(zarr.open_group(str(out / "points"))["chunk_done"][:])
    assert 0 < done.sum() < done.size, done
    before = int(done.sum()) * 4  # 48 points in 12 chunks of 4
    outs = finish(run("0"))
    resumed = [json.loads(o.strip().splitlines()[-1]) for o in outs]
    assert all(r["resumed_from"] >= before for r in resumed), (before, resumed)
    from _distributed_driver import AXES

    ref = tj.performance_map(
        tj.Structure(),
        tj.Design(),
        tj.synthetic_record().window(3.0),
        *AXES,
        chunk_size=4,
        progress=False,
    )
    got = open_map(out)
    for k in ref.data_vars:
        np.testing.assert_array_equal(got[k].values, ref[k].values, err_msg=k)
