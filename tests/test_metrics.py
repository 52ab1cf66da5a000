"""Tests of the positioning metrics (ddff.metrics, Table IV) on hand-made signals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ddff.errors import DDFFInputError
from ddff.metrics import (
    SETTLING_BAND_RAD,
    PositioningMetrics,
    evaluate,
    peak_error_after,
    settling_time,
    window_rms,
)

DT = 20e-6
BAND = 13.2e-6


# ------------------------------------------------------------------ window_rms
@pytest.mark.parametrize("c", [3e-6, -7.5e-6, 0.0])
def test_rms_of_a_constant_is_its_magnitude(c):
    assert window_rms(np.full(50, c), (10, 40)) == pytest.approx(abs(c), rel=1e-15)


def test_rms_window_is_inclusive_at_both_ends():
    e = np.arange(10.0)
    # samples 2, 3, 4: sqrt((4 + 9 + 16) / 3)
    assert window_rms(e, (2, 4)) == pytest.approx(math.sqrt(29.0 / 3.0), rel=1e-15)
    assert window_rms(e, (9, 9)) == 9.0
    assert window_rms(e, (0, 9)) == pytest.approx(math.sqrt(285.0 / 10.0), rel=1e-15)


def test_rms_of_a_sinusoid_over_whole_periods():
    t = np.arange(101)
    e = 2e-6 * np.sin(2 * np.pi * t / 20)  # window 0..99 holds five periods
    assert window_rms(e, (0, 99)) == pytest.approx(2e-6 / math.sqrt(2.0), rel=1e-12)


@pytest.mark.parametrize(
    ("window", "match"),
    [
        ((5, 10), r"window=\(5, 10\) is outside the data: M_ed=10 but error has 10 samples"),
        ((6, 5), "M_st <= M_ed"),
        ((-1, 5), r"window\[0\]"),
        ((1.5, 5), r"window\[0\]"),
        ((1, 2, 3), "pair"),
        (7, "pair"),
    ],
)
def test_rms_bad_window(window, match):
    with pytest.raises(DDFFInputError, match=match):
        window_rms(np.zeros(10), window)


def test_rms_rejects_nan_naming_error():
    e = np.zeros(10)
    e[4] = np.nan
    with pytest.raises(DDFFInputError, match="error must be finite.*sample 4"):
        window_rms(e, (0, 9))


# ------------------------------------------------------------------ settling_time
def test_settling_time_is_one_sample_after_the_last_excursion():
    e = np.zeros(200)
    e[:40] = 1e-3
    e[57] = -14e-6  # last sample outside the band: k = 57
    e[58:] = 13.0e-6
    assert settling_time(e, dt=DT) == pytest.approx(58 * DT, rel=1e-15)


def test_settling_time_never_outside_is_zero_and_band_edge_is_inside():
    assert settling_time(np.full(30, BAND), dt=DT) == 0.0
    assert settling_time(np.full(30, -BAND), dt=DT) == 0.0


def test_settling_time_outside_at_the_end_is_inf():
    e = np.zeros(30)
    e[-1] = 2 * BAND
    assert settling_time(e, dt=DT) == math.inf


def test_settling_time_band_is_a_parameter():
    e = np.r_[np.full(10, 50e-6), np.full(10, 20e-6), np.zeros(10)]
    assert settling_time(e, dt=DT) == pytest.approx(20 * DT)  # 20 urad is outside 13.2
    assert settling_time(e, dt=DT, band_rad=25e-6) == pytest.approx(10 * DT)
    assert settling_time(e, dt=1.0, band_rad=60e-6) == 0.0


def test_settling_time_of_a_decaying_oscillation_matches_a_loop():
    # e(t) = E rho^t cos(w t): brute-force scan from the end for the last |e| > band
    t = np.arange(400)
    e = 300e-6 * 0.97**t * np.cos(2 * np.pi * 0.05 * t)
    k = max(i for i in range(t.size) if abs(e[i]) > BAND)
    assert settling_time(e, dt=DT) == pytest.approx((k + 1) * DT, rel=1e-15)


@pytest.mark.parametrize(
    ("kwargs", "match"), [({"dt": 0.0}, "dt"), ({"dt": DT, "band_rad": -1.0}, "band_rad")]
)
def test_settling_time_bad_arguments(kwargs, match):
    with pytest.raises(DDFFInputError, match=match):
        settling_time(np.zeros(5), **kwargs)


# ------------------------------------------------------------------ peak_error_after
def test_peak_error_after():
    e = np.array([9.0, -1.0, 3.0, -4.0, 2.0, 8.0])
    assert peak_error_after(e, 1) == 8.0
    assert peak_error_after(e, 1, end_sample=4) == 4.0
    assert peak_error_after(e, 5) == 8.0
    with pytest.raises(DDFFInputError, match="start_sample"):
        peak_error_after(e, 6)


# ------------------------------------------------------------------ evaluate
def _overshoot_run(n: int = 300) -> tuple[np.ndarray, float]:
    """A C1-like run: y reaches Y_r at 24, then overshoots 20 urad at samples 30-31."""
    y_r = 0.5e-3
    y = np.full(n, y_r)
    y[:24] = np.linspace(0.0, y_r, 25)[:-1]
    y[30] = y_r + 20e-6
    y[31] = y_r - 15e-6
    y[200] = 0.0  # after M_ed = 124: must be ignored
    return y, y_r


def test_evaluate_known_answers():
    y, y_r = _overshoot_run()
    m = evaluate(y, y_r, (24, 124), 24, DT)
    assert isinstance(m, PositioningMetrics)
    # window 24..124 (101 samples) holds two nonzero errors, -20 and +15 urad
    assert m.rms_rad == pytest.approx(math.sqrt((20e-6**2 + 15e-6**2) / 101), rel=1e-12)
    assert m.settling_s == pytest.approx(32 * DT, rel=1e-15)  # last outside: sample 31
    assert m.peak_after_target_rad == pytest.approx(20e-6, rel=1e-9)
    assert m.meets_spec is False
    assert m.target_settling_s == pytest.approx(0.48e-3)
    assert m.window == (24, 124) and m.band_rad == SETTLING_BAND_RAD
    assert "MISSES" in m.summary()


def test_evaluate_spec_met_and_equivalences():
    y, y_r = _overshoot_run()
    y[30:32] = y_r  # remove the overshoot
    m = evaluate(y, y_r, (24, 124), 24, DT)
    # the ramp leaves the band for the last time at sample 23 (error Y_r / 25 = 20 urad)
    assert m.settling_s == pytest.approx(24 * DT)
    assert m.meets_spec and m.rms_rad == 0.0 and m.peak_after_target_rad == 0.0
    # a wider band: meets the spec even with the overshoot; consistent with settling_s
    y2, _ = _overshoot_run()
    wide = evaluate(y2, y_r, (24, 124), 24, DT, band_rad=25e-6)
    assert wide.meets_spec and wide.settling_s <= wide.target_settling_s
    assert wide.peak_after_target_rad <= wide.band_rad


def test_evaluate_not_settled_by_window_end():
    y, y_r = _overshoot_run()
    y[124] = y_r + 1e-4
    m = evaluate(y, y_r, (24, 124), 24, DT)
    assert m.settling_s == math.inf and not m.meets_spec


def test_evaluate_negative_stroke():
    y, y_r = _overshoot_run()
    m_pos = evaluate(y, y_r, (24, 124), 24, DT)
    m_neg = evaluate(-y, -y_r, (24, 124), 24, DT)
    assert m_pos == m_neg  # e = Y_r - y flips sign exactly, |e| is unchanged


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((np.r_[np.nan, np.zeros(130)], 0.5e-3, (24, 124), 24, DT), "y must be finite"),
        ((np.zeros(100), 0.5e-3, (24, 124), 24, DT), "outside the data: M_ed=124 but y has 100 samples"),
        ((np.zeros(130), np.inf, (24, 124), 24, DT), "stroke_rad"),
        ((np.zeros(130), 0.5e-3, (24, 124), 125, DT), "target_settling_samples=125"),
        ((np.zeros(130), 0.5e-3, (24, 124), -1, DT), "target_settling_samples"),
        ((np.zeros(130), 0.5e-3, (24, 124), 24, -DT), "dt"),
        ((np.zeros((2, 130)), 0.5e-3, (24, 124), 24, DT), "y must be 1-D"),
    ],
)
def test_evaluate_bad_input(args, match):
    with pytest.raises(DDFFInputError, match=match):
        evaluate(*args)


def test_error_spectrum_finds_a_known_tone():
    from ddff.metrics import error_spectrum

    dt = 20e-6
    t = np.arange(4000) * dt
    e = 1e-6 * np.sin(2 * np.pi * 800.0 * t) * np.exp(-t / 2e-3)
    peak, share = error_spectrum(e, dt=dt)
    # FFT bin 6.1 Hz; damping widens the peak slightly: measured 793.5 Hz, one bin off
    assert abs(peak - 800.0) < 10.0
    assert share > 0.8  # measured 0.88


@pytest.mark.parametrize("rel", [-1e-15, 1e-15])
def test_a_sample_on_the_band_edge_to_round_off_is_inside(rel):
    """The band's edge is inside; a sample on it to round-off too, on both sides: the
    error perturbed by 1e-15, and the output of evaluate perturbed by 1e-15 (its error is a
    difference of positions of 1 mrad, good to their rounding, 1e-18 rad here)."""
    band = SETTLING_BAND_RAD
    e = np.array([1e-3, band * (1 + rel), 0.0, 0.0, 0.0])
    assert settling_time(e, dt=DT) == pytest.approx(DT, rel=1e-12)  # the last sample outside is 0
    assert settling_time(np.array([1e-3, band * (1 + 1e-9), 0.0, 0.0]), dt=DT) == pytest.approx(2 * DT)
    stroke = 1e-3
    y = np.full(40, stroke)
    y[:5] = 0.0
    y[20] = stroke - band  # exactly on the edge at the target settling sample
    m = evaluate(y * (1 + rel), stroke, (10, 39), 20, DT)
    assert m.meets_spec and m.settling_s == pytest.approx(5 * DT)
    y[20] = stroke - band * (1 + 1e-9)
    assert not evaluate(y, stroke, (10, 39), 20, DT).meets_spec


@pytest.mark.parametrize("rel", [-1e-15, 1e-15])
def test_error_spectrum_of_an_error_constant_to_round_off_is_nan(rel):
    """An error settled at 5 urad but for one sample 1e-15 off (either side) has no
    transient: no peak frequency, no band share (nan), as for an exactly constant error;
    a transient of 1e-9 of it is one."""
    from ddff.metrics import error_spectrum

    e = np.full(1000, 5e-6)
    e[100] *= 1.0 + rel
    assert all(math.isnan(x) for x in error_spectrum(e, dt=DT))
    assert all(math.isnan(x) for x in error_spectrum(np.full(1000, 5e-6), dt=DT))
    e[100] = 5e-6 * (1.0 + 1e-9)
    assert not math.isnan(error_spectrum(e, dt=DT)[0])
