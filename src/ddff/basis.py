"""Linear bases ``Psi(z) = [Psi_0(z) ... Psi_N(z)]`` for the additive FF, eq. (2).

``F_a(z, rho) = Psi(z) rho``. Three kinds:

* :func:`fir_basis` -- the paper's eq. (21), ``Psi_i = z^-i``.
* :func:`difference_basis` -- ``Psi_i = (1 - z^-1)^i``: the same span as the FIR basis
  of the same order (an invertible integer matrix maps one to the other), but the
  columns of the data matrix are successive differences of a smooth signal instead of
  nearly collinear shifted copies, so the least-squares problem is far better
  conditioned; and ``F_a(1) = 0`` becomes "no constant term" (``rho_0 = 0``).
* :func:`custom_basis` -- any user-supplied discrete LTI filters.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from ._checks import integer
from .errors import DDFFInputError
from .systems import DiscreteTF, as_discrete_tf, check_same_dt

__all__ = ["Basis", "fir_basis", "difference_basis", "custom_basis", "as_basis"]

#: Up to this many input samples, the FIR data matrix is filled column by column
#: (cheapest for short records; a sliding-window copy wins above).
_SMALL = 4096


@dataclass(frozen=True, eq=False)
class Basis:
    """A basis of N+1 discrete filters for ``F_a(z, rho)``.

    Parameters
    ----------
    kind : str
        ``"fir"``, ``"difference"`` or ``"custom"``.
    order : int
        N: the basis has N+1 functions.
    filters : tuple of DiscreteTF or None
        The basis filters for ``"custom"``; built on demand for the other kinds.
    """

    kind: str
    order: int
    filters: tuple[DiscreteTF, ...] | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("fir", "difference", "custom"):
            raise DDFFInputError(f"basis kind must be 'fir', 'difference' or 'custom', got {self.kind!r}")
        integer("order", self.order, minimum=0)
        if self.kind == "custom" and (self.filters is None or len(self.filters) != self.order + 1):
            raise DDFFInputError("a custom basis needs order + 1 filters")

    @property
    def size(self) -> int:
        """Number of basis functions, N + 1."""
        return self.order + 1

    @property
    def fir_map(self) -> np.ndarray | None:
        """Matrix T with FIR taps = T @ rho, or None when the span is not FIR.

        Column i holds the impulse response of ``Psi_i``.
        """
        n = self.size
        if self.kind == "fir":
            return np.eye(n)
        if self.kind == "difference":
            t = np.zeros((n, n))
            for i in range(n):
                for k in range(i + 1):
                    t[k, i] = (-1) ** k * math.comb(i, k)
            return t
        return None

    def dc_gains(self) -> np.ndarray:
        """``Psi(1)``: row of DC gains, the constraint row of eq. (14)."""
        if self.kind == "fir":
            return np.ones(self.size)
        if self.kind == "difference":
            return np.r_[1.0, np.zeros(self.order)]
        return np.array([f.dcgain() for f in self.filters])  # type: ignore[union-attr]

    def apply(self, x: np.ndarray) -> np.ndarray:
        """Matrix ``[Psi_0 x, ..., Psi_N x]`` of shape ``(len(x), N + 1)``, eq. (11).

        ``x`` may carry leading axes (one row per run): the result then has shape
        ``x.shape + (N + 1,)``. O(len(x) * N) time: shifts or running differences,
        never a Toeplitz matrix.
        """
        x = np.asarray(x, dtype=float)
        m, n = x.shape[-1], self.size
        lead = x.shape[:-1]
        if self.kind == "fir":
            if x.size <= _SMALL:
                out = np.zeros(lead + (m, n))
                for i in range(min(n, m)):
                    out[..., i:, i] = x[..., : m - i]
                return out
            # column i is x delayed by i samples: a reversed sliding window over the
            # zero-padded signal, copied once (the column-by-column fill is ~3x slower)
            padded = np.concatenate([np.zeros(lead + (n - 1,)), x], axis=-1)
            return np.ascontiguousarray(sliding_window_view(padded, n, axis=-1)[..., ::-1])
        if self.kind == "difference":
            cols = np.empty((n,) + x.shape)
            cols[0] = x
            for i in range(1, n):  # (1 - z^-1) applied to the previous column
                cols[i, ..., 0] = cols[i - 1, ..., 0]
                np.subtract(cols[i - 1, ..., 1:], cols[i - 1, ..., :-1], out=cols[i, ..., 1:])
            return np.ascontiguousarray(np.moveaxis(cols, 0, -1))
        out = np.zeros(lead + (m, n))
        rows = x.reshape(-1, m)
        flat = out.reshape(-1, m, n)
        for i, f in enumerate(self.filters):  # type: ignore[arg-type]
            for j in range(rows.shape[0]):
                flat[j, :, i] = f._filter_unchecked(rows[j])
        return out

    def apply_rows(self, x: np.ndarray, start: int = 0, *, out: np.ndarray | None = None) -> np.ndarray:
        """Rows ``start:`` of :meth:`apply` (the same values), optionally into ``out``.

        Parameters
        ----------
        x : ndarray, shape (..., M)
            Signal(s), one per row.
        start : int
            First row (sample) wanted, ``0 <= start < M``.
        out : ndarray, shape (..., M - start, >= N + 1), optional
            Written in its first N + 1 columns (the data matrix of a least-squares
            problem can so be built next to its right-hand side without a copy).

        Returns
        -------
        ndarray
            ``out`` if given, else a new array of shape ``(..., M - start, N + 1)``.
        """
        x = np.asarray(x, dtype=float)
        m, n = x.shape[-1], self.size
        start = integer("start", start, minimum=0)
        if start >= m:
            raise DDFFInputError(f"start must be < len(x) = {m}, got {start}")
        if out is None:
            out = np.empty(x.shape[:-1] + (m - start, n))
        view = out[..., :n]
        if self.kind == "fir":
            padded = np.concatenate([np.zeros(x.shape[:-1] + (n - 1,)), x], axis=-1)
            view[...] = sliding_window_view(padded, n, axis=-1)[..., start:, ::-1]
        elif self.kind == "difference":
            # row t needs samples t-N..t only: start the running differences N earlier
            s0 = max(0, start - (n - 1))
            view[...] = self.apply(x[..., s0:])[..., start - s0 :, :]
        else:
            view[...] = self.apply(x)[..., start:, :]
        return out

    def filter(self, rho: np.ndarray, dt: float) -> DiscreteTF:
        """``F_a(z, rho) = Psi(z) rho`` as one transfer function."""
        rho = np.asarray(rho, dtype=float)
        t = self.fir_map
        if t is not None:
            return DiscreteTF(t @ rho, [1.0], dt)
        total: DiscreteTF | None = None
        for r_i, f in zip(rho, self.filters, strict=True):  # type: ignore[arg-type]
            term = f * float(r_i)
            total = term if total is None else total + term
        assert total is not None
        return total

    def check_dt(self, dt: float) -> None:
        """Custom bases must share the design's sample time."""
        if self.filters is not None:
            for i, f in enumerate(self.filters):
                check_same_dt(("model", dt), (f"basis[{i}]", f.dt))


def fir_basis(order: int = 7) -> Basis:
    """FIR basis ``[1, z^-1, ..., z^-N]`` of eq. (21)."""
    return Basis("fir", integer("order", order, minimum=0))


def difference_basis(order: int = 7) -> Basis:
    """Difference basis ``[(1 - z^-1)^0, ..., (1 - z^-1)^N]``: FIR span, better conditioned."""
    return Basis("difference", integer("order", order, minimum=0))


def custom_basis(filters: Sequence[Any], *, dt: float | None = None) -> Basis:
    """A basis of user-supplied discrete LTI filters (DiscreteTF or python-control)."""
    if len(filters) == 0:
        raise DDFFInputError("basis must hold at least one filter, got an empty sequence")
    fs = tuple(as_discrete_tf(f, dt=dt, name=f"basis[{i}]") for i, f in enumerate(filters))
    return Basis("custom", len(fs) - 1, fs)


def as_basis(basis: Any, order: int, dt: float) -> Basis:
    """Resolve the ``basis`` argument of the design functions."""
    if basis is None or basis == "fir":
        return fir_basis(order)
    if isinstance(basis, str):
        if basis == "difference":
            return difference_basis(order)
        raise DDFFInputError(
            f"basis must be 'fir', 'difference', a Basis or a list of filters, got {basis!r}"
        )
    if isinstance(basis, Basis):
        b = basis
    elif isinstance(basis, (list, tuple)):
        b = custom_basis(basis, dt=dt)
    else:
        raise DDFFInputError(
            f"basis must be 'fir', 'difference', a Basis or a list of filters, got {type(basis).__name__}"
        )
    b.check_dt(dt)
    return b
