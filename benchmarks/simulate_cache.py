"""The time a user waits for one time history: `simulate` on Kobe 000 in a new
process, the first time and the second (the persistent compilation cache warm),
for the fixed-step default and the adaptive reference, side by side in one run.

    python benchmarks/simulate_cache.py [--system hmdi]

Each row is a fresh Python process with `tj.configure(compilation_cache=DIR)`; the
cache folder starts empty for each method, so its first process compiles and
writes, and the second reads. Printed per process: the import and configure time,
the `simulate` call (trace, compile or cache load, and the run), and the whole
process wall time; and the ratio second / first of the call. The fixed-step
program has no host callbacks, so JAX caches it; diffrax's adaptive solve has
(its `SaveAt` checks), so JAX compiles it again in every process.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

from _paths import KOBE


CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import tunnel_jax as tj
tj.configure(compilation_cache=sys.argv[3])
t1 = time.perf_counter()
rec = tj.read_record(sys.argv[4], dt=0.01, units="cm/s2")
t2 = time.perf_counter()
th = tj.simulate(tj.Structure(), tj.Design(), rec, sys.argv[2], method=sys.argv[1])
a = float(th.peaks.a_c_max_g)
t3 = time.perf_counter()
print(json.dumps({"import": t1 - t0, "call": t3 - t2, "a_c_max_g": a}))
"""


def one(method: str, system: str, cache: str) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith("TUNNEL_JAX_")}
    w = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", CHILD, method, system, cache, str(KOBE)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    r = json.loads(out.stdout.strip().splitlines()[-1])
    r["process"] = time.perf_counter() - w
    return r


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--system", default="hmdi", choices=("fixed", "isolated", "hmdi"))
    args = ap.parse_args()
    print(
        f"simulate, Kobe 000 (4096 samples, dt 0.01 s), system {args.system}, "
        f"cpus {os.cpu_count()}, load {os.getloadavg()[0]:.2f}"
    )
    print(
        f"{'method':9s} {'process':8s} {'import':>7s} {'call':>7s} {'wall':>7s}  a_c/g"
    )
    peaks = {}
    for method in ("fixed", "adaptive"):
        with tempfile.TemporaryDirectory() as cache:
            rows = [one(method, args.system, cache) for _ in range(2)]
        for name, r in zip(("first", "second"), rows, strict=True):
            print(
                f"{method:9s} {name:8s} {r['import']:7.2f} {r['call']:7.2f} "
                f"{r['process']:7.2f}  {r['a_c_max_g']:.6f}"
            )
        print(
            f"{method:9s} second / first call: {rows[1]['call'] / rows[0]['call']:.2f}"
        )
        peaks[method] = rows[0]["a_c_max_g"]
    print(f"fixed vs adaptive a_c/g: {abs(peaks['fixed'] / peaks['adaptive'] - 1):.1e}")
    print(f"load at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
