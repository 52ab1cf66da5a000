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
4. Poles and residues to eq. (1): ``w_i = |a_i|``, ``zeta_i = -Re a_i / |a_i|``; the
   gain and the real coefficients ``k_i`` by the least-squares projection of the data
   onto ``K (1/s^2 + sum k_i / (s^2 + 2 zeta_i w_i s + w_i^2))`` (eq. (1) has real
   ``k_i``: a pole pair's residue must be imaginary, the projection enforces it).
5. An estimated ``L`` is refined on the fit residual, and (``refine=True``) all
   nonlinear parameters ``(w_i, zeta_i, L)`` are polished by weighted nonlinear least
   squares with ``K, k_i`` solved linearly at every step (variable projection).

Only ``K_sa / J`` is identifiable from an FRF; ``J`` is taken from ``inertia_kgm2``
and ``K_sa = gain * J``.
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ._checks import integer, nonnegative_float, positive_float
from ._compat import warn_renamed
from ._lazy import optimize
from .errors import DDFFInputError, IdentificationWarning
from .frf import FRFData
from .plant import ModalPlant, Mode, modal_columns
from .vectfit import PoleVerdict, VectorFit, classify_poles, vector_fit

__all__ = [
    "IdentificationResult",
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
    f = np.asarray(freq_hz, dtype=float)
    g = np.ones(f.shape, complex)
    if zoh_dt_s is not None:
        g = g * np.sinc(f * positive_float("zoh_dt_s", zoh_dt_s))
    if known_lag_hz is not None:
        g = g / (1.0 + 1j * f / positive_float("known_lag_hz", known_lag_hz))
    return g


def estimate_dead_time(
    freq_hz: object,
    response: object,
    *,
    weights: object = None,
    max_dead_time_s: float = 500e-6,
) -> float:
    """Dead time from the phase slope of a rigid body + modes response.

    Minimises ``sum_k v_k sin^2(angle H_k + w_k L)`` over ``0 <= L <= max_dead_time_s``
    (a grid of ``1/(40 f_max)`` steps, then a bounded scalar search). Eq. (1) without
    delay is real up to its damping, so the minimiser is ``L``; ``sin^2`` has period
    180 degrees, so the sign changes at resonances do not matter. ``weights`` ``v_k``
    default to 1.

    Parameters
    ----------
    freq_hz : array_like, shape (K,)
        Frequencies in Hz (K >= 2; the grid step is ``1 / (40 max(freq_hz))``).
    response : array_like of complex, shape (K,)
        The response whose phase is fitted (known factors already divided out).
    weights : array_like, shape (K,), optional
        Nonnegative weights ``v_k`` of the phase misfit; default all 1.
    max_dead_time_s : float, default 500e-6
        Upper bound of the search in s (> 0).

    Returns
    -------
    float
        The dead time ``L`` in s, in ``[0, max_dead_time_s]``.

    Raises
    ------
    DDFFInputError
        If ``freq_hz`` and ``response`` are not 1-D of equal length >= 2, or
        ``max_dead_time_s`` is not > 0.
    """
    f = np.asarray(freq_hz, dtype=float)
    h = np.asarray(response, dtype=complex)
    if f.shape != h.shape or f.ndim != 1 or f.size < 2:
        raise DDFFInputError(f"freq_hz and response must be 1-D of equal length, got {f.shape}, {h.shape}")
    v = np.ones(f.size) if weights is None else np.asarray(weights, dtype=float)
    lmax = positive_float("max_dead_time_s", max_dead_time_s)
    z = v * np.exp(2j * np.angle(h))
    w = 2 * np.pi * f

    def cost(lag: float) -> float:  # sum v sin^2 = (sum v - Re sum v e^{2j(phi + w L)}) / 2
        return float(np.sum(v) - np.real(np.sum(z * np.exp(2j * w * lag)))) / 2

    step = 1.0 / (40.0 * f.max())
    grid = np.arange(0.0, lmax + step, step)
    costs = np.sum(v) - np.real(np.exp(2j * np.outer(grid, w)) @ z)
    i = int(np.argmin(costs))
    lo, hi = max(grid[i] - step, 0.0), min(grid[i] + step, lmax)
    res = optimize.minimize_scalar(cost, bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
    return float(res.x)


# --------------------------------------------------------------------------- modal LS
def _project(s: np.ndarray, h: np.ndarray, wt: np.ndarray, modes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Real LS ``[K, K k_1, ...]`` of eq. (1) on fixed modes; returns (coefs, weighted residual)."""
    a = modal_columns(s, modes) * wt[:, None]
    ar = np.vstack([a.real, a.imag])
    br = np.concatenate([(wt * h).real, (wt * h).imag])
    scale = np.linalg.norm(ar, axis=0)
    x = np.linalg.lstsq(ar / scale, br, rcond=None)[0] / scale
    return x, ar @ x - br


def _rms(residual: np.ndarray) -> float:
    return float(math.sqrt(2.0 * np.mean(residual**2)))  # complex misfit per frequency


@dataclass(frozen=True, eq=False)
class IdentificationResult:
    """The identified eq. (1) model and how it was obtained.

    Attributes
    ----------
    plant : ModalPlant
        The identified model (``ksa_nm_per_v = gain * inertia_kgm2``).
    frf : FRFData
        The data fitted (inside ``band_hz``).
    band_hz : (float, float)
        Fitted band.
    vf : VectorFit
        The final vector fit, every pole (spurious ones included).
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
        Weighted RMS misfit of the final eq. (1) model with the weights of
        :func:`frf_weights`: 1 means one expected error (the model floor or the
        coherence-predicted random error) per frequency.
    rms_error_vf : float
        Same for the rational vector fit with its spurious poles (a lower bound).
    refined : bool
        Whether the nonlinear least-squares polish ran.
    measurement : FRFMeasurement or None
        The measurement behind ``frf`` when :func:`identify_twin` made it.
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

    @property
    def dropped(self) -> tuple[PoleVerdict, ...]:
        """The poles not taken as modes."""
        return tuple(v for v in self.verdicts if not v.is_mode)

    def freqresp(self, freq_hz: object) -> np.ndarray:
        """The model as the measurement sees it: ``plant.freqresp`` times the known factors.

        Parameters
        ----------
        freq_hz : array_like
            Frequencies in Hz (> 0).

        Returns
        -------
        ndarray of complex
        """
        g = known_factors(freq_hz, zoh_dt_s=self.zoh_dt_s, known_lag_hz=self.known_lag_hz)
        return self.plant.freqresp(freq_hz) * g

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
            f"eq. (1) fitted on {self.frf.freq_hz.size} lines, {self.band_hz[0]:g}-{self.band_hz[1]:g} Hz",
            f"  gain K_sa/J = {p.gain:.6g} rad/s^2/V (K_sa = {p.ksa_nm_per_v:.6g} N m/V at "
            f"J = {p.inertia_kgm2:.6g} kg m^2)",
            f"  dead time L = {p.dead_time_s * 1e6:.3f} us ({self.dead_time_source})",
        ]
        for i, m in enumerate(p.modes, start=1):
            lines.append(f"  mode {i}: f = {m.freq_hz:.2f} Hz, zeta = {m.damping:.4g}, k = {m.coefficient:.4g}")
        for v in self.dropped:
            lines.append(f"  dropped pole at {v.freq_hz:.5g} Hz (zeta {v.damping:.3g}): {v.reason}")
        known = [f"ZOH droop at dt = {self.zoh_dt_s:g} s"] if self.zoh_dt_s else []
        known += [f"lag at {self.known_lag_hz:g} Hz"] if self.known_lag_hz else []
        lines.append(f"  divided out: {', '.join(known) or 'nothing'}")
        lines.append(
            f"  weighted RMS misfit: eq. (1) {self.rms_error:.3g}, rational fit {self.rms_error_vf:.3g}"
            + (" (after the nonlinear polish)" if self.refined else "")
        )
        return "\n".join(lines)


def _pole_modes(verdicts: list[PoleVerdict], idx: list[int] | tuple[int, ...]) -> np.ndarray:
    """(w, zeta) rows of the poles ``idx``."""
    return np.array([[abs(verdicts[i].pole), verdicts[i].damping] for i in idx]).reshape(-1, 2)


def _keep_modes(
    verdicts: tuple[PoleVerdict, ...], n_modes: int | None, s: np.ndarray, h: np.ndarray, w: np.ndarray
) -> tuple[np.ndarray, list[PoleVerdict]]:
    """The modes to keep: all that pass, or the ``n_modes`` that fit eq. (1) best.

    With more candidates than ``n_modes``, every subset of ``n_modes`` is projected onto
    eq. (1) and the one with the smallest weighted residual (and a positive gain) wins:
    a pole that only patches a distorted band loses to a real resonance.
    """
    out = list(verdicts)
    idx = [i for i, v in enumerate(out) if v.is_mode]
    if n_modes is not None and len(idx) > n_modes:
        scored = []
        for sub in itertools.combinations(idx, n_modes):
            coefs, resid = _project(s, h, w, _pole_modes(out, sub))
            scored.append((coefs[0] <= 0, float(np.sum(resid**2)), sub))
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


def _vf_modes(s, f, h, w, n_pairs, band, n_modes, max_damping, min_contribution):
    fit = vector_fit(f, h, n_pairs=n_pairs, weights=w)
    verdicts = classify_poles(fit, band_hz=band, max_damping=max_damping, min_contribution=min_contribution)
    mask, verdicts = _keep_modes(verdicts, n_modes, s, h, w)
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


def fit_modal(
    frf: FRFData,
    *,
    n_modes: int | None = 2,
    band_hz: tuple[float, float] | None = None,
    dead_time_s: float | None = None,
    known_lag_hz: float | None = None,
    zoh: bool | None = None,
    inertia_kgm2: float | None = None,
    n_pairs: int | None = None,
    weight_floor: float = 1e-3,
    max_damping: float = 0.2,
    min_contribution: float = 0.05,
    refine: bool = True,
    max_dead_time_s: float = 500e-6,
) -> IdentificationResult:
    """Fit eq. (1) to a measured FRF by weighted vector fitting (see the module docstring).

    Parameters
    ----------
    frf : FRFData
        Measured ``u -> y`` response (e.g. :func:`ddff.frf.read_frf`).
    n_modes : int or None
        Modes to keep: of the poles that pass :func:`ddff.vectfit.classify_poles`, the
        ``n_modes`` that together fit eq. (1) best; None keeps every one that passes.
        Default 2, as in the paper.
    band_hz : (float, float), optional
        Fitted band; default the FRF's whole band.
    dead_time_s : float, optional
        Known dead time (equivalent, with the ZOH's half sample) in s; default:
        estimated from the phase slope and refined by the fit.
    known_lag_hz : float, optional
        Bandwidth of a known first-order lag in series (amplifier), divided out.
    zoh : bool or None
        Divide out the ZOH droop ``sinc(f dt)``; default: when ``frf.dt_s`` is set.
    inertia_kgm2 : float, optional
        J used to split the gain (default Table II's 1.62e-6).
    n_pairs : int, optional
        Pole pairs of the vector fit (default ``n_modes + 2``, or 6).
    weight_floor : float
        See :func:`frf_weights`.
    max_damping, min_contribution : float
        Spurious-pole tests of :func:`ddff.vectfit.classify_poles`.
    refine : bool
        Run the final nonlinear least-squares polish (default True).
    max_dead_time_s : float
        Upper bound of the dead-time search (default 500 us).

    Returns
    -------
    IdentificationResult

    Raises
    ------
    DDFFInputError
        Bad arguments; no mode found.

    Warns
    -----
    IdentificationWarning
        Fewer modes than ``n_modes`` pass the tests.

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
    if not isinstance(frf, FRFData):
        raise DDFFInputError(f"frf must be an FRFData, got {type(frf).__name__}")
    if n_modes is not None:
        n_modes = integer("n_modes", n_modes, minimum=1)
    data = frf if band_hz is None else frf.select(*_band("band_hz", band_hz))
    band = data.band_hz
    f = data.freq_hz
    use_zoh = frf.dt_s is not None if zoh is None else bool(zoh)
    if use_zoh and frf.dt_s is None:
        raise DDFFInputError("zoh=True needs frf.dt_s (the sample time of the measurement)")
    zoh_dt = frf.dt_s if use_zoh else None
    h = data.response / known_factors(f, zoh_dt_s=zoh_dt, known_lag_hz=known_lag_hz)
    w = frf_weights(data, floor=weight_floor)
    s = 2j * np.pi * f
    npairs = integer("n_pairs", n_pairs, minimum=1) if n_pairs is not None else (n_modes or 4) + 2
    args = (npairs, band, n_modes, max_damping, min_contribution)
    if dead_time_s is not None:
        lag, lag0, source = nonnegative_float("dead_time_s", dead_time_s), math.nan, "given"
    else:
        lag0 = estimate_dead_time(f, h, weights=(w * np.abs(h)) ** 2, max_dead_time_s=max_dead_time_s)
        lag, source = lag0, "phase slope"
    vf, verdicts, modes = _vf_modes(s, f, h * np.exp(s * lag), w, *args)
    if dead_time_s is None and modes.shape[0]:
        span = 1.0 / (8.0 * band[1])
        res = optimize.minimize_scalar(
            lambda x: float(np.sum(_project(s, h * np.exp(s * x), w, modes)[1] ** 2)),
            bounds=(max(lag0 - span, 0.0), lag0 + span),
            method="bounded",
            options={"xatol": 1e-13},
        )
        lag, source = float(res.x), "phase slope, refined by the fit"
        vf, verdicts, modes = _vf_modes(s, f, h * np.exp(s * lag), w, *args)
    if modes.shape[0] == 0:
        raise DDFFInputError(
            f"no vibration mode found in {band[0]:g}-{band[1]:g} Hz (poles: "
            + "; ".join(f"{v.freq_hz:.4g} Hz {v.reason}" for v in verdicts)
            + ")"
        )
    if n_modes is not None and modes.shape[0] < n_modes:
        warnings.warn(
            f"fit_modal: n_modes={n_modes} asked for but only {modes.shape[0]} mode(s) pass the tests; "
            "see result.dropped",
            IdentificationWarning,
            stacklevel=2,
        )
    if refine:
        modes, lag = _polish(s, h, w, modes, lag, fixed_lag=dead_time_s is not None, lmax=max_dead_time_s)
    coefs, resid = _project(s, h * np.exp(s * lag), w, modes)
    plant = _to_plant(coefs, modes, lag, inertia_kgm2)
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
        rms_error=_rms(resid),
        rms_error_vf=vf.rms_error,
        refined=bool(refine),
    )


def _polish(s, h, w, modes, lag, *, fixed_lag: bool, lmax: float) -> tuple[np.ndarray, float]:
    """Variable-projection NLS over (ln w_i, ln zeta_i[, L]); K and k_i solved linearly."""
    n = modes.shape[0]
    lag_scale = 1e-6

    def unpack(x: np.ndarray) -> tuple[np.ndarray, float]:
        m = np.column_stack([np.exp(x[:n]), np.exp(x[n : 2 * n])])
        return m, (lag if fixed_lag else float(x[2 * n]) * lag_scale)

    def residual(x: np.ndarray) -> np.ndarray:
        m, lg = unpack(x)
        return _project(s, h * np.exp(s * lg), w, m)[1]

    x0 = np.concatenate([np.log(modes[:, 0]), np.log(modes[:, 1])] + ([] if fixed_lag else [[lag / lag_scale]]))
    lo = np.full(x0.size, -np.inf)
    hi = np.full(x0.size, np.inf)
    if not fixed_lag:
        lo[-1], hi[-1] = 0.0, lmax / lag_scale
        x0[-1] = min(max(x0[-1], 0.0), hi[-1])
    sol = optimize.least_squares(residual, x0, bounds=(lo, hi), method="trf", x_scale="jac", xtol=1e-14)
    m, lg = unpack(sol.x)
    return m, lg


def _to_plant(coefs: np.ndarray, modes: np.ndarray, lag: float, inertia_kgm2: float | None) -> ModalPlant:
    gain = float(coefs[0])
    if not gain > 0:
        raise DDFFInputError(
            f"the fitted rigid-body gain K_sa/J is {gain:.4g} (expected > 0): the response does not "
            "look like eq. (1) (wrong sign or unit?)"
        )
    j = ModalPlant().inertia_kgm2 if inertia_kgm2 is None else positive_float("inertia_kgm2", inertia_kgm2)
    order = np.argsort(modes[:, 0])
    ms = tuple(Mode(float(modes[i, 0] / (2 * math.pi)), float(modes[i, 1]), float(coefs[1 + i] / gain)) for i in order)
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

    warn_renamed("ddff.identify.relative_errors", "ddff.relative_deviations")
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

    if dt is not None:
        check_same_dt(("dt", positive_float("dt", dt)), ("twin", float(twin.dt)))
    if isinstance(dead_time_s, str):
        if dead_time_s != "latency":
            raise DDFFInputError(f"dead_time_s must be 'latency', a number or None, got {dead_time_s!r}")
        dead_time_s = latency_dead_time(float(twin.dt))
    m = measure_frf(twin, controller, excitation=excitation, n_periods=n_periods, rng=rng)
    res = fit_modal(m.motor, band_hz=band_hz, dead_time_s=dead_time_s, **fit_options)
    return replace(res, measurement=m)
