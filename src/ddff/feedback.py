"""Feedback controller C(z): PID with filtered derivative and second-order IIR filters.

The paper's C(z) (Sect. II-C) is a PID in series with two second-order IIR filters
that stabilise the two vibration modes. Every block is designed in continuous time
and discretized by Tustin with prewarping at its own characteristic frequency, so a
notch at 2925 Hz really notches 2925 Hz at 50 kHz sampling.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from ._checks import positive_float
from .errors import DDFFInputError
from .systems import DelayedSystem, DiscreteTF, as_discrete_tf

__all__ = [
    "PID",
    "Notch",
    "FeedbackDesign",
    "LoopMargins",
    "pid_filter",
    "notch_filter",
    "default_feedback",
    "loop_margins",
]


def _tustin(num_s: np.ndarray, den_s: np.ndarray, dt: float, prewarp_hz: float | None) -> DiscreteTF:
    """Tustin discretization of a continuous rational function, optionally prewarped."""
    fs = 1.0 / dt
    if prewarp_hz is not None:
        w = 2.0 * math.pi * prewarp_hz
        if w * dt / 2.0 >= math.pi / 2.0:
            raise DDFFInputError(f"prewarp frequency {prewarp_hz} Hz must be below Nyquist {fs / 2} Hz")
        # s = c (z-1)/(z+1) with c = w / tan(w dt / 2) == bilinear with fs' = c / 2
        fs = w / math.tan(w * dt / 2.0) / 2.0
    bz, az = signal.bilinear(num_s, den_s, fs=fs)
    return DiscreteTF(bz, az, dt)


@dataclass(frozen=True)
class PID:
    """PID with filtered derivative, ``kp (1 + w_i/s + (s/w_d) / (1 + s/w_f))``.

    Parameters
    ----------
    kp : float
        Proportional gain in V/rad.
    integral_hz : float
        Integral corner ``w_i / 2 pi`` in Hz (0 disables the integrator).
    derivative_hz : float
        Derivative corner ``w_d / 2 pi`` in Hz (where the D term equals the P term).
    derivative_filter_hz : float
        First-order derivative filter corner ``w_f / 2 pi`` in Hz.
    """

    kp: float
    integral_hz: float
    derivative_hz: float
    derivative_filter_hz: float

    def __post_init__(self) -> None:
        positive_float("kp", self.kp)
        if self.integral_hz < 0:
            raise DDFFInputError(f"integral_hz must be >= 0, got {self.integral_hz}")
        positive_float("derivative_hz", self.derivative_hz)
        positive_float("derivative_filter_hz", self.derivative_filter_hz)

    def continuous(self) -> tuple[np.ndarray, np.ndarray]:
        """Numerator and denominator in s (descending powers)."""
        wi = 2 * math.pi * self.integral_hz
        wd = 2 * math.pi * self.derivative_hz
        wf = 2 * math.pi * self.derivative_filter_hz
        # kp [ s(1+s/wf) + wi(1+s/wf) + s^2/wd ] / [ s (1+s/wf) ]
        num = self.kp * np.array([1 / wf + 1 / wd, 1 + wi / wf, wi])
        den = np.array([1 / wf, 1.0, 0.0])
        if wi == 0.0:
            num, den = num[:-1], den[:-1]
        return num, den


@dataclass(frozen=True)
class Notch:
    """Second-order IIR notch ``(s^2 + 2 d z w s + w^2) / (s^2 + 2 z w s + w^2)``.

    Parameters
    ----------
    freq_hz : float
        Notch centre in Hz.
    depth_db : float
        Attenuation at the centre in dB (> 0); the zero damping is ``z * 10^(-depth/20)``.
    width_hz : float
        -3 dB-style width ``2 z f`` of the pole pair in Hz.
    """

    freq_hz: float
    depth_db: float
    width_hz: float

    def __post_init__(self) -> None:
        positive_float("freq_hz", self.freq_hz)
        positive_float("depth_db", self.depth_db)
        positive_float("width_hz", self.width_hz)

    def continuous(self) -> tuple[np.ndarray, np.ndarray]:
        """Numerator and denominator in s (descending powers)."""
        w = 2 * math.pi * self.freq_hz
        zp = self.width_hz / (2 * self.freq_hz)
        zz = zp * 10 ** (-self.depth_db / 20)
        return np.array([1.0, 2 * zz * w, w * w]), np.array([1.0, 2 * zp * w, w * w])


def pid_filter(pid: PID, dt: float, *, prewarp_hz: float | None = None) -> DiscreteTF:
    """Discretize a :class:`PID` by Tustin (prewarped at ``prewarp_hz`` if given)."""
    num, den = pid.continuous()
    return _tustin(num, den, positive_float("dt", dt), prewarp_hz)


def notch_filter(notch: Notch, dt: float) -> DiscreteTF:
    """Discretize a :class:`Notch` by Tustin prewarped at its centre frequency."""
    num, den = notch.continuous()
    return _tustin(num, den, positive_float("dt", dt), notch.freq_hz)


@dataclass(frozen=True)
class FeedbackDesign:
    """PID in series with second-order IIR filters, the paper's C(z) (Sect. II-C).

    The defaults (found by a random search over the eight parameters maximising the
    crossover under phase margin >= 35 deg, gain margin >= 7 dB, then rounded) give, on
    the Table II model with its Thiran dead time at 20 us: crossover 958 Hz, phase
    margin 41.7 deg, gain margin 7.8 dB at 4119 Hz, sensitivity peak 5.1 dB at 1436 Hz
    (``ddff.loop_margins(ddff.default_feedback(), ddff.ModalPlant().discretize(20e-6))``).
    """

    pid: PID = field(default_factory=lambda: PID(5000.0, 100.0, 250.0, 3000.0))
    notches: tuple[Notch, ...] = field(
        default_factory=lambda: (Notch(2925.0, 20.0, 800.0), Notch(6053.0, 20.0, 800.0))
    )
    prewarp_hz: float | None = 1000.0

    def discretize(self, dt: float) -> DiscreteTF:
        """C(z) at sample time ``dt`` as one transfer function."""
        c = pid_filter(self.pid, dt, prewarp_hz=self.prewarp_hz)
        for n in self.notches:
            c = c * notch_filter(n, dt)
        return c


def default_feedback(dt: float = 20e-6) -> DiscreteTF:
    """The default C(z) for the Table II galvano scanner at ``dt`` (see FeedbackDesign)."""
    return FeedbackDesign().discretize(dt)


@dataclass(frozen=True)
class LoopMargins:
    """Stability margins of the loop ``L = C P`` (all computed on the discrete loop).

    Attributes
    ----------
    stable : bool
        Closed loop stable (all roots of the characteristic polynomial in |z| < 1).
    crossover_hz : float
        Lowest gain-crossover frequency (``|L| = 1``): the feedback bandwidth. Modes
        that are phase-stabilised add further crossings; the margins cover them all.
    phase_margin_deg : float
        Smallest phase margin over all gain crossovers.
    gain_margin_db : float
        Smallest gain margin over all phase crossovers (``inf`` if none).
    phase_crossover_hz : float
        Frequency of that gain margin.
    sensitivity_peak_db : float
        ``max |1 / (1 + L)|`` in dB (Ms).
    sensitivity_peak_hz : float
        Frequency of Ms.
    """

    stable: bool
    crossover_hz: float
    phase_margin_deg: float
    gain_margin_db: float
    phase_crossover_hz: float
    sensitivity_peak_db: float
    sensitivity_peak_hz: float

    def __str__(self) -> str:
        return (
            f"closed loop {'stable' if self.stable else 'UNSTABLE'}; crossover {self.crossover_hz:.0f} Hz, "
            f"phase margin {self.phase_margin_deg:.1f} deg, gain margin {self.gain_margin_db:.1f} dB "
            f"at {self.phase_crossover_hz:.0f} Hz, sensitivity peak {self.sensitivity_peak_db:.1f} dB "
            f"at {self.sensitivity_peak_hz:.0f} Hz"
        )


def closed_loop_poles(controller: DiscreteTF, plant: DiscreteTF) -> np.ndarray:
    """Roots of ``den_C den_P + num_C num_P`` (the characteristic polynomial of 1 + C P)."""
    a = np.convolve(controller.den, plant.den)
    b = np.convolve(controller.num, plant.num)
    n = max(a.size, b.size)
    chi = np.zeros(n)
    chi[: a.size] += a
    chi[: b.size] += b
    return np.roots(np.trim_zeros(chi, "b"))


def loop_margins(controller: object, plant: object, *, n_freq: int = 20000) -> LoopMargins:
    """Margins of the discrete loop ``L = C P`` (plant with its dead time).

    Crossings are located on a log grid from 1 Hz to Nyquist and refined by
    bisection on the exact frequency response.

    Parameters
    ----------
    controller, plant : DiscreteTF, DelayedSystem or discrete python-control system
        C(z) and P(z); a DelayedSystem contributes its full (delayed) model.
    n_freq : int
        Grid points for locating crossings.
    """
    if isinstance(plant, DelayedSystem):
        plant = plant.full
    c = as_discrete_tf(controller, name="controller")
    p = as_discrete_tf(plant, dt=c.dt, name="plant")
    fny = 0.5 / c.dt
    f = np.geomspace(1.0, fny * (1 - 1e-9), n_freq)

    def loop(fr: np.ndarray) -> np.ndarray:
        return c.freqresp(fr) * p.freqresp(fr)

    lf = loop(f)
    mag = np.abs(lf)
    ph = np.unwrap(np.angle(lf))

    def refine(g, lo: float, hi: float) -> float:
        glo = g(lo)
        for _ in range(60):
            mid = math.sqrt(lo * hi)
            if (g(mid) > 0) == (glo > 0):
                lo, glo = mid, g(mid)
            else:
                hi = mid
        return math.sqrt(lo * hi)

    pm, wc = math.inf, math.nan
    for k in np.flatnonzero(np.diff(np.sign(np.log(mag))) != 0):
        fc = refine(lambda x: math.log(abs(loop(np.array(x)))), f[k], f[k + 1])
        margin = (math.degrees(np.angle(loop(np.array(fc)))) + 180.0) % 360.0
        margin = margin - 360.0 if margin > 180.0 else margin
        if abs(margin) < abs(pm):
            pm = margin
        wc = fc if math.isnan(wc) else min(wc, fc)
    gm, fpc = math.inf, math.nan
    # phase crossovers: L real and negative
    s = np.sin(ph)
    for k in np.flatnonzero(np.diff(np.sign(s)) != 0):
        if np.cos(ph[k]) > 0:
            continue
        fp = refine(lambda x: float(np.imag(loop(np.array(x)))), f[k], f[k + 1])
        g_db = -20 * math.log10(abs(loop(np.array(fp))))
        if abs(g_db) < abs(gm):
            gm, fpc = g_db, fp
    sens = 1.0 / np.abs(1.0 + lf)
    ks = int(np.argmax(sens))
    stable = bool(np.all(np.abs(closed_loop_poles(c, p)) < 1.0))
    return LoopMargins(stable, wc, pm, gm, fpc, 20 * math.log10(sens[ks]), float(f[ks]))
