"""Many additive-FF designs in one call (paper Sect. III, vectorised over runs).

Engineers tune many axes under many conditions: :func:`design_additive_ff_batch` takes
``runs x samples`` arrays and designs every run at once. Per run, the result is the
single-run :func:`ddff.design_additive_ff` (``BatchDesign.design(i)`` returns that
object): the same prediction filter, run along the last axis of a 2-D array; the same
constrained least-squares code (``ddff._lstsq``) on a stack of small problems. So rho
and the condition numbers agree with the single-run design to rounding (~1e-16); the
predicted cost, a small difference of large terms that the batch takes from the R
factor instead of the residual vector, to ~1e-8.

What is shared and what is per run:

* ``window``, ``order`` and ``basis`` are shared by all runs.
* ``model`` (with ``model_delay_free``) and ``controller`` are one system for all runs
  or a sequence with one per run; ``rho0`` is one vector or one row per run. The
  prediction filter of eq. (10) is built once per distinct (model, controller, rho0):
  runs are grouped by identity first, then by coefficients.
* ``r`` is ``runs x samples`` or one reference ``(samples,)`` shared by all runs.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from ._checks import as_signal, integer
from ._lstsq import (
    _BLOCK_ROWS,
    RANK_TOL,
    augmented_matrix,
    augmented_r,
    condition_number_normal,
    r_factor,
    reflector,
    residual_norm2,
    solve_from_r,
)
from .additive import (
    AdditiveFFDesign,
    PredictionAccuracyWarning,
    _check_rank,
    _prediction,
    _resolve_models,
    _window,
    prediction_filter,
)
from .basis import Basis, as_basis
from .errors import DDFFInputError, UnstableLoopError
from .systems import DelayedSystem, DiscreteTF, check_same_dt

__all__ = ["BatchDesign", "design_additive_ff_batch"]

#: Values (floats) per block of runs whose least-squares data are built at once.
_BLOCK_VALUES = 1 << 19


@dataclass(frozen=True, eq=False)
class BatchDesign:
    """Result of :func:`design_additive_ff_batch`: one design per run (row).

    Attributes
    ----------
    rho : ndarray, shape (runs, N+1)
        Optimal parameters ``rho*`` of each run, in the shared basis.
    rho0 : ndarray, shape (runs, N+1)
        Parameters active during each measured run.
    basis : Basis
        The shared basis ``Psi(z)``.
    window : tuple of int
        ``(M_st, M_ed)``, inclusive sample indices of the cost, eq. (3).
    dt : float
        Sample time in seconds (shared).
    r, y0 : ndarray, shape (runs, M_ed+1)
        References and measured motor positions, t = 0..M_ed.
    y_s : ndarray, shape (runs, M_ed+1)
        ``y_S`` of eq. (10) for each run.
    cost, cost0 : ndarray, shape (runs,)
        Predicted ``J(rho*)`` and measured ``J(rho0)`` in rad^2.
    condition_number : ndarray, shape (runs,)
        Condition number of each run's solved (equilibrated) least-squares matrix.
    r_factor : ndarray, shape (runs, N+1, N+1)
        R factor of each run's ``W H`` (``H`` orthogonal): its singular values are
        those of ``W``, from which :attr:`condition_number_normal` is computed on demand.
    """

    rho: np.ndarray
    rho0: np.ndarray
    basis: Basis
    window: tuple[int, int]
    dt: float
    r: np.ndarray
    y0: np.ndarray
    y_s: np.ndarray
    cost: np.ndarray
    cost0: np.ndarray
    condition_number: np.ndarray
    r_factor: np.ndarray

    def __post_init__(self) -> None:
        for name in ("rho", "rho0", "r", "y0", "y_s", "cost", "cost0", "condition_number", "r_factor"):
            getattr(self, name).flags.writeable = False

    def __len__(self) -> int:
        return int(self.rho.shape[0])

    @property
    def n_runs(self) -> int:
        """Number of runs (designs)."""
        return len(self)

    @property
    def n_window(self) -> int:
        """Number of samples in the cost window."""
        return self.window[1] - self.window[0] + 1

    @property
    def predicted_rms(self) -> np.ndarray:
        """Predicted RMS of ``r - y_hat(rho*)`` over the window, rad, per run."""
        return np.sqrt(self.cost / self.n_window)

    @property
    def measured_rms(self) -> np.ndarray:
        """RMS of ``r - y_0`` over the window in each learning run, rad."""
        return np.sqrt(self.cost0 / self.n_window)

    @cached_property
    def condition_number_normal(self) -> np.ndarray:
        """Condition number of the paper's normal matrix ``W^T W`` (eq. (18)), per run."""
        out = condition_number_normal(self.r_factor)
        out.flags.writeable = False
        return out

    def predict(self, rho: object = None) -> np.ndarray:
        """Predicted motor positions ``y_hat(rho)``, shape (runs, M_ed+1), eq. (11).

        Parameters
        ----------
        rho : array_like, shape (N+1,) or (runs, N+1), optional
            Parameters in the design's basis; default each run's optimum ``rho*``.
        """
        p = self.rho if rho is None else _as_rho_rows("rho", rho, len(self), self.basis.size)
        q = self.basis.apply(self.y_s)
        return self.y0 + (q @ (p - self.rho0)[:, :, None])[:, :, 0]

    def design(self, i: int) -> AdditiveFFDesign:
        """The single-run :class:`AdditiveFFDesign` of run ``i`` (as the single-run API)."""
        i = integer("i", i)
        if not -len(self) <= i < len(self):
            raise DDFFInputError(f"i must be a run index in [-{len(self)}, {len(self)}), got {i}")
        return AdditiveFFDesign(
            rho=self.rho[i].copy(),
            rho0=self.rho0[i].copy(),
            basis=self.basis,
            window=self.window,
            dt=self.dt,
            r=self.r[i].copy(),
            y0=self.y0[i].copy(),
            y_s=self.y_s[i].copy(),
            q=self.basis.apply(self.y_s[i]),
            cost=float(self.cost[i]),
            cost0=float(self.cost0[i]),
            condition_number=float(self.condition_number[i]),
            condition_number_normal=float(condition_number_normal(self.r_factor[i])),
        )

    def __str__(self) -> str:
        gain = self.predicted_rms / np.where(self.measured_rms > 0, self.measured_rms, np.nan)
        return "\n".join(
            [
                f"additive FF batch: {len(self)} designs ({self.basis.kind} basis, N = {self.basis.order}, "
                f"window {self.window[0]}..{self.window[1]}, dt = {self.dt * 1e6:g} us)",
                f"  predicted / measured window RMS: median {np.nanmedian(gain):.3f}, worst {np.nanmax(gain):.3f}",
                f"  condition number: {np.min(self.condition_number):.3g} .. {np.max(self.condition_number):.3g}",
            ]
        )


def design_additive_ff_batch(
    r: object,
    y_mot: object,
    *,
    model: Any,
    model_delay_free: Any = None,
    controller: Any,
    window: tuple[int, int],
    order: int = 7,
    basis: Any = None,
    rho0: object = None,
) -> BatchDesign:
    """Design the additive FF of many measured runs at once (paper Sect. III).

    Parameters
    ----------
    r : array_like, shape (runs, M) or (M,)
        Position references of the learning runs, rad; one row per run, or one
        reference shared by all runs.
    y_mot : array_like, shape (runs, M)
        Measured motor positions, rad, one row per run.
    model : DelayedSystem, DiscreteTF, control system, or a sequence of one per run
        ``P~(z)`` with its dead time (see :func:`ddff.design_additive_ff`).
    model_delay_free : DiscreteTF, control system or a sequence of one per run, optional
        ``P~'(z)``; not needed for :class:`DelayedSystem` models.
    controller : DiscreteTF, control system, or a sequence of one per run
        The feedback controller ``C(z)`` of each run.
    window : (int, int)
        ``(M_st, M_ed)``, shared by all runs.
    order : int
        N of the shared basis.
    basis : None, "fir", "difference", Basis or list of filters
        The shared basis ``Psi(z)``.
    rho0 : array_like, shape (N+1,) or (runs, N+1), optional
        Parameters of ``F_a`` active during the runs (default zeros).

    Returns
    -------
    BatchDesign
        ``.rho`` (runs x (N+1)), ``.cost``, ``.condition_number``, ``.design(i)``.

    Raises
    ------
    DDFFInputError
        As :func:`ddff.design_additive_ff`, naming the argument and the run
        (``y_mot[12] must be finite, ...``); also a per-run sequence of the wrong
        length or runs whose models do not share one sample time.
    SampleTimeError, UnstableLoopError, RankDeficientError
        As :func:`ddff.design_additive_ff`, naming the run.

    Notes
    -----
    One prediction filter per distinct (model, controller, rho0), applied to all its
    runs along the last axis; ``Q`` for all runs from the shared basis; the small
    least-squares problems solved as a stack (batched QR and SVD). Cost O(runs * M * N).

    Examples
    --------
    >>> import numpy as np
    >>> from ddff import ModalPlant
    >>> from ddff.batch import design_additive_ff_batch
    >>> from ddff.feedback import default_feedback
    >>> model = ModalPlant().discretize(20e-6)
    >>> u = np.zeros(200); u[:12] = 5e-3; u[12:24] = -5e-3
    >>> r = model.filter(u)
    >>> y = np.vstack([0.99 * r, 0.98 * r, 1.01 * r])
    >>> out = design_additive_ff_batch(r, y, model=model, controller=default_feedback(), window=(24, 124))
    >>> out.rho.shape, out.design(1).rho.shape
    ((3, 8), (8,))
    """
    y = _as_runs("y_mot", y_mot)
    n_runs, m = y.shape
    r_arr = _as_reference(r, n_runs, m)
    runs_model = _per_run("model", model, n_runs)
    runs_free = _per_run("model_delay_free", model_delay_free, n_runs)
    runs_ctrl = _per_run("controller", controller, n_runs)
    groups, dt = _model_groups(runs_model, runs_free, runs_ctrl, n_runs)
    if isinstance(basis, (list, tuple)) and order not in (7, len(basis) - 1):
        raise DDFFInputError(f"order={order} disagrees with the {len(basis)} basis filters given")
    psi = as_basis(basis, integer("order", order, minimum=0), dt)
    m_st, m_ed = _window(window, m, psi.size)
    p0 = np.zeros((n_runs, psi.size)) if rho0 is None else _as_rho_rows("rho0", rho0, n_runs, psi.size)

    y_s = np.empty((n_runs, m_ed + 1))
    for (delayed, ctrl), idx in groups:
        for p_row, sub in _split_by_rows(p0, idx):
            fa0 = psi.filter(p_row, dt) if np.any(p_row) else None
            try:
                filt = prediction_filter(delayed, ctrl, fa0)
            except UnstableLoopError as exc:
                raise UnstableLoopError(f"{_runs_label('run', sub, n_runs)}{exc}") from exc
            whole = sub.size == n_runs  # no fancy-index copy for a batch of one group
            ys, message = _prediction(filt, y if whole else y[sub], m_ed)
            y_s[slice(None) if whole else sub] = ys
            if message:
                warnings.warn(f"{_runs_label('run', sub, n_runs)}{message}", PredictionAccuracyWarning, stacklevel=2)

    r_win, y_win = r_arr[:, : m_ed + 1], y[:, : m_ed + 1]
    e0 = r_win[:, m_st:] - y_win[:, m_st:]
    hp = reflector(psi.dc_gains())[0]
    r_a = _r_factors(psi, y_s, e0, p0, m_st, hp)
    rho, cond, zero_column, r_w = solve_from_r(r_a, psi.dc_gains())
    bad = np.flatnonzero(zero_column | ~(cond < RANK_TOL))
    if bad.size:
        i = int(bad[0])
        _check_rank(bool(zero_column[i]), float(cond[i]), where=f"run {i} (of {n_runs}): ")
    return BatchDesign(
        rho=rho,
        rho0=p0,
        basis=psi,
        window=(m_st, m_ed),
        dt=dt,
        r=np.array(r_win),
        y0=np.array(y_win),
        y_s=y_s,
        cost=residual_norm2(r_a, rho, hp),
        cost0=np.einsum("ij,ij->i", e0, e0),
        condition_number=cond,
        r_factor=r_w,
    )


def _r_factors(psi: Basis, y_s: np.ndarray, e0: np.ndarray, p0: np.ndarray, m_st: int, hp: np.ndarray) -> np.ndarray:
    """R factors (runs, N+2, N+2) of every run's ``[W H_p, b]``, ``b = e_0 + W rho_0``."""
    n_runs, m_win = e0.shape
    n = psi.size
    out = np.empty((n_runs, n + 1, n + 1))
    if m_win > _BLOCK_ROWS:  # long windows: run by run, blocked as the single-run design
        for j in range(n_runs):
            w = psi.apply_rows(y_s[j], m_st)
            out[j] = augmented_r(w, e0[j] + w @ p0[j] if np.any(p0[j]) else e0[j], hp)
        return out
    # a block of runs at a time: its work arrays (a few MB, reused) stay in cache and
    # cost no fresh pages
    block = max(1, _BLOCK_VALUES // (m_win * (n + 1)))
    w = np.empty((min(block, n_runs), m_win, n))
    a = np.empty((min(block, n_runs), m_win, n + 1))
    for j0 in range(0, n_runs, block):
        j1 = min(n_runs, j0 + block)
        wj, aj = w[: j1 - j0], a[: j1 - j0]
        psi.apply_rows(y_s[j0:j1], m_st, out=wj)
        b = e0[j0:j1].copy()
        has_p0 = np.any(p0[j0:j1] != 0.0, axis=1)
        if np.any(has_p0):
            b[has_p0] += (wj[has_p0] @ p0[j0:j1][has_p0][:, :, None])[:, :, 0]
        out[j0:j1] = r_factor(augmented_matrix(wj, b, hp, out=aj))
    return out


# --------------------------------------------------------------------------- inputs
def _as_runs(name: str, x: object) -> np.ndarray:
    """``x`` as a finite (runs, M) float array, or raise naming ``name[i]``."""
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DDFFInputError(f"{name} must be a 2-D array of numbers (runs x samples), got {type(x).__name__}") from exc
    if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise DDFFInputError(f"{name} must be 2-D (one row per run, one column per sample), got shape {arr.shape}")
    if not np.isfinite(arr).all():
        i = int(np.flatnonzero(~np.isfinite(arr).all(axis=1))[0])
        as_signal(f"{name}[{i}]", arr[i])  # raises, naming the run and the sample
    return arr


def _as_reference(r: object, n_runs: int, m: int) -> np.ndarray:
    try:
        arr = np.asarray(r, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DDFFInputError(f"r must be an array of numbers, got {type(r).__name__}") from exc
    if arr.ndim == 1:
        if arr.size != m:
            raise DDFFInputError(f"r must have the {m} samples of y_mot's runs, got {arr.size}")
        as_signal("r", arr)
        return np.broadcast_to(arr, (n_runs, m))
    if arr.shape != (n_runs, m):
        raise DDFFInputError(f"r must have shape (runs, M) = {(n_runs, m)} like y_mot, or (M,), got {arr.shape}")
    return _as_runs("r", arr)


def _as_rho_rows(name: str, rho: object, n_runs: int, size: int) -> np.ndarray:
    try:
        arr = np.asarray(rho, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DDFFInputError(f"{name} must be an array of numbers, got {type(rho).__name__}") from exc
    if arr.ndim == 1:
        if arr.size != size:
            raise DDFFInputError(f"{name} must have N+1 = {size} values (one per basis function), got {arr.size}")
        return np.array(np.broadcast_to(as_signal(name, arr), (n_runs, size)))
    if arr.shape != (n_runs, size):
        raise DDFFInputError(
            f"{name} must have shape (N+1,) = ({size},) or (runs, N+1) = {(n_runs, size)}, got {arr.shape}"
        )
    return np.array(_as_runs(name, arr))


def _per_run(name: str, value: Any, n_runs: int) -> list[tuple[str, Any]]:
    """One ``(name for errors, value)`` per run: a shared value or a per-run sequence."""
    if isinstance(value, (list, tuple)):
        if len(value) != n_runs:
            raise DDFFInputError(
                f"{name} must be one system or a sequence of one per run ({n_runs} runs), got {len(value)} entries"
            )
        return [(f"{name}[{i}]", v) for i, v in enumerate(value)]
    return [(name, value)] * n_runs


def _model_groups(
    runs_model: list, runs_free: list, runs_ctrl: list, n_runs: int
) -> tuple[list[tuple[tuple[DelayedSystem, DiscreteTF], np.ndarray]], float]:
    """Resolve the systems once per distinct object; group the runs by coefficients."""
    by_id: dict[tuple[int, int, int], list[int]] = {}
    if all(runs[0] is runs[-1] for runs in (runs_model, runs_free, runs_ctrl)):  # _per_run shares its tuple
        by_id[(0, 0, 0)] = list(range(n_runs))  # one system of each kind for all runs
    else:
        for i in range(n_runs):
            by_id.setdefault((id(runs_model[i][1]), id(runs_free[i][1]), id(runs_ctrl[i][1])), []).append(i)
    by_coeff: dict[tuple, tuple[tuple[DelayedSystem, DiscreteTF], list[int]]] = {}
    first: tuple[str, float] | None = None
    for runs in by_id.values():
        i = runs[0]
        names = (runs_model[i][0], runs_free[i][0], runs_ctrl[i][0])
        delayed, ctrl = _resolve_models(runs_model[i][1], runs_free[i][1], runs_ctrl[i][1], names=names)
        if first is None:
            first = (names[0], delayed.dt)
        else:
            check_same_dt(first, (names[0], delayed.dt))
        key = tuple(c.tobytes() for tf in (delayed.delay_free, delayed.dead_time, ctrl) for c in (tf.num, tf.den))
        by_coeff.setdefault(key, ((delayed, ctrl), []))[1].extend(runs)
    assert first is not None
    return [(pair, np.array(sorted(runs))) for pair, runs in by_coeff.values()], first[1]


def _split_by_rows(p0: np.ndarray, idx: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Split run indices ``idx`` by identical rows of ``p0``."""
    rows = p0[idx]
    if not np.any(rows):
        return [(rows[0], idx)]
    uniq, inverse = np.unique(rows, axis=0, return_inverse=True)
    return [(uniq[j], idx[inverse.ravel() == j]) for j in range(uniq.shape[0])]


def _runs_label(word: str, runs: Sequence[int] | np.ndarray, n_runs: int) -> str:
    """``"run 3: "``, ``"runs 3, 7, 9 (and 12 more): "``, or ``""`` for all runs."""
    runs = [int(i) for i in runs]
    if len(runs) == n_runs and n_runs > 1:
        return ""
    if len(runs) == 1:
        return f"{word} {runs[0]}: "
    shown = ", ".join(str(i) for i in runs[:5])
    more = f" (and {len(runs) - 5} more)" if len(runs) > 5 else ""
    return f"{word}s {shown}{more}: "
