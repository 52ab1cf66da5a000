"""Low-pass blocks of C(z): LowPass, lowpass_tf and FeedbackDesign(lowpasses=...).

References are independent of ddff's discretization: python-control's ``c2d`` (Tustin,
prewarped; it goes through a state-space realisation, not scipy's polynomial
``bilinear``) of continuous forms written out here from the formulas, and closed-form
values of the continuous responses at the corner.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from ddff import DDFFInputError, paper
from ddff.feedback import (
    PID,
    FeedbackDesign,
    LowPass,
    Notch,
    default_feedback,
    lowpass_tf,
    notch_tf,
    pid_tf,
)

DT = 20e-6
NYQUIST = 0.5 / DT

#: (freq_hz, order, damping): both orders, low and high corners, light and heavy damping.
CASES = [
    (200.0, 1, math.sqrt(0.5)),
    (2000.0, 1, 0.3),
    (24000.0, 1, math.sqrt(0.5)),
    (50.0, 2, math.sqrt(0.5)),
    (3000.0, 2, 0.3),
    (8000.0, 2, math.sqrt(0.5)),
    (15000.0, 2, 1.5),
]


def _continuous(freq_hz: float, order: int, damping: float) -> tuple[list[float], list[float]]:
    """The continuous low-pass written out from the formulas (not LowPass.continuous)."""
    w = 2 * math.pi * freq_hz
    if order == 1:
        return [1.0], [1.0 / w, 1.0]  # 1 / (1 + s/w)
    return [w * w], [1.0, 2 * damping * w, w * w]


def _control_lowpass(freq_hz: float, order: int, damping: float):
    num, den = _continuous(freq_hz, order, damping)
    return control.c2d(control.tf(num, den), DT, method="tustin", prewarp_frequency=2 * math.pi * freq_hz)


def _on_circle(sys, f: np.ndarray) -> np.ndarray:
    return np.asarray(sys(np.exp(2j * np.pi * f * DT)))


@pytest.mark.parametrize(("freq_hz", "order", "damping"), CASES)
def test_frequency_response_matches_python_control_tustin(freq_hz, order, damping):
    ours = lowpass_tf(LowPass(freq_hz, order, damping), DT)
    assert ours.order == order
    f = np.array([0.0, 1.0, 10.0, 100.0, freq_hz / 3, freq_hz, 1.5 * freq_hz, 5000.0, 12000.0, 20000.0])
    ref = _on_circle(_control_lowpass(freq_hz, order, damping), f)
    # Same map, two routes (state space vs polynomials): they agree to rounding, 3.4e-11
    # measured worst (the 50 Hz 2nd-order filter at 20 kHz: poles 6e-3 from z = 1, |H|
    # ~ 6e-6; <= 2e-14 for the others). Up to 20 kHz only: the Tustin zeros at z = -1
    # make |H| -> 0 at Nyquist, where the relative difference of two roundings grows
    # without bound (7e-8 at 24.9 kHz).
    np.testing.assert_allclose(ours.freqresp(f), ref, rtol=1e-10, atol=0)


@pytest.mark.parametrize(("freq_hz", "order", "damping"), CASES)
def test_continuous_matches_the_formula(freq_hz, order, damping):
    num, den = LowPass(freq_hz, order, damping).continuous()
    ref_num, ref_den = _continuous(freq_hz, order, damping)
    # num/den may differ by a common factor; compare the responses (rounding only)
    s = 2j * np.pi * np.array([1.0, freq_hz, 10 * freq_hz])
    np.testing.assert_allclose(
        np.polyval(num, s) / np.polyval(den, s), np.polyval(ref_num, s) / np.polyval(ref_den, s), rtol=1e-14
    )


@pytest.mark.parametrize("freq_hz", [100.0, 1000.0, 5000.0, 20000.0, 24500.0])
@pytest.mark.parametrize("order", [1, 2])
def test_prewarping_maps_the_corner_exactly(freq_hz, order):
    h = lowpass_tf(LowPass(freq_hz, order), DT).freqresp(freq_hz)
    # |1 / (1 + j)| = 1/sqrt(2) (order 1); |w^2 / (-w^2 + 2 j w^2 / sqrt(2) + w^2)| =
    # 1/sqrt(2) (order 2, damping 1/sqrt(2)); prewarping makes the discrete response equal
    # the continuous one at the corner, so only rounding is left: measured 4.3e-13 at
    # 100 Hz, order 2 (poles 1.3e-2 from z = 1, cancellation in den), <= 6e-15 otherwise.
    assert abs(h) == pytest.approx(1 / math.sqrt(2), abs=1e-12)
    # the phase too: -45 deg (order 1), -90 deg (order 2); measured <= 2.5e-11 deg
    assert math.degrees(np.angle(h)) == pytest.approx(-45.0 * order, abs=1e-9)


@pytest.mark.parametrize(("freq_hz", "order", "damping"), [*CASES, (1.0, 2, 0.05), (0.01, 1, 1.0)])
def test_dc_gain_is_one(freq_hz, order, damping):
    h = lowpass_tf(LowPass(freq_hz, order, damping), DT)
    # A low-pass has unit DC gain by definition; lowpass_tf rescales the numerator so the
    # coefficient sums agree to the last bit (plain bilinear coefficients lose up to 1e-8
    # at a 1 Hz corner, where sum(den) ~ (w dt)^2 comes from cancellation).
    assert h.dcgain() == pytest.approx(1.0, abs=1e-14)
    assert abs(h.freqresp(0.0) - 1.0) <= 1e-14


def test_design_with_lowpasses_is_the_product_of_independently_discretized_blocks():
    lps = (LowPass(9000.0), LowPass(15000.0, order=1))
    design = FeedbackDesign(lowpasses=lps)
    c = design.discretize(DT)
    assert len(design.blocks(DT)) == 1 + len(paper.DEFAULT_NOTCHES) + len(lps)
    assert c.order == default_feedback(DT).order + 3

    # the reference: each block written from its formula, discretized by python-control
    s = control.tf("s")
    pid = paper.DEFAULT_PID
    wi, wd, wf = (2 * math.pi * pid[k] for k in ("integral_hz", "derivative_hz", "derivative_filter_hz"))
    blocks = [
        control.c2d(
            pid["kp"] * (1 + wi / s + (s / wd) / (1 + s / wf)),
            DT,
            method="tustin",
            prewarp_frequency=2 * math.pi * paper.DEFAULT_PID_PREWARP_HZ,
        )
    ]
    for n in paper.DEFAULT_NOTCHES:
        w = 2 * math.pi * n["freq_hz"]
        zp = n["width_hz"] / (2 * n["freq_hz"])
        zz = zp * 10 ** (-n["depth_db"] / 20)
        notch = (s**2 + 2 * zz * w * s + w**2) / (s**2 + 2 * zp * w * s + w**2)
        blocks.append(control.c2d(notch, DT, method="tustin", prewarp_frequency=w))
    blocks += [_control_lowpass(lp.freq_hz, lp.order, lp.damping) for lp in lps]

    f = np.geomspace(10.0, 20000.0, 400)
    ref = np.prod([_on_circle(b, f) for b in blocks], axis=0)
    # Block by block ddff and control agree to 5.5e-12 (the PID, measured); what is left
    # is the rounding of one multiplied-out 9th-order polynomial pair with its integrator
    # pole at z = 1, worst at the lowest frequency: measured 2.2e-10 from 10 Hz (1.9e-9
    # at 1 Hz, hence the 10 Hz start), 1e-9 as in tests/test_feedback.py's series-product
    # check of the default design.
    np.testing.assert_allclose(c.freqresp(f), ref, rtol=1e-9, atol=0)
    # the low-passes leave the low-frequency loop alone and attenuate above their corners:
    # at 10 Hz |ratio| - 1 ~ -(f/f_c)^2 ~ 1e-6 and the phase lag is ~2 d f/f_c + f/f_c
    # = 2.2e-3 rad continuous (less after prewarping: the corners are mapped exactly,
    # low frequencies are compressed by 11 % at 9 kHz)
    c0 = default_feedback(DT)
    ratio = c.freqresp(10.0) / c0.freqresp(10.0)
    assert abs(abs(ratio) - 1) < 1e-5
    assert -3e-3 < np.angle(ratio) < 0  # measured -1.86e-3 rad (|ratio| - 1: -1.0e-7)
    assert abs(c.freqresp(20000.0)) < abs(c0.freqresp(20000.0)) / 2


def test_design_blocks_are_pid_then_notches_then_lowpasses():
    lp = LowPass(9000.0, 1)
    design = FeedbackDesign(PID(4000.0, 50.0, 300.0, 3000.0), (Notch(3000.0, 10.0, 500.0),), 800.0, (lp,))
    got = design.blocks(DT)
    want = (
        pid_tf(design.pid, DT, prewarp_hz=800.0),
        notch_tf(design.notches[0], DT),
        lowpass_tf(lp, DT),
    )
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        # the same computation, so the same bits
        np.testing.assert_array_equal(g.num, w.num)
        np.testing.assert_array_equal(g.den, w.den)


def test_design_with_lowpasses_is_hashable_and_cached():
    a = FeedbackDesign(lowpasses=[LowPass(9000.0)])  # a list is stored as a tuple
    b = FeedbackDesign(lowpasses=(LowPass(9000.0),))
    assert a.lowpasses == b.lowpasses == (LowPass(9000.0),)
    assert a == b and hash(a) == hash(b)
    assert a.discretize(DT) is b.discretize(DT)  # one discretization per design and dt
    assert a != FeedbackDesign() and a != FeedbackDesign(lowpasses=(LowPass(9000.0, damping=0.5),))


def test_default_design_unchanged():
    c_default = FeedbackDesign().discretize(DT)
    assert FeedbackDesign().lowpasses == ()
    assert FeedbackDesign() == FeedbackDesign(lowpasses=())
    # the design without low-passes, built block by block as before the field existed
    pid = PID(**paper.DEFAULT_PID)
    ref = pid_tf(pid, DT, prewarp_hz=paper.DEFAULT_PID_PREWARP_HZ)
    for n in paper.DEFAULT_NOTCHES:
        ref = ref * notch_tf(Notch(**n), DT)
    # same operations in the same order: bit-identical coefficients
    np.testing.assert_array_equal(c_default.num, ref.num)
    np.testing.assert_array_equal(c_default.den, ref.den)
    assert len(FeedbackDesign().blocks(DT)) == 1 + len(paper.DEFAULT_NOTCHES)
    # positional construction of the three original fields still works
    assert FeedbackDesign(pid, tuple(Notch(**n) for n in paper.DEFAULT_NOTCHES), 1000.0) == FeedbackDesign()


def test_lowpass_defaults_and_normalisation():
    lp = LowPass(1000)
    assert (lp.freq_hz, lp.order, lp.damping) == (1000.0, 2, 0.7071067811865476)
    assert isinstance(lp.freq_hz, float) and isinstance(lp.order, int)
    assert LowPass(1000.0, 2.0).order == 2  # an integral float is accepted as an int
    assert LowPass(1000.0, np.int64(1)) == LowPass(1000.0, 1)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"freq_hz": 0.0}, "freq_hz"),
        ({"freq_hz": -5.0}, "freq_hz"),
        ({"freq_hz": math.nan}, "freq_hz"),
        ({"freq_hz": math.inf}, "freq_hz"),
        ({"freq_hz": "1 kHz"}, "freq_hz"),
        ({"freq_hz": 1000.0, "order": 3}, "order"),
        ({"freq_hz": 1000.0, "order": 0}, "order"),
        ({"freq_hz": 1000.0, "order": 1.5}, "order"),
        ({"freq_hz": 1000.0, "order": True}, "order"),
        ({"freq_hz": 1000.0, "damping": 0.0}, "damping"),
        ({"freq_hz": 1000.0, "damping": -0.7}, "damping"),
        ({"freq_hz": 1000.0, "order": 1, "damping": 0.0}, "damping"),  # validated though unused
    ],
)
def test_bad_lowpass_raises_naming_the_field(kwargs, field):
    with pytest.raises(DDFFInputError, match=field):
        LowPass(**kwargs)


@pytest.mark.parametrize("freq_hz", [NYQUIST, NYQUIST + 1.0, 1e6])
def test_corner_at_or_above_nyquist_raises(freq_hz):
    lp = LowPass(freq_hz)  # valid in continuous time; the sample time decides
    with pytest.raises(DDFFInputError, match=r"freq_hz must be below Nyquist 25000 Hz"):
        lowpass_tf(lp, DT)
    with pytest.raises(DDFFInputError, match=r"freq_hz must be below Nyquist"):
        FeedbackDesign(lowpasses=(lp,)).discretize(DT)


def test_lowpass_tf_bad_arguments():
    with pytest.raises(DDFFInputError, match="lowpass must be a LowPass"):
        lowpass_tf(Notch(1000.0, 10.0, 100.0), DT)
    with pytest.raises(DDFFInputError, match="dt"):
        lowpass_tf(LowPass(1000.0), 0.0)


@pytest.mark.parametrize(
    ("lowpasses", "message"),
    [
        ((Notch(1000.0, 10.0, 100.0),), r"lowpasses\[0\] must be a LowPass, got Notch"),
        ((LowPass(1000.0), 1000.0), r"lowpasses\[1\] must be a LowPass, got float"),
        (LowPass(1000.0), "lowpasses must be a sequence of LowPass, got LowPass"),
        ("lowpass", "lowpasses must be a sequence of LowPass, got str"),
        (None, "lowpasses must be a sequence of LowPass, got NoneType"),
    ],
)
def test_bad_lowpasses_in_design_raise_naming_the_field(lowpasses, message):
    with pytest.raises(DDFFInputError, match=message):
        FeedbackDesign(lowpasses=lowpasses)


def test_notch_validation_unchanged():
    # notches and lowpasses share one validator; the notch messages are as before
    with pytest.raises(DDFFInputError, match=r"notches\[0\] must be a Notch, got LowPass"):
        FeedbackDesign(notches=(LowPass(1000.0),))
    with pytest.raises(DDFFInputError, match="notches must be a sequence of Notch, got int"):
        FeedbackDesign(notches=3)
