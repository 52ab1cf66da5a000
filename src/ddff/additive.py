"""Data-driven design of the additive feedforward F_a(z, rho), paper Sect. III.

From one closed-loop run with ``F_a(rho_0)`` active, the motor response under any
other ``rho`` is predicted exactly (for a linear plant) without a plant model:

``y_hat(rho) = y_0 + Q (rho - rho_0)``,  ``Q = [Psi_0 y_S ... Psi_N y_S]`` (eq. (11)),
``y_S = P~' (I + C P~ + F_a(rho_0) P~')^{-1} y_0`` (eq. (10), generalised to rho_0 != 0).

``rho*`` minimises ``J = sum_{t=M_st}^{M_ed} (r(t) - y_hat(t, rho))^2`` (eqs. (3), (12))
subject to ``F_a(1, rho) = 0`` (eq. (14)). The paper solves this by Lagrange
multipliers, eqs. (16)-(20); the normal matrix ``W^T W`` of that form has a condition
number near 1e15 at N = 7, so here the constraint is eliminated with an orthonormal
null-space basis Z (``rho = Z theta``) and ``theta`` comes from a column-equilibrated
least-squares solve of ``W Z theta = b`` through one thin QR (``ddff._lstsq``), which
squares nothing.

``y_S`` is computed by filtering ``y_0`` once through a single rational filter whose
coefficients come from the models (O(M) time and memory); no (M+1)x(M+1) lifted
matrix is ever formed. Building that filter (exact polynomial expansion, 40-digit
roots) depends only on the models, the controller and ``rho_0``, so it is cached.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import signal

from ._checks import as_signal, integer
from ._lstsq import RANK_TOL, condition_number_normal, solve_constrained
from .basis import Basis, as_basis
from .errors import DDFFInputError, PredictionAccuracyWarning, RankDeficientError, UnstableLoopError
from .systems import DelayedSystem, DiscreteTF, as_discrete_tf, check_same_dt, exact_rational, split_dead_time

__all__ = [
    "AdditiveFFDesign",
    "PredictionAccuracyWarning",
    "apply_prediction_filter",
    "design_additive_ff",
    "prediction_filter",
    "RANK_TOL",
]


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
    q : ndarray, shape (M_ed+1, N+1)
        ``Q`` of eq. (11).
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
    """

    rho: np.ndarray
    rho0: np.ndarray
    basis: Basis
    window: tuple[int, int]
    dt: float
    r: np.ndarray
    y0: np.ndarray
    y_s: np.ndarray
    q: np.ndarray
    cost: float
    cost0: float
    condition_number: float
    condition_number_normal: float

    # ------------------------------------------------------------------ prediction
    def predict(self, rho: object = None) -> np.ndarray:
        """Predicted motor position ``y_hat(rho)`` over t = 0..M_ed, eq. (11).

        Parameters
        ----------
        rho : array_like, optional
            Parameters in the design's basis; default the optimum ``rho*``.
        """
        p = self.rho if rho is None else _as_rho("rho", rho, self.basis.size)
        return self.y0 + self.q @ (p - self.rho0)

    def predicted_error(self, rho: object = None) -> np.ndarray:
        """``r - y_hat(rho)`` over t = 0..M_ed (the paper's Fig. 11)."""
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
    @property
    def filter(self) -> DiscreteTF:
        """``F_a(z, rho*)`` as a transfer function."""
        return self.basis.filter(self.rho, self.dt)

    @property
    def fir_coefficients(self) -> np.ndarray | None:
        """Equivalent FIR taps of ``F_a(z, rho*)`` when the basis spans FIR, else None."""
        t = self.basis.fir_map
        return None if t is None else t @ self.rho

    def u_aff(self, r_prime: object) -> np.ndarray:
        """Additive FF input ``u_aff = F_a(z, rho*) r'`` for a delay-free reference."""
        return self.filter.filter(r_prime, name="r_prime")

    def to_control(self) -> Any:
        """``F_a(z, rho*)`` as a :class:`control.TransferFunction`."""
        return self.filter.to_control()

    def __str__(self) -> str:
        taps = self.fir_coefficients
        lines = [
            f"additive FF design ({self.basis.kind} basis, N = {self.basis.order}, "
            f"window {self.window[0]}..{self.window[1]}, dt = {self.dt * 1e6:g} us)",
            f"  window RMS: measured {self.measured_rms * 1e6:.3f} urad -> predicted "
            f"{self.predicted_rms * 1e6:.3f} urad",
            f"  condition number {self.condition_number:.3g} (paper's normal matrix "
            f"{self.condition_number_normal:.3g})",
            f"  rho = {np.array2string(self.rho, precision=6)}",
        ]
        if taps is not None and self.basis.kind != "fir":
            lines.append(f"  FIR taps = {np.array2string(taps, precision=6)}")
        return "\n".join(lines)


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
        delayed = split_dead_time(full, free)
    c = as_discrete_tf(controller, name=n_ctrl)
    check_same_dt((n_model, delayed.dt), (n_ctrl, c.dt))
    return delayed, c


def prediction_filter(
    model: DelayedSystem, controller: DiscreteTF, fa0: DiscreteTF | None = None
) -> DiscreteTF:
    """The filter ``y_0 -> y_S = P~' (I + C P~ + F_a(rho_0) P~')^{-1} y_0`` of eq. (10).

    With ``P~' = B_n/A_n``, dead time ``B_d/A_d``, ``C = B_c/A_c``, ``F_a = B_f/A_f``::

        y_S / y_0 = B_n A_c A_d A_f / (A_c A_n A_d A_f + B_c B_n B_d A_f + B_f B_n A_c A_d)

    ``A_n`` (with the rigid-body double pole at z = 1) cancels symbolically, so the
    filter is as stable as the loop itself. The products are expanded exactly and the
    poles found to 40 digits (:func:`ddff.systems.exact_rational`). That costs tens of
    milliseconds and depends only on the coefficients, so results are cached (keyed on
    the coefficient bytes; the returned filter is immutable and may be shared).

    Raises
    ------
    UnstableLoopError
        If the nominal loop ``1 + C P~`` or, with ``rho_0 != 0``, the operator
        ``I + C P~ + F_a(rho_0) P~'`` that the prediction inverts, is unstable.
    """
    parts = [model.delay_free, model.dead_time, controller] + ([] if fa0 is None else [fa0])
    key = (model.dt,) + tuple(c.tobytes() for tf in parts for c in (tf.num, tf.den))
    return _prediction_filter_cached(key)


@functools.lru_cache(maxsize=128)
def _prediction_filter_cached(key: tuple) -> DiscreteTF:
    dt, coeffs = key[0], [np.frombuffer(c, dtype=float) for c in key[1:]]
    bn, an, bd, ad, bc, ac = coeffs[:6]
    nominal = [[ac, an, ad], [bc, bn, bd]]
    if len(coeffs) == 6:
        out = exact_rational([[bn, ac, ad]], nominal, dt)
        _check_stable(out, "the nominal loop 1 + C P~ (controller with model)")
        return out
    bf, af = coeffs[6:]
    _check_stable(exact_rational([[np.ones(1)]], nominal, dt), "the nominal loop 1 + C P~ (controller with model)")
    out = exact_rational([[bn, ac, ad, af]], [[ac, an, ad, af], [bc, bn, bd, af], [bf, bn, ac, ad]], dt)
    p = out.poles()
    if p.size and np.min(np.abs(np.abs(p) - 1.0)) < _UNIT_CIRCLE_GAP:
        raise UnstableLoopError(
            "I + C P~ + F_a(rho0) P~' (the operator the prediction inverts for rho0) has a zero on "
            f"the unit circle (|z| = {np.abs(p)[np.argmin(np.abs(np.abs(p) - 1.0))]:.9f}); "
            "the prediction is not defined for this rho0"
        )
    return out


#: Poles closer than this to |z| = 1 make the inversion of eq. (10) ill-posed.
_UNIT_CIRCLE_GAP = 1e-6
#: Largest acceptable end effect of the anti-causal part (see apply_prediction_filter).
_TAIL_TOL = 1e-6


def apply_prediction_filter(filt: DiscreteTF, y0: np.ndarray, m_ed: int) -> np.ndarray:
    """``y_S`` over t = 0..M_ed: causal for stable poles, anti-causal for unstable ones.

    With ``rho0 != 0`` the operator ``I + C P~ + F_a(rho0) P~'`` can be non-minimum
    phase; its causal inverse then grows without bound and amplifies rounding and
    noise. The bounded (two-sided) inverse is the same signal for data that start at
    rest and end settled, so poles outside the unit circle are run backwards in time
    from the end of the record, started in steady state for its last value. Its
    error at M_ed is about ``|p|^-(len(y0) - 1 - M_ed)`` times how far the record's
    tail is from constant; a :class:`PredictionAccuracyWarning` says when that
    exceeds 1e-6.

    ``y0`` may be 2-D (one run per row, filtered along the last axis).
    """
    y_s, message = _prediction(filt, np.asarray(y0, dtype=float), m_ed)
    if message:
        warnings.warn(message, PredictionAccuracyWarning, stacklevel=2)
    return y_s


def _prediction(filt: DiscreteTF, y0: np.ndarray, m_ed: int) -> tuple[np.ndarray, str | None]:
    """``(y_S, warning message or None)``; see :func:`apply_prediction_filter`."""
    poles = filt.poles()
    outside = poles[np.abs(poles) > 1.0]
    if outside.size == 0:
        return _causal(filt, y0[..., : m_ed + 1]), None  # causal: later samples do not matter
    tail = y0.shape[-1] - 1 - m_ed
    decay = float(np.min(np.abs(outside)) ** (-tail))
    message = None
    if decay > _TAIL_TOL:
        need = int(np.ceil(np.log(1.0 / _TAIL_TOL) / np.log(np.min(np.abs(outside)))))
        message = (
            f"rho0 makes the prediction operator non-minimum phase (zero radius "
            f"{np.min(np.abs(outside)):.4f}); the {tail} samples recorded after M_ed leave an end "
            f"effect of {decay:.1e}: record at least {need} samples after M_ed"
        )
    inside = poles[np.abs(poles) < 1.0]
    d = filt.delay_samples
    b = filt.num[d:]
    zeros = filt.zeros()
    # anti-causal part 1 / prod(1 - p z^-1) over the poles outside the unit circle
    du = np.real(np.poly(outside))  # coefficients of prod(1 - p z^-1) in z^-1
    num_rev = np.r_[np.zeros(du.size - 1), 1.0]
    den_rev = du[::-1]
    x = y0[..., ::-1]
    zi = signal.lfilter_zi(num_rev, den_rev) * x[..., :1]
    v = signal.lfilter(num_rev, den_rev, x, axis=-1, zi=zi)[0][..., ::-1]
    # causal part: the zeros and the stable poles; zpk2sos realises
    # k prod(1 - z_i z^-1) / prod(1 - p_i z^-1) whatever the degrees
    gain = b[0] / filt.den[0]
    sos = signal.zpk2sos(zeros, inside, gain)
    y = signal.sosfilt(sos, v, axis=-1)
    if d:
        y = np.concatenate([np.zeros(y.shape[:-1] + (d,)), y[..., : y.shape[-1] - d]], axis=-1)
    return y[..., : m_ed + 1], message


def _causal(filt: DiscreteTF, x: np.ndarray) -> np.ndarray:
    """``filt`` applied along the last axis, exactly as :meth:`DiscreteTF.filter` per row."""
    if x.ndim == 1:
        return filt._filter_unchecked(x)
    if filt.is_fir or filt.order <= 2 or not filt.is_stable():
        return np.stack([filt._filter_unchecked(row) for row in x.reshape(-1, x.shape[-1])]).reshape(x.shape)
    d = filt.delay_samples
    y = signal.sosfilt(filt._sos(), x[..., : x.shape[-1] - d] if d else x, axis=-1)
    return np.concatenate([np.zeros(x.shape[:-1] + (d,)), y], axis=-1) if d else y


def _check_stable(sys: DiscreteTF, what: str) -> None:
    p = sys.poles()
    rad = float(np.max(np.abs(p))) if p.size else 0.0
    if not rad < 1.0:
        raise UnstableLoopError(
            f"{what} is unstable: largest closed-loop pole radius {rad:.6f} >= 1; "
            "check controller, model and their sample time"
        )


def _window(window: object, n_samples: int, n_params: int) -> tuple[int, int]:
    try:
        m_st, m_ed = window  # type: ignore[misc]
    except (TypeError, ValueError) as exc:
        raise DDFFInputError(f"window must be a pair (M_st, M_ed) of sample indices, got {window!r}") from exc
    m_st = integer("window[0] (M_st)", m_st, minimum=0)
    m_ed = integer("window[1] (M_ed)", m_ed, minimum=0)
    if m_st >= m_ed:
        raise DDFFInputError(f"window must have M_st < M_ed, got M_st={m_st}, M_ed={m_ed}")
    if m_ed > n_samples - 1:
        raise DDFFInputError(
            f"window M_ed={m_ed} is outside the data: r and y_mot have {n_samples} samples "
            f"(t = 0..{n_samples - 1})"
        )
    if m_ed - m_st + 1 < n_params:
        raise DDFFInputError(
            f"window {m_st}..{m_ed} has {m_ed - m_st + 1} samples, fewer than the N+1 = {n_params} "
            "parameters; lengthen the window or lower the order"
        )
    return m_st, m_ed


def _check_rank(zero_column: bool, cond: float, where: str = "") -> None:
    """Raise :class:`RankDeficientError` (``where`` prefixes the message, e.g. a run)."""
    if zero_column:
        raise RankDeficientError(
            f"{where}the least-squares problem is rank deficient: a basis function has zero response "
            "to y_S over the window (y_mot identically zero, or a basis filter with no output)"
        )
    if not cond < RANK_TOL:
        raise RankDeficientError(
            f"{where}the least-squares problem is rank deficient (condition number {cond:.3g} >= {RANK_TOL:g}): "
            "the data do not determine rho; use basis='difference', a lower order or a longer window"
        )


def design_additive_ff(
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
    order : int
        N, the order of the FIR basis (eq. (21)); ``N + 1`` parameters.
    basis : None, "fir", "difference", Basis or list of discrete LTI filters
        ``Psi(z)``. None or "fir": eq. (21). "difference": ``(1 - z^-1)^i``, same span,
        better conditioned. A list: user filters (``order`` is then ``len - 1``).
    rho0 : array_like, optional
        Parameters of ``F_a`` active during the learning run (default zeros).

    Returns
    -------
    AdditiveFFDesign
        ``.rho``, ``.predict(rho)``, ``.cost``, ``.condition_number``, ``.u_aff(r')``.

    Raises
    ------
    DDFFInputError
        Non-finite data, length mismatch, bad window, bad rho0 (all subclass ValueError).
    SampleTimeError
        Model, model_delay_free, controller and basis do not share one discrete dt.
    UnstableLoopError
        The nominal loop (C with P~) is unstable.
    RankDeficientError
        The data do not determine rho (e.g. y_mot identically zero).

    Notes
    -----
    Implements eqs. (2)-(21) with the corrected eq. (20) of NOTES.md; the constrained
    problem is solved in null-space form instead of via ``(W^T W)^{-1}``.

    Examples
    --------
    See ``examples/design_from_run.py`` for a complete run on the digital twin.
    """
    r_arr = as_signal("r", r)
    y_arr = as_signal("y_mot", y_mot)
    if r_arr.size != y_arr.size:
        raise DDFFInputError(f"r and y_mot must have the same length, got {r_arr.size} and {y_arr.size}")
    delayed, c = _resolve_models(model, model_delay_free, controller)
    if isinstance(basis, (list, tuple)) and order not in (7, len(basis) - 1):
        raise DDFFInputError(f"order={order} disagrees with the {len(basis)} basis filters given")
    psi = as_basis(basis, integer("order", order, minimum=0), delayed.dt)
    m_st, m_ed = _window(window, r_arr.size, psi.size)
    p0 = np.zeros(psi.size) if rho0 is None else _as_rho("rho0", rho0, psi.size)

    fa0 = psi.filter(p0, delayed.dt) if np.any(p0) else None
    y_s, message = _prediction(prediction_filter(delayed, c, fa0), y_arr, m_ed)
    if message:
        warnings.warn(message, PredictionAccuracyWarning, stacklevel=2)
    r_arr, y_arr = r_arr[: m_ed + 1], y_arr[: m_ed + 1]
    q = psi.apply(y_s)

    w = q[m_st:]
    e0 = r_arr[m_st:] - y_arr[m_st:]
    b = e0 + w @ p0 if fa0 is not None else e0
    rho, cond, zero_column, r_w = solve_constrained(w, b, psi.dc_gains())
    _check_rank(bool(zero_column), float(cond))
    resid = e0 - w @ (rho - p0)
    return AdditiveFFDesign(
        rho=rho,
        rho0=p0,
        basis=psi,
        window=(m_st, m_ed),
        dt=delayed.dt,
        r=r_arr,
        y0=y_arr,
        y_s=y_s,
        q=q,
        cost=float(resid @ resid),
        cost0=float(e0 @ e0),
        condition_number=float(cond),
        condition_number_normal=float(condition_number_normal(r_w)),
    )
