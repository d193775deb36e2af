"""Time `tune` on the full Kobe record and check its constrained optimum against a
fine grid of the same peaks.

    python benchmarks/tune_speed.py [--starts 8] [--grid 201] [--baseline-src PATH]

Rows, in one run on the same record and design (content c2, hardening beta = -0.5,
u_y = 0.2 m, eta_h = 0.1, T_is = 2 s; vary T_h in 0.5-3.0 s and eta_I in 0-0.5):

1. `tune(..., "single", starts=8)`: the first call in a fresh process (compile
   included) and the second call (compiled), each in a subprocess so that the
   first really is the first (the persistent compilation cache is off for it);
2. with `--baseline-src PATH` (a checkout of an earlier tunnel-jax), the same two
   calls of that version, side by side;
3. the constrained optimum (u2/(2 l_x) <= 0.05) against the best feasible cell of a
   `--grid` x `--grid` `performance_map` of the true peaks.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path


HERE = Path(__file__).resolve().parent
KOBE = (
    HERE.parents[1]
    / "shared"
    / "records"
    / "kobe_takarazuka_000.slammer_full_cmps2.txt"
)

_CHILD = textwrap.dedent(
    """
    import json, sys, time
    t0 = time.perf_counter()
    import numpy as np
    import tunnel_jax as tj
    tj.configure(host_devices="all", compilation_cache=True, xla_cpu_flags=True)
    a = np.loadtxt(sys.argv[1]) * 0.01
    rec = tj.Record(a, 0.01, name="kobe")
    s = tj.Structure.content("c2")
    d = tj.Design(beta=-0.5, u_y=0.2, eta_h=0.1, T_h=1.5, eta_I=0.2)
    out = {"import_s": time.perf_counter() - t0}
    limit = None if sys.argv[3] == "none" else float(sys.argv[3])
    for k in ("first", "second"):
        t = time.perf_counter()
        r = tj.tune(s, d, rec, "single", starts=int(sys.argv[2]), limit_u2=limit)
        out[k + "_s"] = time.perf_counter() - t
    out.update(a_c_max_g=r.a_c_max_g, u2_norm=r.u2_norm, values=r.values,
               converged=r.converged, feasible=r.feasible)
    print(json.dumps(out))
    """
)


def run_child(src: Path, starts: int, limit: str, devices: int) -> dict:
    env = dict(
        os.environ, PYTHONPATH=str(src), TUNNEL_JAX_CACHE_DIR="off", JAX_PLATFORMS="cpu"
    )
    if devices > 1:
        env["XLA_FLAGS"] = (
            env.get("XLA_FLAGS", "") + " --xla_force_host_platform_"
            f"device_count={devices}"
        ).strip()
    t = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-c", _CHILD, str(KOBE), str(starts), limit],
        env=env,
        capture_output=True,
        text=True,
        cwd=src,
    )
    if proc.returncode:
        raise RuntimeError(proc.stderr[-3000:])
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["process_s"] = time.perf_counter() - t
    return out


def grid_best(n: int, limit: float) -> dict:
    import numpy as np

    import tunnel_jax as tj

    tj.configure(host_devices="all", compilation_cache=True, xla_cpu_flags=True)

    rec = tj.Record(np.loadtxt(KOBE) * 0.01, 0.01, name="kobe")
    s = tj.Structure.content("c2")
    d = tj.Design(beta=-0.5, u_y=0.2, eta_h=0.1)
    t = time.perf_counter()
    ds = tj.performance_map(
        s,
        d,
        rec,
        ("T_h", np.linspace(0.5, 3.0, n)),
        ("eta_I", np.linspace(0.0, 0.5, n)),
        progress=False,
    )
    wall = time.perf_counter() - t
    a, u = ds["a_c_max_g"].values, ds["u2_norm"].values
    ok = np.isfinite(a) & (u <= limit)
    i, j = np.unravel_index(np.argmin(np.where(ok, a, np.inf)), a.shape)
    return {
        "a_c_max_g": float(a[i, j]),
        "u2_norm": float(u[i, j]),
        "T_h": float(ds["T_h"][i]),
        "eta_I": float(ds["eta_I"][j]),
        "wall_s": wall,
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--starts", type=int, default=8)
    p.add_argument("--grid", type=int, default=201)
    p.add_argument("--limit", type=float, default=0.05)
    p.add_argument(
        "--devices",
        type=int,
        default=os.cpu_count() or 1,
        help="host devices of the tuning processes (default: cores)",
    )
    p.add_argument(
        "--baseline-src",
        type=Path,
        default=None,
        help="a checkout of an earlier tunnel-jax to time side by side",
    )
    args = p.parse_args(argv)
    here = HERE.parent
    print(
        f"load average {os.getloadavg()[0]:.2f}; {args.devices} host devices; "
        f"full Kobe (4096 samples), {args.starts} starts"
    )
    rows = [("tunnel-jax (this tree)", here)]
    if args.baseline_src is not None:
        rows.append((f"baseline {args.baseline_src}", args.baseline_src))
    print(
        f"{'version':40s} {'import s':>9s} {'1st call s':>11s} {'2nd call s':>11s}"
        f" {'a_c/g':>8s}"
    )
    for name, src in rows:
        r = run_child(src, args.starts, "none", args.devices)
        print(
            f"{name:40s} {r['import_s']:9.2f} {r['first_s']:11.2f} "
            f"{r['second_s']:11.2f} {r['a_c_max_g']:8.5f}"
        )
    r = run_child(here, args.starts, str(args.limit), args.devices)
    print(
        f"\nconstrained (u2/(2 l_x) <= {args.limit:g}): a_c/g {r['a_c_max_g']:.5f}, "
        f"u2/(2 l_x) {r['u2_norm']:.5f} at {r['values']}, feasible "
        f"{r['feasible']}, converged {r['converged']}; 2nd call {r['second_s']:.2f} s"
    )
    g = grid_best(args.grid, args.limit)
    rel = r["a_c_max_g"] / g["a_c_max_g"] - 1
    print(
        f"best feasible cell of a {args.grid} x {args.grid} map: a_c/g "
        f"{g['a_c_max_g']:.5f} (u2/(2 l_x) {g['u2_norm']:.5f}) at T_h {g['T_h']:.4f},"
        f" eta_I {g['eta_I']:.4f} (map {g['wall_s']:.1f} s); tuned - best cell = "
        f"{100 * rel:+.3f} %"
    )


if __name__ == "__main__":
    main()
