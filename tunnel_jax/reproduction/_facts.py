"""The numbers the claims are judged on, computed under one `Reading`: the
frequency-response curves of Figs. 7-9, the performance maps of Figs. 12-18,
and the isolated-only peaks over T_is (Sect. 7).

Everything is a plain dict of floats and lists (JSON), so that a report can be
saved with the numbers that produced it.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import jax.numpy as jnp
import numpy as np
import xarray as xr

from ..ground._motion import Harmonic, Record
from ..model._devices import hysteresis_loop
from ..model._params import Design, Structure, calibrate
from ..solve._adaptive import simulate
from ..solve._peaks import peaks
from ..studies._frequency import frequency_response
from ..studies._linear import isolated_resonance, transfer
from ..studies._maps import performance_map
from ..systems._model import Model
from ._reading import Reading, with_k_h_of_M_h


__all__ = [
    "FIXED",
    "MAPS",
    "bouc_wen_facts",
    "frc_facts",
    "linear_tuning",
    "map_facts",
    "point_phases",
    "points",
    "soil_facts",
    "T_is_facts",
]

#: The fixed parameters of the parametric study (Sect. 4.2, NOTES.md).
FIXED = dict(zeta_is=0.1, zeta_h=0.0, psi=0.0, A=1.0, gamma=0.25, n=1.0)
#: Frequency-response figures: content c1, eta_h = 0.2, eta_I = 0.3, u_y = 0.3 m.
FRC_DESIGN = dict(eta_h=0.2, eta_I=0.3, u_y=0.3, **FIXED)
#: Maps: content c2, eta_h = 0.1, u_y = 0.2 m (NOTES.md).
MAP_DESIGN = dict(eta_h=0.1, u_y=0.2, **FIXED)
#: Points A (Fig. 8a) and B (Fig. 9a) of Fig. 10: (fig, Omega, T_h); B's T_h is
#: the reading's (`Reading.point_B_T_h`, the middle column of Fig. 9a by default).
POINTS = {"A": ("8a", 3.1, 1.5), "B": ("9a", 3.0, 1.5)}


def points(reading: Reading) -> dict:
    """`POINTS` under the reading: B at `reading.point_B_T_h`."""
    fig, omega, _ = POINTS["B"]
    return {"A": POINTS["A"], "B": (fig, omega, reading.point_B_T_h)}


#: The maps: record, T_is, x axis, y axis, eta_I (if not an axis), rows
#: ("hs": hardening and softening; None: beta is an axis).
MAPS = {
    "12": ("kobe", 2.0, ("T_h", 0.5, 3.0), ("eta_I", 0.0, 0.5), None, "hs"),
    "13": ("kobe", 3.0, ("T_h", 1.0, 4.0), ("eta_I", 0.0, 0.5), None, "hs"),
    "15a": ("kobe", 2.0, ("T_h", 0.5, 3.0), ("beta", -0.75, 0.75), 0.2, None),
    "15b": ("kobe", 3.0, ("T_h", 1.0, 4.0), ("beta", -0.75, 0.75), 0.2, None),
    "16": ("kobe", 2.0, ("T_h", 0.5, 3.0), ("u_y", 0.05, 0.5), 0.2, "hs"),
    "17": ("christchurch", 2.0, ("T_h", 0.5, 3.0), ("eta_I", 0.0, 0.5), None, "hs"),
    "18": ("parkfield", 2.0, ("T_h", 0.5, 3.0), ("eta_I", 0.0, 0.5), None, "hs"),
}


def _panel(fig: str) -> tuple[float, float]:
    """(T_is, beta as the paper's figure reads it) of a frequency-response panel."""
    return (2.0 if fig.endswith("a") else 3.0), (-0.5 if fig[0] == "8" else 0.5)


def frc_facts(reading: Reading, n_omega: int = 33, stage: Callable = print) -> dict:
    """Curves of isolated, HMD and HMDI for every column of Figs. 8-9.

    **Returns:** `{fig: {T_h: {"omegas", "res", "isolated"|"hmd"|"hmdi": {"a":
    a_c/g over omegas, "u": the displacement (m)}}}}`.
    """
    s = Structure.content("c1")
    disp = {"u2": "u2_max", "stroke": "stroke_max"}[reading.displacement]
    kw: dict[str, Any] = {
        "a": reading.a,
        "measure": reading.measure,
        "sweep": reading.sweep,
    }
    if reading.measure == "transient":
        kw["duration"] = reading.duration
    out: dict[str, Any] = {}
    isolated: dict[tuple, Any] = {}
    for fig, T_hs in reading.columns:
        T_is, beta = _panel(fig)
        out[fig] = {}
        for T_h in T_hs:
            stage(f"frequency response {fig}, T_h = {T_h:g} s ({reading.name})")
            d = Design(T_is=T_is, T_h=T_h, beta=reading.beta_sign * beta, **FRC_DESIGN)
            if reading.k_h_mass == "M_h":  # k_h = 4 pi^2 M_h / T_h^2 for the HMDI
                d = with_k_h_of_M_h(d)
            res = float(isolated_resonance(s, d)[0])
            extra = [res] + [w for f, w, _ in POINTS.values() if f[1] == fig[1]]
            om = np.union1d(np.linspace(0.5, 8.0, n_omega), extra)
            hmd_d = d.replace(eta_I=0.0)
            if reading.hmd_k_h == "hmdi":  # the same k_h as the HMDI's
                hmd_d = hmd_d.replace(
                    T_h=d.T_h * np.sqrt(d.eta_h / (d.eta_h + d.eta_I))
                )
            else:  # the HMD's own: T_h of the column
                hmd_d = hmd_d.replace(T_h=T_h)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                # the isolated frame depends on T_is alone: once per panel grid
                key = (T_is, om.tobytes())
                if key not in isolated:
                    isolated[key] = frequency_response(
                        s, d, om, systems=("isolated",), **kw
                    )
                hmdi = frequency_response(s, d, om, systems=("hmdi",), **kw)
                hmd = frequency_response(s, hmd_d, om, systems=("hmdi",), **kw)
            col = {"omegas": om.tolist(), "res": res}
            for name, ds, system in (
                ("isolated", isolated[key], "isolated"),
                ("hmdi", hmdi, "hmdi"),
                ("hmd", hmd, "hmdi"),
            ):
                sub = ds.sel(system=system)
                col[name] = {
                    "a": (np.asarray(sub["a_c_max"]) / 9.81).tolist(),
                    "u": np.asarray(sub[disp]).tolist(),
                    "unsettled": int(np.asarray(sub["unsettled"]).sum()),
                }
            out[fig][str(T_h)] = col
    return out


def _phase_deg(x, ts, omega) -> float:
    return float(np.angle(np.sum(np.asarray(x) * np.exp(-1j * omega * ts)), deg=True))


def point_phases(reading: Reading, n_periods: int = 100, only=("A", "B")) -> dict:
    """Fig. 10: the phase of u_h against u2 (degrees, in (-180, 180]) in the
    steady state at points A and B: one adaptive solve from rest at t = 0, the
    phases measured over periods `n_periods` to `n_periods + 4` of that run.

    **Arguments:** the `Reading`; `n_periods`, the periods left to settle;
    `only`, the points to compute.

    **Returns:** `{"A"|"B": {"omega", "T_h", "phase_u_h_u2"}}`.
    """
    s = Structure.content("c1")
    out = {}
    for name, (fig, omega, T_h) in points(reading).items():
        if name not in only:
            continue
        _, beta = _panel(fig)
        d = Design(T_is=2.0, T_h=T_h, beta=reading.beta_sign * beta, **FRC_DESIGN)
        if reading.k_h_mass == "M_h":
            d = with_k_h_of_M_h(d)
        period = 2 * np.pi / omega
        # t = 0 first: `simulate` starts from rest at ts[0]
        ts = np.linspace(n_periods * period, (n_periods + 4) * period, 801)
        th = simulate(
            s,
            d,
            Harmonic(omega, reading.a),
            "hmdi",
            t_end=float(ts[-1]),
            ts=jnp.asarray(np.concatenate([[0.0], ts])),
        )
        u_h, u2 = np.asarray(th["u_h"])[1:], np.asarray(th["u2"])[1:]
        lag = _phase_deg(u_h, ts, omega) - _phase_deg(u2, ts, omega)
        out[name] = {
            "omega": omega,
            "T_h": T_h,
            "phase_u_h_u2": float((lag + 180) % 360 - 180),
        }
    return out


def _range(reading: Reading, name: str, lo: float, hi: float) -> tuple[float, float]:
    """An axis' range under the reading: NOTES.md's, or wider (T_h from half the
    lower end to 4/3 of the upper one, eta_I up to 1); T_h from no earlier than
    `reading.map_T_h_min`."""
    if name == "T_h" and reading.map_T_h_min is not None:
        lo = max(lo, reading.map_T_h_min)
    if reading.map_ranges == "notes":
        return lo, hi
    if name == "T_h":
        return lo / 2, hi * 4 / 3
    return (lo, 1.0) if name == "eta_I" else (lo, hi)


def _map(reading, s, d, record, x, y):
    """The map, with the HMDI's k_h from M_h alone if the reading says so: the
    point (T_h, eta_I) is then Eq. 19's point (T_h sqrt(M / M_h), eta_I), one row
    of eta_I at a time where eta_I is an axis."""
    if reading.k_h_mass == "M" or x[0] != "T_h":
        return performance_map(s, d, record, x, y, progress=False)

    def scaled(eta_I):
        return np.asarray(with_k_h_of_M_h(d.replace(T_h=x[1], eta_I=eta_I)).T_h)

    if y[0] != "eta_I":
        ds = performance_map(s, d, record, ("T_h", scaled(d.eta_I)), y, progress=False)
        return ds.assign_coords(T_h=x[1])
    rows = [
        performance_map(
            s, d, record, ("T_h", scaled(v)), ("eta_I", [v]), progress=False
        ).assign_coords(T_h=x[1])
        for v in y[1]
    ]
    return xr.concat(
        rows, dim="eta_I", data_vars="minimal", coords="minimal", compat="override"
    )


def _iso_stroke(s, d, record) -> float:
    return float(peaks(s, d, record, "isolated").stroke_max / (2 * s.l_x))


def map_facts(
    reading: Reading,
    n: int,
    records: dict[str, Record],
    stage: Callable = print,
    only=None,
) -> dict:
    """Every map of `MAPS` whose record is in `records` on an `n` x `n` grid.

    **Returns:** `{map: {row: {"x", "y" (values), "a" (a_c/g, [y][x]), "u"
    (displacement / (2 l_x)), "iso_a", "iso_u", "fixed_a"}}}`; rows `"hard"`,
    `"soft"`, or `"all"` (beta an axis, with the paper's signs). `only`: the
    names of the maps to compute (default all).
    """
    s = Structure.content("c2")
    out: dict[str, Any] = {}
    for name, (rec, T_is, (xn, x0, x1), (yn, y0, y1), eta_I, rows) in MAPS.items():
        if rec not in records or (only is not None and name not in only):
            continue
        record = records[rec]
        base = Design(T_is=T_is, eta_I=0.2 if eta_I is None else eta_I, **MAP_DESIGN)
        b = reading.map_beta * reading.beta_sign
        cases = (
            {"hard": base.replace(beta=-b), "soft": base.replace(beta=b)}
            if rows == "hs"
            else {"all": base}
        )
        out[name] = {}
        for row, d in cases.items():
            stage(f"map {name} ({row}, {rec}, {reading.name})")
            xv = np.linspace(*_range(reading, xn, x0, x1), n)
            yv = np.linspace(*_range(reading, yn, y0, y1), n)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                ds = _map(reading, s, d, record, (xn, xv), (yn, yv))
            if yn == "beta" and reading.beta_sign < 0:
                # the computed beta is minus the paper's: the paper's beta = -y,
                # increasing once the rows are reversed
                ds = ds.isel(beta=slice(None, None, -1))
            fac = 1 / (2 * s.l_x)
            if reading.displacement == "stroke":
                u = np.asarray(ds["stroke_max"]) * float(fac)
                iso_u = _iso_stroke(s, d, record)
            else:
                u = np.asarray(ds["u2_norm"])
                iso_u = float(np.max(ds["ref_isolated_u2_norm"]))
            out[name][row] = {
                "x_name": xn,
                "y_name": yn,
                "x": xv.tolist(),
                "y": yv.tolist(),
                "a": np.asarray(ds["a_c_max_g"]).T.tolist(),
                "u": u.T.tolist(),
                "iso_a": float(np.max(ds["ref_isolated_a_c_max_g"])),
                "iso_u": iso_u,
                "fixed_a": float(np.max(ds["ref_fixed_a_c_max_g"])),
            }
            if name == "12":
                out[name][row]["points"] = _map_points(
                    reading, s, d, record, out[name][row]
                )
    return out


def _map_points(reading, s, d, record, m) -> dict:
    """Fig. 14: at the a_c and u2 minima of a Fig. 12 map, the correlation of u_h
    with u2 and of a_h with a_c over the first 10 s, and the HMDI's secant
    stiffness at its largest stroke |Delta_h| over its initial k_h (> 1:
    hardening loops)."""
    out = {}
    for q in ("a", "u"):
        g = np.asarray(m[q])
        j, i = np.unravel_index(np.nanargmin(g), g.shape)
        dd = d.replace(T_h=m["x"][i], eta_I=m["y"][j])
        if reading.k_h_mass == "M_h":
            dd = with_k_h_of_M_h(dd)
        th = simulate(s, dd, record, "hmdi")
        t = np.asarray(th.t)
        first = t <= t[0] + 10.0
        rho = {
            f"{x}_{y}": float(
                np.corrcoef(np.asarray(th[x])[first], np.asarray(th[y])[first])[0, 1]
            )
            for x, y in (("u_h", "u2"), ("a_h", "a_c"))
        }
        delta, F = np.asarray(th["Delta_h"]), np.asarray(th["F_h"])
        k = int(np.argmax(np.abs(delta)))
        k_h = float(np.asarray(calibrate(s, dd).k_h))
        out[q] = {
            "T_h": float(m["x"][i]),
            "eta_I": float(m["y"][j]),
            **rho,
            "secant_over_k_h": float(F[k] / delta[k] / k_h),
        }
    return out


def soil_facts(n_omega: int = 200) -> dict:
    """Fig. 7: |a_c| of the non-isolated and isolated-only systems (exact linear
    transfer) for the three soils of NOTES.md, T_is = 2 s, content c1."""
    om = np.geomspace(0.5, 300.0, n_omega)
    out = {"omegas": om.tolist()}
    for system in ("fixed", "isolated"):
        out[system] = [
            (
                np.abs(
                    np.asarray(
                        transfer(
                            Model(
                                Structure.content("c1", K=K), Design(T_is=2.0), system
                            ),
                            om,
                            0.981,
                        )["a_c"]
                    )
                )
                / 9.81
            ).tolist()
            for K in (16_667e3, 166_667e3, 1_666_667e3)
        ]
    return out


def T_is_facts(records: dict[str, Record], T_is=(1.5, 2.0, 2.5, 3.0)) -> dict:
    """Sect. 7: the isolated-only peaks (content c2) over T_is per record."""
    s = Structure.content("c2")
    out: dict[str, Any] = {"T_is": list(T_is)}
    for name, rec in records.items():
        rows = []
        for T in T_is:
            pk = peaks(s, Design(T_is=T, **MAP_DESIGN), rec, "isolated")
            rows.append((float(pk.a_c_max_g), float(np.asarray(pk.u2_norm))))
        out[name] = {"a": [r[0] for r in rows], "u": [r[1] for r in rows]}
    return out


def bouc_wen_facts(u_y: float = 0.1) -> dict:
    """Fig. 2's set-up (Delta_h = 2 u_y sin t, gamma = 0.25, psi = 0, k_h = 1):
    the force at the first peak Delta_h = 2 u_y, and the tangent stiffness there
    on the first loading, for beta = -0.75 and +0.75 (Eq. 4 as written).

    Also (Figs. 2a-b) the area of the steady loop (the third cycle) over
    (k_h u_y^2) for gamma = 0.25, 0.5, 0.75 at each beta: the energy dissipated
    per cycle.

    **Returns:** `{beta: {"F_peak": F / (k_h u_y), "k_t": tangent / k_h,
    "gamma": [...], "loop_area": [...]}}`.
    """
    out: dict[str, Any] = {}
    ts = np.linspace(0.0, np.pi / 2, 401)
    cycle = np.linspace(4 * np.pi, 6 * np.pi, 801)
    gammas = (0.25, 0.5, 0.75)
    for beta in (-0.75, 0.75):
        loop = hysteresis_loop(ts, 2 * u_y, beta=beta, gamma=0.25, u_y=u_y)
        delta, F = np.asarray(loop[0]), np.asarray(loop[2])
        k_t = float((F[-1] - F[-11]) / (delta[-1] - delta[-11]))
        areas = []
        for gamma in gammas:
            tt = np.concatenate([np.linspace(0.0, 4 * np.pi, 101)[:-1], cycle])
            loop = hysteresis_loop(tt, 2 * u_y, beta=beta, gamma=gamma, u_y=u_y)
            dl, Fl = np.asarray(loop[0])[100:], np.asarray(loop[2])[100:]
            # the enclosed area: the loop integral of F d(Delta)
            areas.append(float(abs(np.trapezoid(Fl, dl)) / u_y**2))
        out[str(beta)] = {
            "F_peak": float(F[-1] / u_y),
            "k_t": k_t,
            "gamma": list(gammas),
            "loop_area": areas,
        }
    return out


def linear_tuning(T_is: float, T_hs, eta_I: float = 0.3) -> dict:
    """The small-amplitude limit of Figs. 8-9: the exact steady-state a_c and u2
    of the linearised HMDI (the link's initial stiffness, `transfer`) at the
    isolated-only resonance, for each T_h, under 0.1 g.

    **Returns:** `{"T_h": [...], "a": a_c/g, "u": u2 (m), "best_a": T_h,
    "best_u": T_h}`.
    """
    s = Structure.content("c1")
    a, u = [], []
    for T_h in T_hs:
        d = Design(
            T_is=T_is, T_h=float(T_h), beta=-0.5, **{**FRC_DESIGN, "eta_I": eta_I}
        )
        res = float(isolated_resonance(s, d)[0])
        amps = transfer(Model(s, d, "hmdi"), np.array([res]), 0.981)
        a.append(float(np.abs(amps["a_c"][0])) / 9.81)
        u.append(float(np.abs(amps["u2"][0])))
    T = [float(t) for t in T_hs]
    return {
        "T_h": T,
        "a": a,
        "u": u,
        "best_a": T[int(np.argmin(a))],
        "best_u": T[int(np.argmin(u))],
    }
