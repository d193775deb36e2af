"""What `tunnel_jax.configure` buys: `performance_map` with and without each speed
setting, side by side in one run, and whether chunks dispatched concurrently to one
CPU device overlap.

    python benchmarks/configure_speed.py [--n 101] [--runs 3]

Each configuration runs in a fresh process (XLA reads `XLA_FLAGS` and the device
count once, when a backend starts), under Kobe 000 (4096 samples, dt 0.01 s) on an
n x n T_h x eta_I grid, references included (what a user gets):

- `import only`: `configure()` (x64 alone), no per-compile options
  (`TUNNEL_JAX_XLA_DEFAULTS=0`): a program that just imports tunnel-jax.
- `per-compile`: `configure()` with the runner's per-compile XLA options
  (`tunnel_jax._config.compiler_options()`: 512-bit vectors, for tunnel-jax's maps
  only; the default).
- `host_devices="all"`: one CPU device per core (process-wide).
- `+ xla_cpu_flags=True`: multi-output fusion and 512-bit vectors through
  `XLA_FLAGS` (process-wide; what the CLI, notebooks and benchmarks ask for).

Then, in this process on one CPU device, the map's compiled kernel is called on
two chunks without waiting (async dispatch) and from two threads: the wall time
and the process CPU time say whether the two executions ran at once.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

from _paths import KOBE


CHILD = r"""
import json, os, sys, time
import numpy as np
import tunnel_jax as tj
mode, n, runs, path = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
if mode == "flags":
    tj.configure(host_devices="all", xla_cpu_flags=True)
elif mode == "devices":
    tj.configure(host_devices="all")
else:
    tj.configure()
import jax
rec = tj.read_record(path, dt=0.01, units="cm/s2")
x, y = ("T_h", np.linspace(0.5, 3.0, n)), ("eta_I", np.linspace(0.0, 0.5, n))
def run():
    t0 = time.perf_counter()
    tj.performance_map(tj.Structure(), tj.Design(), rec, x, y, progress=False)
    return time.perf_counter() - t0
first = run()
times = [run() for _ in range(runs)]
print(json.dumps({"devices": len(jax.devices()), "first": first, "best": min(times),
                  "xla_flags": os.environ.get("XLA_FLAGS", "")}))
"""

MODES = (
    ("import only", "plain", {"TUNNEL_JAX_XLA_DEFAULTS": "0"}),
    ("per-compile", "plain", {}),
    ('host_devices="all"', "devices", {}),
    ("+ xla_cpu_flags=True", "flags", {}),
)


def one_mode(mode: str, env: dict, n: int, runs: int) -> dict:
    full = {**os.environ, "TUNNEL_JAX_CACHE_DIR": "off", **env}
    full.pop("XLA_FLAGS", None)
    out = subprocess.run(
        [sys.executable, "-c", CHILD, mode, str(n), str(runs), str(KOBE)],
        env=full,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def concurrent_dispatch(n: int) -> dict:
    """Two chunks of the map's kernel on one CPU device: one after the other, by
    async dispatch, and from two threads (wall and process CPU seconds)."""
    import jax
    import jax.numpy as jnp

    import tunnel_jax as tj
    from tunnel_jax.solve import integrate
    from tunnel_jax.solve._accumulators import RunningMax
    from tunnel_jax.solve._forcing import SampledForcing
    from tunnel_jax.systems import Model

    tj.configure()
    rec = tj.read_record(KOBE, dt=0.01, units="cm/s2")
    forcing = SampledForcing.from_record(rec)

    def point(T_h):
        model = Model(tj.Structure(), tj.Design(T_h=T_h), "hmdi")
        acc = RunningMax(model.system.peak_outputs)
        return integrate(model, forcing, acc).result["a_c"]

    f = jax.jit(jax.vmap(point))
    chunks = [jnp.linspace(0.5, 3.0, n), jnp.linspace(0.6, 3.1, n)]
    f(chunks[0]).block_until_ready()

    def timed(fn):
        w, c = time.perf_counter(), time.process_time()
        fn()
        return time.perf_counter() - w, time.process_time() - c

    def serial():
        for x in chunks:
            f(x).block_until_ready()

    def dispatched():
        outs = [f(x) for x in chunks]
        for o in outs:
            o.block_until_ready()

    def threaded():
        ts = [
            threading.Thread(target=lambda x=x: f(x).block_until_ready())
            for x in chunks
        ]
        for t in ts:
            t.start()
        for t in ts:
            t.join()

    res = {"devices": len(jax.devices()), "points_per_chunk": n}
    for name, fn in (("serial", serial), ("async", dispatched), ("threads", threaded)):
        res[name] = timed(fn)
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=101, help="grid points per axis")
    ap.add_argument("--runs", type=int, default=3, help="timed runs (best of)")
    ap.add_argument("--chunk", type=int, default=2048, help="points per chunk")
    ap.add_argument("--json", type=Path, default=None, help="write the rows here")
    args = ap.parse_args()
    print(
        f"performance_map {args.n} x {args.n}, Kobe 000, float64, cpus "
        f"{os.cpu_count()}, load {os.getloadavg()[0]:.2f}"
    )
    print(
        f"{'configuration':24s} {'devices':>7s} {'first (s)':>10s} {'after (s)':>10s}"
    )
    rows = []
    for label, mode, env in MODES:
        r = one_mode(mode, env, args.n, args.runs)
        rows.append({"configuration": label, **r})
        print(f"{label:24s} {r['devices']:7d} {r['first']:10.2f} {r['best']:10.3f}")
    c = concurrent_dispatch(args.chunk)
    print(
        f"\ntwo chunks of {args.chunk} points on {c['devices']} CPU device "
        "(wall s, process CPU s):"
    )
    for k in ("serial", "async", "threads"):
        wall, cpu = c[k]
        print(f"  {k:8s} wall {wall:7.3f}  cpu {cpu:7.3f}  cpu/wall {cpu / wall:5.2f}")
    print(f"load at the end {os.getloadavg()[0]:.2f}")
    if args.json:
        args.json.write_text(json.dumps({"maps": rows, "dispatch": c}, indent=1))


if __name__ == "__main__":
    main()
