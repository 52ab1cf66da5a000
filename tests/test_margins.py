"""Loop margins: argument order, stability from the closed-loop poles, summaries, aliases."""

from __future__ import annotations

import numpy as np
import pytest

from ddff import DDFFInputError, ModalPlant
from ddff import feedback as feedback_module
from ddff.closedloop import closed_loop_poles
from ddff.feedback import default_feedback
from ddff.margins import LoopMargins, loop_margins
from ddff.twin import GalvoTwin

DT = 20e-6
MODEL = ModalPlant().discretize(DT)
C = default_feedback(DT)


def test_lti_order_does_not_matter():
    """L = C P is symmetric: ddff 0.1's order (controller, plant) gives the same margins,
    to the last bit, without a warning."""
    new = loop_margins(MODEL, C)
    old = loop_margins(C, MODEL)
    assert new == old
    assert loop_margins(MODEL.full, C) == new


def test_a_sampled_plant_second_is_swapped_with_a_deprecation_warning():
    twin = GalvoTwin()
    new = loop_margins(twin, C)
    with pytest.warns(DeprecationWarning, match=r"loop_margins\(plant, controller\)"):
        old = loop_margins(C, twin)
    assert old == new


@pytest.mark.parametrize("gain", [1.0, 4.0, 0.02])
def test_stability_is_that_of_the_closed_loop_poles(gain):
    c = C * gain
    for plant in (MODEL, GalvoTwin()):
        poles = closed_loop_poles(plant, c)
        assert loop_margins(plant, c).stable is bool(np.all(np.abs(poles) < 1.0))
    assert loop_margins(MODEL, c).stable is (gain == 1.0)


def test_summary_and_its_deprecated_alias():
    m = loop_margins(MODEL, C)
    line = m.summary()
    assert line == str(m) and "\n" not in line and line.startswith("closed loop stable; crossover 958 Hz")
    detail = m.summary(detail=True).splitlines()
    assert detail[0] == line
    assert detail[1] == "gain crossovers (|L| = 1):"
    assert len(detail) == 3 + len(m.gain_crossovers_hz) + len(m.phase_crossovers_hz)
    assert detail[2 + len(m.gain_crossovers_hz)] == "phase crossovers (L real < 0):"
    assert "gain margin  -19.04 dB" in detail[3 + len(m.gain_crossovers_hz)]
    with pytest.warns(DeprecationWarning, match=r"summary\(detail=True\)"):
        table = m.table()
    assert table == m.summary(detail=True)
    assert "UNSTABLE" in loop_margins(MODEL, C * 4.0).summary()


def test_the_old_home_still_works():
    assert feedback_module.loop_margins is loop_margins
    assert feedback_module.LoopMargins is LoopMargins


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_freq": 10}, "n_freq"),
        ({"n_freq": "many"}, "n_freq"),
        ({"n_freq": 200.5}, "n_freq"),
        ({"plant": "P"}, "plant must be"),
        ({"controller": [1.0]}, "controller must be"),
    ],
)
def test_errors_name_the_argument(kwargs, match):
    args = {"plant": MODEL, "controller": C, **kwargs}
    with pytest.raises(DDFFInputError, match=match):
        loop_margins(args.pop("plant"), args.pop("controller"), **args)


class _FirstOrder:
    """A SampledPlant ``x+ = a x + u``, ``y = x`` (its closed loop is the matrix path)."""

    def __init__(self, a: float, dt: float) -> None:
        self.a, self.dt, self.is_linear = a, dt, True

    def linear_ss(self):
        return np.array([[self.a]]), np.array([[1.0]]), np.array([[1.0], [1.0]]), np.zeros((2, 1))

    def freqresp(self, freq_hz):
        return 1.0 / (np.exp(2j * np.pi * np.asarray(freq_hz, dtype=float) * self.dt) - self.a)

    def measurement_noise(self, n, rng):
        return np.zeros(n), np.zeros(n)

    def stepper(self):
        raise NotImplementedError


@pytest.mark.parametrize("rel", [-1e-15, 1e-15])
def test_a_closed_loop_pole_on_the_unit_circle_to_round_off_is_not_stable(rel):
    """``x+ = 0.5 x + u`` under ``u = -1.5 y`` closes at z = -1: with the gain perturbed by
    1e-15 either way the computed pole is 1.5e-15 inside or outside; both are the boundary
    case, on the circle, so not stable (the plain ``|z| < 1`` called one side stable). The
    LTI plant (exact loop polynomial) and the sampled one (closed-loop matrix) agree; a
    gain 1e-9 smaller is stable."""
    from ddff import DiscreteTF

    dt = 1e-3
    lti = DiscreteTF([0.0, 1.0], [1.0, -0.5], dt)
    for plant in (lti, _FirstOrder(0.5, dt)):
        assert loop_margins(plant, DiscreteTF([1.5 * (1 + rel)], [1.0], dt)).stable is False
        assert "UNSTABLE" in str(loop_margins(plant, DiscreteTF([1.5 * (1 + rel)], [1.0], dt)))
        assert loop_margins(plant, DiscreteTF([1.5 * (1 - 1e-9)], [1.0], dt)).stable is True
