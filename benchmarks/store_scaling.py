"""The chunked Zarr result store and maps across processes, measured side by side.

    python benchmarks/store_scaling.py [--n 301] [--ratio-n N] [--layout-n 1001]

1. A `--n` x `--n` Kobe map (T_h 0.5..3.0 s x eta_I 0..0.5) end to end in one
   process on all cores (one host device per core, as the CLI) with
   `out=map.zarr`: the wall time, the time spent in the store (creating it,
   writing every chunk's region and its flag, gathering, the final write) and
   its share, and the process's peak memory (max RSS); and the same map in
   memory (no store) run before and after it in the same process, so that the
   store's cost on the critical path is the difference in wall time (the writes
   overlap the compute of the next chunk; `--no-memory` leaves this out).
2. The store alone on a `--layout-n` x `--layout-n` map's layout, no compute
   (synthetic chunk results in the map's dtypes, 1024 points a chunk): the time
   per chunk and in all, the peak memory, against the old `.partial.npz` sidecar
   rewritten after every chunk (removed from the package; its save, `np.savez` of
   the whole buffers, is re-created here: a few saves timed, then extrapolated to
   every chunk: the output says so).
3. One process on one core (one device, pinned with taskset) against two
   processes of one core each (jax.distributed on 127.0.0.1, pinned to cores 0
   and 1) on the same `--ratio-n` map (default `--n`): the wall times from the
   outside (start to exit, compile included) and the ratio.

On a GPU machine, run part 1 with `--chunk-size` large (e.g. the whole grid) and
part 3 with `--devices-per-process 1` per GPU; the script needs no change.
Prints one JSON object at the end (also written to `--json PATH` if given).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path


HERE = Path(__file__).resolve().parent
REPO = HERE.parent
KOBE = REPO.parent / "shared" / "records" / "kobe_takarazuka_000.slammer_full_cmps2.txt"


def maxrss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KB on Linux


def cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


# --------------------------------------------------------------------- workers
def worker_map(a) -> dict:
    """One process of a map (part 1 and 3), the store's methods timed."""
    import numpy as np

    import tunnel_jax as tj

    tj.configure(host_devices="all", compilation_cache=True, xla_cpu_flags=True)
    from tunnel_jax.runner import _result, _zarr, initialize

    if a.coordinator:
        initialize(a.coordinator, a.num_processes, a.process_id)
    spent = {"s": 0.0, "calls": 0, "by_method_s": {}}

    def timed(f, name):
        def g(*args, **kw):
            t = time.perf_counter()
            try:
                return f(*args, **kw)
            finally:
                dt = time.perf_counter() - t
                spent["s"] += dt
                spent["calls"] += 1
                by = spent["by_method_s"]
                by[name] = by.get(name, 0.0) + dt

        return g

    for name in ("prepare", "write_chunk", "done_chunks", "gather"):
        setattr(_zarr.ZarrStore, name, timed(getattr(_zarr.ZarrStore, name), name))
    _result.write_zarr = timed(_result.write_zarr, "final_write")  # process 0
    rec = tj.Record(np.loadtxt(a.record) * 0.01, 0.01, name="kobe")
    x = ("T_h", np.linspace(0.5, 3.0, a.n))
    y = ("eta_I", np.linspace(0.0, 0.5, a.n))
    import jax

    def one(out):
        t0 = time.perf_counter()
        ds = tj.performance_map(
            tj.Structure(),
            tj.Design(),
            rec,
            x,
            y,
            out=out,
            chunk_size=a.chunk_size,
            progress=False,
        )
        return ds, time.perf_counter() - t0

    memory = {}
    if a.memory_too and jax.process_count() == 1:
        # The same map without a store, before and after (the first compiles):
        # the store's cost on the critical path is the difference in wall time.
        _, memory["first_s"] = one(None)
    ds, wall = one(a.out)
    if memory:
        _, memory["wall_s"] = one(None)
        memory["store_adds_s"] = wall - memory["wall_s"]
        memory["store_adds_share"] = memory["store_adds_s"] / wall

    return {
        "n_points": a.n * a.n,
        "wall_s": wall,
        "store_s": spent["s"],
        "without_store": memory,
        "store_calls": spent["calls"],
        "store_by_method_s": spent["by_method_s"],
        "store_share": spent["s"] / wall,
        "max_rss_mb": maxrss_mb(),
        "cpu_s": cpu_s(),
        "devices": len(jax.local_devices()),
        "process": jax.process_index(),
        "processes": jax.process_count(),
        "min_a_c_max_g": float(ds["min_a_c_max_g"]),
    }


def worker_layout(a) -> dict:
    """The store alone on an n x n map's layout (part 2)."""
    import math

    import numpy as np

    from tunnel_jax.runner import ZarrStore

    n, cs = a.n * a.n, 1024
    layout = {
        k: ((), np.float64)
        for k in ("a_c_max_g", "u2_norm", "stroke_max", "u_h_max", "a_c_max", "u2_max")
    }
    layout["failed"] = ((), np.bool_)
    rng = np.random.default_rng(0)
    chunk = {
        k: (rng.random(cs) if dt == np.float64 else rng.random(cs) < 0.01)
        for k, (_, dt) in layout.items()
    }
    root = Path(a.out)
    store = ZarrStore(root / "layout.zarr", {"bench": n})
    t0 = time.perf_counter()
    store.prepare(n, cs, layout, np.arange(n))
    t_prep = time.perf_counter() - t0
    n_chunks = math.ceil(n / cs)
    t0 = time.perf_counter()
    for c in range(n_chunks):
        store.write_chunk(c, chunk)
    t_write = time.perf_counter() - t0
    t0 = time.perf_counter()
    store.done_chunks()
    t_mask = time.perf_counter() - t0
    t0 = time.perf_counter()
    buffers = store.gather()
    t_gather = time.perf_counter() - t0
    rss_store = maxrss_mb()
    size = sum(
        f.stat().st_size for f in (root / "layout.zarr").rglob("*") if f.is_file()
    )
    # The old sidecar (removed from the package): the whole buffers rewritten to
    # one .npz after every chunk, as its `save` did.
    side = root / "map.nc.partial.npz"
    saves = 3
    t0 = time.perf_counter()
    for _ in range(saves):
        tmp = side.with_name(side.name + ".tmp")
        with open(tmp, "wb") as f:
            np.savez(f, fingerprint=np.array(json.dumps({"bench": n})), **buffers)
        os.replace(tmp, side)
    t_side = (time.perf_counter() - t0) / saves
    return {
        "n_points": n,
        "chunk_size": cs,
        "n_chunks": n_chunks,
        "zarr_prepare_s": t_prep,
        "zarr_write_all_s": t_write,
        "zarr_write_per_chunk_ms": 1e3 * t_write / n_chunks,
        "zarr_read_mask_s": t_mask,
        "zarr_gather_s": t_gather,
        "zarr_bytes": size,
        "max_rss_mb_after_store": rss_store,
        "sidecar_save_s": t_side,
        "sidecar_bytes": side.stat().st_size,
        "sidecar_all_chunks_s_extrapolated": t_side * n_chunks,
        "sidecar_saves_timed": saves,
    }


# ---------------------------------------------------------------- orchestrator
def env(devices: int | None) -> dict:
    e = {
        **os.environ,
        "PYTHONPATH": f"{REPO}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
    }
    flags = [
        t
        for t in e.get("XLA_FLAGS", "").split()
        if "xla_force_host_platform_device_count" not in t
    ]
    if devices is not None:
        flags.append(f"--xla_force_host_platform_device_count={devices}")
    e["XLA_FLAGS"] = " ".join(flags)
    return e


def cmd(mode, out, a, *extra, n=None) -> list[str]:
    c = [
        sys.executable,
        str(Path(__file__).resolve()),
        "--worker",
        mode,
        "--out",
        str(out),
        "--n",
        str(n or a.n),
        "--record",
        str(a.record),
    ]
    if a.chunk_size:
        c += ["--chunk-size", str(a.chunk_size)]
    return c + list(extra)


def last_json(text: str) -> dict:
    return json.loads(text.strip().splitlines()[-1])


def run(c, devices, pin=None):
    c = (
        ["taskset", "-c", pin] if pin is not None and shutil.which("taskset") else []
    ) + c
    t0 = time.perf_counter()
    p = subprocess.run(c, env=env(devices), capture_output=True, text=True)
    if p.returncode:
        raise RuntimeError(p.stderr[-3000:])
    return {**last_json(p.stdout), "outside_s": time.perf_counter() - t0}


def run_two(a, tmp, n):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp / "two.zarr"
    t0 = time.perf_counter()
    procs = []
    for i in range(2):
        c = cmd(
            "map",
            out,
            a,
            "--coordinator",
            f"127.0.0.1:{port}",
            "--num-processes",
            "2",
            "--process-id",
            str(i),
            n=n,
        )
        if shutil.which("taskset"):
            c = ["taskset", "-c", str(i % (os.cpu_count() or 1))] + c
        procs.append(
            subprocess.Popen(
                c,
                env=env(a.devices_per_process),
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
        )
    res = []
    for p in procs:
        o, e = p.communicate()
        if p.returncode:
            raise RuntimeError(e[-3000:])
        res.append(last_json(o))
    return {"outside_s": time.perf_counter() - t0, "processes": res}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, default=301, help="points per axis (part 1)")
    p.add_argument("--ratio-n", type=int, help="points per axis of part 3")
    p.add_argument("--layout-n", type=int, default=1001, help="part 2's grid")
    p.add_argument("--chunk-size", type=int)
    p.add_argument(
        "--no-memory",
        dest="memory_too",
        action="store_false",
        help="part 1 without the same map in memory (no store) run "
        "before and after it for comparison",
    )
    p.add_argument("--devices-per-process", type=int, default=1)
    p.add_argument("--record", default=str(KOBE))
    p.add_argument("--parts", default="1,2,3")
    p.add_argument("--json", help="also write the results here")
    p.add_argument("--worker", help=argparse.SUPPRESS)
    p.add_argument("--out", help=argparse.SUPPRESS)
    p.add_argument("--coordinator", help=argparse.SUPPRESS)
    p.add_argument("--num-processes", type=int, help=argparse.SUPPRESS)
    p.add_argument("--process-id", type=int, help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.worker:
        f = {"map": worker_map, "layout": worker_layout}[a.worker]
        print(json.dumps(f(a)))
        return
    parts = {int(s) for s in a.parts.split(",")}
    results = {
        "cpus": os.cpu_count(),
        "record": Path(a.record).name,
        "load_average_at_start": os.getloadavg(),
    }
    tmp = Path(tempfile.mkdtemp(prefix="store_scaling_"))
    try:
        if 1 in parts:
            print(f"part 1: {a.n}x{a.n} map, one process, all cores ...", flush=True)
            extra = [] if a.memory_too else ["--no-memory"]
            results["part1_one_process_all_cores"] = run(
                cmd("map", tmp / "one.zarr", a, *extra), devices=os.cpu_count()
            )
            print(json.dumps(results["part1_one_process_all_cores"]), flush=True)
        if 2 in parts:
            print(f"part 2: the store alone on a {a.layout_n}^2 layout ...", flush=True)
            lay = tmp / "layout"
            lay.mkdir()
            results["part2_store_alone"] = run(
                cmd("layout", lay, a, n=a.layout_n), devices=1
            )
            print(json.dumps(results["part2_store_alone"]), flush=True)
        if 3 in parts:
            n = a.ratio_n or a.n
            print(
                f"part 3: {n}x{n} map, 1 process of 1 core vs 2 of 1 core ...",
                flush=True,
            )
            one = run(
                cmd("map", tmp / "one1.zarr", a, "--no-memory", n=n), devices=1, pin="0"
            )
            two = run_two(a, tmp, n)
            results["part3"] = {
                "n_points": n * n,
                "one_process_one_core": one,
                "two_processes_one_core_each": two,
                "ratio_outside": one["outside_s"] / two["outside_s"],
                "ratio_map_wall": one["wall_s"]
                / max(r["wall_s"] for r in two["processes"]),
            }
            print(json.dumps(results["part3"]), flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    results["load_average_at_end"] = os.getloadavg()
    print(json.dumps(results))
    if a.json:
        Path(a.json).write_text(json.dumps(results, indent=1) + "\n")


if __name__ == "__main__":
    main()
