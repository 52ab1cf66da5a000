"""Feedback controller: builders, discretization, margins against python-control."""

from __future__ import annotations

import math
import warnings

import control
import numpy as np
import pytest

from ddff import DDFFInputError, DiscreteTF, ModalPlant, SampleTimeError, closedloop, paper
from ddff import feedback as feedback_module
from ddff.feedback import PID, FeedbackDesign, Notch, default_feedback, notch_tf, pid_tf
from ddff.margins import loop_margins
from ddff.twin import GalvoTwin

DT = 20e-6
MODEL = ModalPlant().discretize(DT)
C = default_feedback(DT)


def control_margins(loop):
    """python-control's margins of a discrete loop (it falls back to its 'frd' method for
    this high-order loop and says so with a UserWarning; 'poly' is not reliable here)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return control.stability_margins(loop, returnall=True), control.margin(loop)


def test_margins_match_python_control_on_the_design_loop():
    ours = loop_margins(MODEL, C)
    loop = C.to_control() * MODEL.full.to_control()
    (gm, pm, _, wpc, wgc, _), (gm0, pm0, wpc0, wgc0) = control_margins(loop)
    # the headline numbers: control.margin reports the same most critical crossings
    # (measured: 6e-8 dB, 9.5e-7 deg, 2.9e-9 and 6.3e-9 relative in frequency)
    assert ours.gain_margin_db == pytest.approx(20 * math.log10(gm0), abs=1e-6)
    assert ours.phase_margin_deg == pytest.approx(pm0, abs=1e-5)
    assert ours.phase_crossover_hz == pytest.approx(wpc0 / (2 * math.pi), rel=5e-8)
    assert ours.crossover_hz == pytest.approx(wgc0 / (2 * math.pi), rel=5e-8)
    # every crossing we find above 1 Hz is one that control finds too. control also lists
    # crossings below our 1 Hz grid (integrator + rigid body, gain margins of -120 dB and
    # less), which we do not report. Both evaluate the same exact loop; control's 'frd'
    # method interpolates on its own grid, so margins agree to 1e-5 deg / 0.02 dB
    # (measured: 9.5e-7 deg; 0.0127 dB at the steep 2.5 kHz crossing next to the first
    # resonance, <= 5e-5 dB elsewhere; frequencies to 3.3e-6 relative).
    f_gc, f_pc = wgc / (2 * math.pi), wpc / (2 * math.pi)
    assert len(ours.gain_crossovers_hz) == np.count_nonzero(f_gc > 1.0) == 1
    assert len(ours.phase_crossovers_hz) == np.count_nonzero(f_pc > 1.0) == 5
    for f, m in zip(ours.gain_crossovers_hz, ours.phase_margins_deg, strict=True):
        k = int(np.argmin(np.abs(f_gc - f)))
        assert f_gc[k] == pytest.approx(f, rel=1e-5)
        assert pm[k] == pytest.approx(m, abs=1e-5)
    for f, m in zip(ours.phase_crossovers_hz, ours.gain_margins_db, strict=True):
        k = int(np.argmin(np.abs(f_pc - f)))
        assert f_pc[k] == pytest.approx(f, rel=1e-5)
        # 0.02 dB only at the steep 2536 Hz crossing, where control's frd interpolation is
        # off by 0.0127 dB (our margin is the exact loop's, see the headline check above);
        # elsewhere 2e-4 dB, 4x the worst measured (4.7e-5 dB at 165 Hz)
        tol = 0.02 if 2400.0 < f < 2700.0 else 2e-4
        assert 20 * math.log10(gm[k]) == pytest.approx(m, abs=tol)


def test_margins_on_the_twin_match_python_control_where_both_resolve_the_crossing():
    """On the twin the second mode crosses 0 dB twice near 5.8-6.0 kHz; control's frd
    grid misplaces those two by 14-33 Hz, so only the others are compared (measured:
    4.3e-6 dB and 1.5e-6 deg at the critical crossings, <= 1.5e-4 dB at the others)."""
    twin = GalvoTwin()
    ours = loop_margins(twin, C)
    (gm, pm, _, wpc, wgc, _), (gm0, pm0, _, _) = control_margins(C.to_control() * twin.to_control()[0, 0])
    assert ours.stable
    assert ours.gain_margin_db == pytest.approx(20 * math.log10(gm0), abs=2e-5)
    assert ours.phase_margin_deg == pytest.approx(pm0, abs=1e-5)
    assert len(ours.gain_crossovers_hz) == 3  # 944 Hz plus the phase-stabilised 2nd mode
    for f, m in zip(ours.phase_crossovers_hz, ours.gain_margins_db, strict=True):
        k = int(np.argmin(np.abs(wpc / (2 * math.pi) - f)))
        assert 20 * math.log10(gm[k]) == pytest.approx(m, abs=1e-3)  # 6.5x the 1.5e-4 dB measured


def test_default_design_meets_the_targets():
    m = loop_margins(MODEL, C)
    assert m.stable
    assert m.phase_margin_deg >= 30.0 and m.gain_margin_db >= 6.0
    assert 900 < m.crossover_hz < 1000  # the design target (measured 958.5 Hz, pinned below)
    # documented values (FeedbackDesign docstring, docs/feedback.md)
    assert (round(m.crossover_hz), round(m.phase_margin_deg, 1), round(m.gain_margin_db, 1)) == (
        958,
        41.6,
        7.8,
    )
    assert round(m.sensitivity_peak_db, 1) == 5.1
    # robust on the twin as well
    mt = loop_margins(GalvoTwin(), C)
    assert mt.stable and mt.phase_margin_deg >= 30.0 and mt.gain_margin_db >= 6.0


def test_sensitivity_peak_against_a_dense_grid():
    m = loop_margins(MODEL, C)
    f = np.linspace(500.0, 3000.0, 500001)  # 5 mHz spacing around the peak
    s = 1 / np.abs(1 + C.freqresp(f) * MODEL.freqresp(f))
    # the grid's maximum lies within half a spacing of the peak, where the flat top
    # differs by ~1e-11 dB (measured: 6.5e-12 dB, 0.6 mHz)
    assert m.sensitivity_peak_db == pytest.approx(20 * np.log10(s.max()), abs=1e-9)
    assert m.sensitivity_peak_hz == pytest.approx(f[np.argmax(s)], abs=0.003)


@pytest.mark.parametrize("gain", [1.0, 4.0, 0.02])
def test_stability_matches_python_control_closed_loop_poles(gain):
    """Default loop (stable), gain x4 (unstable), gain x0.02 (unstable: the loop is
    conditionally stable, see the -19 dB lower gain margin at 165 Hz). The poles
    themselves are compared, as complex numbers, in tests/test_closedloop.py."""
    c = C * gain
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        poles = control.feedback(c.to_control() * MODEL.full.to_control(), 1).poles()
    ref_stable = bool(np.all(np.abs(poles) < 1.0))
    assert loop_margins(MODEL, c).stable is ref_stable
    assert ref_stable is (gain == 1.0)


def test_deprecated_closed_loop_poles_takes_the_old_order():
    c = C * 4.0
    with pytest.warns(DeprecationWarning, match="closedloop.closed_loop_poles"):
        old = feedback_module.closed_loop_poles(c, MODEL)
    np.testing.assert_array_equal(old, closedloop.closed_loop_poles(MODEL, c))


def test_lower_gain_margin_is_reported():
    m = loop_margins(MODEL, C)
    k = int(np.argmin(np.abs(np.array(m.phase_crossovers_hz) - 165.0)))
    # measured -19.0360 dB (docs/feedback.md prints -19.04); the exact loop, deterministic, and
    # python-control's frd agrees to 4.7e-5 dB (test above): 1e-3 dB pins the value
    assert m.gain_margins_db[k] == pytest.approx(-19.036, abs=1e-3)
    assert "gain margin" in m.summary(detail=True) and "phase margin" in str(m)


# ----------------------------------------------------------------------------- builders
@pytest.mark.parametrize(("freq", "depth", "width"), [(2925.0, 20.0, 800.0), (6053.0, 6.0, 400.0), (500.0, 40.0, 50.0)])
def test_notch_depth_at_centre_is_exact(freq, depth, width):
    """Tustin prewarped at the centre maps j w0 onto e^{j w0 dt}: depth exact to rounding
    (measured: 1.2e-11 dB at worst, the 40 dB notch). At 1 Hz the gain is 1 - O((1 Hz /
    width)^2) (measured 2.0e-8 for the 50 Hz-wide notch); at Nyquist it is 1 to rounding."""
    n = notch_tf(Notch(freq, depth, width), DT)
    assert 20 * np.log10(abs(n.freqresp(freq))) == pytest.approx(-depth, abs=1e-10)
    assert abs(n.freqresp(1.0)) == pytest.approx(1.0, abs=1e-7)  # unit DC and Nyquist gain
    assert abs(n.freqresp(0.5 / DT * 0.999999)) == pytest.approx(1.0, abs=1e-12)
    assert n.is_stable()


def test_pid_matches_the_continuous_pid():
    pid = PID(5000.0, 100.0, 250.0, 3000.0)
    c = pid_tf(pid, DT, prewarp_hz=1000.0)
    # exact at the prewarp frequency (measured 6.9e-15)
    assert complex(c.freqresp(1000.0) / pid.freqresp(1000.0)) == pytest.approx(1.0, abs=1e-13)
    # plain Tustin: s -> (2/dt)(1 - z^-1)/(1 + z^-1) errs by (w dt)^2/12 = 1.2e-4 at 300 Hz
    # (measured 1.28e-4)
    f = np.geomspace(1.0, 300.0, 50)
    plain = pid_tf(pid, DT)
    np.testing.assert_allclose(plain.freqresp(f), pid.freqresp(f), rtol=1.5e-4)
    # prewarped at 1 kHz the map constant is (2/dt)(1 - (w0 dt)^2/12 ...): the integrator
    # and derivative gains move by -/+ (w0 dt)^2 / 12 = 1.3e-3, the price of exactness at
    # 1 kHz; where they nearly cancel (100-200 Hz) the sum is off by more (measured 1.6e-3)
    np.testing.assert_allclose(c.freqresp(f), pid.freqresp(f), rtol=2e-3)
    # integrator pole exactly at z = 1; without integrator no pole there
    assert np.min(np.abs(c.poles() - 1.0)) < 1e-12
    c0 = pid_tf(PID(5000.0, 0.0, 250.0, 3000.0), DT)
    assert c0.order == 1 and np.all(np.abs(c0.poles() - 1.0) > 0.1)


def test_design_is_the_series_product_of_its_blocks():
    design = FeedbackDesign()
    blocks = design.blocks(DT)
    assert len(blocks) == 3
    f = np.geomspace(10.0, 24e3, 300)
    prod = np.prod([b.freqresp(f) for b in blocks], axis=0)
    # the product's expanded coefficients against the blocks' own: measured 1.7e-10
    np.testing.assert_allclose(design.discretize(DT).freqresp(f), prod, rtol=1e-9)
    np.testing.assert_allclose(C.freqresp(f), prod, rtol=1e-9)
    assert C.order == 6


def test_defaults_are_the_papers():
    design = FeedbackDesign()
    assert design.pid == PID(**paper.DEFAULT_PID)
    assert design.notches == tuple(Notch(**n) for n in paper.DEFAULT_NOTCHES)
    assert design.prewarp_hz == paper.DEFAULT_PID_PREWARP_HZ
    c = default_feedback()
    assert c.dt == paper.SAMPLE_TIME_S
    np.testing.assert_array_equal(c.num, C.num)


def test_deprecated_names_warn_and_agree():
    pid, notch = FeedbackDesign().pid, FeedbackDesign().notches[0]
    with pytest.warns(DeprecationWarning, match="pid_tf"):
        old = feedback_module.pid_filter(pid, DT, prewarp_hz=1000.0)
    new = pid_tf(pid, DT, prewarp_hz=1000.0)
    np.testing.assert_array_equal(old.num, new.num)
    np.testing.assert_array_equal(old.den, new.den)
    with pytest.warns(DeprecationWarning, match="notch_tf"):
        old = feedback_module.notch_filter(notch, DT)
    np.testing.assert_array_equal(old.num, notch_tf(notch, DT).num)
    np.testing.assert_array_equal(old.den, notch_tf(notch, DT).den)
    f = np.geomspace(1.0, 1e4, 7)
    with pytest.warns(DeprecationWarning, match=r"PID.freqresp\(\)"):
        old = pid.freqresp_continuous(f)
    np.testing.assert_array_equal(old, pid.freqresp(f))


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: PID(0.0, 100.0, 250.0, 3000.0), "kp"),
        (lambda: PID(1.0, -1.0, 250.0, 3000.0), "integral_hz"),
        (lambda: PID(1.0, 1.0, math.nan, 3000.0), "derivative_hz"),
        (lambda: PID(1.0, 1.0, 1.0, 0.0), "derivative_filter_hz"),
        (lambda: Notch(0.0, 20.0, 100.0), "freq_hz"),
        (lambda: Notch(1000.0, -3.0, 100.0), "depth_db"),
        (lambda: Notch(1000.0, 3.0, 0.0), "width_hz"),
        (lambda: notch_tf(Notch(30e3, 20.0, 100.0), DT), "notch freq_hz must be below Nyquist"),
        (
            lambda: pid_tf(PID(1.0, 1.0, 1.0, 1.0), DT, prewarp_hz=40e3),
            "prewarp_hz must be below Nyquist",
        ),
        (lambda: pid_tf("pid", DT), "pid must be a PID"),
        (lambda: FeedbackDesign(notches=(Notch(1e3, 3.0, 10.0), 5)), r"notches\[1\]"),
        (lambda: FeedbackDesign(notches=5), "notches must be a sequence"),
        (lambda: FeedbackDesign(pid=None), "pid must be a PID"),
        (lambda: FeedbackDesign(prewarp_hz="fast"), "prewarp_hz"),
        (lambda: PID(1.0, 1.0, 1.0, 1.0).freqresp("f"), "freq_hz"),
        (lambda: PID(1.0, 1.0, 1.0, 1.0).freqresp([1.0, math.inf]), "freq_hz must be finite"),
        (lambda: notch_tf(Notch(1e3, 3.0, 10.0), "dt"), "dt"),
        (lambda: default_feedback(-1.0), "dt"),
        (lambda: loop_margins(MODEL, C, n_freq=10), "n_freq"),
    ],
)
def test_errors_name_the_argument(make, match):
    with pytest.raises(DDFFInputError, match=match):
        make()


def test_sample_time_mismatch():
    with pytest.raises(SampleTimeError, match="plant"):
        loop_margins(ModalPlant().discretize(1e-5), C)
    with pytest.raises(SampleTimeError):
        loop_margins(GalvoTwin(dt=1e-5), C)
    with pytest.raises(SampleTimeError):
        loop_margins(DiscreteTF([0.0, 1.0], [1.0, -1.0], 1e-5), C)
