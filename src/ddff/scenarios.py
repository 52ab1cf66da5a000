"""The paper's operating conditions C1-C3 (Table I), windows (Table III), results (Table IV).

Table I (target specifications) and Table III (evaluation windows) are missing from the
extracted paper; the values (in :mod:`ddff.paper`) are derived in ``docs/paper-notes.md``,
"Conditions (Table I)" and "Evaluation window (Table III)". The target settling times bound
Table IV's measured times and give the quoted response frequencies 1.39-2.08 kHz; the
strokes are **estimates** (not recoverable from the text) and can be overridden with
:func:`get_condition`. In a linear loop the stroke only scales every signal, so it
matters only through the +-13.2 urad test and nonlinearities.
"""

from __future__ import annotations

import bisect
import dataclasses
import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from ._checks import checked_api, integer, positive_float
from .errors import DDFFInputError
from .metrics import SETTLING_BAND_RAD, PositioningMetrics, evaluate
from .paper import CONDITIONS_TABLE1, SAMPLE_TIME_S, TABLE4, WINDOW_LENGTH_SAMPLES
from .plant import check_dt
from .systems import DelayedSystem, check_same_dt

if TYPE_CHECKING:
    from .deadbeat import DeadbeatFF

#: Largest stroke a condition may have, in the axis' position unit. Signals are in SI
#: base units (rad, m): 1e6 rad is 160,000 turns and 1e6 m a thousand kilometres, so no
#: axis moves that far; a larger number is a unit mistake (urad typed as rad...), and
#: squaring it (RMS, costs) would leave the double range (1e154 and up) and print
#: "RMS inf" instead of an error.
MAX_STROKE = 1e6
#: Longest target settling time of a condition, in samples: 2 s at 50 kHz, 100 s at 1 kHz.
#: (The deadbeat FF of the paper's structure has its own, lower bound,
#: :data:`ddff.deadbeat.MAX_DEADBEAT_SETTLING_SAMPLES`.)
MAX_SETTLING_SAMPLES = 100_000
#: Longest evaluation window of a condition, in samples: 20 s at 50 kHz. ``ddff simulate``
#: needs about 0.5 GB and 10 s per million samples of a run (measured with the galvano
#: twin), so a longer window would run out of memory rather than produce a record.
MAX_WINDOW_LENGTH = 1_000_000


def _check_stroke(name: str, value: object) -> float:
    """A stroke: a finite number, 0 < value <= :data:`MAX_STROKE`, or a DDFFInputError naming ``name``."""
    v = positive_float(name, value)
    if v > MAX_STROKE:
        raise DDFFInputError(
            f"{name} must be at most {MAX_STROKE:g} (in the axis' unit, rad or m: no axis moves that far; "
            f"check the unit), got {value!r}"
        )
    return v


def _bounded_int(name: str, value: object, minimum: int, maximum: int, why: str) -> int:
    v = integer(name, value, minimum=minimum)
    if v > maximum:
        raise DDFFInputError(f"{name} must be at most {maximum:,} samples ({why}), got {v:,}")
    return v


__all__ = [
    "Condition",
    "CONDITIONS",
    "get_condition",
    "trend_settling_samples",
    "condition_for_stroke",
    "UNSEEN_STROKES_RAD",
    "PaperResult",
    "PAPER_TABLE4",
    "SETTLING_BAND_RAD",
]


@dataclass(frozen=True)
class Condition:
    """One positioning condition: stroke, target settling time, evaluation window.

    Parameters
    ----------
    name : str
        Label, e.g. ``"C1"``.
    stroke_rad : float
        Stroke ``Y_r`` in rad (> 0, at most :data:`MAX_STROKE` = 1e6: a larger
        number is a unit mistake).
    settling_samples : int
        Target settling time ``N_s`` in samples (1 to :data:`MAX_SETTLING_SAMPLES` =
        100,000); also ``M_st``.
    window_length : int
        ``M_ed - M_st`` in samples (0 to :data:`MAX_WINDOW_LENGTH` = 1,000,000: a
        record of a million samples is about 0.5 GB to simulate); 100 (2.00 ms at
        50 kHz) in the paper.
    dt : float
        Sample time ``T_s`` in seconds (1e-9 to 10, as a config's ``dt_s``).

    Examples
    --------
    >>> from ddff.scenarios import CONDITIONS
    >>> c1 = CONDITIONS["C1"]
    >>> c1.window, round(c1.target_settling_s * 1e3, 3), round(c1.response_frequency_hz)
    ((24, 124), 0.48, 2083)
    """

    name: str
    stroke_rad: float
    settling_samples: int
    window_length: int = WINDOW_LENGTH_SAMPLES
    dt: float = SAMPLE_TIME_S

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise DDFFInputError(f"name must be a non-empty string, got {self.name!r}")
        object.__setattr__(self, "stroke_rad", _check_stroke("stroke_rad", self.stroke_rad))
        object.__setattr__(
            self,
            "settling_samples",
            _bounded_int("settling_samples", self.settling_samples, 1, MAX_SETTLING_SAMPLES, "2 s at 50 kHz"),
        )
        object.__setattr__(
            self,
            "window_length",
            _bounded_int(
                "window_length", self.window_length, 0, MAX_WINDOW_LENGTH, "20 s at 50 kHz; about 0.5 GB to simulate"
            ),
        )
        object.__setattr__(self, "dt", check_dt(self.dt))

    @property
    def target_settling_s(self) -> float:
        """Target settling time ``N_s T_s`` in seconds (Table I)."""
        return self.settling_samples * self.dt

    @property
    def response_frequency_hz(self) -> float:
        """Reciprocal of the target settling time, in Hz (Sect. II-B)."""
        return 1.0 / self.target_settling_s

    @property
    def window(self) -> tuple[int, int]:
        """Evaluation window ``(M_st, M_ed)``, inclusive (Table III)."""
        return self.settling_samples, self.settling_samples + self.window_length

    @property
    def n_samples(self) -> int:
        """Samples ``t = 0 .. M_ed`` of a learning or evaluation record, ``M_ed + 1``."""
        return self.window[1] + 1

    def design_ff(self, model: DelayedSystem, **kwargs: Any) -> DeadbeatFF:
        """Deadbeat FF for this condition, :func:`ddff.deadbeat.deadbeat_ff`.

        ``kwargs`` go to :func:`~ddff.deadbeat.deadbeat_ff` (weights, bands,
        ``horizon``; the default horizon is :attr:`n_samples`). The model's sample time
        must equal :attr:`dt`.

        Parameters
        ----------
        model : DelayedSystem
            Design model ``P~`` with and without its dead time, at sample time
            :attr:`dt` (e.g. ``ModalPlant().discretize(20e-6)``).
        **kwargs
            Keyword arguments of :func:`~ddff.deadbeat.deadbeat_ff`: ``jerk_weight``,
            ``shaping_bands``, ``horizon`` (samples; default :attr:`n_samples`).

        Returns
        -------
        DeadbeatFF
            The FF of stroke :attr:`stroke_rad` settling at :attr:`settling_samples`.

        Raises
        ------
        DDFFInputError
            If ``model`` is not a :class:`~ddff.systems.DelayedSystem`, or
            :func:`~ddff.deadbeat.deadbeat_ff` rejects an argument.
        SampleTimeError
            If ``model.dt`` differs from :attr:`dt`.
        """
        from .deadbeat import deadbeat_ff

        if not isinstance(model, DelayedSystem):
            raise DDFFInputError(f"model must be a DelayedSystem, got {type(model).__name__}")
        check_same_dt((f"condition {self.name}", self.dt), ("model", model.dt))
        kwargs.setdefault("horizon", self.n_samples)
        return deadbeat_ff(model, self.stroke_rad, self.settling_samples, **kwargs)

    def evaluate(self, y: object, *, band_rad: float = SETTLING_BAND_RAD) -> PositioningMetrics:
        """Table IV metrics of an output ``y`` (rad) under this condition.

        See :func:`ddff.metrics.evaluate`; ``y`` needs at least :attr:`n_samples` samples.

        Parameters
        ----------
        y : array_like, shape (n,)
            Output position in rad (motor or mirror), sample 0 at ``t = 0``;
            ``n >= n_samples`` (samples after ``M_ed`` are ignored).
        band_rad : float, default ``SETTLING_BAND_RAD`` (13.2e-6)
            Half-width of the settling band in rad.

        Returns
        -------
        PositioningMetrics
            RMS error over :attr:`window`, settling time and the spec check.
        """
        return evaluate(y, self.stroke_rad, self.window, self.settling_samples, self.dt, band_rad=band_rad)


#: C1-C3 of Table I (:data:`ddff.paper.CONDITIONS_TABLE1`): target settling 24/32/36
#: samples at 20 us; strokes are estimates (0.5, 1.0, 2.0 mrad).
CONDITIONS: MappingProxyType[str, Condition] = MappingProxyType(
    {name: Condition(name, stroke, n_s) for name, (stroke, n_s) in CONDITIONS_TABLE1.items()}
)

_FIELDS = tuple(f.name for f in dataclasses.fields(Condition))


def get_condition(name: str, **overrides: Any) -> Condition:
    """Return condition ``name`` (``"C1"``, ``"C2"`` or ``"C3"``) with fields overridden.

    Parameters
    ----------
    name : str
        Key of :data:`CONDITIONS`.
    **overrides
        Any of ``stroke_rad``, ``settling_samples``, ``window_length``, ``dt``, ``name``.

    Raises
    ------
    DDFFInputError
        Unknown ``name`` or override key, or an invalid value.

    Examples
    --------
    >>> from ddff.scenarios import get_condition
    >>> get_condition("C2", stroke_rad=0.2e-3).stroke_rad
    0.0002
    """
    if not isinstance(name, str) or name not in CONDITIONS:
        raise DDFFInputError(f"name must be one of {sorted(CONDITIONS)}, got {name!r}")
    unknown = sorted(set(overrides) - set(_FIELDS))
    if unknown:
        raise DDFFInputError(f"unknown override(s) {unknown} for get_condition; allowed: {list(_FIELDS)}")
    return dataclasses.replace(CONDITIONS[name], **overrides)


#: Strokes of the moves not learned from in ``ddff reproduce --joint``: between the
#: learned ones (0.75, 1.5 mrad) and beyond them (3 mrad).
UNSEEN_STROKES_RAD: tuple[float, ...] = (0.75e-3, 1.5e-3, 3.0e-3)


def trend_settling_samples(stroke_rad: float) -> int:
    """Target settling samples of a move of any stroke, following Table I's trend.

    Table I gives 24, 32, 36 samples for 0.5, 1, 2 mrad (:data:`CONDITIONS`): +8 and +4
    samples per doubling of the stroke. Between them, linear in ``log2(stroke)``; beyond
    them, the nearest segment's slope continues (a longer move needs longer, never less
    time), rounded to the nearest sample.

    Parameters
    ----------
    stroke_rad : float
        Stroke (> 0), rad.

    Returns
    -------
    int

    Examples
    --------
    >>> from ddff.scenarios import trend_settling_samples
    >>> [trend_settling_samples(s) for s in (0.5e-3, 0.75e-3, 1.5e-3, 2e-3, 3e-3)]
    [24, 29, 34, 36, 38]
    """
    s = _check_stroke("stroke_rad", stroke_rad)
    pts = sorted(CONDITIONS_TABLE1.values())
    x = [math.log2(p[0]) for p in pts]
    y = [float(p[1]) for p in pts]
    xs = math.log2(s)
    i = min(max(bisect.bisect_right(x, xs) - 1, 0), len(x) - 2)  # the segment, or the nearest one outside
    slope = (y[i + 1] - y[i]) / (x[i + 1] - x[i])
    return max(1, int(round(y[i] + slope * (xs - x[i]))))


def condition_for_stroke(stroke_rad: float, name: str | None = None) -> Condition:
    """A condition of any stroke: Table I's trend for its target (:func:`trend_settling_samples`).

    Parameters
    ----------
    stroke_rad : float
        Stroke (> 0), rad.
    name : str, optional
        Its name (default ``"S<stroke in mrad>"``, e.g. ``"S0.75"``).

    Returns
    -------
    Condition
        The window of Table III's length from the target.
    """
    s = _check_stroke("stroke_rad", stroke_rad)
    return Condition(name or f"S{s * 1e3:g}", s, trend_settling_samples(s))


@dataclass(frozen=True)
class PaperResult:
    """One row of Table IV (real galvano scanner), in SI units.

    Attributes
    ----------
    condition : str
        ``"C1"``, ``"C2"`` or ``"C3"``.
    additive_ff : bool
        Measured with the additive FF ``F_a`` (True) or without (False).
    rms_motor_rad, rms_mirror_rad : float
        RMS of ``Y_r - y`` over the window, in rad.
    settling_motor_s, settling_mirror_s : float
        Settling time into +-13.2 urad counted from ``t = 0``, in s.
    """

    condition: str
    additive_ff: bool
    rms_motor_rad: float
    rms_mirror_rad: float
    settling_motor_s: float
    settling_mirror_s: float


#: Table IV, keyed by ``(condition, additive_ff)``.
PAPER_TABLE4: MappingProxyType[tuple[str, bool], PaperResult] = MappingProxyType(
    {
        (r.condition, r.additive_ff): r
        for r in (PaperResult(cond, with_fa, *values) for (cond, with_fa), values in TABLE4.items())
    }
)


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
