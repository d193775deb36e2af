"""The paper's findings of Sects. 5-7 and of the conclusions, one `Claim` each,
judged on the facts of `_facts.py`.

A claim's `judge(facts)` returns `(numbers, verdict)`: the numbers this project
computes, in one line, and `"reproduced"`, `"partly"` or `"not"` (or `"not
checked"` when a fact is missing, e.g. a record not shared). The thresholds are
stated in each claim's `test`, the words of the paper turned into a number
("significantly": by at least 30 %; "about equal": within 15 %).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


__all__ = ["CLAIMS", "Claim", "judge_all"]

REP, PART, NOT, NA = "reproduced", "partly", "not", "not checked"


@dataclass(frozen=True)
class Claim:
    """One finding: `id`, `where` (section and figure), `claim` (one line, the
    paper's words shortened), `test` (what is computed and the threshold), and
    `judge(facts) -> (numbers, verdict)`."""

    id: str
    where: str
    claim: str
    test: str
    judge: Callable[[dict], tuple[str, str]]


def _verdict(flags) -> str:
    flags = list(flags)
    return REP if all(flags) else PART if any(flags) else NOT


# ------------------------------------------------------------ frequency response
def _cols(f, fig):
    return f["frc"][fig]


def _at(col, system, q, omega=None):
    """The value of curve q ("a" or "u") at the isolated resonance (or omega)."""
    om = np.asarray(col["omegas"])
    w = col["res"] if omega is None else omega
    return float(np.asarray(col[system][q])[int(np.argmin(abs(om - w)))])


def _peak(col, system, q):
    return float(np.nanmax(col[system][q]))


def _fmt_col(col, T_h):
    i = {s: (_at(col, s, "a"), _at(col, s, "u")) for s in ("isolated", "hmd", "hmdi")}
    return (f"T_h {T_h}: a_c/g iso {i['isolated'][0]:.3f}, HMD {i['hmd'][0]:.3f}, "
            f"HMDI {i['hmdi'][0]:.3f}; u {i['isolated'][1]:.3f}, {i['hmd'][1]:.3f}, "
            f"{i['hmdi'][1]:.3f} m")  # fmt: skip


def _col_by_T_h(f, fig, T_h):
    cols = _cols(f, fig)
    for k, v in cols.items():
        if np.isclose(float(k), T_h):
            return k, v
    return None, None


def _both_reduce(fig, T_h):
    def judge(f):
        k, col = _col_by_T_h(f, fig, T_h)
        if col is None:
            return f"no column T_h = {T_h}", NA
        r = {(s, q): 1 - _at(col, s, q) / _at(col, "isolated", q)
             for s in ("hmd", "hmdi") for q in ("a", "u")}  # fmt: skip
        nums = ", ".join(f"{s} {q}: -{100 * v:.0f} %" for (s, q), v in r.items())
        v = REP if min(r.values()) >= 0.3 else PART if min(r.values()) > 0 else NOT
        return f"{_fmt_col(col, k)} (reductions {nums})", v

    return judge


def _ratio_claim(fig, T_h, q, kind):
    """kind "equal": HMDI/HMD within 15 % (partly 30 %); "hmdi": HMDI at least 15 %
    below HMD (partly: below); "hmd": HMD below HMDI."""

    def judge(f):
        k, col = _col_by_T_h(f, fig, T_h)
        if col is None:
            return f"no column T_h = {T_h}", NA
        r = _at(col, "hmdi", q) / _at(col, "hmd", q)
        if kind == "equal":
            v = REP if abs(r - 1) <= 0.15 else PART if abs(r - 1) <= 0.3 else NOT
        elif kind == "hmdi":
            v = REP if r <= 0.85 else PART if r < 1 else NOT
        else:
            v = REP if r >= 1.15 else PART if r > 1 else NOT
        return f"{_fmt_col(col, k)}; HMDI/HMD {r:.2f}", v

    return judge


def _hmdi_vs_hmd_both(fig, T_h, better):
    """`better="hmdi"`: HMDI below HMD in a_c and u; `"hmd"`: above in both."""

    def judge(f):
        k, col = _col_by_T_h(f, fig, T_h)
        if col is None:
            return f"no column T_h = {T_h}", NA
        flags = [(_at(col, "hmdi", q) < _at(col, "hmd", q)) == (better == "hmdi")
                 for q in ("a", "u")]  # fmt: skip
        return _fmt_col(col, k), _verdict(flags)

    return judge


def _best_T_h(f, fig, system="hmdi", where="res"):
    """{q: T_h of the lowest value of `system` over the columns}."""
    cols = _cols(f, fig)
    val = (lambda c, q: _at(c, system, q)) if where == "res" else (
        lambda c, q: _peak(c, system, q))  # fmt: skip
    return {q: float(min(cols, key=lambda k: val(cols[k], q))) for q in ("a", "u")}


def _best_column(fig, T_h, over_devices=False):
    """The HMDI of column T_h is the lowest in a_c and in u at the resonance line
    (over the HMDI columns, or over every HMD and HMDI curve)."""

    def judge(f):
        cols = _cols(f, fig)
        best = _best_T_h(f, fig)
        peak = _best_T_h(f, fig, where="max")
        flags = [np.isclose(best[q], T_h) for q in ("a", "u")]
        if over_devices:
            for q in ("a", "u"):
                lo = min(_at(c, s, q) for c in cols.values() for s in ("hmd", "hmdi"))
                k, col = _col_by_T_h(f, fig, T_h)
                flags.append(np.isclose(_at(col, "hmdi", q), lo))
        nums = "; ".join(_fmt_col(c, k) for k, c in cols.items())
        nums += (f". Best HMDI T_h at the line: a_c {best['a']:g}, u {best['u']:g} s;"
                 f" on the max over Omega: a_c {peak['a']:g}, u {peak['u']:g} s")  # fmt: skip
        return nums, _verdict(flags)

    return judge


def _shorter_than_T_is(fig, T_is):
    def judge(f):
        best = _best_T_h(f, fig)
        flags = [best[q] < T_is for q in ("a", "u")]
        return (f"best HMDI T_h at the line: a_c {best['a']:g} s, u {best['u']:g} s "
                f"(T_is {T_is:g} s)"), _verdict(flags)  # fmt: skip

    return judge


def _n_peaks(curve, min_height=0.3):
    c = np.asarray(curve, dtype=float)
    i = np.arange(1, c.size - 1)
    top = np.nanmax(c)
    return int(
        np.sum((c[i] > c[i - 1]) & (c[i] >= c[i + 1]) & (c[i] >= min_height * top))
    )


def _split_peaks(f):
    counts = []
    for fig, T_is in (("8a", 2.0), ("8b", 3.0), ("9a", 2.0), ("9b", 3.0)):
        k, col = _col_by_T_h(f, fig, T_is)
        if col is None:
            continue
        for s in ("hmd", "hmdi"):
            counts.append(_n_peaks(col[s]["a"]))
    n2 = sum(c >= 2 for c in counts)
    return (f"curves of a_c with two or more peaks (over 30 % of the top) at T_h = "
            f"T_is: {n2} of {len(counts)} (peaks: {counts})",
            REP if n2 == len(counts) else PART if n2 else NOT)  # fmt: skip


def _soft_shorter(f):
    flags, nums = [], []
    for hard, soft in (("8a", "9a"), ("8b", "9b")):
        bh, bs = _best_T_h(f, hard), _best_T_h(f, soft)
        for q in ("a", "u"):
            flags.append(bs[q] < bh[q])
        nums.append(f"Fig. {hard}/{soft}: best HMDI T_h hardening a_c {bh['a']:g}, "
                    f"u {bh['u']:g} s; softening a_c {bs['a']:g}, u {bs['u']:g} s")  # fmt: skip
    return "; ".join(nums), _verdict(flags)


def _nominal(figs, better):
    def judge(f):
        flags, nums = [], []
        for fig, T_is in figs:
            k, col = _col_by_T_h(f, fig, T_is)
            for q in ("a", "u"):
                flags.append((_at(col, "hmdi", q) < _at(col, "hmd", q))
                             == (better == "hmdi"))  # fmt: skip
            nums.append(f"Fig. {fig} {_fmt_col(col, k)}")
        return "; ".join(nums), _verdict(flags)

    return judge


def _points_order(f):
    flags, nums = [], []
    for name, fig, w, T_h in (("A", "8a", 3.1, 1.5), ("B", "9a", 3.0, 1.0)):
        k, col = _col_by_T_h(f, fig, T_h)
        v = {s: (_at(col, s, "a", w), _at(col, s, "u", w))
             for s in ("isolated", "hmd", "hmdi")}  # fmt: skip
        for q in (0, 1):
            flags.append(v["isolated"][q] > v["hmd"][q] > v["hmdi"][q])
        nums.append(f"{name} (Omega {w}, T_h {T_h}): a_c/g {v['isolated'][0]:.3f} > "
                    f"{v['hmd'][0]:.3f} > {v['hmdi'][0]:.3f}?, u {v['isolated'][1]:.3f}"
                    f" > {v['hmd'][1]:.3f} > {v['hmdi'][1]:.3f} m?")  # fmt: skip
    return "; ".join(nums), _verdict(flags)


def _point_B_equal(f):
    k, col = _col_by_T_h(f, "9a", 1.0)
    r = _at(col, "hmdi", "a", 3.0) / _at(col, "hmd", "a", 3.0)
    v = REP if abs(r - 1) <= 0.15 else PART if abs(r - 1) <= 0.3 else NOT
    return f"B: a_c HMDI/HMD = {r:.2f}", v


def _phases(f):
    p = f["frc"].get("points")
    if p is None:
        return "no time histories", NA
    a, b = p["A"]["phase_u_h_u2"], p["B"]["phase_u_h_u2"]
    flags = [45 <= abs(a) <= 180, abs(b) >= 150]
    return (f"steady-state phase of u_h against u2: A {a:+.0f} deg, B {b:+.0f} deg "
            "(0: in phase, 180: counter-phase)"), _verdict(flags)  # fmt: skip


def _soil(f):
    s = f["soil"]
    spread = {k: float(np.max(np.max(s[k], 0) - np.min(s[k], 0)) / np.max(s[k]))
              for k in ("fixed", "isolated")}  # fmt: skip
    flags = [spread["isolated"] < 0.05, spread["fixed"] > 0.25]
    return (f"largest difference between the three soils' curves, over Omega, "
            f"relative to the curves' peak: "
            f"isolated {100 * spread['isolated']:.2f} %, non-isolated "
            f"{100 * spread['fixed']:.0f} %"), _verdict(flags)  # fmt: skip


def _fig2(f):
    b = f["bouc_wen"]
    h, s = b["-0.75"], b["0.75"]
    flags = [h["F_peak"] > 2, s["F_peak"] < 2]
    return (f"F_h/(k_h u_y) at Delta_h = 2 u_y on the first loading: beta -0.75 "
            f"{h['F_peak']:.2f} (tangent {h['k_t']:.2f} k_h), beta +0.75 "
            f"{s['F_peak']:.2f} (tangent {s['k_t']:.2f} k_h); linear: 2"), _verdict(flags)  # fmt: skip


# ------------------------------------------------------------------------ maps
def _m(f, name, row):
    return f["maps"].get(name, {}).get(row)


def _grid(m, q):
    return np.asarray(m[q], dtype=float)  # [y][x]


def _argmin(m, q):
    g = _grid(m, q)
    j, i = np.unravel_index(np.nanargmin(g), g.shape)
    edge = i in (0, g.shape[1] - 1) or j in (0, g.shape[0] - 1)
    return float(m["x"][i]), float(m["y"][j]), float(g[j, i]), edge


def _share(m, q):
    g = _grid(m, q)
    return float(np.mean(g < m[f"iso_{q}"]))


def _fmt_min(m, q):
    x, y, v, edge = _argmin(m, q)
    what = "a_c/g" if q == "a" else "u/(2 l_x)"
    return (f"min {what} {v:.4f} at {m['x_name']} {x:.2f}, {m['y_name']} {y:.2f}"
            f"{' (on the edge)' if edge else ''}")  # fmt: skip


def _needs(*maps):
    def wrap(judge):
        def inner(f):
            for name in maps:
                if name not in f["maps"]:
                    return f"map {name} not computed (its record is not shared)", NA
            return judge(f)

        return inner

    return wrap


def _region_with_min(name):
    @_needs(name)
    def judge(f):
        flags, nums = [], []
        for row in ("hard", "soft"):
            m = _m(f, name, row)
            share = _share(m, "a")
            edge = _argmin(m, "a")[3]
            flags.append(share > 0 and not edge)
            nums.append(f"{row}: a_c below isolation alone on {100 * share:.0f} % of "
                        f"the map (iso {m['iso_a']:.4f}), {_fmt_min(m, 'a')}")  # fmt: skip
        return "; ".join(nums), _verdict(flags)

    return judge


def _above_all(name, level, q):
    @_needs(name)
    def judge(f):
        flags, nums = [], []
        for row in ("hard", "soft"):
            m = _m(f, name, row)
            top = float(np.nanmax(_grid(m, q)))
            flags.append(m[level] > top)
            nums.append(f"{row}: {level.replace('_', ' ')} {m[level]:.4f} vs map max "
                        f"{top:.4f}")  # fmt: skip
        return "; ".join(nums), _verdict(flags)

    return judge


def _minima_apart(name):
    @_needs(name)
    def judge(f):
        flags, nums = [], []
        for row in ("hard", "soft"):
            m = _m(f, name, row)
            xa, ya, *_ = _argmin(m, "a")
            xu, yu, *_ = _argmin(m, "u")
            dx = abs(xa - xu) / (m["x"][-1] - m["x"][0])
            dy = abs(ya - yu) / (m["y"][-1] - m["y"][0])
            flags.append(max(dx, dy) > 0.1)
            nums.append(f"{row}: a_c min at ({xa:.2f}, {ya:.2f}), u min at "
                        f"({xu:.2f}, {yu:.2f})")  # fmt: skip
        return "; ".join(nums), _verdict(flags)

    return judge


def _hard_vs_soft(names, what):
    """what: "region" (share a_c < iso larger for hardening), "u" (hardening lower
    u min), "a" (softening lower a_c min), "T_h" (hardening optima at longer T_h)."""

    @_needs(*names)
    def judge(f):
        flags, nums = [], []
        for name in names:
            h, s = _m(f, name, "hard"), _m(f, name, "soft")
            if what == "region":
                sh, ss = _share(h, "a"), _share(s, "a")
                flags.append(sh > 1.1 * ss)
                nums.append(f"Fig. {name}: a_c below iso on {100 * sh:.0f} % "
                            f"(hardening) vs {100 * ss:.0f} % (softening)")  # fmt: skip
            elif what in ("u", "a"):
                vh, vs = _argmin(h, what)[2], _argmin(s, what)[2]
                flags.append(vh < vs if what == "u" else vs < vh)
                nums.append(f"Fig. {name}: min {'u/(2 l_x)' if what == 'u' else 'a_c/g'}"
                            f" hardening {vh:.4f}, softening {vs:.4f}")  # fmt: skip
            else:
                for q in ("a", "u"):
                    th, ts = _argmin(h, q)[0], _argmin(s, q)[0]
                    flags.append(th > ts)
                    nums.append(f"Fig. {name} {q}: T_h of the min hardening {th:.2f},"
                                f" softening {ts:.2f} s")  # fmt: skip
        return "; ".join(nums), _verdict(flags)

    return judge


@_needs("12")
def _fig14_phase(f):
    flags, nums = [], []
    for row, names in (("hard", "AB"), ("soft", "CD")):
        pts = _m(f, "12", row)["points"]
        for q, nm in zip(("a", "u"), names, strict=True):
            r = pts[q]["u_h_u2"]
            flags.append(r < 0.5)
            nums.append(f"{nm} (T_h {pts[q]['T_h']:.2f}, eta_I {pts[q]['eta_I']:.2f}): "
                        f"corr(u_h, u2) {r:+.2f}, corr(a_h, a_c) {pts[q]['a_h_a_c']:+.2f}")  # fmt: skip
    return "first 10 s under Kobe: " + "; ".join(nums), _verdict(flags)


@_needs("12")
def _fig14_loops(f):
    flags, nums = [], []
    for row, names in (("hard", "AB"), ("soft", "CD")):
        pts = _m(f, "12", row)["points"]
        for q, nm in zip(("a", "u"), names, strict=True):
            k = pts[q]["secant_over_k_h"]
            flags.append(k > 1 if row == "hard" else k < 1)
            nums.append(f"{nm} {k:.2f}")
    return ("secant stiffness of the HMDI link at its largest stroke over k_h: "
            + ", ".join(nums)), _verdict(flags)  # fmt: skip


@_needs("12", "13")
def _smaller_region_T_is3(f):
    flags, nums = [], []
    for row in ("hard", "soft"):
        s2, s3 = _share(_m(f, "12", row), "a"), _share(_m(f, "13", row), "a")
        flags.append(s3 < s2)
        nums.append(f"{row}: {100 * s3:.0f} % at T_is 3 vs {100 * s2:.0f} % at 2 s")
    return "; ".join(nums), _verdict(flags)


def _u_optimum_a(pairs):
    @_needs(*{p for pair in pairs for p in pair[:2]})
    def judge(f):
        flags, nums = [], []
        for n2, n3, row in pairs:
            m2, m3 = _m(f, n2, row), _m(f, n3, row)

            def a_at_u_min(m):
                x, y, *_ = _argmin(m, "u")
                i = int(np.argmin(abs(np.asarray(m["x"]) - x)))
                j = int(np.argmin(abs(np.asarray(m["y"]) - y)))
                return float(_grid(m, "a")[j, i])

            a2, a3 = a_at_u_min(m2), a_at_u_min(m3)
            flags.append(a3 < a2)
            nums.append(f"{row}: a_c/g at the u optimum {a3:.4f} (T_is 3, iso "
                        f"{m3['iso_a']:.4f}) vs {a2:.4f} (T_is 2)")  # fmt: skip
        return "; ".join(nums), _verdict(flags)

    return judge


@_needs("15a")
def _fig15_regions(f):
    m = _m(f, "15a", "all")
    sa, su = _share(m, "a"), _share(m, "u")
    return (f"a_c below iso on {100 * sa:.0f} %, u below iso on {100 * su:.0f} % of "
            f"the map; {_fmt_min(m, 'a')}"), _verdict([sa > 0, su > 0])  # fmt: skip


@_needs("15a")
def _fig15_inclined(f):
    m = _m(f, "15a", "all")
    g = _grid(m, "u")
    T = np.asarray(m["x"])[np.nanargmin(g, axis=1)]
    beta = np.asarray(m["y"])
    slope = float(np.polyfit(beta, T, 1)[0])
    return (f"T_h of the lowest u at each beta: {T[0]:.2f} s at beta {beta[0]:g}, "
            f"{T[len(T) // 2]:.2f} s at {beta[len(T) // 2]:g}, {T[-1]:.2f} s at "
            f"{beta[-1]:g} (slope {slope:.2f} s per unit beta)"), (
        REP if slope < 0 else NOT)  # fmt: skip


def _basins(m, q, within=0.1, apart=0.15):
    """Distinct low basins of a map: interior local minima (lower than their 8
    neighbours) within `within` of the global minimum, those closer than `apart`
    of both axis ranges to a lower one merged into it. **Returns:** their
    (x, y, value), lowest first."""
    g = _grid(m, q)
    x, y = np.asarray(m["x"]), np.asarray(m["y"])
    top = np.nanmin(g) * (1 + within)
    cand = []
    for j in range(1, g.shape[0] - 1):
        for i in range(1, g.shape[1] - 1):
            nb = np.delete(g[j - 1 : j + 2, i - 1 : i + 2].ravel(), 4)
            if g[j, i] <= top and np.all(g[j, i] < nb):
                cand.append((float(x[i]), float(y[j]), float(g[j, i])))
    kept = []
    for c in sorted(cand, key=lambda c: c[2]):
        near = any(abs(c[0] - k[0]) < apart * np.ptp(x) and abs(c[1] - k[1])
                   < apart * np.ptp(y) for k in kept)  # fmt: skip
        if not near:
            kept.append(c)
    return kept


@_needs("15a")
def _fig15_two_minima(f):
    b = _basins(_m(f, "15a", "all"), "u")
    where = "; ".join(f"{v:.4f} at T_h {x:.2f} s, beta {y:+.2f}" for x, y, v in b)
    return (f"distinct u/(2 l_x) minima within 10 % of the lowest: {len(b)} ({where})",
            REP if len(b) >= 2 else NOT)  # fmt: skip


@_needs("15b")
def _fig15_T_is3_a(f):
    m = _m(f, "15b", "all")
    sa, su = _share(m, "a"), _share(m, "u")
    return (f"T_is 3: a_c below iso on {100 * sa:.0f} %, u below iso on "
            f"{100 * su:.0f} %"), _verdict([sa < 0.5, su > 0])  # fmt: skip


@_needs("16")
def _fig16(f):
    flags, nums = [], []
    for row in ("hard", "soft"):
        m = _m(f, "16", row)
        sa, su = _share(m, "a"), _share(m, "u")
        flags.append(sa < 0.01 and su > 0)
        nums.append(f"{row}: a_c below iso on {100 * sa:.1f} %, u below iso on "
                    f"{100 * su:.0f} %")  # fmt: skip
    return "; ".join(nums), _verdict(flags)


@_needs("16", "15a")
def _hysteretic_role(f):
    nums, flags = [], []
    for name, row, axis in (("15a", "all", "beta"), ("16", "hard", "u_y"),
                            ("16", "soft", "u_y")):  # fmt: skip
        m = _m(f, name, row)
        for q in ("a", "u"):
            best = np.nanmin(_grid(m, q), axis=1)  # the best T_h at each y
            change = float((best.max() - best.min()) / best.min())
            flags.append(change > 0.1)
            nums.append(f"Fig. {name} {row} {q}: best over T_h varies by "
                        f"{100 * change:.0f} % along {axis}")  # fmt: skip
    return "; ".join(nums), _verdict(flags)


@_needs("18")
def _fig18_levels(f):
    flags, nums = [], []
    for row in ("hard", "soft"):
        m = _m(f, "18", row)
        g = _grid(m, "a")
        lo, hi = float(np.nanmin(g)), float(np.nanmax(g))
        for lev in ("iso_a", "fixed_a"):
            flags.append(lo < m[lev] < hi)
        nums.append(f"{row}: map a_c/g {lo:.3f}..{hi:.3f}, iso {m['iso_a']:.3f}, "
                    f"non-isolated {m['fixed_a']:.3f}")  # fmt: skip
    return "; ".join(nums), _verdict(flags)


def _overlap(name):
    @_needs(name)
    def judge(f):
        flags, nums = [], []
        for row in ("hard", "soft"):
            m = _m(f, name, row)
            both = float(np.mean((_grid(m, "a") < m["iso_a"])
                                 & (_grid(m, "u") < m["iso_u"])))  # fmt: skip
            flags.append(both > 0)
            nums.append(f"{row}: both below isolation alone on {100 * both:.0f} %")
        return "; ".join(nums), _verdict(flags)

    return judge


def _fig17_vs_12(f):
    if "17" not in f["maps"]:
        return ("the Christchurch 2011 REHS record is not among the shared records "
                "(PROVENANCE.md)"), NA  # fmt: skip
    flags, nums = [], []
    for row in ("hard", "soft"):
        s17, s12 = _share(_m(f, "17", row), "a"), _share(_m(f, "12", row), "a")
        flags.append(s17 < s12)
        nums.append(f"{row}: {100 * s17:.0f} % vs {100 * s12:.0f} % (Kobe)")
    return "; ".join(nums), _verdict(flags)


# ----------------------------------------------------------------- conclusions
@_needs("12")
def _reduces_a(f):
    nums, flags = [], []
    for row in ("hard", "soft"):
        m = _m(f, "12", row)
        lo = _argmin(m, "a")[2]
        flags.append(lo < 0.5 * m["fixed_a"])
        nums.append(f"{row}: non-isolated {m['fixed_a']:.3f}, isolation alone "
                    f"{m['iso_a']:.3f}, best HMDI {lo:.3f} a_c/g")  # fmt: skip
    return "Kobe, T_is 2 s: " + "; ".join(nums), _verdict(flags)


def _T_is_trend(f):
    t = f["T_is"]
    flags, nums = [], []
    for rec in [k for k in t if k != "T_is"]:
        a, u = np.asarray(t[rec]["a"]), np.asarray(t[rec]["u"])
        flags += [bool(np.all(np.diff(a) < 0)), bool(np.all(np.diff(u) > 0))]
        nums.append(f"{rec}: a_c/g " + ", ".join(f"{v:.3f}" for v in a)
                    + "; u2/(2 l_x) " + ", ".join(f"{v:.4f}" for v in u))  # fmt: skip
    return (f"isolated only, T_is = {', '.join(f'{v:g}' for v in t['T_is'])} s: "
            + "; ".join(nums)), _verdict(flags)  # fmt: skip


@_needs("12", "13")
def _T_is_with_hmdi(f):
    flags, nums = [], []
    for row in ("hard", "soft"):
        m2, m3 = _m(f, "12", row), _m(f, "13", row)
        a2, a3 = _argmin(m2, "a")[2], _argmin(m3, "a")[2]
        u2, u3 = _argmin(m2, "u")[2], _argmin(m3, "u")[2]
        flags += [a3 < a2, u3 > u2]
        nums.append(
            f"{row}: min a_c/g {a2:.4f} -> {a3:.4f}, min u {u2:.4f} -> {u3:.4f}"
        )
    return "HMDI maps, T_is 2 -> 3 s: " + "; ".join(nums), _verdict(flags)


@_needs("12")
def _wide_range(f):
    nums, shares = [], []
    for row in ("hard", "soft"):
        m = _m(f, "12", row)
        both = float(
            np.mean((_grid(m, "a") < m["iso_a"]) & (_grid(m, "u") < m["iso_u"]))
        )
        shares.append(both)
        nums.append(f"{row}: {100 * both:.0f} % of the map")
    return ("HMDI below isolation alone in both a_c and u2: " + "; ".join(nums),
            REP if min(shares) >= 0.25 else PART if max(shares) > 0 else NOT)  # fmt: skip


# --------------------------------------------------------------------- the table
_F8 = "Sect. 5.2, Fig. 8a"
CLAIMS: tuple[Claim, ...] = (
    Claim(
        "2.1",
        "Sect. 2.3.1, Fig. 2",
        "Eq. 4 with beta = -0.75 gives hardening loops, beta = +0.75 softening ones.",
        "force at 2 u_y above the linear 2 k_h u_y for beta < 0, below for beta > 0",
        _fig2,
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
        "T_h = 1.5 s gives the best performance: the HMDI's greatest "
        "reduction of both a_c and u2.",
        "HMDI at 1.5 s lowest of the HMDI columns "
        "and of all HMD/HMDI curves, in a_c and u, at the line",
        _best_column("8a", 1.5, over_devices=True),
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
        "steady-state phase of u_h against u2: |A| >= 45 deg, |B| >= 150 deg",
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
        "Hardening reduces u2 more than softening.",
        "min u hardening < softening",
        _hard_vs_soft(("12",), "u"),
    ),
    Claim(
        "12.7",
        "Sect. 6.2, Fig. 12",
        "Softening reduces a_c more than hardening.",
        "min a_c softening < hardening",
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
        "min u hardening < softening and min a_c softening < hardening",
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
        "share a_c < 50 %, share u > 0",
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
        "16.1",
        "Sect. 6.2, Fig. 16",
        "Regions below isolation alone appear only in the u2 maps.",
        "share a_c < 1 % and share u > 0, both rows",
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
        "A longer isolation period lowers a_c but raises u2 (isolation alone).",
        "a_c falls and u2 rises with T_is, every record",
        _T_is_trend,
    ),
    Claim(
        "C.3b",
        "Sect. 7",
        "A longer isolation period lowers a_c but raises u2 (best HMDI designs).",
        "map minima T_is 2 -> 3 s: a_c lower, u higher",
        _T_is_with_hmdi,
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
        "Softening is better for a_c, hardening for u2.",
        "Figs. 12, 13, 18: min a_c softening < hardening, min u hardening < softening",
        lambda f: _join(
            f,
            _hard_vs_soft(("12", "13", "18"), "a"),
            _hard_vs_soft(("12", "13", "18"), "u"),
        ),
    ),
)


def _join(f, *judges):
    res = [j(f) for j in judges]
    if any(v == NA for _, v in res):
        return "; ".join(n for n, _ in res), NA
    flags = [v == REP for _, v in res]
    partly = any(v != NOT for _, v in res)
    return "; ".join(n for n, _ in res), (
        REP if all(flags) else PART if partly else NOT
    )


def judge_all(facts: dict) -> list[dict]:
    """Every claim judged on `facts`: `[{"id", "where", "claim", "test",
    "numbers", "verdict"}, ...]`."""
    rows = []
    for c in CLAIMS:
        numbers, verdict = c.judge(facts)
        rows.append({"id": c.id, "where": c.where, "claim": c.claim, "test": c.test,
                     "numbers": numbers, "verdict": verdict})  # fmt: skip
    return rows
