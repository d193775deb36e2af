"""The claim table under one or several readings, and its markdown."""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from ..figures import RecordNotFound, find_record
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


__all__ = ["claim_table", "markdown_table", "records_for", "reproduce"]


def records_for(folder=None) -> dict:
    """The paper's records found in `folder` (see `figures.records_dir`): Kobe and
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
        tag = hashlib.sha256(repr((kind, key, self.resolution, self.n_omega,
                                   sorted(self.records), version())).encode())  # fmt: skip
        path = self.folder / f"{kind}-{tag.hexdigest()[:16]}.json"
        if path.exists():
            return json.loads(path.read_text())
        facts = compute()
        path.write_text(json.dumps(facts))
        return facts

    def facts(self, reading: Reading) -> dict:
        if reading.frc_key() not in self.frc:
            self.frc[reading.frc_key()] = self._load(
                "frc", reading.frc_key(),
                lambda: frc_facts(reading, self.n_omega, self.stage))  # fmt: skip
        if reading.points_key() not in self.points:
            self.stage(f"steady-state phases at A and B ({reading.name})")
            self.points[reading.points_key()] = self._load(
                "points", reading.points_key(), lambda: point_phases(reading))  # fmt: skip
        if reading.map_key() not in self.maps:
            self.maps[reading.map_key()] = self._load(
                "maps", reading.map_key(),
                lambda: map_facts(reading, self.resolution, self.records, self.stage),
            )  # fmt: skip
        if self.soil is None:
            self.soil = soil_facts()
            seismic = {k: v for k, v in self.records.items() if k != "christchurch"}
            self.T_is = T_is_facts(seismic)
            self.bouc_wen = bouc_wen_facts()
        frc = {
            **self.frc[reading.frc_key()],
            "points": self.points[reading.points_key()],
        }
        return {"bouc_wen": self.bouc_wen, "frc": frc,
                "maps": self.maps[reading.map_key()], "soil": self.soil,
                "T_is": self.T_is}  # fmt: skip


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
    - `records`: the records folder (default `figures.records_dir()`).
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
    cache = _Cache(resolution, n_omega, recs, stage or (lambda s: None), cache)
    result = {"readings": {}, "facts": {}, "resolution": resolution,
              "n_omega": n_omega, "records": {k: r.name for k, r in recs.items()}}  # fmt: skip
    for r in readings:
        facts = cache.facts(r)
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
    lines = ["| # | where | claim | this project computes | verdict |",
             "|---|---|---|---|---|"]  # fmt: skip
    label = {"finding": "", "sanity": "*sanity check:* ", "context": "*context:* "}
    for row in result["readings"][reading]["rows"]:
        claim = label[row.get("kind", "finding")] + row["claim"]
        cells = [row["id"], row["where"], claim,
                 f"{row['numbers']} *(test: {row['test']})*", f"**{row['verdict']}**"]  # fmt: skip
        lines.append("| " + " | ".join(c.replace("|", "/") for c in cells) + " |")
    return "\n".join(lines) + "\n"


def verdict_matrix(result: dict) -> str:
    """Markdown: one row per claim, one column per reading, the verdicts; the
    last rows count the findings' verdicts (yes/partly/no), then the sanity
    checks' and the context rows' apart."""
    names = list(result["readings"])
    short = {"reproduced": "yes", "partly": "partly", "not": "no",
             "not checked": "n/a"}  # fmt: skip
    lines = ["| # | " + " | ".join(names) + " |",
             "|---|" + "---|" * len(names)]  # fmt: skip
    rows = [result["readings"][n]["rows"] for n in names]
    tag = {"finding": "", "sanity": " (sanity)", "context": " (context)"}
    for i, row in enumerate(rows[0]):
        cells = [short[r[i]["verdict"]] for r in rows]
        kind = tag[row.get("kind", "finding")]
        lines.append(f"| {row['id']}{kind} | " + " | ".join(cells) + " |")
    for kind, what in (("finding", "findings"), ("sanity", "sanity checks"),
                       ("context", "context")):  # fmt: skip
        totals = []
        for r in rows:
            t = tally(r, kind)
            totals.append(f"{t['reproduced']}/{t['partly']}/{t['not']}")
        lines.append(f"| {what}: yes/partly/no | " + " | ".join(totals) + " |")
    return "\n".join(lines) + "\n"
