"""The safe design: every measured output and the command predicted, effort, limits, guarded steps.

The prediction of eq. (11) is not special to the motor position. In the loop
``u = C (r - y_mot) + u_ff + F_a s`` every signal ``v`` of the loop that is an LTI function
of the commands -- the motor and mirror positions, the plant input ``u`` -- is
``v = H_v S (C G_r + G_u + F_a G_s) x`` for its own ``H_v`` (``P_mot``, ``P_mir``, ``1``), and
all SISO operators commute, so the same prediction filter turns its measurement into
``v_S = H_v S s`` and ``v_hat(rho) = v_0 + [Psi_i v_S] (rho - rho_0)`` exactly
(``docs/design.md``, "Every output and the command"). ``u_aff = F_a(rho) s`` needs no
prediction at all: it is the filter applied to a known signal.

:func:`design_constrained` minimises ::

    sum_o w_o |Y_r - y_hat_o(rho)|^2 over the window  +  lambda |u_aff(rho)|^2 over the record

subject to ``sum rho = 0`` and, as chosen (:class:`DesignLimits`), ``|u_hat| <= u_limit``
and ``|u_hat_k - u_hat_{k-1}| <= slew_limit dt`` over the whole record and
``|Y_r - y_hat_o| <= band`` from the target time to ``M_ed`` (settling as a constraint),
each limit with a margin kept for the prediction's miss. The least-squares part is
factored once (QR of the stacked, column-equilibrated matrix, null-space form); in
``v = R (theta - theta_LS)`` the problem is ``min |v|^2`` subject to the transformed
limits, a projection solved by DAQP (a dense dual active-set QP solver:
``benchmarks/README.md`` has the comparison with Clarabel and OSQP). Without an active
limit ``v = 0`` is returned without calling the solver: the result *is* the least
squares optimum.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._checks import (
    EPS,
    ROUNDOFF,
    as_signal,
    checked_api,
    finite_float,
    nonnegative_float,
    positive_float,
    side,
    warn,
)
from ._lstsq import rank_deficient, reflector
from .basis import Basis
from .errors import DDFFInputError, DDFFWarning, RankDeficientError
from .metrics import outside_band

__all__ = [
    "DesignLimits",
    "EffortCurve",
    "design_constrained",
    "design_constrained_runs",
    "RunProblem",
    "AUTO_EFFORT_RMS_INCREASE",
    "CONSTRAINT_MARGIN",
    "U_MARGIN",
    "NOISE_MARGIN_SIGMAS",
    "estimate_noise_rms",
]

#: ``effort="auto"``: the largest effort weight whose predicted window RMS (weighted over
#: the outputs) is at most this much above the least-squares optimum's.
AUTO_EFFORT_RMS_INCREASE = 0.10
#: Default fraction of each limit (command, slew, band) kept in reserve for the miss of
#: the prediction (noise, friction, the unmodelled): the design aims at 90 % of it.
CONSTRAINT_MARGIN = 0.10
#: The band's margin is at least this many times the measurement noise's RMS: the
#: prediction carries the learning run's noise, the validation run its own.
NOISE_MARGIN_SIGMAS = 3.0
#: Default fraction of the command and slew limits kept for the prediction's miss.
U_MARGIN = 0.01
#: Effort weights tried by ``effort="auto"``, relative to the scale of the data.
_EFFORT_GRID = np.logspace(-10.0, 2.0, 49)


@dataclass(frozen=True)
class DesignLimits:
    """Hard limits of the safe design, in the axis' units.

    Parameters
    ----------
    u_limit : float or None
        ``|u_hat_k| <= u_limit`` for every sample of the record (the amplifier's
        limit, command unit); needs the measured command ``u``. None: no limit.
    u_aff_limit : float or None
        ``|u_aff_k| <= u_aff_limit``: the authority of the additive feedforward (command
        unit). Exact (``u_aff`` is F_a on a known signal), so without margin; needs
        ``fa_input``.
    slew_limit : float or None
        ``|u_hat_k - u_hat_{k-1}| <= slew_limit * dt`` (command unit per second).
    band : float or None
        Settling as a constraint: ``|Y_r - y_hat_o,k| <= band`` for every output in the
        cost, from ``settle_from`` to ``M_ed`` (position unit).
    settle_from : int or None
        First sample of the settling constraint (default ``M_st``, the target time).
    margin : float
        Fraction of the band kept for the prediction's miss (default
        :data:`CONSTRAINT_MARGIN`): the design aims at ``(1 - margin)`` of it, or less
        when the run is noisy (:data:`NOISE_MARGIN_SIGMAS` times the noise, estimated
        from the run by :func:`estimate_noise_rms`).
    u_margin : float
        The same for ``u_limit`` and ``slew_limit`` (default :data:`U_MARGIN`): smaller,
        because the model feedforward alone may already use most of the range.
    """

    u_limit: float | None = None
    u_aff_limit: float | None = None
    slew_limit: float | None = None
    band: float | None = None
    settle_from: int | None = None
    margin: float = CONSTRAINT_MARGIN
    u_margin: float = U_MARGIN

    def __post_init__(self) -> None:
        for name in ("u_limit", "u_aff_limit", "slew_limit", "band"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, positive_float(name, v))
        if self.settle_from is not None and (
            isinstance(self.settle_from, bool) or not isinstance(self.settle_from, (int, np.integer))
        ):
            raise DDFFInputError(f"settle_from must be a sample index (int) or None, got {self.settle_from!r}")
        for name in ("margin", "u_margin"):
            m = nonnegative_float(name, getattr(self, name))
            if not m < 1.0:
                raise DDFFInputError(f"{name} must be in [0, 1), got {m!r}")
            object.__setattr__(self, name, m)

    @property
    def any(self) -> bool:
        """True when at least one limit is set."""
        return any(v is not None for v in (self.u_limit, self.u_aff_limit, self.slew_limit, self.band))


@dataclass(frozen=True, eq=False)
class EffortCurve:
    """The trade-off ``effort="auto"`` chose from: one entry per effort weight tried.

    Attributes
    ----------
    weight : ndarray
        The effort weights ``lambda`` (position unit^2 per command unit^2).
    rms : ndarray
        Predicted weighted window RMS of the outputs (position unit).
    peak_u_aff : ndarray
        Peak ``|u_aff|`` over the record (command unit).
    chosen : int
        Index of the weight chosen.
    """

    weight: np.ndarray
    rms: np.ndarray
    peak_u_aff: np.ndarray
    chosen: int


@dataclass(frozen=True, eq=False)
class Solution:
    """What :func:`design_constrained` returns to the design (private fields, documented)."""

    rho: np.ndarray
    rho_ls: np.ndarray
    effort: float
    curve: EffortCurve | None
    condition_number: float
    feasible: bool
    active: dict[str, int] = field(default_factory=dict)
    violations: dict[str, float] = field(default_factory=dict)
    step: float = 1.0


def _rows(psi: Basis, v: np.ndarray) -> np.ndarray:
    return psi.apply_rows(v, 0)


def design_constrained(
    psi: Basis,
    window: tuple[int, int],
    r: np.ndarray,
    outputs: dict[str, tuple[float, np.ndarray, np.ndarray]],
    rho0: np.ndarray,
    *,
    u: tuple[np.ndarray, np.ndarray] | None = None,
    fa_input: np.ndarray | None = None,
    effort: float | str | None = None,
    limits: DesignLimits | None = None,
    rho0_miss_rms: float | None = None,
    dt: float = 1.0,
    noise_rms: float | None = None,
    u_noise_rms: float | None = None,
) -> Solution:
    """Solve the safe design from the predicted signals (see the module docstring).

    Parameters
    ----------
    psi : Basis
        The basis of F_a.
    window : (int, int)
        ``(M_st, M_ed)``.
    r : ndarray, shape (M,)
        The reference: the target of every output.
    outputs : dict of str to (weight, v0, v_S)
        Each output in the cost: its weight, its measurement and its ``v_S`` (shape (M,)).
    rho0 : ndarray
        Parameters active during the run.
    u : (u0, u_S) or None
        The measured command and its ``u_S`` (needed by ``u_limit`` and ``slew_limit``).
    fa_input : ndarray or None
        F_a's input signal over the record (needed by the effort term).
    effort : float, "auto" or None
        Weight ``lambda`` of ``|u_aff|^2`` (None or 0: none).
    limits : DesignLimits or None
        The hard limits.
    rho0_miss_rms : float or None
        RMS over the window of the last prediction's measured miss (guarded iteration).
    dt : float
        Sample time in seconds (the slew limit is per second).
    noise_rms : float or None
        RMS of the measurement noise (position unit): the band's margin is at least
        :data:`NOISE_MARGIN_SIGMAS` times it.
    u_noise_rms : float or None
        RMS of the noise on the command (the controller's answer to measurement noise):
        the command limit's margin is at least :data:`NOISE_MARGIN_SIGMAS` times it.

    Returns
    -------
    Solution
    """
    run = RunProblem(window, r, outputs, rho0, u=u, fa_input=fa_input, noise_rms=noise_rms, u_noise_rms=u_noise_rms)
    return design_constrained_runs(
        psi, [run], effort=effort, limits=limits, rho0_miss_rms=rho0_miss_rms, dt=dt
    )


@dataclass(frozen=True, eq=False)
class RunProblem:
    """One run's part of a (joint) safe design: its signals and how its ``rho`` depends on the unknowns.

    Attributes
    ----------
    window : (int, int)
        ``(M_st, M_ed)`` of this run.
    r : ndarray, shape (M,)
        Its reference.
    outputs : dict of str to (weight, v0, v_S)
        Its outputs in the cost (weights include the run's own weight).
    rho0 : ndarray, shape (N + 1,)
        Parameters active during the run.
    u : (u0, u_S) or None
        Its measured command and ``u_S``.
    fa_input : ndarray or None
        F_a's input signal over its record.
    noise_rms, u_noise_rms : float or None
        Its measurement noise and command noise (the margins of the band and the command limit).
    mapping : ndarray, shape (N + 1, B (N + 1)), or None
        ``rho_run = mapping @ x`` for the unknowns ``x`` (B blocks of N + 1: one per
        schedule function); None: ``rho_run = x`` (one block).
    """

    window: tuple[int, int]
    r: np.ndarray
    outputs: dict[str, tuple[float, np.ndarray, np.ndarray]]
    rho0: np.ndarray
    u: tuple[np.ndarray, np.ndarray] | None = None
    fa_input: np.ndarray | None = None
    noise_rms: float | None = None
    u_noise_rms: float | None = None
    mapping: np.ndarray | None = None


def design_constrained_runs(
    psi: Basis,
    runs: list[RunProblem],
    *,
    blocks: int = 1,
    effort: float | str | None = None,
    limits: DesignLimits | None = None,
    rho0_miss_rms: float | None = None,
    dt: float = 1.0,
) -> Solution:
    """The safe design of one or several runs: every run's rows stacked, one least squares, one QP.

    The unknowns are ``x``, ``blocks`` vectors of N + 1 (one per schedule function;
    one for a fixed F_a), each with ``F_a(1) = 0`` (the null space of the basis' DC
    gains, block by block); run ``k`` sees ``rho_k = mapping_k x``. Its cost rows, its
    effort rows and its limits (each with its own window, noise margins and ``M_st``
    as the start of the band) join the stack. ``rho0_miss_rms`` (the guarded step)
    needs a single run and one block.

    Parameters
    ----------
    psi : Basis
        The basis of F_a.
    runs : list of RunProblem
        The runs, each with its signals and its map from ``x`` to its ``rho``.
    blocks : int
        Number ``B`` of parameter vectors in ``x`` (1: a fixed F_a).
    effort : float, "auto" or None
        As :func:`design_constrained` (its rows summed over the runs).
    limits : DesignLimits or None
        Applied to every run.
    rho0_miss_rms : float or None
        The guarded step (one run, one block only).
    dt : float
        Sample time in seconds.

    Returns
    -------
    Solution
        With ``rho`` = ``x`` (``B (N + 1)`` values).
    """
    limits = limits or DesignLimits()
    n = psi.size
    g = psi.dc_gains()
    hp, k = reflector(g)
    z1 = hp[:, :k]
    z = z1 if blocks == 1 else np.kron(np.eye(blocks), z1)
    if rho0_miss_rms is not None and (len(runs) != 1 or blocks != 1):
        raise DDFFInputError("rho0_miss_rms (the guarded step) needs a single run and a fixed F_a")
    if len(runs) > 1 and limits.settle_from is not None:
        raise DDFFInputError("settle_from is one sample index: with several runs the band starts at each one's M_st")

    def to_x(rows: np.ndarray, run: RunProblem) -> np.ndarray:
        return rows if run.mapping is None else rows @ run.mapping

    # the least-squares rows of the outputs, b - A theta
    blocks_a, blocks_b, blocks_s = [], [], []
    q_full: list[dict[str, np.ndarray]] = []
    has_s = all(run.fa_input is not None for run in runs)
    for run in runs:
        m_st, m_ed = run.window
        qf: dict[str, np.ndarray] = {}
        for name, (w, v0, v_s) in run.outputs.items():
            q = _rows(psi, v_s)
            qf[name] = q
            e0 = run.r - v0
            b = e0 + q @ run.rho0
            sw = math.sqrt(w)
            blocks_a.append(sw * (to_x(q[m_st : m_ed + 1], run) @ z))
            blocks_b.append(sw * b[m_st : m_ed + 1])
        q_full.append(qf)
        if has_s:
            blocks_s.append(to_x(_rows(psi, run.fa_input), run) @ z)
    a_out = np.vstack(blocks_a)
    b_out = np.concatenate(blocks_b)
    s_rows = np.vstack(blocks_s) if has_s else None
    if effort == "auto" and s_rows is None:
        raise DDFFInputError("effort='auto' needs F_a's input signal (fa_input=: r' in the paper's structure)")
    if effort not in (None, 0, 0.0) and s_rows is None:
        raise DDFFInputError("effort needs F_a's input signal (fa_input=: r' in the paper's structure)")

    def solve_ls(lam: float) -> tuple[np.ndarray, float]:
        a = a_out if lam == 0.0 else np.vstack([a_out, math.sqrt(lam) * s_rows])
        b = b_out if lam == 0.0 else np.concatenate([b_out, np.zeros(s_rows.shape[0])])
        scale = np.linalg.norm(a, axis=0)
        if np.any(scale == 0.0):
            raise RankDeficientError("a basis function has no response in the data (a zero column)")
        qa, ra = np.linalg.qr(a / scale)
        sv = np.linalg.svd(ra, compute_uv=False)
        cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
        if rank_deficient(cond, ra.shape[1]):
            raise RankDeficientError(f"the design is rank deficient (condition number {cond:.3g})")
        theta = np.linalg.solve(ra, qa.T @ b) / scale
        return theta, cond

    lam, curve = 0.0, None
    if effort == "auto":
        if s_rows is None:
            raise DDFFInputError("effort='auto' needs F_a's input signal (fa_input=: r' in the paper's structure)")
        base = float(np.sum(a_out**2)) / max(float(np.sum(s_rows**2)), 1e-300)
        weights = _EFFORT_GRID * base
        thetas = _effort_solutions(a_out, b_out, s_rows, weights)  # (n_theta, n_weights)
        res = b_out[:, None] - a_out @ thetas
        rms_a = np.sqrt(np.sum(res**2, axis=0) / a_out.shape[0])
        peaks = np.max(np.abs(s_rows @ thetas), axis=0)
        ok = np.flatnonzero(rms_a <= (1.0 + AUTO_EFFORT_RMS_INCREASE) * rms_a[0])
        chosen = int(ok[-1])
        lam = float(weights[chosen])
        curve = EffortCurve(weights, rms_a, peaks, chosen)
    elif effort not in (None, 0, 0.0):
        lam = nonnegative_float("effort", effort)
    theta_ls, cond = solve_ls(lam)
    rho_ls = z @ theta_ls
    # limits as lo <= G theta <= hi
    g_rows, lo, hi, kinds = [], [], [], []
    keep_u = 1.0 - limits.u_margin
    if limits.u_aff_limit is not None:
        if s_rows is None:
            raise DDFFInputError("u_aff_limit needs F_a's input signal (fa_input=: r' in the paper's structure)")
        g_rows.append(s_rows)
        lo.append(np.full(s_rows.shape[0], -limits.u_aff_limit))
        hi.append(np.full(s_rows.shape[0], limits.u_aff_limit))
        kinds += ["u_aff_limit"] * s_rows.shape[0]
    for run, qf in zip(runs, q_full, strict=True):
        m_st, m_ed = run.window
        if limits.u_limit is not None or limits.slew_limit is not None:
            if run.u is None:
                raise DDFFInputError("u_limit and slew_limit need the measured command u (the 'u' column)")
            u0, u_s = run.u
            qu = _rows(psi, u_s)
            c = u0 - qu @ run.rho0
            gu = to_x(qu, run) @ z
            if limits.u_limit is not None:
                margin = max(limits.u_margin * limits.u_limit, NOISE_MARGIN_SIGMAS * (run.u_noise_rms or 0.0))
                lim = limits.u_limit - margin
                g_rows.append(gu)
                lo.append(-lim - c)
                hi.append(lim - c)
                kinds += ["u_limit"] * gu.shape[0]
            if limits.slew_limit is not None:
                lim = keep_u * limits.slew_limit * dt
                g_rows.append(np.diff(gu, axis=0))
                dc = np.diff(c)
                lo.append(-lim - dc)
                hi.append(lim - dc)
                kinds += ["slew_limit"] * (gu.shape[0] - 1)
        if limits.band is not None:
            first = m_st if limits.settle_from is None else int(limits.settle_from)
            if not 0 <= first <= m_ed:
                raise DDFFInputError(f"settle_from must be within 0..M_ed = {m_ed}, got {first}")
            band = limits.band - max(limits.margin * limits.band, NOISE_MARGIN_SIGMAS * (run.noise_rms or 0.0))
            if not side(band, 0.0, ROUNDOFF * limits.band) > 0:  # 0 to round-off: no band left
                band = 0.5 * limits.band * (1.0 - limits.margin)  # noise above the band: aim at half the band
            for name, (_, v0, _) in run.outputs.items():
                q = qf[name][first : m_ed + 1]
                braw = (run.r - v0 + qf[name] @ run.rho0)[first : m_ed + 1]  # e(theta) = braw - q z theta
                g_rows.append(to_x(q, run) @ z)
                lo.append(braw - band)
                hi.append(braw + band)
                kinds += [f"band:{name}"] * q.shape[0]
    rho = rho_ls
    feasible, active, violations = True, {}, {}
    if g_rows:
        gm = np.vstack(g_rows)
        lo_a, hi_a = np.concatenate(lo), np.concatenate(hi)
        at_ls = gm @ theta_ls
        tol = 1e-12 * np.maximum(1.0, np.abs(hi_a - lo_a))
        if np.any(at_ls > hi_a + tol) or np.any(at_ls < lo_a - tol):
            theta, feasible, act = _project(gm, lo_a, hi_a, theta_ls, a_out, lam, s_rows)
            if feasible:
                rho = z @ theta
                for kind, flag in zip(kinds, act, strict=True):
                    if flag:
                        active[kind] = active.get(kind, 0) + 1
            else:
                relaxed = _relax_band(gm, lo_a, hi_a, kinds, theta_ls, a_out, lam, s_rows)
                if relaxed is not None:
                    theta, act, band_scale = relaxed
                    rho = z @ theta
                    for kind, flag in zip(kinds, act, strict=True):
                        if flag:
                            active[kind] = active.get(kind, 0) + 1
                    violations["band"] = band_scale
                else:
                    over = np.maximum(at_ls - hi_a, lo_a - at_ls)
                    for kind, o in zip(kinds, over, strict=True):
                        if o > 0:
                            violations[kind] = max(violations.get(kind, 0.0), float(o))
    step = 1.0
    if rho0_miss_rms is not None:
        (run,) = runs
        m_st, m_ed = run.window
        fails = False
        if limits.band is not None:  # the run made with rho0 left the band: the spec, not the RMS, decides
            first = m_st if limits.settle_from is None else int(limits.settle_from)
            fails = any(  # outside beyond round-off: on the band's edge is inside, as in the metrics
                bool(
                    np.any(
                        outside_band(
                            (run.r - v0)[first : m_ed + 1],
                            limits.band,
                            np.maximum(np.abs(run.r), np.abs(v0))[first : m_ed + 1],
                        )
                    )
                )
                for _, v0, _ in run.outputs.values()
            )
        if np.any(run.rho0) and not (fails and feasible):
            miss = finite_float("rho0_miss_rms", rho0_miss_rms)
            step = _guarded_step(a_out, b_out, z, run.rho0, rho, miss, run.outputs)
            rho = run.rho0 + step * (rho - run.rho0)
    if k < n:
        if blocks == 1:
            rho = rho - (rho @ g) * g / (g @ g)
        else:
            parts = rho.reshape(blocks, n)
            rho = (parts - np.outer(parts @ g, g) / (g @ g)).ravel()
    return Solution(rho, rho_ls, lam, curve, cond, feasible, active, violations, step)


def _effort_solutions(a_out: np.ndarray, b_out: np.ndarray, s_rows: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """``argmin |A theta - b|^2 + lambda |S theta|^2`` for every weight, as columns.

    The same stable solve as the design's (QR of the column-equilibrated stack
    ``[A; sqrt(lambda) S]``), done on the R factors: ``[A b]`` and ``S`` are reduced once
    to ``[R_A c]`` and ``R_S`` (orthogonal transformations leave each least-squares
    problem unchanged), then all weights' small ``2n x n`` problems in one batched QR.

    Raises
    ------
    RankDeficientError
        A zero column, or a weight whose problem is rank deficient (the smallest first).
    """
    n = a_out.shape[1]
    r_ab = np.linalg.qr(np.column_stack([a_out, b_out]), mode="r")
    r_a, c = r_ab[:n, :n], r_ab[:n, n]
    r_s = np.linalg.qr(s_rows, mode="r")
    r_s = np.vstack([r_s, np.zeros((max(n - r_s.shape[0], 0), n))])[:n]
    roots = np.sqrt(weights)[:, None, None]
    stack = np.concatenate([np.broadcast_to(r_a, (weights.size, n, n)), roots * r_s], axis=1)
    scale = np.linalg.norm(stack, axis=1)  # (n_weights, n): the column norms of [A; sqrt(lambda) S]
    if np.any(scale == 0.0):
        raise RankDeficientError("a basis function has no response in the data (a zero column)")
    q, r = np.linalg.qr(stack / scale[:, None, :])
    sv = np.linalg.svd(r, compute_uv=False)
    with np.errstate(divide="ignore"):
        cond = np.where(sv[:, -1] > 0, sv[:, 0] / sv[:, -1], np.inf)
    bad = np.flatnonzero(rank_deficient(cond, n))
    if bad.size:
        raise RankDeficientError(f"the design is rank deficient (condition number {float(cond[bad[0]]):.3g})")
    rhs = np.einsum("wkn,k->wn", q[:, :n, :], c)  # Q^T [c; 0]
    return (np.linalg.solve(r, rhs[..., None])[..., 0] / scale).T


def _project(
    gm: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    theta_ls: np.ndarray,
    a_out: np.ndarray,
    lam: float,
    s_rows: np.ndarray | None,
) -> tuple[np.ndarray, bool, np.ndarray]:
    """``min |R (theta - theta_LS)|^2`` subject to ``lo <= G theta <= hi`` (DAQP)."""
    import daqp

    a = a_out if lam == 0.0 or s_rows is None else np.vstack([a_out, math.sqrt(lam) * s_rows])
    scale = np.linalg.norm(a, axis=0)
    rs = np.linalg.qr(a / scale, mode="r")  # R of the equilibrated matrix: theta = theta_LS + D R^-1 v
    # G D R^-1, each row normalised
    gt = np.linalg.solve(rs.T, (gm / scale[None, :]).T).T
    shift = gm @ theta_ls
    norms = np.linalg.norm(gt, axis=1)
    norms = np.where(norms == 0.0, 1.0, norms)
    a_qp = np.ascontiguousarray(gt / norms[:, None])
    hi_qp = (hi - shift) / norms
    lo_qp = (lo - shift) / norms
    # scale v so the bounds are of order one: DAQP's tolerances are absolute
    # (the distance from v = 0 to the furthest violated constraint is the solution's scale)
    unit = max(float(np.max(np.maximum(lo_qp, -hi_qp))), 1e-300)
    hi_qp, lo_qp = hi_qp / unit, lo_qp / unit
    kdim = gt.shape[1]
    x, _, exitflag, info = daqp.solve(
        np.eye(kdim),
        np.zeros(kdim),
        a_qp,
        np.ascontiguousarray(hi_qp),
        np.ascontiguousarray(lo_qp),
        np.zeros(hi_qp.size, dtype=np.intc),
        primal_tol=1e-12,
        dual_tol=1e-14,
    )
    if exitflag < 1:
        return theta_ls, False, np.zeros(hi.size, dtype=bool)
    v = np.asarray(x, dtype=float) * unit
    theta = theta_ls + np.linalg.solve(rs, v) / scale
    lam_d = np.asarray(info["lam"], dtype=float)
    return theta, True, lam_d != 0.0


#: Widest band (times the band asked for) the relaxation of an infeasible design tries.
_MAX_BAND_SCALE = 64.0


def _relax_band(
    gm: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    kinds: list[str],
    theta_ls: np.ndarray,
    a_out: np.ndarray,
    lam: float,
    s_rows: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray, float] | None:
    """Hard limits kept, the settling band widened as little as needed (bisection on its scale).

    When the command limits and the band cannot all be met, the amplifier wins: the
    band rows are widened by the smallest factor (to 2 %) that makes the problem feasible.
    None when there are no band rows or the hard limits alone cannot be met.
    """
    band = np.array([k.startswith("band:") for k in kinds])
    if not band.any() or band.all():
        return None
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)

    def attempt(scale: float) -> tuple[np.ndarray, bool, np.ndarray]:
        lo_s = np.where(band, centre - scale * half, lo)
        hi_s = np.where(band, centre + scale * half, hi)
        return _project(gm, lo_s, hi_s, theta_ls, a_out, lam, s_rows)

    best = attempt(_MAX_BAND_SCALE)
    if not best[1]:
        hard = ~band
        best = _project(gm[hard], lo[hard], hi[hard], theta_ls, a_out, lam, s_rows)
        if not best[1]:
            return None
        act = np.zeros(band.size, dtype=bool)
        act[hard] = best[2]
        return best[0], act, math.inf
    good, bad = _MAX_BAND_SCALE, 1.0
    while good / bad > 1.02:
        mid = math.sqrt(good * bad)
        trial = attempt(mid)
        if trial[1]:
            good, best = mid, trial
        else:
            bad = mid
    return best[0], best[2], good


def _guarded_step(
    a_out: np.ndarray,
    b_out: np.ndarray,
    z: np.ndarray,
    rho0: np.ndarray,
    rho: np.ndarray,
    miss_rms: float,
    outputs: dict[str, Any],
) -> float:
    """The fraction of the step ``rho0 -> rho`` the data support (guarded iteration).

    (Not used when the run made with ``rho0`` left the settling band and the new design
    meets every limit: then the full step is taken, the spec being what the band asks.)
    The predicted gain is only as good as the prediction, and the last run measured how
    good that is: it missed its prediction by ``miss_rms`` (window RMS). The predicted
    gain of the full step, as a drop of the (weight-averaged) window RMS, must exceed that
    miss, or no step is taken; when it does, the step is shrunk to ``G / (G + E)``
    (``G`` the predicted drop of the cost, ``E`` the miss's energy over the window): the
    full step when the gain dwarfs the miss, half of it when they are equal.
    """
    theta0, theta1 = z.T @ rho0, z.T @ rho
    j0 = float(np.sum((b_out - a_out @ theta0) ** 2))
    j1 = float(np.sum((b_out - a_out @ theta1) ** 2))
    w_sum = sum(float(w) for w, _, _ in outputs.values())
    n_rows = a_out.shape[0] / max(len(outputs), 1)
    norm = n_rows * w_sum  # J / norm is a weight-averaged mean square over the window
    gain_rms = math.sqrt(j0 / norm) - math.sqrt(max(j1, 0.0) / norm)
    # a gain within its round-off of the miss is no gain over it (the boundary: no step). Each
    # residual element b - A theta is a dot product of n + 1 terms, good to (n + 1) eps (|b| +
    # |A| |theta|) (Higham, Accuracy and Stability of Numerical Algorithms, eq. (3.5)); an RMS
    # to that vector's norm over sqrt(norm), plus m eps / 2 of itself for its sum of squares;
    # the miss (a computed figure from the file) to ROUNDOFF of itself
    m = a_out.shape[0]

    def rms_roundoff(theta: np.ndarray, j: float) -> float:
        elems = (theta.size + 1) * EPS * (np.abs(b_out) + np.abs(a_out) @ np.abs(theta))
        return float(np.linalg.norm(elems)) / math.sqrt(norm) + 0.5 * m * EPS * math.sqrt(max(j, 0.0) / norm)

    tol = rms_roundoff(theta0, j0) + rms_roundoff(theta1, j1) + ROUNDOFF * abs(miss_rms)
    if not side(gain_rms, miss_rms, tol) > 0:
        return 0.0
    gain, e_miss = j0 - j1, norm * miss_rms**2
    return gain / (gain + e_miss)


def warn_infeasible(sol: Solution, unit: str = "") -> None:
    """A :class:`DDFFWarning` when the limits could not all be met, saying what was done instead.

    Parameters
    ----------
    sol : Solution
        The design's solution.
    unit : str
        Unit appended to the violations.
    """
    if sol.feasible:
        return
    scale = sol.violations.get("band")
    if scale is not None:
        what = (
            "the settling band is dropped"
            if not math.isfinite(scale)
            else f"the settling band is widened x{scale:.3g} (the smallest that the limits allow)"
        )
        msg = f"the command limits and the settling band cannot all be met: the limits are kept, {what}"
    else:
        worst = ", ".join(f"{k} by {v:.3g}{unit}" for k, v in sol.violations.items())
        msg = (
            "the limits cannot all be met with this basis and data; the least-squares optimum is used, "
            f"violating {worst or 'them'}"
        )
    warn(msg, DDFFWarning)


def estimate_noise_rms(y: np.ndarray, start: int) -> float:
    """RMS of white measurement noise in ``y[start:]``, from its second differences (robust).

    ``Delta^2`` of white noise of RMS ``s`` has RMS ``sqrt(6) s``; the motion's own second
    difference is small at the sample rate of a servo, and the largest 5 % are left out.

    Parameters
    ----------
    y : ndarray
        A measured position.
    start : int
        First sample used (the target time: the motion has ended).

    Returns
    -------
    float
    """
    d = np.diff(np.asarray(y, dtype=float)[start:], n=2)
    if d.size < 8:
        return 0.0
    # the RMS of the 95 % smallest: robust to what is left of the motion, and (unlike the
    # median) not fooled by an encoder whose steps leave most differences exactly zero
    a = np.sort(np.abs(d))[: max(1, int(0.95 * d.size))]
    return float(np.sqrt(np.mean(a**2) / 6.0))


#: Largest |value| of a signal the safe design takes: its squares and sums must stay far
#: inside double precision (the effort curve's SVD did not converge on 1e300).
MAX_SIGNAL_ABS = 1e100


def check_signal(name: str, value: object, m: int) -> np.ndarray:
    """``value`` as a finite signal of ``m`` samples, at most :data:`MAX_SIGNAL_ABS`, naming ``name``."""
    arr = as_signal(name, value)
    if arr.size != m:
        raise DDFFInputError(f"{name} must have the {m} samples of r, got {arr.size}")
    return check_magnitude(name, arr)


def check_magnitude(name: str, arr: np.ndarray) -> np.ndarray:
    """``arr`` (finite, checked) if its values are at most :data:`MAX_SIGNAL_ABS`, naming ``name``."""
    peak = float(np.max(np.abs(arr))) if arr.size else 0.0
    if peak > MAX_SIGNAL_ABS:
        raise DDFFInputError(
            f"{name} has values up to {peak:.3g}: beyond what the design can square in double precision "
            f"(|{name}| <= {MAX_SIGNAL_ABS:g}); a unit or scaling error?"
        )
    return arr


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
