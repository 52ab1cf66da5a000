"""Discrete SISO transfer functions with explicit dead time.

ddff's one internal representation of an LTI block is :class:`DiscreteTF`: a ratio of
polynomials in ``z^-1`` (``num[k]`` multiplies ``z^-k``, ``den[0] == 1``) with its
sample time ``dt`` in seconds. Leading zeros of ``num`` are whole samples of delay, so
coefficient ``k`` of the array always acts on input sample ``t - k``: this is the
alignment :func:`scipy.signal.lfilter` uses, and the one a DSP implements.

A design model with dead time is a :class:`DelayedSystem`: the delay-free rational
part ``P~'`` and the dead-time approximant (an integer delay times a Thiran all-pass,
say) kept apart, so ``P~ = P~' * dead_time`` holds by construction and the two can never
drift out of step.

Conversion to and from python-control happens only here (:func:`as_discrete_tf`,
:meth:`DiscreteTF.to_control`); everything inside ddff works on plain arrays.
"""

from __future__ import annotations

import functools
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._checks import (
    EPS,
    ROUNDOFF,
    as_coefficients,
    as_frequencies,
    as_signals,
    checked_api,
    finite_float,
    integer,
    positive_float,
    side,
    sum_roundoff,
)
from ._exact import exact_poly, roots_z, to_float
from ._lazy import signal
from .errors import DDFFInputError, SampleTimeError

__all__ = [
    "DiscreteTF",
    "DelayedSystem",
    "as_discrete_tf",
    "check_same_dt",
    "split_dead_time",
    "exact_rational",
    "tustin_constant",
    "is_control_system",
    "rational_from_exact",
    "zpk_sos",
]

_DT_RTOL = 1e-9


def _trim_trailing(c: np.ndarray) -> np.ndarray:
    """Drop trailing exact zeros (highest powers of z^-1), keep at least one value."""
    nz = np.flatnonzero(c)
    if nz.size == 0:
        return c[:1] * 0.0
    return c[: nz[-1] + 1]



def sosfilt_inplace(sos: np.ndarray, x: np.ndarray) -> None:
    """Filter each row of ``x`` (C-contiguous float64, shape (n_signals, n)) through ``sos``
    in place, from zero initial state.

    :func:`scipy.signal.sosfilt` copies its input before it runs its kernel on the copy;
    a caller that has just written the signal into a fresh array (a delay as a shift, a
    window) need not pay that second pass over memory. scipy's kernel is private, so it
    is looked up once and the public function is the fallback: the result is the same
    bit for bit either way (``tests/test_systems.py``).
    """
    kernel = _SOSFILT_KERNEL[0]
    if kernel is None:
        try:
            from scipy.signal._sosfilt import _sosfilt as kernel  # noqa: PLC0415 - private, may move
        except ImportError:  # pragma: no cover - another scipy layout: the public copy
            kernel = False
        _SOSFILT_KERNEL[0] = kernel
    if kernel is False or x.dtype != np.float64 or not x.flags.c_contiguous or x.ndim != 2:
        x[...] = signal.sosfilt(sos, x, axis=-1)
        return
    zi = np.zeros((x.shape[0], sos.shape[0], 2))
    try:
        kernel(np.ascontiguousarray(sos, dtype=np.float64), x, zi)
    except (TypeError, ValueError):  # pragma: no cover - the private kernel changed: the public copy
        _SOSFILT_KERNEL[0] = False
        sosfilt_inplace(sos, x)


#: scipy's in-place SOS kernel, found on first use (None: not looked up; False: absent).
_SOSFILT_KERNEL: list[Any] = [None]

@dataclass(frozen=True, eq=False)
class DiscreteTF:
    """A causal discrete SISO transfer function ``num(z^-1) / den(z^-1)``.

    Parameters
    ----------
    num : array_like
        Numerator coefficients, ``num[k]`` multiplies ``z^-k``. Leading zeros are
        whole samples of delay.
    den : array_like
        Denominator coefficients, ``den[0]`` must be nonzero (causality); they are
        normalised so that ``den[0] == 1``.
    dt : float
        Sample time in seconds.

    Examples
    --------
    >>> from ddff import DiscreteTF
    >>> g = DiscreteTF([0.0, 0.5], [1.0, -0.5], dt=20e-6)   # 0.5 z^-1 / (1 - 0.5 z^-1)
    >>> g.filter([1.0, 0.0, 0.0]).tolist()
    [0.0, 0.5, 0.25]
    """

    num: np.ndarray
    den: np.ndarray
    dt: float

    def __post_init__(self) -> None:
        num = _trim_trailing(as_coefficients("num", self.num).copy())
        den = _trim_trailing(as_coefficients("den", self.den).copy())
        if den[0] == 0.0:
            raise DDFFInputError(f"den[0] must be nonzero (a causal system), got den={den.tolist()}")
        dt = positive_float("dt", self.dt)
        num, den = num / den[0], den / den[0]
        num.flags.writeable = False
        den.flags.writeable = False
        object.__setattr__(self, "num", num)
        object.__setattr__(self, "den", den)
        object.__setattr__(self, "dt", dt)

    # ----------------------------------------------------------------- structure
    @property
    def order(self) -> int:
        """Number of states of a minimal-length realisation (max polynomial degree)."""
        return max(self.num.size, self.den.size) - 1

    @property
    def delay_samples(self) -> int:
        """Whole samples of delay: the number of leading zeros of ``num``."""
        nz = np.flatnonzero(self.num)
        return int(nz[0]) if nz.size else 0

    @property
    def is_fir(self) -> bool:
        """True when the denominator is 1."""
        return self.den.size == 1

    def poles(self) -> np.ndarray:
        """Poles in the z-plane (high-precision ones when built by :func:`exact_rational`)."""
        cached = self.__dict__.get("_poles_cache")
        if cached is not None:
            return cached
        return np.roots(self.den) if self.den.size > 1 else np.zeros(0, complex)

    def zeros(self) -> np.ndarray:
        """Zeros in the z-plane, delay zeros excluded (high-precision when cached)."""
        cached = self.__dict__.get("_zeros_cache")
        if cached is not None:
            return cached
        b = self.num[self.delay_samples :]
        return np.roots(b) if b.size > 1 else np.zeros(0, complex)

    def is_stable(self, *, margin: float = 0.0) -> bool:
        """True when every pole lies strictly inside ``|z| < 1 - margin``.

        A pole on that circle to round-off is not inside it (:func:`poles_on_circle`:
        the denominator with its coefficients perturbed by their round-off has a root
        on the circle there), whichever side the computed pole fell on.

        Parameters
        ----------
        margin : float, default 0.0
            Stability margin on the pole radius (dimensionless): 0 tests plain
            stability, a positive value demands poles at least ``margin`` inside the
            unit circle. A system without poles (FIR) is always stable.

        Returns
        -------
        bool
        """
        margin = finite_float("margin", margin)
        p = self.poles()
        if not p.size:
            return True
        radius = 1.0 - margin
        if not (radius > 0.0 and np.all(np.abs(p) < radius)):
            return False
        return not np.any(poles_on_circle(self.den, p, radius))

    def dcgain(self) -> float:
        """``H(z=1)``; ``inf`` for a pole at z = 1 (and a nonzero numerator there).

        ``num(1)`` and ``den(1)`` are sums of the coefficients; a sum within its round-off
        of 0 (:func:`ddff._checks.sum_roundoff`: ``[0.3, -0.1, -0.2]`` sums to 5.6e-17)
        is a zero, or a pole, at ``z = 1``: the gain is then 0 (not 5.6e-17), or
        ``inf`` (not 1e16), or nan for both.
        """
        n, d = float(np.sum(self.num)), float(np.sum(self.den))
        n_zero = side(n, 0.0, sum_roundoff(self.num)) == 0
        if side(d, 0.0, sum_roundoff(self.den)) == 0:
            return math.nan if n_zero else math.copysign(math.inf, n)
        return 0.0 if n_zero else n / d

    # ----------------------------------------------------------------- algebra
    def _compatible(self, other: DiscreteTF, op: str) -> None:
        if not isinstance(other, DiscreteTF):
            raise DDFFInputError(f"cannot {op} DiscreteTF and {type(other).__name__}")
        check_same_dt(("left operand", self.dt), ("right operand", other.dt))

    def __mul__(self, other: DiscreteTF | float) -> DiscreteTF:
        if isinstance(other, (int, float, np.floating, np.integer)):
            return DiscreteTF(self.num * float(other), self.den, self.dt)
        self._compatible(other, "multiply")
        return DiscreteTF(np.convolve(self.num, other.num), np.convolve(self.den, other.den), self.dt)

    __rmul__ = __mul__

    def __add__(self, other: DiscreteTF) -> DiscreteTF:
        self._compatible(other, "add")
        if self.den.size == other.den.size and np.array_equal(self.den, other.den):
            return DiscreteTF(_poly_add(self.num, other.num), self.den, self.dt)
        num = _poly_add(np.convolve(self.num, other.den), np.convolve(other.num, self.den))
        return DiscreteTF(num, np.convolve(self.den, other.den), self.dt)

    def __neg__(self) -> DiscreteTF:
        return DiscreteTF(-self.num, self.den, self.dt)

    def __sub__(self, other: DiscreteTF) -> DiscreteTF:
        return self + (-other)

    # ----------------------------------------------------------------- evaluation
    def freqresp(self, freq_hz: object) -> np.ndarray:
        """Complex frequency response ``H(e^{j 2 pi f dt})`` at ``freq_hz`` (Hz).

        Parameters
        ----------
        freq_hz : array_like
            Frequencies in Hz, any shape, finite (above Nyquist ``0.5 / dt`` the
            response repeats periodically).

        Returns
        -------
        ndarray of complex, same shape as ``freq_hz``
        """
        f = as_frequencies("freq_hz", freq_hz)
        w = np.exp(-2j * np.pi * f * self.dt)  # z^-1 on the unit circle
        return np.polyval(self.num[::-1], w) / np.polyval(self.den[::-1], w)

    def filter(self, x: object, *, name: str = "x", check: bool = True) -> np.ndarray:
        """Filter the signal ``x`` (zero initial state) through the system.

        ``x`` is one signal (1-D) or a stack of signals, filtered along the last axis.
        Stable systems are run as second-order sections (:func:`scipy.signal.sosfilt`),
        which keeps high-order closed loops accurate; systems with poles on or outside
        the unit circle (integrators, rigid body) are run on their exact coefficients
        with :func:`scipy.signal.lfilter`, so a double pole at z = 1 stays exactly there.

        Parameters
        ----------
        x : array_like, shape (..., n)
            Signal(s), one value per sample; finite.
        name : str
            Argument name used in error messages.
        check : bool, default True
            Check ``x`` (float, finite); ``False`` for a caller that already has (a
            float ndarray it checked): no second pass over the data.

        Returns
        -------
        ndarray, shape (..., n)
        """
        u = as_signals(name, x) if check else x
        return self._filter_unchecked(u)

    def _filter_unchecked(self, u: np.ndarray) -> np.ndarray:
        if u.ndim > 1 and (self.is_fir or self.order <= 2 or not self.is_stable()):
            rows = u.reshape(-1, u.shape[-1])
            return np.stack([self._filter_unchecked(row) for row in rows]).reshape(u.shape)
        if self.is_fir:
            return np.convolve(u, self.num)[: u.size]
        if self.order <= 2 or not self.is_stable():
            return signal.lfilter(self.num, self.den, u)
        d, n = self.delay_samples, u.shape[-1]
        out = np.empty(u.shape)  # the delay as a shift into the output, filtered there in place
        out[..., :d] = 0.0
        out[..., d:] = u[..., : n - d]
        sosfilt_inplace(self._sos(), out.reshape(-1, n))
        return out

    def _sos(self) -> np.ndarray:
        cached = self.__dict__.get("_sos_cache")
        if cached is None:  # built on first use
            gain = self.__dict__.get("_gain_cache")
            if gain is None:
                gain = self.num[self.delay_samples] / self.den[0]
            cached = zpk_sos(self.zeros(), self.poles(), gain)
            object.__setattr__(self, "_sos_cache", cached)
        return cached

    def impulse(self, n_samples: int) -> np.ndarray:
        """First ``n_samples`` samples of the impulse response.

        Parameters
        ----------
        n_samples : int
            Number of samples wanted (>= 1); the impulse is a unit sample at t = 0.

        Returns
        -------
        ndarray, shape (n_samples,)
            ``h[k]``, the response at time ``k * dt`` s.
        """
        e = np.zeros(integer("n_samples", n_samples, minimum=1))
        e[0] = 1.0
        return self._filter_unchecked(e)

    def ss(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Controllable canonical state space ``(A, B, C, D)`` on the coefficients as given.

        ``H = (b_0 + ... + b_n z^-n) / (1 + a_1 z^-1 + ... + a_n z^-n)``: ``D = b_0``, the
        first row of ``A`` is ``-a``, ``B = e_1``, ``C = b[1:] - a[1:] b_0`` (as
        :func:`scipy.signal.tf2ss`, without its rescaling of tiny leading coefficients,
        so structural zeros such as a double pole at z = 1 stay exact).

        Returns
        -------
        tuple of ndarray
            ``A`` (n, n), ``B`` (n, 1), ``C`` (1, n), ``D`` (1, 1) with ``n = order``.
        """
        n = self.order
        b = np.concatenate([self.num, np.zeros(n + 1 - self.num.size)])
        a = np.concatenate([self.den, np.zeros(n + 1 - self.den.size)])
        am = np.zeros((n, n))
        if n:
            am[0, :] = -a[1:]
            am[1:, :-1] = np.eye(n - 1)
        bm = np.zeros((n, 1))
        if n:
            bm[0, 0] = 1.0
        cm = (b[1:] - a[1:] * b[0]).reshape(1, n)
        return am, bm, cm, np.array([[b[0]]])

    # ----------------------------------------------------------------- interop
    def to_control(self) -> Any:
        """Return the equivalent :class:`control.TransferFunction` (``dt`` kept)."""
        import control

        n = max(self.num.size, self.den.size)
        num = np.concatenate([self.num, np.zeros(n - self.num.size)])
        den = np.concatenate([self.den, np.zeros(n - self.den.size)])
        return control.tf(num, den, self.dt)

    @classmethod
    def from_control(cls, sys: Any, *, dt: float | None = None, name: str = "sys") -> DiscreteTF:
        """Convert a discrete python-control ``TransferFunction``/``StateSpace``.

        See :func:`as_discrete_tf`.

        Parameters
        ----------
        sys : control.TransferFunction or control.StateSpace
            A discrete-time SISO system.
        dt : float, optional
            Expected sample time in s; a mismatch is a :class:`SampleTimeError`.
        name : str, default "sys"
            The argument's name in error messages.

        Returns
        -------
        DiscreteTF
        """
        return as_discrete_tf(sys, dt=dt, name=name)

    def __repr__(self) -> str:
        return f"DiscreteTF(num={self.num.tolist()}, den={self.den.tolist()}, dt={self.dt!r})"


def poles_on_circle(den: np.ndarray, poles: np.ndarray, radius: float = 1.0) -> np.ndarray:
    """Which of ``poles`` (roots of ``den(z^-1)``) lie on the circle ``|z| = radius`` to round-off.

    A computed pole on the circle comes out a few ulps inside or outside it (a double pole
    by ~sqrt(eps)); which side is the rounding's. The pole ``p`` is on the circle when the
    circle's point nearest to it, ``w = radius p / |p|``, is a root of ``den`` with its
    coefficients perturbed by their round-off, ``|dc_k| <= e |c_k|``. That holds exactly
    when (the pseudozero criterion: Mosier, *Root neighborhoods of a polynomial*, Math.
    Comp. 47, 1986)::

        |den(w)| <= e sum_k |c_k| |w|^-k

    whatever the pole's multiplicity. ``e`` is :data:`ddff._checks.ROUNDOFF` (the
    coefficients' own rounding, inputs perturbed by 1e-15) plus ``4 n eps``, the rounding
    of Horner's rule in complex arithmetic for degree ``n`` (Higham, *Accuracy and
    Stability of Numerical Algorithms*, sect. 5.1: ``gamma_2n`` per real part, doubled).

    Returns
    -------
    ndarray of bool, one per pole
    """
    c = np.trim_zeros(np.asarray(den, dtype=float), "b")
    p = np.asarray(poles, dtype=complex)
    n = c.size - 1
    if n < 1 or not radius > 0.0:
        return np.zeros(p.shape, dtype=bool)
    mag = np.abs(p)
    w = radius * np.where(mag > 0.0, p / np.where(mag > 0.0, mag, 1.0), 1.0)
    # den(w) = w^-n sum_k c_k w^(n-k): the common factor |w|^-n cancels from both sides
    value = np.abs(np.polyval(c.astype(complex), w))
    bound = (ROUNDOFF + 4.0 * n * EPS) * float(np.polyval(np.abs(c), radius))
    return value <= bound


def eigenvalues_on_circle(a: np.ndarray, eigenvalues: np.ndarray, radius: float = 1.0) -> np.ndarray:
    """Which ``eigenvalues`` of the matrix ``a`` lie on the circle ``|z| = radius`` to round-off.

    The eigenvalue solver (LAPACK's QR algorithm) is backward stable: its eigenvalues are
    exact for ``a + E``, ``|E| <= c n eps |a|``. An eigenvalue ``l`` is on the circle when
    the circle's point nearest to it, ``w = radius l / |l|``, is an eigenvalue of some
    such ``a + E``: when ``sigma_min(a - w I) <= e |a|_2`` (the pseudospectrum; Trefethen
    and Embree, *Spectra and Pseudospectra*, Thm. 2.1), with ``e =``
    :data:`ddff._checks.ROUNDOFF` ``+ 4 n eps``. A double eigenvalue at ``z = 1`` (a rigid
    body left open) is found within ~sqrt(eps) of it and judged on the circle.

    Returns
    -------
    ndarray of bool, one per eigenvalue
    """
    a = np.atleast_2d(np.asarray(a, dtype=float))
    lam = np.asarray(eigenvalues, dtype=complex)
    n = a.shape[0]
    if n == 0 or not radius > 0.0:
        return np.zeros(lam.shape, dtype=bool)
    norm = float(np.linalg.norm(a, 2))
    mag = np.abs(lam)
    w = radius * np.where(mag > 0.0, lam / np.where(mag > 0.0, mag, 1.0), 1.0)
    eye = np.eye(n)
    smin = np.array([np.linalg.svd(a - wi * eye, compute_uv=False)[-1] for wi in w.ravel()]).reshape(w.shape)
    return smin <= (ROUNDOFF + 4.0 * n * EPS) * max(norm, radius)


def exact_rational(
    num_products: Sequence[Sequence[np.ndarray]],
    den_products: Sequence[Sequence[np.ndarray]],
    dt: float,
) -> DiscreteTF:
    """Build ``sum prod num / sum prod den`` with exactly expanded coefficients.

    Each argument is a sum of products of coefficient arrays (powers of z^-1). The
    products are expanded exactly and the poles and zeros polished by Newton's method
    on the exact polynomial (see ``ddff._exact``), so the second-order sections used by
    :meth:`DiscreteTF.filter` are as accurate as the blocks' own coefficients allow.

    Parameters
    ----------
    num_products, den_products : sequence of sequence of array_like
        Numerator and denominator, each a sum of terms, each term a product of
        polynomials in z^-1 (ascending coefficients, ``c[k]`` multiplies ``z^-k``):
        ``[[a, b], [c]]`` stands for ``a*b + c``. The expanded denominator must have a
        nonzero constant coefficient (a causal system, no algebraic loop).
    dt : float
        Sample time in seconds, > 0.

    Returns
    -------
    DiscreteTF
        The expanded transfer function, with its high-precision poles, zeros and
        second-order sections cached.

    Raises
    ------
    DDFFInputError
        If the expanded denominator has ``den[0] == 0``.
    """
    num_exact = exact_poly(num_products)
    den_exact = exact_poly(den_products)
    zeros = None
    if len(num_products) == 1:
        # zeros of a product are the zeros of its factors: numpy.roots on each short,
        # exactly given factor is backward stable; no need to polish the expansion
        zeros = np.concatenate(
            [np.zeros(0, complex)] + [_factor_roots(np.asarray(f, dtype=float)) for f in num_products[0]]
        )
    return rational_from_exact(num_exact, den_exact, dt, zeros=zeros)


def rational_from_exact(
    num_exact: list, den_exact: list, dt: float, *, zeros: np.ndarray | None = None
) -> DiscreteTF:
    """A DiscreteTF from exactly expanded coefficients (``fractions.Fraction``), polished roots.

    Parameters
    ----------
    num_exact, den_exact : list of fractions.Fraction
        Coefficients of z^-k, k = 0, 1, ...; ``den_exact[0] != 0``.
    dt : float
        Sample time in seconds.
    zeros : ndarray, optional
        The zeros when already known (from the factors of a product); polished on
        ``num_exact`` otherwise.

    Returns
    -------
    DiscreteTF
        With its high-precision poles and zeros cached (its second-order sections are
        built from them on first use).
    """
    if not any(den_exact) or den_exact[0] == 0:
        raise DDFFInputError("the denominator has den[0] = 0 (not causal: an algebraic loop)")
    out = DiscreteTF(to_float(num_exact), to_float(den_exact), dt)
    delay = next((i for i, v in enumerate(num_exact) if v != 0), 0)
    if zeros is None:
        zeros = roots_z(num_exact[delay:]) if any(num_exact) else np.zeros(0, complex)
    poles = roots_z(den_exact)
    gain = float(num_exact[delay] / den_exact[0]) if any(num_exact) else 0.0
    object.__setattr__(out, "_poles_cache", poles)
    object.__setattr__(out, "_zeros_cache", zeros)
    object.__setattr__(out, "_gain_cache", gain)
    return out


def zpk_sos(zeros: np.ndarray, poles: np.ndarray, gain: float) -> np.ndarray:
    """Second-order sections of ``k prod(1 - z_i z^-1) / prod(1 - p_i z^-1)``, nearest pairing.

    The pairing of :func:`scipy.signal.zpk2sos` (``pairing="nearest"``): the pole closest
    to the unit circle, with its conjugate or the next such real pole, takes the zero
    nearest to it (with its conjugate, or the next nearest real zero); the sections are
    ordered so that those poles come last, and the gain goes into the first. Written
    here because scipy's was a large part of a design with a new ``rho0`` (the ratio is
    in ``benchmarks/README.md``); ``tests/test_systems.py`` holds its
    filtering equal to scipy's.

    Parameters
    ----------
    zeros, poles : array_like of complex
        Real values and exact conjugate pairs (as :func:`ddff._exact.roots_z` and
        ``numpy.roots`` of real coefficients give them); fewer zeros than poles or the
        reverse are padded with roots at ``z = 0``.
    gain : float
        ``k``.

    Returns
    -------
    ndarray, shape (n_sections, 6)
        Rows ``[b0, b1, b2, 1, a1, a2]``, as :func:`scipy.signal.sosfilt` takes them.
    """
    z_real, z_pair = _split_roots(np.asarray(zeros, dtype=complex))
    p_real, p_pair = _split_roots(np.asarray(poles, dtype=complex))
    n_z, n_p = len(z_real) + 2 * len(z_pair), len(p_real) + 2 * len(p_pair)
    n = max(n_z, n_p)
    n += n % 2
    z_real += [0.0] * (n - n_z)
    p_real += [0.0] * (n - n_p)
    if n == 0:
        return np.array([[float(gain), 0.0, 0.0, 1.0, 0.0, 0.0]])
    sections = []
    while p_real or p_pair:
        worst_r = min(range(len(p_real)), key=lambda i: abs(1.0 - abs(p_real[i])), default=None)
        worst_c = min(range(len(p_pair)), key=lambda i: abs(1.0 - abs(p_pair[i])), default=None)
        use_pair = worst_c is not None and (
            worst_r is None or abs(1.0 - abs(p_pair[worst_c])) < abs(1.0 - abs(p_real[worst_r]))
        )
        if use_pair:
            target: complex = p_pair.pop(worst_c)
            den = _pair_section(target)
        else:
            p1 = p_real.pop(worst_r)
            i2 = min(range(len(p_real)), key=lambda i: abs(1.0 - abs(p_real[i])))
            p2 = p_real.pop(i2)
            target, den = p1, [1.0, -(p1 + p2), p1 * p2]
        near_r = min(range(len(z_real)), key=lambda i: abs(z_real[i] - target), default=None)
        near_c = min(range(len(z_pair)), key=lambda i: abs(z_pair[i] - target), default=None)
        if near_c is not None and (near_r is None or abs(z_pair[near_c] - target) < abs(z_real[near_r] - target)):
            num = _pair_section(z_pair.pop(near_c))
        else:
            z1 = z_real.pop(near_r)
            z2 = z_real.pop(min(range(len(z_real)), key=lambda i: abs(z_real[i] - target)))
            num = [1.0, -(z1 + z2), z1 * z2]
        sections.append(num + den)
    sos = np.array(sections[::-1], dtype=float)
    sos[0, :3] *= gain
    return sos


def _split_roots(r: np.ndarray) -> tuple[list[float], list[complex]]:
    """Real roots and the upper halves of the conjugate pairs (lists, to be consumed)."""
    tol = 100.0 * np.finfo(float).eps * np.abs(r)
    real = np.abs(r.imag) <= tol
    upper = r[~real & (r.imag > 0)]
    if np.count_nonzero(~real) != 2 * upper.size:
        raise DDFFInputError("roots must be real or come in conjugate pairs")
    return [float(v) for v in r[real].real], [complex(v) for v in upper]


def _pair_section(c: complex) -> list[float]:
    """``[1, -2 Re c, |c|^2]``: the polynomial of ``c`` and its conjugate."""
    return [1.0, -2.0 * c.real, c.real * c.real + c.imag * c.imag]


def _factor_roots(c: np.ndarray) -> np.ndarray:
    return _factor_roots_cached(np.ascontiguousarray(c, dtype=float).tobytes())


@functools.lru_cache(maxsize=256)
def _factor_roots_cached(key: bytes) -> np.ndarray:
    """numpy.roots of one factor (cached: a sweep meets the same controller and model factors again)."""
    c = np.frombuffer(key, dtype=float)
    nz = np.flatnonzero(c)
    if nz.size == 0:
        return np.zeros(0, complex)
    c = c[nz[0] : nz[-1] + 1]
    out = np.roots(c).astype(complex) if c.size > 1 else np.zeros(0, complex)
    out.flags.writeable = False
    return out


def _poly_add(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    n = max(a.size, b.size)
    out = np.zeros(n)
    out[: a.size] += a
    out[: b.size] += b
    return out


def tustin_constant(freq_hz: float | None, dt: float, *, name: str = "prewarp") -> float:
    """The constant ``c`` of the Tustin map ``s = c (1 - z^-1) / (1 + z^-1)``.

    ``c = 2 / dt`` for plain Tustin (``freq_hz=None``); prewarped at ``f0``,
    ``c = w0 / tan(w0 dt / 2)`` with ``w0 = 2 pi f0``, so that a response at ``f0`` is
    mapped exactly: ``H_d(e^{j w0 dt}) = H(j w0)``.

    Parameters
    ----------
    freq_hz : float or None
        Prewarping frequency in Hz (below Nyquist), or None for plain Tustin.
    dt : float
        Sample time in seconds.
    name : str
        Argument name used in error messages.

    Examples
    --------
    >>> from ddff.systems import tustin_constant
    >>> round(tustin_constant(None, 20e-6), 6)              # plain Tustin: 2 / dt
    100000.0
    >>> round(tustin_constant(1000.0, 20e-6) / 1e5, 6)       # slightly below 2 / dt
    0.998684
    """
    dt = positive_float("dt", dt)
    if freq_hz is None:
        return 2.0 / dt
    f0 = positive_float(name, freq_hz)
    w = 2.0 * math.pi * f0
    if w * dt / 2.0 >= math.pi / 2.0:
        raise DDFFInputError(f"{name} must be below Nyquist {0.5 / dt:.6g} Hz, got {f0!r}")
    x = w * dt / 2.0
    # w / tan(x) = (2 / dt) (1 - x^2 / 3 - ...): below x = 1e-8 the limit 2 / dt is exact to
    # rounding, and tan(x) of a denormal x would underflow to 0
    return 2.0 / dt if x < 1e-8 else w / math.tan(x)


def check_same_dt(*named: tuple[str, float]) -> float:
    """Check that all ``(name, dt)`` pairs agree to 1e-9 relative; return the first dt.

    Parameters
    ----------
    *named : (str, float)
        One or more pairs of a name (for the message) and a sample time in seconds (> 0).

    Returns
    -------
    float
        The first sample time.

    Raises
    ------
    SampleTimeError
        If two sample times differ, or one is not a finite number > 0.
    DDFFInputError
        If no pair is given, or an argument is not a (name, dt) pair.
    """
    if not named:
        raise DDFFInputError("check_same_dt needs at least one (name, dt) pair, got none")
    for i, pair in enumerate(named):
        if not (isinstance(pair, tuple) and len(pair) == 2 and isinstance(pair[0], str)):
            raise DDFFInputError(f"check_same_dt argument {i} must be a (name, dt) pair, got {pair!r}")
        _sample_time(*pair)
    ref_name, ref = named[0]
    for name, dt in named[1:]:
        if not math.isclose(dt, ref, rel_tol=_DT_RTOL, abs_tol=0.0):
            raise SampleTimeError(
                f"{name} has sample time {dt!r} s but {ref_name} has {ref!r} s; "
                "all systems must share one sample time"
            )
    return ref


def _sample_time(name: str, dt: object) -> float:
    """``dt`` as a finite float > 0, or a SampleTimeError naming ``name``."""
    try:
        v = math.nan if isinstance(dt, (str, bytes, bool)) else float(dt)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        v = math.nan
    if not (math.isfinite(v) and v > 0.0):
        raise SampleTimeError(f"{name} must be a sample time in seconds (a finite number > 0), got {_short(dt)}")
    return v


def _short(x: object) -> str:
    text = repr(x)
    return text if len(text) <= 40 else text[:37] + "..."


def is_control_system(obj: object) -> bool:
    """True for a python-control ``TransferFunction``/``StateSpace`` (without importing control).

    Parameters
    ----------
    obj : object
        Anything.

    Returns
    -------
    bool
    """
    control = sys.modules.get("control")
    return control is not None and isinstance(obj, (control.TransferFunction, control.StateSpace))


def as_discrete_tf(sys: Any, *, dt: float | None = None, name: str = "sys") -> DiscreteTF:
    """Convert ``sys`` to a :class:`DiscreteTF`.

    Parameters
    ----------
    sys : DiscreteTF, DelayedSystem, control.TransferFunction or control.StateSpace
        A discrete-time SISO system. A :class:`DelayedSystem` converts to its full
        (delayed) transfer function.
    dt : float, optional
        Expected sample time in seconds; a mismatch is a :class:`SampleTimeError`.
    name : str
        Argument name used in error messages.

    Raises
    ------
    SampleTimeError
        If ``sys`` is continuous-time, has an unspecified sample time (``dt=True``) or
        a sample time different from ``dt``.
    DDFFInputError
        If ``sys`` is not SISO, not causal, or of an unsupported type.
    """
    if isinstance(sys, DelayedSystem):
        sys = sys.full
    if isinstance(sys, DiscreteTF):
        out = sys
    else:
        out = _from_control(sys, name)
    if dt is not None:
        check_same_dt(("the sample time dt", dt), (name, out.dt))
    return out


def _from_control(sys: Any, name: str) -> DiscreteTF:
    if not is_control_system(sys):  # also when python-control is not imported: then sys cannot be one
        raise DDFFInputError(
            f"{name} must be a ddff DiscreteTF/DelayedSystem or a discrete "
            f"control.TransferFunction/StateSpace, got {type(sys).__name__}"
        )
    try:
        import control
    except ImportError as exc:  # pragma: no cover - control is a hard dependency
        raise DDFFInputError(f"{name}: python-control is needed to convert {type(sys).__name__}") from exc
    if not isinstance(sys, (control.TransferFunction, control.StateSpace)):
        raise DDFFInputError(
            f"{name} must be a ddff DiscreteTF/DelayedSystem or a discrete "
            f"control.TransferFunction/StateSpace, got {type(sys).__name__}"
        )
    sys_dt = sys.dt
    if sys_dt is None or sys_dt is False or (not isinstance(sys_dt, bool) and sys_dt == 0):
        raise SampleTimeError(f"{name} is continuous-time (dt={sys_dt!r}); discretize it at Ts first")
    if sys_dt is True:
        raise SampleTimeError(f"{name} has an unspecified sample time (dt=True); give it dt=Ts in seconds")
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise DDFFInputError(f"{name} must be SISO, got {sys.noutputs} outputs x {sys.ninputs} inputs")
    from_ss = isinstance(sys, control.StateSpace)
    if from_ss:
        sys = control.ss2tf(sys)
    num = np.atleast_1d(np.asarray(sys.num[0][0], dtype=float))
    if from_ss and np.any(num):  # ss2tf leaves rounding (~1e-17 of the peak) where a coefficient is 0
        num = np.where(np.abs(num) < 1e-12 * np.max(np.abs(num)), 0.0, num)
    den = np.atleast_1d(np.asarray(sys.den[0][0], dtype=float))
    num = np.trim_zeros(num, "f") if np.any(num) else np.zeros(1)
    den = np.trim_zeros(den, "f")
    if den.size == 0:
        raise DDFFInputError(f"{name} has a zero denominator")
    if num.size > den.size:
        raise DDFFInputError(
            f"{name} is improper (numerator degree {num.size - 1} > denominator degree "
            f"{den.size - 1}); a causal system is needed"
        )
    # positive powers of z, degree n: multiply by z^-n -> coefficients of z^-k
    b = np.concatenate([np.zeros(den.size - num.size), num])
    return DiscreteTF(b, den, float(sys_dt))


@dataclass(frozen=True, eq=False)
class DelayedSystem:
    """A discrete model with its dead time kept as a separate factor.

    ``full = delay_free * dead_time`` is the model with dead time (the paper's
    ``P~(z)``), ``delay_free`` the model without it (``P~'(z)``).

    Parameters
    ----------
    delay_free : DiscreteTF
        The rational part ``P~'(z)``.
    dead_time : DiscreteTF
        The dead-time approximant: ``z^-d`` times an all-pass (Thiran) or a Padé
        section, with unit DC gain.
    dead_time_s : float
        The continuous dead time this approximant stands for, in seconds (for reports).
    """

    delay_free: DiscreteTF
    dead_time: DiscreteTF
    dead_time_s: float = math.nan

    def __post_init__(self) -> None:
        for field in ("delay_free", "dead_time"):
            if not isinstance(getattr(self, field), DiscreteTF):
                raise DDFFInputError(
                    f"{field} must be a DiscreteTF, got {type(getattr(self, field)).__name__}"
                )
        check_same_dt(("delay_free", self.delay_free.dt), ("dead_time", self.dead_time.dt))
        g = self.dead_time.dcgain()
        if not math.isclose(g, 1.0, rel_tol=1e-9):
            raise DDFFInputError(f"dead_time must have unit DC gain, got {g!r}")

    @property
    def dt(self) -> float:
        """Sample time in seconds."""
        return self.delay_free.dt

    @property
    def full(self) -> DiscreteTF:
        """The model with its dead time, ``P~(z) = P~'(z) * dead_time(z)``."""
        cached = self.__dict__.get("_full")
        if cached is None:
            cached = self.delay_free * self.dead_time
            object.__setattr__(self, "_full", cached)
        return cached

    def freqresp(self, freq_hz: object) -> np.ndarray:
        """Frequency response of the full (delayed) model.

        Parameters
        ----------
        freq_hz : array_like
            Frequencies in Hz, any shape, finite.

        Returns
        -------
        ndarray of complex, same shape as ``freq_hz``
            ``delay_free(f) * dead_time(f)``.
        """
        return self.delay_free.freqresp(freq_hz) * self.dead_time.freqresp(freq_hz)

    def filter(self, x: object, *, name: str = "x") -> np.ndarray:
        """Filter through the full (delayed) model, zero initial state.

        Parameters
        ----------
        x : array_like, shape (..., n)
            Signal(s), one value per sample along the last axis; finite.
        name : str, default "x"
            Argument name used in error messages.

        Returns
        -------
        ndarray, shape (..., n)

        See Also
        --------
        DiscreteTF.filter
        """
        return self.full.filter(x, name=name)

    def to_control(self) -> Any:
        """The full model as a :class:`control.TransferFunction`."""
        return self.full.to_control()


def split_dead_time(model: DiscreteTF, model_delay_free: DiscreteTF, *, rtol: float = 1e-8) -> DelayedSystem:
    """Recover the dead-time factor ``model / model_delay_free`` as a DelayedSystem.

    The design needs the factor exactly (a double pole at z = 1 must cancel exactly,
    not numerically), so it is obtained by polynomial division, and a remainder larger
    than ``rtol`` means the two models do not share their rational part.

    Parameters
    ----------
    model : DiscreteTF or discrete python-control system
        The model with dead time, ``P~(z)``.
    model_delay_free : DiscreteTF or discrete python-control system
        The same model without dead time, ``P~'(z)``; same sample time as ``model``.
    rtol : float, default 1e-8
        Largest remainder of each polynomial division accepted, relative to the
        largest coefficient of the dividend (dimensionless).

    Returns
    -------
    DelayedSystem
        ``DelayedSystem(model_delay_free, dead)`` with ``dead = model / model_delay_free``
        rescaled to unit DC gain exactly; its ``dead_time_s`` is left NaN.

    Raises
    ------
    DDFFInputError
        If the division leaves a remainder (the models do not match) or the quotient
        is not a pure dead time (DC gain off 1 by more than 1e-6 relative).
    SampleTimeError
        If the two models have different sample times.
    """
    model = as_discrete_tf(model, name="model")
    model_delay_free = as_discrete_tf(model_delay_free, name="model_delay_free")
    check_same_dt(("model", model.dt), ("model_delay_free", model_delay_free.dt))
    den_d = _exact_divide(model.den, model_delay_free.den, rtol)
    num_d = _exact_divide(model.num, model_delay_free.num, rtol)
    if den_d is None or num_d is None:
        raise DDFFInputError(
            "model and model_delay_free are inconsistent: model must equal "
            "model_delay_free times a dead-time factor (same poles and zeros plus the "
            f"delay), but the polynomial division leaves a remainder above {rtol:g} of the coefficients"
        )
    dead = DiscreteTF(num_d, den_d, model.dt)
    g = dead.dcgain()
    if not math.isclose(g, 1.0, rel_tol=max(1e-6, 10.0 * rtol)):
        raise DDFFInputError(
            f"model / model_delay_free must be a pure dead time (unit DC gain), got gain {g:.6g}"
        )
    # renormalise the tiny gain error away so DelayedSystem's exact check holds
    dead = DiscreteTF(dead.num / g, dead.den, model.dt)
    return DelayedSystem(model_delay_free, dead)


def _exact_divide(a: np.ndarray, b: np.ndarray, rtol: float) -> np.ndarray | None:
    """Quotient q with a = b*q in powers of z^-1, or None when the remainder is large."""
    # strip common leading zeros (delays) of b from a
    db = int(np.flatnonzero(b)[0]) if np.any(b) else 0
    da = int(np.flatnonzero(a)[0]) if np.any(a) else 0
    if not np.any(b) or da < db:
        return None
    a2, b2 = a[db:], b[db:]
    if a2.size < b2.size:
        return None
    # long division in ascending powers (power series), exact when b divides a
    nq = a2.size - b2.size + 1
    q = np.zeros(nq)
    rem = a2.astype(float).copy()
    for k in range(nq):
        q[k] = rem[k] / b2[0]
        rem[k : k + b2.size] -= q[k] * b2
    scale = max(np.max(np.abs(a2)), 1e-300)
    if np.max(np.abs(rem)) > rtol * scale:
        return None
    return q


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
