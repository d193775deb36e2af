"""`tune`: gradient-based HMDI design, optionally its Pareto front."""

from __future__ import annotations

import json
import sys
import time
from typing import Literal, cast

from ._common import (
    EXIT_SOLVER,
    InputError,
    build_parameters,
    check_output_file,
    load_record,
    parse_sets,
    stage,
    wrote,
)


#: The tuner's objectives (argparse checks the choice).
Objective = Literal["mean", "worst", "single"]


def cmd_tune(args) -> int:
    """`tunnel-jax tune`: gradient-based design, optionally a Pareto sweep."""
    from tunnel_jax import studies as _tune

    sets = parse_sets(args.set)
    bounds = _tune.parse_bounds(args.bounds or []) or None
    for name, (lo, hi) in (bounds or {}).items():
        sets.setdefault(name, 0.5 * (lo + hi))  # start mid-box unless --set says
    structure, design = build_parameters(args.content, sets)
    vary = _check_args(args)
    records, rule, full = _records(args)
    objective = cast(
        Objective,
        rule[0]
        if rule
        else (args.objective or ("single" if len(records) == 1 else "mean")),
    )
    kw = dict(system=args.system, starts=args.starts)
    t0 = time.perf_counter()
    stage(
        args,
        f"tune: {args.starts} starts over {', '.join(vary)} "
        f"({objective} over {len(records)} record(s)) ...",
    )
    result = _tune.tune(
        structure, design, records, objective, vary, bounds, args.limit_u2, **kw
    )
    stage(args, f"tune: done in {time.perf_counter() - t0:.1f} s")
    out = result.as_dict()
    if rule is not None:
        out["combination_rule"] = rule[1]
        stage(args, f"tune: {rule[1]}")
    if full is not None:
        out["full_records"] = window_check(
            args,
            result.structure,
            result.design,
            full,
            objective,
            out["a_c_max_g"],
            "tune",
        )
    written: list[tuple[str, str]] = []
    if args.pareto:
        out["pareto"] = _pareto(
            args,
            structure,
            design,
            records,
            objective,
            vary,
            bounds,
            result,
            kw,
            written,
        )
    stream = sys.stderr if args.json else sys.stdout
    if args.json:
        print(json.dumps(out))
    else:
        _print_result(
            args, out, records, vary, objective, rule, time.perf_counter() - t0
        )
    for path, what in written:
        wrote(path, what, file=stream)
    return _exit_code(args, result, out)


def _check_args(args) -> tuple[str, ...]:
    """The varied fields; refuses bad limits and output paths before any work."""
    vary = tuple(v.strip() for v in args.vary.split(",") if v.strip())
    if not vary:
        raise InputError("--vary: give at least one field, e.g. --vary T_h,eta_I")
    if args.limit_u2 is not None and not args.limit_u2 > 0:
        raise InputError(f"--limit-u2 {args.limit_u2:g}: the limit must be > 0")
    if args.pareto_points < 2:
        raise InputError(
            f"--pareto-points {args.pareto_points}: need at least 2 (the "
            "unconstrained optimum and one limit)"
        )
    if args.pareto:
        check_output_file(f"{args.pareto}.json", "--pareto")
        if len(vary) > 1:
            check_output_file(f"{args.pareto}.png", "--pareto")
    return vary


def _records(args):
    """The records (windowed) and the code's combination rule of a scaled suite
    (None without --scaled)."""
    if args.scaled:
        from ._assess import scaled_records

        if args.record:
            raise InputError("give either --record or --scaled, not both")
        window = args.window
        args.window = None
        full, scaled = scaled_records(args)
        args.window = window
        records = [r.window(window) for r in full] if window else full
        rule = scaled.combination_rule
        if args.objective and args.objective != rule[0]:
            raise InputError(
                f"--objective {args.objective}: the scaled suite asks "
                f"for {rule[0]} ({rule[1]})"
            )
        return records, rule, (full if window else None)
    if not args.record:
        raise InputError("give --record PATH (repeatable) or --scaled SUITE.nc")
    full = [load_record(args, path) for path in args.record]
    records = [r.window(args.window) for r in full] if args.window else full
    return records, None, (full if args.window else None)


#: The largest relative difference between the windowed objective and the same
#: design on the full records before `--window` warns.
WINDOW_TOLERANCE = 0.05


def window_check(args, structure, design, full, objective, windowed, what) -> dict:
    """The chosen design's peaks on the full records, beside the windowed value;
    a warning (stderr) when they differ by more than 5 %."""
    import numpy as np

    import tunnel_jax as tj

    pks = [tj.peaks(structure, design, r, args.system) for r in full]
    a = np.array([float(p.a_c_max_g) for p in pks])
    u = np.array([np.nan if p.u2_norm is None else float(p.u2_norm) for p in pks])
    a_full = float(a.max() if objective == "worst" else a.mean())
    diff = (a_full - windowed) / windowed
    res = {
        "window_s": float(args.window),
        "a_c_max_g": a_full,
        "a_c_max_g_windowed": float(windowed),
        "relative_difference": float(diff),
        "u2_norm": float(np.nanmax(u)) if np.isfinite(u).any() else None,
        "a_c_max_g_records": a.tolist(),
    }
    if abs(diff) > WINDOW_TOLERANCE:
        print(
            f"tunnel-jax {what}: warning: on the full records the chosen design "
            f"gives a_c/g = {a_full:.4g}, {100 * diff:+.1f} % from the "
            f"{args.window:g} s windows' {windowed:.4g}: the window changes the "
            "answer; drop --window or lengthen it",
            file=sys.stderr,
        )
    return res


def _pareto(
    args, structure, design, records, objective, vary, bounds, result, kw, written
) -> dict:
    """The Pareto sweep: its JSON and, with two fields, its plot over a map."""
    import matplotlib.pyplot as plt
    import numpy as np

    from tunnel_jax import studies as _tune

    stage(
        args,
        f"tune --pareto: sweeping the u2 limit ({args.pareto_points} "
        "limits, one tune each) ...",
    )
    front = _tune.pareto_front(
        structure,
        design,
        records,
        objective=objective,
        vary=vary,
        bounds=bounds,
        n=args.pareto_points,
        **kw,
    )
    with open(f"{args.pareto}.json", "w") as f:
        f.write(json.dumps(front.as_dict(), indent=1))
    written.append((f"{args.pareto}.json", "Pareto front (JSON)"))
    x, y = vary[0], vary[1] if len(vary) > 1 else None
    if y is not None:
        stage(args, f"tune --pareto: sensitivity map {x} x {y} (21 x 21) ...")
        (xl, xh), (yl, yh) = result.bounds[x], result.bounds[y]
        ds = _tune.sensitivity_map(
            structure,
            design,
            records[0],
            (x, np.linspace(xl, xh, 21)),
            (y, np.linspace(yl, yh, 21)),
            wrt=(x,),
            output=("a_c_max_g", "u2_norm"),
            system=args.system,
        )
        fig = _tune.plot_pareto(
            front, ds, f"{args.pareto}.png", title=f"{records[0].name}: Pareto front"
        )
        if fig is not None and hasattr(fig, "savefig"):
            plt.close(fig)
        written.append((f"{args.pareto}.png", "Pareto front plot"))
    return {
        "json": f"{args.pareto}.json",
        "png": f"{args.pareto}.png" if y is not None else None,
    }


def _print_result(args, out, records, vary, objective, rule, elapsed) -> None:
    names = ", ".join(r.name for r in records)
    print(f"tune {', '.join(vary)} ({objective} over {names}; system {args.system})")
    if rule is not None:
        print(f"  combination: {rule[1]}")
    for k, v in out["design"].items():
        lo, hi = out["bounds"][k]
        print(f"  {k:10s} = {v:.5g}   (bounds {lo:g} .. {hi:g})")
    lim = "" if args.limit_u2 is None else f" (limit {args.limit_u2:g})"
    print(f"  a_c/g = {out['a_c_max_g']:.4f}, u2/(2 l_x) = {out['u2_norm']:.5f}{lim}")
    if "full_records" in out:
        f = out["full_records"]
        print(
            f"  on the full records: a_c/g = {f['a_c_max_g']:.4f} "
            f"({100 * f['relative_difference']:+.1f} % from the {f['window_s']:g} s "
            "windows)"
        )
    print(
        f"  active: {', '.join(out['active']) or 'none'}; converged: "
        f"{out['converged']}; feasible: {out['feasible']} ({elapsed:.1f} s)"
    )


def _exit_code(args, result, out) -> int:
    if not result.converged:
        print(
            "tunnel-jax tune: the optimiser did not converge (see 'converged').",
            file=sys.stderr,
        )
    if not result.feasible:
        if args.limit_u2 is None:
            print(
                "tunnel-jax tune: no feasible design: every start failed (a "
                "non-finite response); narrow --bounds",
                file=sys.stderr,
            )
        else:
            print(
                f"tunnel-jax tune: no feasible design: u2/(2 l_x) <= "
                f"{args.limit_u2:g} cannot be met within the bounds (best found "
                f"{out['u2_norm']:.5f}); loosen --limit-u2 or widen --bounds",
                file=sys.stderr,
            )
        return EXIT_SOLVER
    return 0
