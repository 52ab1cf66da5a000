"""Identify the modal model eq. (1) from a measured FRF (the paper's Table II, Fig. 2).

Pipeline of :func:`fit_modal` (``docs/identify.md`` has the reasoning and numbers):

1. Divide out what is known and not part of eq. (1): the zero-order hold's amplitude
   droop ``sinc(f dt)`` of a sampled measurement (its half-sample delay stays and
   becomes part of the equivalent dead time ``L``, as in the paper) and, if given, a
   known extra lag (the amplifier's current loop ``1 / (1 + s / w_a)``).
2. Remove a known dead time, or estimate it from the phase slope: eq. (1) without its
   delay is real up to the modal damping, so ``L`` minimises
   ``sum v_k sin^2(phase_k + w_k L)`` (insensitive to the 180 degree jumps at modes).
3. Weighted, relaxed vector fitting with the rigid-body double pole fixed at 0
   (:func:`ddff.vectfit.vector_fit`); spurious poles are classified and dropped
   (:func:`ddff.vectfit.classify_poles`), the residues refitted without them.
4. Poles and residues to the modal form: ``w_i = |a_i|``, ``zeta_i = -Re a_i / |a_i|``;
   the gain and the coefficients by the least-squares projection of the data onto
   ``K (1/s^2 + sum (k_i + c_i s) / (s^2 + 2 zeta_i w_i s + w_i^2))`` (``residues=
   "complex"``, the default: a pole pair's residue may be complex, as non-proportional
   damping or a sensor away from the actuator make it) or onto eq. (1) itself (``"real"``:
   ``c_i = 0``). Several responses of one input (motor, mirror) share the modes.
5. An estimated ``L`` is refined on the fit residual, and (``refine=True``) all
   nonlinear parameters ``(w_i, zeta_i, L)`` are polished by weighted nonlinear least
   squares with the linear coefficients solved at every step (variable projection).
6. Model-structure verdicts: no rigid body, a modal misfit far above the vector fit's,
   a mode outside the band are errors (warnings with ``force=True``). The plant is
   eq. (1): ``K``, ``w_i``, ``zeta_i``, ``k_i``; the ``c_i`` are reported as s-parts.

Only ``K_sa / J`` is identifiable from an FRF; ``J`` is taken from ``inertia_kgm2``
and ``K_sa = gain * J``.
"""

from __future__ import annotations

import functools
import inspect
import itertools
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ._checks import (
    ROUNDOFF,
    as_frequencies,
    checked_api,
    checked_call,
    integer,
    nonnegative_float,
    positive_float,
    side,
    warn,
)
from ._compat import warn_renamed
from ._lazy import optimize
from ._lstsq import solution_roundoff
from .errors import DDFFInputError, IdentificationWarning
from .frf import FRFData
from .plant import ModalPlant, Mode, modal_columns
from .vectfit import PoleVerdict, VectorFit, classify_poles, vector_fit

__all__ = [
    "IdentificationResult",
    "OutputFit",
    "IdentificationWarning",
    "fit_modal",
    "identify_twin",
    "estimate_dead_time",
    "frf_weights",
    "known_factors",
    "relative_errors",
    "latency_dead_time",
    "TWIN_FIT_BAND_HZ",
]

#: Fit band of :func:`identify_twin`: below 300 Hz the twin's Coulomb friction acts as
#: an amplitude-dependent damping of the rigid body (``T_c / (J v)`` rad/s), above 10 kHz
#: the response is 20-40 dB below the modes and noisy (docs/identify.md).
TWIN_FIT_BAND_HZ = (300.0, 10e3)


def frf_weights(frf: FRFData, *, floor: float = 1e-3) -> np.ndarray:
    """Least-squares weights ``1 / (|H| sqrt(floor^2 + e^2))`` for ``frf``.

    ``e = sqrt((1 - g2) / (2 n g2))`` is the normalised random error of an FRF estimate
    with coherence ``g2`` from ``n`` averages (Bendat and Piersol); ``floor`` is the
    relative accuracy expected of the model itself, so a perfectly coherent point does
    not get an infinite weight. Without coherence every point gets ``1 / (|H| floor)``:
    the fit is then in relative error.

    Parameters
    ----------
    frf : FRFData
        The measured response; its ``coherence`` and ``n_averages`` (1 when unknown)
        set the random-error term. No response value may be zero.
    floor : float, default 1e-3
        Relative model accuracy (dimensionless, > 0): the smallest relative error
        any point is weighted for.

    Returns
    -------
    ndarray, shape (K,)
        One positive weight per frequency, in ``1 / unit`` of the response (a
        weighted residual ``weight * (H_model - H)`` is in expected errors).

    Raises
    ------
    DDFFInputError
        If ``floor`` is not > 0 or the response has a zero.
    """
    if not isinstance(frf, FRFData):
        raise DDFFInputError(f"frf must be an FRFData, got {type(frf).__name__}")
    fl = positive_float("floor", floor)
    mag = np.abs(frf.response)
    if np.any(mag == 0):
        raise DDFFInputError("frf.response has a zero; relative weights are undefined")
    if frf.coherence is None:
        return 1.0 / (mag * fl)
    g2 = np.clip(frf.coherence, 1e-12, 1.0)
    n = frf.n_averages or 1
    e2 = (1.0 - g2) / (2.0 * n * g2)
    return 1.0 / (mag * np.sqrt(fl**2 + e2))


def known_factors(freq_hz: object, *, zoh_dt_s: float | None, known_lag_hz: float | None) -> np.ndarray:
    """Known factors divided out before fitting: ``sinc(f dt)`` and ``1/(1 + j f/f_a)``.

    Parameters
    ----------
    freq_hz : array_like
        Frequencies in Hz, any shape.
    zoh_dt_s : float or None
        Sample time in s of a zero-order hold whose amplitude droop ``sinc(f dt)`` is
        included (> 0; its half-sample delay is not); None: no ZOH factor.
    known_lag_hz : float or None
        Bandwidth ``f_a`` in Hz of a known first-order lag ``1 / (1 + j f / f_a)``
        (> 0); None: no lag factor.

    Returns
    -------
    ndarray of complex, same shape as ``freq_hz``
        The product of the factors (all ones when both are None).
    """
    f = as_frequencies("freq_hz", freq_hz)
    g = np.ones(f.shape, complex)
    if zoh_dt_s is not None:
        dt = positive_float("zoh_dt_s", zoh_dt_s)
        with np.errstate(over="ignore", invalid="ignore"):
            g = g * np.sinc(f * dt)
        _check_factor(g, f, "zoh_dt_s", dt, "s")
    if known_lag_hz is not None:
        fa = positive_float("known_lag_hz", known_lag_hz)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            lag = 1.0 / (1.0 + 1j * f / fa)
        _check_factor(lag, f, "known_lag_hz", fa, "Hz")
        g = g * lag
    return g


#: Smallest ``|factor|`` :func:`known_factors` divides a response by: 1e-6 (-120 dB). A
#: response attenuated by more than that by a known factor was not measured through it: the
#: divided data would be noise amplified a million times (or, at the limit, infinite).
_MIN_KNOWN_FACTOR = 1e-6


def _check_factor(g: np.ndarray, f: np.ndarray, name: str, value: float, unit: str) -> None:
    """Refuse a known factor that is not finite or below :data:`_MIN_KNOWN_FACTOR` at some line."""
    mag = np.where(np.isfinite(g), np.abs(g), 0.0).ravel()
    i = int(np.argmin(mag)) if mag.size else 0
    # the factor is computed in a few operations (sinc, a complex ratio): good to ROUNDOFF of
    # itself; at the limit to round-off it passes (the limit is inclusive)
    if mag.size and not side(mag[i], _MIN_KNOWN_FACTOR, ROUNDOFF * _MIN_KNOWN_FACTOR) >= 0:
        raise DDFFInputError(
            f"{name} = {value!r} {unit} makes the known factor {mag[i]:.3g} at {float(f.ravel()[i]):.6g} Hz, below "
            f"{_MIN_KNOWN_FACTOR:g} (-120 dB): dividing the response by it would amplify the data a million times "
            "or more (check the units)"
        )


#: Lag grid of :func:`estimate_dead_time`: ``1 / (40 f_max)`` steps, 20 points per
#: period ``1 / (2 f_max)`` of the fastest oscillation of its cost.
_LAG_STEPS_PER_HZ = 40.0
#: Most phase wraps ``f_max * max_dead_time_s`` of a dead-time search (a lag grid of at
#: most 4e7 points, about 1 ns each): a phase slope over more is no estimate.
_MAX_PHASE_WRAPS = 1e6
#: Most cost terms (lag grid points x lines of positive weight) of the grid search: a
#: fraction of a second at the limit (``benchmarks/README.md``, *Limits, constants and the test suite*).
_MAX_COST_TERMS = 2e9
#: Side of the square blocks of lags (baby steps x giant steps) of the grid search.
_LAG_BLOCK = 1024
#: Complex elements of a block of lags x lines (4 MiB).
_LINE_BLOCK = 2**18


def _dead_time_grid(freq_hz: np.ndarray, max_dead_time_s: float) -> tuple[float, int]:
    """Step and size of the lag grid of :func:`estimate_dead_time`, or a DDFFInputError.

    ``freq_hz`` holds the lines with a positive weight only (those the cost depends on).
    """
    fmax = float(np.max(np.abs(freq_hz)))
    if fmax == 0.0:
        raise DDFFInputError("freq_hz must have a nonzero frequency with a positive weight for a phase slope")
    advice = (
        "give the dead time instead (dead_time_s=..., CLI --dead-time SECONDS or latency), "
        "a lower band_hz (CLI --band-hz LO HI) or a smaller max_dead_time_s"
    )
    wraps = fmax * max_dead_time_s
    if wraps > _MAX_PHASE_WRAPS:
        raise DDFFInputError(
            f"the band reaches f_max = {fmax:.6g} Hz, where a dead time up to max_dead_time_s = "
            f"{max_dead_time_s:.6g} s wraps the phase {wraps:.3g} times (at most {_MAX_PHASE_WRAPS:.0e}): "
            f"no phase-slope estimate; {advice}"
        )
    # a step > max_dead_time_s changes nothing (the bounded search spans [0, max_dead_time_s])
    step = min(1.0 / (_LAG_STEPS_PER_HZ * fmax), max_dead_time_s)
    n_grid = int(math.ceil((max_dead_time_s + step) / step))  # the length of arange(0, lmax + step, step)
    terms = float(n_grid) * freq_hz.size
    if terms > _MAX_COST_TERMS:
        raise DDFFInputError(
            f"the band reaches f_max = {fmax:.6g} Hz, so a dead-time search over 0..max_dead_time_s = "
            f"{max_dead_time_s:.6g} s needs {n_grid} lags x {freq_hz.size} lines = {terms:.3g} cost terms "
            f"(at most {_MAX_COST_TERMS:.0e}); {advice}"
        )
    return step, n_grid


def _powers(first: np.ndarray, phase: np.ndarray, out: np.ndarray) -> None:
    """Fill ``out[m] = first e^{j phase m}`` (``m = 0..n-1``, ``out`` of shape ``(n, K)``) by
    doubling: about ``log2(n)`` exponentials and ``n`` complex products (and as many
    roundings) per line."""
    n = out.shape[0]
    out[0] = first
    p = 1
    while p < n:
        q = min(p, n - p)
        np.multiply(out[:q], np.exp(1j * p * phase), out=out[p : p + q])
        p += q


def _grid_argmax(w: np.ndarray, z: np.ndarray, step: float, n_grid: int) -> int:
    """The first ``n < n_grid`` maximising ``Re sum_k z_k e^{2j w_k n step}``.

    Baby steps times giant steps: with ``n = a + s b``, the sums over a block of ``s x s``
    lags are ``Re (G B^T)``, ``G_bk = z_k e^{2j w_k s b step}``, ``B_ak = e^{2j w_k a step}``:
    one real matrix product ``[Re G, -Im G] [Re B, Im B]^T`` and ``2 s`` complex products
    per line and block (:func:`_powers`) instead of ``s^2`` exponentials. Lines go by
    blocks; the buffers, allocated once, are <= 8 MiB each whatever ``n_grid``.
    """
    s = min(_LAG_BLOCK, math.isqrt(n_grid - 1) + 1)
    kc = min(w.size, max(1, _LINE_BLOCK // s))
    n_blocks = -(-w.size // kc)
    g, b = np.empty((s, kc), complex), np.empty((s, kc), complex)
    left, right = np.empty((s, 2 * kc)), np.empty((s, 2 * kc))
    acc = np.empty((s, s))  # acc[b, a]: the lag n = a + s (c s + b)
    tmp = np.empty((s, s)) if n_blocks > 1 else acc
    best, arg = -math.inf, 0
    for c in range(-(-n_grid // (s * s))):
        for k in range(0, w.size, kc):
            wk = w[k : k + kc]
            m = wk.size
            gk, lk, rk = g[:, :m], left[:, : 2 * m], right[:, : 2 * m]
            _powers(z[k : k + kc] * np.exp(2j * step * s * s * c * wk), 2.0 * step * s * wk, gk)
            lk[:, :m] = gk.real
            np.negative(gk.imag, out=lk[:, m:])
            if c == 0 or n_blocks > 1:  # the baby steps do not depend on c
                bk = b[:, :m]
                _powers(np.ones(m), 2.0 * step * wk, bk)
                rk[:, :m], rk[:, m:] = bk.real, bk.imag
            np.matmul(lk, rk.T, out=tmp if k else acc)
            if k:
                acc += tmp
        flat = acc.ravel()  # in the order of n
        i = int(np.argmax(flat[: n_grid - c * s * s]))
        if flat[i] > best:
            best, arg = float(flat[i]), c * s * s + i
    return arg


def estimate_dead_time(
    freq_hz: object,
    response: object,
    *,
    weights: object = None,
    max_dead_time_s: float = 500e-6,
) -> float:
    """Dead time from the phase slope of a rigid body + modes response.

    Minimises ``sum_k v_k sin^2(angle H_k + w_k L)`` over ``0 <= L <= max_dead_time_s``:
    on a grid of ``1/(40 f_max)`` steps (20 points per period of the cost's fastest
    oscillation), then by a bounded scalar search to 1e-12 s around the best grid point.
    Eq. (1) without delay is real up to its damping, so the minimiser is ``L``; ``sin^2``
    has period 180 degrees, so the sign changes at resonances do not matter. ``weights``
    ``v_k`` default to 1; lines of zero weight are left out (also of ``f_max``).

    The grid search never forms the lags x lines matrix of exponentials: blocks of up
    to ``1024 x 1024`` lags are one real matrix product each (baby steps x giant steps),
    with buffers of at most 8 MiB (32 MiB in all) whatever the band, and a time
    near 0.05 ns per lag and line. A search over more than 1e6 phase wraps
    ``f_max * max_dead_time_s``, or of more than 2e9 lags x lines (0.1-0.2 s; with the
    default ``max_dead_time_s``, 10,000 lines reaching 10 MHz or more), is refused.

    Parameters
    ----------
    freq_hz : array_like, shape (K,)
        Finite frequencies in Hz (K >= 2; the grid step is ``1 / (40 f_max)``, at most
        ``max_dead_time_s``, ``f_max`` the largest ``|freq_hz|`` of a line with a
        positive weight).
    response : array_like of complex, shape (K,)
        The response whose phase is fitted (known factors already divided out), finite.
    weights : array_like, shape (K,), optional
        Finite nonnegative weights ``v_k`` of the phase misfit, not all zero; default
        all 1.
    max_dead_time_s : float, default 500e-6
        Upper bound of the search in s (> 0).

    Returns
    -------
    float
        The dead time ``L`` in s, in ``[0, max_dead_time_s]``.

    Raises
    ------
    DDFFInputError
        If ``freq_hz`` and ``response`` are not finite, 1-D of equal length >= 2,
        ``weights`` not finite, nonnegative and of that length with a positive entry,
        or ``max_dead_time_s`` is not > 0. Also, in one line naming ``f_max``,
        ``max_dead_time_s`` and what to do instead (give the dead time, lower
        ``band_hz`` or ``max_dead_time_s``), if the band and ``max_dead_time_s`` make
        the phase wrap more than 1e6 times or the search exceed 2e9 lags x lines.
    """
    f = np.asarray(freq_hz, dtype=float)
    h = np.asarray(response, dtype=complex)
    if f.shape != h.shape or f.ndim != 1 or f.size < 2:
        raise DDFFInputError(f"freq_hz and response must be 1-D of equal length, got {f.shape}, {h.shape}")
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(h))):
        raise DDFFInputError("freq_hz and response must be finite")
    v = np.ones(f.size) if weights is None else np.asarray(weights, dtype=float)
    if v.shape != f.shape:
        raise DDFFInputError(f"weights must be {f.size} finite values >= 0, not all zero, got shape {v.shape}")
    if not (np.all(np.isfinite(v)) and np.all(v >= 0) and np.any(v > 0)):
        i = np.flatnonzero(~(np.isfinite(v) & (v >= 0)))
        bad = f"{float(v[i[0]])!r} at line {int(i[0])}" if i.size else "all zero"
        raise DDFFInputError(f"weights must be {f.size} finite values >= 0, not all zero, got {bad}")
    lmax = positive_float("max_dead_time_s", max_dead_time_s)
    used = v > 0  # a zero weight leaves the cost unchanged
    step, n_grid = _dead_time_grid(f[used], lmax)
    z = v * np.exp(2j * np.angle(h))
    w = 2 * np.pi * f

    def cost(lag: float) -> float:  # sum v sin^2 = (sum v - Re sum v e^{2j(phi + w L)}) / 2
        return float(np.sum(v) - np.real(np.sum(z * np.exp(2j * w * lag)))) / 2

    best = _grid_argmax(w[used], z[used], step, n_grid) * step
    lo, hi = max(best - step, 0.0), min(best + step, lmax)
    res = optimize.minimize_scalar(cost, bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
    return float(res.x)


# --------------------------------------------------------------------------- modal LS
#: Modal forms of :func:`fit_modal`: ``"complex"`` adds ``c_i s`` to each mode's numerator.
RESIDUE_FORMS = ("complex", "real")


def _columns(s: np.ndarray, modes: np.ndarray, s_part: bool) -> np.ndarray:
    """Eq. (1)'s columns (``1/s^2``, ``1/D_i``), and ``s/D_i`` per mode for complex residues."""
    base = modal_columns(s, modes)
    return np.hstack([base, s[:, None] * base[:, 1:]]) if s_part else base


def _project(
    s: np.ndarray, h: np.ndarray, wt: np.ndarray, modes: np.ndarray, s_part: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Real LS of the modal form on fixed modes, response by response.

    ``h`` and ``wt`` of shape (R, K) (or (K,)); returns the coefficients, shape (R, p):
    ``[K, K k_1.., K c_1..]`` (the ``c`` only with ``s_part``), the weighted residuals of
    every response, concatenated (real and imaginary parts), and the round-off of each
    coefficient, shape (R, p) (:func:`ddff._lstsq.solution_roundoff` of the equilibrated
    problem over each column's scale): a gain within it of 0 is zero to round-off (a
    grounded structure's fitted ``K`` is +-1e-16 as the BLAS kernel rounds).
    """
    h2, w2 = np.atleast_2d(h), np.atleast_2d(wt)
    cols = _columns(s, modes, s_part)
    coefs, resid, tols = [], [], []
    for hr, wr in zip(h2, np.broadcast_to(w2, h2.shape), strict=True):
        a = cols * wr[:, None]
        ar = np.vstack([a.real, a.imag])
        br = np.concatenate([(wr * hr).real, (wr * hr).imag])
        scale = np.linalg.norm(ar, axis=0)
        scale[scale == 0.0] = 1.0
        y, _, _, sv = np.linalg.lstsq(ar / scale, br, rcond=None)
        x = y / scale
        res = ar @ x - br
        coefs.append(x)
        resid.append(res)
        tols.append(solution_roundoff(sv, y, res, ar.shape[0]) / scale)
    return np.array(coefs), np.concatenate(resid), np.array(tols)


def _eq1_residual(s: np.ndarray, h: np.ndarray, wt: np.ndarray, modes: np.ndarray, coefs: np.ndarray) -> np.ndarray:
    """Weighted residual (real, imaginary parts) of eq. (1) with the coefficients ``[K, K k_1..]``."""
    r = wt * (modal_columns(s, modes) @ coefs - h)
    return np.concatenate([r.real, r.imag])


def _rms(residual: np.ndarray) -> float:
    return float(math.sqrt(2.0 * np.mean(residual**2)))  # complex misfit per frequency


@dataclass(frozen=True)
class OutputFit:
    """A further response of the same input (e.g. the mirror) fitted on the motor's poles.

    ``P_r(s) = K_r (1/s^2 + sum_i k_r,i / (s^2 + 2 zeta_i w_i s + w_i^2)) e^{-sL}``, the
    modes and ``L`` shared with the motor (one structure, one actuator).

    Attributes
    ----------
    name : str
        The response's output name (``frf.output_name``, e.g. ``"y_mir"``).
    gain : float
        ``K_r`` in rad/s^2/V.
    gain_ratio : float
        ``K_r / K`` of the motor: 1 for a rigidly attached mirror seen in the same unit.
    coefficients : tuple of float
        ``k_r,i`` per mode, in the order of ``plant.modes`` (normalised by ``K_r``).
    s_parts : tuple of float
        ``c_r,i w_i / k_r,i`` per mode: the numerator's ``s`` term relative to its
        constant at the mode (0 for real residues; ``residues="real"`` does not fit it).
    rms_error : float
        Weighted RMS misfit of this response's modal form.
    frf : FRFData
        The data fitted (inside the band).
    """

    name: str
    gain: float
    gain_ratio: float
    coefficients: tuple[float, ...]
    s_parts: tuple[float, ...]
    rms_error: float
    frf: FRFData


@dataclass(frozen=True, eq=False)
class IdentificationResult:
    """The identified eq. (1) model and how it was obtained.

    Attributes
    ----------
    plant : ModalPlant
        The identified model (``ksa_nm_per_v = gain * inertia_kgm2``); with further
        responses fitted, each mode's ``mirror_coefficient`` is the first further
        response's coefficient.
    frf : FRFData
        The data fitted (inside ``band_hz``), the motor's.
    band_hz : (float, float)
        Fitted band.
    vf : VectorFit
        The final vector fit, every pole (spurious ones included), one row of residues
        per response.
    verdicts : tuple of PoleVerdict
        Per pole of ``vf``: mode or spurious and why.
    dead_time_s : float
        ``plant.dead_time_s``.
    dead_time_source : str
        ``"given"``, ``"phase slope"`` or ``"phase slope, refined by the fit"``.
    dead_time_phase_slope_s : float
        The phase-slope estimate (nan when the dead time was given).
    zoh_dt_s, known_lag_hz : float or None
        Known factors divided out before fitting (see :func:`known_factors`).
    rms_error : float
        Weighted RMS misfit of the motor's final eq. (1) model (:attr:`plant`) with the
        weights of :func:`frf_weights`: 1 means one expected error (the model floor or
        the coherence-predicted random error) per frequency.
    rms_error_vf : float
        Same for the rational vector fit with its spurious poles (a lower bound).
    refined : bool
        Whether the nonlinear least-squares polish ran.
    measurement : FRFMeasurement or None
        The measurement behind ``frf`` when :func:`identify_twin` made it.
    residues : str
        The modal form fitted: ``"complex"`` (each mode ``(K k_i + K c_i s) / D_i``) or
        ``"real"`` (eq. (1) itself).
    s_parts : tuple of float
        The motor's ``c_i w_i / k_i`` per mode (see :class:`OutputFit`); eq. (1), and
        so :attr:`plant`, keeps ``k_i`` and drops ``c_i``.
    outputs : tuple of OutputFit
        The further responses fitted on the same poles (e.g. the mirror).
    rms_error_relative : float
        RMS relative misfit ``|H_model - H| / |H|`` of the motor's modal form as fitted.
    rms_error_vf_relative : float
        The same of the vector fit.
    notes : tuple of str
        Model-structure findings passed with ``force=True`` (each also warned).
    rms_error_modal : float
        Weighted RMS misfit of the motor's modal form as fitted (with the ``c_i s``
        terms for complex residues; equal to ``rms_error`` for ``"real"``).
    """

    plant: ModalPlant
    frf: FRFData
    band_hz: tuple[float, float]
    vf: VectorFit
    verdicts: tuple[PoleVerdict, ...]
    dead_time_s: float
    dead_time_source: str
    dead_time_phase_slope_s: float
    zoh_dt_s: float | None
    known_lag_hz: float | None
    rms_error: float
    rms_error_vf: float
    refined: bool
    measurement: Any = None
    residues: str = "complex"
    s_parts: tuple[float, ...] = ()
    outputs: tuple[OutputFit, ...] = ()
    rms_error_relative: float = math.nan
    rms_error_vf_relative: float = math.nan
    notes: tuple[str, ...] = ()
    rms_error_modal: float = math.nan

    @property
    def dropped(self) -> tuple[PoleVerdict, ...]:
        """The poles not taken as modes."""
        return tuple(v for v in self.verdicts if not v.is_mode)

    def freqresp(self, freq_hz: object, output: int = 0) -> np.ndarray:
        """The model as the measurement sees it: eq. (1) times the known factors.

        Parameters
        ----------
        freq_hz : array_like
            Frequencies in Hz (> 0).
        output : int
            0 (default): the motor, ``plant.freqresp``; ``i >= 1``: ``outputs[i - 1]``
            (its gain and coefficients on the shared modes and dead time).

        Returns
        -------
        ndarray of complex
        """
        g = known_factors(freq_hz, zoh_dt_s=self.zoh_dt_s, known_lag_hz=self.known_lag_hz)
        output = integer("output", output, minimum=0)
        if output == 0:
            return self.plant.freqresp(freq_hz) * g
        if output > len(self.outputs):
            raise DDFFInputError(f"output must be 0..{len(self.outputs)} (the motor and the further responses)")
        out = self.outputs[output - 1]
        modes = tuple(replace(m, coefficient=k) for m, k in zip(self.plant.modes, out.coefficients, strict=True))
        other = replace(self.plant, ksa_nm_per_v=out.gain * self.plant.inertia_kgm2, modes=modes)
        return other.freqresp(freq_hz) * g

    def response(self, freq_hz: object) -> np.ndarray:
        """Deprecated alias of :meth:`freqresp`."""
        warn_renamed("IdentificationResult.response", "IdentificationResult.freqresp")
        return self.freqresp(freq_hz)

    def report(self) -> str:
        """Deprecated alias of :meth:`summary`."""
        warn_renamed("IdentificationResult.report", "IdentificationResult.summary")
        return self.summary()

    def __str__(self) -> str:
        return self.summary()

    def summary(self) -> str:
        """A readable summary (parameters, dead time, dropped poles, misfit)."""
        p = self.plant
        lines = [
            f"eq. (1) fitted on {self.frf.freq_hz.size} lines, {self.band_hz[0]:g}-{self.band_hz[1]:g} Hz"
            + (f", {1 + len(self.outputs)} responses with shared poles" if self.outputs else ""),
            f"  gain K_sa/J = {p.gain:.6g} rad/s^2/V (K_sa = {p.ksa_nm_per_v:.6g} N m/V at "
            f"J = {p.inertia_kgm2:.6g} kg m^2)",
            f"  dead time L = {p.dead_time_s * 1e6:.3f} us ({self.dead_time_source})",
        ]
        for i, m in enumerate(p.modes, start=1):
            extra = f", s-part {self.s_parts[i - 1]:+.2%}" if self.residues == "complex" and self.s_parts else ""
            lines.append(f"  mode {i}: f = {m.freq_hz:.2f} Hz, zeta = {m.damping:.4g}, k = {m.coefficient:.4g}{extra}")
        for out in self.outputs:
            ks = ", ".join(f"{k:.4g}" for k in out.coefficients)
            lines.append(
                f"  {out.name}: gain {out.gain:.6g} rad/s^2/V ({out.gain_ratio:.4g} x the motor's), k = [{ks}], "
                f"weighted RMS misfit {out.rms_error:.3g}"
            )
        for v in self.dropped:
            lines.append(f"  dropped pole at {v.freq_hz:.5g} Hz (zeta {v.damping:.3g}): {v.reason}")
        known = [f"ZOH droop at dt = {self.zoh_dt_s:g} s"] if self.zoh_dt_s else []
        known += [f"lag at {self.known_lag_hz:g} Hz"] if self.known_lag_hz else []
        lines.append(f"  divided out: {', '.join(known) or 'nothing'}")
        complex_form = self.residues == "complex" and math.isfinite(self.rms_error_modal)
        lines.append(
            f"  weighted RMS misfit: eq. (1) {self.rms_error:.3g}"
            + (f", modal form with complex residues {self.rms_error_modal:.3g}" if complex_form else "")
            + f", rational fit {self.rms_error_vf:.3g}"
            + (" (after the nonlinear polish)" if self.refined else "")
        )
        if math.isfinite(self.rms_error_relative):
            form = "modal form" if complex_form else "eq. (1)"
            lines.append(
                f"  RMS relative misfit: {form} {self.rms_error_relative:.3g}, rational fit "
                f"{self.rms_error_vf_relative:.3g}"
            )
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


def _pole_modes(verdicts: list[PoleVerdict], idx: list[int] | tuple[int, ...]) -> np.ndarray:
    """(w, zeta) rows of the poles ``idx``."""
    return np.array([[abs(verdicts[i].pole), verdicts[i].damping] for i in idx]).reshape(-1, 2)


def _keep_modes(
    verdicts: tuple[PoleVerdict, ...],
    n_modes: int | None,
    s: np.ndarray,
    h: np.ndarray,
    w: np.ndarray,
    s_part: bool,
) -> tuple[np.ndarray, list[PoleVerdict]]:
    """The modes to keep: all that pass, or the ``n_modes`` that fit the modal form best.

    With more candidates than ``n_modes``, every subset of ``n_modes`` is projected onto
    the modal form (every response) and the one with the smallest weighted residual (and
    a motor gain positive beyond its round-off) wins: a pole that only patches a distorted band loses to a
    real resonance.
    """
    out = list(verdicts)
    idx = [i for i, v in enumerate(out) if v.is_mode]
    if n_modes is not None and len(idx) > n_modes:
        if math.comb(len(idx), n_modes) > _MAX_SUBSETS:  # too many subsets: the strongest modes
            best = tuple(sorted(sorted(idx, key=lambda i: -out[i].contribution)[:n_modes]))
        else:
            scored = []
            for sub in itertools.combinations(idx, n_modes):
                coefs, resid, tols = _project(s, h, w, _pole_modes(out, sub), s_part)
                positive = side(coefs[0, 0], 0.0, tols[0, 0]) > 0  # a gain zero to round-off is not
                scored.append((not positive, float(np.sum(resid**2)), sub))
            best = min(scored)[2]
        for i in set(idx) - set(best):
            v = out[i]
            out[i] = PoleVerdict(
                v.pole, v.freq_hz, v.damping, v.contribution, False, f"not among the best n_modes={n_modes}"
            )
        idx = list(best)
    mask = np.zeros(len(out), bool)
    mask[idx] = True
    return mask, out


@dataclass(frozen=True)
class _FitSettings:
    """The vector-fitting and mode-selection settings of one :func:`fit_modal` (private)."""

    n_pairs: int
    n_iter: int
    band: tuple[float, float]
    n_modes: int | None
    max_damping: float
    min_contribution: float
    s_part: bool


def _vf_modes(s, f, h, w, cfg: _FitSettings):
    fit = vector_fit(f, h, n_pairs=cfg.n_pairs, weights=w, n_iter=cfg.n_iter)
    verdicts = classify_poles(fit, band_hz=cfg.band, max_damping=cfg.max_damping, min_contribution=cfg.min_contribution)
    mask, verdicts = _keep_modes(verdicts, cfg.n_modes, s, h, w, cfg.s_part)
    return fit, tuple(verdicts), _pole_modes(verdicts, np.flatnonzero(mask))


def _band(name: str, band: object) -> tuple[float, float]:
    """``(f_lo, f_hi)`` in Hz with ``0 < f_lo < f_hi``, or a DDFFInputError naming ``name``."""
    try:
        lo, hi = band  # type: ignore[misc]
    except (TypeError, ValueError) as exc:
        raise DDFFInputError(f"{name} must be a pair (f_lo_hz, f_hi_hz), got {band!r}") from exc
    lo, hi = positive_float(f"{name}[0]", lo), positive_float(f"{name}[1]", hi)
    if not lo < hi:
        raise DDFFInputError(f"{name} must have f_lo_hz < f_hi_hz, got {band!r}")
    return lo, hi


#: The rigid body's share ``(K / w^2) / |H|`` at the lowest fitted line below which
#: :func:`fit_modal` finds no rigid body (eq. (1) needs one that dominates below the
#: first mode; a grounded structure has ~0).
MIN_RIGID_SHARE = 0.3
#: The modal form's weighted misfit above this many times the vector fit's, and its
#: RMS relative misfit above :data:`MAX_MISFIT_RELATIVE`: :func:`fit_modal` finds the
#: data not of eq. (1)'s form. (An unmodelled lag, the paper's situation when the dead
#: time is the DSP's latency, costs the twin 20-60 times the vector fit's misfit.)
MAX_MISFIT_RATIO = 100.0
MAX_MISFIT_RELATIVE = 0.01
#: Most modes :func:`fit_modal` keeps (its subset search and the vector fit grow fast with it).
MAX_MODES = 50
#: Most subsets of candidate modes :func:`fit_modal` scores; beyond, the strongest are kept.
_MAX_SUBSETS = 5000
#: Weights of :func:`fit_modal`: ``"relative"`` (:func:`frf_weights`) or ``"unit"``.
WEIGHTS = ("relative", "unit")


def _as_frfs(frf: object) -> list[FRFData]:
    items = [frf] if isinstance(frf, FRFData) else list(frf) if isinstance(frf, (list, tuple)) else None
    if not items or not all(isinstance(x, FRFData) for x in items):
        raise DDFFInputError(
            f"frf must be an FRFData or a non-empty list of them (motor first), got {type(frf).__name__}"
        )
    return items


def _relative_rms(model: np.ndarray, data: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.abs((model - data) / data) ** 2)))


def _linalg_errors_are_input_errors(func: Any) -> Any:
    """Numerically hopeless data (a damaged file) make LAPACK fail: one clear error instead."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except np.linalg.LinAlgError as exc:
            raise DDFFInputError(
                f"the fit did not converge on these data ({exc}): values that extreme or that degenerate are not "
                "a measured FRF; check the file"
            ) from exc

    return wrapper


#: Longest dead time :func:`fit_modal` takes as given, s: a servo loop's latency is
#: microseconds to milliseconds; a second is a unit mistake (us typed as s).
MAX_GIVEN_DEAD_TIME_S = 1.0


def _given_dead_time(value: object, freq_hz: np.ndarray) -> float:
    """A given dead time: 0 to :data:`MAX_GIVEN_DEAD_TIME_S`, and at most
    :data:`_MAX_PHASE_WRAPS` phase wraps at the highest line (``e^{j w L}`` beyond is rounding)."""
    lag = nonnegative_float("dead_time_s", value)
    if lag > MAX_GIVEN_DEAD_TIME_S:
        raise DDFFInputError(
            f"dead_time_s must be at most {MAX_GIVEN_DEAD_TIME_S:g} s (a servo loop's latency; check the units: "
            f"seconds), got {value!r}"
        )
    fmax = float(np.max(np.abs(freq_hz))) if freq_hz.size else 0.0
    if fmax * lag > _MAX_PHASE_WRAPS:
        raise DDFFInputError(
            f"dead_time_s = {lag!r} s wraps the phase {fmax * lag:.3g} times at {fmax:.6g} Hz (at most "
            f"{_MAX_PHASE_WRAPS:.0e}): e^(j w L) is lost to rounding; check the units (seconds)"
        )
    return lag


@_linalg_errors_are_input_errors
@checked_call  # inside: the binding error is raised in its frame
def fit_modal(
    frf: FRFData | list[FRFData] | tuple[FRFData, ...],
    *,
    n_modes: int | None = 2,
    band_hz: tuple[float, float] | None = None,
    dead_time_s: float | None = None,
    known_lag_hz: float | None = None,
    zoh: bool | None = None,
    inertia_kgm2: float | None = None,
    n_pairs: int | None = None,
    n_iter: int = 30,
    weights: str = "relative",
    weight_floor: float = 1e-3,
    max_damping: float = 0.2,
    min_contribution: float = 0.05,
    refine: bool = True,
    max_dead_time_s: float = 500e-6,
    residues: str = "complex",
    force: bool = False,
) -> IdentificationResult:
    """Fit eq. (1) to a measured FRF, or to several with shared poles (module docstring).

    Parameters
    ----------
    frf : FRFData or list of FRFData
        Measured ``u -> y`` response(s) (e.g. :func:`ddff.frf.read_frf`): the motor
        first (eq. (1), the design model), then any further outputs of the same input on
        the same lines (e.g. the mirror), fitted with the same poles and dead time.
    n_modes : int or None
        Modes to keep: of the poles that pass :func:`ddff.vectfit.classify_poles`, the
        ``n_modes`` that together fit the modal form best; None keeps every one that
        passes. Default 2, as in the paper.
    band_hz : (float, float), optional
        Fitted band; default the FRF's whole band.
    dead_time_s : float, optional
        Known dead time (equivalent, with the ZOH's half sample) in s, 0 to
        :data:`MAX_GIVEN_DEAD_TIME_S` (1 s); default: estimated from the motor's phase
        slope and refined by the fit.
    known_lag_hz : float, optional
        Bandwidth of a known first-order lag in series (amplifier), divided out; it must
        not attenuate any line below 1e-6 (-120 dB, so ``known_lag_hz`` at least 1e-6 of
        the highest line).
    zoh : bool or None
        Divide out the ZOH droop ``sinc(f dt)``; default: when ``frf.dt_s`` is set.
    inertia_kgm2 : float, optional
        J used to split the gain (default Table II's 1.62e-6).
    n_pairs : int, optional
        Pole pairs of the vector fit (default ``n_modes + 2``, or 6).
    n_iter : int
        Pole-relocation iterations of the vector fit (default 30).
    weights : {"relative", "unit"}
        ``"relative"`` (default): :func:`frf_weights` (relative error, coherence-aware);
        ``"unit"``: every line weighted 1 (absolute error, in the response's unit).
    weight_floor : float
        See :func:`frf_weights`.
    max_damping, min_contribution : float
        Spurious-pole tests of :func:`ddff.vectfit.classify_poles`.
    refine : bool
        Run the final nonlinear least-squares polish (default True).
    max_dead_time_s : float
        Upper bound of the dead-time search (default 500 us).
    residues : {"complex", "real"}
        The modal form fitted to the data. ``"complex"`` (default): each mode
        ``(K k_i + K c_i s) / (s^2 + 2 zeta_i w_i s + w_i^2)``, exact for
        non-proportional damping and for a sensor away from the actuator; the plant keeps
        ``k_i`` (eq. (1)) and the summary reports ``c_i w_i / k_i``. ``"real"``: eq. (1)
        itself (real ``k_i``), which biases ``f_i`` and ``zeta_i`` when the residues are
        complex.
    force : bool
        Accept a model-structure finding (no rigid body, a modal misfit far above the
        vector fit's, a mode outside the band) with an :class:`IdentificationWarning`
        instead of an error.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    DDFFInputError
        Bad arguments; no mode found; a model-structure finding (unless ``force``);
        a rigid-body gain not above its round-off (0 to round-off: "no rigid body
        found", which not even ``force`` can make a plant of eq. (1); or negative).

    Warns
    -----
    IdentificationWarning
        Fewer modes than ``n_modes`` pass the tests; eq. (1) with real ``k_i`` misfits
        the data far more than the complex-residue form; a finding accepted with
        ``force``.

    Examples
    --------
    >>> import numpy as np
    >>> from ddff import ModalPlant
    >>> from ddff.frf import FRFData
    >>> from ddff.identify import fit_modal
    >>> true = ModalPlant()
    >>> f = np.arange(100.0, 10e3, 10.0)
    >>> res = fit_modal(FRFData(f, true.freqresp(f)))
    >>> [round(m.freq_hz, 3) for m in res.plant.modes], round(res.plant.dead_time_s * 1e6, 3)
    ([2925.0, 6053.0], 29.49)
    """
    frfs = _as_frfs(frf)
    if n_modes is not None:
        n_modes = integer("n_modes", n_modes, minimum=1)
        if n_modes > MAX_MODES:
            raise DDFFInputError(
                f"n_modes must be at most {MAX_MODES} (modes of an axis in a measured band), got {n_modes}"
            )
    if n_pairs is not None and integer("n_pairs", n_pairs, minimum=1) > 2 * MAX_MODES:
        raise DDFFInputError(f"n_pairs must be at most {2 * MAX_MODES}, got {n_pairs}")
    if residues not in RESIDUE_FORMS:
        raise DDFFInputError(f"residues must be one of {', '.join(RESIDUE_FORMS)}, got {residues!r}")
    if weights not in WEIGHTS:
        raise DDFFInputError(f"weights must be one of {', '.join(WEIGHTS)}, got {weights!r}")
    s_part = residues == "complex"
    datas = [x if band_hz is None else x.select(*_band("band_hz", band_hz)) for x in frfs]
    data = datas[0]
    for i, other in enumerate(datas[1:], start=1):
        if other.freq_hz.shape != data.freq_hz.shape or not np.array_equal(other.freq_hz, data.freq_hz):
            raise DDFFInputError(
                f"frf[{i}] ({other.output_name}): its {other.freq_hz.size} frequency lines differ from frf[0]'s "
                f"({data.freq_hz.size}); shared poles need the responses of one measurement, on the same lines"
            )
    band = data.band_hz
    f = data.freq_hz
    use_zoh = frfs[0].dt_s is not None if zoh is None else bool(zoh)
    if use_zoh and frfs[0].dt_s is None:
        raise DDFFInputError("zoh=True needs frf.dt_s (the sample time of the measurement)")
    zoh_dt = frfs[0].dt_s if use_zoh else None
    g = known_factors(f, zoh_dt_s=zoh_dt, known_lag_hz=known_lag_hz)
    h = np.array([d.response / g for d in datas])
    if weights == "relative":
        w = np.array([frf_weights(d, floor=weight_floor) for d in datas])
    else:
        w = np.ones(h.shape)
    s = 2j * np.pi * f
    cfg = _FitSettings(
        n_pairs=integer("n_pairs", n_pairs, minimum=1) if n_pairs is not None else (n_modes or 4) + 2,
        n_iter=integer("n_iter", n_iter, minimum=0),
        band=band,
        n_modes=n_modes,
        max_damping=positive_float("max_damping", max_damping),
        min_contribution=nonnegative_float("min_contribution", min_contribution),
        s_part=s_part,
    )
    if dead_time_s is not None:
        lag, lag0, source = _given_dead_time(dead_time_s, f), math.nan, "given"
    else:
        lag0 = estimate_dead_time(f, h[0], weights=(w[0] * np.abs(h[0])) ** 2, max_dead_time_s=max_dead_time_s)
        lag, source = lag0, "phase slope"
    vf, verdicts, modes = _vf_modes(s, f, h * np.exp(s * lag), w, cfg)
    if dead_time_s is None and modes.shape[0]:
        span = 1.0 / (8.0 * band[1])
        res = optimize.minimize_scalar(
            lambda x: float(np.sum(_project(s, h * np.exp(s * x), w, modes, s_part)[1] ** 2)),
            bounds=(max(lag0 - span, 0.0), lag0 + span),
            method="bounded",
            options={"xatol": 1e-13},
        )
        lag, source = float(res.x), "phase slope, refined by the fit"
        vf, verdicts, modes = _vf_modes(s, f, h * np.exp(s * lag), w, cfg)
    lag_vf = lag
    if modes.shape[0] == 0:
        raise DDFFInputError(
            f"no vibration mode found in {band[0]:g}-{band[1]:g} Hz (poles: "
            + "; ".join(f"{v.freq_hz:.4g} Hz {v.reason}" for v in verdicts)
            + ")"
        )
    if n_modes is not None and modes.shape[0] < n_modes:
        warn(
            f"fit_modal: n_modes={n_modes} asked for but only {modes.shape[0]} mode(s) pass the tests; "
            "see result.dropped",
            IdentificationWarning,
        )
    if refine:
        modes, lag = _polish(
            s, h, w, modes, lag, fixed_lag=dead_time_s is not None, lmax=max_dead_time_s, s_part=s_part
        )
    modes = modes[np.argsort(modes[:, 0])]
    hd = h * np.exp(s * lag)
    n = modes.shape[0]
    # the modal form fitted (poles, K, k_i, s-parts); the plant, eq. (1), drops the c_i s terms
    coefs_m, resid_m, tols_m = _project(s, hd, w, modes, s_part)
    coefs, gain_tols = coefs_m[:, : 1 + n], tols_m[:, 0]
    k2 = 2 * f.size
    resid = np.concatenate([_eq1_residual(s, hd[i], w[i], modes, coefs[i]) for i in range(h.shape[0])])
    rms_modal, rms_vf = _rms(resid_m[:k2]), float(vf.rms_errors[0])
    rel = _relative_rms(_columns(s, modes, s_part) @ coefs_m[0], hd[0])
    rel_vf = _relative_rms(np.atleast_2d(vf.evaluate(f))[0], h[0] * np.exp(s * lag_vf))
    # a weighted residual is good to the round-off of the weighted data it is a difference of
    misfit_tol = ROUNDOFF * _rms(np.concatenate([(w[0] * hd[0]).real, (w[0] * hd[0]).imag]))
    findings = _structure_findings(
        f,
        band,
        hd[0],
        float(coefs[0, 0]),
        modes,
        (rms_modal, rms_vf, rel),
        residues,
        gain_tol=float(gain_tols[0]),
        misfit_tol=misfit_tol,
    )
    notes = []
    for text in findings:
        if not force:
            raise DDFFInputError(f"{text} (force=True accepts the fit anyway; ddff identify: --force)")
        warn(text, IdentificationWarning)
        notes.append(text)
    _check_rigid_gain(float(coefs[0, 0]), float(gain_tols[0]))  # before any division by it
    with np.errstate(divide="ignore", invalid="ignore"):
        s_parts = coefs_m[:, 1 + n :] * modes[:, 0] / coefs_m[:, 1 : 1 + n] if s_part else np.zeros((h.shape[0], n))
    outputs = []
    for i in range(1, len(datas)):
        gain_i = float(coefs[i, 0])
        if side(gain_i, 0.0, gain_tols[i]) == 0:  # its coefficients are divided by it
            raise DDFFInputError(
                f"frf[{i}] ({datas[i].output_name}): no rigid-body gain fitted: {gain_i:.3g}, zero to round-off "
                f"(|K| <= {gain_tols[i]:.2g}); the response's coefficients k_i = K k_i / K are undefined"
            )
        outputs.append(
            OutputFit(
                name=datas[i].output_name,
                gain=gain_i,
                gain_ratio=gain_i / float(coefs[0, 0]),
                coefficients=tuple(float(x) for x in coefs[i, 1 : 1 + n] / gain_i),
                s_parts=tuple(float(x) for x in s_parts[i]),
                rms_error=_rms(resid[i * k2 : (i + 1) * k2]),
                frf=datas[i],
            )
        )
    mirror = outputs[0].coefficients if outputs else None
    plant = _to_plant(coefs[0], modes, lag, inertia_kgm2, mirror=mirror, gain_tol=float(gain_tols[0]))
    return IdentificationResult(
        plant=plant,
        frf=data,
        band_hz=band,
        vf=vf,
        verdicts=verdicts,
        dead_time_s=plant.dead_time_s,
        dead_time_source=source,
        dead_time_phase_slope_s=lag0,
        zoh_dt_s=zoh_dt,
        known_lag_hz=known_lag_hz,
        rms_error=_rms(resid[:k2]),
        rms_error_vf=rms_vf,
        rms_error_modal=rms_modal,
        refined=bool(refine),
        residues=residues,
        s_parts=tuple(float(x) for x in s_parts[0]),
        outputs=tuple(outputs),
        rms_error_relative=rel,
        rms_error_vf_relative=rel_vf,
        notes=tuple(notes),
    )


def _structure_findings(
    f: np.ndarray,
    band: tuple[float, float],
    h: np.ndarray,
    gain: float,
    modes: np.ndarray,
    misfits: tuple[float, float, float],
    residues: str,
    *,
    gain_tol: float = 0.0,
    misfit_tol: float = 0.0,
) -> list[str]:
    """What makes the fitted modal model unfit for eq. (1), each in one line (none: fine).

    ``gain``: the modal fit's ``K``, good to ``gain_tol`` (its round-off, from
    :func:`_project`); ``misfits``: the weighted RMS misfit of the modal form and of the
    vector fit, each good to ``misfit_tol`` (the round-off of the weighted data), and the
    modal form's RMS relative misfit. A modal form that misfits is reported as such, not by
    its consequences (a rigid-body gain that absorbs what the form cannot fit). Each
    threshold is judged with :func:`ddff._checks.side`: a figure within its round-off of
    the threshold gets the boundary's verdict (a share of exactly 0.3 is a rigid body, a
    mode exactly at the band's edge is inside it).
    """
    out = []
    rms_modal, rms_vf, rel = misfits
    ratio_tol = misfit_tol * (1.0 + MAX_MISFIT_RATIO) + ROUNDOFF * MAX_MISFIT_RATIO * rms_vf
    if (
        side(rms_modal, MAX_MISFIT_RATIO * rms_vf, ratio_tol) > 0
        and side(rel, MAX_MISFIT_RELATIVE, ROUNDOFF * (1.0 + rel)) > 0
    ):
        hint = (
            "complex residues (non-proportional damping)? fit with residues='complex' (--residues complex)"
            if residues == "real"
            else "more modes (--n-modes)? a response that is not a galvo's?"
        )
        out.append(
            f"the modal model misfits the data {rms_modal / rms_vf:.3g} times more than the rational (vector) fit "
            f"(weighted RMS {rms_modal:.3g} vs {rms_vf:.3g}; {rel:.3g} RMS relative): the response is not of "
            f"eq. (1)'s form; {hint}"
        )
    w_lo = 2 * math.pi * float(f[0])
    share = gain / w_lo**2 / float(np.abs(h[0]))
    # the share's round-off: the gain's, carried through the two divisions, and their own
    share_tol = gain_tol / w_lo**2 / float(np.abs(h[0])) + ROUNDOFF * abs(share)
    if not out and side(share, -MIN_RIGID_SHARE, share_tol) <= 0:  # a rigid body, upside down: a sign error
        raise DDFFInputError(
            f"the fitted rigid-body gain K_sa/J is {gain:.4g} rad/s^2/V (expected > 0): the response does not "
            "look like eq. (1) (wrong sign or unit?)"
        )
    if not out and side(share, MIN_RIGID_SHARE, share_tol) < 0:
        shown = "0 (to round-off)" if side(gain, 0.0, gain_tol) == 0 else f"{share:.3g}"
        out.append(
            f"no rigid body found: at {f[0]:g} Hz the fitted 1/s^2 term is {shown} of |H| (eq. (1) needs a free "
            f"rigid body dominating below the first mode, share >= {MIN_RIGID_SHARE:g}); a grounded structure "
            "needs a transfer-function plant (plant.form = 'tf'), or the band must start lower"
        )
    lo, hi = band
    for wn, _ in modes:
        fn = wn / (2 * math.pi)
        if side(fn, lo, ROUNDOFF * fn) < 0 or side(fn, hi, ROUNDOFF * fn) > 0:
            out.append(
                f"a mode at {fn:.6g} Hz is outside the measured band {lo:g}-{hi:g} Hz: the data do not support it"
            )
    return out


def _polish(s, h, w, modes, lag, *, fixed_lag: bool, lmax: float, s_part: bool) -> tuple[np.ndarray, float]:
    """Variable-projection NLS over (ln w_i, ln zeta_i[, L]); the linear coefficients solved linearly."""
    n = modes.shape[0]
    lag_scale = 1e-6

    def unpack(x: np.ndarray) -> tuple[np.ndarray, float]:
        m = np.column_stack([np.exp(x[:n]), np.exp(x[n : 2 * n])])
        return m, (lag if fixed_lag else float(x[2 * n]) * lag_scale)

    def residual(x: np.ndarray) -> np.ndarray:
        m, lg = unpack(x)
        return _project(s, h * np.exp(s * lg), w, m, s_part)[1]

    x0 = np.concatenate([np.log(modes[:, 0]), np.log(modes[:, 1])] + ([] if fixed_lag else [[lag / lag_scale]]))
    lo = np.full(x0.size, -np.inf)
    hi = np.full(x0.size, np.inf)
    if not fixed_lag:
        lo[-1], hi[-1] = 0.0, lmax / lag_scale
        x0[-1] = min(max(x0[-1], 0.0), hi[-1])
    sol = optimize.least_squares(residual, x0, bounds=(lo, hi), method="trf", x_scale="jac", xtol=1e-14)
    m, lg = unpack(sol.x)
    return m, lg


def _check_rigid_gain(gain: float, tol: float) -> None:
    """Refuse a rigid-body gain eq. (1) cannot carry: zero to round-off (``|K| <= tol``) or negative.

    Eq. (1) is ``K (1/s^2 + sum k_i / D_i)``: the modes' coefficients are the fitted ``K
    k_i`` divided by ``K``, so a ``K`` that is 0 to round-off (a grounded structure's
    fit gives +-1e-16, its sign set by the BLAS kernel's rounding) would give ``k_i`` of
    1e16 or of either sign; even ``force=True`` cannot make a plant of it.
    """
    verdict = side(gain, 0.0, tol)
    if verdict > 0:
        return
    if verdict == 0:
        raise DDFFInputError(
            f"no rigid body found: the fitted rigid-body gain K_sa/J is {gain:.3g} rad/s^2/V, zero to round-off "
            f"(|K_sa/J| <= {tol:.2g}); eq. (1) divides the mode coefficients by it, so not even force=True "
            "(ddff identify: --force) makes it a plant; a grounded structure needs a transfer-function plant "
            "(plant.form = 'tf')"
        )
    raise DDFFInputError(
        f"the fitted rigid-body gain K_sa/J is {gain:.4g} rad/s^2/V (expected > 0): no rigid body found, or one "
        "upside down (wrong sign or unit?); eq. (1) needs K_sa/J > 0, so not even force=True (ddff identify: "
        "--force) makes it a plant"
    )


def _to_plant(
    coefs: np.ndarray,
    modes: np.ndarray,
    lag: float,
    inertia_kgm2: float | None,
    *,
    mirror: tuple[float, ...] | None = None,
    gain_tol: float = 0.0,
) -> ModalPlant:
    """Eq. (1) from the motor's coefficients ``[K, K k_1..]`` on ``modes`` (sorted by frequency).

    ``gain_tol``: the round-off of ``K`` (:func:`_check_rigid_gain`).
    """
    gain = float(coefs[0])
    _check_rigid_gain(gain, gain_tol)
    j = ModalPlant().inertia_kgm2 if inertia_kgm2 is None else positive_float("inertia_kgm2", inertia_kgm2)
    try:
        ms = tuple(
            Mode(
                float(modes[i, 0] / (2 * math.pi)),
                float(modes[i, 1]),
                float(coefs[1 + i] / gain),
                None if mirror is None else float(mirror[i]),
            )
            for i in range(modes.shape[0])
        )
    except DDFFInputError as exc:  # a fitted value beyond the bounds of a Mode (a 10 GHz mode ...)
        raise DDFFInputError(
            f"a fitted mode is not a mode of eq. (1): {exc}; the response does not look like eq. (1) (wrong unit?)"
        ) from exc
    return ModalPlant(ksa_nm_per_v=gain * j, inertia_kgm2=j, dead_time_s=max(float(lag), 0.0), modes=ms)


def relative_errors(identified: ModalPlant, reference: Any) -> dict[str, float]:
    """Deprecated: :func:`ddff.twin.relative_deviations` without the K_sa / J split.

    A frequency response determines ``K_sa / J`` but not ``K_sa`` and ``J`` apart, so
    this kept only the gain, the dead time (against a ModalPlant) and the modes.

    Parameters
    ----------
    identified : ModalPlant
        The identified model.
    reference : ModalPlant or TwinParams
        What it should recover.

    Returns
    -------
    dict of str to float
    """
    from .twin import relative_deviations

    warn_renamed("ddff.identify.relative_errors", "ddff.relative_deviations", stacklevel=4)
    out = relative_deviations(identified, reference)
    for key in ("ksa_nm_per_v", "inertia_kgm2"):
        out.pop(key, None)
    if "equivalent_delay_s" in out:
        out["dead_time_s"] = out.pop("equivalent_delay_s")
    return out


def latency_dead_time(dt: float, *, computation_samples: float = 1.0) -> float:
    """The loop latency ``(computation_samples + 1/2) dt``: computation plus the ZOH's half sample.

    This is what the paper's equivalent dead time stands for (Table II: L = 29.49 us,
    about 1.47 samples, "one sample of computation, half a sample of ZOH").

    Parameters
    ----------
    dt : float
        Sample time in s, > 0.
    computation_samples : float, default 1.0
        Computation delay in samples (>= 0, need not be an integer).

    Returns
    -------
    float
        The latency in s (30 us at ``dt = 20e-6`` with the default).
    """
    return (nonnegative_float("computation_samples", computation_samples) + 0.5) * positive_float("dt", dt)


#: The keyword arguments of :func:`fit_modal` that :func:`identify_twin` passes on.
_FIT_OPTIONS = frozenset(inspect.signature(fit_modal).parameters) - {"frf", "band_hz", "dead_time_s"}


def _twin_dt(twin: object) -> float:
    """The sample time of the plant ``twin``, or a DDFFInputError naming ``twin``."""
    dt = getattr(twin, "dt", None)
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.integer, np.floating)) or not dt > 0:
        raise DDFFInputError(
            "twin must be a sampled plant with a sample time dt (a GalvoTwin, an AxisTwin or a discrete "
            f"system), got {type(twin).__name__}"
        )
    return float(dt)


def identify_twin(
    twin: Any,
    controller: Any,
    *,
    dt: float | None = None,
    rng: np.random.Generator | int | None = None,
    dead_time_s: float | str | None = "latency",
    excitation: Any = None,
    n_periods: int = 8,
    band_hz: tuple[float, float] = TWIN_FIT_BAND_HZ,
    **fit_options: Any,
) -> IdentificationResult:
    """Measure the twin's FRF in closed loop and fit eq. (1) to ``u -> y_mot``, as the paper did.

    A multisine (:func:`ddff.frf.multisine`: 2 V RMS, 50 Hz - 12 kHz, 10 Hz lines, 8
    periods after one transient period) is added to the output of ``controller``; ``u``,
    ``y_mot`` and ``y_mir`` are recorded, the FRFs are the ratio of the S-estimates, and
    :func:`fit_modal` fits eq. (1) to ``u -> y_mot`` on ``band_hz``.

    Parameters
    ----------
    twin : GalvoTwin
        The plant (any plant :func:`ddff.frf.measure_frf` accepts).
    controller : DiscreteTF
        Feedback that keeps the loop closed.
    dt : float, optional
        Expected sample time; must equal ``twin.dt`` when given.
    rng : numpy Generator, int or None
        Seed of the measurement noise.
    dead_time_s : "latency", float or None
        ``"latency"`` (default): the dead time is the DSP's known latency,
        :func:`latency_dead_time` (1.5 samples), which is what the paper's L is; the
        twin's amplifier lag, unknown to a user, stays unmodelled (the model-plant
        mismatch the additive FF exists for). ``None``: estimated from the phase slope
        (the lag is then absorbed: L about 39.6 us on the default twin). A float: given.
    excitation : Multisine, optional
        Default ``multisine(twin.dt)``.
    n_periods : int
        Averaged periods (default 8).
    band_hz : (float, float)
        Fitted band (default :data:`TWIN_FIT_BAND_HZ`).
    **fit_options
        Passed to :func:`fit_modal` (``n_modes``, ``inertia_kgm2``, ``known_lag_hz``...).

    Returns
    -------
    IdentificationResult
        With ``measurement`` set (both FRFs, for files and plots).
    """
    from .frf import measure_frf
    from .systems import check_same_dt

    # everything that can be checked before the measurement (seconds of simulation) is
    unknown = sorted(set(fit_options) - _FIT_OPTIONS)
    if unknown:
        raise DDFFInputError(
            f"identify_twin got unknown fit option(s) {', '.join(map(repr, unknown))}; "
            f"the options of fit_modal are {', '.join(sorted(_FIT_OPTIONS))}"
        )
    band_hz = _band("band_hz", band_hz)
    if dt is not None:
        check_same_dt(("dt", positive_float("dt", dt)), ("twin", _twin_dt(twin)))
    if isinstance(dead_time_s, str):
        if dead_time_s != "latency":
            raise DDFFInputError(f"dead_time_s must be 'latency', a number or None, got {dead_time_s!r}")
        dead_time_s = latency_dead_time(_twin_dt(twin))
    m = measure_frf(twin, controller, excitation=excitation, n_periods=n_periods, rng=rng)
    res = fit_modal(m.motor, band_hz=band_hz, dead_time_s=dead_time_s, **fit_options)
    return replace(res, measurement=m)


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
