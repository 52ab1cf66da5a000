"""Fast simulation of a discrete state-space system from rest (private).

``x(k+1) = A x(k) + B w(k)``, ``y(k) = C x(k) + D w(k)``, ``x(0) = 0``, over M samples.

A per-sample Python loop (python-control's ``forced_response`` is one) costs
microseconds a sample, far more than the arithmetic; benchmarks/README.md has the
figures for the loop of Fig. 3. Here, when ``A`` is diagonalisable with a
well-conditioned eigenvector matrix, the recursion runs mode by mode in compiled code:

1. ``A`` is balanced (an exact diagonal scaling by powers of 2): the loop's states mix
   rad, rad/s and V, and without it the eigenvectors are needlessly ill-conditioned.
2. ``A = V diag(lambda) V^-1`` and ``y = Re(C V zeta) + D w`` with the modes
   ``zeta(k+1) = lambda zeta(k) + (V^-1 B w)(k)``. A real mode is one first-order
   :func:`scipy.signal.lfilter` pass; a conjugate pair is one *real* second-order pass
   for ``Re(zeta)`` of one member (``Im(zeta)`` follows from two consecutive samples,
   see :func:`_modal_filters`), half the work of a complex recursion. The record is
   processed in chunks whose work arrays stay in cache (large fresh arrays cost more in
   page faults than in arithmetic), the filter states carried across chunks. Rounding
   error ~ ``cond(V) eps`` relative; the modal path is used only for
   ``cond(V) <= MODAL_COND_MAX`` and pairs with ``|lambda| / |Im lambda| <=
   PAIR_GAIN_MAX`` (Fig. 3 loop with the twin: cond(V) ~ 3e5, ratio <= 80, error
   ~1e-11 of the peak against an 80-bit iteration).
3. Otherwise (a defective or nearly defective ``A``, e.g. an uncontrolled double
   integrator, where any similarity transform moves the double pole off z = 1 by
   ~sqrt(eps) and the response drifts), the plain state recursion is iterated.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import linalg

from ._lazy import signal

#: Largest eigenvector condition number for which the modal path is used.
MODAL_COND_MAX = 1e6
#: Largest |lambda| / |Im lambda| of a conjugate pair for the modal path (the rounding
#: of Re(zeta) enters Im(zeta) amplified by this ratio).
PAIR_GAIN_MAX = 1e4
#: Samples per chunk of the modal path (a few hundred kB of work arrays).
_CHUNK = 8192


def lsim_from_rest(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Outputs, shape (n_out, M), of ``x+ = A x + B w``, ``y = C x + D w`` from ``x = 0``.

    Parameters
    ----------
    a, b, c, d : ndarray
        State-space matrices, shapes (n, n), (n, n_in), (n_out, n), (n_out, n_in).
    w : ndarray, shape (n_in, M)
        Inputs, one row per input, one column per sample.

    Returns
    -------
    ndarray, shape (n_out, M)
    """
    w = np.asarray(w, dtype=float)
    rows = lsim_rows(a, b, c, d, list(w), w.shape[1])
    return np.vstack(rows) if rows else np.zeros((0, w.shape[1]))


def lsim_rows(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, w: Sequence[np.ndarray], n_samples: int
) -> list[np.ndarray]:
    """As :func:`lsim_from_rest`, inputs and outputs as lists of 1-D arrays (one per row).

    Parameters
    ----------
    a, b, c, d : ndarray
        State-space matrices, shapes (n, n), (n, n_in), (n_out, n), (n_out, n_in).
    w : sequence of ndarray
        The ``n_in`` inputs, each of shape (n_samples,); rows that are identically zero
        cost nothing.
    n_samples : int
        Number of samples M.

    Returns
    -------
    list of ndarray
        The ``n_out`` outputs, each of shape (n_samples,).
    """
    a, b, c, d = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (a, b, c, d))
    m = int(n_samples)
    # inputs that are identically zero (no measurement noise, say) cost nothing
    used = [i for i, row in enumerate(w) if np.any(row)]
    b, d, rows = b[:, used], d[:, used], [np.asarray(w[i], dtype=float) for i in used]
    n_out = c.shape[0]
    if a.shape[0] == 0 or not rows:
        return [_feedthrough(d[o], rows, m) for o in range(n_out)]
    ab, (scale, _) = linalg.matrix_balance(a, permute=False, separate=True)
    modal = _modal_form(ab)
    if modal is None:
        y = iterate_states(a, b, c, np.vstack(rows))
        return [y[o] + _feedthrough(d[o], rows, m) for o in range(n_out)]
    lam, v, vi = modal
    return _run_modal(lam, (c * scale[None, :]) @ v, vi @ (b / scale[:, None]), d, rows, m)


def _feedthrough(d_row: np.ndarray, rows: list[np.ndarray], m: int) -> np.ndarray:
    out = np.zeros(m)
    for coef, row in zip(d_row, rows, strict=True):
        if coef:
            out += coef * row
    return out


def _modal_form(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(lambda, V, V^-1)`` restricted to one member of each conjugate pair, or None."""
    lam, v = linalg.eig(a)
    if not np.all(np.isfinite(lam)):
        return None
    # eig returns real eigenvalues of a real matrix with an exactly zero imaginary
    # part and complex ones in conjugate pairs; keep one member of each pair
    if np.count_nonzero(lam.imag > 0.0) != np.count_nonzero(lam.imag < 0.0):
        return None
    pairs = lam[lam.imag > 0.0]
    if pairs.size and not np.max(np.abs(pairs) / pairs.imag) <= PAIR_GAIN_MAX:
        return None
    with np.errstate(all="ignore"):
        cond = np.linalg.cond(v)
    if not cond <= MODAL_COND_MAX:
        return None
    vi = np.linalg.inv(v)
    keep = lam.imag >= 0.0
    return lam[keep], v[:, keep], vi[keep]


def _modal_filters(
    lam: np.ndarray, cv: np.ndarray, p: np.ndarray, d: np.ndarray
) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """Real recursions equivalent to the modes, with their input and output maps.

    A real mode ``zeta(k+1) = l zeta(k) + p w(k)`` is ``rho = zeta``, ``(1 - l z^-1) rho
    = p w(k-1)``. A complex mode (its conjugate implied) is run through
    ``rho = Re(zeta)`` alone, which obeys the real second-order recursion
    ``(1 - 2 Re(l) z^-1 + |l|^2 z^-2) rho = Re(p) w(k-1) - (Re(l) Re(p) + Im(l) Im(p)) w(k-2)``,
    and ``Im zeta(k) = (|l|^2 rho(k-1) - Re(l) rho(k) + Re(l) Re(p) w(k-1)) / Im(l)
    + Im(p) w(k-1)``; half the work of a complex recursion.

    Returns
    -------
    dens : list of ndarray
        Denominator of each recursion (driven by ``u = q_in @ [w(k-1); w(k-2)]``).
    q_in : ndarray, shape (modes, 2 n_in)
    q_out : ndarray, shape (n_out, 2 modes + 2 n_in)
        ``y(k) = q_out @ [rho(k); rho(k-1); w(k); w(k-1)]``.
    """
    nm, n_in = lam.size, p.shape[1]
    n_out = cv.shape[0]
    q_in = np.zeros((nm, 2 * n_in))
    q_out = np.zeros((n_out, 2 * nm + 2 * n_in))
    q_out[:, 2 * nm : 2 * nm + n_in] = d
    dens = []
    for i, li in enumerate(lam):
        pr, pi, cr, ci = p[i].real, p[i].imag, cv[:, i].real, cv[:, i].imag
        if li.imag == 0.0:
            dens.append(np.array([1.0, -li.real]))
            q_in[i, :n_in] = pr
            q_out[:, i] = cr
            continue
        lr, lm, l2 = li.real, li.imag, abs(li) ** 2
        dens.append(np.array([1.0, -2.0 * lr, l2]))
        q_in[i, :n_in] = pr
        q_in[i, n_in:] = -(lr * pr + lm * pi)
        # y += 2 Re(c zeta) = 2 (cr rho - ci Im zeta)
        q_out[:, i] = 2.0 * (cr + ci * lr / lm)
        q_out[:, nm + i] = -2.0 * ci * l2 / lm
        q_out[:, 2 * nm + n_in :] -= 2.0 * np.outer(ci, lr * pr / lm + pi)
    return dens, q_in, q_out


def _run_modal(
    lam: np.ndarray, cv: np.ndarray, p: np.ndarray, d: np.ndarray, rows: list[np.ndarray], m: int
) -> list[np.ndarray]:
    """``Re(cv zeta) + d w`` with ``zeta_i(k+1) = lam_i zeta_i(k) + (p w)_i(k)``, chunk by chunk."""
    nm, n_in, n_out = lam.size, len(rows), cv.shape[0]
    dens, q_in, q_out = _modal_filters(lam, cv, p, d)
    state = [np.zeros(den.size - 1) for den in dens]
    one = np.ones(1)
    ch = min(m, _CHUNK)
    # wb[:, 2 + j] = w(t0 + j); columns 0, 1 carry w(t0 - 2), w(t0 - 1)
    wb = np.zeros((n_in, ch + 2))
    # stack[:, j] = [rho(t0 + j); rho(t0 + j - 1); w(t0 + j); w(t0 + j - 1)]
    stack = np.zeros((2 * nm + 2 * n_in, ch))
    rho_prev = np.zeros(nm)
    ys = [np.empty(m) for _ in range(n_out)]
    for t0 in range(0, m, _CHUNK):
        t1 = min(m, t0 + _CHUNK)
        k = t1 - t0
        for j, row in enumerate(rows):
            wb[j, 2 : 2 + k] = row[t0:t1]
        u = q_in[:, :n_in] @ wb[:, 1 : 1 + k] + q_in[:, n_in:] @ wb[:, :k]
        for i in range(nm):
            stack[i, :k], state[i] = signal.lfilter(one, dens[i], u[i], zi=state[i])
        stack[nm : 2 * nm, 0] = rho_prev
        stack[nm : 2 * nm, 1:k] = stack[:nm, : k - 1]
        stack[2 * nm : 2 * nm + n_in, :k] = wb[:, 2 : 2 + k]
        stack[2 * nm + n_in :, :k] = wb[:, 1 : 1 + k]
        yc = q_out @ stack[:, :k]
        for o in range(n_out):
            ys[o][t0:t1] = yc[o]
        rho_prev = stack[:nm, k - 1].copy()
        wb[:, :2] = wb[:, k : k + 2]
    return ys


def iterate_states(a: np.ndarray, b: np.ndarray, c: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``C x`` by plain iteration of the state recursion (exact coefficients), from rest.

    Parameters
    ----------
    a, b, c : ndarray
        State-space matrices, shapes (n, n), (n, n_in), (n_out, n).
    w : ndarray, shape (n_in, M)
        Inputs, one row per input.

    Returns
    -------
    ndarray, shape (n_out, M)
        ``C x(k)`` (without the feedthrough ``D w``).
    """
    n_s = w.shape[1]
    bw = (b @ w).T.copy()
    xs = np.zeros((n_s, a.shape[0]))
    at = a.T.copy()
    x = np.zeros(a.shape[0])
    for k in range(n_s - 1):
        x = x @ at + bw[k]
        xs[k + 1] = x
    return c @ xs.T
