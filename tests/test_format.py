"""Parameters and peaks print as numbers with units, not `f64[]`."""

import jax
import numpy as np

import tunnel_jax as tj
from tunnel_jax.model._format import format_peaks, format_value


def test_design_repr_and_str():
    d = tj.Design(T_h=1.5)
    assert repr(d) == (
        "Design(T_is=2 s, zeta_is=0.1, T_h=1.5 s, zeta_h=0, eta_h=0.1, eta_I=0.2, "
        "psi=0, A=1, beta=-0.5, gamma=0.25, n=1, u_y=0.2 m)"
    )
    text = str(d)
    assert text.splitlines()[0] == "Design"
    assert "  T_h     = 1.5 s   HMDI period" in text
    assert "  u_y     = 0.2 m   yield displacement" in text
    assert "f64" not in text and "f64" not in repr(d)


def test_structure_str_has_units():
    text = str(tj.Structure.content("c2"))
    assert "m_c      = 4221.24 kg" in text
    assert "K        = 1.66667e+08 N/m^3" in text
    assert "g        = 9.81 m/s^2" in text
    assert "Structure(m1=117660.6 kg, J1=724715.5 kg m^2," in repr(tj.Structure())


def test_batched_and_traced_fields():
    d = tj.Design(T_h=np.linspace(0.5, 3.0, 41))
    assert "T_h=[0.5 .. 3] s (shape 41)" in repr(d)
    seen = []
    jax.vmap(lambda t: seen.append(repr(tj.Design(T_h=t))) or t)(np.ones(3))
    assert "T_h=float64[] (traced)" in seen[0]
    assert format_value(None) == "-"
    assert format_value(np.array([True, False])) == "1 of 2 True (shape 2)"


def test_format_peaks():
    rec = tj.synthetic_record(duration=2.0)
    s = tj.Structure.content("c2")
    pk = tj.simulate(s, tj.Design(), rec, "isolated").peaks
    text = format_peaks(pk)
    lines = text.splitlines()
    assert lines[0] == "Peaks"
    assert f"a_c_max    = {float(pk.a_c_max):.7g} m/s^2" in text
    assert f"a_c_max_g  = {float(pk.a_c_max_g):.7g} g" in text
    assert f"u2_max     = {float(pk.u2_max):.7g} m" in text
    assert "u_h_max    = -" in text  # no HMDI in the isolated system
    assert "failed     = False" in text
    assert "f64" not in text
