"""The `stochastic` command: the stationary random response to a Kanai-Tajimi,
Clough-Penzien or white-noise spectrum, at one design or as a map."""

from __future__ import annotations

import json
import sys
import time

from ._common import (
    InputError,
    build_parameters,
    check_output_file,
    parse_axis,
    parse_sets,
    positive_float,
    progress_on,
    wrote,
)


_PSDS = ("kanai-tajimi", "clough-penzien", "white-noise")


def register(parser, common, add_progress, systems) -> None:
    """Add the `stochastic` command; `parser(name, help)` makes a subparser."""
    s = parser(
        "stochastic",
        "stationary random response (Lyapunov equation, "
        "equivalent-linear Bouc-Wen) at one design or as a map",
    )
    s.add_argument(
        "--psd", choices=_PSDS, default="kanai-tajimi", help="the ground spectrum"
    )
    s.add_argument(
        "--S0",
        type=positive_float,
        metavar="M2/S3",
        help="two-sided white-noise density (m^2/s^3); or give --pga",
    )
    s.add_argument(
        "--pga",
        type=positive_float,
        metavar="G",
        help="the expected PGA (in g) over --duration, instead of --S0 "
        "(Davenport's peak factor, moments cut at 25 Hz)",
    )
    s.add_argument(
        "--omega-g",
        type=positive_float,
        default=15.708,
        help="soil frequency omega_g (rad/s)",
    )
    s.add_argument(
        "--zeta-g", type=positive_float, default=0.6, help="soil damping zeta_g"
    )
    s.add_argument(
        "--omega-f",
        type=positive_float,
        default=1.571,
        help="Clough-Penzien high-pass omega_f (rad/s)",
    )
    s.add_argument(
        "--zeta-f",
        type=positive_float,
        default=0.6,
        help="Clough-Penzien high-pass zeta_f",
    )
    s.add_argument(
        "--duration",
        type=positive_float,
        default=20.0,
        help="duration of the expected peaks (s)",
    )
    s.add_argument(
        "--peak-factor",
        choices=("davenport", "vanmarcke"),
        default="davenport",
        help="peak factor of the expected peaks: Davenport (Poisson "
        "crossings) or Vanmarcke (first passage, bandwidth)",
    )
    s.add_argument("--system", choices=systems, default="hmdi", help="the system")
    s.add_argument(
        "--x",
        metavar="NAME=START:STOP:COUNT",
        help="first map axis, e.g. T_h=0.5:3.0:41 (with --y: a map)",
    )
    s.add_argument(
        "--y",
        metavar="NAME=START:STOP:COUNT",
        help="second map axis, e.g. eta_I=0:0.5:41",
    )
    s.add_argument("--out", metavar="MAP.nc", help="write the map (netCDF)")
    s.add_argument("--plot", metavar="MAP.png", help="draw the map to this PNG")
    s.add_argument("--json", action="store_true", help="print the result as JSON")
    add_progress(s)
    common(s)
    s.set_defaults(func=cmd_stochastic)


def _spectrum(args):
    import tunnel_jax as tj
    from tunnel_jax.stochastic import pga_to_S0

    if (args.S0 is None) == (args.pga is None):
        raise InputError("give one of --S0 (m^2/s^3) or --pga (g)")
    S0 = 1.0 if args.S0 is None else args.S0
    if args.psd == "kanai-tajimi":
        psd = tj.KanaiTajimi(S0, args.omega_g, args.zeta_g)
    elif args.psd == "clough-penzien":
        psd = tj.CloughPenzien(S0, args.omega_g, args.zeta_g, args.omega_f, args.zeta_f)
    else:
        if args.pga is not None:
            raise InputError("--pga needs a band-limited spectrum, not white-noise")
        psd = tj.WhiteNoise(S0)
    if args.pga is not None:
        import equinox as eqx

        S0 = float(pga_to_S0(args.pga * 9.81, args.duration, psd))
        psd = eqx.tree_at(lambda p: p.S0, psd, S0)
    return psd


def _f(v) -> float | None:
    v = float(v)
    return v if v == v and abs(v) != float("inf") else None


def cmd_stochastic(args) -> int:
    import tunnel_jax as tj
    from tunnel_jax.stochastic import PEAK_FACTORS

    pf = PEAK_FACTORS[args.peak_factor]()

    structure, design = build_parameters(args.content, parse_sets(args.set))
    psd = _spectrum(args)
    if (args.x is None) != (args.y is None):
        raise InputError("give both --x and --y for a map, or neither")
    check_output_file(args.out, "--out")
    check_output_file(args.plot, "--plot")
    if args.x is None:
        if args.plot or args.out:
            raise InputError("--plot and --out need a map (--x and --y)")
        t0 = time.perf_counter()
        r = tj.stochastic_response(
            structure, design, psd, args.system, duration=args.duration, peak_factor=pf
        )
        out = {
            "system": args.system,
            "psd": type(psd).__name__,
            "S0": float(psd.S0),
            "duration_s": args.duration,
            "peak_factor": pf.name,
            "rms": {k: _f(v) for k, v in r.rms.items()},
            "expected_peak": {k: _f(v) for k, v in r.peak.items()},
            "converged": bool(r.converged),
            "stable": bool(r.stable),
            "wall_time_s": time.perf_counter() - t0,
        }
        if args.system == "hmdi":
            out.update(c_eq=float(r.c_eq), k_eq=float(r.k_eq))
        if args.json:
            print(json.dumps(out, indent=1))
        else:
            print(
                f"{out['psd']} S0 = {out['S0']:.6g} m^2/s^3, system {args.system}, "
                f"expected peaks over {args.duration:g} s ({pf.name})"
            )
            for k, v in out["rms"].items():
                p = out["expected_peak"][k]
                print(
                    f"  {k:8s} RMS {v if v is not None else float('inf'):.5g}"
                    f"   peak {p if p is not None else float('inf'):.5g}"
                )
        return 0 if out["converged"] and out["stable"] else 3
    x, y = parse_axis(args.x, "--x"), parse_axis(args.y, "--y")
    t0 = time.perf_counter()
    ds = tj.stochastic_map(
        structure,
        design,
        psd,
        x,
        y,
        system=args.system,
        duration=args.duration,
        peak_factor=pf,
        progress=progress_on(args),
    )
    elapsed = time.perf_counter() - t0
    if args.out:
        from pathlib import Path

        from tunnel_jax.runner import write_netcdf

        write_netcdf(ds, Path(args.out))
        wrote(args.out, "stochastic map", file=sys.stderr)
    if args.plot:
        import matplotlib.pyplot as plt

        from tunnel_jax import plot

        fig = plot.performance_map(
            ds, args.plot, title=f"{type(psd).__name__}, expected peaks"
        )
        plt.close(fig)
        wrote(args.plot, "plot", file=sys.stderr)
    summary = {
        "x": x[0],
        "y": y[0],
        "points": int(ds["failed"].size),
        "failed": int(ds["failed"].sum()),
        "wall_time_s": elapsed,
        "psd": type(psd).__name__,
        "S0": float(psd.S0),
    }
    for k in map(str, ds.data_vars):
        if k.startswith(("min_", "argmin_", "ref_")) and ds[k].ndim == 0:
            summary[k] = _f(ds[k])
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        for k, v in summary.items():
            print(f"{k}: {v}")
    return 0
