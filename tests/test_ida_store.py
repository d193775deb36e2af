"""IDA through the chunked Zarr result store: an interrupted run resumes from the
completed-chunk mask, a rerun with other arguments is refused, a complete `out`
is read back, a `.nc` out streams through a partial store, two processes
(jax.distributed on 127.0.0.1) give the one-process result bit for bit, and the
CLI's `--out IDA.zarr` and distributed flags."""

import json
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr
import zarr
from _distributed_driver import digest, ida_case
from conftest import count_chunk_calls
from test_distributed import DRIVER, env, finish, free_port, start_all

import tunnel_jax as tj


# 2 records x 3 levels x 2 x 2 designs = 24 points in 6 chunks of 4
ARGS, KW = ida_case()
LEVELS = ARGS[3]


@pytest.fixture(scope="module")
def base():
    return tj.ida(*ARGS, **KW, progress=False)


def counting(request):
    """The sizes of the IDA's chunk calls."""
    return count_chunk_calls(request, lambda config: config[:1] == ("records",))


def same(a, b):
    assert set(a.data_vars) == set(b.data_vars)
    for k in a.data_vars:
        assert np.array_equal(a[k].values, b[k].values, equal_nan=True), k


class _Stop(Exception):
    pass


def stop_after(n_points):
    def progress(done, total):
        if done >= n_points:
            raise _Stop

    return progress


def test_interrupted_ida_resumes_from_the_chunk_mask(base, tmp_path, request):
    out = tmp_path / "ida.zarr"
    calls = counting(request)
    with pytest.raises(_Stop):
        tj.ida(*ARGS, **KW, out=out, progress=stop_after(8))
    mask = zarr.open_group(str(out / "points"))["chunk_done"][:]
    # pipelined writes: chunk 3 was dispatched before chunk 2 was written (and the
    # interruption came), so it ran but is not marked done
    assert calls == [4, 4, 4] and mask.tolist() == [True] * 2 + [False] * 4
    calls.clear()
    seen = []
    ds = tj.ida(*ARGS, **KW, out=out, progress=lambda d, t: seen.append(d))
    assert calls == [4] * 4  # the two finished chunks are not rerun
    assert seen == [8, 12, 16, 20, 24]
    same(ds, base)
    assert not (out / "points").exists()
    with xr.open_zarr(out, consolidated=False) as on_disk:
        same(on_disk.load(), base)
        assert on_disk.attrs["tunnel_jax_store"] == "complete"
        assert list(on_disk["record_sha256"].values) == [r.sha256() for r in ARGS[2]]
    calls.clear()
    again = tj.ida(*ARGS, **KW, out=out, progress=False)
    assert calls == []  # read back, not recomputed
    same(again, base)
    assert again.attrs["fingerprint"] == ds.attrs["fingerprint"]


@pytest.mark.parametrize("complete", [False, True])
def test_rerun_with_other_arguments_is_refused(tmp_path, complete, request):
    """Refused, naming what differs, whether the store is interrupted or
    complete; the store is left as it was."""
    out = tmp_path / "ida.zarr"
    if complete:
        tj.ida(*ARGS, **KW, out=out, progress=False)
    else:
        with pytest.raises(_Stop):
            tj.ida(*ARGS, **KW, out=out, progress=stop_after(4))
    calls = counting(request)
    s, d, recs, _ = ARGS
    with pytest.raises(tj.ParameterError, match=r"differ in: levels\)"):
        tj.ida(s, d, recs, [0.05, 0.1, 0.3], **KW, out=out, progress=False)
    other = [recs[0], tj.Record(0.5 * recs[1].accel, recs[1].dt, name="long")]
    with pytest.raises(tj.ParameterError, match=r"differ in: record_sha256\)"):
        tj.ida(s, d, other, LEVELS, **KW, out=out, progress=False)
    with pytest.raises(tj.ParameterError, match=r"differ in: design.eta_I, designs\)"):
        tj.ida(
            s,
            d,
            recs,
            LEVELS,
            designs=[("T_h", [1.5, 2.5])],
            chunk_size=4,
            out=out,
            progress=False,
        )
    with pytest.raises(tj.ParameterError, match=r"differ in: im, im_period\)"):
        tj.ida(s, d, recs, LEVELS, **KW, im="pga", out=out, progress=False)
    assert calls == []
    state = zarr.open_group(str(out), mode="r").attrs["tunnel_jax_store"]
    assert state == ("complete" if complete else "running")


def test_netcdf_out_streams_through_a_partial_store(base, tmp_path):
    out = tmp_path / "ida.nc"
    with pytest.raises(_Stop):
        tj.ida(*ARGS, **KW, out=out, progress=stop_after(4))
    assert (tmp_path / "ida.nc.partial.zarr").is_dir() and not out.exists()
    ds = tj.ida(*ARGS, **KW, out=out, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ida.nc"]
    same(ds, base)
    same(tj.runner.read_netcdf(out), base)
    with pytest.raises(tj.ParameterError, match=r"differ in: levels\)"):
        tj.ida(*ARGS[:3], [0.1, 0.2], **KW, out=out, progress=False)


def test_two_processes_match_one_process(base, tmp_path):
    """Two processes (one device each) on one IDA store: process 0 writes the
    result, process 1 returns it read back; both equal the one-process IDA bit
    for bit."""
    out = tmp_path / "two.zarr"
    port = free_port()
    outs = finish(
        start_all(
            lambda i: [
                sys.executable,
                str(DRIVER),
                str(out),
                f"127.0.0.1:{port}",
                "2",
                str(i),
                "0",
                "ida",
            ]
        )
    )
    res = [json.loads(o.strip().splitlines()[-1]) for o in outs]
    assert [r["digest"] for r in res] == [digest(base)] * 2, res
    with xr.open_zarr(out, consolidated=False) as ds:
        same(ds.load(), base)
    assert not (out / "points").exists()


def test_cli_ida_to_a_zarr_store(tmp_path):
    """`tunnel-jax ida --out ida.zarr`, read back by `fragility`; several
    processes without --out are refused."""
    rec = tj.synthetic_record(seed=0)
    a = np.asarray(rec.accel)
    d = tmp_path / "recs"
    d.mkdir()
    for name, x in (("a.csv", a[:300]), ("b.csv", 0.7 * a[150:550])):
        t = np.arange(x.size) * float(rec.dt)
        np.savetxt(d / name, np.c_[t, x], delimiter=",")
    out = tmp_path / "ida.zarr"
    cmd = [
        sys.executable,
        "-m",
        "tunnel_jax.cli",
        "ida",
        "--records-dir",
        str(d),
        "--units",
        "m/s2",
        "--levels",
        "0.05,0.1,0.2",
        "--chunk-size",
        "2",
        "--json",
    ]
    run = subprocess.run(
        [*cmd, "--out", str(out)],
        env=env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    summary = json.loads(run.stdout)
    assert summary["records"] == 2 and summary["n_failed"] == 0
    assert "Zarr store" in run.stderr
    with xr.open_zarr(out, consolidated=False) as ds:
        assert ds["a_c_max_g"].shape == (2, 3)
        assert ds.attrs["study"] == "ida"
    frag = subprocess.run(
        [
            sys.executable,
            "-m",
            "tunnel_jax.cli",
            "fragility",
            str(out),
            "--limit",
            "a_c_max_g=0.1",
            "--json",
        ],
        env=env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert frag.returncode == 0, frag.stderr[-3000:]
    assert json.loads(frag.stdout)["file"] == str(out)
    refused = subprocess.run(
        [
            *cmd,
            "--coordinator",
            "127.0.0.1:1",
            "--num-processes",
            "2",
            "--process-id",
            "0",
        ],
        env=env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert refused.returncode == 2
    assert "--num-processes 2" in refused.stderr and "give --out" in refused.stderr
