"""Two-degree-of-freedom position loop of Fig. 3, simulated sample by sample.

Per sample ``t`` (the DSP's period ``T_s``)::

    y_mot(t)  measured at the sample instant (the plant's sensor: noise, quantization)
    e_mot(t)  = r(t) - y_mot(t)
    u(t)      = C(z) e_mot (t) + u_mff(t) + u_aff(t),     u_aff = F_a(z) r'
    u(t)      held by the DAC over [t, t+1) T_s and applied to the plant

``u_aff`` depends on ``r'`` only, so it is computed before the loop. The plant is either
a :class:`~ddff.closedloop.SampledPlant` -- a plant with its own sampled physics, such
as the digital twin :class:`ddff.twin.GalvoTwin` (the "true" galvano scanner, all its
effects) -- or any discrete LTI system (a :class:`DiscreteTF`, :class:`DelayedSystem` or
python-control object), so other modules can test against a linear "true" plant. This
module knows nothing of the twin's physics: it drives a SampledPlant only through the
protocol (its linear part, its noise, its per-sample stepper).

Three engines give the same answer on linear plants (the tests hold them to
python-control's ``forced_response``: within 2e-12 of the peak for ``"lti"`` and
``"sample"``, 3e-11 for ``"modal"``): ``"lti"`` builds the closed loop as one state-space
system (:func:`ddff.closedloop.closed_loop_ss`) and iterates it (linear only; exact
coefficients, so structural zeros such as those of the sensitivity at a rigid-body pole
stay exact); ``"modal"`` runs the same closed loop mode by mode in compiled recursions
(``ddff._lsim``), much faster on long records (benchmarks/README.md has the figures)
and equal to ``"lti"`` to about ``cond(V) eps`` of the peak, but where a response is
tiny -- an FRF of an integrating plant below ~200 Hz, say -- its relative accuracy is
~cond(V) eps instead of eps, so it is opt-in; ``"sample"`` runs the controller as a
direct-form-II-transposed difference equation and the plant's per-sample stepper (for
the twin: friction sub-steps, quantization and saturation).

Before simulating, the linear part of the loop is checked for stability (eigenvalues
of its closed-loop state space): an unstable loop is an :class:`UnstableLoopError`, not
a run that overflows.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ._checks import as_signal, checked_api, finite_float, positive_float
from ._compat import warn_renamed
from ._lsim import iterate_states, lsim_rows
from .closedloop import BatchSampledPlant, PlantStepper, SampledPlant, closed_loop_ss, is_sampled_plant
from .errors import DDFFInputError, UnstableLoopError
from .systems import DelayedSystem, DiscreteTF, as_discrete_tf, check_same_dt, is_control_system

__all__ = [
    "LoopRun",
    "simulate_loop",
    "simulate_loops",
    "closed_loop_ss",
    "SampledPlant",
    "PlantStepper",
    "STABILITY_TOLERANCE",
]

Engine = Literal["auto", "lti", "modal", "sample"]
_SIGNALS = ("r", "r_prime", "u_mff", "u_aff", "u", "y_mot", "y_mot_true", "y_mir", "y_mir_true", "e_mot")

#: A closed-loop pole radius up to ``1 + STABILITY_TOLERANCE`` counts as on the unit
#: circle, not unstable: a loop left open (C = 0) keeps the rigid body's double pole at
#: z = 1, which an eigenvalue solver returns only to ~sqrt(eps ||A||) when the matrix is
#: not triangular (measured: exactly 1 for the twin, 1 + 6.7e-8 for the canonical form
#: of the Table II model's delay-free part). A loop this close to the circle grows by at
#: most e^(1e-5 n) over n samples: slowly, never to an overflow.
STABILITY_TOLERANCE = 1e-5


@dataclass(frozen=True, eq=False)
class LoopRun:
    """One run of the Fig. 3 loop: every signal, one value per sample ``t = 0 .. n-1``.

    Attributes
    ----------
    dt : float
        Sample time in seconds.
    time_s : ndarray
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

    Raises
    ------
    DDFFInputError
        A bad ``dt``, or a signal that is not numeric or not of the length of ``time_s``.
    """

    dt: float
    time_s: np.ndarray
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
        object.__setattr__(self, "dt", positive_float("dt", self.dt))
        n = None
        for name in ("time_s",) + _SIGNALS:
            val = getattr(self, name)
            if val is None and name in ("y_mir", "y_mir_true"):
                continue
            # an array that owns its data and is read-only cannot change under us
            # (simulate_loop hands over its fresh results so); anything else is copied
            owned = isinstance(val, np.ndarray) and val.flags.owndata and not val.flags.writeable
            if owned and val.dtype == np.float64:
                arr = val
            else:
                try:
                    arr = np.array(val, dtype=float)
                except (TypeError, ValueError) as exc:
                    raise DDFFInputError(f"{name} must be an array of numbers, got {type(val).__name__}") from exc
            if n is None:
                n = arr.size
            if arr.shape != (n,):
                raise DDFFInputError(f"{name} must have shape ({n},), got {arr.shape}")
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.time_s.size)

    @property
    def t_s(self) -> np.ndarray:
        """Deprecated alias of :attr:`time_s` (removed in ddff 0.3)."""
        warn_renamed("LoopRun.t_s", "LoopRun.time_s")
        return self.time_s

    def plot(self, ax: Any = None, *, stroke_rad: float | None = None) -> Any:
        """Plot the position error(s) in urad against time in ms.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to plot (default: a new figure).
        stroke_rad : float, optional
            The target position: plot ``Y_r - y_mot`` (and ``Y_r - y_mir``) instead of
            ``e_mot``.

        Returns
        -------
        matplotlib Axes
        """
        import matplotlib.pyplot as plt

        if stroke_rad is not None:
            stroke_rad = finite_float("stroke_rad", stroke_rad)
        if ax is None:
            _, ax = plt.subplots()
        t_ms = self.time_s * 1e3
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
def _plant_ss(plant: SampledPlant | DiscreteTF, mirror: DiscreteTF | None) -> tuple[np.ndarray, ...]:
    """(A, B, C, D) of the plant with outputs [y_mot] or [y_mot, y_mir]."""
    if not isinstance(plant, DiscreteTF):
        return plant.linear_ss()
    a, b, c, d = plant.ss()
    if mirror is None:
        return a, b, c, d
    am, bm, cm, dm = mirror.ss()
    na, nm = a.shape[0], am.shape[0]
    aa = np.zeros((na + nm, na + nm))
    aa[:na, :na], aa[na:, na:] = a, am
    cc = np.zeros((2, na + nm))
    cc[0, :na], cc[1, na:] = c[0], cm[0]
    return aa, np.vstack([b, bm]), cc, np.vstack([d, dm])


def _run_lti(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Outputs (n_out, N) of ``x+ = A x + B w``, ``y = C x + D w`` from rest."""
    return iterate_states(a, b, c, w) + d @ w


_LOOP_CACHE: dict[tuple, tuple[np.ndarray, ...]] = {}
_LOOP_CACHE_SIZE = 256


def _checked_loop(plant_ss: tuple[np.ndarray, ...], ctrl: DiscreteTF) -> tuple[np.ndarray, ...]:
    """:func:`closed_loop_ss`, checked stable; cached on the coefficients (read-only arrays).

    A sweep runs each plant five times with one controller: the loop and its eigenvalues
    are computed once.
    """
    key = tuple((m.shape, m.tobytes()) for m in map(np.asarray, plant_ss)) + (
        ctrl.num.tobytes(),
        ctrl.den.tobytes(),
    )
    hit = _LOOP_CACHE.get(key)
    if hit is None:
        hit = closed_loop_ss(plant_ss, ctrl)
        _check_stable(hit[0])
        for m in hit:
            m.flags.writeable = False
        if len(_LOOP_CACHE) >= _LOOP_CACHE_SIZE:
            _LOOP_CACHE.pop(next(iter(_LOOP_CACHE)))
        _LOOP_CACHE[key] = hit
    return hit


def _check_stable(a_cl: np.ndarray) -> None:
    """UnstableLoopError when a closed-loop pole lies outside ``|z| <= 1 + STABILITY_TOLERANCE``."""
    poles = np.linalg.eigvals(a_cl) if a_cl.size else np.zeros(0)
    radius = float(np.max(np.abs(poles))) if poles.size else 0.0
    if not radius <= 1.0 + STABILITY_TOLERANCE:
        raise UnstableLoopError(
            f"the closed loop of plant and controller is unstable: its largest pole radius is |z| = {radius:.6g} "
            "(> 1); the response would grow without bound. Check the controller (gain, sign, sample time)"
        )


def _run_sample(stepper: Any, ctrl: DiscreteTF, r: np.ndarray, u_ff: np.ndarray, nmot: np.ndarray):
    """The per-sample engine from rest: a DF2T controller and the plant's stepper.

    ``r``, ``u_ff`` and ``nmot`` of shape (n,): one run of a :class:`PlantStepper`, in
    Python floats. Shape (L, n): L runs of a batch stepper
    (:meth:`BatchSampledPlant.batch_stepper`), each value an array of the L runs: the
    same operations in the same order, elementwise, so every run's numbers are those it
    has alone. Returns ``(u, y_meas, y_true, y_mir, events)``, the signals of the
    inputs' shape.
    """
    n_s = r.shape[-1]
    if r.ndim == 1:  # Python floats: far cheaper per operation than numpy scalars
        zero: Any = 0.0
        rows = (r.tolist(), u_ff.tolist(), nmot.tolist())
        outs: list[Any] = [[0.0] * n_s for _ in range(4)]
    else:
        zero = np.zeros(r.shape[0])  # shared: the states are replaced, never written in place
        rows = tuple(np.ascontiguousarray(x.T) for x in (r, u_ff, nmot))  # one row per sample
        outs = [np.empty((n_s, r.shape[0])) for _ in range(4)]
    nc = ctrl.order
    b = np.concatenate([ctrl.num, np.zeros(nc + 1 - ctrl.num.size)]).tolist()
    a = np.concatenate([ctrl.den, np.zeros(nc + 1 - ctrl.den.size)]).tolist()
    b0, b1, a1 = b[0], b[1:], a[1:]
    st_c = [zero] * (nc + 1)  # DF2T delay states (last one stays 0)
    rng_c = range(nc)
    advance, measure = stepper.advance, stepper.measure
    rl, ul, nl = rows
    u_out, y_meas, y_true, y_mir = outs
    for k in range(n_s):
        yt = stepper.y_mot
        y_true[k] = yt
        y_mir[k] = stepper.y_mir
        y = measure(yt + nl[k])
        y_meas[k] = y
        e = rl[k] - y
        uc = b0 * e + st_c[0]
        for i in rng_c:
            st_c[i] = b1[i] * e - a1[i] * uc + st_c[i + 1]
        u_out[k] = advance(uc + ul[k])
    if r.ndim == 1:
        return (np.array(u_out), np.array(y_meas), np.array(y_true), np.array(y_mir), stepper.events)
    return u_out.T, y_meas.T, y_true.T, y_mir.T, stepper.events


def _resolve_plant(plant: object, mirror: object) -> tuple[SampledPlant | DiscreteTF, DiscreteTF | None, float]:
    if is_sampled_plant(plant):
        if mirror is not None:
            raise DDFFInputError("mirror must be None when plant is a SampledPlant (it has its own mirror output)")
        return plant, None, float(plant.dt)
    if not (isinstance(plant, (DiscreteTF, DelayedSystem)) or is_control_system(plant)):
        raise DDFFInputError(
            "plant must be a SampledPlant (such as ddff.twin.GalvoTwin), a DiscreteTF, a DelayedSystem or a "
            f"discrete python-control system, got {type(plant).__name__}"
        )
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


def _noise(plant: SampledPlant, n_s: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The plant's measurement noise, checked: two finite arrays of ``n_s`` samples."""
    noise = plant.measurement_noise(n_s, rng)
    if not isinstance(noise, tuple) or len(noise) != 2:
        raise DDFFInputError("plant.measurement_noise(n, rng) must return a pair (noise on y_mot, noise on y_mir)")
    nmot = as_signal("plant.measurement_noise on y_mot", noise[0])
    nmir = as_signal("plant.measurement_noise on y_mir", noise[1])
    if nmot.size != n_s or nmir.size != n_s:
        raise DDFFInputError(
            f"plant.measurement_noise(n, rng) must return {n_s} samples each, got {nmot.size} and {nmir.size}"
        )
    return nmot, nmir


def _generator(rng: object) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    try:
        return np.random.default_rng(rng)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise DDFFInputError(f"rng must be a numpy Generator, an int seed >= 0 or None, got {rng!r}") from exc


def simulate_loop(
    plant: SampledPlant | DiscreteTF | DelayedSystem | Any,
    controller: DiscreteTF | Any,
    *,
    u_mff: object,
    r: object,
    r_prime: object = None,
    fa: DiscreteTF | Any = None,
    mirror: DiscreteTF | Any = None,
    rng: np.random.Generator | int | None = None,
    engine: Engine = "auto",
) -> LoopRun:
    """Simulate the 2-DoF loop of Fig. 3 from rest.

    Parameters
    ----------
    plant : SampledPlant, DiscreteTF, DelayedSystem or discrete python-control system
        The "true" plant ``P_mot``: a :class:`~ddff.closedloop.SampledPlant` such as
        :class:`ddff.twin.GalvoTwin`, or an LTI plant (a DelayedSystem contributes its
        full model).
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
        ``u -> y_mir`` for an LTI ``plant`` (a SampledPlant has its own); without it
        ``y_mir`` is None.
    rng : numpy Generator, int or None
        Seed or generator of the plant's measurement noise (``None``: fresh entropy, as
        :func:`numpy.random.default_rng`). Unused for LTI plants.
    engine : {"auto", "lti", "modal", "sample"}
        ``"auto"``: ``"lti"`` for LTI plants and linear SampledPlants (a twin without
        Coulomb friction, quantization and saturation), ``"sample"`` otherwise.
        ``"sample"`` needs a SampledPlant. ``"modal"``: the linear loop of ``"lti"``,
        simulated mode by mode (for long records; see the module docstring for its
        accuracy); it falls back to ``"lti"``'s iteration when the loop is not
        diagonalisable with a well-conditioned eigenvector matrix. An LTI ``mirror``
        lies outside the loop and is filtered from ``u`` on its exact coefficients.

    Returns
    -------
    LoopRun

    Raises
    ------
    DDFFInputError
        Bad signals (non-finite, not 1-D, lengths differ), missing ``r_prime``, a bad
        plant, controller, engine or ``rng``, or ``engine="lti"``/``"modal"`` on a
        nonlinear SampledPlant.
    UnstableLoopError
        The linear part of the closed loop has a pole outside the unit circle
        (beyond :data:`STABILITY_TOLERANCE`); the message gives its radius.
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
    return _run_prepared(_prepare(plant, controller, u_mff, r, r_prime, fa, mirror, rng, engine))


def simulate_loops(
    plants: Sequence[SampledPlant | DiscreteTF | DelayedSystem | Any],
    controller: DiscreteTF | Any,
    *,
    u_mff: object,
    r: object,
    r_prime: object = None,
    fa: DiscreteTF | Any | Sequence[DiscreteTF | Any | None] = None,
    rng: Sequence[np.random.Generator | int | None] | None = None,
) -> list[LoopRun]:
    """Many runs of one controller at once: run ``i`` is exactly
    ``simulate_loop(plants[i], controller, u_mff=u_mff[i], r=r[i], r_prime=r_prime[i],
    fa=fa[i], rng=rng[i])``, bit for bit.

    Nonlinear SampledPlants that offer a batch stepper (each a
    :class:`~ddff.closedloop.BatchSampledPlant`, as :class:`ddff.twin.GalvoTwin` is)
    and runs of one length are simulated together, one sample of all of them per step
    of the per-sample engine (the speed-up is measured by ``benchmarks/sweep_speed.py``).
    Any other run is simulated alone with the ``"auto"`` engine.

    Parameters
    ----------
    plants : sequence of plants
        One per run (as :func:`simulate_loop`'s ``plant``).
    controller : DiscreteTF or discrete python-control system
        ``C(z)``, the same for every run.
    u_mff, r : array_like, shape (n,) or (L, n)
        Model-based FF and reference: one row for all runs, or one row per run.
    r_prime : array_like, shape (n,) or (L, n), optional
        Delay-free reference (required where ``fa`` is given).
    fa : DiscreteTF, sequence of (DiscreteTF or None), or None
        One ``F_a`` for all runs, or one per run.
    rng : sequence of (Generator, int or None), optional
        One noise source per run (None: fresh entropy for each).

    Returns
    -------
    list of LoopRun
        In the order of ``plants``.

    Raises
    ------
    DDFFInputError
        As :func:`simulate_loop`, naming the run; or per-run arguments whose number is
        not ``len(plants)``.
    UnstableLoopError
        A run's closed loop is unstable (its index is in the message).
    """
    if isinstance(plants, (str, bytes)) or not isinstance(plants, Sequence):
        raise DDFFInputError(f"plants must be a sequence of plants (one per run), got {type(plants).__name__}")
    plants = list(plants)
    n_runs = len(plants)
    rows = {name: _per_run(name, val, n_runs) for name, val in (("u_mff", u_mff), ("r", r), ("r_prime", r_prime))}
    if fa is None or isinstance(fa, DiscreteTF) or is_control_system(fa):
        fas = [fa] * n_runs
    else:
        fas = list(fa)
        if len(fas) != n_runs:
            raise DDFFInputError(f"fa must be one filter or one per run ({n_runs}), got {len(fas)}")
    rngs = [None] * n_runs if rng is None else list(rng)
    if len(rngs) != n_runs:
        raise DDFFInputError(f"rng must give one generator or seed per run ({n_runs}), got {len(rngs)}")
    preps = []
    for i in range(n_runs):
        try:
            preps.append(
                _prepare(
                    plants[i],
                    controller,
                    rows["u_mff"][i],
                    rows["r"][i],
                    rows["r_prime"][i],
                    fas[i],
                    None,
                    rngs[i],
                    "auto",
                )
            )
        except (DDFFInputError, UnstableLoopError) as exc:
            raise type(exc)(f"run {i}: {exc}") from exc
    out: list[LoopRun | None] = [None] * n_runs
    groups: dict[tuple, list[int]] = {}
    for i, prep in enumerate(preps):
        batched = prep.engine == "sample" and isinstance(prep.plant, BatchSampledPlant)
        key = prep.plant.batch_key if batched else None
        if key is None:
            out[i] = _run_prepared(prep)
        else:
            groups.setdefault((type(prep.plant), key, prep.u_mff.size), []).append(i)
    for idx in groups.values():
        if len(idx) < _MIN_BATCH:  # a few runs: the scalar engine is faster
            for i in idx:
                out[i] = _run_prepared(preps[i])
            continue
        stepper = preps[idx[0]].plant.batch_stepper([preps[i].plant for i in idx])
        stack = [np.stack([getattr(preps[i], name) for i in idx]) for name in ("r", "u_ff", "nmot")]
        u, y_meas, y_true, y_mir, events = _run_sample(stepper, preps[idx[0]].ctrl, *stack)
        for j, i in enumerate(idx):
            out[i] = _finish(preps[i], u[j], y_meas[j], y_true[j], y_mir[j], int(events[j]))
    return out  # type: ignore[return-value]


#: Fewest runs simulated as one batch: a batched sample costs about as much as this many
#: runs simulated alone (``benchmarks/sweep_speed.py``).
_MIN_BATCH = 8


def _per_run(name: str, val: object, n_runs: int) -> list[object]:
    if val is None:
        return [None] * n_runs
    if isinstance(val, (list, tuple)) and len(val) == n_runs and all(np.ndim(v) == 1 for v in val):
        return list(val)  # one signal per run, lengths may differ (checked per run)
    try:
        arr = np.asarray(val, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DDFFInputError(f"{name} must be an array of numbers, got {type(val).__name__}") from exc
    if arr.ndim == 1:
        return [arr] * n_runs
    if arr.ndim != 2 or arr.shape[0] != n_runs:
        raise DDFFInputError(f"{name} must have shape (n,) or ({n_runs}, n), got {arr.shape}")
    return list(arr)


def _run_prepared(prep: _Prepared) -> LoopRun:
    if prep.engine == "lti":
        cl = prep.loop_ss if prep.mirror is None else closed_loop_ss(_plant_ss(prep.plant, prep.mirror), prep.ctrl)
        out = _run_lti(*cl, np.vstack([prep.r, prep.u_ff, prep.nmot]))
        u, y_true = out[0], out[1]
        y_mir_true = out[2] if out.shape[0] > 2 else None
        return _finish(prep, u, y_true + prep.nmot, y_true, y_mir_true, 0)
    if prep.engine == "modal":
        # an LTI mirror lies outside the loop (and its double pole at z = 1 would make
        # the closed loop defective): filter u through it on its exact coefficients
        out = lsim_rows(*prep.loop_ss, [prep.r, prep.u_ff, prep.nmot], prep.r.size)
        u, y_true = out[0], out[1]
        mir = prep.mirror
        y_mir_true = out[2] if len(out) > 2 else (None if mir is None else mir.filter(u, check=False))
        y_meas = y_true + prep.nmot if np.any(prep.nmot) else y_true  # one frozen array serves both
        return _finish(prep, u, y_meas, y_true, y_mir_true, 0)
    return _finish(prep, *_run_sample(prep.plant.stepper(), prep.ctrl, prep.r, prep.u_ff, prep.nmot))


@dataclass(frozen=True, eq=False)
class _Prepared:
    """One run's checked inputs, noise and engine (what every engine starts from)."""

    plant: Any
    mirror: DiscreteTF | None
    ctrl: DiscreteTF
    dt: float
    u_mff: np.ndarray
    r: np.ndarray
    r_prime: np.ndarray
    u_aff: np.ndarray
    u_ff: np.ndarray
    nmot: np.ndarray
    nmir: np.ndarray
    engine: str
    loop_ss: tuple[np.ndarray, ...]


def _prepare(
    plant: Any, controller: Any, u_mff: object, r: object, r_prime: object, fa: Any, mirror: Any, rng: Any, engine: Any
) -> _Prepared:
    p, mir, dt = _resolve_plant(plant, mirror)
    c = as_discrete_tf(controller, name="controller")
    check_same_dt(("plant", dt), ("controller", c.dt))
    fa_tf = None if fa is None else as_discrete_tf(fa, dt=dt, name="fa")
    um, rr, rp = _signals(u_mff, r, r_prime, fa)
    if not isinstance(engine, str) or engine not in ("auto", "lti", "modal", "sample"):
        raise DDFFInputError(f"engine must be 'auto', 'lti', 'modal' or 'sample', got {engine!r}")
    sampled = None if isinstance(p, DiscreteTF) else p
    if engine == "auto":
        engine = "lti" if sampled is None or sampled.is_linear else "sample"
    if engine == "sample" and sampled is None:
        raise DDFFInputError(f"engine='sample' needs a SampledPlant (such as a GalvoTwin), got {type(plant).__name__}")
    if engine in ("lti", "modal") and sampled is not None and not sampled.is_linear:
        raise DDFFInputError(
            f"engine={engine!r} needs a linear plant (for a twin: no Coulomb friction, quantization or "
            "saturation); use TwinParams.linear() or engine='sample'"
        )
    rng_gen = _generator(rng)
    # the loop without an LTI mirror (which lies outside it): stability, "modal" and "sample"
    loop_ss = _checked_loop(_plant_ss(p, None), c)
    u_aff = np.zeros(um.size) if fa_tf is None else fa_tf.filter(rp, name="r_prime")
    n_s = um.size
    if sampled is not None:
        nmot, nmir = _noise(sampled, n_s, rng_gen)
    else:
        nmot, nmir = np.zeros(n_s), np.zeros(n_s)
    return _Prepared(p, mir, c, dt, um, rr, rp, u_aff, um + u_aff, nmot, nmir, engine, loop_ss)


def _finish(
    prep: _Prepared,
    u: np.ndarray,
    y_meas: np.ndarray,
    y_true: np.ndarray,
    y_mir_true: np.ndarray | None,
    events: int,
) -> LoopRun:
    nmir = prep.nmir
    y_mir = None if y_mir_true is None else (y_mir_true + nmir if np.any(nmir) else y_mir_true)
    n_s = prep.u_mff.size
    time_s, e_mot = np.arange(n_s) * prep.dt, prep.r - y_meas
    for arr in (time_s, e_mot, prep.u_aff, u, y_meas, y_true, y_mir, y_mir_true):  # handed to LoopRun uncopied
        if arr is not None and arr.flags.owndata:
            arr.flags.writeable = False
    return LoopRun(
        dt=prep.dt,
        time_s=time_s,
        r=prep.r,
        r_prime=prep.r_prime,
        u_mff=prep.u_mff,
        u_aff=prep.u_aff,
        u=u,
        y_mot=y_meas,
        y_mot_true=y_true,
        y_mir=y_mir,
        y_mir_true=y_mir_true,
        e_mot=e_mot,
        engine=prep.engine,
        friction_events=int(events),
    )


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
