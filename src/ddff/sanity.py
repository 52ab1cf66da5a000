"""Is a learning run fit to design from? Checks on ``r`` and ``y_mot`` before the design.

The prediction of eq. (10) is exact for a loop at rest at zero before t = 0, with ``r``
the reference the loop followed and ``y_mot`` the motor position it measured. A file
with the wrong columns, units or extent gives a design that looks fine and is wrong, so
:func:`check_learning_runs` refuses what cannot be right and warns about what is merely
unusual (``docs/checks.md`` lists every check and what ddff cannot detect):

========================================  ======  ==========================================
finding                                   action  why
========================================  ======  ==========================================
``r`` does not move (all samples equal)   error   nothing to design: the cost is the
                                                  measured error itself
not at rest at t = 0 (``|r(0)|`` or       error   the prediction assumes zero initial state;
``|y_mot(0)|`` above 1 % of the stroke)           a record cut mid-move, or an offset that
                                                  was not subtracted, makes it wrong
``y_mot`` does not follow ``r`` (settled  error   wrong sign, a different unit (urad vs
level of ``y_mot`` / final ``r`` outside          rad), or the wrong column: the loop tracks
0.5..2, or negative)                              its reference to a few per cent
``r`` rougher than ``y_mot`` (10x the     warning ``r`` and ``y_mot`` swapped? A reference
median second difference)                         is a model output, a measurement carries
                                                  noise; but a user may have a noisy
                                                  reference on purpose
``r`` still moving at the end of the      warning the move was not recorded to its end; a
record                                            user tracking a continuous trajectory may
                                                  want exactly that
``y_mot`` still moving at the end of the  warning the record was cut while the axis still
record (by more than 1 % of the stroke            rang, or it drifts after the move: what
and its noise)                                    follows is not in the data; but a user
                                                  may record a short tail on purpose
========================================  ======  ==========================================

The thresholds are module constants, documented below. Each check compares a computed
figure (a span, a ratio, a mean, a median of differences) with :func:`ddff._checks.side`
and its round-off: values of magnitude ``max |r|`` are good to
:data:`ddff._checks.ROUNDOFF` of it, so a figure within that of its threshold gets the
threshold's own verdict (a span of a few ulps is no move, a level of exactly 0.5 times
``r`` follows it).
"""

from __future__ import annotations

import numpy as np

from ._checks import EPS, ROUNDOFF, as_signal, checked_api, side, warn
from .errors import DataWarning, RunDataError

__all__ = [
    "check_learning_runs",
    "check_follows",
    "REST_TOL",
    "FOLLOW_RANGE",
    "ROUGHNESS_RATIO",
    "END_MOTION_TOL",
    "END_SETTLE_TOL",
]

#: ``|r(0)|`` and ``|y_mot(0)|`` above this fraction of ``max |r|``: not at rest at t = 0.
REST_TOL = 0.01
#: Accepted range of (settled level of ``y_mot``) / (final ``r``) over the window end.
FOLLOW_RANGE = (0.5, 2.0)
#: ``r`` this many times rougher (median |second difference|) than ``y_mot``: swapped?
ROUGHNESS_RATIO = 10.0
#: ``r`` changing by more than this fraction of ``max |r|`` over the last samples: still moving.
END_MOTION_TOL = 1e-3
#: ``y_mot`` moving by more than this fraction of ``max |r|`` at the end of the record
#: (and more than its noise and quantization): not settled. 1 % of the stroke is 5-20 urad
#: for the paper's 0.5-2 mrad, about its 13.2 urad band; the twin's runs, whose friction
#: still moves ``y_mot`` by 2-3 urad at the end of the window, stay below 0.6 %.
END_SETTLE_TOL = 1e-2
#: Noise allowance of the settling check: this many noise RMS (estimated from the mean
#: ``|second difference|`` of the record's end, ``sqrt(6) sqrt(2/pi)`` RMS for white noise).
_NOISE_SIGMAS = 4.0


def _runs_word(rows: np.ndarray, n_runs: int) -> str:
    if n_runs == 1:
        return ""
    shown = ", ".join(str(int(i)) for i in rows[:5])
    more = f" (and {rows.size - 5} more)" if rows.size > 5 else ""
    return f"run{'s' if rows.size > 1 else ''} {shown}{more} (of {n_runs}): "


#: Records longer than this are judged on :data:`_ROUGH_BLOCKS` evenly spread pieces.
_ROUGH_SAMPLES = 1 << 12
_ROUGH_BLOCKS = 16


def _roughness(x: np.ndarray) -> np.ndarray:
    """Median ``|second difference|`` per row; of a long record, of 16 evenly spread pieces
    of 256 consecutive samples (a warning's heuristic need not read 1e7 samples twice: the
    median of 4,096 values is known to a few per cent, the threshold is a factor 10)."""
    m = x.shape[1]
    if m <= _ROUGH_SAMPLES:
        return np.median(np.abs(np.diff(x, 2, axis=1)), axis=1)
    size = _ROUGH_SAMPLES // _ROUGH_BLOCKS
    starts = np.linspace(0, m - size, _ROUGH_BLOCKS).astype(int)
    pieces = x[:, starts[:, None] + np.arange(size)]  # (runs, pieces, size), one gather
    return np.median(np.abs(np.diff(pieces, 2, axis=2)).reshape(x.shape[0], -1), axis=1)


def check_learning_runs(r: np.ndarray, y_mot: np.ndarray, window: tuple[int, int]) -> None:
    """Refuse learning runs the design cannot use; warn about unusual ones.

    Parameters
    ----------
    r, y_mot : ndarray, shape (runs, M)
        References and measured motor positions, rad, one run per row. ``y_mot`` finite
        (checked by the caller); ``r`` is checked here, with its max and min.
    window : (int, int)
        ``(M_st, M_ed)`` of the design (valid for ``M`` samples).

    Raises
    ------
    RunDataError
        ``r`` does not move, the record does not start at rest, or ``y_mot`` does not
        follow ``r``; the message names the runs (for more than one) and the numbers.

    Warns
    -----
    DataWarning
        ``r`` looks rougher than ``y_mot`` (swapped columns?), ``r`` still moves at the
        end of the record, or ``y_mot`` still moves at the end of the record (by more
        than :data:`END_SETTLE_TOL` of the stroke and its noise: a record cut while the
        axis rings, or a drift).
    """
    n_runs, m = y_mot.shape
    m_st, m_ed = window
    r_max, r_min = np.max(r, axis=1), np.min(r, axis=1)  # two passes, no |r| temporary
    bad_r = np.flatnonzero(~(np.isfinite(r_max) & np.isfinite(r_min)))  # a NaN or an infinity
    if bad_r.size:
        i = int(bad_r[0])
        as_signal("r" if n_runs == 1 else f"r[{i}]", r[i])  # raises, naming the sample
    peak = np.maximum(r_max, -r_min)
    span = r_max - r_min
    still = np.flatnonzero(~(side(span, 0.0, ROUNDOFF * peak) > 0))  # a span of a few ulps is no move
    if still.size:
        i = int(still[0])
        every = f"{float(r[i, 0])!r}" + ("" if span[i] == 0.0 else f" to round-off (they span {span[i]:.3g})")
        raise RunDataError(
            f"{_runs_word(still, n_runs)}r does not move (every sample is {every}): there is nothing "
            "to design; is the column r the position reference of the move?"
        )
    start = np.maximum(np.abs(r[:, 0]), np.abs(y_mot[:, 0]))
    moving = np.flatnonzero(side(start, REST_TOL * peak, ROUNDOFF * peak) > 0)
    if moving.size:
        i = int(moving[0])
        raise RunDataError(
            f"{_runs_word(moving, n_runs)}the record does not start at rest at 0: r(0) = {r[i, 0]:.4g} rad, "
            f"y_mot(0) = {y_mot[i, 0]:.4g} rad against a stroke of {peak[i]:.4g} rad; the prediction assumes "
            "the loop at rest at 0 before t = 0: start the record before the move and subtract the starting "
            "position from r and y_mot"
        )
    check_follows(r, y_mot, window, name="y_mot", peak=peak)
    if m >= 4:
        # median |second difference|: zero for a reference that is exactly settled most of
        # the time, the noise level for a measurement
        rough_r, rough_y = _roughness(r), _roughness(y_mot)
        # a second difference of values of magnitude `peak` is good to 4 ROUNDOFF of it: a
        # roughness below that is round-off, not roughness
        tol_rough = 4.0 * ROUNDOFF * peak
        swapped = np.flatnonzero(side(rough_r, ROUGHNESS_RATIO * rough_y, tol_rough * (1.0 + ROUGHNESS_RATIO)) > 0)
        if swapped.size:
            i = int(swapped[0])
            how = (
                f"{rough_r[i] / rough_y[i]:.3g} times rougher than y_mot"
                if side(rough_y[i], 0.0, tol_rough[i]) > 0
                else "rough while y_mot is exactly smooth"
            )
            warn(
                f"{_runs_word(swapped, n_runs)}r is {how} (median |second difference| {rough_r[i]:.3g} vs "
                f"{rough_y[i]:.3g} rad): are the columns r and y_mot swapped? A reference is a model output, "
                "a measurement carries noise",
                DataWarning,
            )
    k = max(2, min(20, (m - 1 - m_ed) // 2)) if m - 1 > m_ed else 2
    drift = np.abs(r[:, -1] - r[:, -k])
    moving_end = np.flatnonzero(side(drift, END_MOTION_TOL * peak, ROUNDOFF * peak) > 0)
    if moving_end.size:
        i = int(moving_end[0])
        warn(
            f"{_runs_word(moving_end, n_runs)}r still moves at the end of the record (by {drift[i]:.3g} rad over "
            f"its last {k} samples): was the move recorded to its end?",
            DataWarning,
        )
    _check_settled(r, y_mot, peak, m_ed, skip=moving_end)


def _check_settled(r: np.ndarray, y: np.ndarray, peak: np.ndarray, m_ed: int, *, skip: np.ndarray) -> None:
    """Warn about runs whose ``y`` still moves at the end of the record (not ``skip``: runs
    whose ``r`` still moves, already warned about).

    Two measures of motion, each against :data:`END_SETTLE_TOL` of the stroke or the
    noise, whichever is larger: the range (max - min) of the last ``2k`` samples (``k`` =
    1/8 of the record, 2 to 20), which a record cut while the axis approaches or rings
    has; and, when the record goes on for at least ``4k`` samples after the window's end
    ``M_ed``, the change of the mean of ``k`` samples from the middle of that tail to its
    end (a drift or a creep after the move). A steady offset from ``r`` is no motion (that
    is :func:`check_follows`' business). The noise is the RMS ``sigma`` from the mean
    ``|second difference|`` of the last ``2k`` samples (which a drift does not raise) and
    the smallest step ``q`` of those samples (an encoder's quantization): ``8 sigma + 2 q``
    for the range, ``4 sigma + q`` for the change of a mean.
    """
    n_runs, m = y.shape
    k = max(2, min(20, m // 8))
    if m < 2 * k:
        return
    tail = y[:, -2 * k :]
    spread = np.max(tail, axis=1) - np.min(tail, axis=1)
    drift = np.zeros(n_runs)
    if m - 1 - m_ed >= 4 * k:
        mid = (m_ed + 1 + m) // 2 - k // 2
        drift = np.abs(np.mean(tail[:, k:], axis=1) - np.mean(y[:, mid : mid + k], axis=1))
    steps = np.abs(np.diff(tail, axis=1))
    noise = np.mean(np.abs(np.diff(tail, 2, axis=1)), axis=1) / (np.sqrt(6.0) * np.sqrt(2.0 / np.pi))
    quantum = np.min(np.where(steps > 0.0, steps, np.inf), axis=1)
    quantum = np.where(np.isfinite(quantum), quantum, 0.0)
    floor = END_SETTLE_TOL * peak
    tol_spread = np.maximum(floor, 2.0 * (_NOISE_SIGMAS * noise + quantum))
    tol_drift = np.maximum(floor, _NOISE_SIGMAS * noise + quantum)
    scale = np.maximum(peak, np.max(np.abs(tail), axis=1))  # the magnitude the spread and drift are differences of
    ringing = side(spread, tol_spread, ROUNDOFF * scale) > 0
    drifting = side(drift, tol_drift, ROUNDOFF * scale) > 0
    bad = np.flatnonzero((ringing | drifting) & ~np.isin(np.arange(n_runs), skip))
    if bad.size:
        i = int(bad[0])
        if drifting[i]:
            how = (
                f"the mean of {k} samples moved by {drift[i]:.3g} rad from the middle of the record's tail "
                f"after M_ed to its end (tolerance {tol_drift[i]:.3g} rad)"
            )
        else:
            how = f"its last {2 * k} samples span {spread[i]:.3g} rad (tolerance {tol_spread[i]:.3g} rad)"
        warn(
            f"{_runs_word(bad, n_runs)}y_mot has not settled at the end of the record: {how}, against a stroke "
            f"of {peak[i]:.4g} rad; was the record cut while the axis still rang, or does it drift? The design "
            "sees only the record",
            DataWarning,
        )


def check_follows(
    r: np.ndarray, y: np.ndarray, window: tuple[int, int], *, name: str = "y_mot", peak: np.ndarray | None = None
) -> None:
    """Refuse an output ``y`` that does not follow ``r``: its settled level over the window's
    end outside :data:`FOLLOW_RANGE` times the final ``r`` (for a move back to 0, the
    least-squares gain of ``y`` on ``r`` instead).

    Parameters
    ----------
    r, y : ndarray, shape (runs, M)
        References and one measured output (the motor, the mirror), one run per row.
    window : (int, int)
        ``(M_st, M_ed)``.
    name : str
        The output's name in the message (``"y_mot"``, ``"y_mir"``).
    peak : ndarray, shape (runs,), optional
        ``max |r|`` per run, if known.

    Raises
    ------
    RunDataError
        The wrong sign, another unit, the wrong column, or a loop that does not track.
    """
    n_runs = y.shape[0]
    m_st, m_ed = window
    if peak is None:
        peak = np.maximum(np.max(r, axis=1), -np.min(r, axis=1))
    tail = slice(max(m_st, m_ed - max(2, (m_ed - m_st) // 10)), m_ed + 1)
    r_end = r[:, m_ed]
    level = np.mean(y[:, tail], axis=1)
    usable = np.abs(r_end) > 0.1 * peak  # a move that returns to 0 is judged by its gain instead
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = level / np.where(usable, r_end, 1.0)
        back = np.flatnonzero(~usable)
        if back.size:  # the least-squares gain, only where it is needed (two passes over the record)
            if back.size == n_runs:  # views, not a fancy-indexed copy of the whole record
                rb, yb = r[:, : m_ed + 1], y[:, : m_ed + 1]
            else:
                rb, yb = r[back, : m_ed + 1], y[back, : m_ed + 1]
            ratio[back] = np.einsum("ij,ij->i", rb, yb) / np.einsum("ij,ij->i", rb, rb)
    lo, hi = FOLLOW_RANGE
    # the ratio of a mean (or a dot product) of n values to r: good to ROUNDOFF and n eps / 2
    # of itself; at either end of the range to round-off it follows (the range is inclusive)
    n = max(tail.stop - tail.start, m_ed + 1)
    tol = (ROUNDOFF + 0.5 * n * EPS) * np.abs(ratio)
    bad = np.flatnonzero(~((side(ratio, lo, tol) >= 0) & (side(ratio, hi, tol) <= 0)))
    if bad.size:
        i = int(bad[0])
        hint = (
            "the wrong sign"
            if side(ratio[i], 0.0, tol[i]) < 0
            else "a different unit (the design wants rad)"
            if abs(ratio[i]) > 10 or abs(ratio[i]) < 0.1
            else "the wrong column, or a loop that does not track"
        )
        raise RunDataError(
            f"{_runs_word(bad, n_runs)}{name} does not follow r: its settled level is {ratio[i]:.4g} times the final "
            f"r (expected {lo:g}..{hi:g}); {hint}?"
        )


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
