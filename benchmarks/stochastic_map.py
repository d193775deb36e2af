"""Wall time of an HMDI stochastic map (T_h x eta_I), old settings against new,
side by side in one process on two host devices.

    python benchmarks/stochastic_map.py [--sizes 41 101 201] [--devices 2]

- old: `stochastic_map(..., method="iteration", shard=False)`: the relaxed
  fixed-point iteration (15-35 steps; a vmapped while loop runs until its slowest
  point is done) on one device, as the map ran before.
- iteration+shard: the same under `shard_map` over the host devices.
- newton: Newton steps on the two-parameter fixed point (3-8 steps,
  `optimistix.fixed_point` of theta - J^-1 F(theta)), one device.
- new: Newton and `shard_map`. Vmapped Newton and anything sharded hung before on
  XLA:CPU (jaxlib's batched LAPACK triangular solve behind `jnp.linalg.inv`
  waits on the intra-op pool it runs on, see `stochastic._lyapunov.eig_inverse`);
  the Lyapunov solve now takes V^-1 from the left eigenvectors.

Each size is timed on its second call (compiled); the two maps' RMS a_c are
compared (relative difference, both converge to rtol 1e-10). The last line
extrapolates the per-point time of the largest size to a 1001 x 1001 map. Prints
the machine load (os.getloadavg) beside every timing.
"""

from __future__ import annotations

import argparse
import os
import sys
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[41, 101, 201])
    ap.add_argument("--devices", type=int, default=2)
    args = ap.parse_args()
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    flags = os.environ.get("XLA_FLAGS", "")
    os.environ["XLA_FLAGS"] = (
        f"{flags} --xla_force_host_platform_device_count={args.devices}".strip()
    )
    import jax
    import numpy as np

    import tunnel_jax as tj

    tj.configure(xla_cpu_flags=True)
    S, D = tj.Structure.content("c2"), tj.Design()
    psd = tj.stochastic.KanaiTajimi(0.01, 5 * np.pi, 0.6)
    print(f"devices {jax.device_count()}, cpus {os.cpu_count()}", flush=True)
    variants = {
        "old": dict(method="iteration", shard=False),
        "iteration+shard": dict(method="iteration", shard=True),
        "newton": dict(method="newton", shard=False),
        "new": dict(method="newton", shard=True),
    }
    per_point = {}
    for n in args.sizes:
        x = ("T_h", np.linspace(0.5, 3.0, n))
        y = ("eta_I", np.linspace(0.0, 0.5, n))
        res = {}
        for name, kw in variants.items():
            tj.stochastic_map(S, D, psd, x, y, progress=False, **kw)  # compile
            t0 = time.perf_counter()
            ds = tj.stochastic_map(S, D, psd, x, y, progress=False, **kw)
            wall = time.perf_counter() - t0
            res[name] = (wall, ds)
            per_point[name] = wall / n**2
            print(
                f"{n}x{n} {name}: {wall:8.2f} s  ({wall / n**2 * 1e6:7.1f} us/point)"
                f"  failed {int(ds['failed'].sum())}  load {os.getloadavg()[0]:.2f}",
                flush=True,
            )
        a = res["old"][1]["a_c_rms"].values
        for name in variants:
            b = res[name][1]["a_c_rms"].values
            ok = np.isfinite(a) & np.isfinite(b)
            print(
                f"{n}x{n} {name}: speed-up {res['old'][0] / res[name][0]:.2f}x, "
                f"max rel diff of RMS a_c {np.max(np.abs(b[ok] / a[ok] - 1)):.1e}",
                flush=True,
            )
    for name, t in per_point.items():
        print(
            f"1001x1001 {name} (extrapolated from {args.sizes[-1]}^2): "
            f"{t * 1001**2:.0f} s"
        )
    sys.stdout.flush()


if __name__ == "__main__":
    main()
