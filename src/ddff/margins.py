"""Stability margins of the discrete loop ``L = C(z) P(z)``.

:func:`loop_margins` reports crossover, phase and gain margins and the sensitivity
peak of the *discrete* loop with the plant's dead time, for a design model
(:class:`DelayedSystem`), any discrete LTI plant, or a
:class:`~ddff.closedloop.SampledPlant` such as the digital twin (its exact sampled
linear part). Stability comes from :func:`ddff.closedloop.closed_loop_poles`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ._checks import checked_api, integer
from ._compat import warn_renamed
from ._lazy import optimize
from .closedloop import closed_loop_is_stable, is_sampled_plant
from .errors import DDFFInputError
from .systems import DiscreteTF, as_discrete_tf, check_same_dt

__all__ = ["LoopMargins", "loop_margins"]


@dataclass(frozen=True)
class LoopMargins:
    """Stability margins of the loop ``L = C P`` (all computed on the discrete loop).

    Attributes
    ----------
    stable : bool
        Closed loop stable: all closed-loop poles in ``|z| < 1``, none on the unit
        circle to round-off (:func:`ddff.closedloop.closed_loop_is_stable`).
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

    def summary(self, detail: bool = False) -> str:
        """The margins as text: one line, or with every crossing.

        Parameters
        ----------
        detail : bool
            ``False`` (default): one line (stability, crossover, margins, sensitivity
            peak), as ``str(margins)``. ``True``: that line followed by every gain
            crossover with its phase margin and every phase crossover with its gain
            margin, one per line.

        Returns
        -------
        str
        """
        line = (
            f"closed loop {'stable' if self.stable else 'UNSTABLE'}; crossover {self.crossover_hz:.0f} Hz, "
            f"phase margin {self.phase_margin_deg:.1f} deg, gain margin {self.gain_margin_db:.1f} dB "
            f"at {self.phase_crossover_hz:.0f} Hz, sensitivity peak {self.sensitivity_peak_db:.1f} dB "
            f"at {self.sensitivity_peak_hz:.0f} Hz"
        )
        if not detail:
            return line
        lines = [line, "gain crossovers (|L| = 1):"]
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

    def __str__(self) -> str:
        return self.summary()

    def table(self) -> str:
        """Deprecated alias of ``summary(detail=True)`` (removed in ddff 0.3)."""
        warn_renamed("LoopMargins.table()", "LoopMargins.summary(detail=True)")
        return self.summary(detail=True)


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


def _resolve_loop(plant: object, controller: object) -> tuple[DiscreteTF, Callable[[np.ndarray], np.ndarray], bool]:
    """``(C, P's frequency response, closed loop stable)`` of ``plant`` and ``controller``."""
    stable = closed_loop_is_stable(plant, controller)[0]  # validates both and their sample times
    c = as_discrete_tf(controller, name="controller")
    if is_sampled_plant(plant):
        check_same_dt(("controller", c.dt), ("plant", float(plant.dt)))
        return c, plant.freqresp, stable
    p = as_discrete_tf(plant, dt=c.dt, name="plant")
    return c, p.freqresp, stable


def loop_margins(plant: object, controller: object, *, n_freq: int = 20000) -> LoopMargins:
    """Margins of the discrete loop ``L = C P`` (plant with its dead time).

    Crossings are located on a log grid from 1 Hz to Nyquist and refined by bisection
    on the exact frequency response; the sensitivity peak is refined by a bounded
    scalar search around the grid maximum. Stability is that of
    :func:`ddff.closedloop.closed_loop_poles`: all inside the unit circle, none on it to
    round-off (:func:`ddff.closedloop.closed_loop_is_stable`).

    ``L = C P`` is symmetric in its two factors for LTI systems, so the order of ddff
    0.1, ``loop_margins(controller, plant)``, gives the same result; a
    :class:`~ddff.closedloop.SampledPlant` passed second is swapped back to first with
    a :class:`DeprecationWarning`.

    Parameters
    ----------
    plant : SampledPlant, DiscreteTF, DelayedSystem or discrete python-control system
        P(z); a DelayedSystem contributes its full (delayed) model, a SampledPlant
        (:class:`ddff.twin.GalvoTwin`) its exact sampled linear part.
    controller : DiscreteTF or discrete python-control system
        C(z), same sample time.
    n_freq : int
        Grid points for locating crossings (>= 100).

    Returns
    -------
    LoopMargins

    Raises
    ------
    DDFFInputError
        ``n_freq`` below 100, or an argument of an unsupported type.
    SampleTimeError
        Controller and plant have different sample times.

    Examples
    --------
    >>> from ddff import ModalPlant
    >>> from ddff.feedback import default_feedback
    >>> from ddff.margins import loop_margins
    >>> m = loop_margins(ModalPlant().discretize(20e-6), default_feedback())
    >>> m.stable, round(m.crossover_hz), round(m.phase_margin_deg, 1), round(m.gain_margin_db, 1)
    (True, 958, 41.6, 7.8)
    """
    if is_sampled_plant(controller) and not is_sampled_plant(plant):
        warn_renamed("loop_margins(controller, plant)", "loop_margins(plant, controller)", stacklevel=4)
        plant, controller = controller, plant
    n_freq = integer("n_freq", n_freq, minimum=100)
    c, p_resp, stable = _resolve_loop(plant, controller)
    fny = 0.5 / c.dt
    f = np.geomspace(1.0, fny * (1 - 1e-9), n_freq)

    def loop(fr: object) -> np.ndarray:
        return c.freqresp(fr) * p_resp(fr)

    lf = loop(f)
    if not np.all(np.isfinite(lf)):
        raise DDFFInputError("the loop's frequency response is not finite on the grid (a pole on the unit circle?)")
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


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
