"""Free-free lumped-mass chain with non-proportional damping: an exact reference plant.

An independent reference for testing the identification of the modal model, eq. (1),

    P(s) = K [1/s^2 + sum_i k_i / (s^2 + 2 zeta_i w_i s + w_i^2)],

built from numpy and scipy only (nothing from ``ddff``). The chain is ``n`` inertias
connected by ``n - 1`` springs and ``n - 1`` dampers between neighbours, with no
connection to ground, so it has one rigid-body mode (``K 1 = 0`` and ``C 1 = 0``) and
``n - 1`` flexible modes. When the dampers are not in proportion to the springs,
``C`` is not a combination of ``M`` and ``K``, the modes are complex and each flexible
term of the transfer function is

    r/(s - p) + conj(r)/(s - conj(p)) = (a s + b) / (s^2 + 2 zeta w s + w^2),

with an ``s``-part ``a`` that eq. (1) does not have (``a = 0`` for proportional damping).

Two routes that share nothing but the matrices:

* :func:`frf` solves ``(-w^2 M + j w C + K) x = e_inp`` at every frequency (dense solve,
  in relative coordinates for accuracy at low frequency);
* :func:`modal_truth` takes the eigendecomposition of the first-order form
  ``A = [[0, I], [-M^-1 K, -M^-1 C]]`` and reads the poles, residues and the rigid-body
  coefficient from it.

Units of the default (a galvo-like rotor + shaft + mirror, torsional): inertias in
kg m^2, stiffnesses in N m/rad, damping in N m s/rad, input torque in N m and output
angle in rad, so ``K = 1/J_total`` in rad/(N m s^2).

Examples
--------
>>> ch = Chain()
>>> ch.n, round(ch.total_mass * 1e7, 12)
(3, 1.8)
>>> t = modal_truth(ch)
>>> [round(float(f)) for f in t.f_hz]
[3004, 6003]
"""

from __future__ import annotations

import dataclasses
import operator
from collections.abc import Sequence

import numpy as np
import scipy.linalg

__all__ = ["Chain", "ModalTruth", "frf", "modal_truth", "proportional", "state_space"]


def _stencil(values: Sequence[float]) -> np.ndarray:
    """Matrix of elements between neighbours (a free-free path-graph Laplacian).

    Parameters
    ----------
    values : sequence of float
        Element ``j`` connects DOF ``j`` and DOF ``j + 1``.

    Returns
    -------
    numpy.ndarray
        ``(n, n)`` symmetric matrix with zero row sums, ``n = len(values) + 1``.
    """
    v = np.asarray(values, dtype=float)
    n = v.size + 1
    out = np.zeros((n, n))
    idx = np.arange(n - 1)
    out[idx, idx] += v
    out[idx + 1, idx + 1] += v
    out[idx, idx + 1] -= v
    out[idx + 1, idx] -= v
    return out


@dataclasses.dataclass(frozen=True)
class Chain:
    """Free-free chain of lumped masses (or inertias) with springs and dampers between neighbours.

    The default is galvo-like: rotor (1.0 g cm^2), shaft/coupling (0.5 g cm^2) and mirror
    (0.3 g cm^2), a stiff rotor-shaft spring and a softer shaft-mirror spring, giving
    flexible modes near 3.0 kHz and 6.0 kHz. The dampers are non-proportional: a light one
    at the rotor end and a strong one at the mirror end (damping-to-stiffness ratios
    1.2e-7 s and 2.9e-6 s), so ``zeta`` is about 2.3 % and 1.2 % and the modes are
    complex.

    Parameters
    ----------
    masses : sequence of float
        The ``n`` masses (kg) or inertias (kg m^2), all > 0.
    springs : sequence of float
        The ``n - 1`` stiffnesses between neighbours (N/m or N m/rad), all > 0.
    dampers : sequence of float
        The ``n - 1`` viscous dampers between neighbours (N s/m or N m s/rad), all >= 0.

    Attributes
    ----------
    n : int
        Number of degrees of freedom.
    total_mass : float
        Sum of the masses; the rigid-body coefficient of every transfer function is
        ``1/total_mass``.
    """

    masses: tuple[float, ...] = (1.0e-7, 0.5e-7, 0.3e-7)
    springs: tuple[float, ...] = (41.0, 10.3)
    dampers: tuple[float, ...] = (5.0e-6, 3.0e-5)

    def __post_init__(self) -> None:
        for name in ("masses", "springs", "dampers"):
            v = tuple(float(x) for x in np.asarray(getattr(self, name), dtype=float).ravel())
            object.__setattr__(self, name, v)
        if len(self.masses) < 2:
            raise ValueError("a chain needs at least two masses")
        if len(self.springs) != len(self.masses) - 1 or len(self.dampers) != len(self.masses) - 1:
            raise ValueError("need len(springs) == len(dampers) == len(masses) - 1")
        if min(self.masses) <= 0 or min(self.springs) <= 0 or min(self.dampers) < 0:
            raise ValueError("masses and springs must be > 0 and dampers >= 0")
        if not all(np.isfinite(self.masses + self.springs + self.dampers)):
            raise ValueError("parameters must be finite")

    @property
    def n(self) -> int:
        """Number of degrees of freedom."""
        return len(self.masses)

    @property
    def total_mass(self) -> float:
        """Sum of the masses (kg or kg m^2)."""
        return float(np.sum(self.masses))

    def mass_matrix(self) -> np.ndarray:
        """The diagonal mass matrix ``M``, shape ``(n, n)``."""
        return np.diag(np.asarray(self.masses))

    def stiffness_matrix(self) -> np.ndarray:
        """The stiffness matrix ``K`` (zero row sums: free-free), shape ``(n, n)``."""
        return _stencil(self.springs)

    def damping_matrix(self) -> np.ndarray:
        """The damping matrix ``C`` (zero row sums: free-free), shape ``(n, n)``."""
        return _stencil(self.dampers)


def proportional(chain: Chain, beta: float | None = None, *, alpha: float = 0.0) -> Chain:
    """The same masses and springs with classical (stiffness-proportional) damping ``C = beta K``.

    Parameters
    ----------
    chain : Chain
        Masses and springs to keep.
    beta : float, optional
        Stiffness-proportional coefficient (s); the dampers become ``beta * springs``, so
        ``zeta_i = beta w_i / 2``. Default: the least-squares ``beta`` of ``chain``'s
        damping matrix, ``<C, K>_F / <K, K>_F`` (the nearest stiffness-proportional chain).
    alpha : float, optional
        Mass-proportional coefficient (1/s). Only ``0`` is accepted: ``alpha M`` means
        dampers to ground, which would remove the rigid-body mode of the free-free chain.

    Returns
    -------
    Chain
        A chain whose damping matrix is exactly ``beta * K`` (classical normal modes).

    Raises
    ------
    ValueError
        If ``alpha != 0`` or ``beta < 0``.
    """
    if alpha != 0.0:
        raise ValueError("alpha M damping connects the masses to ground; a free-free chain needs alpha = 0")
    if beta is None:
        k, c = chain.stiffness_matrix(), chain.damping_matrix()
        beta = float(np.sum(c * k) / np.sum(k * k))
    if beta < 0:
        raise ValueError("beta must be >= 0")
    return Chain(chain.masses, chain.springs, tuple(beta * k for k in chain.springs))


def _dof(chain: Chain, i: int) -> int:
    """Index ``i`` (negative counts from the end) checked against ``chain.n``."""
    i = operator.index(i)
    if not -chain.n <= i < chain.n:
        raise IndexError(f"DOF {i} out of range for a chain of {chain.n}")
    return i % chain.n


def state_space(chain: Chain, *, inp: int = 0, out: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """First-order form ``x' = A x + B u``, ``y = C x`` with ``x = [q; q']``.

    Parameters
    ----------
    chain : Chain
        The chain.
    inp : int, optional
        DOF the force (torque) acts on. Default 0 (the motor).
    out : int, optional
        DOF whose displacement (angle) is the output. Default 0 (collocated); ``-1`` is the
        last DOF (the mirror).

    Returns
    -------
    A, B, C, D : numpy.ndarray
        Shapes ``(2n, 2n)``, ``(2n, 1)``, ``(1, 2n)``, ``(1, 1)``; ``A = [[0, I], [-M^-1 K, -M^-1 C]]``.
    """
    n = chain.n
    inp, out = _dof(chain, inp), _dof(chain, out)
    minv = 1.0 / np.asarray(chain.masses)
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -minv[:, None] * chain.stiffness_matrix()
    a[n:, n:] = -minv[:, None] * chain.damping_matrix()
    b = np.zeros((2 * n, 1))
    b[n + inp, 0] = minv[inp]
    c = np.zeros((1, 2 * n))
    c[0, out] = 1.0
    return a, b, c, np.zeros((1, 1))


def frf(chain: Chain, freq_hz, *, inp: int = 0, out: int | Sequence[int] = 0) -> np.ndarray:
    """Exact receptance ``X_out / F_inp`` by a dense solve of ``(-w^2 M + j w C + K) x = e_inp``.

    The system is solved at every frequency in relative coordinates ``y_0 = x_0``,
    ``y_j = x_j - x_(j-1)`` (the exact integer change of variables ``x = T y`` with ``T``
    lower-triangular ones). There ``T^T K T = diag(0, springs)`` and
    ``T^T C T = diag(0, dampers)`` hold exactly, so the rigid-body null vector is not
    blurred by rounding: in absolute coordinates the backward error of the solve acts as a
    ~1e-15 spring to ground and costs ``eps * cond`` ~ 1e-9 relative at 1 Hz, here the
    result is good to ~1e-13.

    Parameters
    ----------
    chain : Chain
        The chain.
    freq_hz : array_like
        Frequencies (Hz), any shape; must not contain 0 (the rigid-body pole).
    inp : int, optional
        DOF the force acts on. Default 0.
    out : int or sequence of int, optional
        Output DOF(s). Default 0 (collocated); ``-1`` is the last DOF.

    Returns
    -------
    numpy.ndarray
        Complex; shape of ``freq_hz`` for an int ``out``, ``(len(out),) + shape`` for a sequence.
    """
    f = np.asarray(freq_hz, dtype=float)
    if np.any(f == 0):
        raise ValueError("the free-free chain has a double pole at 0 Hz")
    n = chain.n
    inp = _dof(chain, inp)
    scalar = np.ndim(out) == 0
    outs = [_dof(chain, o) for o in ([out] if scalar else list(out))]
    w = 2 * np.pi * f.ravel()
    tail = np.cumsum(np.asarray(chain.masses)[::-1])[::-1]  # tail[j] = sum(masses[j:])
    idx = np.arange(n)
    m_rel = tail[np.maximum.outer(idx, idx)]  # T^T M T
    k_rel = np.diag(np.concatenate([[0.0], chain.springs]))
    c_rel = np.diag(np.concatenate([[0.0], chain.dampers]))
    dyn = -(w**2)[:, None, None] * m_rel + 1j * w[:, None, None] * c_rel + k_rel
    rhs = np.zeros((w.size, n, 1), dtype=complex)
    rhs[:, : inp + 1, 0] = 1.0  # T^T e_inp
    y = np.linalg.solve(dyn, rhs)[:, :, 0]  # (F, n)
    x = np.cumsum(y, axis=1)  # x = T y
    h = x[:, outs].T.reshape((len(outs),) + f.shape)
    return h[0] if scalar else h


@dataclasses.dataclass(frozen=True, eq=False)
class ModalTruth:
    """Exact modal quantities of one transfer function ``X_out / F_inp`` of a chain.

    Flexible modes are sorted by natural frequency; all arrays have length ``n - 1``.

    Parameters
    ----------
    inp, out : int
        The input and output DOF.
    rigid : float
        Coefficient of ``1/s^2`` (``K`` of eq. (1)); ``1/total_mass``.
    rigid_s1 : float
        Coefficient of ``1/s`` from the rigid-body Jordan block; 0 up to rounding for a
        free-free chain with ``C 1 = 0`` (kept as a check).
    poles : numpy.ndarray
        Complex poles ``p_i`` with ``Im p_i > 0`` (rad/s).
    f_hz : numpy.ndarray
        Natural frequencies ``|p_i| / (2 pi)`` (Hz).
    zeta : numpy.ndarray
        Damping ratios ``-Re p_i / |p_i|``.
    residues : numpy.ndarray
        Complex residues ``r_i`` of the transfer function at ``p_i`` (purely imaginary for
        classical damping).
    modal_constants : numpy.ndarray
        ``A_i = r_i (p_i - conj p_i) = 2 j Im(p_i) r_i``, the complex modal constant: real
        (``phi_out phi_inp / m_i``) for classical normal modes.
    im_re : numpy.ndarray
        ``Im A_i / Re A_i`` (= ``-Re r_i / Im r_i``), the non-proportionality of mode ``i``:
        0 for classical damping.
    a, b : numpy.ndarray
        Numerator ``a_i s + b_i`` of the conjugate pair: ``a_i = 2 Re r_i``,
        ``b_i = -2 Re(r_i conj p_i)``.
    k : numpy.ndarray
        Eq.-(1) modal coefficients ``b_i / K`` (dimensionless).
    c : numpy.ndarray
        ``s``-part coefficients ``a_i / K`` (s); 0 for classical damping.
    """

    inp: int
    out: int
    rigid: float
    rigid_s1: float
    poles: np.ndarray
    f_hz: np.ndarray
    zeta: np.ndarray
    residues: np.ndarray
    modal_constants: np.ndarray
    im_re: np.ndarray
    a: np.ndarray
    b: np.ndarray
    k: np.ndarray
    c: np.ndarray

    @property
    def w(self) -> np.ndarray:
        """Natural frequencies ``|p_i|`` (rad/s)."""
        return np.abs(self.poles)

    def response(self, freq_hz) -> np.ndarray:
        """The eq.-(1)-with-``s``-part model ``K [1/s^2 + sum (c_i s + k_i)/(s^2 + 2 zeta_i w_i s + w_i^2)]``.

        Parameters
        ----------
        freq_hz : array_like
            Frequencies (Hz), nonzero.

        Returns
        -------
        numpy.ndarray
            Complex response, shape of ``freq_hz``.
        """
        s = 2j * np.pi * np.asarray(freq_hz, dtype=float)[..., None]
        w = self.w
        terms = (self.c * s + self.k) / (s**2 + 2 * self.zeta * w * s + w**2)
        return self.rigid * (1.0 / s[..., 0] ** 2 + terms.sum(axis=-1))


def modal_truth(chain: Chain, *, inp: int = 0, out: int = 0) -> ModalTruth:
    """Poles, residues and eq.-(1) coefficients from the state-space eigendecomposition.

    ``A`` has a defective double eigenvalue 0 (the rigid-body mode: ``[1; 0]`` and its
    Jordan vector ``[0; 1]``, since ``K 1 = C 1 = 0``); LAPACK returns two tiny eigenvalues
    for it. The ``2(n - 1)`` largest eigenvalues are the flexible ones; their eigenvectors
    together with the two rigid-body vectors form a basis ``T`` with
    ``T^-1 A T = blockdiag([[0, 1], [0, 0]], diag(p))``, so with ``G = T^-1 B`` and
    ``H = C T`` the transfer function is exactly

        H_0 G_1 / s^2 + (H_0 G_0 + H_1 G_1) / s + sum_j H_j G_j / (s - p_j).

    Parameters
    ----------
    chain : Chain
        The chain; every flexible mode must be underdamped.
    inp : int, optional
        Input DOF. Default 0.
    out : int, optional
        Output DOF. Default 0 (collocated); ``-1`` for the last DOF.

    Returns
    -------
    ModalTruth
        The modal quantities of ``X_out / F_inp``.

    Raises
    ------
    ValueError
        If a flexible mode is overdamped (real poles).
    """
    n = chain.n
    inp, out = _dof(chain, inp), _dof(chain, out)
    a, b, c, _ = state_space(chain, inp=inp, out=out)
    lam, vec = scipy.linalg.eig(a)
    order = np.argsort(-np.abs(lam))
    lam, vec = lam[order[: 2 * (n - 1)]], vec[:, order[: 2 * (n - 1)]]
    if np.any(np.abs(lam.imag) <= 1e-12 * np.abs(lam)):
        raise ValueError("a flexible mode is overdamped; only underdamped chains are supported")
    rigid0 = np.concatenate([np.ones(n), np.zeros(n)])
    rigid1 = np.concatenate([np.zeros(n), np.ones(n)])
    t = np.column_stack([rigid0, rigid1, vec])
    g = np.linalg.solve(t, b.astype(complex))[:, 0]
    h = (c @ t)[0]
    rigid = (h[0] * g[1]).real
    rigid_s1 = (h[0] * g[0] + h[1] * g[1]).real
    res = h[2:] * g[2:]
    up = lam.imag > 0
    p, r = lam[up], res[up]
    srt = np.argsort(np.abs(p))
    p, r = p[srt], r[srt]
    modal_constants = r * 2j * p.imag
    an = 2 * r.real
    bn = -2 * (r * np.conj(p)).real
    return ModalTruth(
        inp=inp,
        out=out,
        rigid=float(rigid),
        rigid_s1=float(rigid_s1),
        poles=p,
        f_hz=np.abs(p) / (2 * np.pi),
        zeta=-p.real / np.abs(p),
        residues=r,
        modal_constants=modal_constants,
        im_re=modal_constants.imag / modal_constants.real,
        a=an,
        b=bn,
        k=bn / rigid,
        c=an / rigid,
    )
