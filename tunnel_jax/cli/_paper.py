"""`figure` and `validate`: the paper's figures and the OpenSees comparison."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from ._common import (
    EXIT_DISAGREE,
    EXIT_INPUT,
    InputError,
    MissingExtra,
    check_output_dir,
    load_record,
    progress_on,
    wrote,
)


#: the records each figure needs (fig11 draws whichever of its three are there)
FIGURE_RECORDS: dict[str, tuple[str, ...]] = {
    "fig11": ("christchurch", "kobe", "parkfield"),
    **{f"fig{k}": ("kobe",) for k in (12, 13, 14, 15, 16)},
    "fig17": ("christchurch",),
    "fig18": ("parkfield",),
}


def _missing_records(name: str, folder, cache: dict) -> list[str]:
    """The records figure `name` lacks in `folder` (empty: it can be drawn);
    `cache` keeps each record's RecordNotFound message."""
    from tunnel_jax.ground import RecordNotFound, find_record

    missing = []
    for rec in FIGURE_RECORDS.get(name, ()):
        if rec not in cache:
            try:
                find_record(rec, folder)
                cache[rec] = None
            except RecordNotFound as e:
                cache[rec] = str(e)
        if cache[rec] is None:
            if name == "fig11":  # one of the three is enough
                return []
        else:
            missing.append(rec)
    return missing


def cmd_figure(args) -> int:
    from tunnel_jax import figures
    from tunnel_jax.ground import records_dir

    if args.name != "all" and args.name not in figures.FIGURES:
        raise InputError(
            f"figure {args.name!r} is unknown: use one of "
            f"{', '.join(figures.FIGURES)} or all"
        )
    check_output_dir(args.out_dir, "--out-dir")
    names = list(figures.FIGURES) if args.name == "all" else [args.name]
    messages: dict[str, str | None] = {}
    skipped = {}
    for name in names:
        missing = _missing_records(name, args.records_dir, messages)
        if missing:
            skipped[name] = missing
    if args.name != "all" and skipped:
        why = " ".join(messages[r] for r in skipped[args.name])  # type: ignore[misc]
        raise InputError(f"{args.name}: {why}")
    folder = records_dir(args.records_dir)
    if skipped:
        print(
            f"figure all: records missing in {folder}; skipping "
            f"{', '.join(skipped)} (drawing the others):",
            file=sys.stderr,
        )
        for rec, reason in messages.items():
            if reason is not None:
                users = ", ".join(n for n, m in skipped.items() if rec in m)
                print(f"  {rec} ({users}): {reason}", file=sys.stderr)
    todo = [n for n in names if n not in skipped]
    show = progress_on(args)
    for k, name in enumerate(todo):
        if show:
            print(
                f"tunnel-jax: [{k + 1}/{len(todo)}] {name} ...",
                file=sys.stderr,
                flush=True,
            )
        t0 = time.perf_counter()
        progress = (
            (
                lambda text, name=name: print(
                    f"tunnel-jax:   {name}: {text}", file=sys.stderr, flush=True
                )
            )
            if show
            else None
        )
        figures.make_figure(
            name,
            args.out_dir,
            resolution=args.resolution,
            records_dir_=args.records_dir,
            progress=progress,
        )
        elapsed = time.perf_counter() - t0
        for path in figures.figure_files(name, args.out_dir):
            if path.exists():
                wrote(path, name, note=f"{elapsed:.1f} s")
    if skipped:
        print(f"skipped for missing records: {', '.join(skipped)}", file=sys.stderr)
        return EXIT_INPUT
    return 0


def _need_opensees() -> None:
    try:
        import openseespy.opensees  # noqa: F401
    except ImportError:
        raise MissingExtra(
            "validate needs OpenSeesPy, which is not installed: "
            'pip install "tunnel-jax[validate]" (Debian/Ubuntu also: '
            "apt-get install libblas3 liblapack3)"
        ) from None
    except (RuntimeError, OSError):  # openseespy raises RuntimeError
        raise MissingExtra(
            "validate: OpenSeesPy is installed but its library does not load "
            "(missing BLAS/LAPACK?): apt-get install libblas3 liblapack3"
        ) from None


def cmd_validate(args) -> int:
    _need_opensees()
    import tunnel_jax as tj
    from tunnel_jax.ground import RecordNotFound, find_record
    from tunnel_jax.validate import opensees as vo

    check_output_dir(args.plots_dir, "--plots-dir")
    if args.record:
        rec = load_record(args)
        records = {"kobe": rec}  # the Kobe-keyed cases (TMD, HMD, HMDI) on this record
        cases = [c for c in vo.standard_cases({"kobe": rec.name}) if c.record == "kobe"]
    else:
        records = {}
        for key in ("kobe", "parkfield"):
            try:
                records[key] = find_record(key, args.records_dir)
            except RecordNotFound as e:
                print(f"validate: {e}", file=sys.stderr)
        if not records:
            raise InputError(
                "no record to validate with: give --record PATH or --records-dir DIR"
            )
        cases = [c for c in vo.standard_cases() if c.record in records]
    show = progress_on(args)
    done = [0]

    def progress(name: str) -> None:
        done[0] += 1
        if show:
            print(
                f"tunnel-jax: validate [{done[0]}/{len(cases)}] {name}",
                file=sys.stderr,
                flush=True,
            )

    rows = vo.validation_table(
        records, cases=cases, substeps=args.substeps, progress=progress
    )
    keys = ("case", "quantity", "tunnel_jax", "opensees", "rel_diff")
    out = sys.stderr if args.json else sys.stdout
    if args.json:
        print(json.dumps([{k: r[k] for k in keys} for r in rows]))
    else:
        print(vo.format_table(rows))
    if args.plots_dir:
        key = "kobe" if "kobe" in records else next(iter(records))
        rec = records[key]
        if show:
            print(
                "tunnel-jax: validate: overlay plot (TMD benchmark)",
                file=sys.stderr,
                flush=True,
            )
        path = vo.overlay_plot(
            tj.Structure.content("c1"),
            tj.Design.tmd_benchmark(),
            rec,
            Path(args.plots_dir) / "validate_tmd.png",
            title=f"TMD benchmark (Fig. 6), {rec.name}",
        )
        wrote(path, "overlay plot", file=out)
    bad = [r for r in rows if not r.get("ok", True)]
    if bad:
        print(
            f"validate: {len(bad)} comparison(s) outside the limits "
            f"(peaks {vo.PEAK_TOL:.0%}, RMS {vo.RMS_TOL:.0%}): "
            f"{', '.join(sorted({r['case'] for r in bad}))}",
            file=sys.stderr,
        )
        return EXIT_DISAGREE
    return 0
