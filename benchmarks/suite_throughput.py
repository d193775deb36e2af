"""System steps per second of a map over a whole record suite against a
single-record map, side by side in one process.

    python benchmarks/suite_throughput.py [--n 21] [--repeats 2] [--old 4]

- **single record**: `tj.performance_map` under Kobe 000 (4096 samples, dt 0.01 s)
  on an n x n T_h x eta_I grid (its two references included, as a user gets it).
- **suite**: `tj.performance_map_suite` over the 44 FEMA P-695 far-field records
  (dt 0.0025-0.02 s, 1800-20000 samples; every record and grid point in one
  runner call, one compile) on the same grid, the references included.
- **one map per record** (the path before the record axis): `tj.performance_map`
  record by record over the first `--old` records, each compiling its own
  function; its time is extrapolated to 44 records (printed as such).

A system step is one RK4 step of one point (a record's intervals x its substeps,
the references' points included). Every study is called once to compile, then
timed `--repeats` times (best of); the suite is also timed from cold (its first
call, compile included). The goal: suite steps/s >= 0.7 of the single record's,
and the 21 x 21 x 44 suite <= 15 s after compile on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


KOBE = (
    Path(__file__).resolve().parents[2]
    / "shared"
    / "records"
    / "kobe_takarazuka_000.slammer_full_cmps2.txt"
)


def steps_of(ds, records, x, y) -> int:
    """RK4 steps of a map (one record or a suite), its references included."""
    nx, ny = ds.sizes[x], ds.sizes[y]
    if "record" in ds.dims:
        subs = ds["substeps"].values
        n = np.array([int(r.n) - 1 for r in records])
        main = int(np.sum(n * subs)) * nx * ny
        ref = 0
        for name in ("fixed", "isolated"):
            k = ds[f"ref_{name}_a_c_max_g"]
            pts = int(np.prod([k.sizes[d] for d in k.dims if d != "record"]))
            ref += int(np.sum(n * np.maximum(subs, 1))) * pts  # a lower bound
        return main + ref
    n = int(records[0].n) - 1
    main = n * int(ds.attrs["substeps"]) * nx * ny
    ref = n * (
        int(ds.attrs["ref_fixed_substeps"]) + int(ds.attrs["ref_isolated_substeps"])
    )
    return main + ref


def best(fn, repeats):
    t = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        t.append(time.perf_counter() - t0)
    return min(t), out


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=21, help="grid points per axis")
    p.add_argument("--repeats", type=int, default=2, help="timed runs (best of)")
    p.add_argument(
        "--old",
        type=int,
        default=4,
        help="records for the one-map-per-record path (0: skip)",
    )
    p.add_argument("--json", help="write the numbers to this file")
    a = p.parse_args(argv)

    import tunnel_jax as tj

    tj.configure(host_devices="all", compilation_cache=True, xla_cpu_flags=True)

    s, d = tj.Structure(), tj.Design()
    x = ("T_h", np.linspace(0.5, 3.0, a.n))
    y = ("eta_I", np.linspace(0.0, 0.5, a.n))
    kobe = tj.read_record(KOBE, dt=0.01, units="cm/s2")
    suite = tj.fema_p695_far_field()
    kw = dict(progress=False)

    single = lambda: tj.performance_map(s, d, kobe, x, y, **kw)
    single()  # compiles
    t_single, ds1 = best(single, a.repeats)
    n1 = steps_of(ds1, [kobe], "T_h", "eta_I")

    tj.runner.clear_cache()
    t0 = time.perf_counter()
    ds = tj.performance_map_suite(s, d, suite, x, y, **kw)
    t_cold = time.perf_counter() - t0
    misses = tj.runner.cache_info()["misses"]
    t_suite, ds = best(
        lambda: tj.performance_map_suite(s, d, suite, x, y, **kw), a.repeats
    )
    n_suite = steps_of(ds, suite, "T_h", "eta_I")

    rows = {
        "single": {"wall_s": t_single, "steps": n1, "steps_per_s": n1 / t_single},
        "suite": {
            "wall_s": t_suite,
            "cold_s": t_cold,
            "steps": n_suite,
            "steps_per_s": n_suite / t_suite,
            "compiles": misses,
            "failed_points": int(ds["failed"].sum()),
        },
    }
    if a.old:
        t0 = time.perf_counter()
        for r in suite[: a.old]:
            tj.performance_map(s, d, r, x, y, **kw)
        t_old = (time.perf_counter() - t0) / a.old * len(suite)
        rows["one_map_per_record"] = {
            "wall_s_extrapolated": t_old,
            "from_records": a.old,
        }
    ratio = rows["suite"]["steps_per_s"] / rows["single"]["steps_per_s"]
    rows["ratio_suite_over_single"] = ratio
    print(f"grid {a.n} x {a.n}, jax devices {len(__import__('jax').devices())}")
    print(f"{'study':38s} {'wall s':>9s} {'steps':>10s} {'steps/s':>10s}")
    print(
        f"{'single record (Kobe), after compile':38s} {t_single:9.2f} {n1:10.3g} "
        f"{n1 / t_single:10.3g}"
    )
    print(
        f"{'44-record suite, after compile':38s} {t_suite:9.2f} {n_suite:10.3g} "
        f"{n_suite / t_suite:10.3g}"
    )
    print(f"{'44-record suite, first call (compiles)':38s} {t_cold:9.2f}")
    if a.old:
        print(
            f"{'one map per record (extrapolated)':38s} {t_old:9.2f}   "
            f"(from {a.old} records, each compiling)"
        )
    print(
        f"suite / single steps/s: {ratio:.2f} (goal >= 0.7); compiles of the suite: "
        f"{misses}; failed points: {rows['suite']['failed_points']}"
    )
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))
    return rows


if __name__ == "__main__":
    main()
