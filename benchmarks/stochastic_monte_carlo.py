"""Monte Carlo check of the equivalent-linear stochastic response (issue 23).

A 5 x 5 (T_h, eta_I) grid of the hysteretic HMDI (content c2, hardening
beta = -0.5, u_y = 0.2 m, psi = 0, zeta_h = 0, eta_h = 0.1) under a Kanai-Tajimi
spectrum (S0 = 0.01 m^2/s^3, omega_g = 5 pi rad/s, zeta_g = 0.6; PGA about 0.3 g),
10^4 stationary records per design (the same records for every design), 30 s at
dt = 0.01 s (RK4, 2 substeps), the first 15 s skipped; plus a few strongly
nonlinear designs where equivalent linearisation is poor, and a linear control
(psi = 1). Writes JSON (default benchmarks/stochastic_monte_carlo.json).

    nice -n 10 python benchmarks/stochastic_monte_carlo.py [--records 10000] [--out F]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import tunnel_jax as tj
from tunnel_jax.stochastic import KanaiTajimi, stochastic_response
from tunnel_jax.stochastic._montecarlo import monte_carlo


tj.configure(compilation_cache=True)


KEYS = ("a_c", "u2", "stroke", "z")
T_H = (1.0, 1.5, 2.0, 2.5, 3.0)
ETA_I = (0.0, 0.1, 0.2, 0.3, 0.4)
PSD = KanaiTajimi(0.01, 5 * np.pi, 0.6)
STRONG = [  # (label, design changes, S0)
    ("linear control psi = 1", {"psi": 1.0, "zeta_h": 0.05}, 0.01),
    ("strong hardening beta = -0.75, u_y = 0.05", {"beta": -0.75, "u_y": 0.05}, 0.01),
    (
        "hardening, large z: beta = -0.5, u_y = 0.05, S0 = 0.05",
        {"u_y": 0.05},
        0.05,
    ),
    ("softening beta = 0.5, u_y = 0.05", {"beta": 0.5, "u_y": 0.05}, 0.01),
    ("softening beta = 0.5, S0 = 0.05", {"beta": 0.5}, 0.05),
]


def one(s, d, psd, n_records):
    el = stochastic_response(s, d, psd, "hmdi")
    t0 = time.perf_counter()
    mc = monte_carlo(s, d, psd, "hmdi", n_records=n_records)
    row = {
        "wall_s": time.perf_counter() - t0,
        "failed": mc["failed"],
        "converged": bool(el.converged),
    }
    for k in KEYS:
        e, m = float(el.rms[k]), mc[k]
        row[k] = {"el": e, "mc": m["rms"], "se": m["se"], "err": e / m["rms"] - 1}
    return row


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--records", type=int, default=10_000)
    ap.add_argument("--out", default="benchmarks/stochastic_monte_carlo.json")
    a = ap.parse_args()
    s = tj.Structure.content("c2")
    base = tj.Design()
    out = {
        "records": a.records,
        "psd": "KanaiTajimi(0.01, 5 pi, 0.6)",
        "grid": [],
        "strong": [],
    }
    for T_h in T_H:
        for eta_I in ETA_I:
            row = one(s, base.replace(T_h=T_h, eta_I=eta_I), PSD, a.records)
            row.update(T_h=T_h, eta_I=eta_I)
            out["grid"].append(row)
            print(json.dumps(row), flush=True)
            json.dump(out, open(a.out, "w"), indent=1)
    for label, changes, S0 in STRONG:
        psd = KanaiTajimi(S0, PSD.omega_g, PSD.zeta_g)
        row = one(s, base.replace(**changes), psd, a.records)
        row.update(label=label, S0=S0)
        out["strong"].append(row)
        print(json.dumps(row), flush=True)
        json.dump(out, open(a.out, "w"), indent=1)


if __name__ == "__main__":
    main()
