"""Judges of the frequency-response and model-level claims (Sects. 2.3, 5; Figs.
2, 7-10): each takes the facts and returns `(numbers, verdict)`."""

from __future__ import annotations

import numpy as np

from ._facts import POINTS
from ._verdict import NA, NOT, PART, REP, gap, verdict as _verdict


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
    return (
        f"T_h {T_h}: a_c/g iso {i['isolated'][0]:.3f}, HMD {i['hmd'][0]:.3f}, "
        f"HMDI {i['hmdi'][0]:.3f}; u {i['isolated'][1]:.3f}, {i['hmd'][1]:.3f}, "
        f"{i['hmdi'][1]:.3f} m"
    )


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
        r = {
            (s, q): 1 - _at(col, s, q) / _at(col, "isolated", q)
            for s in ("hmd", "hmdi")
            for q in ("a", "u")
        }
        nums = ", ".join(f"{s} {q}: -{100 * v:.0f} %" for (s, q), v in r.items())
        v = REP if min(r.values()) >= 0.3 else PART if min(r.values()) > 0 else NOT
        return f"{_fmt_col(col, k)} (reductions {nums})", v, gap(min(r.values()), 0.3)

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
            g = gap(abs(r - 1), 0.15)
        elif kind == "hmdi":
            v = REP if r <= 0.85 else PART if r < 1 else NOT
            g = gap(r, 0.85)
        else:
            v = REP if r >= 1.15 else PART if r > 1 else NOT
            g = gap(r, 1.15)
        return f"{_fmt_col(col, k)}; HMDI/HMD {r:.2f}", v, g

    return judge


def _hmdi_vs_hmd_both(fig, T_h, better):
    """`better="hmdi"`: HMDI below HMD in a_c and u; `"hmd"`: above in both."""

    def judge(f):
        k, col = _col_by_T_h(f, fig, T_h)
        if col is None:
            return f"no column T_h = {T_h}", NA
        flags = [
            (_at(col, "hmdi", q) < _at(col, "hmd", q)) == (better == "hmdi")
            for q in ("a", "u")
        ]
        g = min(gap(_at(col, "hmdi", q), _at(col, "hmd", q)) for q in ("a", "u"))
        return _fmt_col(col, k), _verdict(flags), g

    return judge


def _best_in_column(fig, T_h):
    """Within the column T_h: the HMDI gives the greatest reduction of a_c and of
    u at the line, i.e. it is below the HMD and below isolation alone."""

    def judge(f):
        k, col = _col_by_T_h(f, fig, T_h)
        if col is None:
            return f"no column T_h = {T_h}", NA
        flags = [
            _at(col, "hmdi", q) < min(_at(col, "hmd", q), _at(col, "isolated", q))
            for q in ("a", "u")
        ]
        r = [_at(col, "hmdi", q) / _at(col, "hmd", q) for q in ("a", "u")]
        return (
            f"{_fmt_col(col, k)}; HMDI/HMD a_c {r[0]:.2f}, u {r[1]:.2f}",
            _verdict(flags),
            min(gap(x, 1) for x in r),
        )

    return judge


def _reduce_every_column(fig):
    """Both devices below isolation alone in a_c and in u at the line, in every
    column of the figure."""

    def judge(f):
        flags, nums = [], []
        for k, col in _cols(f, fig).items():
            iso = {q: _at(col, "isolated", q) for q in ("a", "u")}
            for s in ("hmd", "hmdi"):
                flags += [_at(col, s, q) < iso[q] for q in ("a", "u")]
            nums.append(
                f"T_h {k}: "
                + ", ".join(
                    f"{s} a_c -{100 * (1 - _at(col, s, 'a') / iso['a']):.0f} %, u "
                    f"-{100 * (1 - _at(col, s, 'u') / iso['u']):.0f} %"
                    for s in ("hmd", "hmdi")
                )
            )
        return (
            "reductions against isolation alone at the line: " + "; ".join(nums),
            _verdict(flags),
        )

    return judge


def _best_T_h(f, fig, system="hmdi", where="res"):
    """{q: T_h of the lowest value of `system` over the columns}."""
    cols = _cols(f, fig)
    val = (
        (lambda c, q: _at(c, system, q))
        if where == "res"
        else (lambda c, q: _peak(c, system, q))
    )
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
        nums += (
            f". Best HMDI T_h at the line: a_c {best['a']:g}, u {best['u']:g} s;"
            f" on the max over Omega: a_c {peak['a']:g}, u {peak['u']:g} s"
        )
        return nums, _verdict(flags)

    return judge


def _shorter_than_T_is(fig, T_is):
    def judge(f):
        best = _best_T_h(f, fig)
        flags = [best[q] < T_is for q in ("a", "u")]
        return (
            f"best HMDI T_h at the line: a_c {best['a']:g} s, u {best['u']:g} s "
            f"(T_is {T_is:g} s)"
        ), _verdict(flags)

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
    return (
        f"curves of a_c with two or more peaks (over 30 % of the top) at T_h = "
        f"T_is: {n2} of {len(counts)} (peaks: {counts})",
        REP if n2 == len(counts) else PART if n2 else NOT,
    )


def _soft_shorter(f):
    flags, nums = [], []
    for hard, soft in (("8a", "9a"), ("8b", "9b")):
        bh, bs = _best_T_h(f, hard), _best_T_h(f, soft)
        for q in ("a", "u"):
            flags.append(bs[q] < bh[q])
        nums.append(
            f"Fig. {hard}/{soft}: best HMDI T_h hardening a_c {bh['a']:g}, "
            f"u {bh['u']:g} s; softening a_c {bs['a']:g}, u {bs['u']:g} s"
        )
    return "; ".join(nums), _verdict(flags)


def _nominal(figs, better):
    def judge(f):
        flags, nums = [], []
        for fig, T_is in figs:
            k, col = _col_by_T_h(f, fig, T_is)
            for q in ("a", "u"):
                flags.append(
                    (_at(col, "hmdi", q) < _at(col, "hmd", q)) == (better == "hmdi")
                )
            nums.append(f"Fig. {fig} {_fmt_col(col, k)}")
        return "; ".join(nums), _verdict(flags)

    return judge


def _point(f, name):
    """(fig, Omega, T_h) of point A or B: B's T_h that of the facts' reading."""
    fig, w, T_h = POINTS[name]
    p = f["frc"].get("points", {}).get(name)
    return fig, w, (T_h if p is None else p["T_h"])


def _points_order(f):
    flags, nums = [], []
    for name in ("A", "B"):
        fig, w, T_h = _point(f, name)
        k, col = _col_by_T_h(f, fig, T_h)
        v = {
            s: (_at(col, s, "a", w), _at(col, s, "u", w))
            for s in ("isolated", "hmd", "hmdi")
        }
        for q in (0, 1):
            flags.append(v["isolated"][q] > v["hmd"][q] > v["hmdi"][q])
        nums.append(
            f"{name} (Omega {w}, T_h {T_h}): a_c/g {v['isolated'][0]:.3f} > "
            f"{v['hmd'][0]:.3f} > {v['hmdi'][0]:.3f}?, u {v['isolated'][1]:.3f}"
            f" > {v['hmd'][1]:.3f} > {v['hmdi'][1]:.3f} m?"
        )
    return "; ".join(nums), _verdict(flags)


def _point_B_equal(f):
    fig, w, T_h = _point(f, "B")
    k, col = _col_by_T_h(f, fig, T_h)
    r = _at(col, "hmdi", "a", w) / _at(col, "hmd", "a", w)
    v = REP if abs(r - 1) <= 0.15 else PART if abs(r - 1) <= 0.3 else NOT
    return f"B (T_h {T_h:g} s): a_c HMDI/HMD = {r:.2f}", v, gap(abs(r - 1), 0.15)


def _phases(f):
    p = f["frc"].get("points")
    if p is None:
        return "no time histories", NA
    a, b = p["A"]["phase_u_h_u2"], p["B"]["phase_u_h_u2"]
    flags = [45 <= abs(a) <= 180, abs(b) >= 150]
    g = min(gap(abs(a), 45), gap(abs(b), 150))
    return (
        (
            f"steady-state phase of u_h against u2 (periods 100-104 of a run from "
            f"rest): A {a:+.0f} deg, B (T_h {p['B']['T_h']:g} s) {b:+.0f} deg "
            "(0: in phase, 180: counter-phase)"
        ),
        _verdict(flags),
        g,
    )


def _soil(f):
    s = f["soil"]
    spread = {
        k: float(np.max(np.max(s[k], 0) - np.min(s[k], 0)) / np.max(s[k]))
        for k in ("fixed", "isolated")
    }
    flags = [spread["isolated"] < 0.05, spread["fixed"] > 0.25]
    g = min(gap(spread["isolated"], 0.05), gap(spread["fixed"], 0.25))
    return (
        (
            f"largest difference between the three soils' curves, over Omega, "
            f"relative to the curves' peak: "
            f"isolated {100 * spread['isolated']:.2f} %, non-isolated "
            f"{100 * spread['fixed']:.0f} %"
        ),
        _verdict(flags),
        g,
    )


def _fig2(f):
    b = f["bouc_wen"]
    h, s = b["-0.75"], b["0.75"]
    flags = [h["F_peak"] > 2, s["F_peak"] < 2]
    return (
        f"F_h/(k_h u_y) at Delta_h = 2 u_y on the first loading: beta -0.75 "
        f"{h['F_peak']:.2f} (tangent {h['k_t']:.2f} k_h), beta +0.75 "
        f"{s['F_peak']:.2f} (tangent {s['k_t']:.2f} k_h); linear: 2"
    ), _verdict(flags)


def _fig2_gamma(f):
    """Larger gamma, broader loops: the steady loop's area grows with gamma."""
    flags, nums = [], []
    for beta in ("-0.75", "0.75"):
        b = f["bouc_wen"][beta]
        area = np.asarray(b["loop_area"])
        flags.append(bool(np.all(np.diff(area) > 0)))
        nums.append(
            f"beta {beta}: "
            + ", ".join(
                f"{a:.2f} (gamma {g:g})" for g, a in zip(b["gamma"], area, strict=True)
            )
        )
    return (
        "area of the steady loop over k_h u_y^2: " + "; ".join(nums),
        _verdict(flags),
    )
