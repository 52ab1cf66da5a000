"""The paper's experiment on the digital twin, one condition at a time (Sect. IV).

Data flow: condition -> deadbeat FF (u_mff, r, r') -> learning run on the twin ->
data-driven design of F_a -> validation run with F_a -> metrics. Each stage takes
plain data and gives plain data, so a user with a real machine enters at the
"measured run".
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ._checks import checked_api, integer, positive_float, sequence_of
from .additive import AdditiveFFDesign, design_additive_ff
from .deadbeat import DeadbeatFF
from .errors import DDFFInputError, DDFFWarning
from .feedback import default_feedback
from .metrics import PositioningMetrics, error_spectrum
from .paper import FIR_ORDER, SAMPLE_TIME_S
from .plant import ModalPlant
from .scenarios import CONDITIONS, Condition
from .systems import DelayedSystem, DiscreteTF, as_discrete_tf

__all__ = [
    "ExperimentSettings",
    "ConditionResult",
    "run_condition",
    "run_experiment",
    "identified_design_plant",
    "IDENTIFY_SEED",
    "JointResult",
    "JointValidation",
    "run_joint",
]

#: Second entropy word of the identification run's noise seed in ``reproduce
#: --identified``: ``default_rng([seed, IDENTIFY_SEED])``, a stream of its own (the
#: learning run uses ``seed``, the validation run ``seed + 1``).
IDENTIFY_SEED = 29

#: Samples simulated after M_ed, so plots show what happens after the window.
TAIL_SAMPLES = 60


@dataclass(frozen=True)
class ExperimentSettings:
    """Every setting of :func:`run_experiment` (reported verbatim in results.json).

    Attributes
    ----------
    dt : float, default ``paper.SAMPLE_TIME_S`` (20e-6)
        Sample time, s; > 0.
    order : int, default ``paper.FIR_ORDER`` (7)
        N of the FIR additive FF, eq. (21): N + 1 taps; integer >= 1.
    basis : str, default "fir"
        "fir" (the paper) or "difference" (same span, better conditioned).
    seed : int, default 0
        Seed of the twin's measurement noise (integer >= 0); the learning run uses
        ``seed``, the validation runs ``seed + 1``.
    conditions : tuple of str, default ("C1", "C2", "C3")
        Names of the conditions to run (keys of :data:`ddff.scenarios.CONDITIONS`); a
        list is converted to a tuple.
    model_dead_time : str, default "integer+thiran"
        Dead-time approximant of the design model: the ``dead_time`` argument of
        :meth:`ModalPlant.discretize` ("integer+thiran", "thiran", "pade" or
        "integer").
    twin_overrides : dict of str to object, default {}
        Field values of :class:`ddff.twin.TwinParams` that replace its defaults when
        :func:`run_experiment` builds the twin, e.g. ``{"encoder_noise_rms_rad": 0.0}``
        (SI units as in TwinParams); unknown fields are rejected there. Ignored when
        a ``twin`` is passed to :func:`run_experiment`.
    safe : bool, default True
        Also design and validate ddff's safe design (:mod:`ddff.constrained`) from each
        learning run, beside the paper's.
    u_limit_v, u_aff_limit_v : float, default 12.0 and 3.0
        The safe design's limits on the whole command and on ``u_aff`` (V); its
        validation is run twice, the second time with the twin saturating at
        ``u_limit_v``.
    effort : "auto" or float, default "auto"
        The safe design's effort weight.
    max_order : int, default 15
        The safe design may raise N up to this when its limits cannot be met with ``order``.

    Raises
    ------
    DDFFInputError
        A field of the wrong type or out of range (naming it).
    """

    dt: float = SAMPLE_TIME_S
    order: int = FIR_ORDER
    basis: str = "fir"
    seed: int = 0
    conditions: tuple[str, ...] = ("C1", "C2", "C3")
    model_dead_time: str = "integer+thiran"
    twin_overrides: dict[str, Any] = field(default_factory=dict)
    safe: bool = True
    u_limit_v: float = 12.0
    u_aff_limit_v: float = 3.0
    effort: Any = "auto"
    max_order: int = 15

    def __post_init__(self) -> None:
        object.__setattr__(self, "u_limit_v", positive_float("u_limit_v", self.u_limit_v))
        object.__setattr__(self, "u_aff_limit_v", positive_float("u_aff_limit_v", self.u_aff_limit_v))
        object.__setattr__(self, "max_order", integer("max_order", self.max_order, minimum=1))
        if not isinstance(self.safe, bool):
            raise DDFFInputError(f"safe must be True or False, got {self.safe!r}")
        if self.effort != "auto":
            object.__setattr__(self, "effort", positive_float("effort", self.effort) if self.effort else 0.0)
        object.__setattr__(self, "dt", positive_float("dt", self.dt))
        object.__setattr__(self, "order", integer("order", self.order, minimum=1))
        object.__setattr__(self, "seed", integer("seed", self.seed, minimum=0))
        if self.basis not in ("fir", "difference"):
            raise DDFFInputError(f"basis must be 'fir' or 'difference', got {self.basis!r}")
        conds = self.conditions
        if isinstance(conds, str) or not isinstance(conds, (tuple, list)) or not all(isinstance(c, str) for c in conds):
            raise DDFFInputError(f"conditions must be a sequence of condition names, got {conds!r}")
        object.__setattr__(self, "conditions", tuple(conds))
        if not isinstance(self.twin_overrides, dict) or not all(isinstance(k, str) for k in self.twin_overrides):
            raise DDFFInputError(f"twin_overrides must be a dict of TwinParams fields, got {self.twin_overrides!r}")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict."""
        return {
            "dt_s": self.dt,
            "order": self.order,
            "basis": self.basis,
            "seed": self.seed,
            "conditions": list(self.conditions),
            "model_dead_time": self.model_dead_time,
            "twin_overrides": dict(self.twin_overrides),
            "safe": self.safe,
            "u_limit_v": self.u_limit_v,
            "u_aff_limit_v": self.u_aff_limit_v,
            "effort": self.effort,
            "max_order": self.max_order,
        }

    def limits(self) -> Any:
        """The safe design's :class:`~ddff.constrained.DesignLimits` (command, u_aff, the band)."""
        from .constrained import DesignLimits
        from .paper import SETTLING_BAND_RAD

        return DesignLimits(u_limit=self.u_limit_v, u_aff_limit=self.u_aff_limit_v, band=SETTLING_BAND_RAD)


@dataclass(frozen=True, eq=False)
class ConditionResult:
    """Everything one condition produced.

    Attributes
    ----------
    condition : Condition
        The condition (stroke, target, window).
    ff : DeadbeatFF
        The model-based feedforward and its signals.
    learning, validation : LoopRun
        The run with the model-based FF only, and the run with F_a added.
    design : AdditiveFFDesign
        The data-driven design from the learning run.
    without_motor, without_mirror, with_motor, with_mirror : PositioningMetrics
        Table IV metrics of both outputs in both runs.
    error_peak_hz_without, error_band_share_without : float
        Peak frequency of the learning run's error spectrum and the share of its energy
        in 0.5-1.2 kHz (Sect. IV-C); :func:`ddff.metrics.error_spectrum`.
    error_peak_hz_with : float
        The same peak frequency in the validation run.
    safe_design : ConstrainedDesign or None
        ddff's safe design from the same learning run (``settings.safe``).
    safe_validation, safe_saturated : LoopRun or None
        Its validation run, and the same run on the twin saturating at the limit.
    safe_motor, safe_mirror : PositioningMetrics or None
        Metrics of the safe design's validation run.
    """

    condition: Condition
    ff: DeadbeatFF
    learning: Any
    design: AdditiveFFDesign
    validation: Any
    without_motor: PositioningMetrics
    without_mirror: PositioningMetrics
    with_motor: PositioningMetrics
    with_mirror: PositioningMetrics
    error_peak_hz_without: float = math.nan
    error_band_share_without: float = math.nan
    error_peak_hz_with: float = math.nan
    safe_design: Any = None
    safe_validation: Any = None
    safe_saturated: Any = None
    safe_motor: PositioningMetrics | None = None
    safe_mirror: PositioningMetrics | None = None

    @property
    def predicted_error(self) -> np.ndarray:
        """``Y_r - y_hat(rho*)`` over t = 0..M_ed (Fig. 11), rad."""
        return self.condition.stroke_rad - self.design.predict()

    def to_dict(self) -> dict[str, Any]:
        """The results.json entry for this condition."""

        def metrics(m: PositioningMetrics, n: PositioningMetrics) -> dict[str, float]:
            return {
                "rms_motor_rad": m.rms_rad,
                "rms_mirror_rad": n.rms_rad,
                "settling_motor_s": m.settling_s,
                "settling_mirror_s": n.settling_s,
                "peak_after_target_motor_rad": m.peak_after_target_rad,
                "peak_after_target_mirror_rad": n.peak_after_target_rad,
                "meets_spec_motor": bool(m.meets_spec),
                "meets_spec_mirror": bool(n.meets_spec),
            }

        c, d = self.condition, self.design
        m_st, m_ed = c.window
        with_ = {**metrics(self.with_motor, self.with_mirror), "peak_u_v": float(np.max(np.abs(self.validation.u)))}
        out: dict[str, Any] = {
            "name": c.name,
            "stroke_rad": c.stroke_rad,
            "target_settling_s": c.target_settling_s,
            "window": [m_st, m_ed],
            "rho": d.rho.tolist(),
            "fir_taps": (d.fir_coefficients if d.fir_coefficients is not None else d.rho).tolist(),
            "without": metrics(self.without_motor, self.without_mirror),
            "with": with_,
            "predicted_rms_motor_rad": d.predicted_rms,
            "condition_number": d.condition_number,
            "condition_number_normal": d.condition_number_normal,
            "peak_u_mff_v": self.ff.peak_u_mff,
            "peak_u_aff_v": float(np.max(np.abs(self.validation.u_aff))),
            "error_peak_hz_without": self.error_peak_hz_without,
            "error_band_share_without": self.error_band_share_without,
            "error_peak_hz_with": self.error_peak_hz_with,
        }
        if self.safe_design is not None:
            sd, sv, ss = self.safe_design, self.safe_validation, self.safe_saturated
            sat_m, sat_n = c.evaluate(ss.y_mot), c.evaluate(ss.y_mir)
            out["safe"] = {
                **metrics(self.safe_motor, self.safe_mirror),
                "peak_u_v": float(np.max(np.abs(sv.u))),
                "peak_u_aff_v": float(np.max(np.abs(sv.u_aff))),
                "rho": sd.rho.tolist(),
                "fir_taps": (sd.fir_coefficients if sd.fir_coefficients is not None else sd.rho).tolist(),
                "predicted_rms_motor_rad": sd.predicted_rms,
                "predicted_peak_u_v": float(np.max(np.abs(sd.predict_u()))),
                "effort": sd.effort,
                "active_limits": dict(sd.active),
                "feasible": bool(sd.feasible),
                "saturated": {
                    "rms_motor_rad": sat_m.rms_rad,
                    "rms_mirror_rad": sat_n.rms_rad,
                    "settling_motor_s": sat_m.settling_s,
                    "settling_mirror_s": sat_n.settling_s,
                    "max_abs_diff_y_mot_rad": float(np.max(np.abs(ss.y_mot - sv.y_mot))),
                    "peak_u_v": float(np.max(np.abs(ss.u))),
                },
            }
        return out


def run_condition(
    condition: Condition,
    *,
    model: DelayedSystem,
    controller: DiscreteTF,
    twin: Any,
    settings: ExperimentSettings,
) -> ConditionResult:
    """Deadbeat FF, learning run, design, validation run, metrics for one condition.

    Parameters
    ----------
    condition : Condition
        Stroke, target settling time and window.
    model : DelayedSystem
        The design model ``P~`` (and ``P~'``).
    controller : DiscreteTF
        ``C(z)``.
    twin : GalvoTwin or any plant :func:`ddff.simulate_loop` accepts
        The "true" plant of both runs.
    settings : ExperimentSettings
        Order, basis and noise seed (learning run ``seed``, validation ``seed + 1``).

    Returns
    -------
    ConditionResult
    """
    from .loop import simulate_loop

    m_st, m_ed = condition.window
    ff = condition.design_ff(model, horizon=m_ed + 1 + TAIL_SAMPLES)
    learning = simulate_loop(twin, controller, u_mff=ff.u_mff, r=ff.r, r_prime=ff.r_prime, rng=settings.seed)
    design = design_additive_ff(
        ff.r,
        learning.y_mot,
        model=model,
        controller=controller,
        window=(m_st, m_ed),
        order=settings.order,
        basis=settings.basis,
    )
    validation = simulate_loop(
        twin,
        controller,
        u_mff=ff.u_mff,
        r=ff.r,
        r_prime=ff.r_prime,
        fa=design.tf(),
        rng=settings.seed + 1,
    )
    peak_without, share_without = error_spectrum(learning.e_mot, dt=condition.dt)
    safe: dict[str, Any] = {}
    if settings.safe:
        safe = _run_safe(condition, ff, learning, model=model, controller=controller, twin=twin, settings=settings)
    return ConditionResult(
        condition=condition,
        ff=ff,
        learning=learning,
        design=design,
        validation=validation,
        without_motor=condition.evaluate(learning.y_mot),
        without_mirror=condition.evaluate(learning.y_mir),
        with_motor=condition.evaluate(validation.y_mot),
        with_mirror=condition.evaluate(validation.y_mir),
        error_peak_hz_without=peak_without,
        error_band_share_without=share_without,
        error_peak_hz_with=error_spectrum(validation.e_mot, dt=condition.dt)[0],
        **safe,
    )


def _run_safe(
    condition: Condition,
    ff: DeadbeatFF,
    learning: Any,
    *,
    model: DelayedSystem,
    controller: DiscreteTF,
    twin: Any,
    settings: ExperimentSettings,
) -> dict[str, Any]:
    """The safe design from the learning run, its validation run, and the same on the saturating twin."""
    import warnings

    from .loop import simulate_loop
    from .twin import GalvoTwin

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DDFFWarning)  # an infeasible design is reported in results.json
        design = design_additive_ff(
            ff.r,
            learning.y_mot,
            model=model,
            controller=controller,
            window=condition.window,
            order=settings.order,
            basis=settings.basis,
            outputs={"y_mir": learning.y_mir},
            u=learning.u,
            fa_input=ff.r_prime,
            effort=settings.effort,
            limits=settings.limits(),
            max_order=settings.max_order,
        )
    kw = {"u_mff": ff.u_mff, "r": ff.r, "r_prime": ff.r_prime, "fa": design.tf(), "rng": settings.seed + 1}
    validation = simulate_loop(twin, controller, **kw)
    saturating = (
        GalvoTwin(dataclasses.replace(twin.params, u_limit_v=settings.u_limit_v), dt=twin.dt)
        if isinstance(twin, GalvoTwin)
        else twin
    )
    saturated = simulate_loop(saturating, controller, **kw)
    return {
        "safe_design": design,
        "safe_validation": validation,
        "safe_saturated": saturated,
        "safe_motor": condition.evaluate(validation.y_mot),
        "safe_mirror": condition.evaluate(validation.y_mir),
    }


def run_experiment(
    settings: ExperimentSettings | None = None,
    *,
    model: DelayedSystem | None = None,
    controller: DiscreteTF | None = None,
    twin: Any = None,
    conditions: Sequence[Condition] | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[ConditionResult]:
    """Run the paper's experiment (Sect. IV) for every condition on the twin.

    Parameters
    ----------
    settings : ExperimentSettings, optional
        Defaults: C1-C3, N = 7, FIR basis, seed 0.
    model, controller, twin : optional
        Design model (default Table II, ``ModalPlant().discretize``), feedback
        (``default_feedback``) and the "true" plant (``GalvoTwin()`` with
        ``settings.twin_overrides``).
    conditions : sequence of Condition, optional
        Overrides ``settings.conditions``.
    progress : callable, optional
        Called with a one-line message before each stage.

    Returns
    -------
    list of ConditionResult
        One per condition, in order.

    Raises
    ------
    DDFFInputError
        Unknown condition names or twin overrides, bad settings (all name the field).
    """
    from .twin import GalvoTwin, TwinParams

    if settings is not None and not isinstance(settings, ExperimentSettings):
        raise DDFFInputError(f"settings must be an ExperimentSettings or None, got {type(settings).__name__}")
    if progress is not None and not callable(progress):
        raise DDFFInputError(f"progress must be a callable or None, got {type(progress).__name__}")
    if model is not None and not isinstance(model, DelayedSystem):
        raise DDFFInputError(
            f"model must be a DelayedSystem (e.g. ModalPlant().discretize(dt)) or None, got {type(model).__name__}"
        )
    s = ExperimentSettings() if settings is None else settings
    say = progress or (lambda msg: None)
    if model is None:
        model = ModalPlant().discretize(s.dt, dead_time=s.model_dead_time)  # type: ignore[arg-type]
    controller = default_feedback(s.dt) if controller is None else as_discrete_tf(controller, name="controller")
    if twin is None:
        known = {f.name for f in dataclasses.fields(TwinParams)}
        unknown = sorted(set(s.twin_overrides) - known)
        if unknown:
            raise DDFFInputError(
                f"settings.twin_overrides: unknown TwinParams field(s) {unknown}; known: {', '.join(sorted(known))}"
            )
        twin = GalvoTwin(TwinParams(**s.twin_overrides), dt=s.dt)
    if conditions is not None:
        conds = list(sequence_of("conditions", conditions, Condition))
    else:
        missing = [n for n in s.conditions if n not in CONDITIONS]
        if missing:
            raise DDFFInputError(f"settings.conditions: unknown condition(s) {missing}; known: {sorted(CONDITIONS)}")
        conds = [CONDITIONS[n] for n in s.conditions]
    out = []
    for c in conds:
        say(f"{c.name}: deadbeat FF, learning run, design (N = {s.order}), validation run")
        out.append(run_condition(c, model=model, controller=controller, twin=twin, settings=s))
    return out


@dataclass(frozen=True, eq=False)
class JointValidation:
    """One move run with one design of ``reproduce --joint`` (and the same move without F_a).

    Attributes
    ----------
    condition : Condition
        The move (stroke, target, window).
    seen : bool
        True for a move the joint designs learned from (C1-C3).
    without, with_fa : LoopRun
        The run with the model-based FF alone (seed ``settings.seed``, the learning run of
        a learned move) and the validation run with the design's F_a (``seed + 1``).
    motor_without, mirror_without, motor_with, mirror_with : PositioningMetrics
        Their metrics.
    rho : ndarray or None
        The parameters of F_a in this move's run (``rho(s)`` for the scheduled design).
    """

    condition: Condition
    seen: bool
    without: Any
    with_fa: Any
    motor_without: PositioningMetrics
    mirror_without: PositioningMetrics
    motor_with: PositioningMetrics
    mirror_with: PositioningMetrics
    rho: np.ndarray | None = None

    def to_dict(self) -> dict[str, Any]:
        """The results.json entry (``joint.<design>.validation[i]``)."""
        return {
            "rho": None if self.rho is None else [float(v) for v in self.rho],
            "condition": self.condition.name,
            "stroke_rad": self.condition.stroke_rad,
            "seen": self.seen,
            "target_settling_s": self.condition.target_settling_s,
            "rms_motor_rad": self.motor_with.rms_rad,
            "rms_mirror_rad": self.mirror_with.rms_rad,
            "rms_motor_without_rad": self.motor_without.rms_rad,
            "rms_mirror_without_rad": self.mirror_without.rms_rad,
            "settling_motor_s": self.motor_with.settling_s,
            "settling_mirror_s": self.mirror_with.settling_s,
            "meets_spec_motor": bool(self.motor_with.meets_spec),
            "meets_spec_mirror": bool(self.mirror_with.meets_spec),
            "peak_u_v": float(np.max(np.abs(self.with_fa.u))),
        }


@dataclass(frozen=True, eq=False)
class JointResult:
    """``reproduce --joint``: one fixed and one scheduled F_a for every move, against per-move designs.

    Attributes
    ----------
    fixed, scheduled : JointDesign
        Designed from the learning runs of C1-C3 (the paper's cost: motor only,
        unconstrained), ``scheduled`` with ``rho(s)`` on :data:`ddff.schedule.DEFAULT_SCHEDULE`.
    per_move : list of AdditiveFFDesign
        The paper's design of each move from its own learning run (what redesigning for
        every stroke would give), in the order of ``validation``.
    validation : dict of str to list of JointValidation
        ``"fixed"``, ``"scheduled"``, ``"per_move"``: every move (learned, then unseen).
    """

    fixed: Any
    scheduled: Any
    per_move: list[AdditiveFFDesign]
    validation: dict[str, list[JointValidation]]

    def to_dict(self) -> dict[str, Any]:
        """The results.json ``"joint"`` entry."""
        return {
            "fixed": {
                "rho": self.fixed.rho.tolist(),
                "validation": [v.to_dict() for v in self.validation["fixed"]],
            },
            "scheduled": {
                "rho": self.scheduled.coefficients.tolist(),  # one row per schedule function
                "schedule": self.scheduled.schedule.to_dict(),
                "validation": [v.to_dict() for v in self.validation["scheduled"]],
            },
            "per_move": {
                "rho": [d.rho.tolist() for d in self.per_move],
                "validation": [v.to_dict() for v in self.validation["per_move"]],
            },
        }

    def table_markdown(self) -> str:
        """The window RMS (motor / mirror, µrad) of every move and design, and whether each meets spec."""
        head = (
            "| move | stroke | target | seen | model FF alone | per-move design | fixed joint F_a | scheduled F_a "
            "| peak command, scheduled |"
        )
        lines = [head, "| --- | ---: | ---: | --- | ---: | ---: | ---: | ---: | ---: |"]
        for k, v0 in enumerate(self.validation["fixed"]):
            c = v0.condition

            def cell(v: JointValidation) -> str:
                ok = "✓" if (v.motor_with.meets_spec and v.mirror_with.meets_spec) else "✗"
                return f"{v.motor_with.rms_rad * 1e6:.2f} / {v.mirror_with.rms_rad * 1e6:.2f} {ok}"

            without = f"{v0.motor_without.rms_rad * 1e6:.2f} / {v0.mirror_without.rms_rad * 1e6:.2f}"
            cells = [cell(self.validation[d][k]) for d in ("per_move", "fixed", "scheduled")]
            lines.append(
                f"| {c.name} | {c.stroke_rad * 1e3:g} mrad | {c.target_settling_s * 1e3:.2f} ms | "
                f"{'yes' if v0.seen else 'no'} | {without} | " + " | ".join(cells) + " | "
                f"{float(np.max(np.abs(self.validation['scheduled'][k].with_fa.u))):.1f} V |"
            )
        lines.append("")
        lines.append(
            "Window RMS motor / mirror in µrad; ✓: motor and mirror inside ±13.2 µrad from the target to the "
            "window end. Per-move: the paper's design from a learning run of that very move."
        )
        return "\n".join(lines) + "\n"


def run_joint(
    results: Sequence[ConditionResult],
    *,
    model: DelayedSystem,
    controller: DiscreteTF,
    twin: Any,
    settings: ExperimentSettings,
    strokes_rad: Sequence[float] | None = None,
    schedule: Sequence[str] | None = None,
    progress: Callable[[str], None] | None = None,
) -> JointResult:
    """One fixed and one scheduled F_a from the learning runs of ``results``, validated on every move.

    Parameters
    ----------
    results : sequence of ConditionResult
        The learned conditions (their learning runs and per-condition designs).
    model, controller, twin, settings
        As :func:`run_condition` (order, basis and seeds from ``settings``).
    strokes_rad : sequence of float, optional
        Moves not learned from (default :data:`ddff.scenarios.UNSEEN_STROKES_RAD`), each
        with its deadbeat FF and Table I's trend for its target
        (:func:`ddff.scenarios.condition_for_stroke`).
    schedule : sequence of str, optional
        The scheduled design's functions (default :data:`ddff.schedule.DEFAULT_SCHEDULE`).
    progress : callable, optional
        Called with one-line messages.

    Returns
    -------
    JointResult
    """
    from .additive import LearningRun, design_joint
    from .loop import simulate_loop
    from .scenarios import UNSEEN_STROKES_RAD, condition_for_stroke
    from .schedule import DEFAULT_SCHEDULE

    say = progress or (lambda msg: None)
    runs = [
        LearningRun(res.ff.r, res.learning.y_mot, res.condition.window, stroke_rad=res.condition.stroke_rad)
        for res in results
    ]
    kw = {"model": model, "controller": controller, "order": settings.order, "basis": settings.basis}
    say(f"joint: one fixed and one scheduled F_a from {len(runs)} learning runs")
    fixed = design_joint(runs, **kw)
    scheduled = design_joint(runs, schedule=tuple(schedule or DEFAULT_SCHEDULE), **kw)
    moves: list[tuple[Condition, bool, Any, Any, AdditiveFFDesign]] = []
    for res in results:
        moves.append((res.condition, True, res.ff, res.learning, res.design))
    for s in UNSEEN_STROKES_RAD if strokes_rad is None else strokes_rad:
        c = condition_for_stroke(s)
        say(f"joint: {c.name} ({c.stroke_rad * 1e3:g} mrad, target {c.target_settling_s * 1e3:.2f} ms), not learned")
        ff = c.design_ff(model, horizon=c.window[1] + 1 + TAIL_SAMPLES)
        sim = {"u_mff": ff.u_mff, "r": ff.r, "r_prime": ff.r_prime}
        learning = simulate_loop(twin, controller, **sim, rng=settings.seed)
        own = design_additive_ff(ff.r, learning.y_mot, window=c.window, **kw)
        moves.append((c, False, ff, learning, own))
    validation: dict[str, list[JointValidation]] = {"fixed": [], "scheduled": [], "per_move": []}
    for c, seen, ff, learning, own in moves:
        sim = {"u_mff": ff.u_mff, "r": ff.r, "r_prime": ff.r_prime}
        used = {"fixed": fixed.rho, "scheduled": scheduled.rho_at(c.stroke_rad), "per_move": own.rho}
        for key, rho in used.items():
            run = simulate_loop(twin, controller, **sim, fa=fixed.basis.tf(rho, fixed.dt), rng=settings.seed + 1)
            validation[key].append(
                JointValidation(
                    c,
                    seen,
                    learning,
                    run,
                    c.evaluate(learning.y_mot),
                    c.evaluate(learning.y_mir),
                    c.evaluate(run.y_mot),
                    c.evaluate(run.y_mir),
                    rho,
                )
            )
    return JointResult(fixed, scheduled, [m[4] for m in moves], validation)


def identified_design_plant(
    mode: str,
    *,
    settings: Any,
    controller: Any,
    twin: Any,
    out: Path | None = None,
    progress: Callable[[str], None] | None = None,
) -> tuple[Any, dict[str, Any]]:
    """The design model of ``ddff reproduce --identified``: identified from the twin's FRF.

    Parameters
    ----------
    mode : {"latency", "estimate"}
        Dead time of the fit: the DSP latency 1.5 dt, as the paper's L (default of the
        flag), or estimated from the phase slope (absorbs the twin's amplifier lag).
    settings : ExperimentSettings
        ``dt`` and ``seed`` (noise of the FRF measurement: ``default_rng([seed,
        IDENTIFY_SEED])``).
    controller, twin
        The loop the FRF is measured in.
    out : Path, optional
        Directory for ``frf_mot.csv``, ``frf_mir.csv`` and ``fig_identified_frf.png``.
    progress : callable, optional
        One-line progress messages.

    Returns
    -------
    tuple of (ModalPlant, dict)
        The identified plant and an ``{"identification": {...}}`` entry for results.json.
    """
    from .frf import write_frf
    from .identify import identify_twin
    from .plots import plot_identification

    if mode not in ("latency", "estimate"):
        raise DDFFInputError(f"mode must be 'latency' or 'estimate', got {mode!r}")
    say = progress or (lambda msg: None)
    say(f"identification: closed-loop multisine FRF on the twin, vector fitting (dead time: {mode})")
    rng = np.random.default_rng([int(settings.seed), IDENTIFY_SEED])
    res = identify_twin(twin, controller, dt=settings.dt, rng=rng, dead_time_s="latency" if mode == "latency" else None)
    files: list[str] = []
    if out is not None:
        files.append(str(write_frf(Path(out) / "frf_mot.csv", res.measurement.motor)))
        if res.measurement.mirror is not None:
            files.append(str(write_frf(Path(out) / "frf_mir.csv", res.measurement.mirror)))
        files.append(str(plot_identification(res, Path(out) / "fig_identified_frf.png", full=res.measurement.motor)))
    for line in res.summary().splitlines():
        say(line)
    extra = {
        "identification": {
            "dead_time_mode": mode,
            "dead_time_source": res.dead_time_source,
            "band_hz": list(res.band_hz),
            "rms_error": res.rms_error,
            "plant": dataclasses.asdict(res.plant),
            "dropped_poles": [{"freq_hz": v.freq_hz, "damping": v.damping, "reason": v.reason} for v in res.dropped],
            "files": files,
            "report": res.summary(),
        }
    }
    return res.plant, extra


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
