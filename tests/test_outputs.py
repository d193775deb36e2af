"""The reported outputs against the kinematics of Sect. 2 (Eq. 1), written here.

a_c is the absolute horizontal acceleration of the content's centre of mass
(NOTES.md): the second time derivative of x_G + u_carrier - phi1 y_c, with the
content carried by the frame (u2) in the isolated systems and by the tunnel (u1)
in the non-isolated one. JAX differentiates the position written below along the
generalised accelerations that `rates` returns (those are checked against the
Lagrangian in test_lagrangian.py). The HMDI outputs follow Eq. 3 and the link's
elongation Delta_h = u2 + phi1 l_y* - u_h (Sect. 2.3.1).

The rocking term phi1'' y_c is small next to u2'' (the soil is stiff), so it is
checked on its own: a state with phi1'' != 0 and u2'' = 0 would give a_c = xdd_G
without it.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import tunnel_jax as tj


DOFS = {
    "fixed": ("u1", "v1", "phi1"),
    "isolated": ("u1", "v1", "phi1", "u2"),
    "hmdi": ("u1", "v1", "phi1", "u2", "u_h"),
}


def content_position(s, system, q):
    """Horizontal position of the content's mass centre relative to the ground
    (Eq. 1, small rotations): u_carrier - phi1 y_c."""
    d = dict(zip(DOFS[system], q, strict=True))
    carrier = d["u1"] if system == "fixed" else d["u2"]
    return carrier - d["phi1"] * s.y_c


@pytest.mark.parametrize("system", tj.SYSTEMS)
@pytest.mark.parametrize("content", ["c1", "c2"])
def test_outputs_follow_the_kinematics(system, content):
    s = tj.Structure.content(content)
    d = tj.Design(psi=0.3, zeta_h=0.05, eta_I=0.2, u_y=0.1)
    model = tj.Model(s, d, system)
    dyn = model.prepare()
    n = model.n_dof
    rng = np.random.default_rng(11)
    for _ in range(3):
        y = rng.normal(size=model.n_state) * 1e-2
        if system == "hmdi":
            y[-1] = 0.6  # z
        y = tuple(jnp.asarray(v) for v in y)
        ag = float(rng.normal() * 2.0)
        _, qdd = dyn.rates(y, ag)
        out = dyn.outputs(y, qdd, ag)
        q = jnp.stack(y[:n])
        qd = jnp.stack(y[n : 2 * n])
        a = jnp.stack(qdd)
        pos = lambda v: content_position(s, system, v)  # noqa: E731
        # the position is linear in q: its second derivative is grad . q''
        _, a_rel = jax.jvp(pos, (q,), (a,))
        np.testing.assert_allclose(out["a_c"], float(a_rel) + ag, rtol=1e-12)
        np.testing.assert_allclose(out["u_c"], float(pos(q)), rtol=1e-12)
        if system == "fixed":
            continue
        np.testing.assert_allclose(out["u2"], y[3], rtol=0)
        np.testing.assert_allclose(out["stroke"], y[3] - y[0], rtol=1e-12)
        if system == "hmdi":
            c = model.coefficients()
            delta = y[3] + y[2] * s.l_y_star - y[4]
            ddelta = qd[3] + qd[2] * s.l_y_star - qd[4]
            z = y[-1]
            F = d.psi * c.k_h * delta + (1 - d.psi) * c.k_h * d.u_y * z + c.c_h * ddelta
            np.testing.assert_allclose(out["Delta_h"], delta, rtol=1e-12)
            np.testing.assert_allclose(out["F_h"], F, rtol=1e-12)
            np.testing.assert_allclose(out["a_h"], qdd[4] + ag, rtol=1e-12)
            np.testing.assert_allclose(out["u_h"], y[4], rtol=0)
            np.testing.assert_allclose(out["z"], z, rtol=0)


@pytest.mark.parametrize("system", tj.SYSTEMS)
def test_a_c_carries_the_rocking_term(system):
    """With the carrier's acceleration zero and phi1'' = 1 rad/s^2 the content
    accelerates by -y_c (its lever arm below the centre), plus the ground's."""
    s = tj.Structure.content("c2")
    model = tj.Model(s, tj.Design(), system)
    dyn = model.prepare()
    n = model.n_dof
    y = tuple(jnp.asarray(v) for v in np.zeros(model.n_state))
    qdd = [jnp.asarray(0.0)] * n
    qdd[2] = jnp.asarray(1.0)
    out = dyn.outputs(y, tuple(qdd), 0.3)
    np.testing.assert_allclose(out["a_c"], -float(s.y_c) + 0.3, rtol=1e-14)
    # the carrier's own acceleration passes through one for one
    qdd = [jnp.asarray(0.0)] * n
    qdd[0 if system == "fixed" else 3] = jnp.asarray(2.0)
    out = dyn.outputs(y, tuple(qdd), 0.0)
    np.testing.assert_allclose(out["a_c"], 2.0, rtol=1e-14)
