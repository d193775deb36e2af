"""Recompute the reproduction report's tables:

    python -m tunnel_jax.reproduction [--resolution 41] [--n-omega 49]
        [--readings paper,transient-60s,...] [--out docs/reproduction]

writes `claims.md` (the table under the paper's reading), `readings.md` (the
verdicts under every reading), `figures.md` (per frequency-response figure, the
values at the resonance line and the best column under each reading), the
computed panels `fig8a.png` ... `fig13.png`, and `reproduction.json` (every row
of every reading, with the numbers) into `--out`; `--facts FILE` also writes every fact
the claims were judged on (curves and maps, some 13 MB at resolution 41).
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path

from . import READINGS, markdown_table, reproduce, verdict_matrix
from ._report import figure_tables, write_figures


def main(argv=None) -> None:
    from .._config import configure

    configure(host_devices="all", compilation_cache=True)
    p = argparse.ArgumentParser(
        prog="python -m tunnel_jax.reproduction", description=__doc__.splitlines()[0]
    )
    p.add_argument("--resolution", type=int, default=41, help="map points per axis")
    p.add_argument("--n-omega", type=int, default=49, help="frequencies per curve")
    p.add_argument(
        "--readings",
        default=",".join(READINGS),
        help=f"comma-separated, among {', '.join(READINGS)}",
    )
    p.add_argument("--records", help="the records folder (default: shared/records)")
    p.add_argument("--out", default="docs/reproduction", help="output folder")
    p.add_argument("--facts", metavar="FILE.json", help="also write every fact")
    p.add_argument(
        "--cache",
        metavar="DIR",
        help="keep each reading's facts here (JSON), so that a rerun "
        "recomputes only what changed",
    )
    a = p.parse_args(argv)
    names = [n.strip() for n in a.readings.split(",") if n.strip()]
    unknown = [n for n in names if n not in READINGS]
    if unknown or "paper" not in names:
        p.error(
            f"--readings must include 'paper' and name only {', '.join(READINGS)}"
            f" (unknown: {', '.join(unknown) or 'none'})"
        )
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = reproduce(
            [READINGS[n] for n in names],
            resolution=a.resolution,
            n_omega=a.n_omega,
            records=a.records,
            stage=lambda s: print(time.strftime("%X"), s, flush=True),
            out=a.facts,
            cache=a.cache,
        )
    rows = {k: v for k, v in res.items() if k != "facts"}
    (out / "reproduction.json").write_text(json.dumps(rows, indent=1) + "\n")
    head = (
        f"<!-- python -m tunnel_jax.reproduction --resolution {a.resolution} "
        f"--n-omega {a.n_omega}; {res['wall_s']:.0f} s -->\n"
    )
    (out / "claims.md").write_text(head + markdown_table(res))
    (out / "readings.md").write_text(head + verdict_matrix(res))
    (out / "figures.md").write_text(head + figure_tables(res))
    pngs = write_figures(res, out)
    print(
        f"wrote {out / 'claims.md'}, {out / 'readings.md'}, {out / 'figures.md'}, "
        f"{len(pngs)} PNGs, {out / 'reproduction.json'} in {res['wall_s']:.0f} s"
    )


if __name__ == "__main__":
    main()
