"""Exact polynomial products and high-precision roots (private).

Why: the characteristic polynomial of the loop (degree ~14, with poles clustered near
z = 1 and lightly damped pairs near the unit circle) is so ill-conditioned that
``numpy.roots`` on its double-precision coefficients misplaces poles by ~1e-8, which
leaves a 3e-7 relative error in ``y_S`` of eq. (10); the high-order FIR of eq. (21)
then amplifies that into a prediction error of ~3e-9 of the stroke. Expanding the
products of the blocks' own (double) coefficients exactly in rationals and finding
the roots with mpmath at 40 digits removes the problem: ``y_S`` is then accurate to
~2e-11 relative (tests/test_additive.py measures it against a 60-digit simulation).
The cost is O(order^3) once per design, independent of the data length.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction

import numpy as np

_DPS = 40


def _frac(c: np.ndarray) -> list[Fraction]:
    return [Fraction(float(v)) for v in c]


def _conv(a: list[Fraction], b: list[Fraction]) -> list[Fraction]:
    out = [Fraction(0)] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        if x:
            for j, y in enumerate(b):
                out[i + j] += x * y
    return out


def exact_poly(products: Sequence[Sequence[np.ndarray]]) -> list[Fraction]:
    """Exact coefficients of ``sum_k prod_j p_kj`` (polynomials in z^-1, ascending)."""
    total: list[Fraction] = []
    for factors in products:
        term = [Fraction(1)]
        for f in factors:
            term = _conv(term, _frac(f))
        if len(term) > len(total):
            total = total + [Fraction(0)] * (len(term) - len(total))
        for i, v in enumerate(term):
            total[i] += v
    while len(total) > 1 and total[-1] == 0:
        total.pop()
    return total


def roots_z(coeffs: list[Fraction]) -> np.ndarray:
    """Roots in z of ``sum_k c_k z^-k`` (leading zeros = delays are dropped), to double.

    Starts from ``numpy.roots`` on the rounded coefficients and polishes each root with
    Newton's method in 40-digit arithmetic on the exact polynomial (2-4 steps); when that
    is not clean (a cluster, no convergence), all roots at once with Durand-Kerner
    iterations, as robust for clusters as it is slow.
    """
    import mpmath

    c = list(coeffs)
    while c and c[0] == 0:
        c.pop(0)
    if len(c) <= 1:
        return np.zeros(0, complex)
    start = np.roots(to_float(c))
    with mpmath.workdps(_DPS):
        lead = mpmath.mpf(c[0].numerator) / c[0].denominator
        mono = [(mpmath.mpf(v.numerator) / v.denominator) / lead for v in c]
        # 1e-24 is far below double precision yet above the 40-digit noise floor of
        # roots with condition numbers up to 1e15
        tol = mpmath.mpf(10) ** (-24)
        fast = _newton_polish(mono, start, tol)
        if fast is not None:
            return _conjugate_pairs(fast)
        z = [mpmath.mpc(complex(v)) for v in start]
        for _ in range(60):
            biggest = mpmath.mpf(0)
            new = []
            for i, zi in enumerate(z):
                num = _horner(mono, zi)
                den = mpmath.mpf(1)
                for j, zj in enumerate(z):
                    if j != i:
                        den *= zi - zj
                step = num / den
                new.append(zi - step)
                biggest = max(biggest, abs(step) / max(abs(zi), mpmath.mpf(1e-30)))
            z = new
            if biggest < tol:
                break
        out = np.array([complex(v) for v in z])
    return _conjugate_pairs(out)


def _newton_polish(mono: list, start: np.ndarray, tol: object) -> np.ndarray | None:
    """Newton's method per root from ``numpy.roots`` (quadratic: 2-4 steps), or None.

    None -- and the caller's Durand-Kerner iteration on all roots at once -- when a root
    does not converge in 8 steps, moves far from its start, or two roots meet (a
    cluster, where Newton may find one root twice).
    """
    import mpmath

    n = len(mono) - 1
    deriv = [mono[k] * (n - k) for k in range(n)]
    out = []
    for s0 in start:
        zi = mpmath.mpc(complex(s0))
        for _ in range(8):
            p, dp = _horner(mono, zi), _horner(deriv, zi)
            if dp == 0:
                return None
            step = p / dp
            zi = zi - step
            if abs(step) <= tol * max(abs(zi), mpmath.mpf(1e-30)):
                break
        else:
            return None
        zc = complex(zi)
        if abs(zc - s0) > 1e-6 * max(abs(s0), 1.0):
            return None
        out.append(zc)
    z = np.array(out)
    if z.size > 1:
        gap = np.abs(z[:, None] - z[None, :])
        np.fill_diagonal(gap, np.inf)
        if np.min(gap) <= 1e-9 * max(float(np.max(np.abs(z))), 1.0):
            return None
    return z


def _horner(coeffs: list, z: object) -> object:
    acc = coeffs[0] * 0
    for c in coeffs:
        acc = acc * z + c
    return acc


def _conjugate_pairs(r: np.ndarray) -> np.ndarray:
    """Make real roots exactly real and complex roots exact conjugate pairs."""
    tiny = 1e-12 * np.maximum(np.abs(r), 1e-300)
    real = r[np.abs(r.imag) <= tiny].real.astype(complex)
    upper = r[r.imag > tiny]
    return np.concatenate([real, upper, upper.conj()])


def to_float(coeffs: list[Fraction]) -> np.ndarray:
    """Round exact coefficients to doubles."""
    return np.array([float(v) for v in coeffs])


def poly_divmod(a: list[Fraction], b: list[Fraction]) -> tuple[list[Fraction], list[Fraction]]:
    """Exact ``a = q b + rem`` for polynomials in one variable, ascending coefficients.

    The division is by the *highest* power (ordinary polynomial division in the variable
    ``q = z^-1``); trailing zeros of ``b`` must be trimmed.
    """
    rem = list(a)
    n_b = len(b) - 1
    q = [Fraction(0)] * max(len(a) - n_b, 1)
    lead = b[-1]
    for k in range(len(a) - 1 - n_b, -1, -1):
        c = rem[k + n_b] / lead
        q[k] = c
        if c:
            for j, bj in enumerate(b):
                rem[k + j] -= c * bj
    rem = rem[:n_b] if n_b else [Fraction(0)]
    return q, _trim(rem)


def _trim(p: list[Fraction]) -> list[Fraction]:
    p = list(p)
    while len(p) > 1 and p[-1] == 0:
        p.pop()
    return p


def poly_gcd(a: list[Fraction], b: list[Fraction]) -> list[Fraction]:
    """Exact greatest common divisor (Euclid), normalised to a unit constant coefficient.

    Polynomials in ``q = z^-1``, ascending coefficients. Exact: a factor is found only if
    both polynomials contain it exactly (the same coefficients, multiplied exactly) --
    which is how the blocks of a loop share their poles.
    """
    a, b = _trim(a), _trim(b)
    while any(b):
        _, r = poly_divmod(a, b)
        a, b = b, r
    if not any(a):
        return [Fraction(1)]
    # normalise: the constant coefficient (the DC-side end in z^-1) to 1 if nonzero
    k = next(i for i, v in enumerate(a) if v != 0)
    return [v / a[k] for v in a]


def poly_exact_div(a: list[Fraction], b: list[Fraction]) -> list[Fraction]:
    """``a / b`` for an exact divisor ``b`` (raises ArithmeticError otherwise)."""
    q, r = poly_divmod(_trim(a), _trim(b))
    if any(r):
        raise ArithmeticError("not an exact divisor")
    return _trim(q)
