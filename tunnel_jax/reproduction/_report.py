"""The claim table under one or several readings, and its markdown."""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..ground._paper_records import RecordNotFound, find_record
from ..runner._provenance import version
from ._claims import judge_all, tally
from ._facts import (
    T_is_facts,
    bouc_wen_facts,
    frc_facts,
    map_facts,
    point_phases,
    soil_facts,
)
from ._reading import PAPER, READINGS, Reading


__all__ = [
    "claim_table",
    "figure_tables",
    "markdown_table",
    "records_for",
    "reproduce",
    "write_figures",
]


def records_for(folder=None) -> dict:
    """The paper's records found in `folder` (see `ground.records_dir`): Kobe and
    Parkfield are shared; Christchurch 2011 only if the user has it."""
    out = {}
    for name in ("kobe", "parkfield", "christchurch"):
        try:
            out[name] = find_record(name, folder)
        except RecordNotFound:
            continue
    return out


class _Cache:
    """Facts computed once per key: readings that differ only in the
    frequency-response options share the maps, and the other way round."""

    def __init__(self, resolution, n_omega, records, stage, folder=None):
        self.folder = None if folder is None else Path(folder)
        if self.folder is not None:
            self.folder.mkdir(parents=True, exist_ok=True)
        self.resolution, self.n_omega = resolution, n_omega
        self.records, self.stage = records, stage
        self.frc, self.maps, self.points = {}, {}, {}
        self.soil = self.T_is = None

    def _load(self, kind, key, compute):
        """Facts from the cache folder if there, else computed (and saved)."""
        if self.folder is None:
            return compute()
        tag = hashlib.sha256(
            repr(
                (
                    kind,
                    key,
                    self.resolution,
                    self.n_omega,
                    sorted(self.records),
                    version(),
                )
            ).encode()
        )
        path = self.folder / f"{kind}-{tag.hexdigest()[:16]}.json"
        if path.exists():
            return json.loads(path.read_text())
        facts = compute()
        path.write_text(json.dumps(facts))
        return facts

    def facts(self, reading: Reading) -> dict:
        if reading.frc_key() not in self.frc:
            self.frc[reading.frc_key()] = self._load(
                "frc",
                reading.frc_key(),
                lambda: frc_facts(reading, self.n_omega, self.stage),
            )
        if reading.points_key() not in self.points:
            self.stage(f"steady-state phases at A and B ({reading.name})")
            self.points[reading.points_key()] = self._load(
                "points", reading.points_key(), lambda: point_phases(reading)
            )
        if reading.map_key() not in self.maps:
            self.maps[reading.map_key()] = self._load(
                "maps",
                reading.map_key(),
                lambda: map_facts(reading, self.resolution, self.records, self.stage),
            )
        if self.soil is None:
            self.soil = soil_facts()
            seismic = {k: v for k, v in self.records.items() if k != "christchurch"}
            self.T_is = T_is_facts(seismic)
            self.bouc_wen = bouc_wen_facts()
        frc = {
            **self.frc[reading.frc_key()],
            "points": self.points[reading.points_key()],
        }
        return {
            "bouc_wen": self.bouc_wen,
            "frc": frc,
            "maps": self.maps[reading.map_key()],
            "soil": self.soil,
            "T_is": self.T_is,
        }


def reproduce(
    readings: Sequence[Reading] | None = None,
    *,
    resolution: int = 41,
    n_omega: int = 33,
    records=None,
    stage: Callable[[str], None] | None = print,
    out: str | Path | None = None,
    cache: str | Path | None = None,
) -> dict:
    """The claim table of the paper's findings under each reading.

    **Arguments:**

    - `readings`: the `Reading`s (default: every one of `READINGS`, the paper's
      first).
    - `resolution`: points per axis of the maps (the paper's figures: 41 is a
      fine grid; the verdicts of the map claims are stable from about 21).
    - `n_omega`: frequencies of the uniform grid of the frequency-response curves
      (0.5-8 rad/s; the isolated resonance and the points of Fig. 10 are added).
    - `records`: the records folder (default `ground.records_dir()`).
    - `stage`: called with a line before each computation (None: silent).
    - `out`: a JSON file to write the result to, facts included.
    - `cache`: a folder where the facts of each reading are kept (JSON, keyed by
      what they depend on and the tunnel-jax version), so that a rerun or another
      reading sharing them does not recompute them.

    **Returns:** `{"readings": {name: {"reading": description, "rows": [row,
    ...]}}, "facts": {name: facts}, "resolution", "n_omega", "records",
    "wall_s"}`; a row is `{"id", "where", "claim", "test", "numbers", "verdict"}`.
    """
    readings = list(READINGS.values()) if readings is None else list(readings)
    t0 = time.perf_counter()
    recs = records_for(records)
    facts_of = _Cache(resolution, n_omega, recs, stage or (lambda s: None), cache)
    result: dict[str, Any] = {
        "readings": {},
        "facts": {},
        "resolution": resolution,
        "n_omega": n_omega,
        "records": {k: r.name for k, r in recs.items()},
    }
    for r in readings:
        facts = facts_of.facts(r)
        result["readings"][r.name] = {"reading": r.describe(), "rows": judge_all(facts)}
        result["facts"][r.name] = facts
    result["wall_s"] = time.perf_counter() - t0
    if out is not None:
        Path(out).write_text(json.dumps(result))
    return result


def claim_table(reading: Reading = PAPER, **kw) -> list[dict]:
    """The rows of the claim table under one reading (see `reproduce`)."""
    return reproduce([reading], **kw)["readings"][reading.name]["rows"]


def markdown_table(result: dict, reading: str = "paper") -> str:
    """The claim table of one reading of `reproduce`'s result as markdown."""
    lines = [
        "| # | where | claim | this project computes | verdict |",
        "|---|---|---|---|---|",
    ]
    label = {"finding": "", "sanity": "*sanity check:* ", "context": "*context:* "}
    for row in result["readings"][reading]["rows"]:
        claim = label[row.get("kind", "finding")] + row["claim"]
        close = (
            f" (close call: {100 * row['gap']:.0f} % from its threshold)"
            if row.get("close")
            else ""
        )
        cells = [
            row["id"],
            row["where"],
            claim,
            f"{row['numbers']} *(test: {row['test']})*",
            f"**{row['verdict']}**{close}",
        ]
        lines.append("| " + " | ".join(c.replace("|", "/") for c in cells) + " |")
    return "\n".join(lines) + "\n"


def verdict_matrix(result: dict) -> str:
    """Markdown: one row per claim, one column per reading, the verdicts; the
    last rows count the findings' verdicts (yes/partly/no), then the sanity
    checks' and the context rows' apart; `*` marks a close call (a deciding
    number within 10 % of its threshold)."""
    names = list(result["readings"])
    short = {"reproduced": "yes", "partly": "partly", "not": "no", "not checked": "n/a"}
    lines = ["| # | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    rows = [result["readings"][n]["rows"] for n in names]
    tag = {"finding": "", "sanity": " (sanity)", "context": " (context)"}
    for i, row in enumerate(rows[0]):
        cells = [
            short[r[i]["verdict"]] + ("*" if r[i].get("close") else "") for r in rows
        ]
        kind = tag[row.get("kind", "finding")]
        lines.append(f"| {row['id']}{kind} | " + " | ".join(cells) + " |")
    for kind, what in (
        ("finding", "findings"),
        ("sanity", "sanity checks"),
        ("context", "context"),
    ):
        totals = []
        for r in rows:
            t = tally(r, kind)
            totals.append(f"{t['reproduced']}/{t['partly']}/{t['not']}")
        lines.append(f"| {what}: yes/partly/no | " + " | ".join(totals) + " |")
    return "\n".join(lines) + "\n"


#: The best HMDI column of each frequency-response figure, as the text states it.
PAPER_BEST = {"8a": 1.5, "8b": 2.5, "9a": 1.0, "9b": 2.0}


def figure_tables(result: dict, reading: str = "paper") -> str:
    """Markdown: per frequency-response figure, a table of the values at the
    resonance line (rows T_h; columns isolated / HMD / HMDI, a_c/g and u2), the
    paper's best HMDI column, this project's under the reading, and the readings
    of `result` under which the best column (a_c and u2) is the paper's.

    **Arguments:** `result` of `reproduce` (with its facts); `reading`, the
    reading of the tables.

    **Returns:** the markdown.
    """
    from ._judge_harmonic import _at, _best_T_h

    facts = result["facts"]
    out = []
    for fig, best in PAPER_BEST.items():
        cols = facts[reading]["frc"][fig]
        out += [
            f"**Fig. {fig}** (at the isolated-only resonance line, {reading}):",
            "",
            "| T_h (s) | a_c/g isolated | HMD | HMDI | u2 (m) isolated | HMD | HMDI |",
            "|---|---|---|---|---|---|---|",
        ]
        for k, col in cols.items():
            vals = [
                _at(col, s, q) for q in ("a", "u") for s in ("isolated", "hmd", "hmdi")
            ]
            out.append(
                f"| {float(k):g} | " + " | ".join(f"{v:.3f}" for v in vals) + " |"
            )
        ours = _best_T_h(facts[reading], fig)
        flips = [
            n
            for n, f in facts.items()
            if all(np.isclose(v, best) for v in _best_T_h(f, fig).values())
        ]
        out += [
            "",
            f"Best HMDI column: the paper {best:g} s (a_c and u2); here a_c "
            f"{ours['a']:g} s, u2 {ours['u']:g} s. Readings giving the paper's "
            f"column in both: {', '.join(flips) or 'none'}.",
            "",
        ]
    return "\n".join(out)


def write_figures(result: dict, out: str | Path, reading: str = "paper") -> list[Path]:
    """PNGs of the computed panels beside the paper's: Figs. 8a, 8b, 9a, 9b (a_c
    and u2 over Omega, isolated thin, HMD dashed, HMDI thick, the resonance line
    dotted) and Figs. 12, 13 (the maps, the isolation-alone levels dotted, the
    minima marked), under one reading.

    **Arguments:** `result` of `reproduce` (with its facts); `out`, the folder;
    `reading`, the reading drawn.

    **Returns:** the paths written.
    """
    import matplotlib.pyplot as plt

    out, facts, paths = Path(out), result["facts"][reading], []
    for fig in PAPER_BEST:
        cols = facts["frc"][fig]
        f, axes = plt.subplots(
            2, len(cols), figsize=(8, 4.6), sharex=True, sharey="row", squeeze=False
        )
        for j, (k, col) in enumerate(cols.items()):
            om = np.asarray(col["omegas"])
            for i, q in enumerate(("a", "u")):
                ax = axes[i, j]
                ax.plot(om, col["isolated"][q], color="0.4", lw=0.8, label="isolated")
                ax.plot(om, col["hmd"][q], "k--", lw=1.2, label="HMD")
                ax.plot(om, col["hmdi"][q], "k-", lw=2.0, label="HMDI")
                ax.axvline(col["res"], color="0.3", ls=":", lw=0.8)
            axes[0, j].set_title(f"$T_h$ = {float(k):g} s", fontsize=9)
            axes[1, j].set_xlabel(r"$\Omega$ (rad/s)")
        axes[0, 0].set_ylabel("max $a_c/g$")
        axes[1, 0].set_ylabel("max $u_2$ (m)")
        axes[0, 0].legend(fontsize=7, frameon=False)
        f.suptitle(f"Fig. {fig} computed ({reading})", fontsize=10)
        f.tight_layout()
        paths.append(out / f"fig{fig}.png")
        f.savefig(paths[-1], dpi=90)
        plt.close(f)
    for name in ("12", "13"):
        if name not in facts["maps"]:
            continue
        f, axes = plt.subplots(2, 2, figsize=(8, 6.4), squeeze=False)
        for i, row in enumerate(("hard", "soft")):
            m = facts["maps"][name][row]
            x, y = np.asarray(m["x"]), np.asarray(m["y"])
            for j, (q, lab) in enumerate((("a", "$a_c/g$"), ("u", "$u_2/(2 l_x)$"))):
                ax, g = axes[i, j], np.asarray(m[q], dtype=float)
                cs = ax.contourf(x, y, g, levels=14, cmap="Greys")
                f.colorbar(cs, ax=ax)
                lev = m[f"iso_{q}"]
                if g.min() < lev < g.max():
                    ax.contour(
                        x, y, g, levels=[lev], colors="k", linestyles=":", linewidths=2
                    )
                jj, ii = np.unravel_index(np.nanargmin(g), g.shape)
                ax.plot(x[ii], y[jj], "x", color="tab:red", ms=9, mew=2)
                ax.set_title(
                    f"{lab}, {'hardening' if row == 'hard' else 'softening'}",
                    fontsize=9,
                )
                ax.set_xlabel("$T_h$ (s)")
                ax.set_ylabel(r"$\eta_I$")
        f.suptitle(
            f"Fig. {name} computed ({reading}; light: low; dotted: "
            "isolation alone; x: the minimum)",
            fontsize=10,
        )
        f.tight_layout()
        paths.append(out / f"fig{name}.png")
        f.savefig(paths[-1], dpi=90)
        plt.close(f)
    return paths
