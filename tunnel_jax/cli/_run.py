"""`simulate` and `demo`."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

from ._common import (
    InputError,
    build_parameters,
    check_output_dir,
    check_output_file,
    load_record,
    parse_sets,
    print_peaks,
    progress_on,
    stage,
    wrote,
)


def _write_csv(path: str, th) -> None:
    import csv

    import numpy as np

    cols = {"t": th.t, "xdd_G": th.xdd_G, **th.state, **th.outputs}
    names = list(dict.fromkeys(cols))
    data = np.column_stack([np.asarray(cols[n]) for n in names])
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        w.writerows(data.tolist())


def cmd_simulate(args) -> int:
    import tunnel_jax as tj

    structure, design = build_parameters(args.content, parse_sets(args.set))
    if (args.record is None) == (args.harmonic is None):
        raise InputError("give exactly one of --record PATH or --harmonic OMEGA")
    check_output_file(args.out, "--out")
    t0 = time.perf_counter()
    if args.record is not None:
        rec = load_record(args)
        method = "adaptive" if args.reference else "fixed"
        th = tj.simulate(structure, design, rec, args.system, method=method)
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
        if args.out:
            wrote(args.out, "time histories (CSV)", file=sys.stderr)
        return 0
    print(f"system {args.system}, content {args.content}, input {label}")
    system = tj.as_system(args.system)
    read = [f for f in tj.Design.field_names() if f not in system.unread_fields]
    if not read:
        print(f"(the {system.label}: no isolation or HMDI design applies)")
    else:
        used = (
            "all fields"
            if len(read) == len(tj.Design.field_names())
            else (", ".join(read))
        )
        print(f"design used ({used}):")
        print(_indent(str(design)))
    print_peaks({args.system: peaks})
    if args.out:
        wrote(args.out, "time histories (CSV)")
    print(f"({elapsed:.2f} s)")
    return 0


def _indent(text: str, pad: str = "  ") -> str:
    return "\n".join(pad + line for line in text.splitlines())


DEMO_FILES = ("tunnel-jax-demo-map.png", "tunnel-jax-demo-time-histories.png")


def cmd_demo(args) -> int:
    import numpy as np

    import tunnel_jax as tj

    paths = None
    if not args.no_plots:
        check_output_dir(args.out_dir, "--out-dir")
        paths = [Path(args.out_dir) / name for name in DEMO_FILES]
        for p in paths:
            check_output_file(p, "--out-dir")
    n = args.resolution
    t_start = time.perf_counter()
    rec = tj.synthetic_record(seed=args.seed)
    structure = tj.Structure.content("c2")
    design = tj.Design()
    T_h = np.linspace(0.5, 3.0, n)
    eta_I = np.linspace(0.0, 0.5, n)
    print(
        f"tunnel-jax {tj.__version__} demo: which HMDI protects the tunnel's content "
        f"best?\nRecord: the built-in synthetic '{rec.name}' ({rec.n} samples, "
        f"dt = {float(rec.dt):g} s, PGA = {float(rec.pga) / tj.G_RECORD:.3f} g); "
        f"content c2 (m_c = {float(structure.m_c):g} kg).\n"
        f"1. Performance map: peak content acceleration a_c/g and frame drift "
        f"u2/(2 l_x) over T_h = {T_h[0]:g}..{T_h[-1]:g} s x eta_I = "
        f"{eta_I[0]:g}..{eta_I[-1]:g} ({n} x {n} designs; T_is = "
        f"{float(design.T_is):g} s, eta_h = {float(design.eta_h):g}, hardening "
        f"beta = {float(design.beta):g}, u_y = {float(design.u_y):g} m)."
    )
    sys.stdout.flush()
    t0 = time.perf_counter()
    ds = tj.performance_map(
        structure,
        design,
        rec,
        ("T_h", T_h),
        ("eta_I", eta_I),
        progress=progress_on(args),
    )
    t_map = time.perf_counter() - t0
    a_min = float(ds["min_a_c_max_g"])
    best_T, best_eta = (
        float(ds["argmin_a_c_max_g_T_h"]),
        float(ds["argmin_a_c_max_g_eta_I"]),
    )
    u_min = float(ds["min_u2_norm"])
    u_T, u_eta = float(ds["argmin_u2_norm_T_h"]), float(ds["argmin_u2_norm_eta_I"])
    ref_fixed = float(ds["ref_fixed_a_c_max_g"])
    ref_iso = float(ds["ref_isolated_a_c_max_g"])
    ref_iso_u2 = float(ds["ref_isolated_u2_norm"])
    n_failed = int(np.asarray(ds["failed"]).sum())
    print(
        f"   {n * n} designs in {t_map:.1f} s (incl. compile)"
        + (f"; {n_failed} failed" if n_failed else "")
    )
    print(
        f"   min a_c/g       = {a_min:.4f} at T_h = {best_T:.3g} s, eta_I = {best_eta:.3g}"
    )
    print(f"   min u2/(2 l_x)  = {u_min:.5f} at T_h = {u_T:.3g} s, eta_I = {u_eta:.3g}")
    print(
        f"   reference a_c/g: non-isolated tunnel {ref_fixed:.4f}, "
        f"isolated frame without HMDI {ref_iso:.4f}"
    )
    print(f"   reference u2/(2 l_x): isolated frame without HMDI {ref_iso_u2:.5f}")
    best = design.replace(T_h=best_T, eta_I=best_eta)
    print(
        f"2. Time histories of the three systems at the a_c optimum "
        f"(adaptive solver):\n   {best!r}"
    )
    sys.stdout.flush()
    histories: dict[str, Any] = {}
    rows: dict[str, dict] = {}
    t0 = time.perf_counter()
    for system in tj.SYSTEMS:
        stage(args, f"demo: simulating the {system} system")
        th = tj.simulate(structure, best, rec, system)
        histories[system] = th
        rows[system] = th.peaks.as_dict()
    print_peaks(rows)
    print(f"   three solves in {time.perf_counter() - t0:.1f} s (incl. compile)")
    a = {k: float(histories[k].peaks.a_c_max_g) for k in histories}
    print(
        f"In short: the best HMDI of the map lowers the peak content acceleration "
        f"a_c/g by {100 * (1 - a['hmdi'] / a['isolated']):.0f} % against isolation "
        f"alone and by {100 * (1 - a['hmdi'] / a['fixed']):.0f} % against the bare "
        f"(non-isolated) tunnel ({a['hmdi']:.3f} vs {a['isolated']:.3f} and "
        f"{a['fixed']:.3f})."
    )
    if paths is not None:
        from tunnel_jax import plot

        fig = plot.performance_map(ds, paths[0], title=f"{rec.name}: hmdi, content c2")
        _close(fig)
        fig = plot.time_histories(histories)
        fig.suptitle(f"{rec.name}: T_h = {best_T:.3g} s, eta_I = {best_eta:.3g}")
        fig.tight_layout()
        fig.savefig(paths[1], dpi=120)
        _close(fig)
        wrote(paths[0], "performance map")
        wrote(paths[1], "time histories")
    print(f"(demo: {time.perf_counter() - t_start:.1f} s)")
    return 0


def _close(fig) -> None:
    import matplotlib.pyplot as plt

    plt.close(fig)
