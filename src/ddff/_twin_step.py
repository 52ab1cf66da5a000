"""The twin's exact sampled matrices and its per-sample friction integrator (private).

:func:`sample_twin` turns :class:`ddff.twin.TwinParams` into a :class:`SampledTwin`:
every matrix the twin needs, computed once with matrix exponentials over the
sub-intervals that the fractional dead time and the friction sub-step grid cut out of
each sample. :class:`TwinStepper` integrates one run with them, sample by sample
(friction events on the sub-step grid, saturation, the encoder's quantization); it is
what :meth:`ddff.twin.GalvoTwin.stepper` returns to the loop engine of
:mod:`ddff.loop`. The scheme and the reason for each choice: ``docs/twin.md``.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, overload

import numpy as np
import scipy.linalg

from ._checks import checked_api, nonnegative_float
from .errors import DDFFInputError

if TYPE_CHECKING:
    from .twin import TwinParams

__all__ = [
    "MAX_LAG_HZ",
    "MAX_SENSOR",
    "MIN_QUANTIZATION_STEP",
    "check_step",
    "SampledTwin",
    "TwinStepper",
    "TwinBatchStepper",
    "sample_twin",
    "sample_delayed",
    "delay_line_ss",
    "two_output_control",
    "quantize",
    "MAX_DELAY_SAMPLES",
]

#: Largest dead time, in whole samples, a twin may have (the delay line of
#: :meth:`ddff.twin.GalvoTwin.linear_ss` grows with it).
MAX_DELAY_SAMPLES = 1000


@dataclass(frozen=True, eq=False)
class SampledTwin:
    """Everything the sampled twin needs, computed once per ``(TwinParams, dt)``.

    States ``x = [theta_0, omega_0, q_1, q_1', ..., q_n, q_n', (i_amp)]``: rigid body,
    modal coordinates driven by ``torque / J``, amplifier current (in V of command). The
    one-sample and sub-step maps act on the extended vector ``z = [x, u_old, u_new, f]``:
    the command ``u[k-m-1]`` that drives the plant on ``[0, switch_s)``, the command
    ``u[k-m]`` on ``[switch_s, dt)``, and a constant friction torque ``f`` in N m.
    "Slip" matrices are those of the moving shaft, "stuck" matrices those of a shaft held
    by static friction (``omega_0 = 0``, zero net torque). All arrays are read-only.

    Attributes
    ----------
    dt : float
        Sample time in seconds.
    n_states : int
        Number ``n`` of continuous states.
    delay : tuple of (int, float)
        ``(m, f)``: the dead time is ``(m + f) dt``, ``0 <= f < 1``.
    switch_s : float
        ``f dt``: when, inside a sample, the newer command reaches the amplifier.
    substep_s : float
        Length of one friction sub-step, ``dt / friction_substeps``.
    has_amp : bool
        True when the amplifier lag (the last state) is present.
    a_cont, bu_cont : ndarray
        Continuous ``A`` (n, n) and command column ``B_u`` (n,) of the moving shaft.
    c_mot, c_mir : ndarray, shape (n,)
        Output rows ``y_mot = c_mot x``, ``y_mir = c_mir x``.
    phi, gamma_old, gamma_new : ndarray
        One sample of the moving shaft without friction: ``x[k+1] = phi x[k] +
        gamma_old u[k-m-1] + gamma_new u[k-m]`` (the linear twin).
    sample_slip : ndarray, shape (n + 2 + friction_substeps, n + 3)
        One sample of the slipping shaft: rows ``[x[k+1]; y_mot[k+1]; y_mir[k+1];
        omega_0 at the end of every sub-step]`` from ``z`` (the last rows check the sign).
    sample_stuck : ndarray, shape (n + 2, n + 3)
        One sample of the stuck shaft: rows ``[x[k+1]; y_mot[k+1]; y_mir[k+1]]``.
    substeps_slip, substeps_stuck : tuple of ndarray
        Entry ``j``, shape ``((ns - j) n, n + 3)``: from ``z`` at the start of sub-step
        ``j``, the states at the ends of sub-steps ``j .. ns - 1`` (stacked).
    gamma_friction : ndarray, shape (n,)
        Response of ``x`` to a unit friction torque held over one sub-step.
    start_uses_old, end_uses_old : tuple of bool
        Per sub-step ``j``: whether ``u_old`` drives the amplifier at its start / just
        before its end.
    after_end_uses_old : ndarray of bool
        Per sub-step ``j``: whether ``u_old`` drives just after its end.
    amp_decay : tuple of (float, float) or None
        Decay of the amplifier current over ``[0, switch_s)`` and ``[switch_s, dt)``
        (stuck-sample check); None without the lag.
    coulomb_friction_nm, ksa_nm_per_v : float
        Coulomb friction level and torque constant (copied from the parameters).
    u_limit_v : float or None
        Command saturation level (None: off).
    encoder_resolution_rad : float
        Quantization step of ``y_mot`` (0: off).
    """

    dt: float
    n_states: int
    delay: tuple[int, float]
    switch_s: float
    substep_s: float
    has_amp: bool
    a_cont: np.ndarray
    bu_cont: np.ndarray
    c_mot: np.ndarray
    c_mir: np.ndarray
    phi: np.ndarray
    gamma_old: np.ndarray
    gamma_new: np.ndarray
    sample_slip: np.ndarray
    sample_stuck: np.ndarray
    substeps_slip: tuple[np.ndarray, ...]
    substeps_stuck: tuple[np.ndarray, ...]
    gamma_friction: np.ndarray
    start_uses_old: tuple[bool, ...]
    end_uses_old: tuple[bool, ...]
    after_end_uses_old: np.ndarray
    amp_decay: tuple[float, float] | None
    coulomb_friction_nm: float
    ksa_nm_per_v: float
    u_limit_v: float | None
    encoder_resolution_rad: float

    def __post_init__(self) -> None:
        for value in vars(self).values():
            arrays = value if isinstance(value, tuple) else (value,)
            for arr in arrays:
                if isinstance(arr, np.ndarray):
                    arr.flags.writeable = False

    @property
    def friction_substeps(self) -> int:
        """Number of friction sub-steps per sample."""
        return len(self.substeps_slip)


# --------------------------------------------------------------------------- matrices
@dataclass(frozen=True, eq=False)
class _Continuous:
    """Continuous state space of the twin (inputs: delayed command u in V, friction f in N m)."""

    n: int
    a: np.ndarray
    bu: np.ndarray
    bf: np.ndarray
    a_stuck: np.ndarray
    bu_stuck: np.ndarray
    c_mot: np.ndarray
    c_mir: np.ndarray
    has_amp: bool


def _continuous(p: TwinParams) -> _Continuous:
    """Continuous state space of the twin, moving and stuck (see :class:`SampledTwin`)."""
    nm = len(p.modes)
    amp = p.amp_bandwidth_hz is not None
    n = 2 + 2 * nm + (1 if amp else 0)
    a = np.zeros((n, n))
    bu = np.zeros(n)
    bf = np.zeros(n)
    torque_rows = [1] + [3 + 2 * i for i in range(nm)]  # rows that receive torque / J
    a[0, 1] = 1.0
    for i, m in enumerate(p.modes):
        w = m.omega_rad_s
        a[2 + 2 * i, 3 + 2 * i] = 1.0
        a[3 + 2 * i, 2 + 2 * i] = -(w**2)
        a[3 + 2 * i, 3 + 2 * i] = -2.0 * m.damping * w
    inv_j = 1.0 / p.inertia_kgm2
    for row in torque_rows:
        a[row, 1] -= p.viscous_friction_nms_per_rad * inv_j  # viscous torque -b omega_0
        bf[row] = inv_j
        if amp:
            a[row, n - 1] = p.ksa_nm_per_v * inv_j
        else:
            bu[row] = p.ksa_nm_per_v * inv_j
    if amp:
        wa = 2.0 * math.pi * p.amp_bandwidth_hz
        a[n - 1, n - 1] = -wa
        bu[n - 1] = wa
    # stuck shaft: omega_0 == 0 and zero net torque (friction balances the drive)
    a_stk = a.copy()
    bu_stk = bu.copy()
    a_stk[torque_rows, 1] = 0.0  # no viscous torque at rest
    if amp:
        a_stk[torque_rows, n - 1] = 0.0  # drive torque cancelled by static friction
    a_stk[1, :] = 0.0
    bu_stk[torque_rows] = 0.0
    c_mot = np.zeros(n)
    c_mir = np.zeros(n)
    c_mot[0] = c_mir[0] = 1.0
    for i, m in enumerate(p.modes):
        c_mot[2 + 2 * i] = m.coefficient
        c_mir[2 + 2 * i] = p.mirror_coefficients[i]
    return _Continuous(n, a, bu, bf, a_stk, bu_stk, c_mot, c_mir, amp)


def _zoh(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``Phi = e^{A h}`` and ``Gamma = int_0^h e^{A s} ds B`` (columns of ``b``)."""
    n = a.shape[0]
    b2 = b.reshape(n, -1)
    m = np.zeros((n + b2.shape[1], n + b2.shape[1]))
    m[:n, :n] = a * h
    m[:n, n:] = b2 * h
    e = scipy.linalg.expm(m)
    return e[:n, :n], e[:n, n:]


def _delay_split(dead_time_s: float, dt: float) -> tuple[int, float]:
    """``dead_time = (m + frac) dt`` with integer ``m`` and ``0 <= frac < 1``."""
    d = dead_time_s / dt
    if not d <= MAX_DELAY_SAMPLES:
        raise DDFFInputError(
            f"dead_time_s must be at most {MAX_DELAY_SAMPLES} samples of dt = {dt!r} s, "
            f"got {dead_time_s!r} s ({d:.6g} samples)"
        )
    m = math.floor(d + 1e-12)
    frac = d - m
    if frac < 1e-12:
        frac = 0.0
    return int(m), float(frac)


def _input_columns(a: np.ndarray, b: np.ndarray, t0: float, t1: float, tb: float) -> tuple[np.ndarray, np.ndarray]:
    """Input columns over ``[t0, t1]`` for the old input before ``tb`` and the new one after."""
    n = a.shape[0]
    if t1 <= tb:
        return _zoh(a, b, t1 - t0)[1][:, 0], np.zeros(n)
    if t0 >= tb:
        return np.zeros(n), _zoh(a, b, t1 - t0)[1][:, 0]
    phi_after, g_after = _zoh(a, b, t1 - tb)
    g_before = _zoh(a, b, tb - t0)[1][:, 0]
    return phi_after @ g_before, g_after[:, 0]


def sample_delayed(
    a: np.ndarray, b: np.ndarray, dead_time_s: float, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Exact ZOH sampling of ``x' = A x + B u(t - L)``: ``(phi, gamma_old, gamma_new, m)``.

    With ``L = (m + f) dt``, ``x[k+1] = phi x[k] + gamma_old u[k-m-1] + gamma_new u[k-m]``
    (the command held over sample ``k`` reaches the plant over ``[k + m + f, k + m + 1 + f) dt``).

    Parameters
    ----------
    a : ndarray, shape (n, n)
        Continuous state matrix.
    b : ndarray, shape (n,)
        Continuous input column.
    dead_time_s : float
        The transport delay L before the plant, seconds (>= 0).
    dt : float
        Sample time in seconds.

    Returns
    -------
    (phi, gamma_old, gamma_new, m)
    """
    m, frac = _delay_split(dead_time_s, dt)
    phi = _zoh(a, b, dt)[0]
    ga, gb = _input_columns(a, b, 0.0, dt, frac * dt)
    return phi, ga, gb, m


def delay_line_ss(
    phi: np.ndarray, gamma_old: np.ndarray, gamma_new: np.ndarray, m: int, c_rows: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The discrete ``(A, B, C, D)`` of a sampled delayed plant, with its delay line.

    The state is the plant's state at the sample instant followed by the ``m + 1`` past
    commands ``u[k-1], ..., u[k-m-1]``; ``y[k] = C x[k]`` is measured before ``u[k]`` acts.

    Parameters
    ----------
    phi, gamma_old, gamma_new : ndarray
        One sample, as :func:`sample_delayed` returns them.
    m : int
        Whole samples of the dead time.
    c_rows : ndarray, shape (p, n)
        Output rows of the plant's state.

    Returns
    -------
    (A, B, C, D) : tuple of ndarray
        Shapes (n + m + 1, n + m + 1), (n + m + 1, 1), (p, n + m + 1), (p, 1).
    """
    n, nd = phi.shape[0], m + 1
    a = np.zeros((n + nd, n + nd))
    b = np.zeros((n + nd, 1))
    a[:n, :n] = phi
    # u[k-m-1] is delay-line entry m (0-based), u[k-m] is entry m-1 or u[k] if m == 0
    a[:n, n + m] += gamma_old
    if m == 0:
        b[:n, 0] += gamma_new
    else:
        a[:n, n + m - 1] += gamma_new
    b[n, 0] = 1.0
    for i in range(1, nd):
        a[n + i, n + i - 1] = 1.0
    c_rows = np.atleast_2d(c_rows)
    c = np.zeros((c_rows.shape[0], n + nd))
    c[:, :n] = c_rows
    return a, b, c, np.zeros((c_rows.shape[0], 1))


def two_output_control(ss: tuple[np.ndarray, ...], dt: float) -> object:
    """A twin's ``(A, B, C, D)`` as a :class:`control.StateSpace` with outputs y_mot, y_mir."""
    import control

    a, b, c, d = ss
    return control.ss(a, b, c, d, dt, inputs=["u"], outputs=["y_mot", "y_mir"])


def _one_sample(a: np.ndarray, bu: np.ndarray, gf_dt: np.ndarray, cm: _Continuous, dt: float, tb: float):
    """``(phi, gamma_old, gamma_new, rows)``: one whole sample (constant friction) from ``z``."""
    phi = _zoh(a, bu, dt)[0]
    ga, gb = _input_columns(a, bu, 0.0, dt, tb)
    cols = np.column_stack([phi, ga, gb, gf_dt])
    return phi, ga, gb, np.vstack([cols, cm.c_mot @ cols, cm.c_mir @ cols])


def _substep_stacks(a: np.ndarray, bu: np.ndarray, gf: np.ndarray, n: int, ns: int, h: float, tb: float):
    """From the start of sub-step j: the states at the ends of sub-steps j .. ns-1 (stacked)."""
    phih = _zoh(a, bu, h)[0]
    subs = [_input_columns(a, bu, jj * h, (jj + 1) * h, tb) for jj in range(ns)]
    stacks = []
    for j in range(ns):
        chain = np.hstack([np.eye(n), np.zeros((n, 3))])
        rows = []
        for jj in range(j, ns):
            chain = phih @ chain
            chain[:, n] += subs[jj][0]
            chain[:, n + 1] += subs[jj][1]
            chain[:, n + 2] += gf
            rows.append(chain)
        stacks.append(np.vstack(rows))
    return tuple(stacks)


def sample_twin(p: TwinParams, dt: float) -> SampledTwin:
    """The exact sampled matrices of the twin ``p`` at sample time ``dt``.

    Parameters
    ----------
    p : TwinParams
        Physical parameters (validated by :class:`ddff.twin.TwinParams`).
    dt : float
        Sample time in seconds (> 0, validated by the caller).

    Returns
    -------
    SampledTwin

    Raises
    ------
    DDFFInputError
        If the dead time exceeds :data:`MAX_DELAY_SAMPLES` samples, or ``dt`` is so long
        that the matrix exponentials overflow.
    """
    cm = _continuous(p)
    n = cm.n
    m, frac = _delay_split(p.dead_time_s, dt)
    tb = frac * dt
    ns = p.friction_substeps
    h = dt / ns
    with np.errstate(over="ignore", invalid="ignore"):
        gf_dt = _zoh(cm.a, cm.bf, dt)[1][:, 0]
        phi, ga, gb, m_slip = _one_sample(cm.a, cm.bu, gf_dt, cm, dt, tb)
    if not (np.all(np.isfinite(m_slip)) and np.all(np.isfinite(phi))):
        raise DDFFInputError(f"the twin cannot be sampled at dt = {dt!r} s: e^(A dt) overflows (dt far too long)")
    gfh = _zoh(cm.a, cm.bf, h)[1][:, 0]
    m_stk = _one_sample(cm.a_stuck, cm.bu_stuck, np.zeros(n), cm, dt, tb)[3]
    stack_slip = _substep_stacks(cm.a, cm.bu, gfh, n, ns, h, tb)
    stack_stk = _substep_stacks(cm.a_stuck, cm.bu_stuck, 0.0 * gfh, n, ns, h, tb)
    # rows: next state, next y_mot, next y_mir, omega_0 at every sub-step end (sign check)
    m_slip = np.vstack([m_slip, stack_slip[0][1::n]])
    amp_decay = None
    if cm.has_amp:  # amplifier current decay over [0, tb) and [tb, dt): stuck-sample check
        wa = 2.0 * math.pi * p.amp_bandwidth_hz
        amp_decay = (math.exp(-wa * tb), math.exp(-wa * (dt - tb)))
    return SampledTwin(
        dt=dt,
        n_states=n,
        delay=(m, frac),
        switch_s=tb,
        substep_s=h,
        has_amp=cm.has_amp,
        a_cont=cm.a,
        bu_cont=cm.bu,
        c_mot=cm.c_mot,
        c_mir=cm.c_mir,
        phi=phi,
        gamma_old=ga,
        gamma_new=gb,
        sample_slip=m_slip,
        sample_stuck=m_stk,
        substeps_slip=stack_slip,
        substeps_stuck=stack_stk,
        gamma_friction=gfh,
        # which command drives (amplifier off) just before the end / from the start of sub-step jj
        start_uses_old=tuple(jj * h < tb for jj in range(ns)),
        end_uses_old=tuple((jj + 1) * h <= tb for jj in range(ns)),
        after_end_uses_old=np.array([(jj + 1) * h < tb for jj in range(ns)]),
        amp_decay=amp_decay,
        coulomb_friction_nm=p.coulomb_friction_nm,
        ksa_nm_per_v=p.ksa_nm_per_v,
        u_limit_v=p.u_limit_v,
        encoder_resolution_rad=p.encoder_resolution_rad,
    )


# --------------------------------------------------------------------------- measurement
#: Largest measurement noise RMS, encoder resolution and quantization step, in the position
#: unit (rad or m): 1e3, beyond any real stroke (a noise of 1e300 would print "RMS inf").
MAX_SENSOR = 1e3
#: Largest bandwidth of a first-order lag (the amplifier's, an axis twin's ``lag_hz``), Hz:
#: 1 GHz; a wider lag is no lag at all, and ``e^(-w dt)`` of a far larger one overflows.
MAX_LAG_HZ = 1e9
#: Smallest quantization step (other than 0, off), in any position unit: below it no sensor
#: exists, and ``y / step`` overflows to infinity for steps below ~1e-305.
MIN_QUANTIZATION_STEP = 1e-30


def check_step(name: str, step: float) -> float:
    """A quantization step: 0 (off) or at least :data:`MIN_QUANTIZATION_STEP`, else a DDFFInputError."""
    if step != 0.0 and not step >= MIN_QUANTIZATION_STEP:
        raise DDFFInputError(
            f"{name} must be 0 (off) or at least {MIN_QUANTIZATION_STEP:g} (a quantization step), got {step!r}"
        )
    return step


@overload
def quantize(y: float, step_rad: float) -> float: ...
@overload
def quantize(y: np.ndarray, step_rad: float) -> np.ndarray: ...
def quantize(y: float | np.ndarray, step_rad: float) -> float | np.ndarray:
    """Round to the nearest multiple of ``step_rad`` (the encoder; identity for 0).

    Parameters
    ----------
    y : float or ndarray
        Position(s) in rad. A Python float is rounded in scalar arithmetic (the
        per-sample engine calls this once a sample), anything else as an array.
    step_rad : float
        Quantization step in rad; 0 switches quantization off.

    Returns
    -------
    float or ndarray
        ``floor(y / step_rad + 1/2) step_rad``: a float for a float ``y``, else an array.

    Raises
    ------
    DDFFInputError
        ``step_rad`` negative or not a number, ``y`` not numeric.

    Examples
    --------
    >>> from ddff.twin import quantize
    >>> quantize(1.26, 0.5), quantize(1.26, 0.0)
    (1.5, 1.26)
    """
    if type(y) is float and type(step_rad) is float and (step_rad >= MIN_QUANTIZATION_STEP or step_rad == 0.0):
        return math.floor(y / step_rad + 0.5) * step_rad if step_rad else y  # the per-sample engine's call
    step = check_step("step_rad", nonnegative_float("step_rad", step_rad))
    if isinstance(y, float):
        return math.floor(y / step + 0.5) * step if step else y
    try:
        arr = np.asarray(y, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DDFFInputError(f"y must be a number or an array of numbers, got {type(y).__name__}") from exc
    if not step:
        return y if isinstance(y, np.ndarray) else arr
    return np.floor(arr / step + 0.5) * step


# --------------------------------------------------------------------------- stepper
class TwinStepper:
    """Per-sample integrator of a sampled twin (mutable; one per simulation).

    ``y_mot`` / ``y_mir`` are the true outputs at the current sample instant;
    :meth:`advance` holds a command over one sample and moves to the next instant;
    :meth:`measure` is the encoder (quantization of the noisy ``y_mot``).

    Friction (``docs/twin.md``): while the shaft slips with sign ``s`` the Coulomb
    torque ``-s T_c`` is a constant input and the whole sample is one exact matrix
    product; the sign of ``omega_0`` is checked at the end of every sub-step. If it
    changes (or the shaft is stuck), the sample is redone on the sub-step grid: exactly
    up to the sub-step of the crossing; there the shaft sticks if the drive torque at
    the crossing is within ``T_c`` (the held friction that ends the sub-step at
    ``omega_0 = 0`` is applied), else it reverses (friction averaged over the sub-step
    with the crossing fraction). While stuck, ``omega_0 = 0`` and the net torque is
    zero (exact matrices); break-away is detected at sub-step ends.

    Parameters
    ----------
    sampled : SampledTwin
        The twin's matrices (:meth:`ddff.twin.GalvoTwin.sampled`).

    Attributes
    ----------
    y_mot, y_mir : float
        True motor and mirror positions at the current sample instant, rad.
    events : int
        Samples so far with a friction event (stop, reversal or break-away).
    """

    _ddff_unchecked_methods = True  # called once a sample: no argument-binding wrapper

    __slots__ = (
        "_mm",
        "_n",
        "_z",
        "_hist",
        "_tc",
        "_ksa",
        "_lim",
        "_q",
        "_stuck",
        "_sign",
        "_m_slip",
        "_m_stk",
        "y_mot",
        "y_mir",
        "events",
    )

    def __init__(self, sampled: SampledTwin) -> None:
        if not isinstance(sampled, SampledTwin):
            raise DDFFInputError(f"sampled must be a SampledTwin, got {type(sampled).__name__}")
        mm = sampled
        self._mm, self._n, self._m_slip, self._m_stk = mm, mm.n_states, mm.sample_slip, mm.sample_stuck
        self._z = np.zeros(self._n + 3)  # [state, u_old, u_new, friction torque]
        m = mm.delay[0]
        self._hist: deque[float] = deque([0.0] * (m + 2), maxlen=m + 2)
        self._tc, self._ksa, self._lim = mm.coulomb_friction_nm, mm.ksa_nm_per_v, mm.u_limit_v
        self._q = mm.encoder_resolution_rad
        self._stuck = self._tc > 0.0  # starts at rest
        self._sign = 1.0
        self.y_mot = self.y_mir = 0.0
        self.events = 0  # samples with a stop, reversal or break-away

    def measure(self, y: float) -> float:
        """The encoder reading of a (noisy) motor position: :func:`quantize` to its step.

        Parameters
        ----------
        y : float
            True motor position plus measurement noise, rad.

        Returns
        -------
        float
            The measured position, rad.
        """
        return quantize(y, self._q)

    def advance(self, u: float) -> float:
        """Hold command ``u`` (V) over one sample; return it after saturation.

        Parameters
        ----------
        u : float
            Command of the current sample, V.

        Returns
        -------
        float
            The command actually applied (clipped to ``u_limit_v`` if set).
        """
        lim = self._lim
        if lim is not None:
            u = lim if u > lim else (-lim if u < -lim else u)
        hist = self._hist
        hist.append(u)
        z, n = self._z, self._n
        z[n] = hist[0]  # u[k-m-1], acts on [0, f dt)
        z[n + 1] = hist[1]  # u[k-m], acts on [f dt, dt)
        tc = self._tc
        if tc == 0.0:
            v = self._m_slip.dot(z)
        elif self._stuck:
            if not self._stays_stuck(z[n], z[n + 1]):
                self._substeps()
                return u
            v = self._m_stk.dot(z)
        else:
            s = self._sign
            z[n + 2] = -s * tc
            v = self._m_slip.dot(z)
            w = v[n + 2 :].tolist()  # omega_0 at the sub-step ends: has the sign held?
            if not ((min(w) > 0.0) if s > 0.0 else (max(w) < 0.0)):
                self._substeps()
                return u
        z[:n] = v[:n]
        self.y_mot = float(v[n])
        self.y_mir = float(v[n + 1])
        return u

    def _stays_stuck(self, u_old: float, u_new: float) -> bool:
        """True if the drive torque stays within ``T_c`` over the whole sample."""
        tc, ksa, mm = self._tc, abs(self._ksa), self._mm
        if mm.amp_decay is not None:  # first-order lag: monotone on each constant-input interval
            e1, e2 = mm.amp_decay
            i0 = float(self._z[self._n - 1])
            i1 = e1 * i0 + (1.0 - e1) * u_old
            i2 = e2 * i1 + (1.0 - e2) * u_new
            return max(abs(i0), abs(i1), abs(i2)) * ksa <= tc
        return (mm.switch_s == 0.0 or abs(ksa * u_old) <= tc) and abs(ksa * u_new) <= tc

    def _drive(self, x: np.ndarray, uses_old: bool) -> float:
        """Drive torque ``K_sa i_amp`` (``K_sa u`` without the lag) at a sub-step boundary."""
        if self._mm.has_amp:
            return self._ksa * float(x[-1])
        return self._ksa * float(self._z[self._n] if uses_old else self._z[self._n + 1])

    def _substeps(self) -> None:
        """Integrate one sample on the sub-step grid with stick/slip events."""
        mm, n, tc, z = self._mm, self._n, self._tc, self._z
        ns = len(mm.substeps_slip)
        events = 0
        j = 0
        while j < ns:
            if self._stuck:
                d_now = self._drive(z[:n], mm.start_uses_old[j])
                if abs(d_now) > tc:  # break-away
                    self._stuck, self._sign = False, (1.0 if d_now > 0.0 else -1.0)
                    continue
                z[n + 2] = 0.0
                xs = mm.substeps_stuck[j].dot(z).reshape(-1, n)
                if mm.has_amp:
                    d = self._ksa * xs[:, -1]
                else:
                    d = self._ksa * np.where(mm.after_end_uses_old[j:], z[n], z[n + 1])
                over = np.abs(d) > tc
                first = int(over.argmax())  # the first sub-step end beyond T_c (argmax: 1 call, not 4)
                broke = bool(over[first])
                i = first if broke else ns - j - 1
                z[:n] = xs[i]
                z[1] = 0.0
                if broke:
                    events += 1
                    self._stuck, self._sign = False, (1.0 if d[i] > 0.0 else -1.0)
                j += i + 1
                continue
            s = self._sign
            z[n + 2] = -s * tc
            xs = mm.substeps_slip[j].dot(z).reshape(-1, n)
            bad = xs[:, 1] * s <= 0.0
            i = int(bad.argmax())
            if not bad[i]:
                z[:n] = xs[-1]
                break
            events += 1
            x0 = xs[i - 1] if i > 0 else z[:n].copy()
            z[:n] = self._crossing(x0, xs[i], j + i)
            j += i + 1
        self.events += events > 0
        self.y_mot = float(mm.c_mot @ z[:n])
        self.y_mir = float(mm.c_mir @ z[:n])

    def _crossing(self, x0: np.ndarray, x1: np.ndarray, jj: int) -> np.ndarray:
        """End state of sub-step ``jj``, in which omega_0 reaches zero: stick or reverse."""
        mm, tc, s = self._mm, self._tc, self._sign
        gfh = mm.gamma_friction
        g = float(gfh[1])  # d omega_0 / d f over one sub-step (> 0)
        w0, w1 = float(x0[1]), float(x1[1])
        theta = w0 / (w0 - w1) if w0 != w1 else 0.0
        d0 = self._drive(x0, mm.start_uses_old[jj])
        d1 = self._drive(x1, mm.end_uses_old[jj])
        if abs(d0 + theta * (d1 - d0)) <= tc:
            # stop: the constant friction over the sub-step that ends at omega_0 = 0
            f_req = min(max(-(w1 + g * s * tc) / g, -tc), tc)
            x = x1 + (f_req + s * tc) * gfh
            x[1] = 0.0
            self._stuck = True
            return x
        # reversal: friction -s tc before the crossing, +s tc after it
        x = x1 + (s * tc * (1.0 - 2.0 * theta) + s * tc) * gfh
        if float(x[1]) * s >= 0.0:  # the averaged friction did not complete the reversal
            x[1] = 0.0
            self._stuck = True
        else:
            self._sign = -s
        return x


class TwinBatchStepper:
    """Many :class:`TwinStepper` lanes advanced together, each exactly as alone.

    One sample of every lane is one stacked matrix product (``numpy.matmul`` over the
    lanes computes each lane's product as ``ndarray.dot`` does, bit for bit), the
    friction checks, saturation and encoder are elementwise array operations with the
    scalar engine's operations in its order, and a lane whose sample needs friction
    sub-steps (a stop, reversal or break-away: a few per cent of the samples) is handed
    to its own :class:`TwinStepper`, whose state is a row of the batch's. So every
    lane's numbers are the per-sample engine's, whatever the other lanes are
    (``tests/test_twin.py`` holds them equal bit for bit).

    Parameters
    ----------
    sampled : sequence of SampledTwin
        One per lane; they may differ in every parameter but the number of states.

    Attributes
    ----------
    y_mot, y_mir : ndarray, shape (L,)
        True motor and mirror positions at the current sample instant, rad.
    events : ndarray of int, shape (L,)
        Samples so far with a friction event, per lane.
    """

    _ddff_unchecked_methods = True  # called once a sample: no argument-binding wrapper

    def __init__(self, sampled: Sequence[SampledTwin]) -> None:
        lanes = [TwinStepper(s) for s in sampled]
        if not lanes:
            raise DDFFInputError("a batch needs at least one twin")
        n = lanes[0]._n
        if any(ln._n != n for ln in lanes):
            raise DDFFInputError("the twins of a batch must have the same number of states (modes, amplifier)")
        self._lanes, self._n = lanes, n
        self._z = np.zeros((len(lanes), n + 3))
        for i, ln in enumerate(lanes):
            ln._z = self._z[i]  # the lane's state is a row of the batch's: _substeps updates it in place
        self._m_slip = np.stack([ln._m_slip for ln in lanes])
        self._m_stk = np.stack([ln._m_stk for ln in lanes])
        self._tc = np.array([ln._tc for ln in lanes])
        self._ksa_abs = np.abs(np.array([ln._ksa for ln in lanes]))
        self._lim = np.array([np.inf if ln._lim is None else ln._lim for ln in lanes])
        q = np.array([ln._q for ln in lanes])
        self._q_on = q > 0.0
        self._q = np.where(self._q_on, q, 1.0)
        self._frictionless = self._tc == 0.0
        self._stuck = np.array([ln._stuck for ln in lanes])
        self._sign = np.ones(len(lanes))
        # the delay line: u[k-m-1] and u[k-m] of each lane's own m, in one window of commands
        m = np.array([s.delay[0] for s in sampled])
        width = int(np.max(m)) + 2
        self._hist = np.zeros((len(lanes), width))
        self._rows = np.arange(len(lanes))
        self._col_old, self._col_new = width - m - 2, width - m - 1
        amp = np.array([s.amp_decay is not None for s in sampled])
        self._amp = amp
        self._e1 = np.array([s.amp_decay[0] if s.amp_decay is not None else 0.0 for s in sampled])
        self._e2 = np.array([s.amp_decay[1] if s.amp_decay is not None else 0.0 for s in sampled])
        self._switch0 = np.array([s.switch_s == 0.0 for s in sampled])
        self.y_mot = np.zeros(len(lanes))
        self.y_mir = np.zeros(len(lanes))

    @property
    def events(self) -> np.ndarray:
        return np.array([ln.events for ln in self._lanes])

    def measure(self, y: np.ndarray) -> np.ndarray:
        """The encoders: each lane's :func:`quantize` (identity where its step is 0)."""
        return np.where(self._q_on, np.floor(y / self._q + 0.5) * self._q, y)

    def advance(self, u: np.ndarray) -> np.ndarray:
        """Hold each lane's command over one sample; return them after saturation."""
        lim = self._lim
        u = np.where(u > lim, lim, np.where(u < -lim, -lim, u))
        hist = self._hist
        hist[:, :-1] = hist[:, 1:]
        hist[:, -1] = u
        z, n = self._z, self._n
        u_old = hist[self._rows, self._col_old]
        u_new = hist[self._rows, self._col_new]
        z[:, n] = u_old
        z[:, n + 1] = u_new
        stuck = self._stuck & ~self._frictionless
        slipping = ~stuck & ~self._frictionless
        if slipping.any():
            z[slipping, n + 2] = -self._sign[slipping] * self._tc[slipping]
        v = np.matmul(self._m_slip, z[:, :, None])[:, :, 0]
        redo = np.zeros(z.shape[0], dtype=bool)
        if slipping.any():  # omega_0 at the sub-step ends: has the sign held?
            held = np.all(v[:, n + 2 :] * self._sign[:, None] > 0.0, axis=1)
            redo |= slipping & ~held
        if stuck.any():
            # _stays_stuck, lane by lane in array form
            i0 = z[:, n - 1]
            i1 = self._e1 * i0 + (1.0 - self._e1) * u_old
            i2 = self._e2 * i1 + (1.0 - self._e2) * u_new
            with_amp = np.maximum(np.maximum(np.abs(i0), np.abs(i1)), np.abs(i2)) * self._ksa_abs <= self._tc
            without = (self._switch0 | (np.abs(self._ksa_abs * u_old) <= self._tc)) & (
                np.abs(self._ksa_abs * u_new) <= self._tc
            )
            stays = np.where(self._amp, with_amp, without)
            redo |= stuck & ~stays
            keep = stuck & stays
            if keep.any():
                v[keep, : n + 2] = np.matmul(self._m_stk[keep], z[keep, :, None])[:, :, 0]
        ok = ~redo
        z[ok, :n] = v[ok, :n]
        self.y_mot[ok] = v[ok, n]
        self.y_mir[ok] = v[ok, n + 1]
        for i in np.flatnonzero(redo):
            ln = self._lanes[i]
            ln._stuck, ln._sign = bool(self._stuck[i]), float(self._sign[i])
            ln._substeps()
            self._stuck[i], self._sign[i] = ln._stuck, ln._sign
            self.y_mot[i], self.y_mir[i] = ln.y_mot, ln.y_mir
        return u


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
