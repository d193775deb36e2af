"""What every command shares: the input error, option types, output-path checks,
record loading with the CLI's words, progress on stderr."""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING


if TYPE_CHECKING:
    import numpy as np


EXIT_OK, EXIT_INPUT, EXIT_SOLVER, EXIT_DISAGREE = 0, 2, 3, 4
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as a shell reports Ctrl-C


class InputError(Exception):
    """Bad input, reported as `tunnel-jax: error: <message>` with exit code 2."""


class MissingExtra(InputError):
    """An optional package is not installed; the message is the install command."""


# ------------------------------------------------------------------ option types
def finite_float(text: str) -> float:
    """argparse type: a finite number (NaN and inf refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive_float(text: str) -> float:
    value = finite_float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be > 0")
    return value


def substeps_arg(text: str) -> int | str:
    """`auto` or an integer >= 1 (`--substeps`)."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        return positive_int(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not 'auto' or an integer >= 1"
        ) from None


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 1")
    return value


def parse_sets(items: list[str] | None) -> dict[str, float]:
    out: dict[str, float] = {}
    for item in items or []:
        if "=" not in item:
            raise InputError(f"--set {item!r}: expected NAME=VALUE, e.g. --set T_h=1.5")
        name, value = item.split("=", 1)
        try:
            number = float(value)
        except ValueError:
            raise InputError(f"--set {item!r}: {value!r} is not a number") from None
        if not math.isfinite(number):
            raise InputError(
                f"--set {name.strip()}={value.strip()}: the value must be a finite "
                "number (NaN and inf are refused)"
            )
        out[name.strip()] = number
    return out


def build_parameters(content: str, sets: dict[str, float]):
    import tunnel_jax as tj

    structure = tj.Structure.content(content)
    design = tj.Design()
    s_fields, d_fields = set(tj.Structure.field_names()), set(tj.Design.field_names())
    s_set = {k: v for k, v in sets.items() if k in s_fields}
    d_set = {k: v for k, v in sets.items() if k in d_fields}
    unknown = sorted(set(sets) - s_fields - d_fields)
    if unknown:
        raise InputError(
            f"--set {unknown[0]}: unknown parameter. Design fields: "
            f"{', '.join(tj.Design.field_names())}. Structure fields: "
            f"{', '.join(tj.Structure.field_names())}."
        )
    return structure.replace(**s_set), design.replace(**d_set)


def parse_range(text: str, what: str) -> np.ndarray:
    """START:STOP:COUNT, both ends included."""
    import numpy as np

    parts = text.split(":")
    try:
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
    except (ValueError, IndexError):
        raise InputError(
            f"{what} {text!r}: expected START:STOP:COUNT, e.g. 0.5:3.0:41"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise InputError(f"{what} {text!r}: START and STOP must be finite numbers")
    if len(parts) != 3 or n < 2 or not hi > lo:
        raise InputError(f"{what} {text!r}: need STOP > START and COUNT >= 2")
    return np.linspace(lo, hi, n)


def parse_axis(text: str, what: str):
    if "=" not in text:
        raise InputError(
            f"{what} {text!r}: expected NAME=START:STOP:COUNT, e.g. T_h=0.5:3.0:41"
        )
    name, rng = text.split("=", 1)
    return name.strip(), parse_range(rng, f"{what} {name.strip()}")


# ------------------------------------------------------------------ output paths
def check_output_file(path: str | os.PathLike | None, option: str) -> None:
    """Refuse at once an output file that could not be written."""
    if path is None:
        return
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if p.is_dir() and p.suffix != ".zarr":
        raise InputError(f"{option} {path}: is a folder, not a file name")
    if not parent.exists():
        raise InputError(
            f"{option} {path}: the folder {parent} does not exist (create it first)"
        )
    if not parent.is_dir():
        raise InputError(f"{option} {path}: {parent} is not a folder")
    if p.exists() and not os.access(p, os.W_OK):
        raise InputError(f"{option} {path}: the file exists and is not writable")
    if not p.exists() and not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{option} {path}: the folder {parent} is not writable")


def check_output_dir(path: str | os.PathLike | None, option: str) -> None:
    """Refuse at once an output folder that is missing or not writable."""
    if path is None:
        return
    p = Path(path)
    if not p.exists():
        raise InputError(
            f"{option} {path}: the folder does not exist (create it first)"
        )
    if not p.is_dir():
        raise InputError(f"{option} {path}: is not a folder")
    if not os.access(p, os.W_OK | os.X_OK):
        raise InputError(f"{option} {path}: the folder is not writable")


def wrote(path, what: str = "", file=None, note: str = "") -> None:
    """Print one written file with its path (stdout unless `file`)."""
    label = f"{what} " if what else ""
    tail = f" ({note})" if note else ""
    print(f"wrote {label}{os.path.abspath(path)}{tail}", file=file or sys.stdout)


# ------------------------------------------------------------------ processes
def distributed_args(sp) -> None:
    """`--coordinator`, `--num-processes`, `--process-id`: one map, map suite or
    IDA over several processes or hosts (jax.distributed); under SLURM or Open
    MPI, none needed (see `start_distributed`)."""
    g = sp.add_argument_group(
        "several processes or hosts (jax.distributed; every process runs the same "
        "command with its own --process-id; needs --out; under SLURM or Open MPI "
        "none of these is needed)"
    )
    g.add_argument(
        "--coordinator",
        metavar="HOST:PORT",
        help="address of process 0's coordination service",
    )
    g.add_argument(
        "--num-processes", type=positive_int, metavar="N", help="number of processes"
    )
    g.add_argument(
        "--process-id", type=int, metavar="I", help="this process's id, 0 .. N-1"
    )


def start_distributed(args) -> None:
    """Join a multi-process run (`--coordinator`, `--num-processes`,
    `--process-id`, or SLURM / Open MPI), before any JAX computation. Several
    processes share their work through the `--out` store, so they need one."""
    from tunnel_jax.runner import initialize

    if (args.num_processes or 1) > 1 and not args.out:
        raise InputError(
            f"--num-processes {args.num_processes}: several processes share "
            "their chunks through the result store: give --out (a .zarr store, "
            "or a .nc file, on a file system every process sees)"
        )
    initialize(args.coordinator, args.num_processes, args.process_id)


def not_process_zero() -> bool:
    """Whether this is a process other than 0 of a multi-process run (process 0
    writes the result and draws the plots)."""
    import jax

    return jax.process_index() != 0


# ------------------------------------------------------------------ progress
def progress_on(args) -> bool:
    """Progress on stderr unless --no-progress or stderr is not a terminal."""
    if getattr(args, "no_progress", False) or getattr(args, "json", False):
        return False
    try:
        return bool(sys.stderr.isatty())
    except (AttributeError, ValueError):
        return False


def stage(args, text: str) -> None:
    """One progress line on stderr (quiet unless `progress_on`)."""
    if progress_on(args):
        print(f"tunnel-jax: {text}", file=sys.stderr, flush=True)


def add_progress(sp) -> None:
    sp.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress bar or stage lines on stderr (they are off "
        "anyway when stderr is not a terminal)",
    )


# ------------------------------------------------------------------ records
def check_record_options(args, path: str) -> str:
    """The CLI's own checks of --dt/--units/--component against the format, so
    that messages name the options; returns the format."""
    from tunnel_jax.ground._formats import FORMATS, record_format
    from tunnel_jax.ground.records import not_a_record

    p = Path(path)
    if not p.exists():
        raise InputError(f"--record {path}: no such file")
    if p.is_dir():
        raise InputError(f"--record {path}: is a folder, not a record file")
    what = not_a_record(p)
    if what is not None:
        raise InputError(f"--record {path}: is not a record: it looks like {what}")
    kind = record_format(path, args.format)
    rule = FORMATS[kind]
    dt, units, comp = args.dt, args.units, args.component
    if rule.takes_dt and rule.native_units is None:
        missing = [o for o, v in (("--dt", dt), ("--units", units)) if v is None]
        if missing:
            raise InputError(
                f"{path}: {' and '.join(f'`{o}`' for o in missing)} "
                f"{'is' if len(missing) == 1 else 'are'} needed for a one-column "
                "file (e.g. --dt 0.01 --units cm/s2), or give --format for another "
                "format"
            )
    if dt is not None and not rule.takes_dt:
        raise InputError(
            f"{path}: --dt does not apply to {rule.label} file (its time step is "
            "read from the file)"
        )
    if units is not None and not rule.takes_units:
        raise InputError(
            f"{path}: --units does not apply to {rule.label} file (it is in "
            f"{rule.native_units})"
        )
    if comp is not None and not rule.needs_component:
        raise InputError(f"{path}: --component applies to V2A files only")
    if rule.needs_component and comp is None:
        from tunnel_jax.ground.records import v2a_components

        try:
            names = ", ".join(v2a_components(path))
        except Exception:  # the reader will report the file's problem
            names = ""
        raise InputError(
            f"{path}: a V2A file needs --component"
            + (f" (available: {names})" if names else "")
        )
    if dt is not None and not (math.isfinite(dt) and dt > 0):
        raise InputError(f"--dt {dt:g}: the sample interval must be > 0 seconds")
    return kind


def load_record(args, path: str | None = None):
    """Read `--record` (or `path`) with the record options, then check that its
    PGA and dt are plausible (`--accept-pga`, `--accept-dt` to override)."""
    import tunnel_jax as tj
    from tunnel_jax.ground import records as rr
    from tunnel_jax.ground._formats import FORMATS

    path = args.record if path is None else path
    kind = check_record_options(args, path)
    rec = tj.read_record(
        path, fmt=kind, dt=args.dt, units=args.units, component=args.component
    )
    units = rr.record_units(kind, args.units)
    try:
        rr.check_plausible(
            rec, units=units, accept_pga=args.accept_pga, accept_dt=args.accept_dt
        )
    except rr.ImplausibleRecordError as e:
        option = "--accept-pga" if e.quantity == "pga" else "--accept-dt"
        hint = ""
        if e.suggestion is not None and FORMATS[kind].takes_units:
            hint = f"; try --units {e.suggestion}"
        raise InputError(f"{e}{hint}. Pass {option} to use it anyway.") from None
    return rec


def record_args(sp, required: bool = False, repeat: bool = False) -> None:
    if repeat:
        sp.add_argument(
            "--record",
            action="append",
            required=required,
            metavar="PATH",
            help="a record file (repeat for several): "
            ".AT2, .V2A, .csv (t, a) or a one-column file",
        )
    else:
        sp.add_argument(
            "--record",
            required=required,
            metavar="PATH",
            help=".AT2, .V2A, .csv (t, a) or a one-column file",
        )
    sp.add_argument(
        "--dt",
        type=finite_float,
        metavar="SECONDS",
        help="sample interval (s), one-column files only",
    )
    sp.add_argument(
        "--units",
        help="acceleration units of a one-column or CSV "
        "file: g, m/s2, cm/s2 (gal), mm/s2 (CSV: m/s2 if not given)",
    )
    sp.add_argument("--component", help="V2A component name, e.g. N00E")
    sp.add_argument(
        "--format",
        choices=["at2", "v2a", "csv", "column"],
        help="the record's format (default: from the file extension; "
        "anything but .AT2/.V2A/.csv is one-column)",
    )
    sp.add_argument(
        "--accept-pga",
        action="store_true",
        help="use a record whose PGA is below 0.001 g or above 4 g",
    )
    sp.add_argument(
        "--accept-dt",
        action="store_true",
        help="use a record whose dt is below 1e-5 s or above 1 s",
    )


def common(sp) -> None:
    sp.add_argument(
        "--content",
        choices=["c1", "c2"],
        default="c2",
        help="content case of Sect. 4.1",
    )
    sp.add_argument(
        "--set",
        action="append",
        metavar="NAME=VALUE",
        help="any Design or Structure field, repeatable",
    )


def print_peaks(rows: dict[str, dict], file=None) -> None:
    file = file or sys.stdout
    from ..model._peak_table import PEAK_TABLE

    keys = [
        (p.name, p.label, "{:.5f}" if p.per == "2 l_x" else "{:.4f}")
        for p in PEAK_TABLE
    ]
    width = max(12, *(len(n) + 2 for n in rows))
    print("peak".ljust(14) + "".join(n.rjust(width) for n in rows), file=file)
    for key, label, fmt in keys:
        line = label.ljust(14)
        for r in rows.values():
            v = r.get(key)
            line += ("-" if v is None else fmt.format(v)).rjust(width)
        print(line, file=file)
