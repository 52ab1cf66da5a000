"""Data-driven design of the additive feedforward F_a(z, rho), paper Sect. III.

From one closed-loop run with ``F_a(rho_0)`` active, the motor response under any
other ``rho`` is predicted exactly (for a linear plant) without a plant model:

``y_hat(rho) = y_0 + Q (rho - rho_0)``,  ``Q = [Psi_0 y_S ... Psi_N y_S]`` (eq. (11)),
``y_S = P~' (I + C P~ + F_a(rho_0) P~')^{-1} y_0`` (eq. (10), generalised to rho_0 != 0).

``rho*`` minimises ``J = sum_{t=M_st}^{M_ed} (r(t) - y_hat(t, rho))^2`` (eqs. (3), (12))
subject to ``F_a(1, rho) = 0`` (eq. (14)). The paper solves this by Lagrange
multipliers, eqs. (16)-(20) (``docs/paper-notes.md``, "Eq. (20), corrected"); the normal
matrix ``W^T W`` of that form has a condition number near 1e15 at N = 7, so here the
constraint is eliminated with an orthonormal null-space basis Z (``rho = Z theta``) and
``theta`` comes from a column-equilibrated least-squares solve of ``W Z theta = b``
through one thin QR (``ddff._lstsq``), which squares nothing.

``y_S`` is computed by filtering ``y_0`` once through a single rational filter whose
coefficients come from the models (O(M) time and memory); no (M+1)x(M+1) lifted
matrix is ever formed, nor the whole M x (N+1) matrix ``Q``: the least-squares data are
built and factored block by block, so a design holds ``y_S`` and ``r``, ``y_0`` (copies,
or for a long record guarded views of the caller's arrays) and little else. Building the
filter (exact polynomial expansion, roots polished to ~57 digits: ``ddff._exact``)
depends only on the models, the controller and ``rho_0``, so it is cached (its cost is
in ``benchmarks/README.md``).

One code path designs one run or many: :func:`design_additive_ff` is
:func:`design_additive_ff_batch` on a batch of one. For many runs (axes, conditions,
plant draws) the batch groups runs by (model, controller, rho_0), filters each group
along the last axis of a 2-D array, and solves the small least-squares problems as a
stack. Per run the result equals the single-run design.
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from ._checks import (
    ROUNDOFF,
    all_finite,
    as_signal,
    as_signals,
    check_window,
    checked_api,
    finite_float,
    integer,
    positive_float,
    side,
    warn,
)
from ._compat import warn_renamed
from ._exact import exact_poly, poly_exact_div, poly_gcd
from ._lazy import signal
from ._lstsq import (
    BLOCK_ROWS,
    RANK_TOL,
    augmented_matrix,
    condition_number_normal,
    r_factor,
    rank_deficient,
    reflector,
    residual_norm2,
    solve_from_r,
)
from .basis import Basis, as_basis
from .closedloop import loop_denominator
from .errors import DDFFInputError, PredictionAccuracyWarning, RankDeficientError, UnstableLoopError
from .metrics import window_rms
from .paper import FIR_ORDER
from .sanity import check_follows, check_learning_runs
from .structure import FeedforwardStructure
from .systems import (
    DelayedSystem,
    DiscreteTF,
    as_discrete_tf,
    check_same_dt,
    exact_rational,
    is_control_system,
    poles_on_circle,
    rational_from_exact,
    split_dead_time,
    zpk_sos,
)

__all__ = [
    "AdditiveFFDesign",
    "ConstrainedDesign",
    "BatchDesign",
    "PredictionAccuracyWarning",
    "apply_prediction_filter",
    "design_additive_ff",
    "design_additive_ff_batch",
    "design_joint",
    "JointDesign",
    "JointRunResult",
    "LearningRun",
    "prediction_filter",
    "structure_prediction_filter",
    "RANK_TOL",
]

#: Relative remainder accepted when the dead-time factor is split off StateSpace models.
STATE_SPACE_RTOL = 1e-5
#: Values (floats) per block of runs whose least-squares data are built at once.
_BLOCK_VALUES = 1 << 19


def _block_fingerprint(x: np.ndarray) -> float:
    """One block's fingerprint: a fixed pseudo-random weighting of its samples (BLAS ``ddot``
    of at most ``_FIR_BLOCK_ROWS`` values, which OpenBLAS never splits over threads: the
    same value on the same memory, whatever the thread count)."""
    return float(np.dot(_fingerprint_weights()[: x.size], x))


@functools.cache
def _fingerprint_weights() -> np.ndarray:
    w = np.random.default_rng(0x5EED).uniform(0.5, 1.5, _FIR_BLOCK_ROWS)
    w.flags.writeable = False
    return w


@dataclass(frozen=True, eq=False)
class _InputGuard:
    """What a design made without copying ``r`` and ``y0`` checks before it uses them.

    A long record's design keeps read-only views of the caller's arrays instead of
    copies (two fresh copies were most of its time above the floor; ``benchmarks/
    design_floor.py``). So that a caller who later changes an array gets an error, not a
    silently wrong prediction, every block of ``_FIR_BLOCK_ROWS`` samples from ``M_st`` on
    has a fingerprint (:func:`_block_fingerprint`, computed while the design reads the
    block anyway) and the samples before ``M_st`` are kept. A change below the rounding
    of a block's weighted sum (~1e-16 of it) is not seen, nor does it matter.
    """

    head: np.ndarray  # (runs, 2, M_st): r and y0 before M_st
    prints: np.ndarray  # (runs, blocks, 2): r and y0 from M_st on
    m_st: int

    def verify(self, r: np.ndarray, y0: np.ndarray) -> None:
        """Raise DDFFInputError if ``r`` or ``y0`` (shape (runs, M) or (M,)) changed."""
        r2, y2 = np.atleast_2d(r), np.atleast_2d(y0)
        for j in range(r2.shape[0]):
            same = np.array_equal(self.head[j, 0], r2[j, : self.m_st]) and np.array_equal(
                self.head[j, 1], y2[j, : self.m_st]
            )
            if same:
                same = np.array_equal(_fingerprints(r2[j], y2[j], self.m_st), self.prints[j])
            if not same:
                raise DDFFInputError(
                    "r or y_mot changed after the design: a design from a long record keeps the caller's arrays "
                    "(no copies) and they no longer hold what it was made from; do not modify them while the "
                    "design is in use (or pass copies)"
                )

    def row(self, i: int) -> _InputGuard:
        """The guard of run ``i`` alone."""
        return _InputGuard(self.head[i : i + 1], self.prints[i : i + 1], self.m_st)


def _fingerprints(r: np.ndarray, y0: np.ndarray, m_st: int) -> np.ndarray:
    """(blocks, 2) fingerprints of ``r`` and ``y0`` from ``m_st`` on, as the long FIR path takes them."""
    m = r.size
    out = np.empty((-(-(m - m_st) // _FIR_BLOCK_ROWS), 2))
    for k, t0 in enumerate(range(m_st, m, _FIR_BLOCK_ROWS)):
        t1 = min(t0 + _FIR_BLOCK_ROWS, m)
        out[k] = _block_fingerprint(r[t0:t1]), _block_fingerprint(y0[t0:t1])
    return out


@dataclass(frozen=True, eq=False)
class AdditiveFFDesign:
    """Result of :func:`design_additive_ff`.

    Attributes
    ----------
    rho : ndarray, shape (N+1,)
        Optimal parameters ``rho*`` in the chosen basis (FIR taps for the FIR basis).
    rho0 : ndarray, shape (N+1,)
        Parameters active during the measured run.
    basis : Basis
        The basis ``Psi(z)``.
    window : tuple of int
        ``(M_st, M_ed)``, inclusive sample indices of the cost, eq. (3).
    dt : float
        Sample time in seconds.
    r, y0 : ndarray, shape (M_ed+1,)
        Reference and measured motor position of the learning run, t = 0..M_ed.
    y_s : ndarray, shape (M_ed+1,)
        ``y_S`` of eq. (10).
    cost : float
        ``J(rho*)`` in rad^2 (predicted).
    cost0 : float
        ``J(rho0)``: the measured cost of the learning run, rad^2.
    condition_number : float
        2-norm condition number of the (column-equilibrated) least-squares matrix that
        was actually solved, ``W Z`` -- this is what limits the accuracy of ``rho``.
    condition_number_normal : float
        Condition number of the paper's normal matrix ``W^T W`` (eq. (18)) for the same
        data and basis, for comparison.
    inputs : _InputGuard or None
        For a long record (FIR basis, window over ``ddff._lstsq.BLOCK_ROWS`` samples),
        ``r`` and ``y0`` are read-only views of the caller's arrays, not copies; the guard
        makes every prediction raise a DDFFInputError if those arrays were changed since.
        None: ``r`` and ``y0`` are the design's own copies.
    """

    rho: np.ndarray
    rho0: np.ndarray
    basis: Basis
    window: tuple[int, int]
    dt: float
    r: np.ndarray
    y0: np.ndarray
    y_s: np.ndarray
    cost: float
    cost0: float
    condition_number: float
    condition_number_normal: float
    inputs: _InputGuard | None = field(default=None, repr=False)

    def _verify_inputs(self) -> None:
        if self.inputs is not None:
            self.inputs.verify(self.r, self.y0)

    # ------------------------------------------------------------------ prediction
    @property
    def q(self) -> np.ndarray:
        """``Q = [Psi_0 y_S ... Psi_N y_S]`` of eq. (11), shape (M_ed+1, N+1) (built on access)."""
        return self.basis.apply(self.y_s)

    def predict(self, rho: object = None) -> np.ndarray:
        """Predicted motor position ``y_hat(rho)`` over t = 0..M_ed, eq. (11).

        Parameters
        ----------
        rho : array_like, optional
            Parameters in the design's basis; default the optimum ``rho*``.

        Returns
        -------
        ndarray, shape (M_ed+1,)
        """
        p = self.rho if rho is None else _as_rho("rho", rho, self.basis.size)
        self._verify_inputs()
        return self.y0 + self.q @ (p - self.rho0)

    def prediction_miss_rms(self, y_mot: object) -> float:
        """How far a run measured with this design's F_a lies from its prediction ``y_hat(rho*)``.

        The RMS over the window of ``y_mot - y_hat(rho*)``: zero for a linear, noise-free
        plant; on a real machine (or the nonlinear twin) it measures nonlinearity and
        noise. The same figure as :meth:`ddff.fafile.FAFile.prediction_miss_rms` of the
        design's FA.json.

        Parameters
        ----------
        y_mot : array_like, shape (>= M_ed+1,)
            Motor position measured in the run made with this design's F_a, rad.

        Returns
        -------
        float
            In rad.
        """
        y = as_signal("y_mot", y_mot)
        m_ed = self.window[1]
        if y.size < m_ed + 1:
            raise DDFFInputError(f"y_mot has {y.size} samples, fewer than the window's end M_ed + 1 = {m_ed + 1}")
        return window_rms(y[: m_ed + 1] - self.predict(), self.window)

    def predicted_error(self, rho: object = None) -> np.ndarray:
        """``r - y_hat(rho)`` over t = 0..M_ed (the paper's Fig. 11).

        Parameters
        ----------
        rho : array_like, optional
            Parameters in the design's basis; default the optimum ``rho*``.

        Returns
        -------
        ndarray, shape (M_ed+1,)
        """
        return self.r - self.predict(rho)

    @property
    def n_window(self) -> int:
        """Number of samples in the cost window."""
        return self.window[1] - self.window[0] + 1

    @property
    def predicted_rms(self) -> float:
        """Predicted RMS of ``r - y_hat(rho*)`` over the window, rad."""
        return math.sqrt(self.cost / self.n_window)

    @property
    def measured_rms(self) -> float:
        """RMS of ``r - y_0`` over the window in the learning run, rad."""
        return math.sqrt(self.cost0 / self.n_window)

    # ------------------------------------------------------------------ the filter
    def tf(self) -> DiscreteTF:
        """``F_a(z, rho*)`` as a transfer function.

        Returns
        -------
        DiscreteTF
        """
        return self.basis.tf(self.rho, self.dt)

    @property
    def filter(self) -> DiscreteTF:
        """Deprecated: ``F_a(z, rho*)``; use :meth:`tf` (``.filter(x)`` applies a filter)."""
        warn_renamed("AdditiveFFDesign.filter", "AdditiveFFDesign.tf()")
        return self.tf()

    @property
    def fir_coefficients(self) -> np.ndarray | None:
        """Equivalent FIR taps of ``F_a(z, rho*)`` when the basis spans FIR, else None."""
        t = self.basis.fir_map
        return None if t is None else t @ self.rho

    def u_aff(self, r_prime: object) -> np.ndarray:
        """Additive FF input ``u_aff = F_a(z, rho*) r'`` for a delay-free reference.

        Parameters
        ----------
        r_prime : array_like, shape (n,)
            Delay-free reference ``r' = P~' u_mff`` in rad.

        Returns
        -------
        ndarray, shape (n,)
            ``u_aff`` in V.
        """
        return self.tf().filter(r_prime, name="r_prime")

    def to_control(self) -> Any:
        """``F_a(z, rho*)`` as a :class:`control.TransferFunction`."""
        return self.tf().to_control()

    def to_dict(self) -> dict[str, Any]:
        """The design as a JSON-able dict (SI units); the FA.json fields of the design.

        Returns
        -------
        dict
            ``dt_s``, ``basis``, ``order``, ``rho``, ``rho0``, ``fir_taps`` (None outside
            the FIR span), ``window``, ``cost_rad2``, ``cost0_rad2``,
            ``measured_rms_rad``, ``predicted_rms_rad``, ``condition_number``,
            ``condition_number_normal``.
        """
        taps = self.fir_coefficients
        return {
            "dt_s": self.dt,
            "basis": self.basis.kind,
            "order": self.basis.order,
            "rho": self.rho.tolist(),
            "rho0": self.rho0.tolist(),
            "fir_taps": None if taps is None else taps.tolist(),
            "window": list(self.window),
            "cost_rad2": self.cost,
            "cost0_rad2": self.cost0,
            "measured_rms_rad": self.measured_rms,
            "predicted_rms_rad": self.predicted_rms,
            "condition_number": self.condition_number,
            "condition_number_normal": self.condition_number_normal,
        }

    def summary(self) -> str:
        """A readable report: basis, window, RMS measured and predicted, conditioning, rho."""
        taps = self.fir_coefficients
        lines = [
            f"additive FF design ({self.basis.kind} basis, N = {self.basis.order}, "
            f"window {self.window[0]}..{self.window[1]}, dt = {self.dt * 1e6:g} us)",
            f"  window RMS: measured {self.measured_rms * 1e6:.4g} urad -> predicted "
            f"{self.predicted_rms * 1e6:.4g} urad",
            f"  condition number {self.condition_number:.3g} (paper's normal matrix "
            f"{self.condition_number_normal:.3g})",
            f"  rho = {np.array2string(self.rho, precision=6)}",
        ]
        if taps is not None and self.basis.kind != "fir":
            lines.append(f"  FIR taps = {np.array2string(taps, precision=6)}")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.summary()


@dataclass(frozen=True, eq=False)
class ConstrainedDesign(AdditiveFFDesign):
    """Result of the safe design (:func:`design_additive_ff` with outputs, weights, effort or limits).

    Everything of :class:`AdditiveFFDesign` (``predict()`` is the motor position), plus
    the prediction of every measured signal over the whole record.

    Attributes
    ----------
    rho, rho0, basis, window, dt, r, y0, y_s, cost, cost0
        As :class:`AdditiveFFDesign` (``cost`` is the motor's predicted window cost at
        ``rho``, whatever the weights).
    condition_number, condition_number_normal
        Of the stacked, column-equilibrated least-squares matrix that was solved, and of
        the motor's ``W^T W``.
    inputs : None
        The safe design keeps its own copies of the signals (no guard).
    signals : dict of str to (ndarray, ndarray)
        ``name -> (v_0, v_S)`` over the whole record: ``"y_mot"``, and ``"y_mir"`` /
        ``"u"`` when measured (``v_hat(rho) = v_0 + [Psi_i v_S] (rho - rho_0)``).
    weights : dict of str to float
        Weight of each output in the cost.
    fa_input : ndarray or None
        F_a's input over the record (``r'`` in the paper's structure).
    effort : float
        The effort weight used (``lambda`` of ``|u_aff|^2``).
    effort_curve : EffortCurve or None
        The trade-off ``effort="auto"`` chose from.
    limits : DesignLimits or None
        The limits imposed.
    feasible : bool
        False when the limits could not all be met (the least-squares optimum is used).
    active : dict of str to int
        Active limits by kind (``"u_limit"``, ``"band:y_mir"`` ...) and count.
    violations : dict of str to float
        Worst violation per kind when infeasible.
    step : float
        Fraction of the step from ``rho0`` taken (guarded iteration; 1 without).
    rho_ls : ndarray
        The least-squares optimum (with effort, before limits and step).
    """

    signals: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    weights: dict[str, float] = field(default_factory=dict)
    fa_input: np.ndarray | None = None
    effort: float = 0.0
    effort_curve: Any = None
    limits: Any = None
    feasible: bool = True
    active: dict[str, int] = field(default_factory=dict)
    violations: dict[str, float] = field(default_factory=dict)
    step: float = 1.0
    rho_ls: np.ndarray | None = None

    def predict_signal(self, name: str, rho: object = None) -> np.ndarray:
        """Predicted ``name`` (``"y_mot"``, ``"y_mir"``, ``"u"``) over the whole record.

        Parameters
        ----------
        name : str
            A key of :attr:`signals`.
        rho : array_like, optional
            Parameters; default the design's.

        Returns
        -------
        ndarray, shape (M,)
        """
        if name not in self.signals:
            raise DDFFInputError(f"{name!r} was not measured in the run (known: {', '.join(self.signals)})")
        p = self.rho if rho is None else _as_rho("rho", rho, self.basis.size)
        v0, v_s = self.signals[name]
        return v0 + self.basis.apply(v_s) @ (p - self.rho0)

    def predict_u(self, rho: object = None) -> np.ndarray:
        """Predicted plant input ``u_hat(rho)`` over the whole record (needs the ``u`` column).

        Parameters
        ----------
        rho : array_like, optional
            Parameters; default the design's.

        Returns
        -------
        ndarray, shape (M,)
        """
        return self.predict_signal("u", rho)

    @property
    def predicted_peak_u(self) -> float | None:
        """Peak ``|u_hat(rho*)|`` over the record (None without the ``u`` column)."""
        return float(np.max(np.abs(self.predict_u()))) if "u" in self.signals else None

    @property
    def predicted_rms_mirror(self) -> float | None:
        """Predicted window RMS of ``Y_r - y_mir`` at ``rho*`` (None without ``y_mir``)."""
        if "y_mir" not in self.signals:
            return None
        return window_rms(self.r - self.predict_signal("y_mir")[: self.r.size], self.window)

    def u_aff_signal(self, rho: object = None) -> np.ndarray:
        """``u_aff = F_a(rho) s`` over the record (exact: a known filter on a known signal).

        Parameters
        ----------
        rho : array_like, optional
            Parameters; default the design's.

        Returns
        -------
        ndarray, shape (M,)
        """
        if self.fa_input is None:
            raise DDFFInputError("F_a's input was not given (fa_input=)")
        p = self.rho if rho is None else _as_rho("rho", rho, self.basis.size)
        return self.basis.apply(self.fa_input) @ p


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
    inputs : _InputGuard or None
        As :attr:`AdditiveFFDesign.inputs` (long records: views of the caller's arrays,
        checked before every prediction).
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
    inputs: _InputGuard | None = field(default=None, repr=False)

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

        Returns
        -------
        ndarray, shape (runs, M_ed+1)
        """
        p = self.rho if rho is None else _as_rho_rows("rho", rho, len(self), self.basis.size)
        if self.inputs is not None:
            self.inputs.verify(self.r, self.y0)
        q = self.basis.apply(self.y_s)
        return self.y0 + (q @ (p - self.rho0)[:, :, None])[:, :, 0]

    def design(self, i: int) -> AdditiveFFDesign:
        """The single-run :class:`AdditiveFFDesign` of run ``i``.

        Parameters
        ----------
        i : int
            Run index (negative counts from the end).

        Returns
        -------
        AdditiveFFDesign
            Sharing this batch's (read-only) arrays, no copies.
        """
        i = integer("i", i)
        if not -len(self) <= i < len(self):
            raise DDFFInputError(f"i must be a run index in [-{len(self)}, {len(self)}), got {i}")
        return AdditiveFFDesign(
            rho=self.rho[i],
            rho0=self.rho0[i],
            basis=self.basis,
            window=self.window,
            dt=self.dt,
            r=self.r[i],
            y0=self.y0[i],
            y_s=self.y_s[i],
            cost=float(self.cost[i]),
            cost0=float(self.cost0[i]),
            condition_number=float(self.condition_number[i]),
            condition_number_normal=float(condition_number_normal(self.r_factor[i])),
            inputs=None if self.inputs is None else self.inputs.row(i % len(self)),
        )

    def summary(self) -> str:
        """A readable report: runs, basis, window, RMS gains, conditioning."""
        gain = self.predicted_rms / np.where(self.measured_rms > 0, self.measured_rms, np.nan)
        return "\n".join(
            [
                f"additive FF batch: {len(self)} designs ({self.basis.kind} basis, N = {self.basis.order}, "
                f"window {self.window[0]}..{self.window[1]}, dt = {self.dt * 1e6:g} us)",
                f"  predicted / measured window RMS: median {np.nanmedian(gain):.3f}, worst {np.nanmax(gain):.3f}",
                f"  condition number: {np.min(self.condition_number):.3g} .. {np.max(self.condition_number):.3g}",
            ]
        )

    def __str__(self) -> str:
        return self.summary()


def _as_rho(name: str, rho: object, size: int) -> np.ndarray:
    arr = as_signal(name, rho)
    if arr.size != size:
        raise DDFFInputError(f"{name} must have N+1 = {size} values (one per basis function), got {arr.size}")
    return arr


def _resolve_models(
    model: Any,
    model_delay_free: Any,
    controller: Any,
    names: tuple[str, str, str] = ("model", "model_delay_free", "controller"),
) -> tuple[DelayedSystem, DiscreteTF]:
    n_model, n_free, n_ctrl = names
    if model_delay_free is None:
        if not isinstance(model, DelayedSystem):
            raise DDFFInputError(
                f"{n_free} is required unless {n_model} is a ddff.DelayedSystem "
                f"(which carries both); got {n_model} of type {type(model).__name__}"
            )
        delayed = model
    elif isinstance(model, DelayedSystem) and model_delay_free is model.delay_free:
        delayed = model
    else:
        full = as_discrete_tf(model, name=n_model)
        free = as_discrete_tf(model_delay_free, name=n_free)
        check_same_dt((n_model, full.dt), (n_free, free.dt))
        # a StateSpace converted to a transfer function carries ~1e-7 of rounding in its
        # numerator: the dead-time factor is then recovered to that accuracy (what the
        # structure check of logged signals accepts), not exactly
        from_ss = any(type(m).__name__ == "StateSpace" and is_control_system(m) for m in (model, model_delay_free))
        delayed = split_dead_time(full, free, rtol=STATE_SPACE_RTOL if from_ss else 1e-8)
    c = as_discrete_tf(controller, name=n_ctrl)
    check_same_dt((n_model, delayed.dt), (n_ctrl, c.dt))
    return delayed, c


def prediction_filter(model: DelayedSystem, controller: DiscreteTF, fa0: DiscreteTF | None = None) -> DiscreteTF:
    """The filter ``y_0 -> y_S = P~' (I + C P~ + F_a(rho_0) P~')^{-1} y_0`` of eq. (10).

    With ``P~' = B_n/A_n``, dead time ``B_d/A_d``, ``C = B_c/A_c``, ``F_a = B_f/A_f``::

        y_S / y_0 = B_n A_c A_d A_f / (A_c A_n A_d A_f + B_c B_n B_d A_f + B_f B_n A_c A_d)

    The first two terms of the denominator are the loop's characteristic polynomial
    (:func:`ddff.closedloop.loop_denominator`, the one closed-loop builder of ddff) times
    ``A_f``. ``A_n`` (with the rigid-body double pole at z = 1) cancels symbolically, so
    the filter is as stable as the loop itself. The products are expanded exactly and
    the poles polished on the exact polynomial (:func:`ddff.systems.exact_rational`). That
    depends only on the coefficients, so results are cached (keyed on
    the coefficient bytes; the returned filter is immutable and may be shared).

    Parameters
    ----------
    model : DelayedSystem
        ``P~`` with its dead-time factor kept apart (``P~'`` is ``model.delay_free``).
    controller : DiscreteTF
        ``C(z)``.
    fa0 : DiscreteTF, optional
        ``F_a(z, rho_0)`` active during the run; None for ``rho_0 = 0``.

    Returns
    -------
    DiscreteTF
        The filter, with its poles polished on the exact polynomial (zeros factor by factor).

    Raises
    ------
    UnstableLoopError
        If the nominal loop ``1 + C P~`` or, with ``rho_0 != 0``, the operator
        ``I + C P~ + F_a(rho_0) P~'`` that the prediction inverts, is unstable.
    """
    if not isinstance(model, DelayedSystem):
        raise DDFFInputError(
            f"model must be a DelayedSystem (e.g. ModalPlant().discretize(dt)), got {type(model).__name__}"
        )
    _check_tfs(controller=controller, fa0=fa0)
    parts = [model.delay_free, model.dead_time, controller] + ([] if fa0 is None else [fa0])
    key = (model.dt,) + tuple(c.tobytes() for tf in parts for c in (tf.num, tf.den))
    return _prediction_filter_cached(key)


def _check_tfs(**named: object) -> None:
    """Each of ``named`` a DiscreteTF (``fa0`` may be None), or a DDFFInputError naming it."""
    for name, tf in named.items():
        if not (isinstance(tf, DiscreteTF) or (name == "fa0" and tf is None)):
            what = "a DiscreteTF or None" if name == "fa0" else "a DiscreteTF"
            raise DDFFInputError(f"{name} must be {what}, got {type(tf).__name__}")


@functools.lru_cache(maxsize=128)
def _prediction_filter_cached(key: tuple) -> DiscreteTF:
    dt, coeffs = key[0], [np.frombuffer(c, dtype=float) for c in key[1:]]
    free, dead, ctrl = (DiscreteTF(coeffs[2 * i], coeffs[2 * i + 1], dt) for i in range(3))
    nominal = loop_denominator([free, dead], ctrl)  # [[A_c, A_n, A_d], [B_c, B_n, B_d]]
    bn, ac, ad = free.num, ctrl.den, dead.den
    if len(coeffs) == 6:
        out = exact_rational([[bn, ac, ad]], nominal, dt)
        _check_stable(out, "the nominal loop 1 + C P~ (controller with model)")
        return out
    bf, af = coeffs[6:]
    _prediction_filter_cached(key[:7])  # the nominal loop's stability, checked (and cached) once
    den = [term + [af] for term in nominal] + [[bf, bn, ac, ad]]
    out = exact_rational([[bn, ac, ad, af]], den, dt)
    _check_invertible(out, "I + C P~ + F_a(rho0) P~' (the operator the prediction inverts for rho0)", "this rho0")
    return out


def _check_invertible(filt: DiscreteTF, what: str, case: str) -> None:
    """A pole of the prediction filter on the unit circle: the operator is not invertible."""
    p = filt.poles()
    # |p| - 1 of polished poles is good to ROUNDOFF: a gap of 1e-6 to round-off is the gap (invertible)
    if p.size and side(float(np.min(np.abs(np.abs(p) - 1.0))), _UNIT_CIRCLE_GAP, ROUNDOFF) < 0:
        raise UnstableLoopError(
            f"{what} has a zero on the unit circle (|z| = {np.abs(p)[np.argmin(np.abs(np.abs(p) - 1.0))]:.9f}): "
            f"the prediction is not defined for {case}"
        )


def structure_prediction_filter(
    structure: FeedforwardStructure, controller: DiscreteTF, fa0: DiscreteTF | None = None
) -> DiscreteTF:
    """The filter ``y_0 -> P S s = G_s (C G_r + G_u + F_a(rho_0) G_s)^-1 y_0`` of any structure.

    With ``G = B/A`` for every block (each kept as its factors)::

        B_s A_c A_r A_u A_f / (B_c B_r A_u A_s A_f + B_u A_c A_r A_s A_f + B_f B_s A_c A_r A_u)

    expanded exactly, with the factors the blocks share (the rigid-body poles of ``P~``
    in ``G_r`` and ``G_s``) divided out exactly (polynomial GCD in rationals), and the
    poles polished on the exact polynomial. Poles outside the unit circle are run backwards by
    :func:`apply_prediction_filter`; poles on it make the prediction undefined.

    Parameters
    ----------
    structure : FeedforwardStructure
        ``G_r``, ``G_u``, ``G_s``.
    controller : DiscreteTF
        ``C(z)``.
    fa0 : DiscreteTF, optional
        ``F_a(z, rho_0)`` active during the run.

    Returns
    -------
    DiscreteTF

    Raises
    ------
    UnstableLoopError
        A pole of the filter on the unit circle (the operator is not invertible).
    """
    if not isinstance(structure, FeedforwardStructure):
        raise DDFFInputError(f"structure must be a FeedforwardStructure, got {type(structure).__name__}")
    _check_tfs(controller=controller, fa0=fa0)
    if structure.paper_model is not None:
        return prediction_filter(structure.paper_model, controller, fa0)
    blocks = [structure.reference, structure.feedforward, structure.fa_input, (controller,)]
    blocks.append(() if fa0 is None else (fa0,))
    key = (structure.dt,) + tuple(
        (tuple(f.num.tobytes() for f in b), tuple(f.den.tobytes() for f in b)) for b in blocks
    )
    return _structure_filter_cached(key)


@functools.lru_cache(maxsize=128)
def _structure_filter_cached(key: tuple) -> DiscreteTF:
    dt = key[0]
    nums = [[np.frombuffer(c) for c in blk[0]] for blk in key[1:]]
    dens = [[np.frombuffer(c) for c in blk[1]] for blk in key[1:]]
    (b_r, b_u, b_s, b_c, b_f), (a_r, a_u, a_s, a_c, a_f) = nums, dens
    one = [np.ones(1)]
    if not b_f:  # no F_a(rho_0): its numerator is 0, its denominator 1
        b_f, a_f = [np.zeros(1)], one
    num = exact_poly([b_s + a_c + a_r + a_u + a_f])
    den = exact_poly([b_c + b_r + a_u + a_s + a_f, b_u + a_c + a_r + a_s + a_f, b_f + b_s + a_c + a_r + a_u])
    common = poly_gcd(num, den)
    if len(common) > 1:
        num, den = poly_exact_div(num, common), poly_exact_div(den, common)
    if den[0] == 0:
        raise UnstableLoopError("C G_r + G_u + F_a(rho0) G_s has den[0] = 0: an algebraic loop in the structure")
    out = rational_from_exact(num, den, dt)
    what = "C G_r + G_u + F_a(rho0) G_s (the operator the prediction inverts)"
    _check_invertible(out, what, "this structure and rho0")
    return out


#: Poles closer than this to |z| = 1 make the inversion of eq. (10) ill-posed.
_UNIT_CIRCLE_GAP = 1e-6
#: Largest acceptable end effect of the anti-causal part (see apply_prediction_filter).
_TAIL_TOL = 1e-6


def apply_prediction_filter(filt: DiscreteTF, y0: np.ndarray, m_ed: int, *, label: str = "") -> np.ndarray:
    """``y_S`` over t = 0..M_ed: causal for stable poles, anti-causal for unstable ones.

    With ``rho0 != 0`` the operator ``I + C P~ + F_a(rho0) P~'`` can be non-minimum
    phase; its causal inverse then grows without bound and amplifies rounding and
    noise. The bounded (two-sided) inverse is the same signal for data that start at
    rest and end settled, so poles outside the unit circle are run backwards in time
    from the end of the record, started in steady state for its last value. How much
    the record's end still matters is measured on the design's prediction, not bounded
    from the poles (:func:`warn_end_effect`).

    Parameters
    ----------
    filt : DiscreteTF
        The filter of :func:`prediction_filter`.
    y0 : ndarray, shape (..., M)
        Measured motor position(s), one run per row, filtered along the last axis.
    m_ed : int
        Last sample wanted, ``M_ed < M``.
    label : str
        Deprecated and ignored: this function warns about nothing (the end effect is
        judged on a design's prediction by :func:`warn_end_effect`, which takes the
        label). Passing one gives a ``DeprecationWarning``.

    Returns
    -------
    ndarray, shape (..., M_ed+1)
    """
    if label:
        warnings.warn(
            "apply_prediction_filter(label=...) is ignored and deprecated: the end-effect warning is "
            "warn_end_effect's, which takes the label",
            DeprecationWarning,
            stacklevel=3,  # this function, its argument check (checked_api), the caller
        )
    if not isinstance(filt, DiscreteTF):
        raise DDFFInputError(f"filt must be a DiscreteTF (from prediction_filter), got {type(filt).__name__}")
    y0 = as_signals("y0", y0)
    m_ed = integer("m_ed", m_ed, minimum=0)
    if m_ed >= y0.shape[-1]:
        raise DDFFInputError(f"m_ed={m_ed} is outside y0 ({y0.shape[-1]} samples)")
    return _prediction_pass(filt, y0, m_ed)


def _split_poles(filt: DiscreteTF) -> tuple[np.ndarray, np.ndarray]:
    """``(outside, rest)``: the poles beyond the unit circle (run backwards) and all others.

    A pole on the circle to round-off (:func:`ddff.systems.poles_on_circle`) is not
    outside, whichever side it was computed on: it stays causal, as a filter with no pole
    outside runs (a filter of :func:`prediction_filter` has none within 1e-6 of the circle).
    """
    poles = filt.poles()
    out = (np.abs(poles) > 1.0) & ~poles_on_circle(filt.den, poles)
    return poles[out], poles[~out]


def _nonminimum_phase(filt: DiscreteTF) -> bool:
    """True when ``filt`` has a pole beyond the unit circle (:func:`_split_poles`)."""
    return bool(_split_poles(filt)[0].size)


def _prediction_pass(filt: DiscreteTF, y0: np.ndarray, m_ed: int) -> np.ndarray:
    """:func:`apply_prediction_filter` on checked data (finite float rows, ``m_ed`` inside)."""
    outside, inside = _split_poles(filt)
    if outside.size == 0:
        return filt.filter(y0[..., : m_ed + 1], check=False)  # causal: later samples do not matter
    return _two_sided(filt, y0, outside, inside)[..., : m_ed + 1]


def end_effect_delta(filt: DiscreteTF, y0: np.ndarray, m_ed: int) -> tuple[np.ndarray, float] | None:
    """How much the record's end still moves ``y_S`` (None for a causal filter or no tail).

    The two-sided inverse starts its backward recursion as if the record stayed at its
    last value. Run from the record cut ``h`` samples (half the tail) shorter, it differs
    by ``delta``; its anti-causal part decays by ``q = |p|^-h`` over those samples, so the
    full record still carries about ``delta * q / (1 - q)``.

    Returns
    -------
    (delta, factor) or None
        ``delta`` over t = 0..M_ed (shape of ``y0`` but M_ed + 1 samples) and
        ``q / (1 - q)``.
    """
    outside, inside = _split_poles(filt)
    tail = y0.shape[-1] - 1 - m_ed
    half = tail // 2
    if outside.size == 0 or half < 1:
        return None
    full = _two_sided(filt, y0, outside, inside)[..., : m_ed + 1]
    short = _two_sided(filt, y0[..., : y0.shape[-1] - half], outside, inside)[..., : m_ed + 1]
    q = float(np.min(np.abs(outside))) ** (-half)
    return full - short, (q / (1.0 - q) if q < 1.0 else math.inf)


def warn_end_effect(
    filt: DiscreteTF,
    y0: np.ndarray,
    psi: Basis,
    step: np.ndarray,
    window: tuple[int, int],
    stroke: np.ndarray,
    label: str = "",
) -> None:
    """:class:`PredictionAccuracyWarning` when the record's end moves ``y_hat`` by more than 1e-6 of the stroke.

    The effect is measured on the prediction itself, ``Q_delta (rho - rho_0)`` over the
    window (:func:`end_effect_delta`): a slowly decaying end effect is nearly constant
    over the window, and ``F_a(1) = 0`` removes constants, so a record may be far shorter
    than a bound on the poles asks.
    """
    m_st, m_ed = window
    found = end_effect_delta(filt, y0, m_ed)
    if found is None:
        return
    delta, factor = found
    rows = psi.apply_rows(np.atleast_2d(delta), m_st)
    effect = np.max(np.abs(rows @ np.atleast_2d(step)[:, :, None])[..., 0], axis=-1) * factor
    rel = float(np.max(effect / np.maximum(np.abs(np.atleast_1d(stroke)), 1e-300)))
    # effect is a difference of two predictions of the stroke's size: good to ROUNDOFF of it
    if not side(rel, _TAIL_TOL, ROUNDOFF) > 0:
        return
    radius = float(np.min(np.abs(_split_poles(filt)[0])))
    tail = y0.shape[-1] - 1 - m_ed
    more = math.log(rel / _TAIL_TOL) / math.log(radius) if math.isfinite(rel) else math.inf
    need = f"at least {tail + math.ceil(more)}" if math.isfinite(more) else "more"
    warn(
        f"{label}rho0 makes the prediction operator non-minimum phase (zero radius {radius:.4f}); the {tail} "
        f"samples recorded after M_ed still move the prediction in the window by {rel:.1e} of the stroke "
        f"(measured by cutting the record {tail // 2} samples shorter): record {need} samples after M_ed",
        PredictionAccuracyWarning,
    )


def _two_sided(filt: DiscreteTF, y0: np.ndarray, outside: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """The bounded inverse: poles outside the unit circle run backwards from the record's end."""
    d = filt.delay_samples
    cached = filt.__dict__.get("_two_sided_cache")
    if cached is None:  # the filter is immutable (and shared by the caches): split it once
        # anti-causal part 1 / prod(1 - p z^-1) over the poles outside the unit circle
        du = np.real(np.poly(outside))  # coefficients of prod(1 - p z^-1) in z^-1
        num_rev = np.r_[np.zeros(du.size - 1), 1.0]
        den_rev = du[::-1]
        # causal part: the zeros and the stable poles; zpk_sos realises
        # k prod(1 - z_i z^-1) / prod(1 - p_i z^-1) whatever the degrees
        sos = zpk_sos(filt.zeros(), inside, filt.num[d] / filt.den[0])
        cached = (num_rev, den_rev, signal.lfilter_zi(num_rev, den_rev), sos)
        object.__setattr__(filt, "_two_sided_cache", cached)
    num_rev, den_rev, zi_unit, sos = cached
    x = y0[..., ::-1]
    v = signal.lfilter(num_rev, den_rev, x, axis=-1, zi=zi_unit * x[..., :1])[0][..., ::-1]
    y = signal.sosfilt(sos, v, axis=-1)
    if d:
        y = np.concatenate([np.zeros(y.shape[:-1] + (d,)), y[..., : y.shape[-1] - d]], axis=-1)
    return y


def _check_stable(sys: DiscreteTF, what: str) -> None:
    """UnstableLoopError for a pole of ``sys`` on or outside the unit circle; one on it to
    round-off (:func:`ddff.systems.poles_on_circle`) is on it, whatever side it was computed on."""
    p = sys.poles()
    rad = float(np.max(np.abs(p))) if p.size else 0.0
    on = bool(np.any(poles_on_circle(sys.den, p)))
    if not rad < 1.0 or on:
        raise UnstableLoopError(
            f"{what} is unstable: largest closed-loop pole radius {rad:.6f} >= 1{' (1 to round-off)' if on else ''}; "
            "check controller, model and their sample time"
        )


def _check_rank(zero_column: bool, cond: float, where: str = "", *, n: int) -> None:
    """Raise :class:`RankDeficientError` (``where`` prefixes the message, e.g. a run)."""
    if zero_column:
        raise RankDeficientError(
            f"{where}the least-squares problem is rank deficient: a basis function has zero response "
            "to y_S over the window (y_mot identically zero, or a basis filter with no output)"
        )
    if rank_deficient(cond, n):  # at RANK_TOL to the condition number's round-off: at it
        raise RankDeficientError(
            f"{where}the least-squares problem is rank deficient (condition number {cond:.3g} >= {RANK_TOL:g}"
            f"{'' if cond >= RANK_TOL else ' to its round-off'}): "
            "the data do not determine rho; use basis='difference', a lower order or a longer window"
        )


def _resolve_basis(basis: Any, order: int | None, dt: float) -> Basis:
    """The basis from the ``basis`` and ``order`` arguments (``order=None``: its natural order)."""
    if order is not None:
        order = integer("order", order, minimum=0)
    if isinstance(basis, (list, tuple)) or isinstance(basis, Basis):
        n_given = len(basis) - 1 if isinstance(basis, (list, tuple)) else basis.order
        if order is not None and order != n_given:
            raise DDFFInputError(f"order={order} disagrees with the basis given (N = {n_given}, {n_given + 1} filters)")
        psi = as_basis(basis, n_given, dt)
    else:
        psi = as_basis(basis, FIR_ORDER if order is None else order, dt)
    if not np.any(psi.dc_gains()) or psi.size > 1:
        return psi
    raise DDFFInputError(
        f"order={psi.order} leaves no free parameter: the constraint F_a(1, rho) = 0 fixes the one "
        f"parameter of the {psi.kind} basis at 0; use order >= 1"
    )


def design_additive_ff(
    r: object,
    y_mot: object,
    *,
    model: Any = None,
    model_delay_free: Any = None,
    controller: Any,
    window: tuple[int, int],
    order: int | None = None,
    basis: Any = None,
    rho0: object = None,
    structure: FeedforwardStructure | None = None,
    outputs: dict[str, object] | None = None,
    weights: dict[str, float] | None = None,
    u: object = None,
    fa_input: object = None,
    effort: float | str | None = None,
    limits: Any = None,
    rho0_miss_rms: float | None = None,
    max_order: int | None = None,
) -> AdditiveFFDesign:
    """Design the additive FF ``F_a(z, rho)`` from one measured run (paper Sect. III).

    Parameters
    ----------
    r : array_like, shape (M,)
        Position reference of the learning run, rad, t = 0..M-1 with ``M >= M_ed + 1``.
        t = 0 is the first sample of u_mff; the loop is at rest before.
    y_mot : array_like, shape (M,)
        Measured motor position of the learning run, rad.
    model : DelayedSystem, DiscreteTF or discrete control.TransferFunction/StateSpace
        ``P~(z)``, the design model with its dead time.
    model_delay_free : DiscreteTF or control system, optional
        ``P~'(z)``, the same model without the dead time. Not needed when ``model`` is
        a :class:`DelayedSystem`. ``model / model_delay_free`` must be a pure
        dead-time factor.
    controller : DiscreteTF or control system
        The feedback controller ``C(z)`` used in the run.
    window : (int, int)
        ``(M_st, M_ed)``: inclusive sample indices of the cost, eq. (3).
    order : int, optional
        N, the order of the basis (``N + 1`` parameters). Default: 7 (the paper's
        eq. (21)) for "fir" and "difference", the given filters' number minus one for a
        custom basis (an explicit order that disagrees with them is an error).
    basis : None, "fir", "difference", Basis or list of discrete LTI filters
        ``Psi(z)``. None or "fir": eq. (21). "difference": ``(1 - z^-1)^i``, same span,
        better conditioned. A list: user filters.
    rho0 : array_like, optional
        Parameters of ``F_a`` active during the learning run (default zeros).
    structure : FeedforwardStructure, optional
        Any two-degree-of-freedom structure, ``r = G_r x``, ``u_ff = G_u x``, F_a fed by
        ``s = G_s x`` (:mod:`ddff.structure`), instead of ``model``/``model_delay_free``
        (the paper's, ``FeedforwardStructure.paper(model)``). ``fir_coefficients`` are then
        the taps of F_a applied to its input ``s``.
    outputs : dict of str to array_like, optional
        Further measured outputs of the same run, e.g. ``{"y_mir": y_mir}``: predicted
        exactly like ``y_mot`` and, with a weight, part of the cost (the safe design,
        :mod:`ddff.constrained`).
    weights : dict of str to float, optional
        Weight of each output in the cost: ``"motor"`` (``y_mot``), ``"mirror"``
        (``y_mir``) or a key of ``outputs``. Default 1 for the motor and for every output
        given.
    u : array_like, optional
        The measured plant input: predicted as ``u_hat(rho)``, needed by the command
        limits.
    fa_input : array_like, optional
        F_a's input signal of the run (``r'`` in the paper's structure): the effort term
        and ``u_aff``.
    effort : float, "auto" or None
        Weight ``lambda`` of ``|u_aff|^2`` over the record; ``"auto"``: the largest weight
        whose predicted RMS stays within :data:`ddff.constrained.AUTO_EFFORT_RMS_INCREASE`
        of the optimum's (the knee). None: no effort term.
    limits : DesignLimits, optional
        Command, slew and settling limits (:class:`ddff.constrained.DesignLimits`).
    rho0_miss_rms : float, optional
        With ``rho0``: the RMS over the window of how far the run made with ``rho0``
        missed its prediction. The step from ``rho0`` is shrunk to what the data support
        (guarded iteration, ``docs/design.md``).
    max_order : int, optional
        When the limits cannot all be met with ``order``, try a richer F_a, ``order + 2``,
        ``order + 4`` ... up to ``max_order`` ("fir" and "difference" bases), and keep the
        first that meets them (else the one that widens the band least). Default: no.

    Returns
    -------
    AdditiveFFDesign
        ``.rho``, ``.predict(rho)``, ``.cost``, ``.condition_number``, ``.u_aff(r')``; a
        :class:`ConstrainedDesign` when any of ``outputs``, ``weights``, ``u``,
        ``fa_input``, ``effort``, ``limits``, ``rho0_miss_rms`` is given.

    Raises
    ------
    DDFFInputError
        Non-finite data, length mismatch, bad window, bad rho0, an order that leaves no
        free parameter (all subclass ValueError).
    SampleTimeError
        Model, model_delay_free, controller and basis do not share one discrete dt.
    UnstableLoopError
        The nominal loop (C with P~) is unstable.
    RankDeficientError
        The data do not determine rho (e.g. y_mot identically zero).

    Notes
    -----
    Implements eqs. (2)-(21) with the corrected eq. (20) (``docs/paper-notes.md``); the
    constrained problem is solved in null-space form instead of via ``(W^T W)^{-1}``.
    This is :func:`design_additive_ff_batch` on a batch of one run.

    Examples
    --------
    >>> import numpy as np
    >>> import ddff
    >>> model = ddff.ModalPlant().discretize(20e-6)
    >>> r = ddff.CONDITIONS["C1"].design_ff(model).r      # the deadbeat reference of C1
    >>> d = ddff.design_additive_ff(r, 0.98 * r, model=model, controller=ddff.default_feedback(),
    ...                             window=(24, 124))
    >>> d.rho.shape, bool(abs(d.rho.sum()) < 1e-6 * abs(d.rho).max())      # F_a(1) = 0
    ((8,), True)

    ``examples/design_from_run.py`` is a complete run on the digital twin.
    """
    # finite: r with its max and min (check_learning_runs), y_mot before the design or, for
    # a long record, by the fingerprints the design takes of it anyway (_design)
    r_arr = as_signal("r", r, finite=False)
    y_arr = as_signal("y_mot", y_mot, finite=False)
    if r_arr.size != y_arr.size:
        raise DDFFInputError(f"r and y_mot must have the same length, got {r_arr.size} and {y_arr.size}")
    if structure is None:
        predictor, c = _resolve_models(model, model_delay_free, controller)
    else:
        predictor, c = _resolve_structure(structure, model, model_delay_free, controller)
    psi = _resolve_basis(basis, order, predictor.dt)
    win = _design_window(window, r_arr.size, psi.size)
    if max_order is not None and rho0 is not None and psi.kind in ("fir", "difference"):
        n0 = int(np.size(rho0))
        if psi.size < n0 <= integer("max_order", max_order, minimum=1) + 1:
            psi = _resolve_basis(psi.kind, n0 - 1, predictor.dt)  # iterate from the richer F_a chosen before
    p0 = np.zeros((1, psi.size)) if rho0 is None else _as_rho("rho0", rho0, psi.size)[None, :]
    extras = (outputs, weights, u, fa_input, effort, limits, rho0_miss_rms, max_order)
    if any(v is not None for v in extras):
        as_signal("y_mot", y_arr)
        return _design_safe(
            r_arr,
            y_arr,
            predictor,
            c,
            psi,
            win,
            p0[0],
            outputs=outputs,
            weights=weights,
            u=u,
            fa_input=fa_input,
            effort=effort,
            limits=limits,
            rho0_miss_rms=rho0_miss_rms,
            max_order=max_order,
        )
    groups = [((predictor, c), np.array([0]))]
    return _design(r_arr[None, :], y_arr[None, :], groups, predictor.dt, psi, win, p0, y_finite=False).design(0)


def _filter_for(
    predictor: Any,
    ctrl: DiscreteTF,
    fa0: DiscreteTF | None,
    label: str = "",
    *,
    rho0: np.ndarray | None = None,
) -> DiscreteTF:
    """The prediction filter of one (model or structure, controller, rho0)."""
    try:
        if isinstance(predictor, DelayedSystem):
            return prediction_filter(predictor, ctrl, fa0)
        return structure_prediction_filter(predictor, ctrl, fa0)
    except UnstableLoopError as exc:
        raise UnstableLoopError(f"{label}{exc}") from exc
    except ArithmeticError as exc:  # root finding on a degenerate polynomial (rho0 ~ 1e-300)
        raise DDFFInputError(_degenerate_rho0(label, np.zeros(1) if rho0 is None else rho0, exc)) from exc


_OUTPUT_ALIASES = {"motor": "y_mot", "mirror": "y_mir"}


def _design_safe(
    r_arr: np.ndarray,
    y_arr: np.ndarray,
    predictor: Any,
    ctrl: DiscreteTF,
    psi: Basis,
    win: tuple[int, int],
    p0: np.ndarray,
    *,
    outputs: dict[str, object] | None,
    weights: dict[str, float] | None,
    u: object,
    fa_input: object,
    effort: float | str | None,
    limits: Any,
    rho0_miss_rms: float | None,
    max_order: int | None = None,
) -> ConstrainedDesign:
    """The safe design of one run: every signal through the one prediction filter, then the QP."""
    from .constrained import (
        DesignLimits,
        check_magnitude,
        check_signal,
        design_constrained,
        estimate_noise_rms,
        warn_infeasible,
    )

    m = r_arr.size
    m_st, m_ed = win
    check_learning_runs(r_arr[None, :], y_arr[None, :], win)
    for name, v in (("r", r_arr), ("y_mot", y_arr)):
        check_magnitude(name, v)  # magnitudes the QP and the effort curve can square
    sig: dict[str, np.ndarray] = {"y_mot": y_arr}
    if outputs is not None:
        if not isinstance(outputs, dict):
            raise DDFFInputError(f"outputs must be a dict of name to signal, e.g. {{'y_mir': y_mir}}, got {outputs!r}")
        for name, v in outputs.items():
            if not isinstance(name, str) or name in ("y_mot", "u"):
                raise DDFFInputError(
                    f"outputs: {name!r} is not a name for a further output (y_mot and u have their own)"
                )
            sig[name] = check_signal(f"outputs[{name!r}]", v, m)
            if name == "y_mir":  # the mirror follows the move like the motor: its sign and unit too
                check_follows(r_arr[None, :], sig[name][None, :], win, name="y_mir")
    if u is not None:
        sig["u"] = check_signal("u", u, m)
    w: dict[str, float] = {k: 1.0 for k in sig if k != "u"}
    if weights is not None:
        if not isinstance(weights, dict):
            raise DDFFInputError(f"weights must be a dict such as {{'motor': 1.0, 'mirror': 1.0}}, got {weights!r}")
        w = {}
        for key, value in weights.items():
            name = _OUTPUT_ALIASES.get(key, key)
            if name not in sig or name == "u":
                known = ", ".join(
                    ["motor"]
                    + (["mirror"] if "y_mir" in sig else [])
                    + [k for k in sig if k not in ("y_mot", "y_mir", "u")]
                )
                raise DDFFInputError(f"weights: {key!r} is not a measured output (known: {known})")
            wv = float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else math.nan
            if not (math.isfinite(wv) and wv >= 0.0):
                raise DDFFInputError(f"weights[{key!r}] must be a number >= 0, got {value!r}")
            if wv > 0.0:
                w[name] = wv
        if not w:
            raise DDFFInputError("weights: at least one output needs a weight > 0")
    s_in = None if fa_input is None else check_signal("fa_input", fa_input, m)
    if limits is not None and not isinstance(limits, DesignLimits):
        raise DDFFInputError(f"limits must be a ddff.DesignLimits, got {type(limits).__name__}")
    fa0 = psi.tf(p0, predictor.dt) if np.any(p0) else None
    filt = _filter_for(predictor, ctrl, fa0, rho0=p0)
    names = list(sig)
    stack = np.vstack([sig[k] for k in names])
    stack_s = apply_prediction_filter(filt, stack, m - 1)
    signals = {k: (sig[k], stack_s[i]) for i, k in enumerate(names)}
    outs = {k: (w[k], sig[k], signals[k][1]) for k in names if k in w}
    noise = estimate_noise_rms(y_arr, m_st) if limits is not None and limits.band is not None else None
    kwargs = {
        "u": signals.get("u"),
        "fa_input": s_in,
        "effort": effort,
        "limits": limits,
        "rho0_miss_rms": rho0_miss_rms,
        "dt": predictor.dt,
        "noise_rms": noise,
        "u_noise_rms": estimate_noise_rms(sig["u"], m_st) if "u" in sig else None,
    }
    sol = design_constrained(psi, win, r_arr, outs, p0, **kwargs)
    top = psi.order if max_order is None else max(psi.order, integer("max_order", max_order, minimum=1))
    if top > psi.order and psi.kind not in ("fir", "difference"):
        raise DDFFInputError(f"max_order needs the 'fir' or 'difference' basis, got {psi.kind!r}")
    order = psi.order
    while not sol.feasible and order + 2 <= top:
        # a richer F_a: the same filters and more (rho0 padded with zeros is the same F_a)
        order += 2
        psi_n = _resolve_basis(psi.kind, order, predictor.dt)
        p0_n = np.concatenate([p0, np.zeros(psi_n.size - p0.size)])
        sol_n = design_constrained(psi_n, win, r_arr, outs, p0_n, **kwargs)
        better = sol_n.feasible or sol_n.violations.get("band", math.inf) < sol.violations.get("band", math.inf)
        if better:
            sol, psi, p0 = sol_n, psi_n, p0_n
    warn_infeasible(sol)
    if _nonminimum_phase(filt):
        warn_end_effect(filt, y_arr, psi, sol.rho - p0, win, np.array([r_arr[m_ed]]))
    ys = signals["y_mot"][1]
    wmot = psi.apply_rows(ys[: m_ed + 1], m_st)
    e0 = r_arr[m_st : m_ed + 1] - y_arr[m_st : m_ed + 1]
    res = e0 - wmot @ (sol.rho - p0)
    return ConstrainedDesign(
        rho=sol.rho,
        rho0=p0,
        basis=psi,
        window=win,
        dt=predictor.dt,
        r=np.array(r_arr[: m_ed + 1]),
        y0=np.array(y_arr[: m_ed + 1]),
        y_s=np.array(ys[: m_ed + 1]),
        cost=float(res @ res),
        cost0=float(e0 @ e0),
        condition_number=sol.condition_number,
        condition_number_normal=float(condition_number_normal(np.linalg.qr(wmot, mode="r"))),
        signals=signals,
        weights={next((a for a, b in _OUTPUT_ALIASES.items() if b == k), k): v for k, v in w.items()},
        fa_input=s_in,
        effort=sol.effort,
        effort_curve=sol.curve,
        limits=limits,
        feasible=sol.feasible,
        active=sol.active,
        violations=sol.violations,
        step=sol.step,
        rho_ls=sol.rho_ls,
    )


def _resolve_structure(
    structure: Any, model: Any, model_delay_free: Any, controller: Any, name: str = "controller"
) -> tuple[DelayedSystem | FeedforwardStructure, DiscreteTF]:
    """``(the paper's model or the structure, C)`` for ``structure=``; refuses ``model=`` beside it."""
    if not isinstance(structure, FeedforwardStructure):
        raise DDFFInputError(f"structure must be a ddff.FeedforwardStructure, got {type(structure).__name__}")
    if model is not None or model_delay_free is not None:
        raise DDFFInputError(
            "give model (the paper's structure) or structure, not both: structure=FeedforwardStructure.paper(model) "
            "is the same as model=model"
        )
    c = as_discrete_tf(controller, name=name)
    check_same_dt(("structure", structure.dt), (name, c.dt))
    return (structure.paper_model if structure.paper_model is not None else structure), c


def design_additive_ff_batch(
    r: object,
    y_mot: object,
    *,
    model: Any = None,
    model_delay_free: Any = None,
    controller: Any,
    window: tuple[int, int],
    order: int | None = None,
    basis: Any = None,
    rho0: object = None,
    structure: FeedforwardStructure | None = None,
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
        ``P~(z)`` with its dead time (see :func:`design_additive_ff`).
    model_delay_free : DiscreteTF, control system or a sequence of one per run, optional
        ``P~'(z)``; not needed for :class:`DelayedSystem` models.
    controller : DiscreteTF, control system, or a sequence of one per run
        The feedback controller ``C(z)`` of each run.
    window : (int, int)
        ``(M_st, M_ed)``, shared by all runs.
    order : int, optional
        N of the shared basis (default as :func:`design_additive_ff`).
    basis : None, "fir", "difference", Basis or list of filters
        The shared basis ``Psi(z)``.
    rho0 : array_like, shape (N+1,) or (runs, N+1), optional
        Parameters of ``F_a`` active during the runs (default zeros).
    structure : FeedforwardStructure, optional
        One structure for all runs instead of ``model``/``model_delay_free`` (see
        :func:`design_additive_ff`).

    Returns
    -------
    BatchDesign
        ``.rho`` (runs x (N+1)), ``.cost``, ``.condition_number``, ``.design(i)``.

    Raises
    ------
    DDFFInputError
        As :func:`design_additive_ff`, naming the argument and the run
        (``y_mot[12] must be finite, ...``); also a per-run sequence of the wrong
        length or runs whose models do not share one sample time.
    SampleTimeError, UnstableLoopError, RankDeficientError
        As :func:`design_additive_ff`, naming the run.

    Notes
    -----
    What is shared and what is per run: ``window``, ``order`` and ``basis`` are shared;
    ``model`` (with ``model_delay_free``) and ``controller`` are one system for all runs
    or a sequence with one per run; ``rho0`` is one vector or one row per run; ``r`` is
    ``runs x samples`` or one reference shared by all runs. One prediction filter per
    distinct (model, controller, rho0) -- runs are grouped by identity first, then by
    coefficients -- applied to all its runs along the last axis; the small
    least-squares problems solved as a stack (batched QR and SVD). Cost
    O(runs * M * N).

    Examples
    --------
    >>> import numpy as np
    >>> from ddff import CONDITIONS, ModalPlant, default_feedback, design_additive_ff_batch
    >>> model = ModalPlant().discretize(20e-6)
    >>> r = CONDITIONS["C1"].design_ff(model).r      # the deadbeat reference of C1
    >>> y = np.vstack([0.99 * r, 0.98 * r, 1.01 * r])
    >>> out = design_additive_ff_batch(r, y, model=model, controller=default_feedback(), window=(24, 124))
    >>> out.rho.shape, out.design(1).rho.shape
    ((3, 8), (8,))
    """
    y = _as_runs("y_mot", y_mot)
    n_runs, m = y.shape
    r_arr = _as_reference(r, n_runs, m)
    runs_ctrl = _per_run("controller", controller, n_runs)
    if structure is None:
        runs_model = _per_run("model", model, n_runs)
        runs_free = _per_run("model_delay_free", model_delay_free, n_runs)
        groups, dt = _model_groups(runs_model, runs_free, runs_ctrl, n_runs)
    else:
        by_coeff: dict[bytes, tuple[tuple[Any, DiscreteTF], list[int]]] = {}
        for i, (name, ctrl) in enumerate(runs_ctrl):
            predictor, c = _resolve_structure(structure, model, model_delay_free, ctrl, name=name)
            by_coeff.setdefault(c.num.tobytes() + b"|" + c.den.tobytes(), ((predictor, c), []))[1].append(i)
        groups = [(pair, np.array(idx)) for pair, idx in by_coeff.values()]
        dt = structure.dt
    psi = _resolve_basis(basis, order, dt)
    win = _design_window(window, m, psi.size)
    p0 = np.zeros((n_runs, psi.size)) if rho0 is None else _as_rho_rows("rho0", rho0, n_runs, psi.size)
    return _design(r_arr, y, groups, dt, psi, win, p0)


def _design_window(window: object, n_samples: int, n_params: int) -> tuple[int, int]:
    return check_window(
        window,
        n_samples,
        min_samples=n_params,
        why=f"the N+1 = {n_params} parameters need as many; lengthen the window or lower the order",
        data="r and y_mot",
    )


def _design(
    r_arr: np.ndarray,
    y: np.ndarray,
    groups: list[tuple[tuple[DelayedSystem, DiscreteTF], np.ndarray]],
    dt: float,
    psi: Basis,
    window: tuple[int, int],
    p0: np.ndarray,
    *,
    y_finite: bool = True,
) -> BatchDesign:
    """The one design path: prediction filter per group, blocked R factors, stacked solve.

    ``y_finite=False``: ``y`` (one run) is not yet known to be finite. A long FIR record
    is then checked by the fingerprints the design takes of every block (a NaN or an
    infinity makes its block's non-finite), before the data checks that read ``y``; any
    other one is checked first, as always.
    """
    n_runs = y.shape[0]
    m_st, m_ed = window
    long = long_fir(psi, m_st, m_ed + 1 - m_st)
    if not y_finite and not long:
        as_signal("y_mot", y[0])
    if not long:
        check_learning_runs(r_arr, y, window)
    y_s: np.ndarray | None = None  # one group of every run: its filter pass is y_S (no copy)
    nmp: list[tuple[DiscreteTF, np.ndarray, str]] = []  # filters whose end effect is checked after the solve
    for (predictor, ctrl), idx in groups:
        for p_row, sub in _split_by_rows(p0, idx):
            fa0 = psi.tf(p_row, dt) if np.any(p_row) else None
            label = _runs_label("run", sub, n_runs)
            filt = _filter_for(predictor, ctrl, fa0, label, rho0=p_row)
            whole = sub.size == n_runs  # no fancy-index copy for a batch of one group
            ys = _prediction_pass(filt, y if whole else y[sub], m_ed)
            if whole:
                y_s = ys
            else:
                if y_s is None:
                    y_s = np.empty((n_runs, m_ed + 1))
                y_s[sub] = ys
            if _nonminimum_phase(filt):
                nmp.append((filt, sub, label))
    r_win, y_win = r_arr[:, : m_ed + 1], y[:, : m_ed + 1]
    g = psi.dc_gains()
    hp = reflector(g)[0]
    r_a, cost0, guard = _r_factors(psi, y_s, r_win, y_win, p0, m_st, hp)
    if long:
        if not y_finite and not _finite_by_prints(guard, y, m_ed):
            as_signal("y_mot", y[0])  # raises, naming the sample
        check_learning_runs(r_arr, y, window)
    rho, cond, zero_column, r_w = solve_from_r(r_a, g)
    bad = np.flatnonzero(zero_column | rank_deficient(cond, psi.size))
    if bad.size:
        i = int(bad[0])
        where = f"run {i} (of {n_runs}): " if n_runs > 1 else ""
        _check_rank(bool(zero_column[i]), float(cond[i]), where=where, n=psi.size)
    for filt, sub, label in nmp:
        warn_end_effect(filt, y[sub], psi, rho[sub] - p0[sub], window, r_arr[sub, m_ed], label=label)
    return BatchDesign(
        rho=rho,
        rho0=p0,
        basis=psi,
        window=window,
        dt=dt,
        r=r_win if guard is not None else np.array(r_win),  # long records: views, checked on use
        y0=y_win if guard is not None else np.array(y_win),
        y_s=y_s,
        cost=residual_norm2(r_a, rho, hp),
        cost0=cost0,
        condition_number=cond,
        r_factor=r_w,
        inputs=guard,
    )


def _r_factors(
    psi: Basis,
    y_s: np.ndarray,
    r_win: np.ndarray,
    y_win: np.ndarray,
    p0: np.ndarray,
    m_st: int,
    hp: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, _InputGuard | None]:
    """R factors (runs, N+2, N+2) of every run's ``[W H_p, b]``, ``b = e_0 + W rho_0``, J(rho_0),
    and, on the long FIR path, the fingerprints of ``r`` and ``y0`` (:class:`_InputGuard`).

    ``W`` (rows ``M_st..M_ed`` of ``Q``) is never built whole for a long window: blocks of
    :data:`ddff._lstsq.BLOCK_ROWS` rows are built from ``y_S``, factored, and their R
    factors stacked and factored again (TSQR), so the memory beyond the data is a few MB.
    """
    n_runs, m_win = r_win.shape[0], r_win.shape[1] - m_st
    n = psi.size
    out = np.empty((n_runs, n + 1, n + 1))
    cost0 = np.empty(n_runs)
    if long_fir(psi, m_st, m_win):
        prints = []
        for j in range(n_runs):
            out[j], cost0[j], fp = _r_factor_fir_long(y_s[j], r_win[j], y_win[j], p0[j], m_st, hp)
            prints.append(fp)
        guard = _InputGuard(np.stack([r_win[:, :m_st], y_win[:, :m_st]], axis=1), np.array(prints), m_st)
        return out, cost0, guard
    if m_win > BLOCK_ROWS:  # long windows: run by run, block by block
        for j in range(n_runs):
            parts = []
            cost0[j] = 0.0
            full = psi.apply_rows(y_s[j], m_st) if psi.kind == "custom" else None  # IIR: filter once
            for t0 in range(m_st, m_st + m_win, BLOCK_ROWS):
                t1 = min(t0 + BLOCK_ROWS, m_st + m_win)
                if full is None:  # FIR span: row t needs y_S[t - N .. t] only
                    s0 = max(0, t0 - (n - 1))
                    w = psi.apply_rows(y_s[j, s0:t1], t0 - s0)
                else:
                    w = full[t0 - m_st : t1 - m_st]
                e0 = r_win[j, t0:t1] - y_win[j, t0:t1]
                cost0[j] += float(e0 @ e0)
                b = e0 + w @ p0[j] if np.any(p0[j]) else e0
                a = augmented_matrix(w, b, hp)
                parts.append(r_factor(a) if t1 - t0 >= n + 1 else a)
            out[j] = r_factor(np.concatenate(parts, axis=0))
        return out, cost0, None
    # a block of runs at a time: its work arrays (a few MB, reused) stay in cache and
    # cost no fresh pages
    e0_all = r_win[:, m_st:] - y_win[:, m_st:]
    cost0[:] = np.einsum("ij,ij->i", e0_all, e0_all)
    block = max(1, _BLOCK_VALUES // (m_win * (n + 1)))
    w = np.empty((min(block, n_runs), m_win, n))
    a = np.empty((min(block, n_runs), m_win, n + 1))
    for j0 in range(0, n_runs, block):
        j1 = min(n_runs, j0 + block)
        wj, aj = w[: j1 - j0], a[: j1 - j0]
        psi.apply_rows(y_s[j0:j1], m_st, out=wj)
        b = e0_all[j0:j1].copy()
        has_p0 = np.any(p0[j0:j1] != 0.0, axis=1)
        if np.any(has_p0):
            b[has_p0] += (wj[has_p0] @ p0[j0:j1][has_p0][:, :, None])[:, :, 0]
        out[j0:j1] = r_factor(augmented_matrix(wj, b, hp, out=aj))
    return out, cost0, None


def _degenerate_rho0(label: str, rho0: np.ndarray, exc: Exception) -> str:
    """The message for a rho0 whose prediction filter cannot be factored."""
    nz = np.abs(rho0[rho0 != 0])
    span = f"|taps| from {nz.min():.3g} to {nz.max():.3g}" if nz.size else "all taps 0"
    return (
        f"{label}rho0: the prediction filter of these taps cannot be factored ({span}; the root finder "
        f"failed with {type(exc).__name__}): taps this small or this spread are numerically zero; give "
        "rho0 = 0 (no F_a in the run) or the taps of the design that was active"
    )


def _finite_by_prints(guard: _InputGuard, y: np.ndarray, m_ed: int) -> bool:
    """``y`` finite, judged by its blocks' fingerprints (from ``M_st`` to ``M_ed``), the
    samples before ``M_st`` and those after ``M_ed``; a fingerprint that overflowed on
    finite data gets the elementwise check."""
    if not (np.all(np.isfinite(guard.head[:, 1])) and all_finite(y[:, m_ed + 1 :])):
        return False
    return bool(np.all(np.isfinite(guard.prints[:, :, 1]))) or bool(np.isfinite(y[:, : m_ed + 1]).all())


def long_fir(psi: Basis, m_st: int, m_win: int) -> bool:
    """The long FIR path of :func:`_r_factors` applies (its result keeps views, not copies)."""
    return _LONG_FIR_FAST and m_win > BLOCK_ROWS and psi.kind == "fir" and m_st >= psi.size


#: Rows of one Fortran-order block of the long FIR path (fits the L2 cache with N ~ 7).
_FIR_BLOCK_ROWS = 4096
#: The long FIR path on (False: the general row-block path, the tests' reference).
_LONG_FIR_FAST = True


def _r_factor_fir_long(
    y_s: np.ndarray, r: np.ndarray, y0: np.ndarray, rho0: np.ndarray, m_st: int, hp: np.ndarray
) -> tuple[np.ndarray, float, np.ndarray]:
    """R factor of ``[W H_p, b]`` for a long window and the FIR basis, at the cost of the floor.

    ``W`` is never formed, nor ``W H_p`` row by row: with ``T = [d_0 .. d_{N-1}, e_0]``
    (``d_j = e_j - e_{j+1}``) the columns of ``W T`` are shifted copies of ``Delta y_S``
    and ``y_S`` itself, written block by block into one Fortran-order array and factored
    by LAPACK ``dgeqrf`` (the blocks' R factors stacked and factored again). The small
    factor of ``[W T, b]`` is then turned into that of ``[W H_p, b] = [W T (T^-1 H_p), b]``
    by one (N + 2)^2 product and QR. The null-space columns ``W Z`` come from the
    difference columns only (``T^-1 Z`` has no ``e_0`` part), so they keep the accuracy
    of forming ``W Z`` from the data (``docs/design.md``); ``rho`` equals the row-block
    path's to ~1e-12 (``tests/test_additive.py``). ``benchmarks/design_floor.py`` times it
    against the floor (one filter pass, shifted columns, blocked ``dgeqrf``). The third
    value is the blocks' fingerprints of ``r`` and ``y0`` (:class:`_InputGuard`), taken as
    the blocks are read.
    """
    import scipy.linalg

    n = hp.shape[0]
    m = r.size
    t_mat = np.zeros((n, n))
    for j in range(n - 1):
        t_mat[j, j], t_mat[j + 1, j] = 1.0, -1.0
    t_mat[0, n - 1] = 1.0
    c0 = np.linalg.solve(t_mat, rho0) if np.any(rho0) else None  # W rho0 = (W T) c0
    rows = _FIR_BLOCK_ROWS
    work = np.empty((rows, n + 1), order="F")
    delta = np.empty(rows + n)  # Delta y_S over the block and the N samples before it (in cache)
    # shifts[i, n - 2 - j] = delta[i + n - 2 - j]: the N difference columns in one assignment
    shifts = np.lib.stride_tricks.sliding_window_view(delta, n - 1)[:, ::-1]
    n_blocks = -(-(m - m_st) // rows)
    factors = np.empty((n_blocks, n + 1, n + 1))  # every block's R, factored at the end
    prints = np.empty((n_blocks, 2))
    geqrf = scipy.linalg.lapack.dgeqrf
    cost0 = 0.0
    tail = None  # a last block shorter than the factor: its rows join the stack as they are
    for k, t0 in enumerate(range(m_st, m, rows)):
        t1 = min(t0 + rows, m)
        h = t1 - t0
        a = work[:h]
        np.subtract(y_s[t0 - n + 2 : t1], y_s[t0 - n + 1 : t1 - 1], out=delta[: h + n - 2])
        a[:, : n - 1] = shifts[:h]  # column j: Delta y_S(t - j)
        a[:, n - 1] = y_s[t0:t1]
        e0 = a[:, n]
        rb, yb = r[t0:t1], y0[t0:t1]
        prints[k] = _block_fingerprint(rb), _block_fingerprint(yb)  # while the block is in cache
        np.subtract(rb, yb, out=e0)
        if c0 is not None:
            cost0 += float(e0 @ e0)
            e0 += a[:, :n] @ c0
        if h < n + 1:
            tail = a.copy()
        else:
            factors[k] = geqrf(a, overwrite_a=1)[0][: n + 1]
    factors[:, np.tri(n + 1, k=-1, dtype=bool)] = 0.0  # the Householder vectors below the R factors
    if tail is not None:
        factors[-1] = 0.0
        factors[-1, : tail.shape[0]] = tail
    stack = factors.reshape(n_blocks * (n + 1), n + 1)
    r_acc = np.triu(geqrf(stack, overwrite_a=1)[0][: n + 1]) if n_blocks > 1 else stack[: n + 1]
    if c0 is None:  # b = e_0: J(rho_0) is the norm of the factor's last column, as of [W T, b]'s
        cost0 = float(r_acc[:, n] @ r_acc[:, n])
    # [W T, b] -> [W H_p, b]: the small factor times diag(T^-1 H_p, 1), factored again
    small = np.empty((n + 1, n + 1))
    small[:, :n] = r_acc[:, :n] @ np.linalg.solve(t_mat, hp)
    small[:, n] = r_acc[:, n]
    return np.linalg.qr(small, mode="r"), cost0, prints


# --------------------------------------------------------------------------- inputs
def _as_runs(name: str, x: object) -> np.ndarray:
    """``x`` as a finite (runs, M) float array, or raise naming ``name[i]``."""
    if np.iscomplexobj(x):
        raise DDFFInputError(f"{name} must be real numbers, got complex values")
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DDFFInputError(f"{name} must be a 2-D array of numbers (runs x samples), got {type(x).__name__}") from exc
    if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise DDFFInputError(f"{name} must be 2-D (one row per run, one column per sample), got shape {arr.shape}")
    if not all_finite(arr):  # one sum, no temporary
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
    if len(runs) == n_runs:  # all runs (or the one run of a single design)
        return ""
    if len(runs) == 1:
        return f"{word} {runs[0]}: "
    shown = ", ".join(str(i) for i in runs[:5])
    more = f" (and {len(runs) - 5} more)" if len(runs) > 5 else ""
    return f"{word}s {shown}{more}: "


# --------------------------------------------------------------------------- joint designs
@dataclass(frozen=True, eq=False)
class LearningRun:
    """One run of a joint design (:func:`design_joint`): a move, its measurements, its window.

    Attributes
    ----------
    r, y_mot : array_like, shape (M,)
        Reference and measured motor position (the run starts at rest at t = 0).
    window : (int, int)
        ``(M_st, M_ed)`` of this move's cost (its condition's window).
    stroke_rad : float, optional
        The move's stroke ``s`` (the schedule's variable); default ``r[M_ed]``.
    y_mir, u, fa_input : array_like, optional
        Mirror position, command and F_a's input (``r'``) of the run: the mirror's error
        is then in the cost, ``u`` and ``fa_input`` serve the limits and the effort.
    rho0 : array_like, optional
        Parameters of the F_a active during the run (default zeros).
    weight : float
        Weight of this run's cost in the sum (default 1).
    """

    r: Any
    y_mot: Any
    window: tuple[int, int]
    stroke_rad: float | None = None
    y_mir: Any = None
    u: Any = None
    fa_input: Any = None
    rho0: Any = None
    weight: float = 1.0


@dataclass(frozen=True, eq=False)
class JointRunResult:
    """One run of a :class:`JointDesign`: its data, its prediction filter's outputs, its rho.

    Attributes
    ----------
    window : (int, int)
        ``(M_st, M_ed)`` of the run.
    stroke_rad : float
        Its stroke ``s``.
    r : ndarray
        Its reference over the record.
    rho0 : ndarray
        The parameters active during the run.
    rho : ndarray
        The parameters the design gives this run (``rho(s)`` with a schedule).
    signals : dict of str to (ndarray, ndarray)
        ``name -> (v_0, v_S)`` over the record (``"y_mot"``, and ``"y_mir"``, ``"u"`` when measured).
    weight : float
        The run's weight in the cost.
    fa_input : ndarray or None
        F_a's input over the record, when given.
    """

    window: tuple[int, int]
    stroke_rad: float
    r: np.ndarray
    rho0: np.ndarray
    rho: np.ndarray
    signals: dict[str, tuple[np.ndarray, np.ndarray]]
    weight: float
    fa_input: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class JointDesign:
    """Result of :func:`design_joint`: one F_a (fixed or scheduled on the stroke) for K runs.

    Attributes
    ----------
    basis : Basis
        ``Psi(z)``.
    dt : float
        Sample time in seconds.
    coefficients : ndarray, shape (J, N + 1)
        One row per schedule function (``J = 1``, the fixed ``rho``, without a schedule).
    schedule : StrokeSchedule or None
        ``rho(s)``; None for a fixed F_a.
    runs : list of JointRunResult
        Per run: window, stroke, the ``rho`` it gets, its signals ``(v_0, v_S)``.
    condition_number : float
        Of the stacked, column-equilibrated least-squares matrix solved.
    effort, feasible, active, violations
        As :class:`ConstrainedDesign`.
    """

    basis: Basis
    dt: float
    coefficients: np.ndarray
    schedule: Any
    runs: list[JointRunResult]
    condition_number: float
    effort: float = 0.0
    feasible: bool = True
    active: dict[str, int] = field(default_factory=dict)
    violations: dict[str, float] = field(default_factory=dict)

    @property
    def rho(self) -> np.ndarray:
        """The fixed F_a's parameters (a schedule has none: use :meth:`rho_at`)."""
        if self.schedule is not None:
            raise DDFFInputError("a scheduled F_a has no single rho: use rho_at(stroke_rad)")
        return self.coefficients[0]

    def rho_at(self, stroke_rad: float) -> np.ndarray:
        """``rho(s)`` for a move of stroke ``s`` (the fixed ``rho`` whatever ``s`` without a schedule).

        Parameters
        ----------
        stroke_rad : float
            The move's stroke (> 0), position unit.

        Returns
        -------
        ndarray, shape (N + 1,)
        """
        if self.schedule is None:
            return self.coefficients[0]
        return self.schedule.rho(stroke_rad)

    def tf(self, stroke_rad: float | None = None) -> DiscreteTF:
        """``F_a(z, rho(s))`` as a DiscreteTF.

        Parameters
        ----------
        stroke_rad : float, optional
            The move's stroke; needed with a schedule, ignored without.

        Returns
        -------
        DiscreteTF
        """
        if self.schedule is not None and stroke_rad is None:
            raise DDFFInputError("a scheduled F_a needs stroke_rad")
        rho = self.coefficients[0] if self.schedule is None else self.schedule.rho(stroke_rad)
        return self.basis.tf(rho, self.dt)

    def predict_signal(self, run: int, name: str = "y_mot", rho: object = None) -> np.ndarray:
        """Predicted ``name`` of run ``run`` over its whole record.

        Parameters
        ----------
        run : int
            Index of the run (order of :func:`design_joint`'s ``runs``).
        name : str
            ``"y_mot"``, ``"y_mir"`` or ``"u"`` (when measured).
        rho : array_like, optional
            Parameters to predict for (default: what the design gives this run).

        Returns
        -------
        ndarray
        """
        rr = self._run(run)
        v0, v_s = self._signal(rr, run, name)
        p = rr.rho if rho is None else _as_rho("rho", rho, self.basis.size)
        return v0 + self.basis.apply_rows(v_s, 0) @ (p - rr.rho0)

    def predicted_rms(self, run: int, name: str = "y_mot") -> float:
        """Predicted window RMS of ``Y_r - name`` of run ``run`` under the design.

        Parameters
        ----------
        run : int
            Index of the run.
        name : str
            ``"y_mot"`` or ``"y_mir"``.

        Returns
        -------
        float
        """
        return self._window_rms(run, self.predict_signal(run, name))

    def design(self, run: int) -> AdditiveFFDesign:
        """The joint design seen from run ``run``: its ``rho``, window, prediction (for FA.json).

        Parameters
        ----------
        run : int
            Index of the run.

        Returns
        -------
        AdditiveFFDesign or ConstrainedDesign
            A :class:`ConstrainedDesign` when the run measured more than ``y_mot``.
        """
        rr = self._run(run)
        m_st, m_ed = rr.window
        y0, ys = rr.signals["y_mot"]
        wmot = self.basis.apply_rows(ys[: m_ed + 1], m_st)
        e0 = rr.r[m_st : m_ed + 1] - y0[m_st : m_ed + 1]
        res = e0 - wmot @ (rr.rho - rr.rho0)
        common = {
            "rho": rr.rho,
            "rho0": rr.rho0,
            "basis": self.basis,
            "window": rr.window,
            "dt": self.dt,
            "r": np.array(rr.r[: m_ed + 1]),
            "y0": np.array(y0[: m_ed + 1]),
            "y_s": np.array(ys[: m_ed + 1]),
            "cost": float(res @ res),
            "cost0": float(e0 @ e0),
            "condition_number": self.condition_number,
            "condition_number_normal": float(condition_number_normal(np.linalg.qr(wmot, mode="r"))),
        }
        if set(rr.signals) == {"y_mot"} and rr.fa_input is None:
            return AdditiveFFDesign(**common)
        return ConstrainedDesign(
            **common,
            signals=rr.signals,
            weights={"motor": 1.0, **({"mirror": 1.0} if "y_mir" in rr.signals else {})},
            fa_input=rr.fa_input,
            effort=self.effort,
            feasible=self.feasible,
            active=self.active,
            violations=self.violations,
        )

    def measured_rms(self, run: int, name: str = "y_mot") -> float:
        """Window RMS of ``Y_r - name`` measured in run ``run`` (with its ``rho0``).

        Parameters
        ----------
        run : int
            Index of the run.
        name : str
            ``"y_mot"`` or ``"y_mir"``.

        Returns
        -------
        float
        """
        rr = self._run(run)
        return self._window_rms(run, self._signal(rr, run, name)[0])

    def _run(self, run: object) -> JointRunResult:
        """Run ``run`` (an index), or a DDFFInputError naming ``run``."""
        k = integer("run", run, minimum=0)
        if k >= len(self.runs):
            raise DDFFInputError(f"run must be in 0..{len(self.runs) - 1}, got {run}")
        return self.runs[k]

    @staticmethod
    def _signal(rr: JointRunResult, run: object, name: object) -> tuple[np.ndarray, np.ndarray]:
        """The prediction filter's outputs for signal ``name`` of run ``rr``, or a DDFFInputError."""
        if not isinstance(name, str) or name not in rr.signals:
            raise DDFFInputError(f"{name!r} was not measured in run {run} (known: {', '.join(rr.signals)})")
        return rr.signals[name]

    def _window_rms(self, run: int, v: np.ndarray) -> float:
        rr = self._run(run)
        return window_rms(rr.r - v[: rr.r.size], rr.window)


def design_joint(
    runs: Sequence[LearningRun],
    *,
    model: Any = None,
    model_delay_free: Any = None,
    controller: Any,
    order: int | None = None,
    basis: Any = None,
    schedule: Sequence[str] | None = None,
    stroke_ref_rad: float | None = None,
    weights: dict[str, float] | None = None,
    effort: float | str | None = None,
    limits: Any = None,
) -> JointDesign:
    """One F_a for K runs: ``rho`` minimising the weighted sum of their window costs.

    Every run's response is predicted exactly from its own data (its own prediction
    filter, with its own ``rho0``), and the runs' cost rows, effort rows and limits are
    stacked into one least-squares problem (with the safe design's limits, each run with
    its own window and margins: :func:`ddff.constrained.design_constrained_runs`). With
    ``schedule``, ``rho`` is a function of the stroke, ``rho(s) = sum_j phi_j(s)
    theta_j`` (:mod:`ddff.schedule`), and the ``theta_j`` are the unknowns: still linear,
    ``rho_k = (phi(s_k)^T kron I) theta``, the same exact prediction and solver. Each
    ``theta_j`` meets ``F_a(1) = 0``, so ``rho(s)`` does for every ``s``.

    Parameters
    ----------
    runs : sequence of LearningRun
        K >= 1 runs (a schedule of J functions needs J distinct strokes among them).
    model, model_delay_free, controller
        As :func:`design_additive_ff` (the paper's structure).
    order, basis
        As :func:`design_additive_ff`.
    schedule : sequence of str, optional
        Schedule functions (:data:`ddff.schedule.SCHEDULE_FUNCTIONS`), e.g. ``("1", "log")``;
        None: one fixed ``rho``.
    stroke_ref_rad : float, optional
        ``s_ref`` of the schedule; default the geometric mean of the runs' strokes.
    weights : dict of str to float, optional
        ``{"motor": w, "mirror": w}``: weight of each output (default 1 for the motor and
        for the mirror of every run that has ``y_mir``).
    effort : float, "auto" or None
        Effort weight on ``|u_aff|^2`` summed over the runs (needs every run's ``fa_input``).
    limits : DesignLimits, optional
        Applied to every run (``settle_from`` must be None: each run's band starts at its M_st).

    Returns
    -------
    JointDesign

    Raises
    ------
    DDFFInputError
        No run, bad signals or windows, a schedule with fewer distinct strokes than
        functions, bad weights.
    RankDeficientError
        The runs do not determine the unknowns.
    """
    from .constrained import DesignLimits, RunProblem, design_constrained_runs, estimate_noise_rms, warn_infeasible
    from .schedule import StrokeSchedule, basis_values, check_functions, reference_stroke

    if isinstance(runs, LearningRun) or not isinstance(runs, Sequence) or isinstance(runs, (str, bytes)):
        raise DDFFInputError(f"runs must be a non-empty sequence of ddff.LearningRun, got {type(runs).__name__}")
    runs = list(runs)
    if not runs or not all(isinstance(x, LearningRun) for x in runs):
        raise DDFFInputError("runs must be a non-empty sequence of ddff.LearningRun")
    predictor, c = _resolve_models(model, model_delay_free, controller)
    psi = _resolve_basis(basis, order, predictor.dt)
    n = psi.size
    if limits is not None and not isinstance(limits, DesignLimits):
        raise DDFFInputError(f"limits must be a ddff.DesignLimits, got {type(limits).__name__}")
    w_out = {"y_mot": 1.0, "y_mir": 1.0}
    if weights is not None:
        if not isinstance(weights, dict) or not set(weights) <= {"motor", "mirror"}:
            raise DDFFInputError(f"weights must be a dict with keys 'motor' and/or 'mirror', got {weights!r}")
        w_out = {_OUTPUT_ALIASES[k]: v for k, v in weights.items()}
        for k, v in w_out.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0.0):
                raise DDFFInputError(f"weights[{k!r}] must be a number >= 0, got {v!r}")
    prepared = []
    for i, run in enumerate(runs):
        lab = f"runs[{i}]: "
        try:
            r_arr = as_signal("r", run.r)
            y_arr = as_signal("y_mot", run.y_mot)
            if r_arr.size != y_arr.size:
                raise DDFFInputError(f"r and y_mot must have the same length, got {r_arr.size} and {y_arr.size}")
            win = _design_window(run.window, r_arr.size, n)
            check_learning_runs(r_arr[None, :], y_arr[None, :], win)
            sig = {"y_mot": y_arr}
            for name, val in (("y_mir", run.y_mir), ("u", run.u)):
                if val is not None:
                    sig[name] = as_signal(name, val)
            s_in = None if run.fa_input is None else as_signal("fa_input", run.fa_input)
            for name, v in [*sig.items(), ("fa_input", s_in)]:
                if v is not None and v.size != r_arr.size:
                    raise DDFFInputError(f"{name} must have {r_arr.size} samples (as r), got {v.size}")
            p0 = np.zeros(n) if run.rho0 is None else _as_rho("rho0", run.rho0, n)
            stroke = float(r_arr[win[1]]) if run.stroke_rad is None else finite_float("stroke_rad", run.stroke_rad)
            if not stroke > 0.0:
                raise DDFFInputError(f"stroke_rad must be > 0, got {stroke!r}")
            wr = run.weight
            if isinstance(wr, bool) or not isinstance(wr, (int, float)) or not (math.isfinite(wr) and wr > 0.0):
                raise DDFFInputError(f"weight must be a number > 0, got {wr!r}")
        except DDFFInputError as exc:
            raise DDFFInputError(lab + str(exc)) from exc
        fa0 = psi.tf(p0, predictor.dt) if np.any(p0) else None
        filt = _filter_for(predictor, c, fa0, label=lab)
        names = list(sig)
        stack_s = apply_prediction_filter(filt, np.vstack([sig[k] for k in names]), r_arr.size - 1)
        signals = {k: (sig[k], stack_s[j]) for j, k in enumerate(names)}
        prepared.append((r_arr, y_arr, win, stroke, p0, float(wr), signals, s_in, filt))
    strokes = [p[3] for p in prepared]
    sched = None
    blocks = 1
    if schedule is not None:
        funcs = check_functions(schedule)
        s_ref = (
            reference_stroke(strokes) if stroke_ref_rad is None else positive_float("stroke_ref_rad", stroke_ref_rad)
        )
        distinct = len({round(math.log(s), 9) for s in strokes})
        if distinct < len(funcs):
            raise DDFFInputError(
                f"schedule {list(funcs)} has {len(funcs)} functions: it needs runs of at least {len(funcs)} distinct "
                f"strokes, got {distinct}"
            )
        blocks = len(funcs)
    problems = []
    for r_arr, y_arr, win, stroke, p0, wr, signals, s_in, _ in prepared:
        outs = {k: (wr * w_out[k], *signals[k]) for k in ("y_mot", "y_mir") if k in signals and w_out.get(k, 0.0) > 0}
        if not outs:
            raise DDFFInputError("weights: at least one measured output needs a weight > 0")
        mapping = None
        if schedule is not None:
            phi = basis_values(funcs, stroke, s_ref)
            mapping = np.kron(phi[None, :], np.eye(n))
        band_on = limits is not None and limits.band is not None
        problems.append(
            RunProblem(
                win,
                r_arr,
                outs,
                p0,
                u=signals.get("u"),
                fa_input=s_in,
                noise_rms=estimate_noise_rms(y_arr, win[0]) if band_on else None,
                u_noise_rms=estimate_noise_rms(signals["u"][0], win[0]) if "u" in signals else None,
                mapping=mapping,
            )
        )
    sol = design_constrained_runs(psi, problems, blocks=blocks, effort=effort, limits=limits, dt=predictor.dt)
    warn_infeasible(sol)
    coef = sol.rho.reshape(blocks, n)
    if schedule is not None:
        sched = StrokeSchedule(funcs, s_ref, coef)
    results = []
    for r_arr, _y, win, stroke, p0, wr, signals, _s, filt in prepared:
        rho_k = coef[0] if sched is None else sched.rho(stroke)
        if _nonminimum_phase(filt):
            warn_end_effect(filt, signals["y_mot"][0], psi, rho_k - p0, win, np.array([r_arr[win[1]]]))
        results.append(JointRunResult(win, stroke, r_arr, p0, rho_k, signals, wr, _s))
    return JointDesign(
        basis=psi,
        dt=predictor.dt,
        coefficients=coef,
        schedule=sched,
        runs=results,
        condition_number=sol.condition_number,
        effort=sol.effort,
        feasible=sol.feasible,
        active=sol.active,
        violations=sol.violations,
    )


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
