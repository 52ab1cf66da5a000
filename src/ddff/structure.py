"""Two-degree-of-freedom structures beyond the paper's: where ``r``, ``u_ff`` and F_a's input come from.

If every command of the loop comes from one trajectory signal ``x`` through known LTI
filters -- the reference ``r = G_r x``, the feedforward ``u_ff = G_u x`` and F_a's input
``s = G_s x`` -- then a run measured with ``F_a(rho_0)`` active is

``y_0 = P S (C G_r + G_u + F_a(rho_0) G_s) x``,   ``S = (1 + C P)^-1``,

and, all SISO operators commuting, ``P S s = G_s (C G_r + G_u + F_a(rho_0) G_s)^-1 y_0``:
the unknown plant drops out and ``y_hat(rho) = y_0 + Q (rho - rho_0)`` with
``Q = [Psi_i (P S s)]`` stays exact (``docs/design.md``, "Any two-degree-of-freedom
structure"). The paper's structure is ``G_r = P~``, ``G_u = 1``, ``G_s = P~'``
(:meth:`FeedforwardStructure.paper`). The common industrial one is a motion profile
``p``: ``r = p``, ``u_ff = K Delta^2 p / T_s^2`` and F_a fed by ``p`` or by the
acceleration.

Each filter is kept as a product of factors, so that factors the blocks share (the
rigid-body poles of ``P~`` in ``G_r`` and ``G_s``) cancel exactly in the prediction
filter.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._checks import ROUNDOFF, as_signal, checked_api, finite_float, integer, positive_float, side
from .errors import DDFFInputError
from .systems import DelayedSystem, DiscreteTF, as_discrete_tf, check_same_dt

__all__ = ["FeedforwardStructure", "check_structure", "point_to_point", "STRUCTURE_RTOL"]

#: Largest relative residual of a structure check that is accepted: loose enough for
#: signals logged in float32 or filtered by another implementation (~1e-7), tight enough
#: for a wrong structure (F_a fed by r instead of r': ~1e-3).
STRUCTURE_RTOL = 1e-5


def _as_filter(name: str, value: Any, dt: float | None) -> tuple[DiscreteTF, ...]:
    """One filter as a tuple of factors: a DiscreteTF, a DelayedSystem (its two factors),
    a python-control system or a ``(num, den)`` tuple of z^-1 coefficients."""
    if isinstance(value, DelayedSystem):
        factors: tuple[DiscreteTF, ...] = (value.delay_free, value.dead_time)
    elif isinstance(value, tuple) and len(value) == 2 and not isinstance(value[0], DiscreteTF):
        if dt is None:
            raise DDFFInputError(f"{name}: a (num, den) tuple needs the sample time: give another filter as a system")
        factors = (DiscreteTF(value[0], value[1], dt),)
    elif isinstance(value, (list, tuple)) and value and all(isinstance(v, DiscreteTF) for v in value):
        factors = tuple(value)
    else:
        factors = (as_discrete_tf(value, dt=dt, name=name),)
    for i, f in enumerate(factors):
        check_same_dt((name, factors[0].dt), (f"{name} factor {i}", f.dt))
    return factors


def _product(factors: Sequence[DiscreteTF]) -> DiscreteTF:
    out = factors[0]
    for f in factors[1:]:
        out = out * f
    return out


@dataclass(frozen=True, eq=False)
class FeedforwardStructure:
    """Where the loop's commands come from: ``r = G_r x``, ``u_ff = G_u x``, ``s = G_s x``.

    Parameters
    ----------
    reference : DiscreteTF, DelayedSystem, control system or (num, den)
        ``G_r``: trajectory ``x`` -> position reference ``r``.
    feedforward : DiscreteTF, DelayedSystem, control system or (num, den)
        ``G_u``: ``x`` -> the feedforward command added to the controller output.
    fa_input : DiscreteTF, DelayedSystem, control system or (num, den)
        ``G_s``: ``x`` -> the input signal of ``F_a``.

    paper_model : DelayedSystem, optional
        Set by :meth:`paper` only: the design then takes the paper's own path (the
        same numbers as ``model=``).

    A ``(num, den)`` tuple holds z^-1 coefficients and takes the sample time of the
    other filters (at least one must be a system). A DelayedSystem keeps its two factors
    apart (exact cancellation of shared poles).

    Examples
    --------
    >>> import numpy as np
    >>> import ddff
    >>> from ddff.structure import FeedforwardStructure
    >>> model = ddff.ModalPlant().discretize(20e-6)
    >>> paper = FeedforwardStructure.paper(model)              # G_r = P~, G_u = 1, G_s = P~'
    >>> k, ts = 5.4e-4, 20e-6                                  # V per rad/s^2, s
    >>> accel = (np.array([1.0, -2.0, 1.0]) / ts**2, [1.0])    # Delta^2 / Ts^2
    >>> profile = FeedforwardStructure(ddff.DiscreteTF([1.0], [1.0], ts), (k * accel[0], [1.0]), accel)
    >>> paper.dt, profile.dt
    (2e-05, 2e-05)
    """

    reference: Any
    feedforward: Any
    fa_input: Any
    paper_model: DelayedSystem | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        systems = [v for v in (self.reference, self.feedforward, self.fa_input) if not isinstance(v, tuple)]
        if not systems:
            raise DDFFInputError("FeedforwardStructure: at least one filter must be a system (to know the sample time)")
        first = systems[0]
        dt = first.dt if isinstance(first, (DiscreteTF, DelayedSystem)) else as_discrete_tf(first, name="filter").dt
        for name in ("reference", "feedforward", "fa_input"):
            object.__setattr__(self, name, _as_filter(name, getattr(self, name), dt))
        check_same_dt(("reference", self.reference[0].dt), ("feedforward", self.feedforward[0].dt))
        check_same_dt(("reference", self.reference[0].dt), ("fa_input", self.fa_input[0].dt))

    @classmethod
    def paper(cls, model: DelayedSystem) -> FeedforwardStructure:
        """The paper's structure (Fig. 3): ``G_r = P~``, ``G_u = 1``, ``G_s = P~'``.

        Parameters
        ----------
        model : DelayedSystem
            The design model with its dead time kept apart.

        Returns
        -------
        FeedforwardStructure
        """
        if not isinstance(model, DelayedSystem):
            raise DDFFInputError(f"model must be a ddff.DelayedSystem, got {type(model).__name__}")
        one = DiscreteTF([1.0], [1.0], model.dt)
        return cls(model, one, model.delay_free, paper_model=model)

    @property
    def dt(self) -> float:
        """Sample time in seconds."""
        return float(self.reference[0].dt)

    def tf(self, which: str) -> DiscreteTF:
        """One filter as a single transfer function.

        Parameters
        ----------
        which : {"reference", "feedforward", "fa_input"}
            The filter.

        Returns
        -------
        DiscreteTF
        """
        if which not in ("reference", "feedforward", "fa_input"):
            raise DDFFInputError(f"which must be 'reference', 'feedforward' or 'fa_input', got {which!r}")
        return _product(getattr(self, which))

    def signals(self, x: object) -> dict[str, np.ndarray]:
        """``r``, ``u_ff`` and F_a's input for the trajectory ``x`` (zero initial state).

        Parameters
        ----------
        x : array_like, shape (n,)
            The trajectory signal.

        Returns
        -------
        dict
            ``{"r": ..., "u_ff": ..., "fa_input": ...}``.
        """
        return {
            "r": self.tf("reference").filter(x, name="x"),
            "u_ff": self.tf("feedforward").filter(x, name="x"),
            "fa_input": self.tf("fa_input").filter(x, name="x"),
        }


def check_structure(
    structure: FeedforwardStructure,
    r: object,
    *,
    u_ff: object = None,
    fa_input: object = None,
    rtol: float = STRUCTURE_RTOL,
) -> dict[str, float]:
    """Verify logged command signals against the declared structure.

    With one trajectory behind all of them, ``G_r u_ff = G_u r`` and
    ``G_r s = G_s r`` (the filters commute, the loop starts at rest): no inverse, no
    trajectory needed. The relative residual is ``max |G_r u - G_u r| / max |G_u r|``.

    Parameters
    ----------
    structure : FeedforwardStructure
        The declared structure (the paper's: ``u_ff`` is ``u_mff``, F_a's input ``r'``).
    r : array_like, shape (n,)
        The logged position reference.
    u_ff, fa_input : array_like, shape (n,), optional
        The logged feedforward command and F_a's input signal (what is given is checked).
    rtol : float
        Largest accepted relative residual (default :data:`STRUCTURE_RTOL`).

    Returns
    -------
    dict of str to float
        The relative residual of each signal checked.

    Raises
    ------
    DDFFInputError
        A residual above ``rtol``, with its value and the likely cause.
    """
    if not isinstance(structure, FeedforwardStructure):
        raise DDFFInputError(
            f"structure must be a FeedforwardStructure (e.g. FeedforwardStructure.paper(model)), "
            f"got {type(structure).__name__}"
        )
    rtol = positive_float("rtol", rtol)
    g_r, g_u, g_s = (structure.tf(w) for w in ("reference", "feedforward", "fa_input"))
    r_arr = as_signal("r", r)
    out: dict[str, float] = {}
    for name, signal_, g in (("u_ff", u_ff, g_u), ("fa_input", fa_input, g_s)):
        if signal_ is None:
            continue
        s = as_signal(name, signal_)
        if s.shape != r_arr.shape:
            raise DDFFInputError(f"{name} must have the {r_arr.size} samples of r, got shape {s.shape}")
        lhs, rhs = g_r.filter(s, name=name), g.filter(r_arr, name="r")
        scale = float(np.max(np.abs(rhs))) or 1.0
        res = float(np.max(np.abs(lhs - rhs))) / scale
        out[name] = res
        # lhs - rhs is a difference of signals of magnitude max(|lhs|, |rhs|), good to ROUNDOFF
        # of it: a residual within that of rtol is at rtol (accepted, the limit is inclusive)
        tol = ROUNDOFF * max(float(np.max(np.abs(lhs))), scale) / scale
        if not side(res, rtol, tol) <= 0:
            hint = ""
            if name == "fa_input":
                s_peak = float(np.max(np.abs(s))) or 1.0
                alt = float(np.max(np.abs(s - r_arr))) / s_peak
                alt_tol = ROUNDOFF * max(s_peak, float(np.max(np.abs(r_arr)))) / s_peak
                if side(alt, 10 * rtol, alt_tol) < 0:
                    hint = "; F_a's input looks like r itself, not the declared signal (r' in the paper's structure?)"
            raise DDFFInputError(
                f"{name} does not follow the declared structure: relative residual {res:.3g} of "
                f"G_r {name} - G {'u' if name == 'u_ff' else 's'} r (accepted up to {rtol:g}){hint}"
            )
    return out


def point_to_point(stroke: float, move_samples: int, n_samples: int) -> np.ndarray:
    """A minimum-jerk point-to-point trajectory ``x``: rest at 0, rest at ``stroke`` after ``move_samples``.

    ``x[k] = stroke (10 t^3 - 15 t^4 + 6 t^5)``, ``t = k / move_samples`` clipped to
    ``[0, 1]``: position, velocity and acceleration are continuous, so an acceleration
    feedforward ``K Delta^2 x / T_s^2`` has no steps. ``ddff simulate`` drives the
    ``"filters"`` structure with it (a condition's stroke and target settling time).

    Parameters
    ----------
    stroke : float
        Final position, in the axis' unit.
    move_samples : int
        Samples from the start to the end of the move (>= 1).
    n_samples : int
        Length of the signal (>= 1).

    Returns
    -------
    ndarray, shape (n_samples,)

    Examples
    --------
    >>> from ddff.structure import point_to_point
    >>> x = point_to_point(1.0, 4, 6)
    >>> [round(float(v), 4) for v in x]
    [0.0, 0.1035, 0.5, 0.8965, 1.0, 1.0]
    """
    stroke = finite_float("stroke", stroke)
    m = integer("move_samples", move_samples, minimum=1)
    n = integer("n_samples", n_samples, minimum=1)
    t = np.clip(np.arange(n) / m, 0.0, 1.0)
    return stroke * t**3 * (10.0 + t * (-15.0 + 6.0 * t))


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
