"""Positioning metrics of Table IV: RMS error in the window, settling time, peak error.

Conventions, shared with :mod:`ddff.scenarios`:

* ``t = 0`` is the first sample of ``u_mff``; sample ``k`` is at ``k * dt``.
* The error is ``e = Y_r - y`` (rad).
* A window ``(M_st, M_ed)`` is inclusive at both ends, as the sum of the paper's
  cost ``sum_{t = M_st}^{M_ed}`` (Sect. III, Table III): it holds ``M_ed - M_st + 1``
  samples.
* A sample is *outside* the settling band when ``|e| > band_rad`` (strictly); a sample
  exactly on the band edge is inside, and so is one on it to round-off
  (:func:`outside_band`: ``e`` is a difference of positions, good to their rounding).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._checks import ROUNDOFF, as_signal, check_window, checked_api, finite_float, integer, positive_float, side
from .errors import DDFFInputError
from .paper import SETTLING_BAND_RAD as PAPER_SETTLING_BAND_RAD
from .units import format_si

__all__ = [
    "SETTLING_BAND_RAD",
    "PositioningMetrics",
    "window_rms",
    "settling_time",
    "peak_error_after",
    "evaluate",
]

#: Settling band of the target specification (Sect. II-B, Table I): +-13.2 urad
#: (:data:`ddff.paper.SETTLING_BAND_RAD`).
SETTLING_BAND_RAD = PAPER_SETTLING_BAND_RAD


def window_rms(error: object, window: tuple[int, int]) -> float:
    """RMS of ``error`` over the inclusive window ``(M_st, M_ed)`` (Table IV).

    Parameters
    ----------
    error : array_like, shape (n,)
        Position error ``Y_r - y`` in rad.
    window : (int, int)
        ``(M_st, M_ed)``, inclusive sample indices, ``M_ed < n``.

    Returns
    -------
    float
        ``sqrt(mean(e[M_st:M_ed + 1]^2))`` in rad.

    Examples
    --------
    >>> from ddff.metrics import window_rms
    >>> window_rms([9.0, 3.0, -3.0, 9.0], (1, 2))
    3.0
    """
    e = as_signal("error", error)
    start, end = check_window(window, e.size, data="error")
    seg = e[start : end + 1]
    peak = float(np.max(np.abs(seg)))
    if 1e-150 < peak < 1e150 or peak == 0.0:
        return float(math.sqrt(float(np.mean(seg**2))))
    # squares beyond the double range (or below it): scaled by the peak, never "inf" or 0
    return peak * float(math.sqrt(float(np.mean((seg / peak) ** 2))))


def outside_band(e: np.ndarray, band_rad: float, scale: np.ndarray | float = 0.0) -> np.ndarray:
    """Which samples of the error ``e`` lie outside ``+-band_rad`` beyond round-off.

    ``e`` is a difference of positions of magnitude ``scale`` (``Y_r - y``: ``max(|Y_r|,
    |y|)`` per sample; 0 when only the error is known), so it is good to
    :data:`ddff._checks.ROUNDOFF` of ``max(scale, band_rad)``: a sample within that of the
    band's edge is on the edge, inside, whichever side its rounding put it.
    """
    tol = ROUNDOFF * np.maximum(scale, band_rad)
    return side(np.abs(e), band_rad, tol) > 0


def _settling_index(e: np.ndarray, band_rad: float, scale: np.ndarray | float = 0.0) -> float:
    """First sample from which ``e`` stays inside the band (:func:`outside_band`) to the end; ``inf`` if never."""
    outside = np.flatnonzero(outside_band(e, band_rad, scale))
    if outside.size == 0:
        return 0.0
    k = int(outside[-1])
    return math.inf if k == e.size - 1 else float(k + 1)


def settling_time(error: object, *, dt: float, band_rad: float = SETTLING_BAND_RAD) -> float:
    """Settling time of ``error`` into ``+-band_rad``, counted from ``t = 0`` (Table IV).

    If the last sample with ``|e| > band_rad`` is ``k``, the settling time is ``(k + 1)
    dt``: the first instant from which the error stays inside the band. If the error is
    never outside, it is 0. If the last sample of the record is outside, the error has
    not settled within the record and the result is ``inf``. A sample on the band's edge
    to round-off (:data:`ddff._checks.ROUNDOFF` of the band) is inside
    (:func:`outside_band`).

    The paper's wording, "the last time ``|Y_r - y|`` leaves the band", would read as
    ``k dt``; the two differ by one sample (0.02 ms at 50 kHz), below the precision of
    Table IV's 0.01-0.02 ms figures. Only the record given is seen: pass it up to the
    end of the evaluation window (``M_ed``), as :func:`evaluate` does.

    Parameters
    ----------
    error : array_like, shape (n,)
        Position error ``Y_r - y`` in rad, sample 0 at ``t = 0``.
    dt : float
        Sample time in seconds.
    band_rad : float
        Half-width of the settling band in rad; default 13.2 urad (Table I).

    Returns
    -------
    float
        Settling time in seconds (0, a multiple of ``dt``, or ``inf``).

    Examples
    --------
    >>> from ddff.metrics import settling_time
    >>> round(settling_time([1e-3, 20e-6, -14e-6, 5e-6, 0.0], dt=20e-6) * 1e6, 9)  # last out: 2
    60.0
    """
    e = as_signal("error", error)
    dt = positive_float("dt", dt)
    band = positive_float("band_rad", band_rad)
    return _settling_index(e, band) * dt


def peak_error_after(error: object, start_sample: int, *, end_sample: int | None = None) -> float:
    """``max |error|`` over samples ``start_sample .. end_sample`` (inclusive), in rad.

    Parameters
    ----------
    error : array_like, shape (n,)
        Position error in rad.
    start_sample : int
        First sample (e.g. the target settling time ``N_s``).
    end_sample : int, optional
        Last sample, inclusive; default the last sample of ``error``.

    Examples
    --------
    >>> from ddff.metrics import peak_error_after
    >>> peak_error_after([5.0, -4.0, 2.0, -3.0, 1.0], 1, end_sample=3)
    4.0
    """
    e = as_signal("error", error)
    end = e.size - 1 if end_sample is None else end_sample
    start, end = check_window((start_sample, end), e.size, name="(start_sample, end_sample)", data="error")
    return float(np.max(np.abs(e[start : end + 1])))


@dataclass(frozen=True)
class PositioningMetrics:
    """Metrics of one output (motor or mirror) for one positioning run (Table IV).

    Attributes
    ----------
    rms_rad : float
        RMS of ``Y_r - y`` over the window, in rad.
    settling_s : float
        Settling time into ``+-band_rad`` counted from ``t = 0``, in s (``inf`` if not
        settled by ``M_ed``).
    peak_after_target_rad : float
        ``max |Y_r - y|`` over ``N_s .. M_ed``, in rad.
    meets_spec : bool
        True when the output is inside the band at every sample from the target
        settling time ``N_s`` to ``M_ed`` (equivalently ``settling_s <= N_s dt``).
    target_settling_s : float
        ``N_s dt`` in s.
    band_rad : float
        Half-width of the settling band in rad.
    window : (int, int)
        ``(M_st, M_ed)`` used.
    """

    rms_rad: float
    settling_s: float
    peak_after_target_rad: float
    meets_spec: bool
    target_settling_s: float
    band_rad: float
    window: tuple[int, int]

    def summary(self, unit: str = "rad") -> str:
        """One line: RMS, settling, peak after the target, the verdict.

        Parameters
        ----------
        unit : str
            The position unit (default ``"rad"``): values are shown with its SI prefixes
            and 3 significant digits (``13.2 µrad``, ``3.80 nm``); times in ms.

        Returns
        -------
        str
        """
        verdict = "meets" if self.meets_spec else "MISSES"
        settling = f"{self.settling_s * 1e3:.3f} ms" if math.isfinite(self.settling_s) else "not settled"
        return (
            f"RMS {format_si(self.rms_rad, unit)} over {self.window}, settling "
            f"{settling} (target {self.target_settling_s * 1e3:.3f} ms), "
            f"peak after target {format_si(self.peak_after_target_rad, unit)}: {verdict} "
            f"+-{format_si(self.band_rad, unit)}"
        )


def evaluate(
    y: object,
    stroke_rad: float,
    window: tuple[int, int],
    target_settling_samples: int,
    dt: float,
    *,
    band_rad: float = SETTLING_BAND_RAD,
) -> PositioningMetrics:
    """Table IV metrics of the output ``y`` for a step of ``stroke_rad``.

    Only samples ``0 .. M_ed`` are used (the record of the paper's evaluation, 2 ms after
    the target); later samples are ignored so that the result does not depend on how
    long a simulation ran.

    Parameters
    ----------
    y : array_like, shape (n,)
        Output position in rad (motor or mirror), sample 0 at ``t = 0``; ``n > M_ed``.
    stroke_rad : float
        Stroke ``Y_r`` in rad.
    window : (int, int)
        Evaluation window ``(M_st, M_ed)``, inclusive (Table III).
    target_settling_samples : int
        Target settling time ``N_s`` in samples (Table I), ``N_s <= M_ed``.
    dt : float
        Sample time in seconds.
    band_rad : float
        Half-width of the settling band in rad; default 13.2 urad.

    Returns
    -------
    PositioningMetrics

    Examples
    --------
    >>> import numpy as np
    >>> from ddff.metrics import evaluate
    >>> y = np.full(125, 0.5e-3)
    >>> y[:10] = 0.0
    >>> m = evaluate(y, 0.5e-3, (24, 124), 24, 20e-6)
    >>> m.rms_rad, round(m.settling_s * 1e3, 3), m.meets_spec
    (0.0, 0.2, True)
    """
    y_arr = as_signal("y", y)
    y_r = finite_float("stroke_rad", stroke_rad)
    start, end = check_window(window, y_arr.size, data="y")
    n_s = integer("target_settling_samples", target_settling_samples, minimum=0)
    if n_s > end:
        raise DDFFInputError(f"target_settling_samples={n_s} must not exceed the window end M_ed={end}")
    dt = positive_float("dt", dt)
    band = positive_float("band_rad", band_rad)
    e = y_r - y_arr[: end + 1]
    settle = _settling_index(e, band, np.maximum(abs(y_r), np.abs(y_arr[: end + 1])))
    return PositioningMetrics(
        rms_rad=window_rms(e, (start, end)),
        settling_s=settle * dt,
        peak_after_target_rad=float(np.max(np.abs(e[n_s:]))),
        meets_spec=bool(settle <= n_s),
        target_settling_s=n_s * dt,
        band_rad=band,
        window=(start, end),
    )


#: Most points of the FFT of :func:`error_spectrum`: 2**24 (16 M points; a record longer
#: than that is transformed at its own length).
_MAX_FFT = 2**24


def error_spectrum(error: object, *, dt: float, n_fft: int = 8192, fmin_hz: float = 100.0) -> tuple[float, float]:
    """Peak frequency of ``|E(f)|^2`` above ``fmin_hz`` and the share of energy in 0.5-1.2 kHz.

    The error's final value is removed first (the spectrum of the transient; an error
    constant to round-off has none: nan). Used to compare with Sect. IV-C, where the
    paper finds the error "mainly between 500 Hz and 1.2 kHz".

    Returns
    -------
    peak_hz : float
    band_share : float
        Fraction of the energy above ``fmin_hz`` that lies in 500-1200 Hz.
    """
    e = as_signal("error", error)
    n_fft = integer("n_fft", n_fft, minimum=1)
    if n_fft > _MAX_FFT:
        raise DDFFInputError(f"n_fft must be at most {_MAX_FFT:,} points (128 MB of spectrum), got {n_fft:,}")
    fmin_hz = finite_float("fmin_hz", fmin_hz)
    n = max(n_fft, e.size)
    dt = positive_float("dt", dt)
    peak = float(np.max(np.abs(e)))
    # an error constant to round-off (every sample within ROUNDOFF of the peak of its final
    # value) has no transient: its spectrum would be that of the rounding
    if not side(float(np.max(np.abs(e - e[-1]))), 0.0, ROUNDOFF * peak) > 0:
        return math.nan, math.nan
    scale = peak if peak > 1e150 else 1.0  # |E|^2 of a huge error would overflow: shares do not change
    spec = np.abs(np.fft.rfft((e - e[-1]) / scale, n)) ** 2
    f = np.fft.rfftfreq(n, dt)
    keep = f >= fmin_hz
    total = float(spec[keep].sum())
    if total == 0.0:
        return math.nan, math.nan
    band = (f >= 500.0) & (f <= 1200.0)
    return float(f[keep][np.argmax(spec[keep])]), float(spec[band].sum() / total)


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
