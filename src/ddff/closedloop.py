"""The closed loop of Fig. 3: what a plant must provide, its state space, its poles.

One builder for the loop ``u = C(z) (r - y_mot) + u_ff`` closed around a plant:

* :class:`SampledPlant` / :class:`PlantStepper` -- the typed protocol a plant with its
  own sampled physics satisfies (the digital twin :class:`ddff.twin.GalvoTwin` does):
  an exact linear part, measurement noise and a per-sample integrator. Discrete LTI
  plants (:class:`DiscreteTF`, :class:`DelayedSystem`, python-control discrete systems)
  need none of it. :class:`BatchSampledPlant` adds steppers that run many such plants
  at once (:func:`ddff.loop.simulate_loops`).
* :func:`closed_loop_ss` -- the closed loop as one discrete state-space system.
* :func:`loop_denominator` / :func:`closed_loop_poles` -- the characteristic polynomial
  ``A_c prod A_i + B_c prod B_i`` of ``1 + C P`` as a sum of products of the blocks' own
  coefficients, and its roots (expanded exactly, roots polished in ~57-digit fixed point: ``ddff._exact``).

:mod:`ddff.loop` simulates the loop built here, :mod:`ddff.margins` reports its margins.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ._checks import checked_api, sequence_of
from ._exact import exact_poly, roots_z, to_float
from .errors import DDFFInputError
from .systems import (
    DelayedSystem,
    DiscreteTF,
    as_discrete_tf,
    check_same_dt,
    eigenvalues_on_circle,
    is_control_system,
    poles_on_circle,
)

__all__ = [
    "PlantStepper",
    "SampledPlant",
    "BatchSampledPlant",
    "is_sampled_plant",
    "closed_loop_ss",
    "loop_denominator",
    "closed_loop_poles",
]

StateSpace = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


@runtime_checkable
class PlantStepper(Protocol):
    """Per-sample integrator of a :class:`SampledPlant` (mutable; one per simulation).

    The loop engine reads ``y_mot`` / ``y_mir`` at each sample instant, turns the noisy
    ``y_mot`` into the measurement with :meth:`measure`, computes the command and hands
    it to :meth:`advance`, which moves the plant to the next sample instant.

    Attributes
    ----------
    y_mot, y_mir : float
        True motor and mirror positions at the current sample instant, rad (0 at rest).
    events : int
        Samples so far in which something happened that the linear part does not
        describe (for the twin: a friction stop, reversal or break-away).
    """

    y_mot: float
    y_mir: float
    events: int

    def advance(self, u: float) -> float:
        """Hold ``u`` (V) over one sample and move to the next sample instant.

        Parameters
        ----------
        u : float
            The command computed for this sample, V.

        Returns
        -------
        float
            The command actually applied (after saturation, say).
        """
        ...

    def measure(self, y: float) -> float:
        """The sensor: the measured ``y_mot`` from the true one plus noise (quantization, say).

        Parameters
        ----------
        y : float
            ``y_mot`` plus measurement noise, rad.

        Returns
        -------
        float
            What the controller sees, rad.
        """
        ...


@runtime_checkable
class SampledPlant(Protocol):
    """A plant that brings its own sampled physics (the digital twin is one).

    Recognised structurally: any object with these members is one (``isinstance``
    checks their presence; the signatures are for type checkers).

    Attributes
    ----------
    dt : float
        Sample time in seconds.
    is_linear : bool
        True when the plant is exactly its linear part plus noise (:meth:`linear_ss`),
        so the state-space engines may replace the per-sample one.
    """

    @property
    def dt(self) -> float: ...

    @property
    def is_linear(self) -> bool: ...

    def linear_ss(self) -> StateSpace:
        """Exact discrete ``(A, B, C, D)`` of the linear part, ``u -> [y_mot, y_mir]``.

        Returns
        -------
        (A, B, C, D) : tuple of ndarray
            One input; outputs ``y_mot`` (row 0, the one the loop is closed on) and
            ``y_mir`` (row 1).
        """
        ...

    def freqresp(self, freq_hz: Any) -> np.ndarray:
        """Sampled frequency response of the linear part ``u -> y_mot`` (rad/V).

        Parameters
        ----------
        freq_hz : float or array_like
            Frequencies in Hz.

        Returns
        -------
        ndarray of complex
        """
        ...

    def measurement_noise(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Measurement noise on ``y_mot`` (before :meth:`PlantStepper.measure`) and ``y_mir``.

        Parameters
        ----------
        n : int
            Number of samples.
        rng : numpy.random.Generator
            Source of the noise.

        Returns
        -------
        (ndarray, ndarray)
            Shape (n,) each, rad.
        """
        ...

    def stepper(self) -> PlantStepper:
        """A fresh per-sample integrator, at rest.

        Returns
        -------
        PlantStepper
        """
        ...


@runtime_checkable
class BatchSampledPlant(SampledPlant, Protocol):
    """A :class:`SampledPlant` whose steppers can run many plants at once (the twin is one).

    :func:`ddff.loop.simulate_loops` groups the runs of plants with equal
    :attr:`batch_key` (and one type) and simulates each group with one
    :meth:`batch_stepper`, each run exactly as its own :meth:`SampledPlant.stepper` would.
    """

    @property
    def batch_key(self) -> Hashable | None:
        """Plants of one type with equal keys can share a :meth:`batch_stepper`.

        Returns
        -------
        hashable or None
            ``None``: this plant is not batched (it runs alone).
        """
        ...

    def batch_stepper(self, plants: Sequence[Any], /) -> Any:
        """One integrator of several plants at rest (a static method may serve).

        Parameters
        ----------
        plants : sequence of BatchSampledPlant
            Of this type, all with this :attr:`batch_key`.

        Returns
        -------
        stepper
            :class:`PlantStepper`'s members on arrays, one element per plant:
            ``y_mot``, ``y_mir`` and ``events`` of shape (L,), ``advance`` and
            ``measure`` taking and returning arrays of shape (L,).
        """
        ...


def is_sampled_plant(obj: object) -> bool:
    """True if ``obj`` is a :class:`SampledPlant` instance (a class with the members is not).

    Parameters
    ----------
    obj : object
        Anything.

    Returns
    -------
    bool
    """
    return not isinstance(obj, type) and isinstance(obj, SampledPlant)


# --------------------------------------------------------------------------- state space
def _check_plant_ss(plant_ss: object) -> StateSpace:
    """``plant_ss`` as four finite float matrices of consistent shapes, one input."""
    if not isinstance(plant_ss, (tuple, list)) or len(plant_ss) != 4:
        raise DDFFInputError(f"plant_ss must be a tuple (A, B, C, D), got {type(plant_ss).__name__}")
    mats = []
    for name, m in zip("ABCD", plant_ss, strict=True):
        try:
            arr = np.atleast_2d(np.asarray(m, dtype=float))
        except (TypeError, ValueError) as exc:
            raise DDFFInputError(f"plant_ss {name} must be a matrix of numbers, got {type(m).__name__}") from exc
        if arr.ndim != 2 or not np.all(np.isfinite(arr)):
            raise DDFFInputError(f"plant_ss {name} must be a finite 2-D matrix, got shape {arr.shape}")
        mats.append(arr)
    a, b, c, d = mats
    n = a.shape[0]
    if a.shape != (n, n) or b.shape != (n, 1) or c.shape[1:] != (n,) or c.shape[0] < 1 or d.shape != (c.shape[0], 1):
        raise DDFFInputError(
            "plant_ss must have shapes A (n, n), B (n, 1), C (p, n), D (p, 1) with p >= 1 (one input), "
            f"got {a.shape}, {b.shape}, {c.shape}, {d.shape}"
        )
    return a, b, c, d


def _controller(controller: object) -> DiscreteTF:
    if is_sampled_plant(controller):
        raise DDFFInputError(
            f"controller must be a DiscreteTF or a discrete python-control system, got {type(controller).__name__} "
            "(a plant; the plant is the first argument)"
        )
    return as_discrete_tf(controller, name="controller")


def closed_loop_ss(plant_ss: StateSpace, controller: DiscreteTF) -> StateSpace:
    """State space of Fig. 3 closed around the first plant output.

    Parameters
    ----------
    plant_ss : (A, B, C, D)
        Discrete plant, one input ``u``, outputs ``[y_mot, (y_mir)]``; the loop is closed
        on row 0.
    controller : DiscreteTF or discrete python-control system
        ``C(z)``.

    Returns
    -------
    (A, B, C, D)
        Inputs ``[r, u_ff, n]`` (reference, total feedforward ``u_mff + u_aff``,
        measurement noise on ``y_mot``); outputs ``[u, y_mot_true, (y_mir_true)]``.

    Raises
    ------
    DDFFInputError
        Matrices of inconsistent shapes, a bad controller, or an algebraic loop with
        ``1 + D_C D_P = 0``.

    Examples
    --------
    >>> from ddff.closedloop import closed_loop_ss
    >>> from ddff.feedback import default_feedback
    >>> from ddff.twin import GalvoTwin
    >>> a, b, c, d = closed_loop_ss(GalvoTwin().linear_ss(), default_feedback())
    >>> a.shape, b.shape, c.shape     # 8 plant + 6 controller states
    ((14, 14), (14, 3), (3, 14))
    """
    ap, bp, cp, dp = _check_plant_ss(plant_ss)
    ac, bc, cc, dc = _controller(controller).ss()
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


# --------------------------------------------------------------------------- poles
def loop_denominator(plant_factors: Sequence[DiscreteTF], controller: DiscreteTF) -> list[list[np.ndarray]]:
    """The characteristic polynomial of ``1 + C P`` as a sum of products of coefficients.

    For ``P = prod_i B_i / A_i`` and ``C = B_c / A_c`` (polynomials in ``z^-1``) the
    closed-loop poles are the roots of ``A_c prod A_i + B_c prod B_i``. Returned
    unexpanded, so that :func:`ddff._exact.exact_poly` expands it exactly from the
    blocks' own coefficients (a product of factors is better conditioned than the
    product's rounded coefficients).

    Parameters
    ----------
    plant_factors : sequence of DiscreteTF
        The plant as a product of factors, e.g. ``(P~', dead_time)`` of a
        :class:`DelayedSystem`; at least one.
    controller : DiscreteTF
        ``C(z)``, same sample time.

    Returns
    -------
    list of two lists of ndarray
        ``[[controller.den, f1.den, f2.den, ...], [controller.num, f1.num, f2.num, ...]]``.

    Raises
    ------
    DDFFInputError
        No factor, or an argument that is not a DiscreteTF.
    SampleTimeError
        The sample times differ.

    Examples
    --------
    >>> from ddff import DiscreteTF
    >>> from ddff._exact import exact_poly, to_float
    >>> from ddff.closedloop import loop_denominator
    >>> p = DiscreteTF([0.0, 0.5], [1.0, -1.0], 1e-3)      # 0.5 z^-1 / (1 - z^-1)
    >>> c = DiscreteTF([1.0], [1.0], 1e-3)                  # C = 1
    >>> to_float(exact_poly(loop_denominator([p], c))).tolist()   # 1 - z^-1 + 0.5 z^-1
    [1.0, -0.5]
    """
    if not isinstance(controller, DiscreteTF):
        raise DDFFInputError(f"controller must be a DiscreteTF, got {type(controller).__name__}")
    if isinstance(plant_factors, DiscreteTF):
        raise DDFFInputError("plant_factors must be a sequence of DiscreteTF, got DiscreteTF")
    factors = list(sequence_of("plant_factors", plant_factors, DiscreteTF))
    if not factors:
        raise DDFFInputError("plant_factors must hold at least one DiscreteTF, got none")
    check_same_dt(("controller", controller.dt), *((f"plant_factors[{i}]", f.dt) for i, f in enumerate(factors)))
    return [[controller.den] + [f.den for f in factors], [controller.num] + [f.num for f in factors]]


def _plant_factors(plant: object) -> tuple[DiscreteTF, ...]:
    """The LTI ``plant`` as a product of factors (see :func:`loop_denominator`).

    Parameters
    ----------
    plant : DiscreteTF, DelayedSystem or discrete python-control system
        A DelayedSystem gives ``(delay_free, dead_time)``, anything else one factor.

    Returns
    -------
    tuple of DiscreteTF

    Raises
    ------
    DDFFInputError
        ``plant`` is none of these.
    """
    if isinstance(plant, DelayedSystem):
        return (plant.delay_free, plant.dead_time)
    if isinstance(plant, DiscreteTF) or is_control_system(plant):
        return (as_discrete_tf(plant, name="plant"),)
    raise DDFFInputError(
        "plant must be a SampledPlant (such as ddff.twin.GalvoTwin), a DiscreteTF, a DelayedSystem or a "
        f"discrete python-control system, got {type(plant).__name__}"
    )


def closed_loop_poles(plant: object, controller: object) -> np.ndarray:
    """Poles of the loop ``1 + C P`` closed around the plant, complex, in the z-plane.

    Parameters
    ----------
    plant : SampledPlant, DiscreteTF, DelayedSystem or discrete python-control system
        An LTI plant gives the roots of the exact expansion of
        :func:`loop_denominator` (a DelayedSystem factor by factor: ``delay_free``,
        ``dead_time``), polished on the exact polynomial and rounded, plus one pole at
        ``z = 0`` for each vanishing trailing coefficient; a :class:`SampledPlant` gives the
        eigenvalues of :func:`closed_loop_ss` of its linear part.
    controller : DiscreteTF or discrete python-control system
        ``C(z)``, same sample time.

    Returns
    -------
    ndarray of complex
        Real poles first, then the pairs (upper half-plane members, then their
        conjugates) for an LTI plant; in the order of :func:`numpy.linalg.eigvals`
        for a SampledPlant.

    Raises
    ------
    DDFFInputError
        Unsupported argument types, or an algebraic loop with ``1 + D_C D_P = 0``.
    SampleTimeError
        Plant and controller have different sample times.

    Examples
    --------
    >>> from ddff import DiscreteTF
    >>> from ddff.closedloop import closed_loop_poles
    >>> p = DiscreteTF([0.0, 0.5], [1.0, -1.0], 1e-3)      # integrator
    >>> closed_loop_poles(p, DiscreteTF([1.0], [1.0], 1e-3)).tolist()
    [(0.5+0j)]
    """
    c = _controller(controller)
    if is_sampled_plant(plant):
        check_same_dt(("plant", float(plant.dt)), ("controller", c.dt))
        return np.linalg.eigvals(closed_loop_ss(plant.linear_ss(), c)[0]).astype(complex)
    factors = _plant_factors(plant)
    products = loop_denominator(factors, c)
    chi = exact_poly(products)
    if chi[0] == 0:
        raise DDFFInputError("the loop is algebraic and singular: 1 + D_C D_P = 0")
    degree = max(sum(f.size for f in prod) - len(prod) for prod in products)
    poles = roots_z(chi)
    return np.concatenate([poles, np.zeros(degree - poles.size, complex)])


def closed_loop_is_stable(plant: object, controller: object) -> tuple[bool, np.ndarray]:
    """``(stable, poles)``: every closed-loop pole strictly inside ``|z| < 1``, and the poles.

    A pole on the unit circle to round-off is the boundary case, not inside, whichever side
    of it the computed one fell on: judged on the exact loop polynomial for an LTI plant
    (:func:`ddff.systems.poles_on_circle`), on the closed-loop matrix for a
    :class:`SampledPlant` (:func:`ddff.systems.eigenvalues_on_circle`).
    """
    poles = closed_loop_poles(plant, controller)
    if not np.all(np.abs(poles) < 1.0):
        return False, poles
    c = _controller(controller)
    if is_sampled_plant(plant):
        on = eigenvalues_on_circle(closed_loop_ss(plant.linear_ss(), c)[0], poles)
    else:
        on = poles_on_circle(to_float(exact_poly(loop_denominator(_plant_factors(plant), c))), poles)
    return not bool(np.any(on)), poles


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
