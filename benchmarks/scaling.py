"""How tunnel-jax's map path scales: with grid points, with record length, and where
the time of one step goes.

    python benchmarks/scaling.py [--max-points 100000] [--budget 90]

1. Time against the number of grid points (1 to 1e5 in log steps): random (T_h,
   eta_I) points, the map path of benchmarks/map_throughput.py (chunks of `--chunk`
   points on one host device per core). Sizes whose predicted time exceeds
   `--budget` seconds are skipped, and the output says so.
2. Time against record length at a fixed grid: windows of the record and the record
   repeated end to end.
3. A profile: operations per vector-field evaluation and per step (counted in the
   jaxpr, only those that depend on the state), time per step at one point (the
   loop's fixed cost per step) and per point-step at many points, and the
   flop-bound limit of this CPU.

Each fit is t = t_0 + c x; the fixed per-call cost ends and the linear cost begins
where c x = t_0.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np


HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from map_throughput import (  # noqa: E402
    DEFAULT_RECORD,
    TunnelJaxMap,
    configure_xla,
    machine,
    problem,
    versions,
)


ARITH = {
    "add",
    "sub",
    "mul",
    "div",
    "neg",
    "abs",
    "sign",
    "max",
    "min",
    "pow",
    "integer_pow",
    "exp",
    "log",
    "sqrt",
    "rsqrt",
    "select_n",
    "square",
}


# ----------------------------------------------------------------- op counting
def count_ops(jaxpr, dependent) -> Counter:
    """Arithmetic operations of `jaxpr` that depend on the inputs flagged in
    `dependent` (those on constants only are folded or hoisted by XLA)."""
    from jax.extend.core import Literal

    dep = {v: d for v, d in zip(jaxpr.invars, dependent, strict=True)}
    ops = Counter()
    for eqn in jaxpr.eqns:
        flags = [
            False if isinstance(v, Literal) else dep.get(v, False) for v in eqn.invars
        ]
        if not any(flags):
            continue
        sub = eqn.params.get("jaxpr")
        if sub is not None and eqn.primitive.name in ("jit", "pjit", "closed_call"):
            ops += count_ops(getattr(sub, "jaxpr", sub), flags)
        elif eqn.primitive.name in ARITH:
            ops[eqn.primitive.name] += 1
        for v in eqn.outvars:
            dep[v] = True
    return ops


def profile_counts(structure, design, record):
    """(ops per vector-field evaluation, ops per step of tj.peaks) for one point."""
    import jax

    import tunnel_jax as tj

    tj.configure(host_devices="all", compilation_cache=True, xla_cpu_flags=True)

    model = tj.Model(structure, design)
    dyn, y0 = model.prepare(), model.equilibrium()
    rhs = jax.make_jaxpr(lambda y, a: dyn.rates(y, a)[0])(y0, 0.1).jaxpr
    per_rhs = count_ops(rhs, [True] * len(rhs.invars))
    top = jax.make_jaxpr(lambda T: tj.peaks(structure, design.replace(T_h=T), record))(
        1.5
    ).jaxpr
    (scan,) = [e for e in top.eqns if e.primitive.name == "scan"]
    body = scan.params["jaxpr"].jaxpr
    n_consts = scan.params["num_consts"]
    per_step = count_ops(
        body, [False] * n_consts + [True] * (len(body.invars) - n_consts)
    )
    return per_rhs, per_step


# ---------------------------------------------------------------------- timing
def fit_linear(x, t):
    """Least-squares t = t0 + c x, weighted by 1/t (relative errors)."""
    x, t = np.asarray(x, float), np.asarray(t, float)
    w = 1 / t
    A = np.stack([np.ones_like(x), x], 1) * w[:, None]
    (t0, c), *_ = np.linalg.lstsq(A, t * w, rcond=None)
    return max(t0, 0.0), c


def time_map(structure, design, record, T, E, *, chunk, devices, runs):
    """(compile s, median wall s, min wall s) of the map over the points (T, E)."""
    tjmap = TunnelJaxMap(
        structure, design, record, dtype="float64", chunk=chunk, devices=devices
    )
    compile_s = tjmap.compile(T, E)
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        a, _, failed = tjmap(T, E)
        times.append(time.perf_counter() - t0)
    if failed.any():
        raise RuntimeError(f"{int(failed.sum())} points failed")
    return compile_s, statistics.median(times), min(times)


def random_points(n, rng):
    return rng.uniform(0.5, 3.0, n), rng.uniform(0.0, 0.5, n)


def scan_points(args, structure, design, record, rng):
    print(
        f"== 1. time against grid points (record {record.n} samples, chunk "
        f"{args.chunk}, {args.devices} devices)"
    )
    print(
        f"{'points':>8} {'compile s':>9} {'wall s':>8} {'min s':>8} "
        f"{'us/point':>9} {'ns/point-step':>13} {'steps/s':>9}"
    )
    sizes = [int(round(v)) for v in np.logspace(0, 5, 11)]
    sizes = [n for n in sizes if n <= args.max_points]
    done, per_point = [], None
    for n in sizes:
        if per_point is not None and per_point * n * (args.runs + 1) > args.budget:
            print(
                f"  capped: {n} points and more skipped (predicted "
                f"{per_point * n:.0f} s per run, budget {args.budget:g} s for "
                f"{args.runs} runs on this {os.cpu_count()}-core machine)"
            )
            break
        T, E = random_points(n, rng)
        c, med, mn = time_map(
            structure,
            design,
            record,
            T,
            E,
            chunk=args.chunk,
            devices=args.devices,
            runs=args.runs,
        )
        steps = n * (record.n - 1)
        print(
            f"{n:8d} {c:9.2f} {med:8.4f} {mn:8.4f} {mn / n * 1e6:9.1f} "
            f"{mn / steps * 1e9:13.2f} {steps / mn:9.3g}"
        )
        done.append((n, mn))
        per_point = mn / n
    else:
        print(
            f"  no size capped: all sizes up to {sizes[-1]} points ran within the "
            f"budget of {args.budget:g} s"
        )
    t0, c = fit_linear(*zip(*done, strict=True))
    print(
        f"fit: t = {t0 * 1e3:.1f} ms + {c * 1e6:.2f} us x points; the fixed per-call "
        f"cost (per-step loop overhead x {record.n - 1} steps + dispatch) ends and "
        f"the linear cost begins at about {t0 / c:.0f} points "
        f"({t0 / c / args.devices:.0f} per device)."
    )
    return done, (t0, c)


def scan_length(args, structure, design, record, n_points, rng):
    import tunnel_jax as tj

    tj.configure(host_devices="all", compilation_cache=True, xla_cpu_flags=True)

    print(f"\n== 2. time against record length ({n_points} points)")
    print(
        f"{'seconds':>8} {'steps':>7} {'wall s':>8} {'min s':>8} {'ns/point-step':>13}"
    )
    T, E = random_points(n_points, rng)
    accel = np.asarray(record.accel)
    dt = float(record.dt)
    records = [record.window(L) for L in (1.0, 2.5, 5.0, 10.0, 20.0)] + [record]
    records += [
        tj.Record(np.tile(accel, k), dt, name=f"{record.name} x{k}") for k in (2, 4)
    ]  # the record repeated end to end
    rows = []
    for rec in records:
        _, med, mn = time_map(
            structure,
            design,
            rec,
            T,
            E,
            chunk=args.chunk,
            devices=args.devices,
            runs=args.runs,
        )
        steps = rec.n - 1
        print(
            f"{float(rec.duration):8.2f} {steps:7d} {med:8.4f} {mn:8.4f} "
            f"{mn / steps / n_points * 1e9:13.2f}"
        )
        rows.append((steps, mn))
    t0, c = fit_linear(*zip(*rows, strict=True))
    print(
        f"fit: t = {t0 * 1e3:.1f} ms + {c * 1e6:.2f} us x steps; the fixed per-call "
        f"cost ends at about {t0 / c:.0f} steps ({t0 / c * dt:.2f} s of record)."
    )
    return rows, (t0, c)


def profile(args, structure, design, record, by_points):
    print("\n== 3. where the time of one step goes")
    per_rhs, per_step = profile_counts(structure, design, record)
    n_rhs, n_step = sum(per_rhs.values()), sum(per_step.values())
    print(
        f"ops per vector-field evaluation: {n_rhs} ({dict(per_rhs)}; the pow and "
        "select of |z|^n fold away for a constant n = 1)"
    )
    print(
        f"ops per RK4 step with running peaks: {n_step} (4 evaluations = "
        f"{4 * n_rhs}, RK4 combination and peaks {n_step - 4 * n_rhs})"
    )
    steps = record.n - 1
    one = [t for n, t in by_points if n == 1]
    big = max(by_points)
    if one:
        print(
            f"time per step at 1 point: {one[0] / steps * 1e6:.2f} us (the loop's "
            "fixed cost per step: the kernels of one step, launched in sequence)"
        )
    ns = big[1] / (big[0] * steps) * 1e9
    rate = n_step / (ns * 1e-9)
    print(
        f"time per point-step at {big[0]} points: {ns:.2f} ns on {args.devices} "
        f"devices, i.e. {rate / 1e9:.1f} G ops/s"
    )
    ghz, lanes, ports = args.ghz, 8, 2  # AVX-512: 8 float64 lanes, 2 FMA ports
    peak = os.cpu_count() * ghz * 1e9 * lanes * ports
    print(
        f"flop-bound limit: {os.cpu_count()} cores x {ghz:g} GHz x {lanes} lanes "
        f"x {ports} vector ports = {peak / 1e9:.0f} G ops/s (an FMA counted as one "
        f"op), i.e. {peak / n_step:.3g} steps/s ({n_step / peak * 1e9:.2f} "
        "ns/point-step) in float64, twice that in float32; the map runs at "
        f"{rate / peak:.0%} of it."
    )


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--record", type=Path, default=DEFAULT_RECORD)
    ap.add_argument("--max-points", type=int, default=100_000)
    ap.add_argument(
        "--budget",
        type=float,
        default=90.0,
        help="skip sizes predicted to take longer (s, all runs)",
    )
    ap.add_argument("--length-points", type=int, default=1681)
    ap.add_argument("--chunk", type=int, default=2048)
    ap.add_argument("--devices", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--xla-flags", choices=("tuned", "none"), default="tuned")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--ghz", type=float, default=2.1, help="clock for the flop bound")
    args = ap.parse_args(argv)
    flags = configure_xla(args.xla_flags, args.devices)
    import jax

    print(f"machine : {machine()}")
    print(f"versions: {versions()}")
    print(f"XLA_FLAGS='{flags}'  devices: {len(jax.devices())}\n")
    structure, design, record = problem(args.record)
    rng = np.random.default_rng(0)
    by_points, _ = scan_points(args, structure, design, record, rng)
    scan_length(args, structure, design, record, args.length_points, rng)
    profile(args, structure, design, record, by_points)


if __name__ == "__main__":
    main()
