"""The `tunnel-jax` command line: argument parsing, messages and exit codes only.

Exit codes: 0 success, 2 bad input (parameters, files), 3 a solver failure,
4 a validation outside its limits.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import numpy as np


EXIT_INPUT, EXIT_SOLVER = 2, 3


def _parse_sets(items: list[str] | None) -> dict[str, float]:
    out: dict[str, float] = {}
    for item in items or []:
        if "=" not in item:
            raise _InputError(
                f"--set {item!r}: expected NAME=VALUE, e.g. --set T_h=1.5"
            )
        name, value = item.split("=", 1)
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise _InputError(f"--set {item!r}: {value!r} is not a number") from None
    return out


class _InputError(Exception):
    pass


def _build_parameters(content: str, sets: dict[str, float]):
    import tunnel_jax as tj

    structure = tj.Structure.content(content)
    design = tj.Design()
    s_fields, d_fields = set(tj.Structure.field_names()), set(tj.Design.field_names())
    s_set = {k: v for k, v in sets.items() if k in s_fields}
    d_set = {k: v for k, v in sets.items() if k in d_fields}
    unknown = sorted(set(sets) - s_fields - d_fields)
    if unknown:
        raise _InputError(
            f"--set {unknown[0]}: unknown parameter. Design fields: "
            f"{', '.join(tj.Design.field_names())}. Structure fields: "
            f"{', '.join(tj.Structure.field_names())}."
        )
    return structure.replace(**s_set), design.replace(**d_set)


def _load_record(args):
    import tunnel_jax as tj

    return tj.read_record(
        args.record,
        fmt=args.format,
        dt=args.dt,
        units=args.units,
        component=args.component,
    )


def _write_csv(path: str, th) -> None:
    cols = {"t": th.t, "xdd_G": th.xdd_G, **th.state, **th.outputs}
    names = list(dict.fromkeys(cols))
    data = np.column_stack([np.asarray(cols[n]) for n in names])
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        w.writerows(data.tolist())


def _print_peaks(rows: dict[str, dict], file=sys.stdout) -> None:
    keys = [
        ("a_c_max_g", "a_c/g", "{:.4f}"),
        ("a_c_max", "a_c (m/s2)", "{:.4f}"),
        ("u2_max", "u2 (m)", "{:.4f}"),
        ("u2_norm", "u2/(2 l_x)", "{:.5f}"),
        ("stroke_max", "stroke (m)", "{:.4f}"),
        ("u_h_max", "u_h (m)", "{:.4f}"),
    ]
    width = max(12, *(len(n) + 2 for n in rows))
    print("peak".ljust(14) + "".join(n.rjust(width) for n in rows), file=file)
    for key, label, fmt in keys:
        line = label.ljust(14)
        for r in rows.values():
            v = r.get(key)
            line += ("-" if v is None else fmt.format(v)).rjust(width)
        print(line, file=file)


# ------------------------------------------------------------------ commands
def cmd_simulate(args) -> int:
    import tunnel_jax as tj

    structure, design = _build_parameters(args.content, _parse_sets(args.set))
    if (args.record is None) == (args.harmonic is None):
        raise _InputError("give exactly one of --record PATH or --harmonic OMEGA")
    t0 = time.perf_counter()
    if args.record is not None:
        rec = _load_record(args)
        th = tj.simulate(structure, design, rec, args.system)
        peaks = th.peaks.as_dict()
        label = rec.name
    else:
        harmonic = tj.Harmonic(args.harmonic, args.amplitude)
        peaks = tj.steady_state(structure, design, harmonic, args.system).as_dict()
        label = f"harmonic Omega={args.harmonic:g} rad/s"
        th = None
        if args.out:
            t_end = args.t_end or max(60.0, 20 * float(harmonic.period))
            th = tj.simulate(structure, design, harmonic, args.system, t_end=t_end)
    elapsed = time.perf_counter() - t0
    if args.out and th is not None:
        _write_csv(args.out, th)
    if args.json:
        print(json.dumps(peaks))
    else:
        print(f"system {args.system}, content {args.content}, input {label}")
        _print_peaks({args.system: peaks})
        if args.out:
            print(f"time histories written to {args.out}")
        print(f"({elapsed:.2f} s)")
    return 0


def cmd_demo(args) -> int:
    import tunnel_jax as tj
    from tunnel_jax import plot

    rec = tj.synthetic_record(seed=args.seed)
    structure = tj.Structure.content("c2")
    design = tj.Design(T_h=1.5, eta_I=0.2, beta=-0.5, u_y=0.2)
    print(
        f"tunnel-jax {tj.__version__} demo: content c2 under the built-in synthetic "
        f"record '{rec.name}' ({rec.n} samples, dt = {float(rec.dt):g} s, PGA = "
        f"{float(rec.pga) / tj.G_RECORD:.3f} g).\nHMDI: T_h = 1.5 s, eta_h = 0.1, "
        "eta_I = 0.2, hardening beta = -0.5, gamma = 0.25, u_y = 0.2 m; T_is = 2 s."
    )
    histories, rows = {}, {}
    t0 = time.perf_counter()
    for system in tj.SYSTEMS:
        th = tj.simulate(structure, design, rec, system)
        histories[system] = th
        rows[system] = th.peaks.as_dict()
    _print_peaks(rows)
    print(f"three adaptive solves in {time.perf_counter() - t0:.1f} s (incl. compile)")
    plot.time_histories(histories, path=args.plot)
    print(f"time histories written to {args.plot}")
    return 0


def _parse_range(text: str, what: str) -> np.ndarray:
    """START:STOP:COUNT, both ends included."""
    parts = text.split(":")
    try:
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
    except (ValueError, IndexError):
        raise _InputError(
            f"{what} {text!r}: expected START:STOP:COUNT, e.g. 0.5:3.0:41"
        ) from None
    if len(parts) != 3 or n < 2 or not hi > lo:
        raise _InputError(f"{what} {text!r}: need STOP > START and COUNT >= 2")
    return np.linspace(lo, hi, n)


def cmd_spectrum(args) -> int:
    import tunnel_jax as tj

    rec = _load_record(args)
    periods = _parse_range(args.periods, "--periods")
    sp = tj.response_spectrum(rec, periods, zeta=args.zeta)
    rows = [
        {"T": float(T), "Sd": float(d), "PSv": float(v), "PSa_g": float(a)}
        for T, d, v, a in zip(periods, sp.Sd, sp.Sv, sp.PSa_g, strict=True)
    ]
    if args.json:
        print(json.dumps({"record": rec.name, "zeta": args.zeta, "spectrum": rows}))
    else:
        print(f"{rec.name}: {rec.n} samples, dt = {float(rec.dt):g} s, "
              f"PGA = {float(rec.pga) / tj.G_RECORD:.4f} g; zeta = {args.zeta:g}")  # fmt: skip
        print(f"{'T (s)':>8} {'Sd (m)':>10} {'PSv (m/s)':>10} {'PSa/g':>8}")
        for r in rows:
            print(f"{r['T']:8.3f} {r['Sd']:10.5f} {r['PSv']:10.4f} {r['PSa_g']:8.4f}")
    if args.plot:
        from tunnel_jax import plot

        plot.record_and_spectrum(rec, args.plot, zeta=args.zeta, periods=periods)
    return 0


def cmd_figure(args) -> int:
    from tunnel_jax import figures

    names = list(figures.FIGURES) if args.name == "all" else [args.name]
    failed = []
    for name in names:
        t0 = time.perf_counter()
        try:
            path = figures.make_figure(name, args.out_dir, resolution=args.resolution,
                                       records_dir_=args.records_dir)  # fmt: skip
        except figures.RecordNotFound as e:
            if args.name != "all":
                raise
            failed.append(name)
            print(f"{name}: skipped: {e}", file=sys.stderr)
            continue
        print(f"{name}: {path} ({time.perf_counter() - t0:.1f} s)")
    if failed:
        print(f"skipped for missing records: {', '.join(failed)}", file=sys.stderr)
        return EXIT_INPUT
    return 0


EXIT_DISAGREE = 4


def _parse_axis(text: str, what: str):
    if "=" not in text:
        raise _InputError(
            f"{what} {text!r}: expected NAME=START:STOP:COUNT, e.g. T_h=0.5:3.0:41"
        )
    name, rng = text.split("=", 1)
    return name.strip(), _parse_range(rng, f"{what} {name.strip()}")


def cmd_map(args) -> int:
    import tunnel_jax as tj

    structure, design = _build_parameters(args.content, _parse_sets(args.set))
    x, y = _parse_axis(args.x, "--x"), _parse_axis(args.y, "--y")
    kw = dict(system=args.system, substeps=args.substeps, chunk_size=args.chunk_size,
              progress=not args.no_progress, shard=args.shard)  # fmt: skip
    t0 = time.perf_counter()
    if args.suite:
        from tunnel_jax.ground.suites import load_suite

        if args.record:
            raise _InputError("give either --record or --suite, not both")
        records = load_suite(args.suite)
        ds = tj.performance_map_suite(
            structure, design, records, x, y, out=args.out, **kw
        )
    else:
        if not args.record:
            raise _InputError("give --record PATH or --suite NAME")
        ds = tj.performance_map(
            structure, design, _load_record(args), x, y, out=args.out, **kw
        )
    elapsed = time.perf_counter() - t0
    summary = _map_summary(ds, x[0], y[0])
    if args.json:
        print(json.dumps(summary))
    else:
        label = args.suite or ds.attrs.get("record_name", "")
        print(f"map {x[0]} x {y[0]} ({len(x[1])} x {len(y[1])}), system {args.system}, "
              f"content {args.content}, {label}: {elapsed:.1f} s")  # fmt: skip
        for k, v in summary.items():
            print(f"  {k:32s} {v}")
        if args.out:
            print(f"written to {args.out}")
    if args.plot:
        from tunnel_jax import plot

        if args.suite:
            env = ds[["a_c_max_g_max_over_records", "u2_norm_max_over_records"]]
            env = env.rename(a_c_max_g_max_over_records="a_c_max_g",
                             u2_norm_max_over_records="u2_norm")  # fmt: skip
            plot.performance_map(env, args.plot, title=f"{args.suite}: envelope (max)")
        else:
            plot.performance_map(ds, args.plot, title=ds.attrs.get("record_name"))
    return 0


def _map_summary(ds, xname, yname) -> dict:
    out = {}
    for var in ("a_c_max_g", "u2_norm"):
        if f"min_{var}" in ds:
            out[f"min_{var}"] = float(ds[f"min_{var}"])
            out[f"argmin_{var}_{xname}"] = float(ds[f"argmin_{var}_{xname}"])
            out[f"argmin_{var}_{yname}"] = float(ds[f"argmin_{var}_{yname}"])
    for ref in (
        "ref_fixed_a_c_max_g",
        "ref_isolated_a_c_max_g",
        "ref_isolated_u2_norm",
    ):
        if ref in ds:
            v = np.asarray(ds[ref])
            out[ref] = float(v) if v.ndim == 0 else [float(a) for a in v.ravel()]
    out["failed_points"] = int(np.asarray(ds["failed"]).sum()) if "failed" in ds else 0
    return out


def cmd_frf(args) -> int:
    import tunnel_jax as tj

    structure, design = _build_parameters(args.content, _parse_sets(args.set))
    omegas = _parse_range(args.omega, "--omega")
    systems = tuple(args.system or ("isolated", "hmdi"))
    ds = tj.frequency_response(structure, design, omegas, systems=systems,
                               a=args.amplitude, sweep=args.sweep)  # fmt: skip
    if args.out:
        ds.to_netcdf(args.out)
    res = float(ds["isolated_resonance"]) if "isolated_resonance" in ds else None
    if args.json:
        rows = {sy: {"a_c_max_g": [float(v) for v in ds["a_c_max_g"].sel(system=sy)],
                     "u2_max": [None if np.isnan(v) else float(v)
                                for v in ds["u2_max"].sel(system=sy).values]}
                for sy in systems}  # fmt: skip
        print(json.dumps({"Omega": [float(w) for w in omegas], "isolated_resonance": res,
                          "systems": rows}))  # fmt: skip
    else:
        print(f"frequency response, a = {args.amplitude:g} m/s2, content {args.content}; "
              f"isolated-only resonance {res:.3f} rad/s")  # fmt: skip
        for sy in systems:
            a = np.asarray(ds["a_c_max_g"].sel(system=sy))
            i = int(np.nanargmax(a))
            print(f"  {sy:9s} max a_c/g = {a[i]:.4f} at Omega = {omegas[i]:.3f} rad/s")
        n_bad = int(np.asarray(ds["failed"]).sum() + np.asarray(ds["unsettled"]).sum())
        if n_bad:
            print(
                f"  warning: {n_bad} point(s) failed or did not settle (see the masks)"
            )
    if args.plot:
        from tunnel_jax import plot

        curves = {}
        for sy in systems:
            sub = ds.sel(system=sy)
            u2 = None if sy == "fixed" else np.asarray(sub["u2_max"])
            curves[sy] = (omegas, np.asarray(sub["a_c_max"]), u2)
        plot.frequency_response(curves, args.plot, resonance=res)
    return 0


def cmd_validate(args) -> int:
    import tunnel_jax as tj
    from tunnel_jax import figures
    from tunnel_jax.validate import opensees as vo

    if args.record:
        rec = _load_record(args)
        records = {"kobe": rec}  # the Kobe-keyed cases (TMD, HMD, HMDI) on this record
        cases = [c for c in vo.standard_cases() if c.record == "kobe"]
    else:
        records, cases = {}, vo.standard_cases()
        for key in ("kobe", "parkfield"):
            try:
                records[key] = figures.find_record(key, args.records_dir)
            except figures.RecordNotFound as e:
                print(f"validate: {e}", file=sys.stderr)
        if not records:
            raise _InputError(
                "no record to validate with: give --record or --records-dir"
            )
    progress = (
        None
        if args.json
        else (lambda name: print(f"  running {name}", file=sys.stderr))
    )
    rows = vo.validation_table(
        records, cases=cases, substeps=args.substeps, progress=progress
    )
    keys = ("case", "quantity", "tunnel_jax", "opensees", "rel_diff")
    if args.json:
        print(json.dumps([{k: r[k] for k in keys} for r in rows]))
    else:
        print(vo.format_table(rows))
    if args.plots_dir:
        out = Path(args.plots_dir)
        out.mkdir(parents=True, exist_ok=True)
        kobe = records.get("kobe")
        path = vo.overlay_plot(tj.Structure.content("c1"), tj.Design.tmd_benchmark(),
                               kobe, out / "validate_tmd.png",
                               title=f"TMD benchmark (Fig. 6), {kobe.name}")  # fmt: skip
        if not args.json:
            print(f"overlay plot written to {path}")
    bad = [r for r in rows if not r.get("ok", True)]
    if bad:
        print(f"validate: {len(bad)} comparison(s) outside the limits", file=sys.stderr)
        return EXIT_DISAGREE
    return 0


def cmd_tune(args) -> int:
    import tunnel_jax as tj
    from tunnel_jax import studies as _tune

    sets = _parse_sets(args.set)
    bounds = _tune.parse_bounds(args.bounds or []) or None
    for name, (lo, hi) in (bounds or {}).items():
        sets.setdefault(name, 0.5 * (lo + hi))  # start mid-box unless --set says
    structure, design = _build_parameters(args.content, sets)
    records = []
    for path in args.record:
        rec = tj.read_record(path, fmt=args.format, dt=args.dt, units=args.units,
                             component=args.component)  # fmt: skip
        records.append(rec.window(args.window) if args.window else rec)
    vary = tuple(v.strip() for v in args.vary.split(",") if v.strip())
    objective = args.objective or ("single" if len(records) == 1 else "mean")
    kw = dict(system=args.system, starts=args.starts)
    t0 = time.perf_counter()
    result = _tune.tune(structure, design, records, objective, vary, bounds,
                        args.limit_u2, **kw)  # fmt: skip
    out = result.as_dict()
    if args.pareto:
        front = _tune.pareto_front(structure, design, records, objective=objective,
                                   vary=vary, bounds=bounds, **kw)  # fmt: skip
        Path(f"{args.pareto}.json").write_text(json.dumps(front.as_dict(), indent=1))
        x, y = vary[0], vary[1] if len(vary) > 1 else None
        if y is not None:
            (xl, xh), (yl, yh) = result.bounds[x], result.bounds[y]
            ds = _tune.sensitivity_map(
                structure, design, records[0], (x, np.linspace(xl, xh, 21)),
                (y, np.linspace(yl, yh, 21)), wrt=(x,),
                output=("a_c_max_g", "u2_norm"), system=args.system,
            )  # fmt: skip
            _tune.plot_pareto(front, ds, f"{args.pareto}.png",
                              title=f"{records[0].name}: Pareto front")  # fmt: skip
        out["pareto"] = {"json": f"{args.pareto}.json",
                         "png": f"{args.pareto}.png" if y is not None else None}  # fmt: skip
    elapsed = time.perf_counter() - t0
    if args.json:
        print(json.dumps(out))
    else:
        names = ", ".join(r.name for r in records)
        print(
            f"tune {', '.join(vary)} ({objective} over {names}; system {args.system})"
        )
        for k, v in out["design"].items():
            lo, hi = out["bounds"][k]
            print(f"  {k:10s} = {v:.5g}   (bounds {lo:g} .. {hi:g})")
        lim = "" if args.limit_u2 is None else f" (limit {args.limit_u2:g})"
        print(
            f"  a_c/g = {out['a_c_max_g']:.4f}, u2/(2 l_x) = {out['u2_norm']:.5f}{lim}"
        )
        print(f"  active: {', '.join(out['active']) or 'none'}; converged: "
              f"{out['converged']}; feasible: {out['feasible']} ({elapsed:.1f} s)")  # fmt: skip
        if args.pareto:
            print(f"  Pareto front written to {args.pareto}.json / .png")
    if not result.converged:
        print("tunnel-jax tune: the optimiser did not converge (see 'converged').",
              file=sys.stderr)  # fmt: skip
    return 0 if result.feasible else EXIT_SOLVER


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="tunnel-jax",
        description="Seismic protection of utility-tunnel contents: isolated frame + HMDI.",
    )
    sub = p.add_subparsers(dest="command", required=True)

    def common(sp):
        sp.add_argument("--content", choices=["c1", "c2"], default="c2")
        sp.add_argument("--set", action="append", metavar="NAME=VALUE",
                        help="any Design or Structure field, repeatable")  # fmt: skip

    def record_args(sp, required=False):
        sp.add_argument("--record", required=required, metavar="PATH",
                        help=".AT2, .V2A, .csv (t, a) or one-column file")  # fmt: skip
        sp.add_argument(
            "--dt", type=float, help="sample interval (s), one-column files"
        )
        sp.add_argument("--units", help="g, m/s2, cm/s2, mm/s2 (one-column, csv)")
        sp.add_argument("--component", help="V2A component name, e.g. N00E")
        sp.add_argument("--format", choices=["at2", "v2a", "csv", "column"])

    s = sub.add_parser("simulate", help="one simulation, peaks and time histories")
    record_args(s)
    s.add_argument("--harmonic", type=float, metavar="OMEGA", help="rad/s")
    s.add_argument("--amplitude", type=float, default=0.981, help="m/s2 (0.1 g)")
    s.add_argument("--t-end", type=float, help="harmonic time-history length (s)")
    s.add_argument("--system", choices=["fixed", "isolated", "hmdi"], default="hmdi")
    common(s)
    s.add_argument("--json", action="store_true")
    s.add_argument("--out", metavar="FILE.csv", help="write time histories (CSV)")
    s.set_defaults(func=cmd_simulate)

    m = sub.add_parser("map", help="a performance map over two design parameters")
    record_args(m)
    m.add_argument("--suite", help="a named record suite, e.g. fema-p695-far-field")
    m.add_argument("--x", required=True, metavar="NAME=START:STOP:COUNT")
    m.add_argument("--y", required=True, metavar="NAME=START:STOP:COUNT")
    m.add_argument("--system", choices=["fixed", "isolated", "hmdi"], default="hmdi")
    m.add_argument("--substeps", type=int, default=1)
    m.add_argument("--chunk-size", type=int)
    m.add_argument("--shard", action="store_true", help="split over all JAX devices")
    m.add_argument("--no-progress", action="store_true")
    m.add_argument("--out", metavar="MAP.nc", help="netCDF, resumable")
    m.add_argument("--plot", metavar="MAP.png")
    m.add_argument("--json", action="store_true")
    common(m)
    m.set_defaults(func=cmd_map)

    fr = sub.add_parser("frf", help="steady-state frequency-response curves")
    fr.add_argument("--omega", default="0.5:8:200", metavar="START:STOP:COUNT")
    fr.add_argument("--system", action="append", choices=["fixed", "isolated", "hmdi"],
                    help="repeatable; default isolated and hmdi")  # fmt: skip
    fr.add_argument("--amplitude", type=float, default=0.981, help="m/s2 (0.1 g)")
    fr.add_argument("--sweep", choices=["none", "up", "down"], default="none")
    fr.add_argument("--out", metavar="FRF.nc")
    fr.add_argument("--plot", metavar="FRF.png")
    fr.add_argument("--json", action="store_true")
    common(fr)
    fr.set_defaults(func=cmd_frf)

    sp = sub.add_parser("spectrum", help="a record's elastic response spectrum")
    record_args(sp, required=True)
    sp.add_argument("--zeta", type=float, default=0.05)
    sp.add_argument("--periods", default="0.05:5.0:100", help="START:STOP:COUNT (s)")
    sp.add_argument("--plot", metavar="FILE.png")
    sp.add_argument("--json", action="store_true")
    sp.set_defaults(func=cmd_spectrum)

    f = sub.add_parser(
        "figure", help="draw a figure of the paper (fig2 ... fig18, all)"
    )
    f.add_argument("name", help="fig2, fig7, ..., fig18, or all")
    f.add_argument("--records-dir", help="folder of the records ($TUNNEL_JAX_RECORDS)")
    f.add_argument("--resolution", type=int, default=41, help="points per map axis")
    f.add_argument("--out-dir", default=".")
    f.set_defaults(func=cmd_figure)

    v = sub.add_parser("validate", help="compare with the same model in OpenSees")
    record_args(v)
    v.add_argument("--records-dir", help="folder with the Kobe and Parkfield records")
    v.add_argument("--substeps", type=int, default=10, help="OpenSees steps per dt")
    v.add_argument("--plots-dir", default=".", help="where to write the overlay PNG")
    v.add_argument("--json", action="store_true")
    v.set_defaults(func=cmd_validate)

    t = sub.add_parser("tune", help="gradient-based HMDI design (min peak a_c/g)")
    t.add_argument("--record", action="append", required=True, metavar="PATH",
                   help="a record (repeat for a suite)")  # fmt: skip
    t.add_argument("--dt", type=float, help="sample interval (s), one-column files")
    t.add_argument("--units", help="g, m/s2, cm/s2, mm/s2 (one-column, csv)")
    t.add_argument("--component", help="V2A component name, e.g. N00E")
    t.add_argument("--format", choices=["at2", "v2a", "csv", "column"])
    t.add_argument("--window", type=float, metavar="T_END",
                   help="use the first T_END seconds of every record")  # fmt: skip
    t.add_argument(
        "--vary", default="T_h,eta_I", help="fields to tune, comma-separated"
    )
    t.add_argument("--bounds", action="append", metavar="NAME=LO:HI",
                   help="box bounds, repeatable (defaults: T_h=0.5:3.0, eta_I=0:0.5, ...)")  # fmt: skip
    t.add_argument("--limit-u2", type=float, metavar="LIMIT",
                   help="upper limit of u2/(2 l_x) for every record")  # fmt: skip
    t.add_argument("--objective", choices=["single", "mean", "worst"],
                   help="default: single for one record, mean for several")  # fmt: skip
    t.add_argument("--starts", type=int, default=8, help="parallel starts")
    t.add_argument("--system", choices=["isolated", "hmdi"], default="hmdi")
    t.add_argument("--pareto", metavar="OUT_PREFIX",
                   help="also sweep the u2 limit: OUT_PREFIX.json and OUT_PREFIX.png")  # fmt: skip
    common(t)
    t.add_argument("--json", action="store_true")
    t.set_defaults(func=cmd_tune)

    d = sub.add_parser("demo", help="the three systems under the built-in record")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--plot", default="tunnel-jax-demo.png")
    d.set_defaults(func=cmd_demo)
    return p


def main(argv: list[str] | None = None) -> int:
    # One host device per core for --shard, before anything starts a JAX backend.
    from tunnel_jax._config import use_all_cores

    use_all_cores()
    args = build_parser().parse_args(argv)
    import tunnel_jax as tj

    try:
        return args.func(args)
    except (
        _InputError,
        tj.ParameterError,
        tj.RecordFormatError,
        FileNotFoundError,
    ) as e:
        print(f"tunnel-jax: error: {e}", file=sys.stderr)
        return EXIT_INPUT
    except tj.SolverError as e:
        print(f"tunnel-jax: solver failed: {e}", file=sys.stderr)
        return EXIT_SOLVER


if __name__ == "__main__":
    sys.exit(main())
