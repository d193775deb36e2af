"""Judges of the seismic claims (Sect. 6, Figs. 12-18) and of the conclusions
(Sect. 7): each takes the facts and returns `(numbers, verdict)`."""

from __future__ import annotations

import numpy as np

from ._verdict import NA, NOT, PART, REP, gap, verdict as _verdict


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


def _mean(m, q):
    return float(np.nanmean(_grid(m, q)))


def _fmt_min(m, q):
    x, y, v, edge = _argmin(m, q)
    what = "a_c/g" if q == "a" else "u/(2 l_x)"
    return (
        f"min {what} {v:.4f} at {m['x_name']} {x:.2f}, {m['y_name']} {y:.2f}"
        f"{' (on the edge)' if edge else ''}"
    )


def _needs(*maps):
    def wrap(judge):
        def inner(f):
            for name in maps:
                if name not in f["maps"]:
                    return f"map {name} not computed (its record is not shared)", NA
            return judge(f)

        return inner

    return wrap


def _rows(name, one, prefix=""):
    """A judge of map `name` that asks `one(m, row)` for `(holds, numbers)` or
    `(holds, numbers, gap)` on the hardening and the softening rows (`holds`: a
    flag or a list of them, one a case); reproduced where every case holds."""

    @_needs(name)
    def judge(f):
        res = [one(_m(f, name, row), row) for row in ("hard", "soft")]
        flags = [x for ok, *_ in res for x in (ok if isinstance(ok, list) else [ok])]
        text = prefix + "; ".join(r[1] for r in res)
        gaps = [r[2] for r in res if len(r) > 2]
        if gaps:
            return text, _verdict(flags), min(gaps)
        return text, _verdict(flags)

    return judge


def _region_with_min(name):
    def one(m, row):
        share, edge = _share(m, "a"), _argmin(m, "a")[3]
        return share > 0 and not edge, (
            f"{row}: a_c below isolation alone on {100 * share:.0f} % of the map (iso "
            f"{m['iso_a']:.4f}), {_fmt_min(m, 'a')}"
        )

    return _rows(name, one)


def _above_all(name, level, q):
    def one(m, row):
        top = float(np.nanmax(_grid(m, q)))
        return (
            m[level] > top,
            (f"{row}: {level.replace('_', ' ')} {m[level]:.4f} vs map max {top:.4f}"),
            gap(m[level], top),
        )

    return _rows(name, one)


def _minima_apart(name):
    def one(m, row):
        xa, ya, *_ = _argmin(m, "a")
        xu, yu, *_ = _argmin(m, "u")
        dx = abs(xa - xu) / (m["x"][-1] - m["x"][0])
        dy = abs(ya - yu) / (m["y"][-1] - m["y"][0])
        return max(dx, dy) > 0.1, (
            f"{row}: a_c min at ({xa:.2f}, {ya:.2f}), u min at ({xu:.2f}, {yu:.2f})"
        )

    return _rows(name, one)


#: The report's tie rule: two values within 15 % are "about equal".
TIE = 0.15


def _lower(x, y) -> bool:
    """x lower than y beyond the tie rule (x <= (1 - TIE) y)."""
    return x <= (1 - TIE) * y


def _hard_vs_soft(names, what):
    """what: "region" (share a_c < iso larger for hardening), "u" (hardening's
    map mean of u lower than softening's by more than the tie rule), "a"
    (softening's map mean of a_c lower, likewise), "T_h" (hardening optima at
    longer T_h). The text's "in general ... is more effective" speaks of the
    maps, so "u" and "a" compare the map means; the minima are printed beside."""

    @_needs(*names)
    def judge(f):
        flags, nums, gaps = [], [], []
        for name in names:
            h, s = _m(f, name, "hard"), _m(f, name, "soft")
            if what == "region":
                sh, ss = _share(h, "a"), _share(s, "a")
                flags.append(sh > 1.1 * ss)
                gaps.append(gap(sh, 1.1 * ss) if ss > 0 else np.inf)
                nums.append(
                    f"Fig. {name}: a_c below iso on {100 * sh:.0f} % "
                    f"(hardening) vs {100 * ss:.0f} % (softening)"
                )
            elif what in ("u", "a"):
                mh, ms = _mean(h, what), _mean(s, what)
                vh, vs = _argmin(h, what)[2], _argmin(s, what)[2]
                flags.append(_lower(mh, ms) if what == "u" else _lower(ms, mh))
                gaps.append(gap(mh / ms if what == "u" else ms / mh, 1 - TIE))
                nums.append(
                    f"Fig. {name}: {'u/(2 l_x)' if what == 'u' else 'a_c/g'} "
                    f"map mean hardening {mh:.4f}, softening {ms:.4f} "
                    f"(ratio {mh / ms if what == 'u' else ms / mh:.2f}); "
                    f"min {vh:.4f}, {vs:.4f}"
                )
            else:
                for q in ("a", "u"):
                    th, ts = _argmin(h, q)[0], _argmin(s, q)[0]
                    flags.append(th > ts)
                    gaps.append(gap(th, ts))
                    nums.append(
                        f"Fig. {name} {q}: T_h of the min hardening {th:.2f},"
                        f" softening {ts:.2f} s"
                    )
        return "; ".join(nums), _verdict(flags), min(gaps)

    return judge


@_needs("12")
def _fig14_phase(f):
    flags, nums = [], []
    for row, names in (("hard", "AB"), ("soft", "CD")):
        pts = _m(f, "12", row)["points"]
        for q, nm in zip(("a", "u"), names, strict=True):
            r = pts[q]["u_h_u2"]
            flags.append(r < 0.5)
            nums.append(
                f"{nm} (T_h {pts[q]['T_h']:.2f}, eta_I {pts[q]['eta_I']:.2f}): "
                f"corr(u_h, u2) {r:+.2f}, corr(a_h, a_c) {pts[q]['a_h_a_c']:+.2f}"
            )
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
    return (
        "secant stiffness of the HMDI link at its largest stroke over k_h: "
        + ", ".join(nums)
    ), _verdict(flags)


@_needs("12", "13")
def _smaller_region_T_is3(f):
    flags, nums, gaps = [], [], []
    for row in ("hard", "soft"):
        s2, s3 = _share(_m(f, "12", row), "a"), _share(_m(f, "13", row), "a")
        flags.append(s3 < s2)
        gaps.append(gap(s3, s2) if s2 > 0 else np.inf)
        nums.append(f"{row}: {100 * s3:.0f} % at T_is 3 vs {100 * s2:.0f} % at 2 s")
    return "; ".join(nums), _verdict(flags), min(gaps)


def _u_optimum_a(pairs):
    @_needs(*{p for pair in pairs for p in pair[:2]})
    def judge(f):
        flags, nums, gaps = [], [], []
        for n2, n3, row in pairs:
            m2, m3 = _m(f, n2, row), _m(f, n3, row)

            def a_at_u_min(m):
                x, y, *_ = _argmin(m, "u")
                i = int(np.argmin(abs(np.asarray(m["x"]) - x)))
                j = int(np.argmin(abs(np.asarray(m["y"]) - y)))
                return float(_grid(m, "a")[j, i])

            a2, a3 = a_at_u_min(m2), a_at_u_min(m3)
            flags.append(a3 < a2)
            gaps.append(gap(a3, a2))
            nums.append(
                f"{row}: a_c/g at the u optimum {a3:.4f} (T_is 3, iso "
                f"{m3['iso_a']:.4f}) vs {a2:.4f} (T_is 2)"
            )
        return "; ".join(nums), _verdict(flags), min(gaps)

    return judge


@_needs("15a")
def _fig15_regions(f):
    m = _m(f, "15a", "all")
    sa, su = _share(m, "a"), _share(m, "u")
    return (
        f"a_c below iso on {100 * sa:.0f} %, u below iso on {100 * su:.0f} % of "
        f"the map; {_fmt_min(m, 'a')}"
    ), _verdict([sa > 0, su > 0])


@_needs("15a")
def _fig15_inclined(f):
    m = _m(f, "15a", "all")
    g = _grid(m, "u")
    T = np.asarray(m["x"])[np.nanargmin(g, axis=1)]
    beta = np.asarray(m["y"])
    slope = float(np.polyfit(beta, T, 1)[0])
    return (
        f"T_h of the lowest u at each beta: {T[0]:.2f} s at beta {beta[0]:g}, "
        f"{T[len(T) // 2]:.2f} s at {beta[len(T) // 2]:g}, {T[-1]:.2f} s at "
        f"{beta[-1]:g} (slope {slope:.2f} s per unit beta)"
    ), (REP if slope < 0 else NOT)


def _saddle(g, start):
    """The lowest level at which each cell of `g` is joined to `start` by a path
    of 8-neighbours (the highest value along the best path)."""
    import heapq

    level = np.full(g.shape, np.inf)
    level[start] = g[start]
    heap = [(g[start], start)]
    while heap:
        v, (j, i) = heapq.heappop(heap)
        if v > level[j, i]:
            continue
        for dj in (-1, 0, 1):
            for di in (-1, 0, 1):
                jj, ii = j + dj, i + di
                if (dj or di) and 0 <= jj < g.shape[0] and 0 <= ii < g.shape[1]:
                    w = max(v, g[jj, ii])
                    if w < level[jj, ii]:
                        level[jj, ii] = w
                        heapq.heappush(heap, (w, (jj, ii)))
    return level


def _basins(m, q, within=0.1, rise=TIE):
    """Distinct low basins of a map: interior local minima (lower than their 8
    neighbours) within `within` of the global minimum, each separated from every
    lower one by a ridge: the best path between them climbs more than `rise` of
    the higher minimum (the tie rule: a ridge within 15 % is a ripple along one
    valley). **Returns:** their (x, y, value, ridge / value - 1), lowest first
    (the lowest with ridge inf)."""
    g = _grid(m, q)
    x, y = np.asarray(m["x"]), np.asarray(m["y"])
    top = np.nanmin(g) * (1 + within)
    cand = []
    for j in range(1, g.shape[0] - 1):
        for i in range(1, g.shape[1] - 1):
            nb = np.delete(g[j - 1 : j + 2, i - 1 : i + 2].ravel(), 4)
            if g[j, i] <= top and np.all(g[j, i] < nb):
                cand.append((j, i))
    cand.sort(key=lambda c: g[c])
    kept, levels = [], []
    for c in cand:
        ridge = min((lv[c] for lv in levels), default=np.inf)
        prominence = ridge / g[c] - 1
        if prominence > rise:
            kept.append(
                (float(x[c[1]]), float(y[c[0]]), float(g[c]), float(prominence))
            )
            levels.append(_saddle(g, c))
    return kept


@_needs("15a")
def _fig15_two_minima(f):
    m = _m(f, "15a", "all")
    b = _basins(m, "u")
    where = "; ".join(
        f"{v:.4f} at T_h {x:.2f} s, beta {y:+.2f}"
        + ("" if np.isinf(p) else f" (ridge +{100 * p:.0f} %)")
        for x, y, v, p in b
    )
    # the ripples: every interior minimum within 10 % of the lowest
    ripples = len(_basins(m, "u", rise=-1.0))
    return (
        f"distinct u/(2 l_x) basins within 10 % of the lowest, each behind a "
        f"ridge > {100 * TIE:.0f} %: {len(b)} ({where}); interior local minima "
        f"within 10 %: {ripples}"
    ), (REP if len(b) >= 2 else NOT)


@_needs("15b")
def _fig15_T_is3_a(f):
    m = _m(f, "15b", "all")
    sa, su = _share(m, "a"), _share(m, "u")
    return (
        f"T_is 3: a_c below iso on {100 * sa:.0f} %, u below iso on {100 * su:.0f} %"
    ), _verdict([0 < sa < 0.5, su > 0])


def _fig16_one(m, row):
    """No isolation-alone contour in the a_c map (below it on <= 1 % or >= 99 %
    of it), one in the u map (below it on some but not all of it)."""
    sa, su = _share(m, "a"), _share(m, "u")
    return [not 0.01 < sa < 0.99, 0 < su < 1], (
        f"{row}: a_c below iso on {100 * sa:.1f} %, u below iso on {100 * su:.0f} %"
    )


_fig16 = _rows("16", _fig16_one)


@_needs("16", "15a")
def _hysteretic_role(f):
    nums, flags = [], []
    for name, row, axis in (
        ("15a", "all", "beta"),
        ("16", "hard", "u_y"),
        ("16", "soft", "u_y"),
    ):
        m = _m(f, name, row)
        for q in ("a", "u"):
            best = np.nanmin(_grid(m, q), axis=1)  # the best T_h at each y
            change = float((best.max() - best.min()) / best.min())
            flags.append(change > 0.1)
            nums.append(
                f"Fig. {name} {row} {q}: best over T_h varies by "
                f"{100 * change:.0f} % along {axis}"
            )
    return "; ".join(nums), _verdict(flags)


def _fig18_one(m, row):
    g = _grid(m, "a")
    lo, hi = float(np.nanmin(g)), float(np.nanmax(g))
    return [lo < m[lev] < hi for lev in ("iso_a", "fixed_a")], (
        f"{row}: map a_c/g {lo:.3f}..{hi:.3f}, iso {m['iso_a']:.3f}, non-isolated "
        f"{m['fixed_a']:.3f}"
    )


_fig18_levels = _rows("18", _fig18_one)


def _overlap(name):
    def one(m, row):
        both = float(
            np.mean((_grid(m, "a") < m["iso_a"]) & (_grid(m, "u") < m["iso_u"]))
        )
        return both > 0, f"{row}: both below isolation alone on {100 * both:.0f} %"

    return _rows(name, one)


def _fig17_vs_12(f):
    if "17" not in f["maps"]:
        return (
            "the Christchurch 2011 REHS record is not among the shared records "
            "(PROVENANCE.md)"
        ), NA
    flags, nums = [], []
    for row in ("hard", "soft"):
        s17, s12 = _share(_m(f, "17", row), "a"), _share(_m(f, "12", row), "a")
        flags.append(s17 < s12)
        nums.append(f"{row}: {100 * s17:.0f} % vs {100 * s12:.0f} % (Kobe)")
    return "; ".join(nums), _verdict(flags)


def _reduces_a_one(m, row):
    lo = _argmin(m, "a")[2]
    return (
        lo < 0.5 * m["fixed_a"],
        (
            f"{row}: non-isolated {m['fixed_a']:.3f}, "
            f"isolation alone {m['iso_a']:.3f}, best HMDI "
            f"{lo:.3f} a_c/g"
        ),
        gap(lo, 0.5 * m["fixed_a"]),
    )


_reduces_a = _rows("12", _reduces_a_one, prefix="Kobe, T_is 2 s: ")


def _T_is_trend(f):
    t = f["T_is"]
    flags, nums = [], []
    for rec in [k for k in t if k != "T_is"]:
        a, u = np.asarray(t[rec]["a"]), np.asarray(t[rec]["u"])
        flags += [bool(np.all(np.diff(a) < 0)), bool(np.all(np.diff(u) > 0))]
        nums.append(
            f"{rec}: a_c/g "
            + ", ".join(f"{v:.3f}" for v in a)
            + "; u2/(2 l_x) "
            + ", ".join(f"{v:.4f}" for v in u)
        )
    return (
        f"isolated only, T_is = {', '.join(f'{v:g}' for v in t['T_is'])} s: "
        + "; ".join(nums)
    ), _verdict(flags)


def _T_is_controlled(what):
    """The best HMDI designs from T_is = 2 to 3 s (Figs. 12 -> 13, 15a -> 15b):
    `"a"`: the a_c minimum lower (the controlled system's performance improves);
    `"u"`: the u minimum higher by a "significant" 30 % (partly: higher)."""

    @_needs("12", "13")
    def judge(f):
        flags, nums, rise, ratio = [], [], [], []
        pairs = [("12", "13", "hard"), ("12", "13", "soft")]
        if "15a" in f["maps"] and "15b" in f["maps"]:
            pairs.append(("15a", "15b", "all"))
        for n2, n3, row in pairs:
            m2, m3 = _m(f, n2, row), _m(f, n3, row)
            v2, v3 = _argmin(m2, what)[2], _argmin(m3, what)[2]
            ratio.append(v3 / v2)
            if what == "a":
                flags.append(v3 < v2)
            else:
                rise.append(v3 / v2 - 1)
            what_s = "a_c/g" if what == "a" else "u/(2 l_x)"
            nums.append(
                f"Fig. {n2}->{n3} {row}: min {what_s} {v2:.4f} -> {v3:.4f} "
                f"({100 * (v3 / v2 - 1):+.0f} %)"
            )
        text = "best HMDI designs, T_is 2 -> 3 s: " + "; ".join(nums)
        if what == "a":
            return text, _verdict(flags), min(gap(x, 1) for x in ratio)
        v = REP if min(rise) >= 0.3 else PART if max(rise) > 0 else NOT
        return text, v, min(gap(x, 0.3) for x in rise)

    return judge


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
    return (
        "HMDI below isolation alone in both a_c and u2: " + "; ".join(nums),
        REP if min(shares) >= 0.25 else PART if max(shares) > 0 else NOT,
        gap(min(shares), 0.25),
    )


def _u_min_identified(name):
    """An absolute minimum of u2 identifiable: inside the map, not on its edge."""

    def one(m, row):
        return not _argmin(m, "u")[3], f"{row}: {_fmt_min(m, 'u')}"

    return _rows(name, one)


def _contour(name, q):
    """The isolation-alone contour inside the map: below it on some of the map
    but not all."""

    def one(m, row):
        sh = _share(m, q)
        return 0 < sh < 1, (
            f"{row}: {'a_c' if q == 'a' else 'u'} below isolation "
            f"alone ({m[f'iso_{q}']:.4f}) on {100 * sh:.0f} % of the map"
        )

    return _rows(name, one)


@_needs("15b")
def _fig15_mainly_u(f):
    """T_is = 3 s (Fig. 15b): the HMDI's gain over isolation alone is mainly in
    u2: a larger share of the map and a larger best reduction for u than for a_c."""
    m = _m(f, "15b", "all")
    sa, su = _share(m, "a"), _share(m, "u")
    ra = 1 - _argmin(m, "a")[2] / m["iso_a"]
    ru = 1 - _argmin(m, "u")[2] / m["iso_u"]
    return (
        f"T_is 3: below isolation alone on {100 * su:.0f} % (u) vs "
        f"{100 * sa:.0f} % (a_c) of the map; best reduction u -{100 * ru:.0f} %, "
        f"a_c {-100 * ra:+.0f} %"
    ), _verdict([su > sa, ru > ra])


def _fixed_inside_one(m, row):
    g = _grid(m, "a")
    lo, hi = float(np.nanmin(g)), float(np.nanmax(g))
    return lo < m["fixed_a"] < hi, (
        f"{row}: map a_c/g {lo:.3f}..{hi:.3f}, non-isolated {m['fixed_a']:.3f}"
    )


_fig17_dashed = _rows("17", _fixed_inside_one)


@_needs("17", "12")
def _fig17_u_like_kobe(f):
    """The u maps of Christchurch and Kobe not significantly different: map
    means and minima within 30 % (the report's "significant")."""
    flags, nums, gaps = [], [], []
    for row in ("hard", "soft"):
        m17, m12 = _m(f, "17", row), _m(f, "12", row)
        r_mean = _mean(m17, "u") / _mean(m12, "u")
        r_min = _argmin(m17, "u")[2] / _argmin(m12, "u")[2]
        flags += [abs(r_mean - 1) < 0.3, abs(r_min - 1) < 0.3]
        gaps += [gap(abs(r_mean - 1), 0.3), gap(abs(r_min - 1), 0.3)]
        nums.append(f"{row}: u map mean 17/12 {r_mean:.2f}, min {r_min:.2f}")
    return "; ".join(nums), _verdict(flags), min(gaps)


@_needs("12", "13", "18")
def _hard_soft_similar(f):
    """Softening and hardening "relatively similar": map means within the tie
    rule (15 %), a_c and u, Figs. 12, 13 and 18."""
    flags, nums, gaps = [], [], []
    for name in ("12", "13", "18"):
        h, s = _m(f, name, "hard"), _m(f, name, "soft")
        r = {q: _mean(s, q) / _mean(h, q) for q in ("a", "u")}
        flags += [abs(r[q] - 1) <= TIE for q in ("a", "u")]
        gaps += [gap(abs(r[q] - 1), TIE) for q in ("a", "u")]
        nums.append(
            f"Fig. {name}: map mean softening/hardening a_c {r['a']:.2f}, "
            f"u {r['u']:.2f}"
        )
    return "; ".join(nums), _verdict(flags), min(gaps)
