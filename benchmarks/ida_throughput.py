"""System steps per second of an IDA against a performance map, side by side.

    python benchmarks/ida_throughput.py [--points 1024] [--repeats 10]

Both run on the runner in the same process on the same machine, with the same
structure (content c2) and base design, after a warm-up call (compile time is
left out), their calls interleaved, the best of `--repeats` each. The map is a T_h x eta_I grid under the Kobe record (4096 samples,
dt 0.01 s); the IDA is the Kobe 000 and 090 and Parkfield records (dt 0.01 s,
4096, 4096 and 4166 samples: different lengths, stacked and padded) times a
ladder of Sa(T_is) levels, with about as many points as the map. A system step
is one interval of one point (the IDA counts each record's own intervals, not
the padding). The IDA is timed through `tj.ida` itself (its spectra and Dataset
included), the map as its runner call; both reuse their compiled functions. The
ratio IDA / map is printed; the goal is >= 0.8.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np


RECORDS = Path(__file__).resolve().parents[2] / "shared" / "records"


def records():
    import tunnel_jax as tj

    tj.configure(host_devices="all", compilation_cache=True, xla_cpu_flags=True)

    kw = dict(dt=0.01, units="cm/s2")
    return [
        tj.read_record(RECORDS / "kobe_takarazuka_000.slammer_full_cmps2.txt", **kw),
        tj.read_record(RECORDS / "kobe_takarazuka_090.slammer_full_cmps2.txt", **kw),
        tj.read_record(
            RECORDS / "parkfield_cholame2_065.slammer_g.txt", dt=0.01, units="g"
        ),
    ]


def best_of(fns, repeats: int) -> list[float]:
    """The best wall time of each function, the calls interleaved (a, b, a, b,
    ...) so that both see the same load on a shared machine."""
    for fn in fns:
        fn()  # warm-up: compiles
    times = [[] for _ in fns]
    for _ in range(repeats):
        for fn, t in zip(fns, times, strict=True):
            t0 = time.perf_counter()
            fn()
            t.append(time.perf_counter() - t0)
    return [min(t) for t in times]


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--points", type=int, default=1024, help="points of each study")
    p.add_argument("--repeats", type=int, default=10, help="timed runs (best of)")
    p.add_argument(
        "--chunk",
        type=int,
        default=None,
        help="points per runner call for both (default: each one's own "
        "default: 1024 for the map, 128 for an IDA of records of "
        "different lengths)",
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    args = p.parse_args(argv)
    import jax

    import tunnel_jax as tj

    tj.configure(host_devices="all", compilation_cache=True, xla_cpu_flags=True)

    s = tj.Structure.content("c2")
    d = tj.Design(T_is=2.0, zeta_is=0.1, eta_h=0.1, beta=-0.5, gamma=0.25, u_y=0.2)
    recs = records()
    side = max(2, round(math.sqrt(args.points)))
    x, y = ("T_h", np.linspace(0.5, 3.0, side)), ("eta_I", np.linspace(0.0, 0.5, side))
    n_levels = max(2, round(args.points / len(recs)))
    levels = np.linspace(0.05, 1.0, n_levels)

    def run_ida():
        tj.ida(s, d, recs, levels, progress=False, chunk_size=args.chunk)

    # `performance_map` also runs its two reference systems, and it compiles once
    # per call (a map is one call); time its HMDI grid on the runner with the
    # compiled function reused (the same point function and statics as
    # `grid_peaks`), for a like-for-like count of steady-state steps per second
    from tunnel_jax.runner._axes import Axis
    from tunnel_jax.runner._runner import grid, run_batch
    from tunnel_jax.studies._maps import _peaks_at, anonymous

    rec = anonymous(recs[0])
    hmdi = tj.as_system("hmdi")
    names = ("T_h", "eta_I")
    values = grid((Axis(*x), Axis(*y)))
    point = _peaks_at(s, d, rec, names, hmdi, 1)

    def run_grid():
        run_batch(
            point,
            values,
            statics=(s, d, rec),
            config=(names, hmdi, 1),
            progress=False,
            chunk_size=args.chunk,
        )

    t_map, t_ida = best_of([run_grid, run_ida], args.repeats)
    steps_map = side * side * (recs[0].n - 1)
    steps_ida = n_levels * sum(r.n - 1 for r in recs)
    out = {
        "device": str(jax.devices()[0].device_kind),
        "n_devices": len(jax.devices()),
        "map_points": side * side,
        "ida_points": n_levels * len(recs),
        "map_steps_per_s": steps_map / t_map,
        "ida_steps_per_s": steps_ida / t_ida,
        "map_wall_s": t_map,
        "ida_wall_s": t_ida,
        "chunk": args.chunk,
    }
    out["ratio_ida_to_map"] = out["ida_steps_per_s"] / out["map_steps_per_s"]
    if args.json:
        print(json.dumps(out))
    else:
        for k, v in out.items():
            print(f"{k:18s} {v:.4g}" if isinstance(v, float) else f"{k:18s} {v}")
    return out


if __name__ == "__main__":
    main()
