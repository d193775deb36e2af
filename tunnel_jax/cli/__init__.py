"""The `tunnel-jax` command line: argument parsing, messages and exit codes only.

One module per command group: `_run` (simulate, demo), `_maps` (map, frf,
spectrum), `_paper` (figure, validate), `_tune` (tune), `_assess`
(target-spectrum, scale, ida, fragility), `_stochastic` (stochastic); `_common`
holds the shared option types, checks and messages.

Exit codes: 0 success; 2 bad input (parameters, files, output paths, an
implausible record, a missing optional package); 3 a solver failure or no
feasible design; 4 a validation outside its limits; 130 interrupted (Ctrl-C),
the partial `--out` store kept for resume.
"""

from __future__ import annotations

import argparse
import sys

from ._common import (
    EXIT_DISAGREE,
    EXIT_INPUT,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_SOLVER,
    InputError,
    MissingExtra,
    add_progress,
    common,
    distributed_args,
    finite_float,
    parse_sets,
    positive_float,
    positive_int,
    record_args,
    substeps_arg,
)


__all__ = [
    "EXIT_DISAGREE",
    "EXIT_INPUT",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_SOLVER",
    "InputError",
    "MissingExtra",
    "build_parser",
    "main",
]

_SYSTEMS = ["fixed", "isolated", "hmdi"]


class _Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Appends `(default: X)` to every option's help, except where there is no
    default (None: the help says what happens without it) or it is a flag."""

    def _get_help_string(self, action):
        if action.default is None or action.default is False:
            return action.help
        return super()._get_help_string(action)


def _add_demo(parser) -> None:
    """The `demo` command's options."""
    from . import _run

    d = parser(
        "demo",
        "a performance map and the three systems' time histories "
        "under the built-in synthetic record (20-30 s)",
    )
    d.add_argument("--seed", type=int, default=0, help="seed of the synthetic record")
    d.add_argument(
        "--resolution",
        type=positive_int,
        default=21,
        help="points per map axis (T_h and eta_I)",
    )
    d.add_argument(
        "--out-dir",
        default=".",
        metavar="DIR",
        help="folder for tunnel-jax-demo-map.png and "
        "tunnel-jax-demo-time-histories.png",
    )
    d.add_argument("--no-plots", action="store_true", help="write no figure")
    add_progress(d)
    d.set_defaults(func=_run.cmd_demo)


def _add_simulate(parser) -> None:
    """The `simulate` command's options."""
    from . import _run

    s = parser("simulate", "one simulation: peaks and time histories")
    record_args(s)
    s.add_argument(
        "--harmonic",
        type=positive_float,
        metavar="OMEGA",
        help="harmonic ground motion of this circular frequency (rad/s) "
        "instead of --record",
    )
    s.add_argument(
        "--amplitude",
        type=finite_float,
        default=0.981,
        help="harmonic amplitude (m/s2; 0.981 = 0.1 g)",
    )
    s.add_argument(
        "--t-end",
        type=positive_float,
        metavar="SECONDS",
        help="length of the harmonic time histories written with --out "
        "(without it: 20 periods, at least 60 s)",
    )
    s.add_argument("--system", choices=_SYSTEMS, default="hmdi", help="the system")
    s.add_argument(
        "--reference",
        action="store_true",
        help="the adaptive diffrax solve (the accuracy reference) instead "
        "of the fixed-step kernel for a record",
    )
    common(s)
    s.add_argument("--json", action="store_true", help="print the peaks as JSON")
    s.add_argument("--out", metavar="FILE.csv", help="write the time histories (CSV)")
    s.set_defaults(func=_run.cmd_simulate)


def _add_map(parser) -> None:
    """The `map` command's options."""
    from . import _maps

    m = parser("map", "a performance map over two design parameters")
    record_args(m)
    m.add_argument(
        "--suite",
        help="a named record suite instead of --record: "
        "fema-p695-far-field or fema-p695-far-field-normalized "
        "(needs the extra tunnel-jax[records])",
    )
    m.add_argument(
        "--scaled",
        metavar="SUITE.nc",
        help="the scaled records of `tunnel-jax scale --out` (with "
        "--suite or --records-dir for their source; FEMA P-695 by "
        "default), combined by the code's rule",
    )
    m.add_argument(
        "--records-dir",
        metavar="DIR",
        help="with --scaled: the folder of the suite's records",
    )
    m.add_argument(
        "--x",
        required=True,
        metavar="NAME=START:STOP:COUNT",
        help="first axis, e.g. T_h=0.5:3.0:41",
    )
    m.add_argument(
        "--y",
        required=True,
        metavar="NAME=START:STOP:COUNT",
        help="second axis, e.g. eta_I=0:0.5:41",
    )
    m.add_argument(
        "--window",
        type=positive_float,
        metavar="T_END",
        help="map on the first T_END seconds of every record; the "
        "minimum's design is then rerun on the full records",
    )
    m.add_argument("--system", choices=_SYSTEMS, default="hmdi", help="the system")
    m.add_argument(
        "--substeps",
        type=substeps_arg,
        default="auto",
        help="RK4 steps per record sample: auto (default: the fewest "
        "that the model's spectrum allows for each record's dt) "
        "or an integer",
    )
    m.add_argument(
        "--chunk-size",
        type=positive_int,
        help="points per compiled call (without it: chunks of at most 1024)",
    )
    m.add_argument(
        "--no-shard",
        dest="shard",
        action="store_false",
        help="run on one device (by default each chunk is split over "
        "all JAX devices, one per core)",
    )
    add_progress(m)
    m.add_argument(
        "--out",
        metavar="MAP.nc|MAP.zarr",
        help="write the map: a Zarr store (MAP.zarr) or one netCDF "
        "file; written chunk by chunk, an interrupted run resumes",
    )
    distributed_args(m)
    m.add_argument("--plot", metavar="MAP.png", help="draw the map to this PNG")
    m.add_argument("--json", action="store_true", help="print the summary as JSON")
    common(m)
    m.set_defaults(func=_maps.cmd_map)


def _add_frf(parser) -> None:
    """The `frf` command's options."""
    from . import _maps

    fr = parser("frf", "steady-state frequency-response curves")
    fr.add_argument(
        "--omega",
        default="0.5:8:200",
        metavar="START:STOP:COUNT",
        help="frequencies (rad/s)",
    )
    fr.add_argument(
        "--system",
        action="append",
        choices=_SYSTEMS,
        help="repeatable (without it: isolated and hmdi)",
    )
    fr.add_argument(
        "--amplitude",
        type=finite_float,
        default=0.981,
        help="ground acceleration amplitude (m/s2; 0.981 = 0.1 g)",
    )
    fr.add_argument(
        "--sweep",
        choices=["none", "up", "down"],
        default="none",
        help="continue each run from the previous frequency's state",
    )
    fr.add_argument(
        "--measure",
        choices=["steady", "transient"],
        default="steady",
        help="steady-state peaks (the paper's reading), or the maxima of "
        "a run of --duration s from rest (docs: Reproduction "
        "report)",
    )
    fr.add_argument(
        "--duration",
        type=finite_float,
        metavar="S",
        help="run length of --measure transient (s)",
    )
    fr.add_argument("--out", metavar="FRF.nc", help="write the curves (netCDF)")
    fr.add_argument("--plot", metavar="FRF.png", help="draw the curves to this PNG")
    fr.add_argument("--json", action="store_true", help="print the curves as JSON")
    add_progress(fr)
    common(fr)
    fr.set_defaults(func=_maps.cmd_frf)


def _add_spectrum(parser) -> None:
    """The `spectrum` command's options."""
    from . import _maps

    sp = parser("spectrum", "a record's elastic response spectrum")
    record_args(sp, required=True)
    sp.add_argument("--zeta", type=finite_float, default=0.05, help="damping ratio")
    sp.add_argument(
        "--periods",
        default="0.05:5.0:100",
        metavar="START:STOP:COUNT",
        help="spectral periods (s)",
    )
    sp.add_argument(
        "--plot",
        metavar="FILE.png",
        help="draw the record and its spectrum to this PNG",
    )
    sp.add_argument("--json", action="store_true", help="print the spectrum as JSON")
    sp.set_defaults(func=_maps.cmd_spectrum)


def _add_figure(parser) -> None:
    """The `figure` command's options."""
    from . import _paper

    f = parser("figure", "draw a figure of the paper (fig2 ... fig18, all)")
    f.add_argument("name", help="fig2, fig7, fig8, ..., fig18, or all")
    f.add_argument(
        "--records-dir",
        metavar="DIR",
        help="folder of the records (without it: $TUNNEL_JAX_RECORDS, "
        "else the nearest shared/records)",
    )
    f.add_argument(
        "--resolution",
        type=positive_int,
        default=41,
        help="points per map axis, or frequencies per curve",
    )
    f.add_argument(
        "--out-dir",
        default=".",
        metavar="DIR",
        help="existing folder for the PNG files",
    )
    add_progress(f)
    f.set_defaults(func=_paper.cmd_figure)


def _add_validate(parser) -> None:
    """The `validate` command's options."""
    from . import _paper

    v = parser(
        "validate",
        "compare with the same model in OpenSees (needs the "
        "extra tunnel-jax[validate])",
    )
    record_args(v)
    v.add_argument(
        "--records-dir",
        metavar="DIR",
        help="folder with the Kobe and Parkfield records (without it: "
        "$TUNNEL_JAX_RECORDS, else the nearest shared/records)",
    )
    v.add_argument(
        "--substeps",
        type=positive_int,
        default=10,
        help="OpenSees steps per record sample",
    )
    v.add_argument(
        "--plots-dir",
        metavar="DIR",
        help="write the overlay plot validate_tmd.png into this existing "
        "folder (without it: no plot)",
    )
    v.add_argument("--json", action="store_true", help="print the table as JSON")
    add_progress(v)
    v.set_defaults(func=_paper.cmd_validate)


def _add_tune(parser) -> None:
    """The `tune` command's options."""
    from . import _tune

    t = parser("tune", "gradient-based HMDI design (minimum peak a_c/g)")
    record_args(t, repeat=True)
    t.add_argument(
        "--scaled",
        metavar="SUITE.nc",
        help="tune on the scaled records of `tunnel-jax scale --out` "
        "(FEMA P-695 by default, else --suite/--records-dir), with "
        "the code's combination rule as the objective",
    )
    t.add_argument("--suite", help="with --scaled: the named suite of its records")
    t.add_argument(
        "--records-dir", metavar="DIR", help="with --scaled: the folder of its records"
    )
    t.add_argument(
        "--window",
        type=positive_float,
        metavar="T_END",
        help="use the first T_END seconds of every record",
    )
    t.add_argument(
        "--vary", default="T_h,eta_I", help="fields to tune, comma-separated"
    )
    t.add_argument(
        "--bounds",
        action="append",
        metavar="NAME=LO:HI",
        help="box bounds, repeatable (without it: T_h=0.5:3.0, eta_I=0:0.5, ...)",
    )
    t.add_argument(
        "--limit-u2",
        type=finite_float,
        metavar="LIMIT",
        help="upper limit of u2/(2 l_x) for every record (without it: no limit)",
    )
    t.add_argument(
        "--objective",
        choices=["single", "mean", "worst"],
        help="without it: single for one record, mean for several",
    )
    t.add_argument("--starts", type=positive_int, default=8, help="parallel starts")
    t.add_argument(
        "--system", choices=["isolated", "hmdi"], default="hmdi", help="the system"
    )
    t.add_argument(
        "--pareto",
        metavar="OUT_PREFIX",
        help="also sweep the u2 limit: OUT_PREFIX.json and, when "
        "--vary has two fields, OUT_PREFIX.png",
    )
    t.add_argument(
        "--pareto-points",
        type=positive_int,
        default=6,
        metavar="N",
        help="number of u2 limits of the --pareto sweep",
    )
    add_progress(t)
    common(t)
    t.add_argument("--json", action="store_true", help="print the result as JSON")
    t.set_defaults(func=_tune.cmd_tune)


class _Version(argparse.Action):
    """`--version`: the installed distribution's version (importlib.metadata, read
    only when asked: `--help` and the commands do not pay for it), then exit 0."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, help=None):
        super().__init__(
            option_strings, dest, nargs=0, default=argparse.SUPPRESS, help=help
        )

    def __call__(self, parser, namespace, values, option_string=None):
        import tunnel_jax

        print(f"tunnel-jax {tunnel_jax.__version__}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    """The `tunnel-jax` parser, every command's options included.

    Cheap: neither JAX nor numpy is imported (the commands import what they need
    when they run), so `--help`, `--version` and an argument error answer at once.

    **Returns:**

    The `argparse.ArgumentParser`; `parse_args` gives a namespace whose `func(args)`
    runs the command and returns its exit code.
    """
    from . import _assess, _stochastic

    p = argparse.ArgumentParser(
        prog="tunnel-jax",
        description="Seismic protection of utility-tunnel contents: isolated frame "
        "+ HMDI. Start with `tunnel-jax demo`.",
        epilog="Exit codes: 0 success, 2 bad input, 3 solver failure or no "
        "feasible design, 4 validation outside its limits.",
        formatter_class=_Formatter,
    )
    p.add_argument("--version", action=_Version, help="print the version and exit")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def parser(name, help):
        return sub.add_parser(
            name, help=help, description=help, formatter_class=_Formatter
        )

    for add in (
        _add_demo,
        _add_simulate,
        _add_map,
        _add_frf,
        _add_spectrum,
        _add_figure,
        _add_validate,
        _add_tune,
    ):
        add(parser)
    _assess.register(parser, common, add_progress, _SYSTEMS)
    _stochastic.register(parser, common, add_progress, _SYSTEMS)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run `tunnel-jax` with these arguments.

    **Arguments:**

    - `argv`: the arguments after the program name (without it: `sys.argv[1:]`).

    **Returns:**

    The exit code (0, 2, 3, 4 or 130; see the module's docstring). `--help`,
    `--version` and argparse's errors raise `SystemExit` (0 or 2) before JAX is
    imported; a malformed `--set NAME=VALUE` returns 2 before it too.
    """
    args = build_parser().parse_args(argv)
    try:
        parse_sets(getattr(args, "set", None))
    except InputError as e:
        print(f"tunnel-jax: error: {e}", file=sys.stderr)
        return EXIT_INPUT
    # The command line is a tunnel-jax process of its own: float64, one host device
    # per core (the runner shards every batch over them), the compilation cache and
    # the XLA:CPU flags, before anything starts a JAX backend.
    from tunnel_jax._config import configure

    configure(host_devices="all", compilation_cache=True, xla_cpu_flags=True)
    import tunnel_jax as tj

    try:
        return args.func(args)
    except MissingExtra as e:
        print(f"tunnel-jax: {e}", file=sys.stderr)
        return EXIT_INPUT
    except (
        InputError,
        tj.ParameterError,
        tj.RecordFormatError,
        FileNotFoundError,
    ) as e:
        print(f"tunnel-jax: error: {e}", file=sys.stderr)
        return EXIT_INPUT
    except tj.SolverError as e:
        print(f"tunnel-jax: solver failed: {e}", file=sys.stderr)
        return EXIT_SOLVER
    except KeyboardInterrupt:
        print(f"tunnel-jax: interrupted{_kept(args)}", file=sys.stderr)
        return EXIT_INTERRUPTED


def _kept(args) -> str:
    """What an interrupted command leaves: the partial store of `--out`, if any."""
    import os

    out = getattr(args, "out", None)
    for path in (out, f"{out}.partial.zarr") if out else ():
        if os.path.exists(path):
            return (
                f"; the partial result {os.path.abspath(path)} is kept: run the "
                "same command again to resume"
            )
    return ""


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
