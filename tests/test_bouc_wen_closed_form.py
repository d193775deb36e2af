"""Bouc-Wen loops (Eqs. 3-4, n = 1) against their closed-form solution.

With n = 1, Eq. 4 as NOTES.md reads it, dz/dt = (dDelta/dt / u_y) [A - |z| (beta +
gamma sgn(dDelta/dt z))], becomes, on a monotonic displacement segment of direction
d = sgn(dDelta/dt), with w = d z and v = d Delta / u_y,

    dw/dv = A - a w     (w >= 0, a = beta + gamma),
    dw/dv = A - b w     (w <  0, b = gamma - beta),

linear in w, so w(v0 + x) = w0 exp(-c x) + A (1 - exp(-c x)) / c on each branch. A
branch that starts with w < 0 reaches w = 0 after x* = log1p(-b w0 / A) / b and goes
on along the w >= 0 branch: z crosses zero in the middle of every branch after a
reversal. The loops of Fig. 2 (Delta_h = 2 u_y sin t, u_y = 0.1 m) are compared with
`tj.hysteresis_loop`, and so is the force of Eq. 3.
"""

import math

import numpy as np
import pytest

import tunnel_jax as tj


def _phi(c, x):
    """(1 - exp(-c x)) / c, = x at c = 0."""
    return x if c == 0 else -math.expm1(-c * x) / c


def advance(w0, x, A, beta, gamma):
    """w after a monotonic advance x >= 0 (in units of u_y) from w0."""
    a, b = beta + gamma, gamma - beta
    if w0 < 0:
        x_star = -w0 / A if b == 0 else math.log1p(-b * w0 / A) / b
        if x < x_star:
            return w0 * math.exp(-b * x) + A * _phi(b, x)
        w0, x = 0.0, x - x_star
    return w0 * math.exp(-a * x) + A * _phi(a, x)


def zero_crossing(w0, A, beta, gamma):
    """The advance x* at which w reaches 0 from w0 < 0."""
    b = gamma - beta
    return -w0 / A if b == 0 else math.log1p(-b * w0 / A) / b


def closed_form_z(ts, amplitude, omega, u_y, A, beta, gamma):
    """z(t) under Delta = amplitude sin(omega t), z(0) = 0, branch by branch."""
    u_amp = amplitude / u_y
    # reversals at omega t = pi/2 + k pi
    z_out = np.empty(len(ts))
    seg_start_t, seg_u0, seg_z0, direction = 0.0, 0.0, 0.0, 1.0
    k = 0
    for i, t in enumerate(ts):
        while omega * t > math.pi / 2 + k * math.pi:  # close the current segment
            t_rev = (math.pi / 2 + k * math.pi) / omega
            u_rev = u_amp * math.sin(omega * t_rev)
            w = advance(direction * seg_z0, abs(u_rev - seg_u0), A, beta, gamma)
            seg_start_t, seg_u0, seg_z0 = t_rev, u_rev, direction * w
            direction = -direction
            k += 1
        u = u_amp * math.sin(omega * t)
        w = advance(direction * seg_z0, abs(u - seg_u0), A, beta, gamma)
        z_out[i] = direction * w
    return z_out, seg_start_t


def crossing_times(t_end, amplitude, omega, u_y, A, beta, gamma):
    """The instants where z crosses zero in mid-branch (one per branch after the
    first reversal)."""
    u_amp = amplitude / u_y
    out = []
    k = 0
    while (math.pi / 2 + (k + 1) * math.pi) / omega <= t_end:
        t_rev = (math.pi / 2 + k * math.pi) / omega
        z_rev = closed_form_z([t_rev], amplitude, omega, u_y, A, beta, gamma)[0][0]
        d = -1.0 if k % 2 == 0 else 1.0  # direction after this reversal
        x = zero_crossing(d * z_rev, A, beta, gamma)
        u_rev = u_amp * math.sin(omega * t_rev)
        u_star = u_rev + d * x
        assert abs(u_star) < u_amp  # inside the branch
        # sin(omega t) = u_star / u_amp on the branch (k pi + pi/2, k pi + 3 pi/2)
        theta = math.pi * (k + 1) + (-1) ** (k + 1) * math.asin(u_star / u_amp)
        out.append(theta / omega)
        k += 1
    return out


# Fig. 2: (a) hardening beta = -0.75, (b) softening beta = +0.75, gamma in
# {0.1, 0.25, 0.5}; (c) gamma = 0.25, beta in {-0.75, -0.25, 0.25, 0.75}.
FIG2 = sorted(
    {(-0.75, g) for g in (0.1, 0.25, 0.5)}
    | {(0.75, g) for g in (0.1, 0.25, 0.5)}
    | {(b, 0.25) for b in (-0.75, -0.25, 0.25, 0.75)}
)


@pytest.mark.parametrize(("beta", "gamma"), FIG2, ids=lambda v: f"{v:+g}")
def test_fig2_loops_match_closed_form(beta, gamma):
    u_y, amplitude, omega, A = 0.1, 0.2, 1.0, 1.0
    ts = np.linspace(0.0, 6 * np.pi, 901)  # three cycles, as figures.fig2
    t_cross = crossing_times(ts[-1], amplitude, omega, u_y, A, beta, gamma)
    assert len(t_cross) == 5
    ts = np.sort(np.concatenate([ts, t_cross]))
    delta, z, F = tj.hysteresis_loop(ts, amplitude, beta=beta, gamma=gamma, u_y=u_y)
    z_ref, _ = closed_form_z(ts, amplitude, omega, u_y, A, beta, gamma)
    z = np.asarray(z)
    scale = np.abs(z_ref).max()
    err = np.abs(z - z_ref).max() / scale
    assert err < 1e-6, err
    np.testing.assert_allclose(delta, amplitude * np.sin(ts), rtol=0, atol=1e-15)
    # F_h / F_y = z with k_h = 1, psi = 0, c_h = 0 (Eq. 3)
    assert np.abs(np.asarray(F) / u_y - z_ref).max() / scale < 1e-6
    # z really crosses zero mid-branch, and where the closed form says
    i_cross = np.searchsorted(ts, t_cross)
    assert np.abs(z[i_cross]).max() < 1e-6 * scale
    assert np.all(np.abs(z_ref[i_cross]) < 1e-12)
    assert np.all(np.sign(z[i_cross - 1]) == -np.sign(z[i_cross + 1]))


def test_general_parameters_and_force():
    """A != 1, psi != 0, c_h != 0, omega != 1, amplitude 3 u_y."""
    u_y, amplitude, omega = 0.05, 0.15, 2.0
    A, beta, gamma, psi, k_h, c_h = 1.3, -0.4, 0.6, 0.2, 5.0, 0.3
    ts = np.linspace(0.0, 3 * np.pi, 700)
    delta, z, F = tj.hysteresis_loop(
        ts,
        amplitude,
        omega=omega,
        k_h=k_h,
        c_h=c_h,
        psi=psi,
        A=A,
        beta=beta,
        gamma=gamma,
        u_y=u_y,
    )
    z_ref, _ = closed_form_z(ts, amplitude, omega, u_y, A, beta, gamma)
    assert np.abs(np.asarray(z) - z_ref).max() / np.abs(z_ref).max() < 1e-6
    d_ref = amplitude * np.sin(omega * ts)
    dd_ref = amplitude * omega * np.cos(omega * ts)
    F_ref = psi * k_h * d_ref + k_h * u_y * (1 - psi) * z_ref + c_h * dd_ref
    assert np.abs(np.asarray(F) - F_ref).max() / np.abs(F_ref).max() < 1e-6


def test_closed_form_against_the_rate_law():
    """The closed form itself solves Eq. 4 (written here with numpy): a guard on
    the reference, not on the code."""
    u_y, amplitude, A, beta, gamma = 0.1, 0.2, 1.0, -0.75, 0.5
    ts = np.linspace(0.3, 9.0, 50)
    h = 1e-6
    zp, _ = closed_form_z(ts + h, amplitude, 1.0, u_y, A, beta, gamma)
    zm, _ = closed_form_z(ts - h, amplitude, 1.0, u_y, A, beta, gamma)
    z0, _ = closed_form_z(ts, amplitude, 1.0, u_y, A, beta, gamma)
    dd = amplitude * np.cos(ts)
    rate = dd / u_y * (A - np.abs(z0) * (beta + gamma * np.sign(dd * z0)))
    np.testing.assert_allclose((zp - zm) / (2 * h), rate, rtol=1e-6, atol=1e-8)
