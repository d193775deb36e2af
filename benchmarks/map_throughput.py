"""Throughput of a T_h-eta_I peak map: tunnel-jax against a scipy loop and numba.

    python benchmarks/map_throughput.py [--nx 41 --ny 41] [--record PATH]
                                        [--precision both|float64|float32]

Everything runs in one process on the same record and grid: content c2, hardening
(beta = -0.5, gamma = 0.25), u_y = 0.2 m, eta_h = 0.1, T_is = 2 s, zeta_is = 0.1,
T_h from 0.5 to 3.0 s and eta_I from 0 to 0.5. The methods:

1. tunnel-jax: `jit(vmap(tj.peaks))` over the grid, in chunks of `--chunk` points
   (`lax.map`) on each of `--devices` host devices (`shard_map`), in float64 and
   float32; and the plain `jit(vmap(tj.peaks))` on one device for comparison;
2. what a user gets without knowing any flag, each in a new process with a clean
   environment: `performance_map` with its defaults (the wall of a second call), and
   the `tunnel-jax map` command (wall of the nx x ny run minus that of a 2 x 2 run);
3. numba: a compiled fixed-step RK4 loop over the grid (benchmarks/_reference_loops.py);
4. scipy: one `solve_ivp` per point, timed on a random sample and extrapolated.

Each is checked against `tj.simulate` (adaptive Tsit5, rtol 1e-10) on a random sample
of grid points: a comparison is fair only where every method is within 0.1 %.

The XLA flags (multi-output fusion, 512-bit vectors, one host device per core) are
set before jax starts; `--xla-flags none` runs without them.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import threading
import time
from pathlib import Path

import numpy as np


HERE = Path(__file__).resolve().parent
DEFAULT_RECORD = (
    HERE.parents[1]
    / "shared"
    / "records"
    / "kobe_takarazuka_000.slammer_full_cmps2.txt"
)
#: Flags of the tuned runs: XLA:CPU's multi-output fusion (off by default) fuses a
#: whole RK4 step into a few kernels; 512-bit vectors use all of AVX-512.
TUNED_XLA_FLAGS = (
    "--xla_backend_extra_options=xla_cpu_use_multi_output_fusion "
    "--xla_cpu_prefer_vector_width=512"
)
ACCURACY = 1e-3  # fair comparison: every method within 0.1 % of the reference
F32_ACCURACY = 5e-3  # float32 against float64 on the whole map

sys.path.insert(0, str(HERE))


# ------------------------------------------------------------------ set-up
def configure_xla(flags: str, devices: int) -> str:
    """Put XLA flags in the environment; must run before jax starts its backend.

    `import tunnel_jax` adds the tuned flags itself (tunnel_jax/_config.py);
    `flags = "none"` switches that off (TUNNEL_JAX_XLA_DEFAULTS=0)."""
    parts = [os.environ.get("XLA_FLAGS", "")]
    if flags == "tuned":
        parts.append(TUNED_XLA_FLAGS)
    else:
        os.environ["TUNNEL_JAX_XLA_DEFAULTS"] = "0"
    if devices > 1:
        parts.append(f"--xla_force_host_platform_device_count={devices}")
    os.environ["XLA_FLAGS"] = " ".join(p for p in parts if p).strip()
    return os.environ["XLA_FLAGS"]


def problem(record_path=DEFAULT_RECORD, dt=0.01, units="cm/s2"):
    """The map's structure, base design and record (issue 4's set-up)."""
    import tunnel_jax as tj

    tj.configure(host_devices="all", compilation_cache=True, xla_cpu_flags=True)

    structure = tj.Structure.content("c2")
    design = tj.Design(T_is=2.0, zeta_is=0.1, eta_h=0.1, beta=-0.5, gamma=0.25, u_y=0.2)
    record = tj.read_record(record_path, dt=dt, units=units)
    return structure, design, record


def grid(nx: int, ny: int, T_h=(0.5, 3.0), eta_I=(0.0, 0.5)):
    """Flattened (T_h, eta_I) grid points, T_h varying slowest."""
    T, E = np.meshgrid(np.linspace(*T_h, nx), np.linspace(*eta_I, ny), indexing="ij")
    return T.ravel(), E.ravel()


def reference_params(structure, design, T_h, eta_I) -> dict:
    """The parameters of benchmarks/_reference_loops.py, with T_h and eta_I arrays."""
    from _reference_loops import PARAM_NAMES

    p = {}
    for k in PARAM_NAMES:
        src = structure if hasattr(structure, k) else design
        p[k] = np.asarray(getattr(src, k), dtype=float)
    p["T_h"] = np.asarray(T_h, dtype=float)
    p["eta_I"] = np.asarray(eta_I, dtype=float)
    return p


# ---------------------------------------------------------------- tunnel-jax
def cast(tree, dtype):
    """Every floating leaf of `tree` (parameters, record) in `dtype`."""
    import equinox as eqx
    import jax
    import jax.numpy as jnp

    def one(x):
        if eqx.is_array(x) and jnp.issubdtype(x.dtype, jnp.floating):
            return x.astype(dtype)
        return x

    return jax.tree.map(one, tree)


class TunnelJaxMap:
    """`jit(vmap(tj.peaks))` over a (T_h, eta_I) grid, optionally chunked and sharded.

    **Arguments:**

    - `structure`, `design`, `record`: the problem.
    - `dtype`: `jnp.float64` or `jnp.float32` (parameters and record are cast).
    - `chunk`: points per `vmap` batch (`lax.map` over batches); None: one batch.
    - `devices`: host devices to shard the points over (`shard_map`).
    - `shard`: use `shard_map` (default: when `devices` > 1); otherwise plain jit.
    """

    def __init__(
        self, structure, design, record, *, dtype, chunk=None, devices=1, shard=None
    ):
        import jax
        import jax.numpy as jnp
        from jax.sharding import NamedSharding, PartitionSpec

        import tunnel_jax as tj

        tj.configure(host_devices="all", compilation_cache=True, xla_cpu_flags=True)

        self.dtype = jnp.dtype(dtype)
        S, D, R = cast((structure, design, record), self.dtype)

        def one(T, E):
            pk = tj.peaks(S, D.replace(T_h=T, eta_I=E), R)
            return pk.a_c_max_g, pk.u2_norm, pk.failed

        def local(T, E):
            if chunk is None or chunk >= T.shape[0]:
                return jax.vmap(one)(T, E)
            return jax.lax.map(lambda te: one(*te), (T, E), batch_size=chunk)

        self.devices = devices
        if shard is None:
            shard = devices > 1
        if shard:
            mesh = jax.make_mesh((devices,), ("p",))
            spec = PartitionSpec("p")
            self.sharding = NamedSharding(mesh, spec)
            local = jax.shard_map(
                local, mesh=mesh, in_specs=(spec, spec), out_specs=spec
            )
        else:
            self.sharding = None
        self.fn = jax.jit(local)
        self.one = one
        self.compiled = None

    def inputs(self, T_h, eta_I):
        """Grid arrays in the map's dtype, padded to a multiple of the devices."""
        import jax
        import jax.numpy as jnp

        n = len(T_h)
        pad = (-n) % self.devices
        T = np.concatenate([T_h, np.full(pad, T_h[-1])])
        E = np.concatenate([eta_I, np.full(pad, eta_I[-1])])
        T, E = jnp.asarray(T, self.dtype), jnp.asarray(E, self.dtype)
        if self.sharding is not None:
            T, E = jax.device_put(T, self.sharding), jax.device_put(E, self.sharding)
        return T, E, n

    def compile(self, T_h, eta_I) -> float:
        """Lower and compile for this grid; returns the seconds it took."""
        T, E, _ = self.inputs(T_h, eta_I)
        t0 = time.perf_counter()
        self.compiled = self.fn.lower(T, E).compile()
        return time.perf_counter() - t0

    def __call__(self, T_h, eta_I):
        """(a_c/g, u2/(2 l_x), failed) over the grid, as numpy arrays."""
        T, E, n = self.inputs(T_h, eta_I)
        f = self.compiled if self.compiled is not None else self.fn
        out = f(T, E)
        return tuple(np.asarray(x)[:n] for x in out)


def float_dtypes(fn, *args) -> set[str]:
    """Floating dtypes of every value in the jaxpr of fn(*args), sub-jaxprs included."""
    import jax

    found = set()

    def visit(jaxpr):
        for v in list(jaxpr.invars) + list(jaxpr.constvars) + list(jaxpr.outvars):
            aval = getattr(v, "aval", None)
            if aval is not None and np.issubdtype(aval.dtype, np.floating):
                found.add(str(aval.dtype))
        for eqn in jaxpr.eqns:
            for v in list(eqn.outvars) + list(eqn.invars):
                aval = getattr(v, "aval", None)
                if aval is not None and hasattr(aval, "dtype"):
                    if np.issubdtype(aval.dtype, np.floating):
                        found.add(str(aval.dtype))
            for sub in _sub_jaxprs(list(eqn.params.values())):
                visit(sub)

    visit(jax.make_jaxpr(fn)(*args).jaxpr)
    return found


def _sub_jaxprs(values):
    from jax.extend.core import ClosedJaxpr, Jaxpr

    for v in values:
        if isinstance(v, ClosedJaxpr):
            yield v.jaxpr
        elif isinstance(v, Jaxpr):
            yield v
        elif isinstance(v, tuple | list):
            yield from _sub_jaxprs(v)


def loop_carry_layout(compiled_text: str) -> tuple[int, set[str]]:
    """Floating arrays carried by the largest while loop of an HLO module, and their
    shapes: a struct of arrays has one 1-D array per state component."""
    import re

    best = (0, set())
    for line in compiled_text.splitlines():
        if " while(" not in line or "=" not in line:
            continue
        shape = line.split("=", 1)[1].split(" while(")[0]
        arrays = re.findall(r"(f(?:32|64)\[[\d,]*\])", shape)
        if len(arrays) > best[0]:
            best = (len(arrays), set(arrays))
    return best


# ------------------------------------------------------------------ reference
def reference_peaks(structure, design, record, T_h, eta_I, rtol=1e-10, atol=1e-12):
    """(a_c/g, u2/(2 l_x)) of `tj.simulate` at tight tolerance, point by point."""
    import tunnel_jax as tj

    tj.configure(host_devices="all", compilation_cache=True, xla_cpu_flags=True)

    out = []
    for T, E in zip(T_h, eta_I, strict=True):
        pk = tj.simulate(
            structure,
            design.replace(T_h=float(T), eta_I=float(E)),
            record,
            rtol=rtol,
            atol=atol,
            method="adaptive",
        ).peaks
        out.append((float(pk.a_c_max_g), float(pk.u2_norm)))
    return np.array(out)


def max_rel_error(values, ref):
    """Largest |value / ref - 1| per column."""
    return np.max(np.abs(np.asarray(values) / ref - 1), axis=0)


# --------------------------------------------------------------- RSS sampling
class PeakRSS:
    """Peak resident memory while the block runs, sampled every 2 ms (psutil).

    `increment` is the peak minus the resident memory when the block started.
    """

    def __enter__(self):
        import psutil

        self._proc = psutil.Process()
        self.start = self.peak = self._proc.memory_info().rss
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)
        self._thread.start()
        return self

    def _sample(self):
        while not self._stop.is_set():
            self.peak = max(self.peak, self._proc.memory_info().rss)
            time.sleep(0.002)

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        self.peak = max(self.peak, self._proc.memory_info().rss)

    @property
    def increment(self) -> int:
        return self.peak - self.start


# -------------------------------------------------------------------- methods
class Row:
    """One line of the results table."""

    def __init__(self, name, wall, compile_s, n_points, n_steps, rss, err, note=""):
        self.name, self.wall, self.compile_s = name, wall, compile_s
        self.n_points, self.n_steps, self.rss, self.err = n_points, n_steps, rss, err
        self.note = note

    @property
    def accurate(self) -> bool:
        return bool(max(self.err) <= ACCURACY)


def time_runs(fn, runs):
    """Median wall time of `runs` calls of fn(), all (wall, process CPU) times, and
    the last result. CPU / wall shows how many cores the method kept busy."""
    times = []
    out = None
    for _ in range(runs):
        c0, t0 = time.process_time(), time.perf_counter()
        out = fn()
        times.append((time.perf_counter() - t0, time.process_time() - c0))
    return statistics.median(t for t, _ in times), times, out


def _runs_note(times) -> str:
    walls = " ".join(f"{t:.3f}" for t, _ in times)
    cores = statistics.median(c / t for t, c in times)
    return f"runs {walls} s, CPU/wall {cores:.2f}"


def run_tunnel_jax(name, tjmap, T, E, sample, ref, runs, n_steps):
    with PeakRSS() as mem:
        compile_s = tjmap.compile(T, E)
        wall, times, out = time_runs(lambda: tjmap(T, E), runs)
    a, u, failed = out
    if failed.any():
        raise RuntimeError(f"{name}: {int(failed.sum())} grid points failed.")
    err = max_rel_error(np.stack([a[sample], u[sample]], axis=1), ref)
    note = _runs_note(times)
    return Row(name, wall, compile_s, len(T), n_steps, mem.increment, err, note), a, u


def run_numba(structure, design, record, T, E, sample, ref, runs, n_steps):
    import numba
    from _reference_loops import numba_peaks, numba_prepare

    s = structure
    accel, dt = np.asarray(record.accel, float), float(record.dt)
    with PeakRSS() as mem:
        prepared = numba_prepare(reference_params(s, design, T, E))
        t0 = time.perf_counter()
        numba_peaks(tuple(x[:1] for x in prepared), accel[:3], dt)  # compile
        compile_s = time.perf_counter() - t0
        wall, times, out = time_runs(lambda: numba_peaks(prepared, accel, dt), runs)
    vals = np.stack([out[:, 0] / float(s.g), out[:, 1] / (2 * float(s.l_x))], axis=1)
    err = max_rel_error(vals[sample], ref)
    note = f"{numba.get_num_threads()} threads; {_runs_note(times)}"
    row = Row(
        "numba RK4 prange, h = dt",
        wall,
        compile_s,
        len(T),
        n_steps,
        mem.increment,
        err,
        note,
    )
    return row, vals


def run_scipy(
    structure, design, record, T, E, points, sample, ref, n_steps, *, method, rtol, atol
):
    from _reference_loops import scipy_peaks

    s = structure
    accel, dt = np.asarray(record.accel, float), float(record.dt)
    per_point, vals, nfev = [], [], []
    with PeakRSS() as mem:
        for i in points:
            p = reference_params(s, design, T[i], E[i])
            t0 = time.perf_counter()
            a, u, nf = scipy_peaks(p, accel, dt, method=method, rtol=rtol, atol=atol)
            per_point.append(time.perf_counter() - t0)
            vals.append((a / float(s.g), u / (2 * float(s.l_x))))
            nfev.append(nf)
    vals = np.array(vals)
    # `points` starts with the error sample.
    err = max_rel_error(vals[: len(sample)], ref)
    mean = statistics.fmean(per_point)
    wall = mean * len(T)
    note = (
        f"EXTRAPOLATED: {len(points)} random points timed, {mean:.2f} s/point "
        f"(min {min(per_point):.2f}, max {max(per_point):.2f}) x {len(T)} points; "
        f"{method} rtol {rtol:g} atol {atol:g}, {statistics.fmean(nfev):.0f} "
        "RHS evaluations per point"
    )
    row = Row(
        f"scipy solve_ivp {method} loop",
        wall,
        0.0,
        len(T),
        n_steps,
        mem.increment,
        err,
        note,
    )
    return row


# ---------------------------------------------------------------------- output
def machine() -> str:
    model = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores, {platform.system()} {platform.machine()}"


def versions() -> str:
    import importlib.metadata as md

    names = ("jax", "jaxlib", "diffrax", "equinox", "numpy", "scipy", "numba", "psutil")
    out = []
    for n in names:
        try:
            out.append(f"{n} {md.version(n)}")
        except md.PackageNotFoundError:
            out.append(f"{n} -")
    return ", ".join(out)


def print_table(rows, base):
    head = (
        f"{'method':<44} {'wall s':>8} {'compile s':>9} {'sims/s':>9} "
        f"{'steps/s':>9} {'RSS MB':>7} {'err a_c/g':>9} {'err u2n':>9} "
        f"{'tj64 x':>7}  ok"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        sims = r.n_points / r.wall
        ratio = r.wall / base.wall
        ok = "yes" if r.accurate else "NO"
        print(
            f"{r.name:<44} {r.wall:8.3f} {r.compile_s:9.2f} {sims:9.3g} "
            f"{sims * r.n_steps:9.3g} {r.rss / 2**20:7.0f} {r.err[0]:9.1e} "
            f"{r.err[1]:9.1e} {ratio:7.3g}  {ok}"
        )
    print()
    print("tj64 x: wall time of the method / wall time of tunnel-jax float64 (how many")
    print("times faster tunnel-jax float64 is). steps/s: grid points x record steps")
    print("(n - 1 steps of dt) per second. err: max relative error on the reference")
    print("sample. RSS MB: peak resident-memory increment while the method ran")
    print("(compilation included).")
    for r in rows:
        if r.note:
            print(f"  {r.name}: {r.note}")
    bad = [r.name for r in rows if not r.accurate]
    if bad:
        print(
            f"NOT A FAIR COMPARISON: {', '.join(bad)} not within {ACCURACY:.1%} "
            "of the reference."
        )
    else:
        print(
            f"All methods are within {ACCURACY:.1%} of the reference: the comparison "
            "is at equal accuracy."
        )


# ------------------------------------------------- what a user gets by default
_DEFAULTS_CHILD = """
import json, sys, time
import numpy as np
import tunnel_jax as tj
tj.configure(host_devices="all", compilation_cache=True, xla_cpu_flags=True)
rec = tj.read_record(sys.argv[1], dt=float(sys.argv[2]), units=sys.argv[3])
s = tj.Structure.content("c2")
d = tj.Design(T_is=2.0, zeta_is=0.1, eta_h=0.1, beta=-0.5, gamma=0.25, u_y=0.2)
x = ("T_h", np.linspace(0.5, 3.0, int(sys.argv[4])))
y = ("eta_I", np.linspace(0.0, 0.5, int(sys.argv[5])))
import jax
walls = []
for _ in range(int(sys.argv[7])):
    t = time.perf_counter()
    ds = tj.performance_map(s, d, rec, x, y, progress=False)
    walls.append(time.perf_counter() - t)
np.savez(sys.argv[6], a=ds["a_c_max_g"].values.ravel(), u=ds["u2_norm"].values.ravel())
print(json.dumps({"walls": walls, "devices": len(jax.devices())}))
"""


def _clean_env(cache: str = "off") -> dict:
    """The environment of a new user: no XLA_FLAGS or tunnel-jax settings."""
    env = {
        k: v for k, v in os.environ.items() if not k.startswith(("XLA_", "TUNNEL_JAX_"))
    }
    env["TUNNEL_JAX_CACHE_DIR"] = cache
    env["PYTHONPATH"] = str(HERE.parent)
    return env


def run_library_defaults(args, T, E, sample, ref, n_steps):
    """`performance_map` with its defaults, in a fresh process as a notebook would
    call it: the wall of the second call (the first compiles)."""
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "map.npz"
        argv = [
            sys.executable,
            "-c",
            _DEFAULTS_CHILD,
            str(args.record),
            str(args.dt),
            args.units,
            str(args.nx),
            str(args.ny),
            str(out),
            str(max(2, args.runs)),
        ]
        proc = subprocess.run(argv, env=_clean_env(), capture_output=True, text=True)
        if proc.returncode:
            raise RuntimeError(proc.stderr[-3000:])
        got = json.loads(proc.stdout.strip().splitlines()[-1])
        z = np.load(out)
        a, u = z["a"], z["u"]
    walls = got["walls"]
    wall = statistics.median(walls[1:])
    err = max_rel_error(np.stack([a[sample], u[sample]], axis=1), ref)
    note = (
        f"fresh process, no flags set by the user; {got['devices']} device(s); "
        f"calls {' '.join(f'{w:.3f}' for w in walls)} s (the first compiles)"
    )
    row = Row(
        "performance_map, defaults (new process)",
        wall,
        walls[0] - wall,
        len(T),
        n_steps,
        0,
        err,
        note,
    )
    return row, a, u


def run_cli_map(args, T, E, n_steps, lib) -> Row:
    """`tunnel-jax map` as a user runs it: compute time = wall of the nx x ny run
    minus the wall of a 2 x 2 run (import, record, compile and references are in
    both), each a new process with the compilation cache off."""
    import subprocess

    def wall(nx, ny):
        cmd = [
            sys.executable,
            "-m",
            "tunnel_jax.cli",
            "map",
            "--record",
            str(args.record),
            "--dt",
            str(args.dt),
            "--units",
            args.units,
            "--x",
            f"T_h=0.5:3.0:{nx}",
            "--y",
            f"eta_I=0:0.5:{ny}",
            "--set",
            "beta=-0.5",
            "--set",
            "u_y=0.2",
            "--set",
            "eta_h=0.1",
            "--set",
            "gamma=0.25",
            "--set",
            "zeta_is=0.1",
            "--json",
        ]
        t = time.perf_counter()
        proc = subprocess.run(cmd, env=_clean_env(), capture_output=True, text=True)
        took = time.perf_counter() - t
        if proc.returncode:
            raise RuntimeError(proc.stderr[-3000:])
        return took, json.loads(proc.stdout)

    small = statistics.median(wall(2, 2)[0] for _ in range(2))
    big, summary = wall(args.nx, args.ny)
    compute = big - small
    # The CLI prints the grid minima: compare them with those of the library map.
    a, u = lib
    err = np.array(
        [
            abs(summary["min_a_c_max_g"] / np.nanmin(a) - 1),
            abs(summary["min_u2_norm"] / np.nanmin(u) - 1),
        ]
    )
    note = (
        f"wall {big:.2f} s ({args.nx} x {args.ny}) - {small:.2f} s (2 x 2), "
        "new processes, no flags set by the user; err: its grid minima against "
        "those of performance_map"
    )
    return Row(
        "tunnel-jax map (CLI, defaults)", compute, 0.0, len(T), n_steps, 0, err, note
    )


# ------------------------------------------------------------------------ main
def parse(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--nx", type=int, default=41, help="T_h points (0.5-3.0 s)")
    ap.add_argument("--ny", type=int, default=41, help="eta_I points (0-0.5)")
    ap.add_argument("--record", type=Path, default=DEFAULT_RECORD)
    ap.add_argument("--dt", type=float, default=0.01, help="record sample interval")
    ap.add_argument("--units", default="cm/s2", help="record units: cm/s2, m/s2, g")
    ap.add_argument(
        "--precision", choices=("both", "float64", "float32"), default="both"
    )
    ap.add_argument("--chunk", type=int, default=2048, help="points per vmap batch")
    ap.add_argument(
        "--devices",
        type=int,
        default=os.cpu_count() or 1,
        help="host devices to shard over (default one per core)",
    )
    ap.add_argument("--xla-flags", choices=("tuned", "none"), default="tuned")
    ap.add_argument("--runs", type=int, default=3, help="timed runs per method (>=3)")
    ap.add_argument("--error-points", type=int, default=8)
    ap.add_argument("--scipy-points", type=int, default=20)
    ap.add_argument("--scipy-method", default="RK45")
    ap.add_argument("--scipy-rtol", type=float, default=1e-3)
    ap.add_argument("--scipy-atol", type=float, default=1e-6)
    ap.add_argument(
        "--skip", nargs="*", default=(), choices=("numba", "scipy", "plain", "defaults")
    )
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.runs < 3:
        ap.error("--runs must be >= 3 (the wall time is a median)")
    if args.error_points < 8 or args.scipy_points < max(20, args.error_points):
        ap.error("need --error-points >= 8 and --scipy-points >= max(20, error points)")
    return args


def main(argv=None):
    args = parse(argv)
    flags = configure_xla(args.xla_flags, args.devices)

    import jax

    import tunnel_jax as tj

    tj.configure(host_devices="all", compilation_cache=True, xla_cpu_flags=True)

    structure, design, record = problem(args.record, args.dt, args.units)
    T, E = grid(args.nx, args.ny)
    n_pts, n_steps = len(T), record.n - 1
    rng = np.random.default_rng(args.seed)
    points = rng.choice(n_pts, size=min(args.scipy_points, n_pts), replace=False)
    sample = points[: args.error_points]

    print(f"machine : {machine()}; load average {os.getloadavg()[0]:.2f} at start")
    print(f"versions: {versions()}")
    print(f"XLA_FLAGS='{flags}'  devices: {jax.devices()}")
    print(
        f"record  : {record.name}, {record.n} samples, dt {float(record.dt):g} s, "
        f"PGA {float(record.pga) / tj.G_RECORD:.3f} g"
    )
    print(
        f"grid    : {args.nx} x {args.ny} = {n_pts} points (T_h 0.5-3.0 s, eta_I "
        f"0-0.5), content c2, beta -0.5, gamma 0.25, u_y 0.2 m, eta_h 0.1, T_is 2 s"
    )
    t0 = time.perf_counter()
    ref = reference_peaks(structure, design, record, T[sample], E[sample])
    print(
        f"reference: tj.simulate (Tsit5, rtol 1e-10, atol 1e-12) at {len(sample)} "
        f"random grid points, {time.perf_counter() - t0:.1f} s\n"
    )

    rows, maps = [], {}
    precisions = (
        ("float64", "float32") if args.precision == "both" else (args.precision,)
    )
    for prec in precisions:
        tjmap = TunnelJaxMap(
            structure,
            design,
            record,
            dtype=prec,
            chunk=args.chunk,
            devices=args.devices,
        )
        name = f"tunnel-jax {prec} ({args.devices} dev, chunk {args.chunk})"
        row, a, u = run_tunnel_jax(name, tjmap, T, E, sample, ref, args.runs, n_steps)
        rows.append(row)
        maps[prec] = (a, u, tjmap)
    if "defaults" not in args.skip:
        row, a_lib, u_lib = run_library_defaults(args, T, E, sample, ref, n_steps)
        rows.append(row)
        rows.append(run_cli_map(args, T, E, n_steps, (a_lib, u_lib)))
    if "plain" not in args.skip:
        tjmap = TunnelJaxMap(structure, design, record, dtype="float64")
        row, *_ = run_tunnel_jax(
            "tunnel-jax float64 plain jit(vmap), 1 dev",
            tjmap,
            T,
            E,
            sample,
            ref,
            args.runs,
            n_steps,
        )
        rows.append(row)
    if "numba" not in args.skip:
        row, _ = run_numba(
            structure, design, record, T, E, sample, ref, args.runs, n_steps
        )
        rows.append(row)
    if "scipy" not in args.skip:
        rows.append(
            run_scipy(
                structure,
                design,
                record,
                T,
                E,
                points,
                sample,
                ref,
                n_steps,
                method=args.scipy_method,
                rtol=args.scipy_rtol,
                atol=args.scipy_atol,
            )
        )

    print_table(rows, rows[0])
    print()
    if "float32" in maps:
        tjmap = maps["float32"][2]
        Tj, Ej, _ = tjmap.inputs(T[:2], E[:2])
        kinds = float_dtypes(jax.vmap(tjmap.one), Tj, Ej)
        print(
            f"float32 jaxpr: floating dtypes {sorted(kinds)}"
            + ("" if kinds == {"float32"} else "  <-- NOT all float32")
        )
    if "float32" in maps and "float64" in maps:
        (a64, u64, _), (a32, u32, _) = maps["float64"], maps["float32"]
        d = max_rel_error(np.stack([a32, u32], 1), np.stack([a64, u64], 1))
        ok = "within" if max(d) <= F32_ACCURACY else "NOT within"
        print(
            f"float32 vs float64 on the whole map: max rel. diff a_c/g {d[0]:.1e}, "
            f"u2/(2 l_x) {d[1]:.1e} ({ok} {F32_ACCURACY:.1%})"
        )
    if "float64" in maps:
        text = maps["float64"][2].compiled.as_text()
        n_arr, shapes = loop_carry_layout(text)
        print(
            f"HLO layout: the time loop carries {n_arr} float arrays of shape(s) "
            f"{sorted(shapes)} (one chunk on one device): a struct of arrays, "
            "one 1-D array per state component."
        )
    import resource

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**10
    print(
        f"process peak RSS: {peak:.0f} MB; load average {os.getloadavg()[0]:.2f} "
        "at the end (other processes on this machine slow every method)"
    )
    return rows


if __name__ == "__main__":
    main()
