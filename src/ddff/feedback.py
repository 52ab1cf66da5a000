"""Feedback controller C(z): PID with filtered derivative and second-order IIR filters.

The paper's C(z) (Sect. II-C) is a PID in series with two second-order IIR filters
that stabilise the two vibration modes. Every block is designed in continuous time and
discretized by Tustin with prewarping at its own characteristic frequency, so a notch
at 2925 Hz really notches 2925 Hz at 50 kHz sampling, with exactly its design depth.

:func:`loop_margins` reports crossover, phase and gain margins and the sensitivity
peak of the *discrete* loop ``C(z) P(z)`` with the plant's dead time, for a design
model (:class:`DelayedSystem`), any discrete LTI plant, or the digital twin.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, signal

from ._checks import nonnegative_float, positive_float
from .errors import DDFFInputError
from .systems import DelayedSystem, DiscreteTF, as_discrete_tf, check_same_dt

__all__ = [
    "PID",
    "Notch",
    "FeedbackDesign",
    "LoopMargins",
    "pid_filter",
    "notch_filter",
    "default_feedback",
    "loop_margins",
    "closed_loop_poles",
]


def _tustin(
    num_s: np.ndarray, den_s: np.ndarray, dt: float, prewarp_hz: float | None, name: str = "prewarp_hz"
) -> DiscreteTF:
    """Tustin discretization of a continuous rational function, optionally prewarped.

    With prewarping at ``f0`` the map is ``s = c (1 - z^-1)/(1 + z^-1)``,
    ``c = w0 / tan(w0 dt / 2)``, so ``H_d(e^{j w0 dt}) = H(j w0)`` exactly.
    """
    fs = 1.0 / dt
    if prewarp_hz is not None:
        f0 = positive_float(name, prewarp_hz)
        w = 2.0 * math.pi * f0
        if w * dt / 2.0 >= math.pi / 2.0:
            raise DDFFInputError(f"{name} must be below Nyquist {fs / 2:.6g} Hz, got {f0!r}")
        fs = w / math.tan(w * dt / 2.0) / 2.0  # bilinear with fs' = c / 2
    bz, az = signal.bilinear(num_s, den_s, fs=fs)
    return DiscreteTF(bz, az, dt)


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

    Examples
    --------
    >>> from ddff.feedback import PID, pid_filter
    >>> pid = PID(5000.0, 100.0, 250.0, 3000.0)
    >>> c = pid_filter(pid, 20e-6, prewarp_hz=1000.0)
    >>> ratio = c.freqresp(1000.0) / pid.freqresp_continuous(1000.0)  # exact at 1 kHz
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

    def freqresp_continuous(self, freq_hz: object) -> np.ndarray:
        """Continuous frequency response ``C(j 2 pi f)``."""
        num, den = self.continuous()
        s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
        return np.polyval(num, s) / np.polyval(den, s)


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

    Examples
    --------
    >>> from ddff.feedback import Notch, notch_filter
    >>> n = notch_filter(Notch(2925.0, 20.0, 800.0), 20e-6)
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
        """Numerator and denominator in s (descending powers)."""
        w = 2 * math.pi * self.freq_hz
        zp = self.width_hz / (2 * self.freq_hz)
        zz = zp * 10 ** (-self.depth_db / 20)
        return np.array([1.0, 2 * zz * w, w * w]), np.array([1.0, 2 * zp * w, w * w])


def pid_filter(pid: PID, dt: float, *, prewarp_hz: float | None = None) -> DiscreteTF:
    """Discretize a :class:`PID` by Tustin (prewarped at ``prewarp_hz`` if given)."""
    if not isinstance(pid, PID):
        raise DDFFInputError(f"pid must be a PID, got {type(pid).__name__}")
    num, den = pid.continuous()
    return _tustin(num, den, positive_float("dt", dt), prewarp_hz)


def notch_filter(notch: Notch, dt: float) -> DiscreteTF:
    """Discretize a :class:`Notch` by Tustin prewarped at its centre frequency."""
    if not isinstance(notch, Notch):
        raise DDFFInputError(f"notch must be a Notch, got {type(notch).__name__}")
    num, den = notch.continuous()
    return _tustin(num, den, positive_float("dt", dt), notch.freq_hz, name="notch freq_hz")


@dataclass(frozen=True)
class FeedbackDesign:
    """PID in series with second-order IIR filters, the paper's C(z) (Sect. II-C).

    The defaults (a random search over the eight parameters maximising the crossover
    under phase margin >= 35 deg, gain margin >= 7 dB, then rounded) give, on the
    Table II model ``ModalPlant().discretize(20e-6)`` (dead time ``z^-1`` x Thiran):
    crossover 958 Hz, phase margin 41.6 deg, gain margin 7.8 dB at 4082 Hz,
    sensitivity peak 5.1 dB at 1436 Hz; on the digital twin ``GalvoTwin()``: 944 Hz,
    38.3 deg, 7.5 dB at 3735 Hz, 5.9 dB at 1371 Hz (``docs/feedback.md``).

    Parameters
    ----------
    pid : PID
        Default ``PID(5000 V/rad, 100 Hz, 250 Hz, 3000 Hz)``.
    notches : tuple of Notch
        Default 2925 Hz / 20 dB / 800 Hz and 6053 Hz / 20 dB / 800 Hz.
    prewarp_hz : float or None
        Prewarping frequency of the PID (default 1000 Hz, near the crossover).
    """

    pid: PID = field(default_factory=lambda: PID(5000.0, 100.0, 250.0, 3000.0))
    notches: tuple[Notch, ...] = field(default_factory=lambda: (Notch(2925.0, 20.0, 800.0), Notch(6053.0, 20.0, 800.0)))
    prewarp_hz: float | None = 1000.0

    def __post_init__(self) -> None:
        if not isinstance(self.pid, PID):
            raise DDFFInputError(f"pid must be a PID, got {type(self.pid).__name__}")
        notches = tuple(self.notches)
        for i, n in enumerate(notches):
            if not isinstance(n, Notch):
                raise DDFFInputError(f"notches[{i}] must be a Notch, got {type(n).__name__}")
        object.__setattr__(self, "notches", notches)
        if self.prewarp_hz is not None:
            object.__setattr__(self, "prewarp_hz", positive_float("prewarp_hz", self.prewarp_hz))

    def blocks(self, dt: float) -> tuple[DiscreteTF, ...]:
        """The discrete blocks in series: the PID, then each notch."""
        return (pid_filter(self.pid, dt, prewarp_hz=self.prewarp_hz),) + tuple(
            notch_filter(n, dt) for n in self.notches
        )

    def discretize(self, dt: float) -> DiscreteTF:
        """C(z) at sample time ``dt`` as one transfer function (the blocks' product)."""
        blocks = self.blocks(dt)
        c = blocks[0]
        for b in blocks[1:]:
            c = c * b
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
        Closed loop stable (all closed-loop poles in |z| < 1).
    crossover_hz : float
        Lowest gain-crossover frequency (``|L| = 1``): the feedback bandwidth. Modes
        that are phase-stabilised add further crossings; the margins cover them all.
    phase_margin_deg : float
        Smallest (in magnitude) phase margin over all gain crossovers.
    gain_margin_db : float
        Smallest (in magnitude) gain margin over all phase crossovers (``inf`` if none);
        negative values are *lower* gain margins (the loop is conditionally stable).
    phase_crossover_hz : float
        Frequency of that gain margin.
    sensitivity_peak_db : float
        ``max |1 / (1 + L)|`` in dB (Ms).
    sensitivity_peak_hz : float
        Frequency of Ms.
    gain_crossovers_hz, phase_margins_deg : tuple of float
        Every gain crossover above 1 Hz and its phase margin.
    phase_crossovers_hz, gain_margins_db : tuple of float
        Every phase crossover (``L`` real negative) above 1 Hz and its gain margin.
    """

    stable: bool
    crossover_hz: float
    phase_margin_deg: float
    gain_margin_db: float
    phase_crossover_hz: float
    sensitivity_peak_db: float
    sensitivity_peak_hz: float
    gain_crossovers_hz: tuple[float, ...] = ()
    phase_margins_deg: tuple[float, ...] = ()
    phase_crossovers_hz: tuple[float, ...] = ()
    gain_margins_db: tuple[float, ...] = ()

    def __str__(self) -> str:
        return (
            f"closed loop {'stable' if self.stable else 'UNSTABLE'}; crossover {self.crossover_hz:.0f} Hz, "
            f"phase margin {self.phase_margin_deg:.1f} deg, gain margin {self.gain_margin_db:.1f} dB "
            f"at {self.phase_crossover_hz:.0f} Hz, sensitivity peak {self.sensitivity_peak_db:.1f} dB "
            f"at {self.sensitivity_peak_hz:.0f} Hz"
        )

    def table(self) -> str:
        """Every crossing, one per line (gain crossovers, then phase crossovers)."""
        lines = ["gain crossovers (|L| = 1):"]
        lines += [
            f"  {f:9.2f} Hz  phase margin {m:7.2f} deg"
            for f, m in zip(self.gain_crossovers_hz, self.phase_margins_deg, strict=True)
        ]
        lines.append("phase crossovers (L real < 0):")
        lines += [
            f"  {f:9.2f} Hz  gain margin {m:7.2f} dB"
            for f, m in zip(self.phase_crossovers_hz, self.gain_margins_db, strict=True)
        ]
        return "\n".join(lines)


def closed_loop_poles(controller: DiscreteTF, plant: DiscreteTF) -> np.ndarray:
    """Roots of ``den_C den_P + num_C num_P`` (the characteristic polynomial of 1 + C P)."""
    a = np.convolve(controller.den, plant.den)
    b = np.convolve(controller.num, plant.num)
    n = max(a.size, b.size)
    chi = np.zeros(n)
    chi[: a.size] += a
    chi[: b.size] += b
    return np.roots(np.trim_zeros(chi, "b"))


def _bisect(g: Callable[[float], float], lo: float, hi: float) -> float:
    """Root of ``g`` in ``[lo, hi]`` (sign change) by geometric bisection to ~1e-15."""
    glo = g(lo)
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        gm = g(mid)
        if (gm > 0) == (glo > 0):
            lo, glo = mid, gm
        else:
            hi = mid
    return math.sqrt(lo * hi)


def _resolve_loop(controller: object, plant: object) -> tuple[DiscreteTF, Callable[[np.ndarray], np.ndarray], bool]:
    c = as_discrete_tf(controller, name="controller")
    if hasattr(plant, "freqresp_motor") and hasattr(plant, "linear_ss"):  # the digital twin
        check_same_dt(("controller", c.dt), ("plant", float(plant.dt)))
        from .loop import closed_loop_ss

        a_cl = closed_loop_ss(plant.linear_ss(), c)[0]
        stable = bool(np.all(np.abs(np.linalg.eigvals(a_cl)) < 1.0))
        return c, plant.freqresp_motor, stable
    if isinstance(plant, DelayedSystem):
        plant = plant.full
    p = as_discrete_tf(plant, dt=c.dt, name="plant")
    stable = bool(np.all(np.abs(closed_loop_poles(c, p)) < 1.0))
    return c, p.freqresp, stable


def loop_margins(controller: object, plant: object, *, n_freq: int = 20000) -> LoopMargins:
    """Margins of the discrete loop ``L = C P`` (plant with its dead time).

    Crossings are located on a log grid from 1 Hz to Nyquist and refined by bisection
    on the exact frequency response; the sensitivity peak is refined by a bounded
    scalar search around the grid maximum.

    Parameters
    ----------
    controller : DiscreteTF or discrete python-control system
        C(z).
    plant : DiscreteTF, DelayedSystem, discrete python-control system or GalvoTwin
        P(z); a DelayedSystem contributes its full (delayed) model, a
        :class:`ddff.twin.GalvoTwin` its exact sampled linear part (stability from
        the eigenvalues of the closed-loop state space).
    n_freq : int
        Grid points for locating crossings (>= 100).

    Returns
    -------
    LoopMargins

    Raises
    ------
    SampleTimeError
        Controller and plant have different sample times.

    Examples
    --------
    >>> from ddff import ModalPlant
    >>> from ddff.feedback import default_feedback, loop_margins
    >>> m = loop_margins(default_feedback(), ModalPlant().discretize(20e-6))
    >>> m.stable, round(m.crossover_hz), round(m.phase_margin_deg, 1), round(m.gain_margin_db, 1)
    (True, 958, 41.6, 7.8)
    """
    if int(n_freq) < 100:
        raise DDFFInputError(f"n_freq must be >= 100, got {n_freq!r}")
    c, p_resp, stable = _resolve_loop(controller, plant)
    fny = 0.5 / c.dt
    f = np.geomspace(1.0, fny * (1 - 1e-9), int(n_freq))

    def loop(fr: object) -> np.ndarray:
        return c.freqresp(fr) * p_resp(fr)

    lf = loop(f)
    mag = np.abs(lf)
    ph = np.unwrap(np.angle(lf))
    gc, pms = [], []
    for k in np.flatnonzero(np.diff(np.sign(np.log(mag))) != 0):
        fc = _bisect(lambda x: math.log(abs(complex(loop(np.array(x))))), f[k], f[k + 1])
        margin = (math.degrees(np.angle(complex(loop(np.array(fc))))) + 180.0) % 360.0
        gc.append(fc)
        pms.append(margin - 360.0 if margin > 180.0 else margin)
    pc, gms = [], []
    s = np.sin(ph)
    for k in np.flatnonzero(np.diff(np.sign(s)) != 0):
        if np.cos(ph[k]) > 0:  # L crosses the positive real axis
            continue
        fp = _bisect(lambda x: float(np.imag(loop(np.array(x)))), f[k], f[k + 1])
        pc.append(fp)
        gms.append(-20 * math.log10(abs(complex(loop(np.array(fp))))))
    i_pm = int(np.argmin(np.abs(pms))) if pms else -1
    i_gm = int(np.argmin(np.abs(gms))) if gms else -1
    sens = 1.0 / np.abs(1.0 + lf)
    ks = int(np.argmax(sens))
    lo, hi = f[max(ks - 1, 0)], f[min(ks + 1, f.size - 1)]
    res = optimize.minimize_scalar(
        lambda x: -1.0 / abs(1.0 + complex(loop(np.array(x)))),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-9 * hi},
    )
    fs_pk, ms = (float(res.x), -float(res.fun)) if -res.fun >= sens[ks] else (float(f[ks]), float(sens[ks]))
    return LoopMargins(
        stable=stable,
        crossover_hz=min(gc) if gc else math.nan,
        phase_margin_deg=pms[i_pm] if pms else math.inf,
        gain_margin_db=gms[i_gm] if gms else math.inf,
        phase_crossover_hz=pc[i_gm] if gms else math.nan,
        sensitivity_peak_db=20 * math.log10(ms),
        sensitivity_peak_hz=fs_pk,
        gain_crossovers_hz=tuple(float(x) for x in gc),
        phase_margins_deg=tuple(float(x) for x in pms),
        phase_crossovers_hz=tuple(float(x) for x in pc),
        gain_margins_db=tuple(float(x) for x in gms),
    )
