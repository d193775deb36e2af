"""How a claim is judged: the verdicts and the helpers every judge shares."""

from __future__ import annotations


REP, PART, NOT, NA = "reproduced", "partly", "not", "not checked"


def verdict(flags) -> str:
    """`"reproduced"` if every case holds, `"partly"` if some do, else `"not"`."""
    flags = list(flags)
    return REP if all(flags) else PART if any(flags) else NOT
