"""Small dense helpers on tuples of scalars (so that vmap gives a struct of arrays)."""

from __future__ import annotations


def inv3(B):
    """Inverse of a symmetric 3x3 matrix given by its upper triangle (nested
    tuples of scalars; the lower entries are ignored)."""
    (a, b, c), (_, d, e), (_, _, f) = B
    A11 = d * f - e * e
    A12 = c * e - b * f
    A13 = b * e - c * d
    A22 = a * f - c * c
    A23 = b * c - a * e
    A33 = a * d - b * b
    det = a * A11 + b * A12 + c * A13
    return (
        (A11 / det, A12 / det, A13 / det),
        (A12 / det, A22 / det, A23 / det),
        (A13 / det, A23 / det, A33 / det),
    )


def mv3(Minv, f):
    """The product of a 3x3 matrix (nested tuples) and a 3-vector."""
    return tuple(
        Minv[i][0] * f[0] + Minv[i][1] * f[1] + Minv[i][2] * f[2] for i in range(3)
    )
