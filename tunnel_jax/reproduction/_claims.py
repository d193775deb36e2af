"""The paper's findings of Sects. 5-7 and of the conclusions, one `Claim` each,
judged on the facts of `_facts.py`.

A claim's `judge(facts)` returns `(numbers, verdict)` or `(numbers, verdict,
gap)`: the numbers this project computes, in one line, `"reproduced"`,
`"partly"` or `"not"` (or `"not checked"` when a fact is missing, e.g. a record
not shared), and the smallest relative distance of a deciding number to its
threshold (`_verdict.gap`; under 10 %: a close call). The thresholds are
stated in each claim's `test`, the words of the paper turned into a number
("significantly": by at least 30 %; "about equal": within 15 %).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._judge_harmonic import (
    _best_column,
    _best_in_column,
    _both_reduce,
    _fig2,
    _fig2_gamma,
    _hmdi_vs_hmd_both,
    _nominal,
    _phases,
    _point_B_equal,
    _points_order,
    _ratio_claim,
    _reduce_every_column,
    _shorter_than_T_is,
    _soft_shorter,
    _soil,
    _split_peaks,
)
from ._judge_seismic import (
    _above_all,
    _contour,
    _fig14_loops,
    _fig14_phase,
    _fig15_inclined,
    _fig15_mainly_u,
    _fig15_regions,
    _fig15_T_is3_a,
    _fig15_two_minima,
    _fig16,
    _fig17_dashed,
    _fig17_u_like_kobe,
    _fig17_vs_12,
    _fig18_levels,
    _hard_soft_similar,
    _hard_vs_soft,
    _hysteretic_role,
    _minima_apart,
    _overlap,
    _reduces_a,
    _region_with_min,
    _smaller_region_T_is3,
    _T_is_controlled,
    _T_is_trend,
    _u_min_identified,
    _u_optimum_a,
    _wide_range,
)
from ._verdict import NA, NOT, PART, REP


__all__ = ["CLAIMS", "KINDS", "Claim", "judge_all", "tally"]

#: What a row is: a finding of the paper; a sanity check (a property of the
#: model's equations that the paper states, which cannot fail once Eq. 4 is
#: coded as written); context (a number the report adds, not the paper's
#: statement). Only findings are counted in the tallies.
KINDS = ("finding", "sanity", "context")
#: A verdict is a close call when a deciding number is within 10 % of its
#: threshold.
CLOSE = 0.1


@dataclass(frozen=True)
class Claim:
    """One row: `id`, `where` (section and figure), `claim` (one line, the
    paper's words shortened or quoted), `test` (what is computed and the
    threshold), `judge(facts) -> (numbers, verdict)`, and `kind` (one of
    `KINDS`)."""

    id: str
    where: str
    claim: str
    test: str
    judge: Callable[[dict], tuple[str, str]]
    kind: str = "finding"


# --------------------------------------------------------------------- the table
_F8 = "Sect. 5.2, Fig. 8a"
CLAIMS: tuple[Claim, ...] = (
    Claim(
        "2.1",
        "Sect. 2.3.1, Fig. 2",
        "Eq. 4 with beta = -0.75 gives hardening loops, beta = +0.75 softening ones.",
        "force at 2 u_y above the linear 2 k_h u_y for beta < 0, below for beta > 0",
        _fig2,
        "sanity",
    ),
    Claim(
        "2.2",
        "Sect. 2.3.1, Fig. 2",
        '"larger values of gamma result in broader hysteresis loops, corresponding '
        'to increased energy dissipation"',
        "area of the steady loop (Delta_h = 2 u_y sin t) rises with gamma = 0.25, "
        "0.5, 0.75, beta = -0.75 and +0.75",
        _fig2_gamma,
        "sanity",
    ),
    Claim(
        "7.1",
        "Sect. 5.1, Fig. 7",
        "The isolated system's response hardly depends "
        "on the soil; the non-isolated one strongly does.",
        "spread over the three "
        "soils relative to the peak: isolated < 5 %, non-isolated > 25 %",
        _soil,
    ),
    Claim(
        "8a.1",
        _F8,
        "T_h = 2.0 s: HMD and HMDI both reduce a_c and u2 markedly at "
        "the isolated resonance.",
        "all four reductions >= 30 % (partly: > 0)",
        _both_reduce("8a", 2.0),
    ),
    Claim(
        "8a.2",
        _F8,
        "T_h = 2.0 s: HMD and HMDI reduce a_c by about the same amount.",
        "HMDI/HMD a_c at the line within 15 % (partly 30 %)",
        _ratio_claim("8a", 2.0, "a", "equal"),
    ),
    Claim(
        "8a.3",
        _F8,
        "T_h = 2.0 s: the HMDI reduces u2 noticeably more than the HMD.",
        "HMDI/HMD u at the line <= 0.85 (partly < 1)",
        _ratio_claim("8a", 2.0, "u", "hmdi"),
    ),
    Claim(
        "8a.4",
        _F8,
        '"in the left column (T_h = 1.5 s), the best performance is achieved by '
        "the system equipped with the HMDI, as it provides the greatest reduction "
        'in both a_c and u2"',
        "within the T_h = 1.5 s column: HMDI below the HMD and isolation alone, "
        "a_c and u, at the line (across the columns: 8a.6)",
        _best_in_column("8a", 1.5),
    ),
    Claim(
        "8a.5",
        _F8,
        "T_h = 2.5 s: the HMDI performs worse than the HMD.",
        "HMDI above HMD in a_c and u at the line",
        _hmdi_vs_hmd_both("8a", 2.5, "hmd"),
    ),
    Claim(
        "8a.6",
        _F8,
        "Nominal tuning (T_h = T_is) is not best; a shorter T_h is.",
        "best HMDI T_h < T_is, a_c and u",
        _shorter_than_T_is("8a", 2.0),
    ),
    Claim(
        "8b.1",
        "Sect. 5.2, Fig. 8b",
        "T_is = 3 s: the HMDI with T_h = 2.5 s is best in both a_c and u2.",
        "HMDI at 2.5 s lowest of the HMDI columns, a_c and u",
        _best_column("8b", 2.5),
    ),
    Claim(
        "8b.2",
        "Sect. 5.2, Fig. 8b",
        '"The same conclusions for T_is = 2.0 s can be confirmed": 8a.1 at '
        "T_h = 3.0 s (both devices reduce a_c and u2 markedly).",
        "all four reductions >= 30 % (partly: > 0)",
        _both_reduce("8b", 3.0),
    ),
    Claim(
        "8b.3",
        "Sect. 5.2, Fig. 8b",
        '"The same conclusions ... can be confirmed": 8a.2 at T_h = 3.0 s (HMD '
        "and HMDI reduce a_c by about the same amount).",
        "HMDI/HMD a_c at the line within 15 % (partly 30 %)",
        _ratio_claim("8b", 3.0, "a", "equal"),
    ),
    Claim(
        "8b.4",
        "Sect. 5.2, Fig. 8b",
        '"The same conclusions ... can be confirmed": 8a.3 at T_h = 3.0 s (the '
        "HMDI reduces u2 noticeably more).",
        "HMDI/HMD u at the line <= 0.85 (partly < 1)",
        _ratio_claim("8b", 3.0, "u", "hmdi"),
    ),
    Claim(
        "8b.5",
        "Sect. 5.2, Fig. 8b",
        '"The same conclusions ... can be confirmed": 8a.5 at T_h = 3.5 s (the '
        "HMDI worse than the HMD).",
        "HMDI above HMD in a_c and u at the line",
        _hmdi_vs_hmd_both("8b", 3.5, "hmd"),
    ),
    Claim(
        "9a.3",
        "Sect. 5.2, Fig. 9a",
        '"both the HMD and HMDI reduce the acceleration a_c and the displacement '
        "u2 compared to the response of the system with only internal isolation, "
        'particularly near its resonance peak"',
        "HMD and HMDI below isolation alone at the line, a_c and u, every column",
        _reduce_every_column("9a"),
    ),
    Claim(
        "9a.1",
        "Sect. 5.2, Fig. 9a",
        "T_h = 2.0 s (nominal): the HMD performs better than the HMDI.",
        "HMD below HMDI in a_c and u at the line",
        _hmdi_vs_hmd_both("9a", 2.0, "hmd"),
    ),
    Claim(
        "9a.2",
        "Sect. 5.2, Fig. 9a",
        "The HMDI is best at T_h = 1.0 s, reducing a_c and u2 together.",
        "HMDI at 1.0 s lowest of the HMDI columns, a_c and u",
        _best_column("9a", 1.0),
    ),
    Claim(
        "9b.1",
        "Sect. 5.2, Fig. 9b",
        "T_is = 3 s: the HMDI with the shortest T_h (2.0 s) is best in both.",
        "HMDI at 2.0 s lowest of the HMDI columns",
        _best_column("9b", 2.0),
    ),
    Claim(
        "5.2.1",
        "Sect. 5.2, Figs. 8-9",
        "The devices split the isolated resonance peak into two.",
        "a_c curves with >= 2 peaks at T_h = T_is",
        _split_peaks,
    ),
    Claim(
        "5.2.2",
        "Sect. 5.2, Figs. 8-9",
        "Softening devices need a shorter T_h than hardening ones.",
        "best HMDI T_h softening < hardening (a_c, u; T_is 2, 3)",
        _soft_shorter,
    ),
    Claim(
        "5.2.3",
        "Sect. 5.2, Fig. 8",
        "Nominal tuning, hardening: the HMDI outperforms the HMD.",
        "HMDI below HMD in a_c and u, middle columns",
        _nominal((("8a", 2.0), ("8b", 3.0)), "hmdi"),
    ),
    Claim(
        "5.2.4",
        "Sect. 5.2, Fig. 9",
        "Nominal tuning, softening: the HMD outperforms the HMDI.",
        "HMD below HMDI in a_c and u, right columns",
        _nominal((("9a", 2.0), ("9b", 3.0)), "hmd"),
    ),
    Claim(
        "10.1",
        "Sect. 5.2, Fig. 10",
        "At points A and B, a_c and u2 decrease from isolation alone to HMD to HMDI.",
        "strict order of the three, a_c and u",
        _points_order,
    ),
    Claim(
        "10.2",
        "Sect. 5.2, Fig. 10",
        "At B, the HMD and the HMDI give about the same a_c.",
        "HMDI/HMD within 15 % (partly 30 %)",
        _point_B_equal,
    ),
    Claim(
        "10.3",
        "Sect. 5.2, Fig. 10",
        "The HMDI oscillates out of phase with the frame at A and in near-perfect "
        "counter-phase at B.",
        "steady-state phase of u_h against u2 over periods 100-104 of a run from "
        "rest: |A| >= 45 deg, |B| >= 150 deg",
        _phases,
    ),
    Claim(
        "14.1",
        "Sect. 6.2, Fig. 14",
        "At the map minima A-D the HMDI moves out of phase with the frame, above all "
        "in the first oscillations.",
        "correlation of u_h with u2 over the first 10 s < 0.5",
        _fig14_phase,
    ),
    Claim(
        "14.2",
        "Sect. 6.2, Fig. 14",
        "The HMDI's loops at A-D confirm hardening (A, B) and softening (C, D).",
        "secant stiffness at the largest stroke > k_h (hardening), < k_h (softening)",
        _fig14_loops,
        "sanity",
    ),
    Claim(
        "12.1",
        "Sect. 6.2, Fig. 12",
        "A region where a_c is below isolation alone, "
        "with a distinct absolute minimum.",
        "share > 0 and the minimum inside, both rows",
        _region_with_min("12"),
    ),
    Claim(
        "12.2",
        "Sect. 6.2, Fig. 12",
        "The non-isolated a_c lies above the whole map.",
        "non-isolated level > map max, both rows",
        _above_all("12", "fixed_a", "a"),
    ),
    Claim(
        "12.3",
        "Sect. 6.2, Fig. 12",
        "The isolated-only u2 lies above the whole map.",
        "isolated level > map max of u, both rows",
        _above_all("12", "iso_u", "u"),
    ),
    Claim(
        "12.4",
        "Sect. 6.2, Fig. 12",
        "The u2 minimum is not at the a_c minimum.",
        "minima apart by > 10 % of an axis, both rows",
        _minima_apart("12"),
    ),
    Claim(
        "12.5",
        "Sect. 6.2, Fig. 12",
        "Hardening enlarges the region where a_c is below isolation alone.",
        "share hardening > 1.1 x softening",
        _hard_vs_soft(("12",), "region"),
    ),
    Claim(
        "12.6",
        "Sect. 6.2, Fig. 12",
        'Hardening reduces u2 more than softening ("in general").',
        "map mean of u, hardening below softening by more than the 15 % tie rule",
        _hard_vs_soft(("12",), "u"),
    ),
    Claim(
        "12.7",
        "Sect. 6.2, Fig. 12",
        'Softening reduces a_c more than hardening ("in general").',
        "map mean of a_c, softening below hardening by more than the 15 % tie rule",
        _hard_vs_soft(("12",), "a"),
    ),
    Claim(
        "12.8",
        "Sect. 6.2, Fig. 12",
        "Hardening's optimum lies at a longer T_h than softening's.",
        "T_h of the a_c and u minima, hardening > softening",
        _hard_vs_soft(("12",), "T_h"),
    ),
    Claim(
        "12.9",
        "Sect. 6.2, Fig. 12",
        '"An absolute minimum of the displacement u2 is also identifiable"',
        "the u minimum inside the map (an edge minimum is not identified), both rows",
        _u_min_identified("12"),
    ),
    Claim(
        "13.1",
        "Sect. 6.2, Fig. 13",
        "T_is = 3 s: the region of a_c below isolation alone is smaller than at 2 s.",
        "share at 3 s < at 2 s, both rows",
        _smaller_region_T_is3,
    ),
    Claim(
        "13.2",
        "Sect. 6.2, Fig. 13",
        "T_is = 3 s: a region below isolation alone with a clear a_c minimum.",
        "share > 0 and the minimum inside",
        _region_with_min("13"),
    ),
    Claim(
        "13.3",
        "Sect. 6.2, Fig. 13",
        "T_is = 3 s: the u2 minimum is not at the a_c minimum.",
        "minima apart by > 10 % of an axis",
        _minima_apart("13"),
    ),
    Claim(
        "13.4",
        "Sect. 6.2, Fig. 13",
        "T_is = 3 s: hardening enlarges the region of a_c below isolation alone.",
        "share hardening > 1.1 x softening",
        _hard_vs_soft(("13",), "region"),
    ),
    Claim(
        "13.5",
        "Sect. 6.2, Fig. 13",
        "T_is = 3 s: hardening better for u2, softening for a_c.",
        "map means beyond the 15 % tie rule: u hardening below softening, a_c "
        "softening below hardening",
        lambda f: _join(f, _hard_vs_soft(("13",), "u"), _hard_vs_soft(("13",), "a")),
    ),
    Claim(
        "13.6",
        "Sect. 6.2, Fig. 13",
        "T_is = 3 s: hardening's optimum at a longer T_h.",
        "T_h of the minima, hardening > softening",
        _hard_vs_soft(("13",), "T_h"),
    ),
    Claim(
        "13.7",
        "Sect. 6.2, Fig. 13",
        "Designing for the u2 minimum at T_is = 3 s "
        "still gives a lower a_c than at T_is = 2 s.",
        "a_c at the u minimum, 3 s < 2 s, both rows",
        _u_optimum_a((("12", "13", "hard"), ("12", "13", "soft"))),
    ),
    Claim(
        "13.8",
        "Sect. 6.2, Fig. 13",
        '"A clear absolute minimum of u2 can also be observed"',
        "the u minimum inside the map (not on its edge), both rows",
        _u_min_identified("13"),
    ),
    Claim(
        "13.9",
        "Sect. 6.2, Fig. 13",
        '"the lighter regions, delimited by the thick dotted contour representing '
        'the maximum displacement of the system with internal isolation alone"',
        "the isolation-alone level of u inside the u maps: 0 < share below < 100 %, "
        "both rows",
        _contour("13", "u"),
    ),
    Claim(
        "15.1",
        "Sect. 6.2, Fig. 15",
        "T_is = 2 s: light regions below isolation alone in both maps.",
        "shares of a_c and u below iso > 0",
        _fig15_regions,
    ),
    Claim(
        "15.2",
        "Sect. 6.2, Fig. 15",
        "The low-u2 valley is inclined: softening (beta > 0) at shorter T_h.",
        "slope of the best T_h over beta < 0",
        _fig15_inclined,
    ),
    Claim(
        "15.3",
        "Sect. 6.2, Fig. 15",
        "Two absolute minima of u2.",
        "distinct interior minima within 10 % of the lowest, apart by 15 % of the "
        "axes: >= 2",
        _fig15_two_minima,
    ),
    Claim(
        "15.4",
        "Sect. 6.2, Fig. 15",
        "T_is = 3 s: a_c above isolation alone over "
        "most of the plane; u2 below it in a region.",
        "0 < share of a_c below iso < 50 % (the text draws the contour inside the "
        "map), share u > 0",
        _fig15_T_is3_a,
    ),
    Claim(
        "15.5",
        "Sect. 6.2, Fig. 15",
        "T_is = 3 s: the u2-optimal design has a lower a_c than at T_is = 2 s.",
        "a_c at the u minimum, 3 s < 2 s",
        _u_optimum_a((("15a", "15b", "all"),)),
    ),
    Claim(
        "15.6",
        "Sect. 6.2, Fig. 15",
        '"a longer isolation period proves more effective primarily in reducing '
        'the displacement u2"',
        "T_is = 3 s: share below isolation alone and best reduction larger for u "
        "than for a_c",
        _fig15_mainly_u,
    ),
    Claim(
        "16.1",
        "Sect. 6.2, Fig. 16",
        '"clearer-shaded regions bounded by thick dotted curves appear only in the '
        'displacement maps"',
        "no isolation-alone contour in the a_c maps (share below <= 1 % or "
        ">= 99 %), one in the u maps (0 < share < 100 %), both rows",
        _fig16,
    ),
    Claim(
        "17.1",
        "Sect. 6.3, Fig. 17",
        "Christchurch: the region of a_c below "
        "isolation alone is smaller than under Kobe.",
        "share 17 < share 12",
        _fig17_vs_12,
    ),
    Claim(
        "17.2",
        "Sect. 6.3, Fig. 17",
        '"the thick dashed curve represents the maximum acceleration affecting the '
        'contents in the fully unprotected system"',
        "the non-isolated level inside the a_c map's range, both rows",
        _fig17_dashed,
    ),
    Claim(
        "17.3",
        "Sect. 6.3, Fig. 17",
        '"the displacement maps do not show any significant differences compared '
        'to those for the Kobe event"',
        "u map mean and minimum, Christchurch over Kobe, within 30 %",
        _fig17_u_like_kobe,
    ),
    Claim(
        "17.4",
        "Sect. 6.3, Fig. 17",
        '"the clearer-shaded regions in both maps are sufficiently overlapped"',
        "share below iso in both a_c and u > 0, both rows",
        _overlap("17"),
    ),
    Claim(
        "18.1",
        "Sect. 6.3, Fig. 18",
        "Parkfield: both a_c maps show the isolated and the non-isolated levels.",
        "both levels inside the map's range",
        _fig18_levels,
    ),
    Claim(
        "18.2",
        "Sect. 6.3, Fig. 18",
        "Parkfield: the light regions of a_c and u2 overlap.",
        "share below iso in both > 0, both rows",
        _overlap("18"),
    ),
    Claim(
        "C.2",
        "Sect. 7",
        "The method significantly reduces a_c even with a short isolation period.",
        "best HMDI a_c < half the non-isolated, T_is 2 s",
        _reduces_a,
    ),
    Claim(
        "C.3a",
        "Sect. 7",
        '"Increasing the isolation period further improves the performance of the '
        'controlled system"',
        "the HMDI's a_c minimum lower at T_is = 3 s than at 2 s (Figs. 12 -> 13 "
        "both rows, 15a -> 15b)",
        _T_is_controlled("a"),
    ),
    Claim(
        "C.3b",
        "Sect. 7",
        '"... at the cost of a significant increase in the displacement of the '
        'internally isolated frame"',
        "the HMDI's u minimum higher at T_is = 3 s by >= 30 % (partly: higher), "
        "same maps",
        _T_is_controlled("u"),
    ),
    Claim(
        "C.3i",
        "Sect. 7",
        "Context for C.3: isolation alone, a longer isolation period lowers a_c and "
        "raises u2.",
        "isolated-only a_c falls and u2 rises with T_is, every record",
        _T_is_trend,
        "context",
    ),
    Claim(
        "C.4",
        "Sect. 7",
        "The HMDI reduces u2 and further lowers a_c over a wide range of parameters.",
        "share of Fig. 12 with both below isolation alone >= 25 %",
        _wide_range,
    ),
    Claim(
        "C.5",
        "Sect. 7",
        "The hysteretic parameters (softening/hardening, u_y) play an important role.",
        "best peaks vary by > 10 % along beta and u_y",
        _hysteretic_role,
    ),
    Claim(
        "C.6",
        "Sect. 7",
        '"in general, the softening behavior is more effective in reducing the '
        "acceleration ..., whereas the hardening behavior provides better control "
        'of the displacements"',
        "Figs. 12, 13, 18, map means beyond the 15 % tie rule: a_c softening below "
        "hardening, u hardening below softening",
        lambda f: _join(
            f,
            _hard_vs_soft(("12", "13", "18"), "a"),
            _hard_vs_soft(("12", "13", "18"), "u"),
        ),
    ),
    Claim(
        "C.7",
        "Sect. 7",
        '"The responses of the controlled systems with softening or hardening '
        'behavior are relatively similar"',
        "Figs. 12, 13, 18: map means softening/hardening within the 15 % tie rule, "
        "a_c and u",
        _hard_soft_similar,
    ),
)


def _join(f, *judges):
    res = [j(f) for j in judges]
    text = "; ".join(r[0] for r in res)
    if any(r[1] == NA for r in res):
        return text, NA
    flags = [r[1] == REP for r in res]
    partly = any(r[1] != NOT for r in res)
    gaps = [r[2] for r in res if len(r) > 2]
    return (
        text,
        (REP if all(flags) else PART if partly else NOT),
        (min(gaps) if gaps else None),
    )


def judge_all(facts: dict) -> list[dict]:
    """Every claim judged on `facts`: `[{"id", "kind", "where", "claim", "test",
    "numbers", "verdict", "gap", "close"}, ...]`; `gap` is None where the judge
    gives none (a count, a rank or a position), `close` is gap < 10 %."""
    rows = []
    for c in CLAIMS:
        judged: tuple[Any, ...] = tuple(c.judge(facts))  # (numbers, verdict[, gap])
        numbers, verdict, rest = judged[0], judged[1], judged[2:]
        ok = rest and rest[0] is not None and np.isfinite(rest[0])
        gap = float(rest[0]) if ok else None
        rows.append(
            {
                "id": c.id,
                "kind": c.kind,
                "where": c.where,
                "claim": c.claim,
                "test": c.test,
                "numbers": numbers,
                "verdict": verdict,
                "gap": gap,
                "close": gap is not None and gap < CLOSE,
            }
        )
    return rows


def tally(rows: list[dict], kind: str = "finding") -> dict[str, int]:
    """How many rows of `kind` have each verdict.

    **Arguments:** `rows` of `judge_all`; `kind`, one of `KINDS`.

    **Returns:** `{verdict: count}` for reproduced, partly, not, not checked.
    """
    rows = [r for r in rows if r.get("kind", "finding") == kind]
    return {v: sum(r["verdict"] == v for r in rows) for v in (REP, PART, NOT, NA)}
