"""Tests of the named conditions C1-C3 and Table IV data (ddff.scenarios)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ddff.errors import DDFFInputError, SampleTimeError
from ddff.plant import ModalPlant
from ddff.scenarios import CONDITIONS, PAPER_TABLE4, SETTLING_BAND_RAD, Condition, get_condition

# docs/paper-notes.md, "Conditions (Table I)" and "Evaluation window (Table III)"
EXPECTED = {
    "C1": (0.5e-3, 24, 0.48e-3, (24, 124)),
    "C2": (1.0e-3, 32, 0.64e-3, (32, 132)),
    "C3": (2.0e-3, 36, 0.72e-3, (36, 136)),
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_conditions_match_notes(name):
    stroke, n_s, t_s, window = EXPECTED[name]
    c = CONDITIONS[name]
    assert c.name == name and c.stroke_rad == stroke and c.settling_samples == n_s
    assert c.target_settling_s == pytest.approx(t_s, rel=1e-12)
    assert c.window == window
    assert c.n_samples == window[1] + 1
    assert c.dt == 20e-6
    # window end is 2.00 ms after the target (Sect. IV)
    assert (window[1] - window[0]) * c.dt == pytest.approx(2.0e-3)


def test_response_frequencies_span_the_papers_range():
    # Sect. II-B: "response frequency of 1.39 ~ 2.08 kHz"
    f = sorted(c.response_frequency_hz for c in CONDITIONS.values())
    assert round(f[0] / 1e3, 2) == 1.39 and round(f[-1] / 1e3, 2) == 2.08
    assert SETTLING_BAND_RAD == 13.2e-6


def test_get_condition_overrides_and_errors():
    c = get_condition("C3", stroke_rad=1e-3, window_length=50)
    assert c.stroke_rad == 1e-3 and c.window == (36, 86) and c.settling_samples == 36
    assert CONDITIONS["C3"].stroke_rad == 2e-3  # the registry is untouched
    with pytest.raises(DDFFInputError, match=r"name must be one of \['C1', 'C2', 'C3'\], got 'C4'"):
        get_condition("C4")
    with pytest.raises(DDFFInputError, match=r"unknown override\(s\) \['stroke'\]"):
        get_condition("C1", stroke=1e-3)
    with pytest.raises(DDFFInputError, match="stroke_rad"):
        get_condition("C1", stroke_rad=-1e-3)
    with pytest.raises(DDFFInputError, match="settling_samples"):
        get_condition("C1", settling_samples=0)


def test_conditions_are_immutable():
    with pytest.raises(TypeError):
        CONDITIONS["C4"] = CONDITIONS["C1"]  # type: ignore[index]
    with pytest.raises(dataclasses.FrozenInstanceError):
        CONDITIONS["C1"].stroke_rad = 1.0  # type: ignore[misc]
    with pytest.raises(DDFFInputError, match="name"):
        Condition("", 1e-3, 24)


def test_paper_table4_values_and_consistency():
    assert len(PAPER_TABLE4) == 6
    row = PAPER_TABLE4[("C1", False)]
    assert row.rms_motor_rad == pytest.approx(8.84e-6) and row.settling_mirror_s == pytest.approx(0.90e-3)
    assert PAPER_TABLE4[("C3", True)].rms_mirror_rad == pytest.approx(3.13e-6)
    for name, c in CONDITIONS.items():
        without, with_fa = PAPER_TABLE4[(name, False)], PAPER_TABLE4[(name, True)]
        # F_a improves every figure; with F_a both outputs settle by the target,
        # without they do not: this is what bounds the estimated targets
        for f in ("rms_motor_rad", "rms_mirror_rad", "settling_motor_s", "settling_mirror_s"):
            assert getattr(with_fa, f) < getattr(without, f)
        for f in ("settling_motor_s", "settling_mirror_s"):
            assert getattr(with_fa, f) <= c.target_settling_s < getattr(without, f)


def test_design_ff_and_evaluate_round_trip():
    model = ModalPlant().discretize(20e-6)
    c1 = CONDITIONS["C1"]
    ff = c1.design_ff(model)
    assert ff.horizon == c1.n_samples and ff.settling_samples == 24 and ff.stroke_rad == 0.5e-3
    # with no model error the motor follows r exactly: the deadbeat r meets the spec
    m = c1.evaluate(ff.r)
    assert m.meets_spec and m.rms_rad <= 1e-12 * c1.stroke_rad
    assert m.settling_s <= c1.target_settling_s
    # a mirror offset of 14 urad in the window: RMS is the offset, spec missed
    m2 = c1.evaluate(ff.r + np.where(np.arange(ff.horizon) >= 24, 14e-6, 0.0))
    assert m2.rms_rad == pytest.approx(14e-6, rel=1e-9) and not m2.meets_spec
    with pytest.raises(SampleTimeError):
        c1.design_ff(ModalPlant().discretize(25e-6))
    with pytest.raises(DDFFInputError, match="model must be a DelayedSystem"):
        c1.design_ff(model.full)  # type: ignore[arg-type]
