"""Weighted, relaxed vector fitting (Gustavsen and Semlyen) with fixed rigid-body poles.

Vector fitting (the paper's ref. [18]; relaxation: Gustavsen, IEEE Trans. Power Del.
21(3), 2006) fits a rational function in pole-residue form

``H(s) ~ sum_n r_n / (s - a_n) + g_1 / s + g_2 / s^2 + d``

to samples ``H(j w_k)`` by iterating two linear least-squares problems: the *pole
relocation* step fits ``sigma(s) H(s)`` and ``sigma(s)`` on the current poles and moves
the poles to the zeros of ``sigma``; the *residue* step fits the residues on the final
poles. The double pole at ``s = 0`` (the rigid body of eq. (1)) is *fixed*: it appears
in the numerator basis of both steps but not in ``sigma``, so it is never relocated.

Frequencies are normalised by the largest one before any least squares, columns are
equilibrated, and every fitted pole is kept stable (unstable ones are reflected). The
result is a frozen :class:`VectorFit`; :func:`classify_poles` marks poles that are not
vibration modes (real, outside the band, over-damped, insignificant) and
:func:`refit_residues` re-solves the residue step without them.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from ._checks import as_array, integer, positive_float
from ._compat import warn_renamed
from .errors import DDFFInputError

__all__ = [
    "VectorFit",
    "PoleVerdict",
    "vector_fit",
    "initial_poles",
    "refit_residues",
    "classify_poles",
    "relative_weights",
]

_REAL_POLE_RTOL = 1e-8  # |Im a| <= this * |a|: a real pole


@dataclass(frozen=True, eq=False)
class VectorFit:
    """A rational fit in pole-residue form (physical units: rad/s).

    Attributes
    ----------
    poles : ndarray of complex, shape (n,)
        Free poles, one per conjugate pair (``Im >= 0``), all with ``Re < 0``.
    residues : ndarray of complex, shape (n,)
        Residue of each pole (its conjugate pair has the conjugate residue).
    rigid : ndarray of float, shape (2,)
        Coefficients ``(g_1, g_2)`` of the fixed terms ``g_1 / s + g_2 / s^2`` (zeros when
        the fit had no rigid body).
    direct : float
        Constant term ``d``.
    rms_error : float
        Weighted RMS misfit ``sqrt(mean |w (H_fit - H)|^2)``; with the default relative
        weights it is the RMS relative error.
    iterations : int
        Pole-relocation iterations run.
    converged : bool
        True when the poles moved by less than ``tol`` (relative) in the last iteration.
    """

    poles: np.ndarray
    residues: np.ndarray
    rigid: np.ndarray
    direct: float
    rms_error: float
    iterations: int
    converged: bool

    def __post_init__(self) -> None:
        p = np.asarray(self.poles, dtype=complex).ravel()
        r = np.asarray(self.residues, dtype=complex).ravel()
        if p.shape != r.shape:
            raise DDFFInputError(f"residues must have one value per pole ({p.size}), got {r.size}")
        g = np.asarray(self.rigid, dtype=float).ravel()
        if g.shape != (2,):
            raise DDFFInputError(f"rigid must have 2 values (1/s and 1/s^2 terms), got {g.size}")
        for name, arr in (("poles", p), ("residues", r), ("rigid", g)):
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "direct", float(self.direct))

    def evaluate(self, freq_hz: object) -> np.ndarray:
        """Deprecated alias of :meth:`freqresp`."""
        warn_renamed("VectorFit.evaluate", "VectorFit.freqresp")
        return self.freqresp(freq_hz)

    def freqresp(self, freq_hz: object) -> np.ndarray:
        """The fitted ``H(j 2 pi f)`` at ``freq_hz`` (Hz, > 0).

        Parameters
        ----------
        freq_hz : array_like
            Frequencies in Hz (> 0).

        Returns
        -------
        ndarray of complex
        """
        s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
        h = self.rigid[0] / s + self.rigid[1] / s**2 + self.direct
        for a, r in zip(self.poles, self.residues, strict=True):
            h = h + r / (s - a)
            if a.imag != 0.0:
                h = h + np.conj(r) / (s - np.conj(a))
        return h


@dataclass(frozen=True)
class PoleVerdict:
    """Why a fitted pole is, or is not, taken as a vibration mode.

    Attributes
    ----------
    pole : complex
        The pole in rad/s (``Im >= 0``).
    freq_hz, damping : float
        ``|a| / 2 pi`` and ``-Re a / |a|``.
    contribution : float
        Peak magnitude of the pole pair's term, ``|r| / |Re a|``, relative to the fitted
        ``|H|`` at ``Im a``: about 1 for a resonance that dominates its neighbourhood,
        near 0 for a pole that only patches the fit.
    is_mode : bool
        True when the pole passes every test.
    reason : str
        Empty for a mode, else why not (``"real pole"``, ``"outside the band ..."``...).
    """

    pole: complex
    freq_hz: float
    damping: float
    contribution: float
    is_mode: bool
    reason: str


def relative_weights(response: object) -> np.ndarray:
    """``1 / |H|``: every frequency fitted to the same *relative* accuracy.

    Parameters
    ----------
    response : array_like of complex
        The response ``H`` to be fitted, any shape; nonzero everywhere.

    Returns
    -------
    ndarray of float, same shape as ``response``
        ``1 / |H|``, in ``1 / unit`` of the response.

    Raises
    ------
    DDFFInputError
        If the response has a zero.
    """
    h = np.abs(np.asarray(response, dtype=complex))
    if np.any(h == 0.0):
        raise DDFFInputError("response must be nonzero everywhere for relative weights, got a zero")
    return 1.0 / h


def initial_poles(freq_hz: object, n_pairs: int, *, spacing: str = "linear") -> np.ndarray:
    """Gustavsen's starting poles: ``n_pairs`` lightly damped pairs ``-b/100 + j b``.

    ``b`` is spread linearly (default; resonances) or logarithmically over the band.

    Parameters
    ----------
    freq_hz : array_like
        The fitted frequencies in Hz (> 0); only their minimum and maximum are used.
    n_pairs : int
        Number of complex pole pairs, integer >= 1.
    spacing : {"linear", "log"}, default "linear"
        How the imaginary parts ``b`` are spread over ``[min f, max f]``: ``n_pairs``
        points strictly inside the band, evenly in frequency or in log frequency (a
        single linear pair sits at the band's centre).

    Returns
    -------
    ndarray of complex, shape (n_pairs,)
        One pole per pair (``Im > 0``) in rad/s, damping ratio about 0.01.

    Raises
    ------
    DDFFInputError
        If ``n_pairs`` is not an integer >= 1 or ``spacing`` is unknown.
    """
    f = np.asarray(freq_hz, dtype=float)
    n = integer("n_pairs", n_pairs, minimum=1)
    lo, hi = float(f.min()), float(f.max())
    if spacing == "linear":
        b = np.linspace(lo, hi, n + 2)[1:-1] if n > 1 else np.array([0.5 * (lo + hi)])
    elif spacing == "log":
        b = np.geomspace(lo, hi, n + 2)[1:-1]
    else:
        raise DDFFInputError(f"spacing must be 'linear' or 'log', got {spacing!r}")
    w = 2.0 * np.pi * b
    return -w / 100.0 + 1j * w


# --------------------------------------------------------------------------- numerics
def _split(poles: np.ndarray) -> list[complex]:
    """Poles as a list of one entry per real pole / conjugate pair (``Im >= 0``)."""
    out = []
    for a in np.asarray(poles, dtype=complex):
        if abs(a.imag) <= _REAL_POLE_RTOL * abs(a):
            out.append(complex(a.real, 0.0))
        elif a.imag > 0:
            out.append(complex(a))
        # Im < 0: the conjugate of a pole already listed (or to be listed)
    return out


def _basis(s: np.ndarray, poles: list[complex]) -> np.ndarray:
    """Real-coefficient basis columns: one per real pole, two per pair (Gustavsen's form)."""
    cols = []
    for a in poles:
        if a.imag == 0.0:
            cols.append(1.0 / (s - a.real))
        else:
            p1, p2 = 1.0 / (s - a), 1.0 / (s - np.conj(a))
            cols += [p1 + p2, 1j * (p1 - p2)]
    return np.column_stack(cols) if cols else np.zeros((s.size, 0), complex)


def _lstsq_real(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Real least squares of complex rows ``a x = b`` (x real), columns equilibrated."""
    ar = np.vstack([a.real, a.imag]) if np.iscomplexobj(a) else a
    br = np.concatenate([b.real, b.imag]) if np.iscomplexobj(b) else b
    scale = np.linalg.norm(ar, axis=0)
    scale[scale == 0.0] = 1.0
    x = np.linalg.lstsq(ar / scale, br, rcond=None)[0]
    return x / scale


def _fixed_basis(s: np.ndarray, rigid: bool, direct: bool) -> np.ndarray:
    cols = []
    if rigid:
        cols += [1.0 / s, 1.0 / s**2]
    if direct:
        cols.append(np.ones_like(s))
    return np.column_stack(cols) if cols else np.zeros((s.size, 0), complex)


def _relocate(s: np.ndarray, h: np.ndarray, w: np.ndarray, poles: list[complex], fixed: np.ndarray) -> np.ndarray:
    """One relaxed pole-relocation step; returns the zeros of sigma (new poles)."""
    phi = _basis(s, poles)
    nb, nf, ns = phi.shape[1], fixed.shape[1], s.size
    wh = (w * h)[:, None]
    a = np.hstack([w[:, None] * phi, w[:, None] * fixed, -wh * phi, -wh])
    ar = np.vstack([a.real, a.imag])
    # relaxation (Gustavsen 2006): Re sum_k sigma(s_k) = Ns, so sigma = 0 is excluded
    beta = float(np.linalg.norm(w * h)) / ns
    extra = np.zeros(ar.shape[1])
    extra[nb + nf : nb + nf + nb] = beta * np.sum(phi, axis=0).real
    extra[-1] = beta * ns
    rhs = np.zeros(ar.shape[0] + 1)
    rhs[-1] = beta * ns
    x = _lstsq_real(np.vstack([ar, extra]), rhs)
    c_sig, d_sig = x[nb + nf : nb + nf + nb], x[-1]
    if abs(d_sig) < 1e-8 * max(1.0, float(np.max(np.abs(c_sig), initial=0.0))):
        # relaxed solution degenerate: fall back to the classical sigma(inf) = 1
        a2 = np.hstack([w[:, None] * phi, w[:, None] * fixed, -wh * phi])
        x = _lstsq_real(a2, (w * h).astype(complex))
        c_sig, d_sig = x[nb + nf :], 1.0
    am, bm = _state_space(poles)
    return np.linalg.eigvals(am - np.outer(bm, c_sig) / d_sig)


def _state_space(poles: list[complex]) -> tuple[np.ndarray, np.ndarray]:
    """Real (A, b) with ``c (sI - A)^-1 b`` equal to the basis of :func:`_basis`."""
    n = sum(1 if a.imag == 0.0 else 2 for a in poles)
    am, bm = np.zeros((n, n)), np.zeros(n)
    i = 0
    for a in poles:
        if a.imag == 0.0:
            am[i, i], bm[i] = a.real, 1.0
            i += 1
        else:
            am[i : i + 2, i : i + 2] = [[a.real, a.imag], [-a.imag, a.real]]
            bm[i] = 2.0
            i += 2
    return am, bm


def _stabilise(new: np.ndarray) -> np.ndarray:
    return np.where(new.real > 0.0, -new.real + 1j * new.imag, new)


def _residues(
    s: np.ndarray, h: np.ndarray, w: np.ndarray, poles: list[complex], rigid: bool, direct: bool
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Residue step on fixed poles: (residues, rigid coefs, direct, weighted RMS misfit)."""
    phi = _basis(s, poles)
    fixed = _fixed_basis(s, rigid, direct)
    a = np.hstack([phi, fixed])
    x = _lstsq_real(w[:, None] * a, w * h)
    misfit = w * (a @ x - h)
    res, i = [], 0
    for p in poles:
        if p.imag == 0.0:
            res.append(complex(x[i]))
            i += 1
        else:
            res.append(complex(x[i], x[i + 1]))
            i += 2
    g = np.zeros(2)
    if rigid:
        g, i = x[i : i + 2].copy(), i + 2
    d = float(x[i]) if direct else 0.0
    return np.array(res, dtype=complex), g, d, float(np.sqrt(np.mean(np.abs(misfit) ** 2)))


def _checked_data(freq_hz: object, response: object, weights: object) -> tuple[np.ndarray, ...]:
    f = as_array("freq_hz", freq_hz)
    h = as_array("response", response, complex)
    if f.ndim != 1 or f.size < 4:
        raise DDFFInputError(f"freq_hz must be 1-D with at least 4 frequencies, got shape {f.shape}")
    if h.shape != f.shape:
        raise DDFFInputError(f"response must have the shape of freq_hz {f.shape}, got {h.shape}")
    if not (np.all(np.isfinite(f)) and np.all(f > 0)):
        raise DDFFInputError("freq_hz must be finite and > 0 (the rigid body is infinite at 0 Hz)")
    if not np.all(np.isfinite(h)):
        raise DDFFInputError("response must be finite")
    w = relative_weights(h) if weights is None else as_array("weights", weights)
    if w.shape != f.shape or not (np.all(np.isfinite(w)) and np.all(w >= 0) and np.any(w > 0)):
        raise DDFFInputError(f"weights must be finite, >= 0, not all zero, with the shape of freq_hz {f.shape}")
    return f, h, w


def vector_fit(
    freq_hz: object,
    response: object,
    *,
    n_pairs: int = 4,
    weights: object = None,
    rigid_body: bool = True,
    direct: bool = True,
    poles: object = None,
    n_iter: int = 30,
    tol: float = 1e-10,
    tol_rms: float = 1e-6,
) -> VectorFit:
    """Relaxed vector fitting of ``response(freq_hz)`` with a fixed double pole at 0.

    Parameters
    ----------
    freq_hz : array_like, shape (K,)
        Frequencies in Hz (> 0).
    response : array_like of complex, shape (K,)
        ``H(j 2 pi f)``; remove any known dead time first (vector fitting is rational).
    n_pairs : int
        Number of free complex pole pairs when ``poles`` is not given (default 4: room
        for two modes and for poles that only absorb noise and unmodelled effects;
        :func:`classify_poles` tells them apart).
    weights : array_like, shape (K,), optional
        Per-frequency weights ``w_k`` (the fit minimises ``sum |w_k (H_fit - H_k)|^2``).
        Default :func:`relative_weights` (``1/|H|``).
    rigid_body : bool
        Include the fixed rigid-body terms ``g_1/s + g_2/s^2`` (default True).
    direct : bool
        Include a constant term ``d`` (default True).
    poles : array_like of complex, optional
        Starting poles in rad/s (one per pair, or both of a pair); default
        :func:`initial_poles`.
    n_iter : int
        Maximum pole-relocation iterations (default 30).
    tol : float
        Convergence: largest relative pole move in an iteration (default 1e-10).
    tol_rms : float
        Convergence: the iteration stops when the RMS misfit has not improved by this
        fraction for 3 iterations (default 1e-6); poles that only absorb noise can
        wander or cycle once the fit has settled. The best iterate is returned.

    Returns
    -------
    VectorFit

    Raises
    ------
    DDFFInputError
        Bad shapes, non-finite or non-positive frequencies, bad weights.

    Warns
    -----
    RuntimeWarning
        When the poles have not converged after ``n_iter`` iterations.

    Notes
    -----
    The modal model eq. (1) is ``K/s^2 + sum_i K k_i / (s^2 + 2 zeta_i w_i s + w_i^2)``
    times a dead time: after the dead time is removed it is exactly of the fitted form
    (``g_1 = d = 0``). Frequencies are scaled by ``w_0 = 2 pi max(f)`` internally.

    Examples
    --------
    >>> import numpy as np
    >>> from ddff.vectfit import vector_fit
    >>> f = np.linspace(100.0, 10e3, 400)
    >>> s = 2j * np.pi * f
    >>> w1 = 2 * np.pi * 3000.0
    >>> h = 1e3 / s**2 + 300.0 / (s**2 + 2 * 0.01 * w1 * s + w1**2)
    >>> fit = vector_fit(f, h, n_pairs=1)
    >>> a = complex(fit.poles[0])
    >>> round(abs(a) / (2 * np.pi), 6), round(-a.real / abs(a), 8), round(float(fit.rigid[1]), 6)
    (3000.0, 0.01, 1000.0)
    """
    f, h, w = _checked_data(freq_hz, response, weights)
    n_iter = integer("n_iter", n_iter, minimum=0)
    tol = positive_float("tol", tol)
    tol_rms = positive_float("tol_rms", tol_rms)
    w0 = 2.0 * math.pi * float(f.max())
    s = 2j * np.pi * f / w0
    start = initial_poles(f, n_pairs) if poles is None else np.asarray(poles, dtype=complex)
    if start.ndim != 1 or start.size == 0 or not np.all(np.isfinite(start)):
        raise DDFFInputError(f"poles must be a non-empty 1-D array of finite values, got {start!r}")
    current = _split(_stabilise(start / w0))
    fixed = _fixed_basis(s, rigid_body, direct)
    converged, it, stall = False, 0, 0
    data_rms = float(np.sqrt(np.mean(np.abs(w * h) ** 2)))  # rounding level below 1e-10 of it
    best = (current, *_residues(s, h, w, current, rigid_body, direct))
    for it in range(1, n_iter + 1):  # noqa: B007 - the count is reported
        new = _split(_stabilise(_relocate(s, h, w, current, fixed)))
        move = _max_move(current, new)
        current = new
        trial = (current, *_residues(s, h, w, current, rigid_body, direct))
        # keep the best fit; poles that only absorb noise can cycle once the fit has settled
        if trial[4] < best[4] * (1.0 - tol_rms) - 1e-10 * data_rms:
            best, stall = trial, 0
        else:
            best, stall = (trial if trial[4] <= best[4] else best), stall + 1
        if move < tol or stall >= 3:
            converged = True
            break
    if n_iter and not converged:
        warnings.warn(
            f"vector_fit: the fit still changes after n_iter={n_iter} iterations "
            f"(RMS misfit {best[4]:.3g}); raise n_iter or check the data",
            RuntimeWarning,
            stacklevel=2,
        )
    current, res, g, d, rms = best
    p = np.array(current, dtype=complex)
    order = np.argsort(np.abs(p))
    # back to physical units: r~/(s~ - a~) = r~ w0 / (s - a); g1~/s~ = g1~ w0 / s ...
    return VectorFit(
        poles=p[order] * w0,
        residues=res[order] * w0,
        rigid=g * np.array([w0, w0**2]),
        direct=d,
        rms_error=rms,
        iterations=it,
        converged=converged or n_iter == 0,
    )


def _max_move(old: list[complex], new: list[complex]) -> float:
    if len(old) != len(new):
        return math.inf
    a = np.sort_complex(np.array(old))
    b = np.sort_complex(np.array(new))
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))


def refit_residues(
    fit: VectorFit,
    freq_hz: object,
    response: object,
    *,
    keep: object = None,
    weights: object = None,
    rigid_body: bool = True,
    direct: bool = True,
) -> VectorFit:
    """Residue step again on ``fit``'s poles (only those where ``keep`` is True).

    Use it after dropping spurious poles: the remaining residues then absorb what the
    dropped poles were fitting, in the least-squares sense.

    Parameters
    ----------
    fit : VectorFit
        The fit whose poles (rad/s) are kept fixed.
    freq_hz : array_like, shape (K,)
        Frequencies in Hz (> 0, K >= 4), normally the ones ``fit`` was made on.
    response : array_like of complex, shape (K,)
        ``H(j 2 pi f)`` to fit (dead time removed, as for :func:`vector_fit`).
    keep : array_like of bool, shape (n,), optional
        Which of ``fit.poles`` to keep (e.g. ``[v.is_mode for v in verdicts]``);
        default all.
    weights : array_like, shape (K,), optional
        Per-frequency weights, finite, >= 0, not all zero; default
        :func:`relative_weights`.
    rigid_body : bool, default True
        Include the fixed rigid-body terms ``g_1/s + g_2/s^2``.
    direct : bool, default True
        Include a constant term ``d``.

    Returns
    -------
    VectorFit
        The kept poles with their new residues, rigid and direct terms and RMS
        misfit; ``iterations`` and ``converged`` are copied from ``fit``.

    Raises
    ------
    DDFFInputError
        Bad shapes or values of the data, or ``keep`` not of one value per pole.
    """
    f, h, w = _checked_data(freq_hz, response, weights)
    mask = np.ones(fit.poles.size, bool) if keep is None else np.asarray(keep, dtype=bool)
    if mask.shape != fit.poles.shape:
        raise DDFFInputError(f"keep must have one value per pole ({fit.poles.size}), got {mask.size}")
    w0 = 2.0 * math.pi * float(f.max())
    s = 2j * np.pi * f / w0
    poles = _split(fit.poles[mask] / w0)
    res, g, d, rms = _residues(s, h, w, poles, rigid_body, direct)
    return VectorFit(
        np.array(poles, dtype=complex) * w0,
        res * w0,
        g * np.array([w0, w0**2]),
        d,
        rms,
        fit.iterations,
        fit.converged,
    )


def classify_poles(
    fit: VectorFit,
    *,
    band_hz: tuple[float, float],
    max_damping: float = 0.2,
    min_contribution: float = 0.05,
) -> tuple[PoleVerdict, ...]:
    """Tell vibration modes from spurious poles.

    A pole is *spurious* when it is real (eq. (1) has no real pole besides the rigid
    body), its natural frequency lies outside ``band_hz`` (not supported by the data),
    its damping exceeds ``max_damping`` (a broad patch of the background, not a
    resonance), its pair's peak contribution ``|r| / |Re a|`` is below
    ``min_contribution`` times the fitted ``|H|`` at its frequency (it fits noise or
    a small model error), or it lies within the half-power half-width ``|Re a|`` of a
    stronger mode (a duplicate). Everything else is a mode.

    Parameters
    ----------
    fit : VectorFit
        The fit whose poles are classified.
    band_hz : (float, float)
        The measured band ``(f_min, f_max)`` in Hz.
    max_damping : float
        Largest damping ratio of a mode (default 0.2).
    min_contribution : float
        Smallest relative peak contribution of a mode (default 0.05).

    Returns
    -------
    tuple of PoleVerdict
        One per pole of ``fit``, in its order.
    """
    lo, hi = (positive_float("band_hz[0]", band_hz[0]), positive_float("band_hz[1]", band_hz[1]))
    if lo >= hi:
        raise DDFFInputError(f"band_hz must be (f_min, f_max) with f_min < f_max, got {band_hz!r}")
    out: list[PoleVerdict] = []
    for a, r in zip(fit.poles, fit.residues, strict=True):
        fn = abs(a) / (2 * math.pi)
        zeta = -a.real / abs(a)
        if a.imag == 0.0:
            contrib, reason = math.nan, "real pole"
        else:
            total = abs(complex(fit.freqresp(a.imag / (2 * math.pi))))
            contrib = abs(r) / abs(a.real) / total if total > 0 else math.inf
            if not lo <= fn <= hi:
                reason = f"outside the band {lo:g}-{hi:g} Hz"
            elif zeta > max_damping:
                reason = f"damping {zeta:.3g} > max_damping {max_damping:g}"
            elif contrib < min_contribution:
                reason = f"contribution {contrib:.3g} < min_contribution {min_contribution:g}"
            else:
                reason = ""
        out.append(PoleVerdict(complex(a), fn, float(zeta), float(contrib), reason == "", reason))
    return _mark_duplicates(out)


def _mark_duplicates(verdicts: list[PoleVerdict]) -> tuple[PoleVerdict, ...]:
    """Of two modes closer than the half-power half-width ``|Re a|``, keep the stronger."""
    order = sorted((i for i, v in enumerate(verdicts) if v.is_mode), key=lambda i: -verdicts[i].contribution)
    kept: list[int] = []
    for i in order:
        a = verdicts[i].pole
        twin = next((j for j in kept if abs(a - verdicts[j].pole) < abs(verdicts[j].pole.real)), None)
        if twin is None:
            kept.append(i)
            continue
        v = verdicts[i]
        verdicts[i] = PoleVerdict(
            v.pole,
            v.freq_hz,
            v.damping,
            v.contribution,
            False,
            f"duplicate of the mode at {verdicts[twin].freq_hz:.6g} Hz",
        )
    return tuple(verdicts)
