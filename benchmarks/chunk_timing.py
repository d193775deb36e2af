"""Time one map chunk (1021 points of the 101 x 101 Kobe map, one device).

Run it twice to compare the XLA flags, each in a fresh process (XLA reads its
flags once) and without the persistent cache (so the compile time is a compile):

    TUNNEL_JAX_CACHE_DIR=off TUNNEL_JAX_XLA_DEFAULTS=0 python benchmarks/chunk_timing.py
    TUNNEL_JAX_CACHE_DIR=off python benchmarks/chunk_timing.py
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np


sys.path.insert(0, str(Path(__file__).parent))
from map_throughput import grid, problem  # noqa: E402


def main(points: int = 1021, runs: int = 5) -> None:
    import jax

    import tunnel_jax as tj

    tj.configure(host_devices="all", compilation_cache=True, xla_cpu_flags=True)
    from tunnel_jax.runner._runner import _compiled
    from tunnel_jax.studies._maps import _peaks_at, anonymous

    structure, design, record = problem()
    record = anonymous(record)
    T, E = grid(101, 101)
    vals = (jax.numpy.asarray(T[:points]), jax.numpy.asarray(E[:points]))
    point = _peaks_at(
        structure, design, record, ("T_h", "eta_I"), tj.as_system("hmdi"), 1
    )
    fn = _compiled(point, (structure, design, record), ("chunk timing",))
    call = lambda: jax.block_until_ready(fn(*vals))  # noqa: E731
    t0 = time.perf_counter()
    call()
    first = time.perf_counter() - t0
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        call()
        times.append(time.perf_counter() - t0)
    print(f"XLA_FLAGS={os.environ.get('XLA_FLAGS')!r} devices {len(jax.devices())}")
    print(
        f"{points} points: compile + first run {first:.2f} s; runs "
        f"{' '.join(f'{t:.3f}' for t in times)} s; min {min(times):.3f} s, "
        f"median {float(np.median(times)):.3f} s; load {os.getloadavg()[0]:.2f}"
    )


if __name__ == "__main__":
    main()
