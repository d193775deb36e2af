"""How a claim is judged: the verdicts and the helpers every judge shares."""

from __future__ import annotations


REP, PART, NOT, NA = "reproduced", "partly", "not", "not checked"


def gap(x, threshold) -> float:
    """How far a deciding number is from its threshold, relative to it:
    |x / threshold - 1| (a claim is a close call when its smallest gap is under
    10 %)."""
    return float(abs(x / threshold - 1))


def verdict(flags) -> str:
    """`"reproduced"` if every case holds, `"partly"` if some do, else `"not"`."""
    flags = list(flags)
    return REP if all(flags) else PART if any(flags) else NOT
