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


def _fraction_poly(products):
    """sum_k prod_j p_kj in Fractions, the direct way (ddff 0.1's method): the reference."""
    total = []
    for factors in products:
        term = [Fraction(1)]
        for f in factors:
            c = [Fraction(float(v)) for v in np.atleast_1d(f)]
            out = [Fraction(0)] * (len(term) + len(c) - 1)
            for i, x in enumerate(term):
                for j, y in enumerate(c):
                    out[i + j] += x * y
            term = out
        total = total + [Fraction(0)] * (len(term) - len(total))
        for i, v in enumerate(term):
            total[i] += v
    while len(total) > 1 and total[-1] == 0:
        total.pop()
    return total


def test_integer_expansion_equals_the_rational_one_exactly():
    """exact_poly works in integers over powers of two; the result is the same rationals."""
    rng = np.random.default_rng(5)
    for _ in range(20):
        products = [
            [rng.normal(size=rng.integers(1, 6)) * 10.0 ** rng.integers(-12, 12) for _ in range(rng.integers(1, 4))]
            for _ in range(rng.integers(1, 4))
        ]
        assert ex.exact_poly(products) == _fraction_poly(products)
    assert ex.exact_poly([[np.array([0.0, 0.5])], [np.array([0.0, -0.5])]]) == [Fraction(0)]


def test_fixed_point_polish_equals_a_60_digit_mpmath_polish_on_loop_polynomials():
    """The prediction filter's denominator for random rho0 (degree ~22, poles clustered near
    z = 1 and lightly damped pairs): the fixed-point Newton roots equal 60-digit mpmath's,
    both rounded to double, to 1 ulp (4.5e-16 relative)."""
    from ddff.closedloop import loop_denominator
    from ddff.feedback import default_feedback
    from ddff.plant import ModalPlant

    model = ModalPlant().discretize(20e-6)
    ctrl = default_feedback()
    free, dead = model.delay_free, model.dead_time
    nominal = loop_denominator([free, dead], ctrl)
    rng = np.random.default_rng(0)
    for n in (1, 4, 8, 16):
        rho = rng.normal(size=n + 1) * 1e-2
        rho -= rho.mean()
        den = [term + [np.ones(1)] for term in nominal] + [[rho, free.num, ctrl.den, dead.den]]
        c = ex.exact_poly(den)
        got, ref = np.sort_complex(ex.roots_z(c)), np.sort_complex(ex.roots_z_reference(c, dps=60))
        assert got.size == ref.size == len(c) - 1
        np.testing.assert_allclose(got, ref, rtol=4.5e-16, atol=0)
        # and numpy.roots alone is not that good (why the polish exists)
        assert np.max(np.abs(np.sort_complex(np.roots(ex.to_float(c))) - ref) / np.abs(ref)) > 1e-13
