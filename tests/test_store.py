"""The chunked Zarr result store: region writes, the completed-chunk mask,
resume, refusal of other arguments, netCDF through the store, suites."""

import numpy as np
import pytest
from conftest import count_chunk_calls, is_hmdi_map, require_module

import tunnel_jax as tj
from tunnel_jax.runner import ZarrStore, _runner, initialize


X = ("T_h", np.linspace(0.5, 3.0, 4))
Y = ("eta_I", np.linspace(0.0, 0.5, 3))  # 12 points: 3 chunks of 4
S, D = tj.Structure(), tj.Design()


@pytest.fixture(scope="module", autouse=True)
def _zarr():
    require_module("zarr", 'pip install ".[test]" (zarr is a dependency)')


@pytest.fixture(scope="module")
def rec():
    return tj.synthetic_record().window(3.0)


@pytest.fixture(scope="module")
def base(rec):
    return tj.performance_map(S, D, rec, X, Y, chunk_size=4, progress=False)


def counting(request):
    """The chunk calls of the map (not of its reference systems)."""
    return count_chunk_calls(request, is_hmdi_map)


def same(a, b):
    assert set(a.data_vars) == set(b.data_vars)
    for k in a.data_vars:
        np.testing.assert_array_equal(a[k].values, b[k].values, err_msg=k)


class _Stop(Exception):
    pass


def test_zarr_out_resumes_from_the_chunk_mask(rec, base, tmp_path, request):
    import xarray as xr
    import zarr

    out = tmp_path / "map.zarr"
    calls = counting(request)

    def stop(done, total):
        if done > 0:
            raise _Stop

    with pytest.raises(_Stop):
        tj.performance_map(S, D, rec, X, Y, chunk_size=4, out=out, progress=stop)
    mask = zarr.open_group(str(out / "points"))["chunk_done"][:]
    # The writes are pipelined: chunk 2 was dispatched before chunk 1 was written
    # (and the interruption came), so it was computed but is not marked done.
    assert calls == [4, 4] and mask.tolist() == [True, False, False]
    with pytest.raises(tj.ParameterError, match=r"differ in: y\)"):
        tj.performance_map(
            S, D, rec, X, ("eta_I", Y[1] + 0.01), chunk_size=4, out=out, progress=False
        )
    calls.clear()
    seen = []
    ds = tj.performance_map(
        S, D, rec, X, Y, chunk_size=4, out=out, progress=lambda d, t: seen.append(d)
    )
    assert calls == [4, 4] and seen == [4, 8, 12]  # the first chunk is not rerun
    same(ds, base)
    assert not (out / "points").exists()
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # xarray warns on a store without them
        on_disk = xr.open_zarr(out)  # the finished store's consolidated metadata
    with on_disk:
        same(on_disk.load(), base)
        assert on_disk.attrs["record_sha256"] == rec.sha256()
        assert on_disk.attrs["tunnel_jax_store"] == "complete"
    calls.clear()
    again = tj.performance_map(S, D, rec, X, Y, chunk_size=4, out=out, progress=False)
    assert calls == []  # read back
    same(again, base)
    with pytest.raises(tj.ParameterError, match="different arguments.*record_sha256"):
        tj.performance_map(S, D, rec.scaled(0.5), X, Y, out=out, progress=False)


def test_a_chunk_writes_only_its_own_region(tmp_path):
    store = ZarrStore(tmp_path / "s.zarr", {"a": 1})
    layout = {"v": ((), np.float64), "w": ((2,), np.float32), "failed": ((), bool)}
    order = np.arange(10)[::-1]  # run order: the grid reversed
    assert store.prepare(10, 4, layout, order) == 4
    res = {
        "v": np.arange(4.0),
        "w": np.ones((4, 2), np.float32),
        "failed": np.arange(4) == 0,
    }
    store.write_chunk(1, res)
    for k in ("float64", "float32", "bool"):  # the outputs packed by dtype
        files = sorted(
            p.name for p in (tmp_path / "s.zarr" / "points" / k / "c" / "1").iterdir()
        )
        assert files == ["0"], (k, files)  # zarr chunk (1, 0) only (a chunk equal
        # to the fill value everywhere would not be written at all)
        assert not (tmp_path / "s.zarr" / "points" / k / "c" / "0").exists()
    assert store.done_chunks().tolist() == [False, True, False]
    got = store.gather()
    assert got["done"].tolist() == [False] * 2 + [True] * 4 + [False] * 4
    np.testing.assert_array_equal(got["v"][[5, 4, 3, 2]], np.arange(4.0))
    np.testing.assert_array_equal(got["w"][[5, 4, 3, 2]], np.ones((4, 2), np.float32))
    assert got["w"].shape == (10, 2) and got["w"].dtype == np.float32
    assert got["failed"][[5, 4, 3, 2]].tolist() == [True, False, False, False]
    assert np.isnan(got["v"][[0, 1, 6, 7, 8, 9]]).all()
    # A half-made store (no marker) is made afresh; a foreign folder is refused.
    again = ZarrStore(tmp_path / "s.zarr", {"a": 1})
    assert again.prepare(10, 8, layout, order) == 4  # keeps its own chunks
    assert again.done_chunks().tolist() == [False, True, False]
    foreign = tmp_path / "other.zarr"
    foreign.mkdir()
    (foreign / "data.txt").write_text("x")
    with pytest.raises(tj.ParameterError, match="not a tunnel_jax result store"):
        ZarrStore(foreign, {"a": 1}).prepare(10, 4, layout, order)


def test_a_chunk_whose_region_write_fails_stays_not_done(tmp_path, monkeypatch):
    """The flag is written after the regions: a write that fails (injected in zarr's
    own array write) leaves the chunk to be computed again on resume."""
    import zarr

    layout = {"v": ((), np.float64), "w": ((2,), np.float32), "failed": ((), bool)}
    res = {
        "v": np.arange(4.0),
        "w": np.ones((4, 2), np.float32),
        "failed": np.zeros(4, bool),
    }
    store = ZarrStore(tmp_path / "s.zarr", {"a": 1})
    store.prepare(10, 4, layout, np.arange(10))
    real = zarr.AsyncArray.setitem

    async def failing(self, selection, value, **kw):
        if self.dtype == np.float32:  # the float64 region is written, this one not
            raise OSError("no space left on device (injected)")
        return await real(self, selection, value, **kw)

    monkeypatch.setattr(zarr.AsyncArray, "setitem", failing)
    with pytest.raises(OSError, match="injected"):
        store.write_chunk(1, res)
    # a result missing an output fails before any region is written
    with pytest.raises(KeyError):
        store.write_chunk(2, {"v": res["v"], "failed": res["failed"]})
    monkeypatch.undo()
    assert store.done_chunks().tolist() == [False, False, False]
    again = ZarrStore(tmp_path / "s.zarr", {"a": 1})  # the rerun
    assert again.prepare(10, 4, layout, np.arange(10)) == 4
    assert again.done_chunks().tolist() == [False, False, False]
    again.write_chunk(1, res)
    assert again.done_chunks().tolist() == [False, True, False]
    np.testing.assert_array_equal(again.gather()["w"][4:8], res["w"])


def test_netcdf_out_streams_through_a_partial_store(rec, base, tmp_path):
    out = tmp_path / "map.nc"

    def stop(done, total):
        if done > 0:
            raise _Stop

    with pytest.raises(_Stop):
        tj.performance_map(S, D, rec, X, Y, chunk_size=4, out=out, progress=stop)
    assert (tmp_path / "map.nc.partial.zarr").is_dir() and not out.exists()
    ds = tj.performance_map(S, D, rec, X, Y, chunk_size=4, out=out, progress=False)
    assert out.exists() and not (tmp_path / "map.nc.partial.zarr").exists()
    same(ds, base)
    same(tj.runner.read_netcdf(out), base)


def test_suite_to_a_zarr_store(rec, tmp_path):
    recs = [rec, tj.Record(rec.accel * 0.5, rec.dt, name="half")]
    mem = tj.performance_map_suite(S, D, recs, X, Y, chunk_size=4, progress=False)
    out = tmp_path / "suite.zarr"
    ds = tj.performance_map_suite(
        S, D, recs, X, Y, chunk_size=4, out=out, progress=False
    )
    for k in ("a_c_max_g", "a_c_max_g_max_over_records", "failed_any_record"):
        np.testing.assert_array_equal(ds[k].values, mem[k].values)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["suite.zarr"]
    again = tj.performance_map_suite(
        S, D, recs, X, Y, chunk_size=4, out=out, progress=False
    )
    np.testing.assert_array_equal(again["u2_norm"].values, mem["u2_norm"].values)


def test_initialize_is_a_no_op_for_one_process(monkeypatch):
    for var in ("SLURM_NTASKS", "SLURM_STEP_NUM_TASKS", "OMPI_COMM_WORLD_SIZE"):
        monkeypatch.delenv(var, raising=False)
    assert initialize() is False
    assert initialize(None, 1, 0) is False
    with pytest.raises(tj.ParameterError, match="together"):
        initialize("127.0.0.1:1234", 2, None)
    with pytest.raises(tj.ParameterError, match="not in 0 .. 1"):
        initialize("127.0.0.1:1234", 2, 5)


def test_cli_map_has_the_distributed_flags():
    from tunnel_jax.cli import build_parser

    args = build_parser().parse_args(
        [
            "map",
            "--record",
            "r.csv",
            "--x",
            "T_h=1:2:3",
            "--y",
            "eta_I=0:0.5:3",
            "--out",
            "m.zarr",
            "--coordinator",
            "10.0.0.1:1234",
            "--num-processes",
            "4",
            "--process-id",
            "3",
        ]
    )
    assert (args.coordinator, args.num_processes, args.process_id) == (
        "10.0.0.1:1234",
        4,
        3,
    )


def test_run_batch_with_a_store_and_shared_arguments(tmp_path):
    """The store path of `run_batch` takes the same arguments as the in-memory
    one (here `shared` and `order`) and returns the same flat results."""
    import jax.numpy as jnp

    def point(x, scale):
        return {"y": x * scale, "failed": x < 0}

    vals = (np.linspace(0.0, 1.0, 10),)
    kw = dict(
        shared=(jnp.asarray(3.0),),
        chunk_size=4,
        progress=False,
        order=np.arange(10)[::-1],
    )
    mem = _runner.run_batch(point, vals, **kw)
    got = _runner.run_batch(point, vals, store=ZarrStore(tmp_path / "b.zarr", {}), **kw)
    np.testing.assert_array_equal(got["y"], mem["y"])
    assert got["done"].all()
