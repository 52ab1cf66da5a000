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

from ._checks import as_array, as_signal, checked_api, integer, sequence_of
from ._compat import warn_renamed
from .errors import DDFFInputError
from .paper import FIR_ORDER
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
        if self.filters is not None:
            object.__setattr__(self, "filters", sequence_of("filters", self.filters, DiscreteTF))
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

        Parameters
        ----------
        x : array_like, shape (M,) or (..., M)
            Signal(s) to filter, one value per sample along the last axis (zero initial
            state: samples before ``x[..., 0]`` are taken as 0).

        Returns
        -------
        ndarray, shape (..., M, N + 1)
            Column ``i`` is ``x`` filtered by ``Psi_i``.
        """
        x = _samples(x)
        m, n = x.shape[-1], self.size
        lead = x.shape[:-1]
        if self.kind == "fir":
            if x.size <= _SMALL:
                out = np.zeros(lead + (m, n))
                for i in range(min(n, m)):
                    out[..., i:, i] = x[..., : m - i]
                return out
            # column i is x delayed by i samples: a reversed sliding window over the
            # zero-padded signal, copied once (faster than filling column by column)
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
        for i, f in enumerate(self.filters):  # type: ignore[arg-type]
            out[..., i] = f.filter(x)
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
        x = _samples(x)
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
            # row t needs samples t-N..t only: start the running differences N earlier,
            # in one work copy, each column written straight into ``out``
            s0 = max(0, start - (n - 1))
            cur = np.array(x[..., s0:])
            for i in range(n):
                if i:  # (1 - z^-1) in place; the first sample keeps its value (x[-1] = 0)
                    np.subtract(cur[..., 1:], cur[..., :-1], out=cur[..., 1:])
                view[..., i] = cur[..., start - s0 :]
        else:
            view[...] = self.apply(x)[..., start:, :]
        return out

    def tf(self, rho: object, dt: float) -> DiscreteTF:
        """``F_a(z, rho) = Psi(z) rho`` as one transfer function.

        Parameters
        ----------
        rho : array_like, shape (N+1,)
            Parameters in this basis.
        dt : float
            Sample time in seconds.

        Returns
        -------
        DiscreteTF
        """
        rho = as_signal("rho", rho)
        if rho.size != self.size:
            raise DDFFInputError(f"rho must have N+1 = {self.size} values (one per basis function), got {rho.size}")
        t = self.fir_map
        if t is not None:
            return DiscreteTF(t @ rho, [1.0], dt)
        total: DiscreteTF | None = None
        for r_i, f in zip(rho, self.filters, strict=True):  # type: ignore[arg-type]
            term = f * float(r_i)
            total = term if total is None else total + term
        assert total is not None
        return total

    def filter(self, rho: object, dt: float) -> DiscreteTF:
        """Deprecated alias of :meth:`tf` (``.filter(x)`` applies a filter; ``.tf`` builds one)."""
        warn_renamed("Basis.filter", "Basis.tf")
        return self.tf(rho, dt)

    def check_dt(self, dt: float) -> None:
        """Check that a custom basis shares the design's sample time.

        FIR and difference bases carry no filters (they adopt any sample time), so
        only a custom basis is checked.

        Parameters
        ----------
        dt : float
            The design's sample time in seconds; every filter's ``dt`` must match it
            to 1e-9 relative.

        Raises
        ------
        SampleTimeError
            If a basis filter has a different sample time.
        """
        if self.filters is not None:
            for i, f in enumerate(self.filters):
                check_same_dt(("model", dt), (f"basis[{i}]", f.dt))


def _samples(x: object) -> np.ndarray:
    """``x`` as a float array with at least one sample along its last axis (no copy of an array)."""
    arr = as_array("x", x)
    if arr.ndim == 0 or arr.shape[-1] == 0:
        raise DDFFInputError(f"x must be a signal (or signals, one per row) of samples, got shape {arr.shape}")
    return arr


def fir_basis(order: int = FIR_ORDER) -> Basis:
    """FIR basis ``[1, z^-1, ..., z^-N]`` of eq. (21).

    Parameters
    ----------
    order : int, default 7
        N, the highest delay in samples: the basis has N+1 functions. Integer >= 0.

    Returns
    -------
    Basis
        A basis of kind ``"fir"``.
    """
    return Basis("fir", integer("order", order, minimum=0))


def difference_basis(order: int = FIR_ORDER) -> Basis:
    """Difference basis ``[(1 - z^-1)^0, ..., (1 - z^-1)^N]``: FIR span, better conditioned.

    Parameters
    ----------
    order : int, default 7
        N, the highest difference order: the basis has N+1 functions and spans the
        same FIR filters as ``fir_basis(order)``. Integer >= 0.

    Returns
    -------
    Basis
        A basis of kind ``"difference"``.
    """
    return Basis("difference", integer("order", order, minimum=0))


def custom_basis(filters: Sequence[Any], *, dt: float | None = None) -> Basis:
    """A basis of user-supplied discrete LTI filters (DiscreteTF or python-control).

    Parameters
    ----------
    filters : sequence of DiscreteTF, DelayedSystem, control.TransferFunction or control.StateSpace
        The basis functions ``Psi_0 ... Psi_N``, discrete-time SISO systems; at least
        one. A str or a non-sequence is rejected.
    dt : float, optional
        Expected sample time in seconds; a filter with a different one is a
        :class:`~ddff.errors.SampleTimeError`. None (default) accepts each filter's own.

    Returns
    -------
    Basis
        A basis of kind ``"custom"`` with ``order = len(filters) - 1``.
    """
    if isinstance(filters, (str, bytes)) or not isinstance(filters, Sequence):
        raise DDFFInputError(f"basis must be a sequence of discrete LTI filters, got {type(filters).__name__}")
    if len(filters) == 0:
        raise DDFFInputError("basis must hold at least one filter, got an empty sequence")
    fs = tuple(as_discrete_tf(f, dt=dt, name=f"basis[{i}]") for i, f in enumerate(filters))
    return Basis("custom", len(fs) - 1, fs)


def as_basis(basis: Any, order: int, dt: float) -> Basis:
    """Resolve the ``basis`` argument of the design functions.

    Parameters
    ----------
    basis : None, str, Basis or list/tuple of filters
        None or ``"fir"``: :func:`fir_basis`; ``"difference"``: :func:`difference_basis`;
        a :class:`Basis` is used as is; a list or tuple of discrete LTI filters becomes
        a :func:`custom_basis`.
    order : int
        N for the ``"fir"`` and ``"difference"`` bases (N+1 functions, integer >= 0);
        ignored for a Basis or a list of filters, whose size is their own.
    dt : float
        The design's sample time in seconds; a custom basis must share it.

    Returns
    -------
    Basis

    Raises
    ------
    DDFFInputError
        If ``basis`` is of none of the accepted kinds.
    SampleTimeError
        If a custom basis filter has a sample time other than ``dt``.
    """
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


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
