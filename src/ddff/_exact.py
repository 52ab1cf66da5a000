"""Exact polynomial products and high-precision roots (private).

Why: the characteristic polynomial of the loop (degree ~14, with poles clustered near
z = 1 and lightly damped pairs near the unit circle) is so ill-conditioned that
``numpy.roots`` on its double-precision coefficients misplaces poles by ~1e-8, which
leaves a 3e-7 relative error in ``y_S`` of eq. (10); the high-order FIR of eq. (21)
then amplifies that into a prediction error of ~3e-9 of the stroke. Expanding the
products of the blocks' own (double) coefficients exactly (in integers: a double is an
integer over a power of two) and polishing the roots by Newton's method on the exact
polynomial in ~57-digit fixed point removes the problem: ``y_S`` is then accurate to
~2e-11 relative (tests/test_additive.py measures it against a 60-digit simulation).
The cost is O(order^2) integer operations per root, once per design, independent of
the data length (ddff 0.1 did the same in mpmath, slower: ``benchmarks/README.md`` has the ratio;
:func:`roots_z_reference` keeps that method as the tests' reference).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction

import numpy as np


def _scaled(c: np.ndarray) -> tuple[list[int], int]:
    """Exact ``c = ints * 2**-k``: every double is an integer over a power of two."""
    ratios = [float(v).as_integer_ratio() for v in c]
    k = max(d.bit_length() - 1 for _, d in ratios)
    return [n << (k - (d.bit_length() - 1)) for n, d in ratios], k


def _conv_int(a: list[int], b: list[int]) -> list[int]:
    out = [0] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        if x:
            for j, y in enumerate(b):
                out[i + j] += x * y
    return out


def exact_poly(products: Sequence[Sequence[np.ndarray]]) -> list[Fraction]:
    """Exact coefficients of ``sum_k prod_j p_kj`` (polynomials in z^-1, ascending).

    Computed in integers: each factor's doubles are integers over one power of two, so a
    product is an integer convolution and a sum an alignment of the powers (no rational
    arithmetic, no gcd until the result).
    """
    terms: list[tuple[list[int], int]] = []
    for factors in products:
        ints, k = [1], 0
        for f in factors:
            fi, fk = _scaled(np.atleast_1d(np.asarray(f, dtype=float)))
            ints, k = _conv_int(ints, fi), k + fk
        terms.append((ints, k))
    k_all = max(k for _, k in terms) if terms else 0
    total = [0] * max((len(t) for t, _ in terms), default=0)
    for ints, k in terms:
        shift = k_all - k
        for i, v in enumerate(ints):
            total[i] += v << shift
    while len(total) > 1 and total[-1] == 0:
        total.pop()
    den = 1 << k_all
    return [Fraction(v, den) for v in total] if total else []


def roots_z(coeffs: list[Fraction]) -> np.ndarray:
    """Roots in z of ``sum_k c_k z^-k`` (leading zeros = delays are dropped), to double.

    Starts from ``numpy.roots`` on the rounded coefficients and polishes each root with
    Newton's method on the exact polynomial, evaluated in fixed-point integers with
    :data:`_BITS` fraction bits (~57 digits; 2-3 steps, conjugate pairs polished once);
    when that is not clean (a cluster, no convergence), all roots at once with
    Durand-Kerner iterations in 40-digit mpmath, as robust for clusters as it is slow.
    """
    c, start = _start(coeffs)
    if not start.size:
        return start
    fast = _newton_polish(_fixed_monic(c), start)
    if fast is not None:
        return _conjugate_pairs(fast)
    return _conjugate_pairs(_durand_kerner(c, start))


def _start(coeffs: list[Fraction]) -> tuple[list[Fraction], np.ndarray]:
    """The coefficients without their leading zeros (delays) and ``numpy.roots`` of them."""
    c = list(coeffs)
    while c and c[0] == 0:
        c.pop(0)
    if len(c) <= 1:
        return c, np.zeros(0, complex)
    return c, np.roots(to_float(c))


#: Fraction bits of the fixed-point Newton polish: an absolute resolution of 2**-192
#: (1.6e-58), far below double precision even for roots with condition numbers of 1e15
#: (the loops' clustered poles near z = 1) and coefficients of 1e10.
_BITS = 192
#: A Newton step this small (relative to |z|) ends the polish: with quadratic convergence
#: the error left is ~ step**2 / separation, below 1e-23 for roots 1e-9 apart.
_STEP_TOL = 1e-16
#: Digits of the Durand-Kerner fallback.
_DPS = 40


def _fixed_monic(c: list[Fraction]) -> list[int]:
    """``c_k / c_0`` as integers scaled by ``2**_BITS`` (floor): the monic polynomial in z."""
    lead = c[0]
    ln, ld = lead.numerator, lead.denominator
    return [((v.numerator * ld) << _BITS) // (v.denominator * ln) for v in c]


def _newton_polish(mono: list[int], start: np.ndarray) -> np.ndarray | None:
    """Newton's method per root from ``numpy.roots`` (quadratic: 2-4 steps), or None.

    ``mono``: the monic polynomial in fixed point (:func:`_fixed_monic`). A real start is
    polished in real arithmetic and stays real; of a conjugate pair (``numpy.roots`` on
    real coefficients returns exact pairs) the upper root is polished and mirrored.
    None -- and the caller's Durand-Kerner iteration on all roots at once -- when a root
    does not converge in 8 steps, moves far from its start, or two roots meet (a
    cluster, where Newton may find one root twice).
    """
    upper = start[start.imag > 0]
    real = start[start.imag == 0].real
    symmetric = upper.size == np.count_nonzero(start.imag < 0) and np.array_equal(
        np.sort_complex(upper), np.sort_complex(start[start.imag < 0].conj())
    )
    todo = np.concatenate([real.astype(complex), upper]) if symmetric else start
    out = []
    for s0 in todo:
        z = _polish_real(mono, s0.real) if s0.imag == 0 else _polish_complex(mono, complex(s0))
        if z is None or abs(z - s0) > 1e-6 * max(abs(s0), 1.0):
            return None
        out.append(z)
    z = np.array(out, dtype=complex)
    if symmetric:
        n_real = real.size
        z = np.concatenate([z, z[n_real:].conj()])
    if z.size > 1:
        gap = np.abs(z[:, None] - z[None, :])
        np.fill_diagonal(gap, np.inf)
        if np.min(gap) <= 1e-9 * max(float(np.max(np.abs(z))), 1.0):
            return None
    return z


def _polish_real(mono: list[int], x0: float) -> complex | None:
    b = _BITS
    x = int(math.ldexp(x0, b))
    one = 1 << b
    for _ in range(8):
        p, dp = one, 0
        for c in mono[1:]:
            dp = ((dp * x) >> b) + p
            p = ((p * x) >> b) + c
        if dp == 0:
            return None
        step = p / dp  # int / int: the correctly rounded double of p / p'
        x -= int(math.ldexp(step, b))
        if abs(step) <= _STEP_TOL * max(abs(x / one), 1e-30):
            return complex(x / one)
    return None


def _polish_complex(mono: list[int], z0: complex) -> complex | None:
    b = _BITS
    xr, xi = int(math.ldexp(z0.real, b)), int(math.ldexp(z0.imag, b))
    one = 1 << b
    for _ in range(8):
        pr, pi, dr, di = one, 0, 0, 0
        for c in mono[1:]:
            dr, di = ((dr * xr - di * xi) >> b) + pr, ((dr * xi + di * xr) >> b) + pi
            pr, pi = ((pr * xr - pi * xi) >> b) + c, (pr * xi + pi * xr) >> b
        mag = dr * dr + di * di
        if mag == 0:
            return None
        # p / p' = p conj(p') / |p'|^2, each part correctly rounded to double
        sr, si = (pr * dr + pi * di) / mag, (pi * dr - pr * di) / mag
        xr -= int(math.ldexp(sr, b))
        xi -= int(math.ldexp(si, b))
        z = complex(xr / one, xi / one)
        if abs(complex(sr, si)) <= _STEP_TOL * max(abs(z), 1e-30):
            return z
    return None


def _durand_kerner(c: list[Fraction], start: np.ndarray) -> np.ndarray:
    """All roots at once in 40-digit mpmath (the fallback for clusters)."""
    import mpmath

    with mpmath.workdps(_DPS):
        lead = mpmath.mpf(c[0].numerator) / c[0].denominator
        mono = [(mpmath.mpf(v.numerator) / v.denominator) / lead for v in c]
        # 1e-24 is far below double precision yet above the 40-digit noise floor of
        # roots with condition numbers up to 1e15
        tol = mpmath.mpf(10) ** (-24)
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
        return np.array([complex(v) for v in z])


def roots_z_reference(coeffs: list[Fraction], dps: int = _DPS) -> np.ndarray:
    """The same roots by per-root Newton in ``dps``-digit mpmath (ddff 0.1's method).

    Slow (tens of milliseconds); kept as the independent reference of the tests
    (``tests/test_exact_roots.py``).
    """
    import mpmath

    c, start = _start(coeffs)
    if not start.size:
        return start
    with mpmath.workdps(dps):
        lead = mpmath.mpf(c[0].numerator) / c[0].denominator
        mono = [(mpmath.mpf(v.numerator) / v.denominator) / lead for v in c]
        n = len(mono) - 1
        deriv = [mono[k] * (n - k) for k in range(n)]
        tol = mpmath.mpf(10) ** (-(dps * 6 // 10))
        out = []
        for s0 in start:
            zi = mpmath.mpc(complex(s0))
            for _ in range(50):
                step = _horner(mono, zi) / _horner(deriv, zi)
                zi = zi - step
                if abs(step) <= tol * max(abs(zi), mpmath.mpf(1e-30)):
                    break
            out.append(complex(zi))
    return _conjugate_pairs(np.array(out))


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
