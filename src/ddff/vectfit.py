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
from dataclasses import dataclass

import numpy as np

from ._checks import ROUNDOFF, as_array, as_frequencies, checked_api, integer, positive_float, side, warn
from .errors import DDFFInputError, IdentificationWarning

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
#: Largest |response| :func:`vector_fit` takes (its squares must stay inside double precision).
MAX_RESPONSE_ABS = 1e100
#: :func:`vector_fit` warns when its last misfit is this fraction below the best of the
#: three iterations before (the fit was still improving when ``n_iter`` ran out).
_STILL_FALLING = 0.01


@dataclass(frozen=True, eq=False)
class VectorFit:
    """A rational fit in pole-residue form (physical units: rad/s).

    One response ``H(s) = sum_n r_n / (s - a_n) + g_1 / s + g_2 / s^2 + d + e s`` or
    ``R`` responses sharing the poles ``a_n`` (each with its own residues and terms).

    Attributes
    ----------
    poles : ndarray of complex, shape (n,)
        Free poles, one per conjugate pair (``Im >= 0``; real poles have ``Im = 0``), all
        with ``Re < 0``, in rad/s, sorted by ``|a|``.
    residues : ndarray of complex, shape (n,) or (R, n)
        Residue of each pole (its conjugate pair has the conjugate residue); one row per
        response when ``R`` responses were fitted.
    rigid : ndarray of float, shape (2,) or (R, 2)
        Coefficients ``(g_1, g_2)`` of the fixed terms ``g_1 / s + g_2 / s^2`` (zeros when
        the fit had no rigid body).
    direct : float or ndarray of float, shape (R,)
        Constant term ``d``.
    rms_error : float
        Weighted RMS misfit ``sqrt(mean |w (H_fit - H)|^2)`` over every response and
        frequency; with the default relative weights it is the RMS relative error.
    iterations : int
        Pole-relocation iterations run.
    converged : bool
        True when the iteration stopped because the poles stopped moving (relative move
        below ``tol``), the misfit reached rounding level, or the misfit stopped
        changing (by less than ``tol_rms``) for 3 iterations.
    proportional : float or ndarray of float, shape (R,)
        Coefficient ``e`` (s) of the proportional term ``e s``; 0 when not fitted.
    rms_errors : ndarray of float, shape (R,), optional
        The weighted RMS misfit of each response (default: ``rms_error`` for each).
    """

    poles: np.ndarray
    residues: np.ndarray
    rigid: np.ndarray
    direct: float | np.ndarray
    rms_error: float
    iterations: int
    converged: bool
    proportional: float | np.ndarray = 0.0
    rms_errors: np.ndarray | None = None

    def __post_init__(self) -> None:
        p = np.asarray(self.poles, dtype=complex).ravel()
        r = np.asarray(self.residues, dtype=complex)
        if r.ndim not in (1, 2) or r.shape[-1] != p.size:
            raise DDFFInputError(f"residues must have one value per pole ({p.size}) per response, got {r.shape}")
        lead = r.shape[:-1]
        g = np.asarray(self.rigid, dtype=float)
        if g.shape != lead + (2,):
            raise DDFFInputError(f"rigid must have shape {lead + (2,)} (1/s and 1/s^2 terms), got {g.shape}")
        terms = {}
        for name in ("direct", "proportional"):
            v = np.broadcast_to(np.asarray(getattr(self, name), dtype=float), lead).copy()
            terms[name] = float(v) if not lead else v
        rms_each = np.full(lead or (1,), float(self.rms_error)) if self.rms_errors is None else self.rms_errors
        rms_each = np.asarray(rms_each, dtype=float).reshape(lead or (1,))
        for name, arr in (("poles", p), ("residues", r), ("rigid", g), ("rms_errors", rms_each), *terms.items()):
            if isinstance(arr, np.ndarray):
                arr = arr.copy()
                arr.flags.writeable = False
            object.__setattr__(self, name, arr)

    @property
    def n_responses(self) -> int:
        """Number of responses fitted with these poles (1 for a 1-D fit)."""
        return 1 if self.residues.ndim == 1 else int(self.residues.shape[0])

    def evaluate(self, freq_hz: object) -> np.ndarray:
        """The fitted ``H(j 2 pi f)`` at ``freq_hz`` (Hz, >= 0; 0 only without rigid body).

        Parameters
        ----------
        freq_hz : array_like, shape (K,)
            Frequencies in Hz.

        Returns
        -------
        ndarray of complex, shape (K,) or (R, K)
            One row per response when ``R`` responses were fitted.
        """
        f = as_frequencies("freq_hz", freq_hz)
        s = 2j * np.pi * f
        res = np.atleast_2d(self.residues)
        g = np.atleast_2d(self.rigid)
        d = np.atleast_1d(self.direct)
        e = np.atleast_1d(self.proportional)
        out = np.empty((res.shape[0],) + s.shape, complex)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv1 = 1.0 / s
            for i in range(res.shape[0]):
                h = d[i] + e[i] * s + 0j
                if g[i, 0] != 0.0:
                    h = h + g[i, 0] * inv1
                if g[i, 1] != 0.0:
                    h = h + g[i, 1] * inv1**2
                for a, r in zip(self.poles, res[i], strict=True):
                    h = h + r / (s - a)
                    if a.imag != 0.0:
                        h = h + np.conj(r) / (s - np.conj(a))
                out[i] = h
        return out[0] if self.residues.ndim == 1 else out

    def freqresp(self, freq_hz: object) -> np.ndarray:
        """:meth:`evaluate` under the name the rest of ddff gives a frequency response.

        Parameters
        ----------
        freq_hz : array_like
            As :meth:`evaluate`.
        """
        return self.evaluate(freq_hz)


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
    h = np.abs(as_array("response", response, complex))
    if not np.all(np.isfinite(h)):
        raise DDFFInputError("response must be finite for relative weights")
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


def _fixed_basis(s: np.ndarray, rigid: bool, direct: bool, proportional: bool = False) -> np.ndarray:
    """Columns of the terms that are fitted but never relocated: ``1/s, 1/s^2``, ``1``, ``s``."""
    cols = []
    if rigid:
        cols += [1.0 / s, 1.0 / s**2]
    if direct:
        cols.append(np.ones_like(s))
    if proportional:
        cols.append(s)
    return np.column_stack(cols) if cols else np.zeros((s.size, 0), complex)


def _real_rows(a: np.ndarray) -> np.ndarray:
    return np.vstack([a.real, a.imag])


def _relocate(s: np.ndarray, h: np.ndarray, w: np.ndarray, poles: list[complex], fixed: np.ndarray) -> np.ndarray:
    """One relaxed pole-relocation step for ``R`` responses sharing sigma; the new poles.

    Each response ``r`` has its own numerator unknowns (residues and fixed terms) and
    the shared ``sigma = sum c~_n phi_n + d~``. The numerator unknowns of a response are
    eliminated by a QR of its block ``[w phi, w F | -w h phi, -w h]`` (fast vector
    fitting, Deschrijver et al. 2008): the trailing block of its R factor is what the
    response adds to the least-squares problem of ``sigma``. Those blocks are stacked with
    the relaxation row ``Re sum_k sigma(s_k) = K`` (Gustavsen 2006: excludes sigma = 0) and
    solved. For one response this is the full least-squares problem, to rounding.
    """
    phi = _basis(s, poles)
    nb, nf, ns = phi.shape[1], fixed.shape[1], s.size
    n_resp = h.shape[0]
    blocks = []
    for i in range(n_resp):
        wi, whi = w[i][:, None], (w[i] * h[i])[:, None]
        a = _real_rows(np.hstack([wi * phi, wi * fixed, -whi * phi, -whi]))
        scale = np.linalg.norm(a, axis=0)
        scale[scale == 0.0] = 1.0
        r = np.linalg.qr(a / scale, mode="r")
        k = nb + nf
        blocks.append(r[k:, k:] * scale[k:])  # back to the unscaled sigma unknowns
    r22 = np.vstack(blocks)
    beta = float(np.sqrt(np.sum(np.abs(w * h) ** 2))) / (ns * math.sqrt(n_resp))
    extra = np.zeros(nb + 1)
    extra[:nb] = beta * np.sum(phi, axis=0).real
    extra[-1] = beta * ns
    rhs = np.zeros(r22.shape[0] + 1)
    rhs[-1] = beta * ns
    x = _lstsq_real(np.vstack([r22, extra]), rhs)
    c_sig, d_sig = x[:nb], x[-1]
    if abs(d_sig) < 1e-8 * max(1.0, float(np.max(np.abs(c_sig), initial=0.0))):
        # relaxed solution degenerate: fall back to the classical sigma(inf) = 1
        c_sig, d_sig = _lstsq_real(r22[:, :nb], -r22[:, nb]), 1.0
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


@dataclass(frozen=True)
class _Terms:
    """Residue-step result in scaled units (private): one row per response."""

    residues: np.ndarray  # (R, n) complex
    rigid: np.ndarray  # (R, 2)
    direct: np.ndarray  # (R,)
    proportional: np.ndarray  # (R,)
    rms_each: np.ndarray  # (R,)
    rms: float


def _residues(
    s: np.ndarray, h: np.ndarray, w: np.ndarray, poles: list[complex], rigid: bool, direct: bool, proportional: bool
) -> _Terms:
    """Residue step on fixed poles, response by response (``h``, ``w`` of shape (R, K))."""
    phi = _basis(s, poles)
    fixed = _fixed_basis(s, rigid, direct, proportional)
    a = np.hstack([phi, fixed])
    n_resp = h.shape[0]
    res = np.zeros((n_resp, len(poles)), complex)
    g, d, e, rms = np.zeros((n_resp, 2)), np.zeros(n_resp), np.zeros(n_resp), np.zeros(n_resp)
    for k in range(n_resp):
        x = _lstsq_real(w[k][:, None] * a, w[k] * h[k])
        misfit = w[k] * (a @ x - h[k])
        rms[k] = float(np.sqrt(np.mean(np.abs(misfit) ** 2)))
        i = 0
        for j, p in enumerate(poles):
            if p.imag == 0.0:
                res[k, j] = x[i]
                i += 1
            else:
                res[k, j] = complex(x[i], x[i + 1])
                i += 2
        if rigid:
            g[k], i = x[i : i + 2], i + 2
        if direct:
            d[k], i = x[i], i + 1
        if proportional:
            e[k] = x[i]
    return _Terms(res, g, d, e, rms, float(np.sqrt(np.mean(rms**2))))


def _checked_data(
    freq_hz: object, response: object, weights: object, *, rigid_body: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """``(f, h, w, one)``: ``h`` and ``w`` of shape (R, K); ``one`` when ``response`` was 1-D."""
    f = as_array("freq_hz", freq_hz)
    h = as_array("response", response, complex)
    if f.ndim != 1 or f.size < 4:
        raise DDFFInputError(f"freq_hz must be 1-D with at least 4 frequencies, got shape {f.shape}")
    one = h.ndim == 1
    if h.ndim not in (1, 2) or h.shape[-1] != f.size or h.size == 0:
        raise DDFFInputError(
            f"response must have shape (K,) or (R, K) with K = {f.size} (the frequencies), got {h.shape}"
        )
    h2 = h.reshape(-1, f.size)
    if not np.all(np.isfinite(f)):
        raise DDFFInputError("freq_hz must be finite")
    if rigid_body and not np.all(f > 0):
        raise DDFFInputError(
            f"freq_hz must be > 0 with rigid_body=True (the terms g_1/s + g_2/s^2 are infinite at 0 Hz), "
            f"got {float(f.min())!r}; drop the 0 Hz line or fit with rigid_body=False"
        )
    if not np.all(f >= 0):
        raise DDFFInputError(f"freq_hz must be >= 0, got {float(f.min())!r}")
    peak = float(np.max(np.abs(h2))) if np.all(np.isfinite(h2)) else 0.0
    if peak > MAX_RESPONSE_ABS:  # its squares in the least squares overflow (an SVD that does not converge)
        raise DDFFInputError(
            f"response has values up to {peak:.3g}, beyond what the fit can square in double precision "
            f"(|response| <= {MAX_RESPONSE_ABS:g}); a unit error or a damaged file?"
        )
    if not np.all(np.isfinite(h2)):
        bad = np.argwhere(~np.isfinite(h2))[0]
        where = f"response[{bad[0]}, {bad[1]}]" if not one else f"response[{bad[1]}]"
        raise DDFFInputError(f"response must be finite, got {complex(h2[tuple(bad)])} at {where} ({f[bad[1]]:g} Hz)")
    if weights is None:
        w = relative_weights(h2)
    else:
        w = as_array("weights", weights)
        if w.shape == f.shape:
            w = np.broadcast_to(w, h2.shape)
        if w.shape != h2.shape or not (np.all(np.isfinite(w)) and np.all(w >= 0) and np.all(np.any(w > 0, axis=-1))):
            raise DDFFInputError(
                f"weights must be finite, >= 0, not all zero, of shape (K,) = {f.shape} or that of response "
                f"{h.shape}, got {np.shape(weights)}"
            )
    return f, h2, np.asarray(w, dtype=float), one


def _as_start(poles: object, f: np.ndarray, n_pairs: int, n_real: int) -> np.ndarray:
    if poles is not None:
        start = as_array("poles", poles, complex)
        if start.ndim != 1 or start.size == 0 or not np.all(np.isfinite(start)):
            raise DDFFInputError(f"poles must be a non-empty 1-D array of finite values in rad/s, got {start!r}")
        if np.any(start == 0):
            raise DDFFInputError(
                "poles must be nonzero (a starting pole at 0 duplicates the rigid body: rigid_body=True fits it)"
            )
        return start
    n_pairs = integer("n_pairs", n_pairs, minimum=0)
    n_real = integer("n_real", n_real, minimum=0)
    if n_pairs + n_real == 0:
        raise DDFFInputError("n_pairs + n_real must be >= 1 (the fit needs at least one free pole)")
    out = [initial_poles(f, n_pairs)] if n_pairs else []
    if n_real:
        pos = f[f > 0]
        lo = float(pos.min()) if pos.size else float(f.max()) / 1e3
        out.append(-2.0 * np.pi * np.geomspace(lo, float(f.max()), n_real + 2)[1:-1] + 0j)
    return np.concatenate(out)


def vector_fit(
    freq_hz: object,
    response: object,
    *,
    poles: object = None,
    n_pairs: int = 4,
    n_real: int = 0,
    weights: object = None,
    rigid_body: bool = True,
    direct: bool = True,
    proportional: bool = False,
    n_iter: int = 100,
    tol: float = 1e-10,
    tol_rms: float = 1e-6,
) -> VectorFit:
    """Relaxed vector fitting of one response, or of several with shared poles.

    Fits ``H_r(s) = sum_n r_{r,n} / (s - a_n) [+ g_1 / s + g_2 / s^2] [+ d] [+ e s]``
    to samples ``H_r(j 2 pi f_k)``, ``r = 1..R``, all responses sharing the poles
    ``a_n`` (modes of one structure seen at several outputs); docs/identify.md.

    Parameters
    ----------
    freq_hz : array_like, shape (K,)
        Frequencies in Hz (> 0; 0 allowed with ``rigid_body=False``), K >= 4.
    response : array_like of complex, shape (K,) or (R, K)
        ``H(j 2 pi f)``, one row per response; remove any known dead time first
        (vector fitting is rational).
    poles : array_like of complex, optional
        Starting poles in rad/s (real ones, and one or both of each complex pair);
        default ``n_pairs`` lightly damped pairs spread over the band
        (:func:`initial_poles`) and ``n_real`` real poles spread logarithmically.
    n_pairs : int
        Number of starting complex pole pairs when ``poles`` is not given (default 4:
        room for two modes and for poles that only absorb noise and unmodelled
        effects; :func:`classify_poles` tells them apart).
    n_real : int
        Number of starting real poles when ``poles`` is not given (default 0).
    weights : array_like, shape (K,) or (R, K), optional
        Per-frequency weights ``w_k`` (the fit minimises ``sum |w_k (H_fit - H_k)|^2``);
        default :func:`relative_weights` (``1/|H_r|``, each response to the same
        relative accuracy).
    rigid_body : bool
        Include the fixed rigid-body terms ``g_1/s + g_2/s^2`` (default True): the double
        pole at 0 is fitted but never relocated.
    direct : bool
        Include a constant term ``d`` (default True).
    proportional : bool
        Include a proportional term ``e s`` (default False).
    n_iter : int
        Maximum pole-relocation iterations (default 100, what the standard toolboxes
        allow; :func:`ddff.identify.fit_modal` passes its own default, 30).
    tol : float
        Convergence: largest relative pole move in an iteration (default 1e-10).
    tol_rms : float
        Convergence: the misfit changed by less than this fraction for 3 iterations
        (default 1e-6); poles that only absorb noise wander once the fit has settled.

    Returns
    -------
    VectorFit
        The last iterate (under noise the lowest-misfit iterate tends to be an
        overfitted pole set; the plain iteration keeps the physical poles better).

    Raises
    ------
    DDFFInputError
        Bad shapes, non-finite or negative frequencies, bad weights or poles.

    Warns
    -----
    IdentificationWarning
        Only when the misfit was still falling when ``n_iter`` ran out: the last is more
        than 1 % below the best of the three before (a fit at rounding level, or one
        whose misfit has settled while noise-fitting poles wander, does not warn).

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
    f, h, w, one = _checked_data(freq_hz, response, weights, rigid_body=rigid_body)
    n_iter = integer("n_iter", n_iter, minimum=0)
    tol = positive_float("tol", tol)
    tol_rms = positive_float("tol_rms", tol_rms)
    start = _as_start(poles, f, n_pairs, n_real)
    w0 = 2.0 * math.pi * float(f.max())
    s = 2j * np.pi * f / w0
    current = _split(_stabilise(start / w0))
    flags = (bool(rigid_body), bool(direct), bool(proportional))
    fixed = _fixed_basis(s, *flags)
    n_free = sum(1 if a.imag == 0.0 else 2 for a in current)
    if 2 * n_free + fixed.shape[1] + 1 > 2 * f.size:  # the relocation's unknowns, real and imaginary rows
        raise DDFFInputError(
            f"{n_free} free poles (n_pairs/n_real or poles) and {fixed.shape[1]} fixed terms need at least "
            f"{(2 * n_free + fixed.shape[1] + 2) // 2} frequencies, got {f.size}: use fewer poles"
        )
    data_rms = float(np.sqrt(np.mean(np.abs(w * h) ** 2)))
    floor = 1e-10 * data_rms  # rounding level of the misfit
    terms = _residues(s, h, w, current, *flags)
    history = [terms.rms]
    converged, it, stall = n_iter == 0, 0, 0
    for it in range(1, n_iter + 1):  # noqa: B007 - the count is reported
        new = _split(_stabilise(_relocate(s, h, w, current, fixed)))
        move = _max_move(current, new)
        current = new
        terms = _residues(s, h, w, current, *flags)
        change = abs(history[-1] - terms.rms) / max(terms.rms, floor)
        history.append(terms.rms)
        stall = stall + 1 if change < tol_rms else 0
        if move < tol or terms.rms <= floor or stall >= 3:
            converged = True
            break
    # only a misfit still falling is a fit that more iterations would improve; one that
    # jitters (poles fitting noise wander) has settled
    falling = 1.0 - history[-1] / min(history[-4:-1]) if len(history) > 1 else 0.0
    if not converged and falling > _STILL_FALLING:
        warn(
            f"vector_fit: the misfit still fell by {falling:.2g} of itself in the last iterations of "
            f"n_iter={n_iter} (RMS misfit {terms.rms:.3g}); raise n_iter or check the data",
            IdentificationWarning,
        )
    return _physical(current, terms, w0, one, it, converged)


def _physical(poles: list[complex], terms: _Terms, w0: float, one: bool, iterations: int, converged: bool) -> VectorFit:
    """A :class:`VectorFit` in physical units from the scaled fit (poles sorted by |a|)."""
    p = np.array(poles, dtype=complex)
    order = np.argsort(np.abs(p), kind="stable")
    # r~/(s~ - a~) = r~ w0 / (s - a); g1~/s~ = g1~ w0 / s; e~ s~ = (e~ / w0) s
    res = terms.residues[:, order] * w0
    rigid = terms.rigid * np.array([w0, w0**2])
    pick = (lambda x: x[0]) if one else (lambda x: x)
    return VectorFit(
        poles=p[order] * w0,
        residues=pick(res),
        rigid=pick(rigid),
        direct=pick(terms.direct),
        rms_error=terms.rms,
        iterations=iterations,
        converged=converged,
        proportional=pick(terms.proportional / w0),
        rms_errors=terms.rms_each,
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
    proportional: bool = False,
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
    response : array_like of complex, shape (K,) or (R, K)
        ``H(j 2 pi f)`` to fit (dead time removed, as for :func:`vector_fit`).
    keep : array_like of bool, shape (n,), optional
        Which of ``fit.poles`` to keep (e.g. ``[v.is_mode for v in verdicts]``);
        default all.
    weights : array_like, shape (K,) or (R, K), optional
        Per-frequency weights, finite, >= 0, not all zero; default
        :func:`relative_weights`.
    rigid_body : bool, default True
        Include the fixed rigid-body terms ``g_1/s + g_2/s^2``.
    direct : bool, default True
        Include a constant term ``d``.
    proportional : bool, default False
        Include a proportional term ``e s``.

    Returns
    -------
    VectorFit
        The kept poles with their new residues, rigid, direct and proportional terms
        and RMS misfit; ``iterations`` and ``converged`` are copied from ``fit``.

    Raises
    ------
    DDFFInputError
        Bad shapes or values of the data, or ``keep`` not of one value per pole.
    """
    f, h, w, one = _checked_data(freq_hz, response, weights, rigid_body=rigid_body)
    mask = np.ones(fit.poles.size, bool) if keep is None else np.asarray(keep, dtype=bool)
    if mask.shape != fit.poles.shape:
        raise DDFFInputError(f"keep must have one value per pole ({fit.poles.size}), got {mask.size}")
    w0 = 2.0 * math.pi * float(f.max())
    s = 2j * np.pi * f / w0
    poles = _split(fit.poles[mask] / w0)
    terms = _residues(s, h, w, poles, bool(rigid_body), bool(direct), bool(proportional))
    return _physical(poles, terms, w0, one, fit.iterations, fit.converged)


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
    residues = np.atleast_2d(fit.residues)
    for j, a in enumerate(fit.poles):
        fn = abs(a) / (2 * math.pi)
        zeta = -a.real / abs(a)
        if a.imag == 0.0:
            contrib, reason = math.nan, "real pole"
        else:
            # of several responses, the one the pole matters most to
            total = np.abs(np.atleast_1d(fit.evaluate(np.array([a.imag / (2 * math.pi)]))[..., 0]))
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(total > 0, np.abs(residues[:, j]) / abs(a.real) / total, math.inf)
            contrib = float(np.max(ratio))
            # each figure is good to its round-off (a few operations on the pole and the
            # residues: ROUNDOFF): within it of a limit is the limit's case (inside, a mode)
            tol_f, tol_z, tol_c = ROUNDOFF * fn, ROUNDOFF * zeta, ROUNDOFF * contrib
            if side(fn, lo, tol_f) < 0 or side(fn, hi, tol_f) > 0:
                reason = f"outside the band {lo:g}-{hi:g} Hz"
            elif side(zeta, max_damping, tol_z) > 0:
                reason = f"damping {zeta:.3g} > max_damping {max_damping:g}"
            elif side(contrib, min_contribution, tol_c) < 0:
                reason = f"contribution {contrib:.3g} < min_contribution {min_contribution:g}"
            else:
                reason = ""
        out.append(PoleVerdict(complex(a), fn, float(zeta), float(contrib), reason == "", reason))
    return _mark_duplicates(out)


def _within_half_width(a: complex, b: complex) -> bool:
    """``|a - b| < |Re b|`` beyond round-off (of the difference: ROUNDOFF of ``|a| + |b|``);
    at the half-width to round-off, two poles are not duplicates (the boundary's case)."""
    return side(abs(a - b), abs(b.real), ROUNDOFF * (abs(a) + abs(b))) < 0


def _mark_duplicates(verdicts: list[PoleVerdict]) -> tuple[PoleVerdict, ...]:
    """Of two modes closer than the half-power half-width ``|Re a|``, keep the stronger."""
    order = sorted((i for i, v in enumerate(verdicts) if v.is_mode), key=lambda i: -verdicts[i].contribution)
    kept: list[int] = []
    for i in order:
        a = verdicts[i].pole
        twin = next((j for j in kept if _within_half_width(a, verdicts[j].pole)), None)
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


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
