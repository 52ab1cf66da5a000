"""The paper's experiment on the digital twin, one condition at a time (Sect. IV).

Data flow: condition -> deadbeat FF (u_mff, r, r') -> learning run on the twin ->
data-driven design of F_a -> validation run with F_a -> metrics. Each stage takes
plain data and gives plain data, so a user with a real machine enters at the
"measured run".
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .additive import AdditiveFFDesign, design_additive_ff
from .deadbeat import DeadbeatFF
from .feedback import default_feedback
from .metrics import PositioningMetrics, error_spectrum
from .plant import ModalPlant
from .scenarios import CONDITIONS, Condition
from .systems import DelayedSystem, DiscreteTF

__all__ = ["ExperimentSettings", "ConditionResult", "run_condition", "run_experiment"]

#: Samples simulated after M_ed, so plots show what happens after the window.
TAIL_SAMPLES = 60


@dataclass(frozen=True)
class ExperimentSettings:
    """Every setting of :func:`run_experiment` (reported verbatim in results.json).

    Attributes
    ----------
    dt : float
        Sample time, s.
    order : int
        N of the FIR additive FF, eq. (21).
    basis : str
        "fir" (the paper) or "difference" (same span, better conditioned).
    seed : int
        Seed of the twin's measurement noise; the learning run uses ``seed``, the
        validation runs ``seed + 1``.
    conditions : tuple of str
        Names of the conditions to run.
    model_dead_time : str
        Dead-time approximant of the design model.
    """

    dt: float = 20e-6
    order: int = 7
    basis: str = "fir"
    seed: int = 0
    conditions: tuple[str, ...] = ("C1", "C2", "C3")
    model_dead_time: str = "integer+thiran"
    twin_overrides: dict[str, Any] = field(default_factory=dict)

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
        }


@dataclass(frozen=True, eq=False)
class ConditionResult:
    """Everything one condition produced."""

    condition: Condition
    ff: DeadbeatFF
    learning: Any
    design: AdditiveFFDesign
    validation: Any
    without_motor: PositioningMetrics
    without_mirror: PositioningMetrics
    with_motor: PositioningMetrics
    with_mirror: PositioningMetrics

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
        pred = self.predicted_error[m_st : m_ed + 1]
        peak_without, share_without = error_spectrum(self.learning.e_mot, dt=c.dt)
        return {
            "name": c.name,
            "stroke_rad": c.stroke_rad,
            "target_settling_s": c.target_settling_s,
            "window": [m_st, m_ed],
            "rho": d.rho.tolist(),
            "fir_taps": (d.fir_coefficients if d.fir_coefficients is not None else d.rho).tolist(),
            "without": metrics(self.without_motor, self.without_mirror),
            "with": metrics(self.with_motor, self.with_mirror),
            "predicted_rms_motor_rad": float(math.sqrt(np.mean(pred**2))),
            "condition_number": d.condition_number,
            "condition_number_normal": d.condition_number_normal,
            "peak_u_mff_v": self.ff.peak_u_mff,
            "peak_u_aff_v": float(np.max(np.abs(self.validation.u_aff))),
            "error_peak_hz_without": peak_without,
            "error_band_share_without": share_without,
            "error_peak_hz_with": error_spectrum(self.validation.e_mot, dt=c.dt)[0],
        }


def run_condition(
    condition: Condition,
    *,
    model: DelayedSystem,
    controller: DiscreteTF,
    twin: Any,
    settings: ExperimentSettings,
) -> ConditionResult:
    """Deadbeat FF, learning run, design, validation run, metrics for one condition."""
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
        fa=design.filter,
        rng=settings.seed + 1,
    )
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
    )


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
    """
    from .twin import GalvoTwin, TwinParams

    s = settings or ExperimentSettings()
    say = progress or (lambda msg: None)
    model = model or ModalPlant().discretize(s.dt, dead_time=s.model_dead_time)  # type: ignore[arg-type]
    controller = controller or default_feedback(s.dt)
    twin = twin or GalvoTwin(TwinParams(**s.twin_overrides), dt=s.dt)
    conds = list(conditions) if conditions is not None else [CONDITIONS[n] for n in s.conditions]
    out = []
    for c in conds:
        say(f"{c.name}: deadbeat FF, learning run, design (N = {s.order}), validation run")
        out.append(run_condition(c, model=model, controller=controller, twin=twin, settings=s))
    return out
