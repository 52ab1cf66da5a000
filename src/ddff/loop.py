"""Two-degree-of-freedom position loop of Fig. 3, simulated sample by sample.

Per sample ``t`` (the DSP's period ``T_s``)::

    y_mot(t)  measured at the sample instant (encoder: noise, quantization)
    e_mot(t)  = r(t) - y_mot(t)
    u(t)      = C(z) e_mot (t) + u_mff(t) + u_aff(t),     u_aff = F_a(z) r'
    u(t)      held by the DAC over [t, t+1) T_s and applied to the plant

``u_aff`` depends on ``r'`` only, so it is computed before the loop. The plant is either
a :class:`ddff.twin.GalvoTwin` (the "true" galvano scanner, all its effects) or any
discrete LTI system (a :class:`DiscreteTF`, :class:`DelayedSystem` or python-control
object), so other modules can test against a linear "true" plant.

Three engines give the same answer on linear plants (tests hold them to python-control's
``forced_response`` within 1e-9): ``"lti"`` builds the closed loop as one state-space
system and iterates it (linear only; exact coefficients, so structural zeros such as
those of the sensitivity at a rigid-body pole stay exact); ``"modal"`` runs the same
closed loop mode by mode in compiled recursions (``ddff._lsim``; benchmarks/README.md:
~80x faster than python-control's ``forced_response`` on 100,000 samples and equal to it
to ~1e-11 of the peak, but where a response is tiny -- an FRF of an integrating plant
below ~200 Hz, say -- its relative accuracy is ~cond(V) eps instead of eps, so it is
opt-in); ``"sample"`` runs the controller as a direct-form-II-transposed difference
equation and the twin's per-sample integrator (friction sub-steps, quantization and
saturation).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ._checks import as_signal
from ._lsim import iterate_states, lsim_rows
from .errors import DDFFInputError
from .systems import DelayedSystem, DiscreteTF, as_discrete_tf, check_same_dt
from .twin import GalvoTwin, measurement_noise

__all__ = ["LoopRun", "simulate_loop", "closed_loop_ss"]

Engine = Literal["auto", "lti", "modal", "sample"]
_SIGNALS = ("r", "r_prime", "u_mff", "u_aff", "u", "y_mot", "y_mot_true", "y_mir", "y_mir_true", "e_mot")


@dataclass(frozen=True, eq=False)
class LoopRun:
    """One run of the Fig. 3 loop: every signal, one value per sample ``t = 0 .. n-1``.

    Attributes
    ----------
    dt : float
        Sample time in seconds.
    t_s : ndarray
        Sample instants ``t dt`` in seconds.
    r, r_prime, u_mff : ndarray
        The inputs (rad, rad, V); ``r_prime`` is zeros when no ``F_a`` was given.
    u_aff : ndarray
        Additive FF input ``F_a(z) r'`` in V (zeros without ``F_a``).
    u : ndarray
        Command sent to the plant in V (after the twin's saturation, if any).
    y_mot : ndarray
        Measured motor position in rad (encoder: noise and quantization included).
    y_mot_true : ndarray
        True motor position at the sample instants, rad.
    y_mir, y_mir_true : ndarray or None
        Measured (PSD noise) and true mirror position, rad; None when the plant has
        no mirror output.
    e_mot : ndarray
        Tracking error ``r - y_mot`` in rad (what the controller sees).
    engine : str
        ``"lti"``, ``"modal"`` or ``"sample"``.
    friction_events : int
        Samples with a friction event (stop, reversal or break-away), which the twin
        resolves on its sub-step grid (0 for LTI plants).
    """

    dt: float
    t_s: np.ndarray
    r: np.ndarray
    r_prime: np.ndarray
    u_mff: np.ndarray
    u_aff: np.ndarray
    u: np.ndarray
    y_mot: np.ndarray
    y_mot_true: np.ndarray
    y_mir: np.ndarray | None
    y_mir_true: np.ndarray | None
    e_mot: np.ndarray
    engine: str = "lti"
    friction_events: int = 0

    def __post_init__(self) -> None:
        n = np.asarray(self.t_s).size
        for name in ("t_s",) + _SIGNALS:
            val = getattr(self, name)
            if val is None and name in ("y_mir", "y_mir_true"):
                continue
            # an array that owns its data and is read-only cannot change under us
            # (simulate_loop hands over its fresh results so); anything else is copied
            owned = isinstance(val, np.ndarray) and val.flags.owndata and not val.flags.writeable
            arr = val if owned and val.dtype == np.float64 else np.array(val, dtype=float)
            if arr.shape != (n,):
                raise DDFFInputError(f"{name} must have shape ({n},), got {arr.shape}")
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.t_s.size)

    def plot(self, ax: Any = None, *, stroke_rad: float | None = None) -> Any:
        """Plot the position error(s) in urad (``Y_r - y`` if ``stroke_rad`` is given, else ``e_mot``)."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots()
        t_ms = self.t_s * 1e3
        if stroke_rad is None:
            ax.plot(t_ms, self.e_mot * 1e6, label="e_mot = r - y_mot")
        else:
            ax.plot(t_ms, (stroke_rad - self.y_mot) * 1e6, label="Y_r - y_mot")
            if self.y_mir is not None:
                ax.plot(t_ms, (stroke_rad - self.y_mir) * 1e6, label="Y_r - y_mir")
        ax.set_xlabel("time [ms]")
        ax.set_ylabel("error [urad]")
        ax.legend()
        return ax


# --------------------------------------------------------------------------- helpers
def _tf_to_ss(tf: DiscreteTF) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Controllable canonical state space of a DiscreteTF (its coefficients as given).

    ``H = (b_0 + ... + b_n z^-n) / (1 + a_1 z^-1 + ... + a_n z^-n)``: ``D = b_0``, first
    row of ``A`` is ``-a``, ``B = e_1``, ``C = b[1:] - a[1:] b_0`` (as scipy's tf2ss,
    without its rescaling of tiny leading coefficients).
    """
    n = tf.order
    b = np.concatenate([tf.num, np.zeros(n + 1 - tf.num.size)])
    a = np.concatenate([tf.den, np.zeros(n + 1 - tf.den.size)])
    am = np.zeros((n, n))
    if n:
        am[0, :] = -a[1:]
        am[1:, :-1] = np.eye(n - 1)
    bm = np.zeros((n, 1))
    if n:
        bm[0, 0] = 1.0
    cm = (b[1:] - a[1:] * b[0]).reshape(1, n)
    return am, bm, cm, np.array([[b[0]]])


def _plant_ss(plant: Any, mirror: DiscreteTF | None) -> tuple[np.ndarray, ...]:
    """(A, B, C, D) of the plant with outputs [y_mot] or [y_mot, y_mir]."""
    if isinstance(plant, GalvoTwin):
        return plant.linear_ss()
    a, b, c, d = _tf_to_ss(plant)
    if mirror is None:
        return a, b, c, d
    am, bm, cm, dm = _tf_to_ss(mirror)
    na, nm = a.shape[0], am.shape[0]
    aa = np.zeros((na + nm, na + nm))
    aa[:na, :na], aa[na:, na:] = a, am
    cc = np.zeros((2, na + nm))
    cc[0, :na], cc[1, na:] = c[0], cm[0]
    return aa, np.vstack([b, bm]), cc, np.vstack([d, dm])


def closed_loop_ss(
    plant_ss: tuple[np.ndarray, ...], controller: DiscreteTF
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """State space of Fig. 3 closed around the first plant output.

    Parameters
    ----------
    plant_ss : (A, B, C, D)
        Discrete plant, one input ``u``, outputs ``[y_mot, (y_mir)]``; the loop is closed
        on row 0.
    controller : DiscreteTF
        ``C(z)``.

    Returns
    -------
    (A, B, C, D)
        Inputs ``[r, u_ff, n]`` (reference, total feedforward ``u_mff + u_aff``,
        measurement noise on ``y_mot``); outputs ``[u, y_mot_true, (y_mir_true)]``.

    Raises
    ------
    DDFFInputError
        If the loop is algebraic with ``1 + D_C D_P = 0``.
    """
    ap, bp, cp, dp = (np.atleast_2d(np.asarray(m, dtype=float)) for m in plant_ss)
    ac, bc, cc, dc = _tf_to_ss(controller)
    npl, nc = ap.shape[0], ac.shape[0]
    dcs, dps = float(dc[0, 0]), float(dp[0, 0])
    den = 1.0 + dcs * dps
    if abs(den) < 1e-12:
        raise DDFFInputError(f"the loop is algebraic and singular: 1 + D_C D_P = {den!r}")
    g = 1.0 / den
    # u = Ku X + Lu w,  w = [r, u_ff, n]
    ku = g * np.hstack([-dcs * cp[0:1], cc])
    lu = g * np.array([[dcs, 1.0, -dcs]])
    # e_meas = r - (Cp xp + Dp u) - n
    ke = -np.hstack([cp[0:1], np.zeros((1, nc))]) - dps * ku
    le = np.array([[1.0, 0.0, -1.0]]) - dps * lu
    a = np.zeros((npl + nc, npl + nc))
    a[:npl, :npl] = ap
    a = a + np.vstack([bp, np.zeros((nc, 1))]) @ ku + np.vstack([np.zeros((npl, 1)), bc]) @ ke
    a[npl:, npl:] += ac
    b = np.vstack([bp @ lu, bc @ le])
    ky = np.hstack([cp, np.zeros((cp.shape[0], nc))]) + dp @ ku
    c = np.vstack([ku, ky])
    d = np.vstack([lu, dp @ lu])
    return a, b, c, d


def _run_lti(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Outputs (n_out, N) of ``x+ = A x + B w``, ``y = C x + D w`` from rest."""
    return iterate_states(a, b, c, w) + d @ w


class _TwinStepper:
    """Per-sample integrator of a :class:`GalvoTwin` (mutable; one per simulation).

    ``y_mot`` / ``y_mir`` are the true outputs at the current sample instant;
    :meth:`advance` holds a command over one sample and moves to the next instant.

    Friction (``docs/twin.md``): while the shaft slips with sign ``s`` the Coulomb
    torque ``-s T_c`` is a constant input and the whole sample is one exact matrix
    product; the sign of ``omega_0`` is checked at the end of every sub-step. If it
    changes (or the shaft is stuck), the sample is redone on the sub-step grid: exactly
    up to the sub-step of the crossing; there the shaft sticks if the drive torque at
    the crossing is within ``T_c`` (the held friction that ends the sub-step at
    ``omega_0 = 0`` is applied), else it reverses (friction averaged over the sub-step
    with the crossing fraction). While stuck, ``omega_0 = 0`` and the net torque is
    zero (exact matrices); break-away is detected at sub-step ends.
    """

    __slots__ = (
        "_mm",
        "_n",
        "_z",
        "_hist",
        "_tc",
        "_ksa",
        "_lim",
        "_stuck",
        "_sign",
        "_m_slip",
        "_m_stk",
        "y_mot",
        "y_mir",
        "events",
    )

    def __init__(self, twin: GalvoTwin) -> None:
        p, mm = twin.params, twin._sampled
        self._mm, self._n, self._m_slip, self._m_stk = mm, mm["n"], mm["m_slip"], mm["m_stk"]
        self._z = np.zeros(self._n + 3)  # [state, u_old, u_new, friction torque]
        m = mm["delay"][0]
        self._hist: deque[float] = deque([0.0] * (m + 2), maxlen=m + 2)
        self._tc, self._ksa, self._lim = p.coulomb_friction_nm, p.ksa_nm_per_v, p.u_limit_v
        self._stuck = self._tc > 0.0  # starts at rest
        self._sign = 1.0
        self.y_mot = self.y_mir = 0.0
        self.events = 0  # samples with a stop, reversal or break-away

    def advance(self, u: float) -> float:
        """Hold command ``u`` (V) over one sample; return it after saturation."""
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
            v = self._m_slip @ z
        elif self._stuck:
            if not self._stays_stuck(z[n], z[n + 1]):
                self._substeps()
                return u
            v = self._m_stk @ z
        else:
            s = self._sign
            z[n + 2] = -s * tc
            v = self._m_slip @ z
            w = v[n + 2 :]
            if not ((w.min() > 0.0) if s > 0.0 else (w.max() < 0.0)):
                self._substeps()
                return u
        z[:n] = v[:n]
        self.y_mot = float(v[n])
        self.y_mir = float(v[n + 1])
        return u

    def _stays_stuck(self, u_old: float, u_new: float) -> bool:
        """True if the drive torque stays within ``T_c`` over the whole sample."""
        tc, ksa, mm = self._tc, abs(self._ksa), self._mm
        if mm["amp"]:  # first-order lag: monotone on each constant-input interval
            e1, e2 = mm["amp_decay"]
            i0 = float(self._z[self._n - 1])
            i1 = e1 * i0 + (1.0 - e1) * u_old
            i2 = e2 * i1 + (1.0 - e2) * u_new
            return max(abs(i0), abs(i1), abs(i2)) * ksa <= tc
        return (mm["tb"] == 0.0 or abs(ksa * u_old) <= tc) and abs(ksa * u_new) <= tc

    def _drive(self, x: np.ndarray, uses_old: bool) -> float:
        """Drive torque ``K_sa i_amp`` (``K_sa u`` without the lag) at a sub-step boundary."""
        if self._mm["amp"]:
            return self._ksa * float(x[-1])
        return self._ksa * float(self._z[self._n] if uses_old else self._z[self._n + 1])

    def _substeps(self) -> None:
        """Integrate one sample on the sub-step grid with stick/slip events."""
        mm, n, tc, z = self._mm, self._n, self._tc, self._z
        ns = len(mm["stack_slip"])
        events = 0
        j = 0
        while j < ns:
            if self._stuck:
                d_now = self._drive(z[:n], mm["start_uses_old"][j])
                if abs(d_now) > tc:  # break-away
                    self._stuck, self._sign = False, (1.0 if d_now > 0.0 else -1.0)
                    continue
                z[n + 2] = 0.0
                xs = (mm["stack_stk"][j] @ z).reshape(-1, n)
                if mm["amp"]:
                    d = self._ksa * xs[:, -1]
                else:
                    d = self._ksa * np.where(mm["after_end_uses_old"][j:], z[n], z[n + 1])
                over = np.flatnonzero(np.abs(d) > tc)
                i = int(over[0]) if over.size else ns - j - 1
                z[:n] = xs[i]
                z[1] = 0.0
                if over.size:
                    events += 1
                    self._stuck, self._sign = False, (1.0 if d[i] > 0.0 else -1.0)
                j += i + 1
                continue
            s = self._sign
            z[n + 2] = -s * tc
            xs = (mm["stack_slip"][j] @ z).reshape(-1, n)
            bad = np.flatnonzero(xs[:, 1] * s <= 0.0)
            if bad.size == 0:
                z[:n] = xs[-1]
                break
            i = int(bad[0])
            events += 1
            x0 = xs[i - 1] if i > 0 else z[:n].copy()
            z[:n] = self._crossing(x0, xs[i], j + i)
            j += i + 1
        self.events += events > 0
        self.y_mot = float(mm["c_mot"] @ z[:n])
        self.y_mir = float(mm["c_mir"] @ z[:n])

    def _crossing(self, x0: np.ndarray, x1: np.ndarray, jj: int) -> np.ndarray:
        """End state of sub-step ``jj``, in which omega_0 reaches zero: stick or reverse."""
        mm, tc, s = self._mm, self._tc, self._sign
        gfh = mm["gfh"]
        g = float(gfh[1])  # d omega_0 / d f over one sub-step (> 0)
        w0, w1 = float(x0[1]), float(x1[1])
        theta = w0 / (w0 - w1) if w0 != w1 else 0.0
        d0 = self._drive(x0, mm["start_uses_old"][jj])
        d1 = self._drive(x1, mm["end_uses_old"][jj])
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


def _run_sample(twin: GalvoTwin, ctrl: DiscreteTF, r: np.ndarray, u_ff: np.ndarray, nmot: np.ndarray):
    """The per-sample engine: DF2T controller in floats + the twin's stepper."""
    n_s = r.size
    nc = ctrl.order
    b = np.concatenate([ctrl.num, np.zeros(nc + 1 - ctrl.num.size)]).tolist()
    a = np.concatenate([ctrl.den, np.zeros(nc + 1 - ctrl.den.size)]).tolist()
    b0, b1, a1 = b[0], b[1:], a[1:]
    st_c = [0.0] * (nc + 1)  # DF2T delay states (last one stays 0)
    rng_c = range(nc)
    q = twin.params.encoder_resolution_rad
    stepper = _TwinStepper(twin)
    advance = stepper.advance
    floor = math.floor
    rl, ul, nl = r.tolist(), u_ff.tolist(), nmot.tolist()
    y_meas, y_true, y_mir, u_out = [0.0] * n_s, [0.0] * n_s, [0.0] * n_s, [0.0] * n_s
    for k in range(n_s):
        yt = stepper.y_mot
        y_true[k] = yt
        y_mir[k] = stepper.y_mir
        y = yt + nl[k]
        if q:
            y = floor(y / q + 0.5) * q
        y_meas[k] = y
        e = rl[k] - y
        uc = b0 * e + st_c[0]
        for i in rng_c:
            st_c[i] = b1[i] * e - a1[i] * uc + st_c[i + 1]
        u_out[k] = advance(uc + ul[k])
    return (np.array(u_out), np.array(y_meas), np.array(y_true), np.array(y_mir), stepper.events)


def _resolve_plant(plant: Any, mirror: Any) -> tuple[Any, DiscreteTF | None, float]:
    if isinstance(plant, GalvoTwin):
        if mirror is not None:
            raise DDFFInputError("mirror must be None when plant is a GalvoTwin (it has its own mirror output)")
        return plant, None, plant.dt
    if isinstance(plant, DelayedSystem):
        plant = plant.full
    p = as_discrete_tf(plant, name="plant")
    m = None if mirror is None else as_discrete_tf(mirror, dt=p.dt, name="mirror")
    return p, m, p.dt


def _signals(u_mff: object, r: object, r_prime: object, fa: object) -> tuple[np.ndarray, ...]:
    um = as_signal("u_mff", u_mff)
    rr = as_signal("r", r)
    if rr.size != um.size:
        raise DDFFInputError(f"r must have the same length as u_mff ({um.size} samples), got {rr.size}")
    if r_prime is None:
        if fa is not None:
            raise DDFFInputError("r_prime is required when fa is given (u_aff = F_a(z) r')")
        rp = np.zeros(um.size)
    else:
        rp = as_signal("r_prime", r_prime)
        if rp.size != um.size:
            raise DDFFInputError(f"r_prime must have the same length as u_mff ({um.size} samples), got {rp.size}")
    return um, rr, rp


def simulate_loop(
    plant: Any,
    controller: Any,
    *,
    u_mff: object,
    r: object,
    r_prime: object = None,
    fa: Any = None,
    mirror: Any = None,
    rng: np.random.Generator | int | None = None,
    engine: Engine = "auto",
) -> LoopRun:
    """Simulate the 2-DoF loop of Fig. 3 from rest.

    Parameters
    ----------
    plant : GalvoTwin, DiscreteTF, DelayedSystem or discrete python-control system
        The "true" plant ``P_mot`` (a DelayedSystem contributes its full model).
    controller : DiscreteTF or discrete python-control system
        Feedback controller ``C(z)``, same sample time as the plant.
    u_mff : array_like, shape (n,)
        Model-based FF input in V; sample 0 is ``t = 0``.
    r : array_like, shape (n,)
        Position reference in rad (``P~ u_mff``).
    r_prime : array_like, shape (n,), optional
        Delay-free reference ``r' = P~' u_mff``; required when ``fa`` is given.
    fa : DiscreteTF or discrete python-control system, optional
        Additive FF ``F_a(z)``; ``u_aff = F_a r'``. None: ``u_aff = 0``.
    mirror : DiscreteTF or control system, optional
        ``u -> y_mir`` for an LTI ``plant`` (a twin has its own); without it ``y_mir``
        is None.
    rng : numpy Generator, int or None
        Seed or generator of the twin's measurement noise (``None``: fresh entropy, as
        :func:`numpy.random.default_rng`). Unused for LTI plants.
    engine : {"auto", "lti", "modal", "sample"}
        ``"auto"``: ``"lti"`` for LTI plants and twins without Coulomb friction,
        quantization and saturation, ``"sample"`` otherwise. ``"sample"`` needs a twin.
        ``"modal"``: the linear loop of ``"lti"``, simulated mode by mode (for long
        records: 100,000 samples in ~16 ms; see the module docstring for its accuracy);
        it falls back to ``"lti"``'s iteration when the loop is not diagonalisable
        with a well-conditioned eigenvector matrix. An LTI ``mirror`` lies outside
        the loop and is filtered from ``u`` on its exact coefficients.

    Returns
    -------
    LoopRun

    Raises
    ------
    DDFFInputError
        Bad signals (non-finite, not 1-D, lengths differ), missing ``r_prime``, a bad
        engine, or ``engine="lti"``/``"modal"`` on a nonlinear twin.
    SampleTimeError
        Plant, controller, ``fa`` and ``mirror`` do not share one sample time.

    Examples
    --------
    >>> import numpy as np
    >>> from ddff import ModalPlant
    >>> from ddff.feedback import default_feedback
    >>> from ddff.loop import simulate_loop
    >>> from ddff.twin import GalvoTwin
    >>> model = ModalPlant().discretize(20e-6)
    >>> u = np.zeros(200); u[:10] = 1e-2; u[10:20] = -1e-2
    >>> run = simulate_loop(GalvoTwin(), default_feedback(), u_mff=u, r=model.filter(u), rng=0)
    >>> run.engine, run.y_mot.shape
    ('sample', (200,))
    """
    p, mir, dt = _resolve_plant(plant, mirror)
    c = as_discrete_tf(controller, name="controller")
    check_same_dt(("plant", dt), ("controller", c.dt))
    fa_tf = None if fa is None else as_discrete_tf(fa, dt=dt, name="fa")
    um, rr, rp = _signals(u_mff, r, r_prime, fa)
    if engine not in ("auto", "lti", "modal", "sample"):
        raise DDFFInputError(f"engine must be 'auto', 'lti', 'modal' or 'sample', got {engine!r}")
    twin = p if isinstance(p, GalvoTwin) else None
    if engine == "auto":
        engine = "lti" if twin is None or twin.params.is_linear else "sample"
    if engine == "sample" and twin is None:
        raise DDFFInputError(f"engine='sample' needs a GalvoTwin plant, got {type(plant).__name__}")
    if engine in ("lti", "modal") and twin is not None and not twin.params.is_linear:
        raise DDFFInputError(
            f"engine={engine!r} needs a linear twin (no Coulomb friction, quantization or saturation); "
            "use TwinParams.linear() or engine='sample'"
        )
    u_aff = np.zeros(um.size) if fa_tf is None else fa_tf.filter(rp, name="r_prime")
    u_ff = um + u_aff
    n_s = um.size
    if twin is not None:
        nmot, nmir = measurement_noise(twin.params, n_s, np.random.default_rng(rng))
    else:
        nmot, nmir = np.zeros(n_s), np.zeros(n_s)
    events = 0
    if engine == "lti":
        cl = closed_loop_ss(_plant_ss(p, mir), c)
        out = _run_lti(*cl, np.vstack([rr, u_ff, nmot]))
        u, y_true = out[0], out[1]
        y_mir_true = out[2] if out.shape[0] > 2 else None
        y_meas = y_true + nmot
    elif engine == "modal":
        # an LTI mirror lies outside the loop (and its double pole at z = 1 would make
        # the closed loop defective): filter u through it on its exact coefficients
        out = lsim_rows(*closed_loop_ss(_plant_ss(p, None), c), [rr, u_ff, nmot], n_s)
        u, y_true = out[0], out[1]
        y_mir_true = out[2] if len(out) > 2 else (None if mir is None else mir._filter_unchecked(u))
        y_meas = y_true + nmot if np.any(nmot) else y_true  # one frozen array serves both
    else:
        u, y_meas, y_true, y_mir_true, events = _run_sample(twin, c, rr, u_ff, nmot)
    y_mir = None if y_mir_true is None else (y_mir_true + nmir if np.any(nmir) else y_mir_true)
    t_s, e_mot = np.arange(n_s) * dt, rr - y_meas
    for arr in (t_s, e_mot, u_aff, u, y_meas, y_true, y_mir, y_mir_true):  # handed to LoopRun uncopied
        if arr is not None and arr.flags.owndata:
            arr.flags.writeable = False
    return LoopRun(
        dt=dt,
        t_s=t_s,
        r=rr,
        r_prime=rp,
        u_mff=um,
        u_aff=u_aff,
        u=u,
        y_mot=y_meas,
        y_mot_true=y_true,
        y_mir=y_mir,
        y_mir_true=y_mir_true,
        e_mot=e_mot,
        engine=engine,
        friction_events=events,
    )
