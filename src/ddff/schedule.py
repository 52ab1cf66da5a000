"""F_a scheduled on the stroke: ``rho(s) = sum_j phi_j(s) theta_j``.

One data-driven feedforward for a family of moves (``docs/joint.md``). The parameters of
``F_a`` are a linear combination of a few smooth functions of the stroke ``s``; the
combination's coefficients ``theta_j`` (one vector of N + 1 per function) are what the
joint design (:func:`ddff.design_joint`) finds, linear in the unknowns, so the exact
prediction and the same solver apply. Each ``theta_j`` satisfies ``F_a(1) = 0`` on its
own, so ``rho(s)`` does for every ``s``.

The functions are powers of ``x = ln(s / s_ref)``: ``"1"`` (x^0), ``"log"`` (x),
``"log2"`` (x^2). Why the logarithm: the moves of a positioning job span a factor of
ten and more in stroke, and what changes with the stroke is the move's shape (its
duration grows roughly with the square root of the stroke, Table I's settling times go
24, 32, 36 samples for 0.5, 1, 2 mrad) -- changes per octave rather than per micro-radian;
in ``ln s`` a schedule treats 0.5 -> 1 mrad like 1 -> 2 mrad, and beyond the learned
strokes a straight line in ``ln s`` extrapolates slowly and monotonically, where a
polynomial in ``s`` runs away. ``s_ref`` (the geometric mean of the learned strokes)
centres ``x`` for conditioning. The default is ``("1", "log")``: two functions need two
distinct strokes, and with three runs leave one degree of freedom to average over;
``("1", "log", "log2")`` with three strokes interpolates the per-stroke designs exactly
(the joint problem then decouples) and extrapolates worse (measured in ``docs/joint.md``).

The C header (``ddff export --format c``) evaluates the same formula
(``tests/test_schedule.py`` compiles it and compares it with :meth:`StrokeSchedule.rho`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._checks import as_array, checked_api, positive_float
from .errors import DDFFInputError

__all__ = ["StrokeSchedule", "SCHEDULE_FUNCTIONS", "DEFAULT_SCHEDULE"]

#: The functions a schedule may use, with the power of ``ln(s / s_ref)`` each one is.
SCHEDULE_FUNCTIONS: dict[str, int] = {"1": 0, "log": 1, "log2": 2}
#: The functions of a schedule when none are named.
DEFAULT_SCHEDULE: tuple[str, ...] = ("1", "log")


def check_functions(functions: object, name: str = "schedule") -> tuple[str, ...]:
    """The schedule's function names, checked: distinct, known, "1" among them."""
    if isinstance(functions, str) or not isinstance(functions, (list, tuple)) or not functions:
        known = list(SCHEDULE_FUNCTIONS)
        raise DDFFInputError(f"{name} must be a list of function names from {known}, got {functions!r}")
    out = tuple(functions)
    bad = [f for f in out if not isinstance(f, str) or f not in SCHEDULE_FUNCTIONS]
    if bad:
        raise DDFFInputError(f"{name}: unknown function(s) {bad}; known: {list(SCHEDULE_FUNCTIONS)}")
    if len(set(out)) != len(out):
        raise DDFFInputError(f"{name}: a function is named twice in {list(out)}")
    if "1" not in out:
        raise DDFFInputError(f"{name} must contain '1' (the constant part of F_a), got {list(out)}")
    return out


def basis_values(functions: Sequence[str], stroke_rad: float | np.ndarray, stroke_ref_rad: float) -> np.ndarray:
    """``phi_j(s)`` for each function (rows) and stroke (columns; a scalar stroke gives shape (J,))."""
    s = as_array("stroke_rad", stroke_rad)
    if np.any(~np.isfinite(s)) or np.any(s <= 0.0):
        raise DDFFInputError(f"stroke_rad must be > 0 (the move's length), got {stroke_rad!r}")
    x = np.log(s / stroke_ref_rad)
    return np.stack([x ** SCHEDULE_FUNCTIONS[f] if SCHEDULE_FUNCTIONS[f] else np.ones_like(x) for f in functions])


@dataclass(frozen=True, eq=False)
class StrokeSchedule:
    """``rho(s) = sum_j phi_j(s) theta_j`` with ``phi_j`` powers of ``ln(s / s_ref)``.

    Parameters
    ----------
    functions : sequence of str
        Names from :data:`SCHEDULE_FUNCTIONS` (``"1"``, ``"log"``, ``"log2"``), "1" included.
    stroke_ref_rad : float
        ``s_ref`` (> 0), in the axis' position unit.
    coefficients : array_like, shape (J, N + 1)
        ``theta_j``, one row per function.

    Examples
    --------
    >>> from ddff.schedule import StrokeSchedule
    >>> sch = StrokeSchedule(("1", "log"), 1e-3, [[1.0, -1.0], [0.5, -0.5]])
    >>> sch.rho(1e-3).tolist(), sch.rho(1e-3 * 2.718281828459045).round(12).tolist()
    ([1.0, -1.0], [1.5, -1.5])
    """

    functions: tuple[str, ...]
    stroke_ref_rad: float
    coefficients: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "functions", check_functions(self.functions, "functions"))
        object.__setattr__(self, "stroke_ref_rad", positive_float("stroke_ref_rad", self.stroke_ref_rad))
        try:
            c = np.array(self.coefficients, dtype=float)
        except (TypeError, ValueError) as exc:
            got = self.coefficients
            raise DDFFInputError(f"coefficients must be a (J, N+1) array of numbers, got {got!r}") from exc
        if c.ndim != 2 or c.shape[0] != len(self.functions) or c.shape[1] < 2 or not np.all(np.isfinite(c)):
            raise DDFFInputError(
                f"coefficients must be finite, shape ({len(self.functions)}, N+1) with N >= 1, got shape {c.shape}"
            )
        c.flags.writeable = False
        object.__setattr__(self, "coefficients", c)

    @property
    def n_params(self) -> int:
        """N + 1, the parameters of F_a."""
        return int(self.coefficients.shape[1])

    def values(self, stroke_rad: float | np.ndarray) -> np.ndarray:
        """``phi_j(s)``: shape (J,) for one stroke, (J, K) for K strokes.

        Parameters
        ----------
        stroke_rad : float or array_like
            The stroke(s) ``s``, each a finite number > 0.

        Returns
        -------
        ndarray
            Shape (J,) for a scalar stroke, (J, K) for K strokes.
        """
        return basis_values(self.functions, stroke_rad, self.stroke_ref_rad)

    def rho(self, stroke_rad: float) -> np.ndarray:
        """``rho(s)``, the N + 1 parameters of F_a for a move of stroke ``s``.

        Parameters
        ----------
        stroke_rad : float
            The stroke ``s`` (> 0), in the axis' position unit.

        Returns
        -------
        ndarray, shape (N + 1,)
            ``sum_j phi_j(s) theta_j``.
        """
        phi = self.values(positive_float("stroke_rad", stroke_rad))
        return phi @ self.coefficients

    def to_dict(self) -> dict[str, Any]:
        """The FA.json ``"schedule"`` entry."""
        return {
            "functions": list(self.functions),
            "stroke_ref_rad": self.stroke_ref_rad,
            "coefficients": self.coefficients.tolist(),
        }

    @classmethod
    def from_dict(cls, doc: Any, where: str = "schedule") -> StrokeSchedule:
        """From an FA.json ``"schedule"`` entry (errors name ``where``).

        Parameters
        ----------
        doc : dict
            ``{"functions": [...], "stroke_ref_rad": f, "coefficients": [[...], ...]}``,
            as :meth:`to_dict` writes it (other keys are ignored).
        where : str, default "schedule"
            What the messages call ``doc``.

        Returns
        -------
        StrokeSchedule
        """
        if not isinstance(doc, dict) or not {"functions", "stroke_ref_rad", "coefficients"} <= set(doc):
            raise DDFFInputError(f"{where} must have functions, stroke_ref_rad and coefficients, got {doc!r}")
        try:
            return cls(doc["functions"], doc["stroke_ref_rad"], doc["coefficients"])
        except DDFFInputError as exc:
            raise DDFFInputError(f"{where}: {exc}") from exc


def reference_stroke(strokes: Sequence[float]) -> float:
    """``s_ref``: the geometric mean of the learned strokes (centres ``ln(s / s_ref)``)."""
    s = np.asarray(strokes, dtype=float)
    return float(math.exp(float(np.mean(np.log(s)))))


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
