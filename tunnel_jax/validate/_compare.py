"""tunnel-jax against OpenSees: the comparison rows, the cases of issue 6 and the
validation table.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..ground._motion import Record
from ..model._params import Design, Structure
from ..systems._model import SystemName
from ._build import _check_system
from ._run import run_opensees


#: Acceptance limits of issue 6: peaks within 1 %, RMS differences within 2 %.
PEAK_TOL = 0.01
RMS_TOL = 0.02

#: The shared records used by `standard_cases`: key -> (file name, dt, units).
RECORD_FILES: dict[str, tuple[str, float, str]] = {
    "kobe": ("kobe_takarazuka_000.slammer_full_cmps2.txt", 0.01, "cm/s2"),
    "parkfield": ("parkfield_cholame2_065.slammer_g.txt", 0.01, "g"),
}


def _tj_histories(structure, design, record, system) -> dict[str, np.ndarray | float]:
    from ..solve._adaptive import simulate

    th = simulate(structure, design, record, system)
    out: dict[str, np.ndarray | float] = {"t": np.asarray(th.t)}
    out.update({k: np.asarray(v) for k, v in th.outputs.items()})
    out["a_c_peak"] = float(th.peaks.a_c_max)
    if th.peaks.u2_max is not None:
        out["u2_peak"] = float(th.peaks.u2_max)
    return out


def run_both(
    structure: Structure,
    design: Design,
    record: Record,
    system: SystemName = "hmdi",
    *,
    substeps: int = 10,
) -> tuple[dict[str, np.ndarray | float], dict[str, np.ndarray]]:
    """`(tunnel_jax, opensees)` time histories of one case (dicts of numpy arrays;
    the tunnel-jax one is `simulate(...).outputs` plus `t`, `a_c_peak`,
    `u2_peak`)."""
    tj_out = _tj_histories(structure, design, record, system)
    os_out = run_opensees(structure, design, record, system, substeps=substeps)
    return tj_out, os_out


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def _rows_for(case, a: Mapping, b: Mapping, names=("tunnel_jax", "opensees")):
    rows = []
    keys = ("a_c", "u2") if "u2" in a and "u2" in b else ("a_c",)
    ka, kb = names
    for q in keys:
        pa = a.get(f"{q}_peak", float(np.max(np.abs(a[q]))))
        pb = b.get(f"{q}_peak", float(np.max(np.abs(b[q]))))
        rel = abs(pb - pa) / abs(pa)
        rows.append(
            {
                "case": case,
                "quantity": f"{q}_peak",
                ka: pa,
                kb: pb,
                "rel_diff": rel,
                "limit": PEAK_TOL,
            }
        )
    for q in keys:
        ra, rb = _rms(a[q]), _rms(b[q])
        diff = _rms(np.asarray(b[q]) - np.asarray(a[q]))
        rows.append(
            {
                "case": case,
                "quantity": f"{q}_rms_diff",
                ka: ra,
                kb: rb,
                "rel_diff": diff / ra,
                "limit": RMS_TOL,
            }
        )
    for row in rows:
        row["ok"] = bool(row["rel_diff"] <= row["limit"])
    return rows


def compare(
    structure: Structure,
    design: Design,
    record: Record,
    system: SystemName = "hmdi",
    case_name: str | None = None,
    *,
    substeps: int = 10,
    histories: tuple[Mapping, Mapping] | None = None,
) -> list[dict[str, Any]]:
    """Compare tunnel-jax (`simulate`) and OpenSees on one case.

    **Arguments:**

    - `structure`, `design`, `record`, `system`: the case.
    - `case_name`: the label of the rows (default: system and record name).
    - `substeps`: OpenSees steps per record interval.
    - `histories`: a `(tunnel_jax, opensees)` pair from `run_both`, to skip the
      runs.

    **Returns:** rows `{"case", "quantity", "tunnel_jax", "opensees", "rel_diff",
    "limit", "ok"}` for the quantities `a_c_peak`, `u2_peak` (peaks of |a_c|,
    |u2| over the samples; rel_diff relative to tunnel-jax, limit 1 %) and
    `a_c_rms_diff`, `u2_rms_diff` (the two columns hold the RMS of each
    response, rel_diff = RMS(opensees - tunnel_jax) / RMS(tunnel_jax), limit
    2 %). The non-isolated system has no u2 rows.
    """
    _check_system(system)
    if case_name is None:
        case_name = f"{system} / {record.name}"
    if histories is None:
        histories = run_both(structure, design, record, system, substeps=substeps)
    return _rows_for(case_name, *histories)


def convergence_check(
    structure: Structure,
    design: Design,
    record: Record,
    system: SystemName = "hmdi",
    case_name: str | None = None,
    *,
    substeps: tuple[int, int] = (10, 20),
) -> list[dict[str, Any]]:
    """OpenSees against itself at two step sizes (dt/10 against dt/20 by default).

    **Returns:** the rows of `compare` with the columns `coarse` and `fine` in
    place of `tunnel_jax` and `opensees` (rel_diff relative to `fine`).
    """
    coarse = run_opensees(structure, design, record, system, substeps=substeps[0])
    fine = run_opensees(structure, design, record, system, substeps=substeps[1])
    if case_name is None:
        case_name = f"{system} / {record.name}"
    return _rows_for(case_name, fine, coarse, names=("fine", "coarse"))


class Case(NamedTuple):
    """One comparison case: `name`, `structure`, `design`, `system` and the key of
    its record in the mapping given to `validation_table` ("kobe", "parkfield")."""

    name: str
    structure: Structure
    design: Design
    system: SystemName
    record: str


def standard_cases(labels: Mapping[str, str] | None = None) -> list[Case]:
    """The cases of issue 6.

    `labels` maps a record key ("kobe", "parkfield") to the name used in the case
    names (default "Kobe", "Parkfield"), e.g. `{"kobe": "my_record.AT2"}` when the
    Kobe-keyed cases run on another record.

    1. The TMD benchmark of Sect. 3 (Table 2, psi = 1, content c1) under Kobe,
       uncontrolled (`"isolated"`) and controlled (`"hmdi"`).
    2. HMD (eta_I = 0) and HMDI (eta_I = 0.2) with T_h = 1.5 s, u_y = 0.2 m,
       eta_h = 0.1 (and the defaults of Sect. 4.2: T_is = 2 s, zeta_is = 0.1,
       zeta_h = 0, psi = 0, A = 1, gamma = 0.25, n = 1), hardening (beta = -0.5)
       and softening (beta = +0.5), content c2, under Kobe and Parkfield.
    """
    names = {"kobe": "Kobe", "parkfield": "Parkfield", **(labels or {})}
    c1, c2 = Structure.content("c1"), Structure.content("c2")
    tmd = Design.tmd_benchmark()
    kobe = names["kobe"]
    cases = [
        Case(f"TMD benchmark c1, uncontrolled, {kobe}", c1, tmd, "isolated", "kobe"),
        Case(f"TMD benchmark c1, controlled, {kobe}", c1, tmd, "hmdi", "kobe"),
    ]
    for rec in ("kobe", "parkfield"):
        label = names[rec]
        for device, eta_I in (("HMD", 0.0), ("HMDI", 0.2)):
            for kind, beta in (("hardening", -0.5), ("softening", 0.5)):
                d = Design(eta_h=0.1, eta_I=eta_I, T_h=1.5, u_y=0.2, beta=beta)
                name = f"{device} {kind} c2, {label}"
                cases.append(Case(name, c2, d, "hmdi", rec))
    return cases


def load_records(folder: str | os.PathLike) -> dict[str, Record]:
    """Read the records of `RECORD_FILES` that exist in `folder` (m/s^2)."""
    from ..ground.records import read_one_column

    folder = Path(folder)
    out = {}
    for key, (name, dt, units) in RECORD_FILES.items():
        path = folder / name
        if path.exists():
            out[key] = read_one_column(path, dt, units)
    return out


def validation_table(
    records: Mapping[str, Record] | str | os.PathLike,
    *,
    cases: Iterable[Case] | None = None,
    substeps: int = 10,
    progress: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every case whose record is available and return all `compare` rows.

    **Arguments:**

    - `records`: a mapping from record key ("kobe", "parkfield") to `Record`, or
      the folder holding the files of `RECORD_FILES`.
    - `cases`: default `standard_cases()`.
    - `substeps`: OpenSees steps per record interval.
    - `progress`: called with each case name before it runs (e.g. `print`).
    """
    if not isinstance(records, Mapping):
        records = load_records(records)
    rows = []
    for case in standard_cases() if cases is None else cases:
        if case.record not in records:
            continue
        if progress is not None:
            progress(case.name)
        rows += compare(
            case.structure,
            case.design,
            records[case.record],
            case.system,
            case.name,
            substeps=substeps,
        )
    return rows


def format_table(rows: Iterable[Mapping[str, Any]]) -> str:
    """The rows of `compare` / `validation_table` as a Markdown table."""
    rows = list(rows)
    if not rows:
        return ""
    cols = [
        k for k in rows[0] if k not in ("case", "quantity", "rel_diff", "limit", "ok")
    ]
    head = ["case", "quantity", *cols, "rel. diff", "limit", "ok"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [str(r["case"]), str(r["quantity"])]
        cells += [f"{r[c]:.5g}" for c in cols]
        cells += [
            f"{100 * r['rel_diff']:.3f} %",
            f"{100 * r['limit']:g} %",
            "yes" if r["ok"] else "NO",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
