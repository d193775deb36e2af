"""Operations of one RK4 step of the HMDI map kernel, before and after a change.

    python benchmarks/kernel_ops.py [--before REV] [--nx 41 --ny 41] [--runs 5]

The map is that of benchmarks/map_throughput.py (Kobe record, content c2, T_h x
eta_I grid, `jit(vmap(tj.peaks))` in chunks of 2048 points on one host device per
core). Each tree (the checkout's `tunnel_jax` and `tunnel_jax` of git revision
`--before`, default the merge base with `main`, exported by `git archive`) runs in
its own child process with that tree first on PYTHONPATH; the parent prints both
side by side. A child reports:

- **jaxpr, state ops**: the count of benchmarks/scaling.py (the README's "476"):
  arithmetic primitives of the time loop's body that depend on the loop's carry
  (one point, traced T_h); what depends only on parameters is not counted.
- **jaxpr, per design**: the primitives of the body, under `vmap` over the grid,
  whose result has the batch axis: every operation done per design and per step
  before XLA's optimisation (per-design constants recomputed in the loop included).
- **HLO, per design**: the elementwise operations of the time loop's body in the
  optimised, compiled program of the timed map (one device's shard), whose result
  has the batch axis (fusions opened): what runs per point and per step after
  XLA's folding, hoisting and dead-code elimination; and the kernels (fusions
  and other instructions launched) per step. A multiply and an add count as two
  here even where LLVM contracts them into one FMA.
- **throughput**: the minimum wall time of `--runs` calls of the map, as
  system-steps/s (points x record steps / s), and the share of the flop bound of
  this CPU: cores x `--ghz` x float64 lanes (8 with AVX-512, 4 with AVX2, from
  /proc/cpuinfo; `--lanes`) x 2 FMA ports, an FMA counted as one op, divided by
  the HLO count per step (twice that in float32).
  The load average is printed with it: the machine is shared.
- **accuracy**: the float64 peaks of a_c (/g) and u2 (/2 l_x) over the whole map;
  the parent prints the largest relative difference between the two trees (equal
  accuracy: rounding only, <= 1e-12), and float32 against float64 of each tree.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np


HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

#: Elementwise HLO opcodes counted as operations.
HLO_ARITH = frozenset(
    {
        "add",
        "subtract",
        "multiply",
        "divide",
        "negate",
        "abs",
        "sign",
        "maximum",
        "minimum",
        "power",
        "exponential",
        "log",
        "sqrt",
        "rsqrt",
        "select",
        "compare",
        "and",
        "or",
        "not",
        "clamp",
        "tanh",
        "exponential-minus-one",
        "log-plus-one",
        "is-finite",
        "convert",
        "floor",
        "ceil",
        "round-nearest-even",
        "remainder",
    }
)
#: HLO instructions that launch no kernel of their own.
_NO_KERNEL = frozenset(
    {"parameter", "constant", "get-tuple-element", "tuple", "bitcast"}
)


# -------------------------------------------------------------- HLO counting
def hlo_computations(text: str) -> dict[str, list[str]]:
    """The instructions (lines) of each computation of an HLO module's text."""
    comps: dict[str, list[str]] = {}
    cur = None
    for line in text.splitlines():
        m = re.match(r"^(?:ENTRY )?%?([\w.\-]+) .*\{$", line)
        if m and not line.startswith(" "):
            cur = m.group(1)
            comps[cur] = []
        elif line.startswith("}"):
            cur = None
        elif cur is not None and " = " in line:
            comps[cur].append(re.sub(r"/\*.*?\*/", "", line.strip()))
    return comps


_INST = re.compile(r"^(?:ROOT )?%?[\w.\-]+ = (\([^()]*\)|\S+) ([\w\-]+)\(")


def _count(comps, name, batch: str, ops: Counter) -> Counter:
    for line in comps[name]:
        m = _INST.match(line)
        if m is None:
            continue
        shape, op = m.group(1), m.group(2)
        for callee in re.findall(r"(?:calls|to_apply)=%([\w.\-]+)", line):
            _count(comps, callee, batch, ops)
        if op in HLO_ARITH and re.search(rf"f(?:32|64)\[{batch}\]", shape):
            ops[op] += 1
    return ops


def time_loop_body(text: str) -> tuple[str, str]:
    """(body computation, batch size) of the while loop that carries the most
    floating 1-D arrays: the time loop of the map (a struct of arrays)."""
    best = (0, "", "")
    for line in text.splitlines():
        if " while(" not in line or "body=" not in line:
            continue
        shape = line.split(" = ", 1)[1].split(" while(")[0]
        sizes = re.findall(r"f(?:32|64)\[(\d+)\]", shape)
        if sizes and len(sizes) > best[0]:
            n = Counter(sizes).most_common(1)[0][0]
            body = re.search(r"body=%([\w.\-]+)", line).group(1)
            best = (len(sizes), body, n)
    return best[1], best[2]


def hlo_counts(text: str) -> tuple[Counter, int, int, int]:
    """(elementwise ops per point of the time loop's body, kernels it launches,
    batch arrays they read, batch arrays they write): the reads and writes are the
    memory traffic between the kernels, per point and step x 8 bytes (float64)."""
    comps = hlo_computations(text)
    body, n = time_loop_body(text)
    ops = _count(comps, body, n, Counter())
    batch = re.compile(rf"f(?:32|64)\[{n}\]")
    shapes, kernels, reads, writes = {}, 0, 0, 0
    for line in comps[body]:
        m = _INST.match(line)
        if m is None:
            continue
        name = line.removeprefix("ROOT ").split(" = ", 1)[0].lstrip("%")
        shapes[name] = m.group(1)
        if m.group(2) in _NO_KERNEL:
            continue
        kernels += 1
        writes += len(batch.findall(m.group(1)))
        args = line.split(" = ", 1)[1].split("(", 1)[1]
        args = re.split(r"\), (?:kind|calls|to_apply|metadata|dimensions|slice)", args)[
            0
        ]
        used = set(re.findall(r"%([\w.\-]+)", args))
        reads += sum(
            bool(batch.fullmatch(shapes.get(u, "").split("{")[0])) for u in used
        )
    return ops, kernels, reads, writes


# ------------------------------------------------------------ jaxpr counting
def _time_scan(jaxpr, length: int):
    """The scan equation of the time loop (trip count `length`), searched in
    nested jaxprs."""
    from map_throughput import _sub_jaxprs

    for eqn in jaxpr.eqns:
        if eqn.primitive.name == "scan" and eqn.params["length"] == length:
            return eqn
        for sub in _sub_jaxprs(list(eqn.params.values())):
            found = _time_scan(sub, length)
            if found is not None:
                return found
    return None


def batched_ops(jaxpr, n: int) -> Counter:
    """Arithmetic primitives of `jaxpr` (nested calls opened) whose first output
    has the batch axis of length n."""
    from map_throughput import _sub_jaxprs
    from scaling import ARITH

    ops: Counter = Counter()
    for eqn in jaxpr.eqns:
        subs = list(_sub_jaxprs(list(eqn.params.values())))
        if subs and eqn.primitive.name in (
            "jit",
            "pjit",
            "closed_call",
            "custom_jvp_call",
            "custom_vjp_call",
        ):
            for sub in subs:
                ops += batched_ops(sub, n)
            continue
        if eqn.primitive.name in ARITH and eqn.outvars:
            shape = getattr(eqn.outvars[0].aval, "shape", ())
            if shape and shape[0] == n:
                ops[eqn.primitive.name] += 1
    return ops


# --------------------------------------------------------------------- child
def child(args) -> dict:
    """Counts, timing and peaks of the tunnel_jax on this process's path."""
    from map_throughput import TunnelJaxMap, configure_xla, grid, problem

    configure_xla("tuned", args.devices)
    import jax
    from scaling import profile_counts

    import tunnel_jax as tj

    structure, design, record = problem(args.record)
    T, E = grid(args.nx, args.ny)
    steps = record.n - 1
    per_rhs, per_step = profile_counts(structure, design, record)
    out: dict = {"tunnel_jax": str(Path(tj.__file__).parent)}
    out["jaxpr_state"] = dict(per_step)
    out["jaxpr_rhs"] = dict(per_rhs)
    # per design, before XLA: the vmapped body
    nb = 7
    Tb, Eb = T[:nb], E[:nb]

    def one(Th, eta):
        pk = tj.peaks(structure, design.replace(T_h=Th, eta_I=eta), record)
        return pk.a_c_max_g, pk.u2_norm

    top = jax.make_jaxpr(jax.vmap(one))(Tb, Eb).jaxpr
    scan = _time_scan(top, steps)
    out["jaxpr_design"] = dict(batched_ops(scan.params["jaxpr"].jaxpr, nb))
    for prec in ("float64", "float32"):
        tjmap = TunnelJaxMap(
            structure,
            design,
            record,
            dtype=prec,
            chunk=args.chunk,
            devices=args.devices,
        )
        compile_s = tjmap.compile(T, E)
        tjmap(T, E)  # warm
        walls, loads = [], []
        for _ in range(args.runs):
            loads.append(os.getloadavg()[0])
            t0 = time.perf_counter()
            a, u, failed = tjmap(T, E)
            walls.append(time.perf_counter() - t0)
        if failed.any():
            raise RuntimeError(f"{int(failed.sum())} points failed ({prec})")
        ops, kernels, reads, writes = hlo_counts(tjmap.compiled.as_text())
        out[prec] = {
            "hlo": dict(ops),
            "kernels": kernels,
            "compile_s": compile_s,
            "reads": reads,
            "writes": writes,
            "walls": walls,
            "loads": loads,
            "a": a.tolist(),
            "u": u.tolist(),
        }
    out["points"], out["steps"] = len(T), steps
    return out


def run_child(tree: Path, args) -> dict:
    """Run the child on `tree` (a directory holding `tunnel_jax`)."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tree), str(HERE)]))
    cmd = [
        sys.executable,
        str(Path(__file__).resolve()),
        "--child",
        "--nx",
        str(args.nx),
        "--ny",
        str(args.ny),
        "--runs",
        str(args.runs),
        "--chunk",
        str(args.chunk),
        "--devices",
        str(args.devices),
        "--record",
        str(args.record),
    ]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=tree)
    if proc.returncode != 0:
        raise RuntimeError(f"child on {tree} failed:\n{proc.stderr[-4000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def export(rev: str, dest: Path) -> str:
    """`tunnel_jax` of git revision `rev` into `dest`; returns the commit."""
    commit = subprocess.run(
        ["git", "rev-parse", "--short", rev],
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    archive = subprocess.run(
        ["git", "archive", commit, "tunnel_jax"],
        cwd=ROOT,
        check=True,
        capture_output=True,
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return commit


# -------------------------------------------------------------------- report
def _fmt(c: dict) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(c.items(), key=lambda kv: -kv[1]))


def simd_lanes() -> tuple[int, str, float]:
    """(float64 lanes of the widest vector unit, the CPU's model name, its clock
    in MHz or 0), from /proc/cpuinfo: 8 lanes with AVX-512, 4 with AVX2, else 2."""
    model, flags, mhz = "unknown", set(), 0.0
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name") and model == "unknown":
                model = line.split(":", 1)[1].strip()
            if line.startswith("flags") and not flags:
                flags = set(line.split(":", 1)[1].split())
            if line.startswith("cpu MHz") and not mhz:
                mhz = float(line.split(":", 1)[1])
    except OSError:
        pass
    lanes = 8 if "avx512f" in flags else 4 if "avx2" in flags else 2
    return lanes, model, mhz


def report(before: dict, after: dict, args, labels) -> None:
    cores = os.cpu_count() or 1
    lanes, model, mhz = simd_lanes()
    lanes = args.lanes or lanes
    ghz = args.ghz or (mhz / 1e3 if mhz else 2.1)
    peak = cores * ghz * 1e9 * lanes * 2  # float64 ops/s, an FMA counted as one
    n_pts, steps = after["points"], after["steps"]
    rows = [
        ("jaxpr, state ops per step (scaling.py)", "jaxpr_state"),
        ("jaxpr, per design per step", "jaxpr_design"),
    ]
    print(f"{'operations per RK4 step':44s} {labels[0]:>14s} {labels[1]:>14s}  change")
    for name, key in rows:
        b, a = sum(before[key].values()), sum(after[key].values())
        print(f"{name:44s} {b:14d} {a:14d}  {a / b - 1:+.1%}")
    hb, ha = (sum(r["float64"]["hlo"].values()) for r in (before, after))
    print(
        f"{'HLO, per design per step (what runs)':44s} {hb:14d} {ha:14d}  "
        f"{ha / hb - 1:+.1%}"
    )
    kb, ka = before["float64"]["kernels"], after["float64"]["kernels"]
    print(f"{'HLO kernels per step':44s} {kb:14d} {ka:14d}  {ka / kb - 1:+.1%}")
    for key in ("reads", "writes"):
        b, a = before["float64"][key], after["float64"][key]
        print(
            f"{'HLO batch arrays ' + key + ' per step':44s} {b:14d} {a:14d}  "
            f"{a / b - 1:+.1%}"
        )
    for label, r in zip(labels, (before, after), strict=True):
        print(f"\n{label}: jaxpr state ops {_fmt(r['jaxpr_state'])}")
        print(
            f"{label}: vector field {sum(r['jaxpr_rhs'].values())} "
            f"({_fmt(r['jaxpr_rhs'])})"
        )
        print(f"{label}: jaxpr per design {_fmt(r['jaxpr_design'])}")
        print(f"{label}: HLO per design {_fmt(r['float64']['hlo'])}")
    print(
        f"\nthroughput ({args.nx} x {args.ny} = {n_pts} points x {steps} steps, "
        f"{args.devices} devices, chunk {args.chunk}, min of {args.runs} runs; "
        f"{model}: bound {cores} cores x {ghz:.2f} GHz x {lanes} lanes x 2 FMA "
        "ports = "
        f"{peak / 1e9:.0f} G ops/s in float64, x2 in float32)"
    )
    print(
        f"{'':22s} {'wall s':>8s} {'steps/s':>10s} {'HLO ops':>8s} "
        f"{'bound steps/s':>14s} {'% bound':>8s} {'load':>10s}"
    )
    for label, r in zip(labels, (before, after), strict=True):
        for prec, lanes in (("float64", 1), ("float32", 2)):
            x = r[prec]
            wall = min(x["walls"])
            rate = n_pts * steps / wall
            ops = sum(x["hlo"].values())
            bound = peak * lanes / ops
            load = f"{min(x['loads']):.2f}-{max(x['loads']):.2f}"
            print(
                f"{label + ' ' + prec:22s} {wall:8.4f} {rate:10.3g} {ops:8d} "
                f"{bound:14.3g} {rate / bound:8.0%} {load:>10s}"
            )
    print("\naccuracy (whole map, max relative difference)")
    for key, name in (("a", "a_c/g"), ("u", "u2/(2 l_x)")):
        b64, a64 = (np.asarray(r["float64"][key]) for r in (before, after))
        d = np.max(np.abs(a64 - b64) / np.abs(b64))
        print(f"  {name:10s} float64 {labels[1]} vs {labels[0]}: {d:.1e}")
        for label, r in zip(labels, (before, after), strict=True):
            x64, x32 = (np.asarray(r[p][key]) for p in ("float64", "float32"))
            d32 = np.max(np.abs(x32 - x64) / np.abs(x64))
            print(f"  {name:10s} float32 vs float64 ({label}): {d32:.1e}")
    print(f"load average at the end: {os.getloadavg()[0]:.2f} on {cores} cores")


def parse(argv=None):
    from map_throughput import DEFAULT_RECORD

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--before",
        default=None,
        help="git revision of the 'before' tree (default: merge base with main)",
    )
    ap.add_argument("--nx", type=int, default=41)
    ap.add_argument("--ny", type=int, default=41)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--chunk", type=int, default=2048)
    ap.add_argument("--devices", type=int, default=os.cpu_count() or 1)
    ap.add_argument(
        "--ghz",
        type=float,
        default=None,
        help="clock for the flop bound (default: cpu MHz of /proc/cpuinfo, else 2.1)",
    )
    ap.add_argument(
        "--lanes",
        type=int,
        default=0,
        help="float64 SIMD lanes (default: from /proc/cpuinfo)",
    )
    ap.add_argument("--record", type=Path, default=DEFAULT_RECORD)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    return ap.parse_args(argv)


def main(argv=None):
    args = parse(argv)
    if args.child:
        print(json.dumps(child(args)))
        return None
    rev = args.before
    if rev is None:
        rev = subprocess.run(
            ["git", "merge-base", "HEAD", "main"],
            cwd=ROOT,
            check=True,
            capture_output=True,
            text=True,
        ).stdout.strip()
    print(f"load average {os.getloadavg()[0]:.2f} at start ({os.cpu_count()} cores)")
    with tempfile.TemporaryDirectory() as tmp:
        commit = export(rev, Path(tmp))
        before = run_child(Path(tmp), args)
    after = run_child(ROOT, args)
    head = subprocess.run(
        ["git", "describe", "--always", "--dirty"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    ).stdout.strip()
    print(f"before: tunnel_jax of {commit}; after: the checkout ({head})\n")
    report(before, after, args, ("before", "after"))
    return before, after


if __name__ == "__main__":
    main()
