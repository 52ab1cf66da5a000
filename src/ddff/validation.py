"""Did the design's prediction come true? A validation run measured with F_a active.

A design predicts, from its learning run, the error ``Y_r - y_hat(rho*)`` of the next run
(FA.json's ``predicted_error_rad``). :func:`validate_run` compares it with the error that
run measured: window RMS and settling time predicted and measured, the largest gap
``max |y_hat - y|``, and a verdict. For a linear plant the gap is rounding; on a machine it
is nonlinearity (friction, saturation, quantization), noise and drift -- the honest
measure of how far the next design's predictions can be trusted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._checks import EPS, ROUNDOFF, as_signal, checked_api, positive_float, side
from .errors import DDFFInputError
from .fafile import FAFile
from .metrics import SETTLING_BAND_RAD, outside_band, settling_time, window_rms
from .units import format_si

__all__ = ["Validation", "validate_run", "AGREEMENT_RTOL", "ROUNDOFF_GAP_REL"]

#: The prediction "holds" when the measured window RMS is within this fraction of the
#: predicted one (and the gap stays inside the settling band).
AGREEMENT_RTOL = 0.25

#: A gap ``max |y_hat - y_mot|`` below this fraction of the stroke is round-off: the
#: prediction is exact (a linear plant) and the figure itself is noise of the arithmetic.
#: The largest prediction error measured against a 60-digit simulation is 1.3e-10 of the
#: stroke (docs/design.md, *Any two-degree-of-freedom structure*); the linear-motor
#: stage of docs/walkthrough-stage.md gives 2-3e-11 depending on the BLAS kernel; a real
#: machine's noise gives 1e-6 and more. Printed as this bound, not
#: as the figure, so that a pasted output does not change with the BLAS kernel.
ROUNDOFF_GAP_REL = 1e-9


@dataclass(frozen=True, eq=False)
class Validation:
    """Predicted against measured, for one validation run.

    Attributes
    ----------
    window : (int, int)
        ``(M_st, M_ed)`` of the design.
    dt : float
        Sample time in seconds.
    band_rad : float
        Settling band used, rad.
    predicted_error, measured_error : ndarray, shape (M_ed+1,)
        ``Y_r - y_hat(rho*)`` and ``Y_r - y_mot`` over t = 0..M_ed, rad.
    predicted_rms_rad, measured_rms_rad : float
        Their RMS over the window.
    predicted_settling_s, measured_settling_s : float
        Settling times into the band (``inf``: not settled by M_ed).
    max_gap_rad : float
        ``max |y_hat - y_mot|`` over t = 0..M_ed.
    miss_rms_rad : float
        RMS of ``y_hat - y_mot`` over the window: how far the prediction missed.
    holds : bool
        The measured window RMS within :data:`AGREEMENT_RTOL` of the predicted one and
        the gap inside the band.
    stroke_rad : float
        The design's stroke, rad: the scale of :data:`ROUNDOFF_GAP_REL`.
    """

    window: tuple[int, int]
    dt: float
    band_rad: float
    predicted_error: np.ndarray
    measured_error: np.ndarray
    predicted_rms_rad: float
    measured_rms_rad: float
    predicted_settling_s: float
    measured_settling_s: float
    max_gap_rad: float
    miss_rms_rad: float
    holds: bool
    stroke_rad: float

    @property
    def exact_to_roundoff(self) -> bool:
        """The gap is below :data:`ROUNDOFF_GAP_REL` of the stroke: exact but for round-off."""
        return self.max_gap_rad <= ROUNDOFF_GAP_REL * abs(self.stroke_rad)

    def summary(self, unit: str = "rad") -> str:
        """The comparison as a few readable lines (SI prefixes of ``unit``, ms).

        Parameters
        ----------
        unit : str
            The position unit of the signals (default ``"rad"``).

        Returns
        -------
        str
        """

        def ms(v: float) -> str:
            return f"{v * 1e3:.3f} ms" if math.isfinite(v) else "not settled by M_ed"

        if self.exact_to_roundoff:
            floor = format_si(ROUNDOFF_GAP_REL * abs(self.stroke_rad), unit)
            rel = f"{ROUNDOFF_GAP_REL:.0e}".replace("e-0", "e-")
            gap = f"< {rel} x stroke ({floor}, round-off: the prediction is exact)"
        else:
            gap = format_si(self.max_gap_rad, unit)
        verdict = (
            "the prediction holds"
            if self.holds
            else "the prediction does NOT hold: the plant is not the one the design saw (nonlinearity, "
            "noise, drift) or the run was not made with this F_a; validate before trusting a redesign"
        )
        return "\n".join(
            [
                f"validation over the window {self.window[0]}..{self.window[1]} "
                f"(band +-{format_si(self.band_rad, unit)})",
                f"  window RMS   predicted {format_si(self.predicted_rms_rad, unit)}, measured "
                f"{format_si(self.measured_rms_rad, unit)}",
                f"  settling     predicted {ms(self.predicted_settling_s)}, measured {ms(self.measured_settling_s)}",
                f"  max |y_hat - y_mot| {gap} over t = 0..M_ed",
                f"  verdict      {verdict}",
            ]
        )

    def __str__(self) -> str:
        return self.summary()


def validate_run(fa: FAFile, y_mot: object, *, band_rad: float = SETTLING_BAND_RAD) -> Validation:
    """Compare the prediction stored in ``fa`` with a run measured with that F_a active.

    Parameters
    ----------
    fa : FAFile
        The design (FA.json, :func:`ddff.load_fa`): its ``window``, ``stroke_rad`` and
        ``predicted_error_rad``.
    y_mot : array_like, shape (>= M_ed+1,)
        Measured motor position of the validation run, rad, t = 0 the start of the move.
    band_rad : float
        Settling band, rad (default +-13.2 urad).

    Returns
    -------
    Validation

    Raises
    ------
    DDFFInputError
        The file holds no prediction, or the run is shorter than the window.
    """
    if not isinstance(fa, FAFile):
        raise DDFFInputError(f"fa must be an FAFile (ddff.load_fa), got {type(fa).__name__}")
    band = positive_float("band_rad", band_rad)
    if not fa.has_prediction:
        raise DDFFInputError(f"{fa.source}: holds no prediction (predicted_error_rad, window, stroke_rad)")
    pe, window, stroke = fa.doc["predicted_error_rad"], fa.doc["window"], fa.doc["stroke_rad"]
    m_st, m_ed = int(window[0]), int(window[1])
    pred = np.asarray(pe, dtype=float)
    if pred.size != m_ed + 1:
        raise DDFFInputError(f"{fa.source}: predicted_error_rad has {pred.size} samples, its window needs {m_ed + 1}")
    y = as_signal("y_mot", y_mot)
    if y.size < m_ed + 1:
        raise DDFFInputError(f"y_mot has {y.size} samples; the design's window needs t = 0..{m_ed} ({m_ed + 1})")
    meas = float(stroke) - y[: m_ed + 1]
    p_rms, m_rms = window_rms(pred, (m_st, m_ed)), window_rms(meas, (m_st, m_ed))
    gap = float(np.max(np.abs(meas - pred)))
    # both verdicts on computed numbers, each within its round-off of the limit the boundary's
    # (holds): the errors are differences of positions of magnitude `scale`, good to ROUNDOFF
    # of it, and an RMS of n of them adds its sum's n eps / 2
    scale = max(abs(float(stroke)), float(np.max(np.abs(y[: m_ed + 1]))), float(np.max(np.abs(pred))))
    n = m_ed - m_st + 1
    rms_tol = ROUNDOFF * scale + 0.5 * n * EPS * (m_rms + p_rms)
    agrees = side(abs(m_rms - p_rms), AGREEMENT_RTOL * max(p_rms, 1e-300), rms_tol) <= 0
    holds = bool(agrees and not outside_band(np.array([gap]), band, scale)[0])
    pred.flags.writeable = False
    meas.flags.writeable = False
    return Validation(
        window=(m_st, m_ed),
        dt=fa.dt,
        band_rad=band,
        predicted_error=pred,
        measured_error=meas,
        predicted_rms_rad=p_rms,
        measured_rms_rad=m_rms,
        predicted_settling_s=settling_time(pred, dt=fa.dt, band_rad=band),
        measured_settling_s=settling_time(meas, dt=fa.dt, band_rad=band),
        max_gap_rad=gap,
        miss_rms_rad=window_rms(meas - pred, (m_st, m_ed)),
        holds=bool(holds),
        stroke_rad=float(stroke),
    )


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
