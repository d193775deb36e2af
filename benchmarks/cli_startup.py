"""Time the command line's start-up against the import of JAX itself.

    python benchmarks/cli_startup.py [--runs 5] [--baseline-src PATH] [--json OUT]

Every row is a new Python process, timed from its start to its exit (wall clock),
`--runs` times, the rows interleaved run by run so that a change of load touches
them all alike; the table gives the median, the fastest and the slowest run:

1. `python -c "import jax, diffrax"`: the reference (goal: every `tunnel-jax`
   row below half of it);
2. `python -c "import tunnel_jax"`: the package, whose names load on first use;
3. `tunnel-jax --version`, `--help`, `map --help`, an argparse error
   (`map --x`) and a malformed `--set` (`simulate --set T_h=abc`), run as the
   console script runs them (`from tunnel_jax.cli import main`) from the root of
   this checkout, so that its `tunnel_jax` is the one imported;
4. with `--baseline-src PATH` (a checkout of an earlier tunnel-jax), rows 2-3 of
   that version, side by side.

The column `jax` says whether the process imported `jax` (read from one extra run
under `python -X importtime`).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]

# The console script's own code (see pyproject.toml [project.scripts]).
_SCRIPT = "import sys; from tunnel_jax.cli import main; sys.exit(main())"

COMMANDS = {
    "tunnel-jax --version": ["--version"],
    "tunnel-jax --help": ["--help"],
    "tunnel-jax map --help": ["map", "--help"],
    "tunnel-jax map --x (argument error)": ["map", "--x"],
    "tunnel-jax simulate --set T_h=abc": ["simulate", "--set", "T_h=abc"],
}


def rows(baseline: Path | None) -> list[tuple[str, list[str], Path]]:
    """The processes to time: (label, argv, working folder).

    **Arguments:**

    - `baseline`: the root of an earlier checkout, or None.

    **Returns:**

    One (label, argv, cwd) per row, the reference first.
    """
    py = sys.executable
    out = [('python -c "import jax, diffrax"', [py, "-c", "import jax, diffrax"], ROOT)]
    trees = [("", ROOT)] + ([(" [baseline]", baseline)] if baseline else [])
    for tag, tree in trees:
        out.append(
            (
                f'python -c "import tunnel_jax"{tag}',
                [py, "-c", "import tunnel_jax"],
                tree,
            )
        )
        for label, args in COMMANDS.items():
            out.append((label + tag, [py, "-c", _SCRIPT, *args], tree))
    return out


def run_once(argv: list[str], cwd: Path) -> tuple[float, int]:
    """One process, timed from start to exit.

    **Arguments:**

    - `argv`: the command; `cwd`: its working folder.

    **Returns:**

    (wall seconds, exit code).
    """
    t = time.perf_counter()
    p = subprocess.run(argv, cwd=cwd, capture_output=True, text=True)
    return time.perf_counter() - t, p.returncode


def imports_jax(argv: list[str], cwd: Path) -> bool:
    """Whether the command imports `jax` (from `python -X importtime`).

    **Arguments:**

    - `argv`: the command (a Python one); `cwd`: its working folder.

    **Returns:**

    True if `jax` appears among the imported modules.
    """
    p = subprocess.run(
        [argv[0], "-X", "importtime", *argv[1:]],
        cwd=cwd,
        capture_output=True,
        text=True,
    )
    names = {
        line.rsplit("|", 1)[-1].strip()
        for line in p.stderr.splitlines()
        if line.startswith("import time:")
    }
    return "jax" in names


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="runs per row (default 5)")
    ap.add_argument(
        "--baseline-src",
        type=Path,
        metavar="PATH",
        help="root of an earlier checkout, timed side by side",
    )
    ap.add_argument("--json", type=Path, metavar="OUT", help="write the rows as JSON")
    args = ap.parse_args(argv)
    todo = rows(args.baseline_src.resolve() if args.baseline_src else None)
    times: dict[str, list[float]] = {label: [] for label, _, _ in todo}
    codes: dict[str, int] = {}
    for label, cmd, cwd in todo:  # one warm-up run each (file cache), not counted
        codes[label] = run_once(cmd, cwd)[1]
    for _ in range(args.runs):
        for label, cmd, cwd in todo:
            times[label].append(run_once(cmd, cwd)[0])
    jax = {label: imports_jax(cmd, cwd) for label, cmd, cwd in todo}
    ref = statistics.median(times[todo[0][0]])
    print(f"{args.runs} runs per row, interleaved; python {sys.version.split()[0]}")
    print(
        f"{'command':50s} {'median s':>8s} {'min s':>6s} {'max s':>6s} "
        f"{'/ jax':>6s} {'exit':>4s}  jax"
    )
    print("-" * 92)
    result = []
    for label, _, _ in todo:
        t = times[label]
        med = statistics.median(t)
        print(
            f"{label:50s} {med:8.3f} {min(t):6.3f} {max(t):6.3f} {med / ref:6.2f} "
            f"{codes[label]:4d}  {'yes' if jax[label] else 'no'}"
        )
        result.append(
            {
                "command": label,
                "median_s": med,
                "runs_s": t,
                "exit": codes[label],
                "imports_jax": jax[label],
            }
        )
    mine = [r for r in result[1:] if "[baseline]" not in r["command"]]
    worst = max(r["median_s"] for r in mine if r["command"].startswith("tunnel-jax"))
    ok = worst < 0.5 * ref and not any(r["imports_jax"] for r in mine)
    print(
        f"slowest tunnel-jax row / import of jax and diffrax: {worst / ref:.2f} "
        f"(goal < 0.5, no jax imported): {'met' if ok else 'NOT met'}"
    )
    if args.json:
        args.json.write_text(json.dumps({"runs": args.runs, "rows": result}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
