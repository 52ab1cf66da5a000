"""Roots of exact polynomials (``ddff._exact.roots_z``): the Newton fast path and its fallback.

References: polynomials built from known roots in exact rational arithmetic.
"""

from fractions import Fraction

import numpy as np

import ddff._exact as ex


def _poly_from_roots(roots):
    """Coefficients of prod(1 - r z^-1) in z^-1, exact (ascending powers of z^-1)."""
    c = [Fraction(1)]
    for r in roots:
        r = Fraction(r)
        c = [a - r * b for a, b in zip(c + [Fraction(0)], [Fraction(0)] + c, strict=True)]
    return c


def test_simple_roots_take_the_newton_path_to_double_precision(monkeypatch):
    roots = [Fraction(9, 10), Fraction(-1, 2), Fraction(1, 3), Fraction(6, 5), Fraction(1, 7)]
    called = {"newton": 0}
    orig = ex._newton_polish

    def spy(*a):
        out = orig(*a)
        called["newton"] += out is not None
        return out

    monkeypatch.setattr(ex, "_newton_polish", spy)
    got = np.sort(ex.roots_z(_poly_from_roots(roots)).real)
    assert called["newton"] == 1
    # exact roots, rounded: 1 ulp (the polish is done in 40 digits)
    np.testing.assert_allclose(got, np.sort([float(r) for r in roots]), rtol=2.3e-16, atol=0)


def test_a_cluster_falls_back_to_durand_kerner(monkeypatch):
    """A double root defeats Newton's distinctness check (the spy sees None); Durand-Kerner
    still returns every root to the accuracy a double root allows (sqrt of 40 digits)."""
    roots = [Fraction(1, 2), Fraction(1, 2), Fraction(3, 10)]
    seen = []
    orig = ex._newton_polish
    monkeypatch.setattr(ex, "_newton_polish", lambda *a: seen.append(orig(*a)) or seen[-1])
    got = np.sort(ex.roots_z(_poly_from_roots(roots)).real)
    assert seen == [None]
    np.testing.assert_allclose(got, [0.3, 0.5, 0.5], rtol=0, atol=1e-12)
