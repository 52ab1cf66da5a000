"""The constrained least-squares problem of the additive FF design (private).

``min |W rho - b|`` subject to ``g rho = 0`` (eqs. (12)-(20)), for one run (``W`` of
shape (m, n)) or a stack of runs (shape (..., m, n)); one code path for both, so a
batch design equals the single-run design to rounding.

The constraint is eliminated with an orthogonal Householder reflector ``H`` whose first
column is ``g / |g|``: ``rho = Z theta`` with ``Z = H[:, 1:]``. One thin QR of the
augmented matrix ``[W Z, W h_0, b]`` (``h_0 = H[:, 0]``) gives everything:

* its leading ``k x k`` block ``R_z`` is the R factor of ``W Z``, and the first ``k``
  entries of its last column are ``Q^T b``: ``theta`` solves the triangular system
  ``R_z theta = Q^T b`` (column-equilibrated: the columns of ``W Z`` differ by orders
  of magnitude, the equilibrated condition number is what limits the accuracy);
* its leading ``n x n`` block is the R factor of ``W H``, whose singular values are
  those of ``W`` (``H`` is orthogonal): the paper's ``cond(W^T W) = cond(W)^2``.

So the M x (N+1) data are touched once (``W H`` and the QR, block by block), everything
else is (N+2) x (N+2). Tall problems are factored in row blocks (TSQR: the R factors of
the blocks are stacked and factored again), which keeps the work arrays in cache.
``W H`` is formed from the data before the QR, not by rotating the R factor of ``[W, b]``
afterwards: for the FIR basis the columns of ``W Z`` are 10-100x shorter than those of
``W`` (Z removes the common, smooth direction), and a rotated R factor would carry the
rounding of ``W``'s scale into them (measured: 4e-10 instead of 4e-11 relative in rho).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ._checks import EPS, side

#: Problems whose equilibrated least-squares matrix has a condition number above this
#: are rejected as rank deficient (double precision leaves < 3 significant digits).
RANK_TOL = 1e13


def rank_deficient(cond: object, n: int) -> object:
    """``cond >= RANK_TOL`` to the round-off of a computed condition number (elementwise).

    ``cond`` is ``s_max / s_min`` of an ``n``-column matrix from a backward stable SVD:
    each singular value is off by at most ``c n eps s_max`` (Weyl's inequality), so
    ``s_min``, and with it ``cond``, by ``n eps cond`` of itself relative: at
    :data:`RANK_TOL`, ``n eps RANK_TOL`` (2.2e-3 per column). A condition number within
    that of the limit is at it (the boundary: rank deficient), whichever side the SVD's
    rounding put it; NaN is rank deficient.
    """
    tol = n * EPS * RANK_TOL * RANK_TOL
    out = np.logical_not(np.asarray(side(cond, RANK_TOL, tol)) < 0)
    return bool(out) if out.ndim == 0 else out


#: Rows per block in which the augmented matrix of a tall problem is built.
BLOCK_ROWS = 16384
#: Rows per QR of the blocked (TSQR) factorisation.
_CHUNK_ROWS = 1024


def solution_roundoff(sv: np.ndarray, y: np.ndarray, r: np.ndarray, m: int) -> float:
    """Bound of the round-off in the solution ``y`` of an equilibrated least-squares problem.

    The problem is ``min |A_s y - b|`` with ``A_s`` of shape ``(m, p)`` and unit columns
    (the column scaling ``D`` applied: ``x = y / D``), ``sv`` its singular values
    (descending, as ``numpy.linalg.lstsq`` returns them), ``y`` the computed solution and
    ``r = A_s y - b`` its residual. Returns ``e`` with ``|dy|_2 <= e``, so that each
    coefficient ``x_j`` is good to ``e / D_j``; a coefficient within that of 0 is zero to
    round-off.

    Derivation. The SVD solver (LAPACK ``gelsd``; Householder QR alike) is backward
    stable: the computed ``y`` solves exactly a problem ``A_s + dA``, ``b + db`` with
    ``|dA| <= c |A_s|``, ``|db| <= c |b|``, ``c = m p u`` (``u = eps / 2``; the worst-case
    constant of the theorems, realised errors are ~sqrt of it: a generous bound). To first
    order (Higham, *Accuracy and Stability of Numerical Algorithms*, Thm. 20.1, written
    for the absolute error), with ``k = s_max / s_min``::

        |dy| <= k c / (1 - k c) (2 |y| + (k + 1) |r| / s_max)

    -- about ``2 eps k m p |y|`` for data the model fits, with one more factor ``k`` on
    the residual's share. ``inf`` when ``k c >= 1``: the data do not determine ``y``.
    """
    if sv.size == 0 or not sv[-1] > 0.0:
        return math.inf
    k = float(sv[0] / sv[-1])
    c = m * y.size * 0.5 * float(np.finfo(float).eps)
    if not k * c < 1.0:
        return math.inf
    y_norm, r_norm = float(np.linalg.norm(y)), float(np.linalg.norm(r))
    return k * c / (1.0 - k * c) * (2.0 * y_norm + (k + 1.0) * r_norm / float(sv[0]))


def reflector(g: np.ndarray) -> tuple[np.ndarray, int]:
    """``(H_p, k)``: orthogonal ``H_p`` whose first ``k`` columns span ``{rho : g rho = 0}``.

    ``H_p = [Z, h_0]`` with ``h_0`` parallel to ``g`` and ``k = n - 1``; the identity and
    ``k = n`` when ``g`` is zero (no constraint). Cached by the values of ``g`` (a basis
    has one; every design asks twice); the array returned is read-only.
    """
    return _reflector_cached(np.asarray(g, dtype=float).tobytes())


@functools.lru_cache(maxsize=64)
def _reflector_cached(key: bytes) -> tuple[np.ndarray, int]:
    hp, k = _reflector(np.frombuffer(key, dtype=float).copy())
    hp.flags.writeable = False
    return hp, k


def _reflector(g: np.ndarray) -> tuple[np.ndarray, int]:
    n = g.size
    norm = float(np.linalg.norm(g))
    if norm == 0.0:
        return np.eye(n), n
    # Householder reflector mapping g/|g| to e_1: its other columns span g's null space
    v = g / norm
    v = v.copy()
    v[0] += math.copysign(1.0, v[0]) if v[0] != 0 else 1.0
    h = np.eye(n) - 2.0 * np.outer(v, v) / float(v @ v)
    return np.hstack([h[:, 1:], h[:, :1]]), n - 1


def r_factor(a: np.ndarray) -> np.ndarray:
    """R factor, shape (..., p, p), of the thin QR of ``a`` (..., m, p), m >= p.

    Tall matrices are factored as a stack of ``_CHUNK_ROWS``-row pieces whose R factors
    are stacked and factored again (TSQR). Row signs are arbitrary (as LAPACK leaves
    them); nothing here depends on them.
    """
    m, p = a.shape[-2:]
    if m <= 2 * _CHUNK_ROWS:
        return np.linalg.qr(a, mode="r")
    full = m - m % _CHUNK_ROWS
    lead = a.shape[:-2]
    stack = a[..., :full, :].reshape(lead + (full // _CHUNK_ROWS, _CHUNK_ROWS, p))
    parts = [np.linalg.qr(stack, mode="r").reshape(lead + (-1, p)), a[..., full:, :]]
    return r_factor(np.concatenate(parts, axis=-2))


def augmented_matrix(w: np.ndarray, b: np.ndarray, hp: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``[W H_p, b]``, shape (..., m, n+1), as one matrix product (into ``out`` if given)."""
    n = w.shape[-1]
    hp_ext = np.zeros((n, n + 1))  # W @ hp_ext = [W H_p, 0]: no concatenation
    hp_ext[:, :n] = hp
    a = np.matmul(w, hp_ext, out=out)
    a[..., n] = b
    return a


def augmented_r(w: np.ndarray, b: np.ndarray, hp: np.ndarray) -> np.ndarray:
    """R factor of ``[W H_p, b]``, shape (..., n+1, n+1), built block by block for tall ``W``."""
    m, n = w.shape[-2:]
    if m <= BLOCK_ROWS:
        return r_factor(augmented_matrix(w, b, hp))
    parts = []
    for t0 in range(0, m, BLOCK_ROWS):
        t1 = min(t0 + BLOCK_ROWS, m)
        a = augmented_matrix(w[..., t0:t1, :], b[..., t0:t1], hp)
        parts.append(r_factor(a) if t1 - t0 >= n + 1 else a)
    return r_factor(np.concatenate(parts, axis=-2))


def back_substitute(t: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Solve the upper triangular systems ``t x = c`` (stacked over leading axes)."""
    k = t.shape[-1]
    x = np.empty(c.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        for i in range(k - 1, -1, -1):
            acc = c[..., i] - np.sum(t[..., i, i + 1 :] * x[..., i + 1 :], axis=-1)
            x[..., i] = acc / t[..., i, i]
    return x


def solve_constrained(
    w: np.ndarray, b: np.ndarray, g: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Minimise ``|W rho - b|`` subject to ``g rho = 0`` (stacked over leading axes).

    Parameters
    ----------
    w : ndarray, shape (..., m, n)
    b : ndarray, shape (..., m)
    g : ndarray, shape (n,)
        Constraint row (``Psi(1)``, eq. (14)); zero for no constraint.

    Returns
    -------
    See :func:`solve_from_r`.
    """
    return solve_from_r(augmented_r(w, b, reflector(g)[0]), g)


def solve_from_r(r: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The constrained solution from the R factor of ``[W H_p, b]`` (stacked).

    ``H_p`` is ``reflector(g)[0]``.

    Returns
    -------
    rho : ndarray, shape (..., n)
        Meaningless where ``zero_column`` or where ``cond`` is not finite.
    cond : ndarray, shape (...)
        2-norm condition number of the column-equilibrated ``W Z``.
    zero_column : ndarray of bool, shape (...)
        A column of ``W Z`` is exactly zero (a basis function without response).
    r_w : ndarray, shape (..., n, n)
        R factor of ``W H_p``: its singular values are those of ``W``.
    """
    n = r.shape[-1] - 1
    hp, k = reflector(g)
    rz, qtb = r[..., :k, :k], r[..., :k, n]
    scale = np.linalg.norm(rz, axis=-2)  # column norms of W Z
    zero_column = np.any(scale == 0.0, axis=-1)
    scale = np.where(scale == 0.0, 1.0, scale)
    t = rz / scale[..., None, :]
    sv = np.linalg.svd(t, compute_uv=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = np.where(sv[..., -1] > 0.0, sv[..., 0] / sv[..., -1], np.inf)
    cond = np.where(zero_column, np.inf, cond)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # rank-deficient rows: nan, flagged
        theta = back_substitute(t, qtb) / scale
        rho = theta @ hp[:, :k].T
        if k < n:  # remove the last rounding from the constraint, eq. (14)
            rho = rho - (rho @ g)[..., None] * g / (g @ g)
    return rho, cond, zero_column, r[..., :n, :n]


def residual_norm2(r: np.ndarray, rho: np.ndarray, hp: np.ndarray) -> np.ndarray:
    """``|b - W rho|^2 = |R [-H_p^T rho; 1]|^2`` from the R factor of ``[W H_p, b]``."""
    v = np.concatenate([-(rho @ hp), np.ones(rho.shape[:-1] + (1,))], axis=-1)
    res = (r @ v[..., None])[..., 0]
    return np.einsum("...i,...i->...", res, res)


def condition_number_normal(r_w: np.ndarray) -> np.ndarray:
    """``cond(W^T W) = cond(W)^2`` from the R factor of ``W H_p`` (stacked)."""
    sv = np.linalg.svd(r_w, compute_uv=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(sv[..., -1] > 0.0, (sv[..., 0] / sv[..., -1]) ** 2, np.inf)
