"""Feedback controller C(z): PID with filtered derivative and second-order IIR filters.

The paper's C(z) (Sect. II-C) is a PID in series with two second-order IIR filters
that stabilise the two vibration modes; optional low-pass filters (:class:`LowPass`)
may follow. Every block is designed in continuous time and discretized by Tustin with
prewarping at its own characteristic frequency, so a notch at 2925 Hz really notches
2925 Hz at 50 kHz sampling, with exactly its design depth.

The margins of a loop closed with C(z) are :func:`ddff.margins.loop_margins` (also
importable from here, as in ddff 0.1); its closed-loop poles are
:func:`ddff.closedloop.closed_loop_poles`.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import closedloop
from ._checks import (
    as_frequencies,
    checked_api,
    checked_call,
    integer,
    nonnegative_float,
    positive_float,
    sequence_of,
)
from ._compat import renamed_function, warn_renamed
from ._lazy import signal
from .errors import DDFFInputError
from .margins import LoopMargins, loop_margins
from .paper import DEFAULT_NOTCHES, DEFAULT_PID, DEFAULT_PID_PREWARP_HZ, SAMPLE_TIME_S
from .plant import check_dt
from .systems import DiscreteTF, tustin_constant

__all__ = [
    "PID",
    "Notch",
    "LowPass",
    "FeedbackDesign",
    "LoopMargins",
    "pid_tf",
    "notch_tf",
    "lowpass_tf",
    "default_feedback",
    "loop_margins",
    # deprecated aliases (removed in ddff 0.3)
    "pid_filter",
    "notch_filter",
    "closed_loop_poles",
]


def _tustin(
    num_s: np.ndarray, den_s: np.ndarray, dt: float, prewarp_hz: float | None, name: str = "prewarp_hz"
) -> DiscreteTF:
    """Tustin discretization of a continuous rational function, optionally prewarped.

    The map is ``s = c (1 - z^-1)/(1 + z^-1)`` with ``c`` of
    :func:`ddff.systems.tustin_constant` (``2 / dt``, or ``w0 / tan(w0 dt / 2)``
    prewarped at ``f0``, so that ``H_d(e^{j w0 dt}) = H(j w0)`` exactly).
    """
    fs = tustin_constant(prewarp_hz, dt, name=name) / 2.0  # bilinear with fs' = c / 2
    # an extreme gain or corner overflows: no numpy warnings, the result is checked below
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        bz, az = signal.bilinear(num_s, den_s, fs=fs)
    return DiscreteTF(bz, az, dt)


def _finite_block(what: str, dt: float, make: Any) -> DiscreteTF:
    """``make()``, a discretized block, or a DDFFInputError naming the block's parameters
    (``what``) when they give non-finite coefficients (an overflowing gain or corner)."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"), warnings.catch_warnings():
        # scipy's "badly conditioned filter coefficients": a leading coefficient lost to
        # rounding against the others, from a corner frequency far below the sample rate
        warnings.simplefilter("error", signal.BadCoefficients)
        try:
            g = make()
        except DDFFInputError as exc:
            if "must be finite" not in str(exc):  # DiscreteTF refusing an inf or NaN coefficient
                raise
            g = None
        except (signal.BadCoefficients, ArithmeticError, AttributeError, ValueError):
            g = None  # a polynomial that underflowed to zero (scipy fails on it), or lost to rounding
    if g is None or not (np.all(np.isfinite(g.num)) and np.all(np.isfinite(g.den))):
        raise DDFFInputError(
            f"{what} gives a controller with non-finite or degenerate coefficients at dt = {dt!r} s: a gain or a "
            "corner frequency far out of range (check the units: V per position unit, Hz)"
        )
    return g


@dataclass(frozen=True)
class PID:
    """PID with filtered derivative, ``kp (1 + w_i/s + (s/w_d) / (1 + s/w_f))``.

    Parameters
    ----------
    kp : float
        Proportional gain in V/rad (> 0).
    integral_hz : float
        Integral corner ``w_i / 2 pi`` in Hz (0 disables the integrator).
    derivative_hz : float
        Derivative corner ``w_d / 2 pi`` in Hz (where the D term equals the P term).
    derivative_filter_hz : float
        First-order derivative filter corner ``w_f / 2 pi`` in Hz.

    Raises
    ------
    DDFFInputError
        A gain or corner that is not a finite positive number (``integral_hz`` may be 0).

    Examples
    --------
    >>> from ddff.feedback import PID, pid_tf
    >>> pid = PID(5000.0, 100.0, 250.0, 3000.0)
    >>> c = pid_tf(pid, 20e-6, prewarp_hz=1000.0)
    >>> ratio = c.freqresp(1000.0) / pid.freqresp(1000.0)  # exact at 1 kHz
    >>> c.order, bool(abs(ratio - 1.0) < 1e-12)
    (2, True)
    """

    kp: float
    integral_hz: float
    derivative_hz: float
    derivative_filter_hz: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", positive_float("kp", self.kp))
        object.__setattr__(self, "integral_hz", nonnegative_float("integral_hz", self.integral_hz))
        object.__setattr__(self, "derivative_hz", positive_float("derivative_hz", self.derivative_hz))
        object.__setattr__(
            self, "derivative_filter_hz", positive_float("derivative_filter_hz", self.derivative_filter_hz)
        )

    def continuous(self) -> tuple[np.ndarray, np.ndarray]:
        """Numerator and denominator in s (descending powers).

        Returns
        -------
        (ndarray, ndarray)
        """
        wi = 2 * math.pi * self.integral_hz
        wd = 2 * math.pi * self.derivative_hz
        wf = 2 * math.pi * self.derivative_filter_hz
        # kp [ s(1+s/wf) + wi(1+s/wf) + s^2/wd ] / [ s (1+s/wf) ]
        with np.errstate(over="ignore", invalid="ignore"):  # extremes: pid_tf refuses the result
            num = self.kp * np.array([1 / wf + 1 / wd, 1 + wi / wf, wi])
        den = np.array([1 / wf, 1.0, 0.0])
        if wi == 0.0:
            num, den = num[:-1], den[:-1]
        return num, den

    def freqresp(self, freq_hz: object) -> np.ndarray:
        """Frequency response ``C(j 2 pi f)`` of this (continuous) PID.

        Parameters
        ----------
        freq_hz : float or array_like
            Frequencies in Hz (finite; 0 is infinite with the integrator).

        Returns
        -------
        ndarray of complex
            Same shape as ``freq_hz``.
        """
        num, den = self.continuous()
        s = 2j * np.pi * as_frequencies("freq_hz", freq_hz)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.polyval(num, s) / np.polyval(den, s)

    def freqresp_continuous(self, freq_hz: object) -> np.ndarray:
        """Deprecated alias of :meth:`freqresp` (removed in ddff 0.3).

        Parameters
        ----------
        freq_hz : float or array_like
            Frequencies in Hz.
        """
        warn_renamed("PID.freqresp_continuous()", "PID.freqresp()")
        return self.freqresp(freq_hz)


@dataclass(frozen=True)
class Notch:
    """Second-order IIR notch ``(s^2 + 2 d z w s + w^2) / (s^2 + 2 z w s + w^2)``.

    Parameters
    ----------
    freq_hz : float
        Notch centre in Hz.
    depth_db : float
        Attenuation at the centre in dB (> 0); the zero damping is ``z * 10^(-depth/20)``,
        so ``|N(j w)| = 10^(-depth/20)`` exactly at the centre.
    width_hz : float
        Width ``2 z f`` of the pole pair in Hz (the -3 dB width of a deep notch).

    Raises
    ------
    DDFFInputError
        A value that is not a finite positive number.

    Examples
    --------
    >>> from ddff.feedback import Notch, notch_tf
    >>> n = notch_tf(Notch(2925.0, 20.0, 800.0), 20e-6)
    >>> round(float(20 * np.log10(abs(n.freqresp(2925.0)))), 9)
    -20.0
    """

    freq_hz: float
    depth_db: float
    width_hz: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "freq_hz", positive_float("freq_hz", self.freq_hz))
        object.__setattr__(self, "depth_db", positive_float("depth_db", self.depth_db))
        object.__setattr__(self, "width_hz", positive_float("width_hz", self.width_hz))

    def continuous(self) -> tuple[np.ndarray, np.ndarray]:
        """Numerator and denominator in s (descending powers).

        Returns
        -------
        (ndarray, ndarray)
        """
        w = 2 * math.pi * self.freq_hz
        zp = self.width_hz / (2 * self.freq_hz)
        zz = zp * 10 ** (-self.depth_db / 20)
        return np.array([1.0, 2 * zz * w, w * w]), np.array([1.0, 2 * zp * w, w * w])


@dataclass(frozen=True)
class LowPass:
    """Low-pass filter of order 1, ``1 / (1 + s/w)``, or 2, ``w^2 / (s^2 + 2 d w s + w^2)``.

    ``w = 2 pi freq_hz``; the DC gain is 1.

    Parameters
    ----------
    freq_hz : float
        Corner frequency ``w / 2 pi`` in Hz (> 0).
    order : int
        1 or 2 (default 2).
    damping : float
        Damping ratio ``d`` of the second-order pole pair (> 0; default ``1/sqrt(2)``,
        Butterworth: ``|H(j w)| = 1/sqrt(2)``). Ignored for ``order=1``, but still
        validated.

    Raises
    ------
    DDFFInputError
        A ``freq_hz`` or ``damping`` that is not a finite positive number, an ``order``
        other than 1 or 2.

    Examples
    --------
    >>> from ddff.feedback import LowPass, lowpass_tf
    >>> h = lowpass_tf(LowPass(5000.0), 20e-6)    # 2nd-order Butterworth at 5 kHz
    >>> round(float(abs(h.freqresp(5000.0))) ** 2, 12), h.dcgain()
    (0.5, 1.0)
    """

    freq_hz: float
    order: int = 2
    damping: float = math.sqrt(0.5)

    def __post_init__(self) -> None:
        object.__setattr__(self, "freq_hz", positive_float("freq_hz", self.freq_hz))
        order = integer("order", self.order)
        if order not in (1, 2):
            raise DDFFInputError(f"order must be 1 or 2, got {order}")
        object.__setattr__(self, "order", order)
        object.__setattr__(self, "damping", positive_float("damping", self.damping))

    def continuous(self) -> tuple[np.ndarray, np.ndarray]:
        """Numerator and denominator in s (descending powers).

        Returns
        -------
        (ndarray, ndarray)
        """
        w = 2 * math.pi * self.freq_hz
        if self.order == 1:
            return np.array([w]), np.array([1.0, w])
        return np.array([w * w]), np.array([1.0, 2 * self.damping * w, w * w])


@checked_call  # before pid_filter (below) wraps it
def pid_tf(pid: PID, dt: float, *, prewarp_hz: float | None = None) -> DiscreteTF:
    """The discrete PID: Tustin's map of a :class:`PID`, prewarped at ``prewarp_hz`` if given.

    Parameters
    ----------
    pid : PID
        The continuous PID.
    dt : float
        Sample time in seconds.
    prewarp_hz : float, optional
        Frequency in Hz (below Nyquist) at which the discrete response equals the
        continuous one exactly; None: plain Tustin.

    Returns
    -------
    DiscreteTF

    Raises
    ------
    DDFFInputError
        ``pid`` not a PID, a bad ``dt``, or ``prewarp_hz`` at or above Nyquist.
    """
    if not isinstance(pid, PID):
        raise DDFFInputError(f"pid must be a PID, got {type(pid).__name__}")
    dt = check_dt(dt)
    what = (
        f"PID kp = {pid.kp!r}, integral_hz = {pid.integral_hz!r}, derivative_hz = {pid.derivative_hz!r}, "
        f"derivative_filter_hz = {pid.derivative_filter_hz!r}"
    )
    return _finite_block(what, dt, lambda: _tustin(*pid.continuous(), dt, prewarp_hz))


@checked_call  # before notch_filter (below) wraps it
def notch_tf(notch: Notch, dt: float) -> DiscreteTF:
    """The discrete notch: Tustin's map of a :class:`Notch`, prewarped at its centre.

    Parameters
    ----------
    notch : Notch
        The continuous notch.
    dt : float
        Sample time in seconds; the centre must lie below Nyquist.

    Returns
    -------
    DiscreteTF
        Exactly the design depth at the centre frequency.

    Raises
    ------
    DDFFInputError
        ``notch`` not a Notch, a bad ``dt``, or a centre at or above Nyquist.
    """
    if not isinstance(notch, Notch):
        raise DDFFInputError(f"notch must be a Notch, got {type(notch).__name__}")
    dt = check_dt(dt)
    what = f"notch freq_hz = {notch.freq_hz!r}, depth_db = {notch.depth_db!r}, width_hz = {notch.width_hz!r}"
    return _finite_block(what, dt, lambda: _tustin(*notch.continuous(), dt, notch.freq_hz, name="notch freq_hz"))


def lowpass_tf(lowpass: LowPass, dt: float) -> DiscreteTF:
    """The discrete low-pass: Tustin's map of a :class:`LowPass`, prewarped at its corner.

    Parameters
    ----------
    lowpass : LowPass
        The continuous low-pass.
    dt : float
        Sample time in seconds; the corner must lie below Nyquist.

    Returns
    -------
    DiscreteTF
        The continuous response exactly at the corner frequency, and DC gain 1 exactly
        (the numerator is rescaled so that ``sum(num) == sum(den)`` to rounding: Tustin
        maps s = 0 to z = 1, but for a corner far below Nyquist the coefficients alone
        lose up to 1e-8 of the DC gain to cancellation).

    Raises
    ------
    DDFFInputError
        ``lowpass`` not a LowPass, a bad ``dt``, or a corner at or above Nyquist.
    """
    if not isinstance(lowpass, LowPass):
        raise DDFFInputError(f"lowpass must be a LowPass, got {type(lowpass).__name__}")
    dt = check_dt(dt)
    what = f"low-pass freq_hz = {lowpass.freq_hz!r}, order = {lowpass.order}, damping = {lowpass.damping!r}"

    def make() -> DiscreteTF:
        h = _tustin(*lowpass.continuous(), dt, lowpass.freq_hz, name="lowpass freq_hz")
        return DiscreteTF(h.num * (np.sum(h.den) / np.sum(h.num)), h.den, dt)

    return _finite_block(what, dt, make)


pid_filter = renamed_function("ddff.feedback.pid_filter", pid_tf, "ddff.feedback.pid_tf")
notch_filter = renamed_function("ddff.feedback.notch_filter", notch_tf, "ddff.feedback.notch_tf")


def _default_pid() -> PID:
    return PID(**DEFAULT_PID)


def _default_notches() -> tuple[Notch, ...]:
    return tuple(Notch(**n) for n in DEFAULT_NOTCHES)


@dataclass(frozen=True)
class FeedbackDesign:
    """PID in series with second-order IIR filters, the paper's C(z) (Sect. II-C).

    Optionally followed by low-pass filters (``lowpasses``; none by default).

    The defaults (:data:`ddff.paper.DEFAULT_PID`, :data:`ddff.paper.DEFAULT_NOTCHES`,
    :data:`ddff.paper.DEFAULT_PID_PREWARP_HZ`) come from a random search over the eight
    parameters maximising the crossover under phase margin >= 35 deg and gain margin
    >= 7 dB, then rounded; ``docs/feedback.md`` has their margins on the design model
    and on the digital twin, which the examples below compute.

    Parameters
    ----------
    pid : PID
        Default ``PID(**DEFAULT_PID)``: 5000 V/rad, 100 Hz, 250 Hz, 3000 Hz.
    notches : tuple of Notch
        Default one per mode of Table II, ``DEFAULT_NOTCHES``: 2925 Hz / 20 dB /
        800 Hz and 6053 Hz / 20 dB / 800 Hz.
    prewarp_hz : float or None
        Prewarping frequency of the PID (default ``DEFAULT_PID_PREWARP_HZ``, 1000 Hz,
        near the crossover).
    lowpasses : tuple of LowPass
        Low-pass filters in series after the notches (default none), each discretized
        by :func:`lowpass_tf`.

    Raises
    ------
    DDFFInputError
        A ``pid`` that is not a PID, a notch that is not a Notch, a low-pass that is not
        a LowPass, a bad ``prewarp_hz``.

    Examples
    --------
    The default design on the Table II model (dead time ``z^-1`` x Thiran) and on the
    digital twin:

    >>> from ddff import ModalPlant
    >>> from ddff.feedback import FeedbackDesign
    >>> from ddff.margins import loop_margins
    >>> from ddff.twin import GalvoTwin
    >>> c = FeedbackDesign().discretize(20e-6)
    >>> print(loop_margins(ModalPlant().discretize(20e-6), c))  # doctest: +NORMALIZE_WHITESPACE
    closed loop stable; crossover 958 Hz, phase margin 41.6 deg, gain margin 7.8 dB at 4082 Hz,
    sensitivity peak 5.1 dB at 1436 Hz
    >>> print(loop_margins(GalvoTwin(), c))  # doctest: +NORMALIZE_WHITESPACE
    closed loop stable; crossover 944 Hz, phase margin 38.3 deg, gain margin 7.5 dB at 3735 Hz,
    sensitivity peak 5.9 dB at 1371 Hz
    """

    pid: PID = field(default_factory=_default_pid)
    notches: tuple[Notch, ...] = field(default_factory=_default_notches)
    prewarp_hz: float | None = DEFAULT_PID_PREWARP_HZ
    lowpasses: tuple[LowPass, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.pid, PID):
            raise DDFFInputError(f"pid must be a PID, got {type(self.pid).__name__}")
        object.__setattr__(self, "notches", sequence_of("notches", self.notches, Notch))
        object.__setattr__(self, "lowpasses", sequence_of("lowpasses", self.lowpasses, LowPass))
        if self.prewarp_hz is not None:
            object.__setattr__(self, "prewarp_hz", positive_float("prewarp_hz", self.prewarp_hz))

    def blocks(self, dt: float) -> tuple[DiscreteTF, ...]:
        """The discrete blocks in series: the PID, then each notch, then each low-pass.

        Parameters
        ----------
        dt : float
            Sample time in seconds.

        Returns
        -------
        tuple of DiscreteTF
        """
        return (
            (pid_tf(self.pid, dt, prewarp_hz=self.prewarp_hz),)
            + tuple(notch_tf(n, dt) for n in self.notches)
            + tuple(lowpass_tf(lp, dt) for lp in self.lowpasses)
        )

    def discretize(self, dt: float) -> DiscreteTF:
        """C(z) at sample time ``dt`` as one transfer function (the blocks' product).

        Parameters
        ----------
        dt : float
            Sample time in seconds.

        Returns
        -------
        DiscreteTF
            Shared between calls with equal arguments (it is immutable): a design is
            discretized once per process, not once per use.
        """
        return _discretize_cached(self, check_dt(dt))


@functools.lru_cache(maxsize=64)
def _discretize_cached(design: FeedbackDesign, dt: float) -> DiscreteTF:
    blocks = design.blocks(dt)
    c = blocks[0]
    for b in blocks[1:]:
        c = c * b
    return c


def default_feedback(dt: float = SAMPLE_TIME_S) -> DiscreteTF:
    """The default C(z) for the Table II galvano scanner (see :class:`FeedbackDesign`).

    Parameters
    ----------
    dt : float
        Sample time in seconds (default the paper's 20 us).

    Returns
    -------
    DiscreteTF
    """
    return FeedbackDesign().discretize(dt)


def closed_loop_poles(controller: Any, plant: Any) -> np.ndarray:
    """Deprecated: :func:`ddff.closedloop.closed_loop_poles` with the plant first (removed in ddff 0.3).

    The characteristic polynomial ``A_c A_p + B_c B_p`` is symmetric in C and P, so the
    poles are those of ``closed_loop_poles(plant, controller)``.

    Parameters
    ----------
    controller : DiscreteTF
        C(z).
    plant : DiscreteTF, DelayedSystem, SampledPlant or discrete python-control system
        P(z).
    """
    warn_renamed(
        "ddff.feedback.closed_loop_poles(controller, plant)",
        "ddff.closedloop.closed_loop_poles(plant, controller)",
        stacklevel=4,  # warn_renamed, this function, its argument check (checked_api), the caller
    )
    return closedloop.closed_loop_poles(plant, controller)


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
