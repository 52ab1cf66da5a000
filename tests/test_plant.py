"""Modal plant eq. (1): continuous response, Tustin with prewarp, dead-time approximants."""

import math

import numpy as np
import pytest

from ddff import DDFFInputError, ModalPlant, Mode, dead_time_filter, dead_time_tf, thiran

DT = 20e-6


def test_table2_defaults():
    p = ModalPlant()
    assert p.ksa_nm_per_v == 3.00e-3 and p.inertia_kgm2 == 1.62e-6 and p.dead_time_s == 29.49e-6
    assert [(m.freq_hz, m.damping, m.coefficient) for m in p.modes] == [
        (2925.0, 6.77e-3, 0.40),
        (6053.0, 8.23e-3, -1.54),
    ]


def test_continuous_response_matches_control_with_delay():
    p = ModalPlant()
    f = np.geomspace(10, 20000, 40)
    s = 2j * np.pi * f
    # python-control builds the rational part independently from the same parameters
    ref = p.to_control()(s) * np.exp(-s * p.dead_time_s)
    np.testing.assert_allclose(p.freqresp(f), ref, rtol=1e-8)


def test_tustin_identity_plain_and_prewarped():
    # Tustin maps z = e^{jwT} to s = j c tan(wT/2): P_d(e^{jwT}) == P_c(j c tan(wT/2)),
    # an exact identity checked against the continuous formula (c = 2/T plain; with
    # per-mode prewarp each modal term uses c_i = w_i / tan(w_i T / 2)).
    p = ModalPlant(dead_time_s=0.0)
    f = np.geomspace(10, 20000, 40)
    t = np.tan(np.pi * f * DT)
    plain = p.discretize(DT, prewarp=None).delay_free.freqresp(f)
    ref = ModalPlant(dead_time_s=0.0).freqresp(2.0 / DT * t / (2 * np.pi))
    np.testing.assert_allclose(plain, ref, rtol=1e-7)
    warped = p.discretize(DT, prewarp="modes").delay_free.freqresp(f)
    s_rigid = 1j * 2.0 / DT * t
    ref_w = 1.0 / s_rigid**2
    for m in p.modes:
        w = m.omega_rad_s
        s_i = 1j * w / np.tan(w * DT / 2) * t
        ref_w = ref_w + m.coefficient / (s_i**2 + 2 * m.damping * w * s_i + w**2)
    np.testing.assert_allclose(warped, p.gain * ref_w, rtol=1e-7)


def _peak_hz(sys, lo, hi):
    f = np.linspace(lo, hi, 20001)
    return f[np.argmax(np.abs(sys.freqresp(f)))]


def test_prewarp_puts_resonances_in_place_and_plain_tustin_shifts_them():
    p = ModalPlant(dead_time_s=0.0)
    warped = p.discretize(DT, prewarp="modes").delay_free
    plain = p.discretize(DT, prewarp=None).delay_free
    cont = p.freqresp(np.linspace(5600, 6400, 20001), with_dead_time=False)
    f_cont = np.linspace(5600, 6400, 20001)[np.argmax(np.abs(cont))]
    # the peak of a lightly damped mode sits at w*sqrt(1-2 zeta^2) ~ w: grid 0.04 Hz. Measured
    # 0.20 Hz (3.3e-5; 0.16 Hz with this mode alone): the rigid-body term, plain Tustin, and
    # the other mode move the peak a little; 0.5 Hz is 2.5x that, deterministic (plain
    # Tustin: -269 Hz)
    assert abs(_peak_hz(warped, 5600, 6400) - f_cont) < 0.5
    shift = _peak_hz(plain, 5000, 6400) / f_cont - 1
    # docs/paper-notes.md: plain Tustin moves the 6.05 kHz mode by ~ -4.5 % (measured -4.44 %)
    assert -0.05 < shift < -0.04


@pytest.mark.parametrize("method", ["thiran", "integer+thiran", "pade"])
def test_dead_time_approximants_low_frequency_phase(method):
    L = 29.49e-6
    g = dead_time_tf(L, DT, method=method)
    f = np.array([10.0, 100.0, 500.0, 1000.0])
    err_deg = np.degrees(np.angle(g.freqresp(f) * np.exp(2j * np.pi * f * L)))
    # the approximants' phase error grows as f^3; worst at 1 kHz, measured 0.0163 deg (thiran),
    # 0.0140 (pade), 0.0035 (integer+thiran): deterministic, 0.05 deg is 3x the worst
    assert np.all(np.abs(err_deg) < 0.05)
    np.testing.assert_allclose(np.abs(g.freqresp(f)), 1.0, atol=1e-9 if method != "pade" else 1e-9)


def test_thiran_group_delay_and_allpass():
    for d, n in [(1.4745, 1), (1.4745, 2), (0.4745, 1), (3.2, 3)]:
        g = thiran(d, n, DT)
        w = 1e-4
        ph = np.unwrap(np.angle(g.freqresp(np.array([w, 2 * w]) / (2 * np.pi * DT))))
        # maximally flat group delay at DC equals the requested delay
        assert abs(-(ph[1] - ph[0]) / w - d) < 1e-5
        np.testing.assert_allclose(np.abs(g.freqresp(np.linspace(1, 24000, 7))), 1.0, rtol=1e-12)
        assert g.is_stable()
    with pytest.raises(DDFFInputError, match="delay_samples"):
        thiran(0.5, 2, DT)


def test_default_dead_time_is_strictly_proper_and_integer_option():
    full = ModalPlant().discretize(DT).full
    assert full.num[0] == 0.0 and full.delay_samples == 1
    g = dead_time_tf(29.49e-6, DT, method="integer")
    assert g.delay_samples == 1 and g.is_fir


def test_any_number_of_modes_and_errors():
    p = ModalPlant(modes=(Mode(1000.0, 0.01, 0.2), Mode(3000.0, 0.02, -0.3), Mode(9000.0, 0.01, 0.1)))
    d = p.discretize(DT)
    assert d.delay_free.order == 8
    rigid = ModalPlant(modes=())
    assert rigid.discretize(DT).delay_free.order == 2
    with pytest.raises(DDFFInputError, match="freq_hz"):
        Mode(-1.0, 0.01, 0.2)
    with pytest.raises(DDFFInputError, match="prewarp"):
        p.discretize(DT, prewarp=30000.0)
    with pytest.raises(DDFFInputError, match="dead_time"):
        p.discretize(DT, dead_time="bogus")  # type: ignore[arg-type]
    assert math.isclose(ModalPlant().gain, 3e-3 / 1.62e-6)


def test_thiran_order_is_honoured_by_integer_plus_thiran():
    """Bug of 0.1: ``thiran_order`` was ignored for the default "integer+thiran" method.

    Order n puts n - 1 whole samples into the Thiran part (stable for a delay above
    n - 1 samples); both keep the exact DC group delay L / dt = 1.4745 samples, and the
    second-order filter holds the phase closer at high frequency (independent check: the
    exact phase -w L of e^{-sL}).
    """
    L = 29.49e-6
    g1 = dead_time_tf(L, DT, method="integer+thiran", thiran_order=1)
    g2 = dead_time_tf(L, DT, method="integer+thiran", thiran_order=2)
    assert (g1.delay_samples, g1.den.size - 1) == (1, 1)
    assert (g2.delay_samples, g2.den.size - 1) == (0, 2)
    w = 1e-4
    for g in (g1, g2):
        ph = np.unwrap(np.angle(g.freqresp(np.array([w, 2 * w]) / (2 * np.pi * DT))))
        assert abs(-(ph[1] - ph[0]) / w - L / DT) < 1e-5
    f = 6053.0
    err = [abs(np.angle(g.freqresp(f) * np.exp(2j * np.pi * f * L))) for g in (g1, g2)]
    assert err[1] < err[0]
    m1 = ModalPlant().discretize(DT, thiran_order=1)
    m2 = ModalPlant().discretize(DT, thiran_order=2)
    assert m2.dead_time.den.size == 3 and m1.dead_time.den.size == 2
    with pytest.raises(DDFFInputError, match="thiran_order=3"):
        dead_time_tf(L, DT, method="integer+thiran", thiran_order=3)


def test_with_modes_replaces_only_the_modes():
    p = ModalPlant()
    q = p.with_modes((Mode(1000.0, 0.01, 0.2),))
    assert q.modes == (Mode(1000.0, 0.01, 0.2),) and q.gain == p.gain and q.dead_time_s == p.dead_time_s
    with pytest.raises(DDFFInputError, match="modes"):
        p.with_modes((1.0,))  # type: ignore[arg-type]


def test_deprecated_dead_time_filter_warns_and_equals_dead_time_tf():
    with pytest.warns(DeprecationWarning, match="dead_time_tf"):
        old = dead_time_filter(29.49e-6, DT, method="thiran")
    new = dead_time_tf(29.49e-6, DT, method="thiran")
    np.testing.assert_array_equal(old.num, new.num)
    np.testing.assert_array_equal(old.den, new.den)


def test_table2_defaults_come_from_the_paper_module():
    from ddff import paper

    p = ModalPlant()
    assert (p.ksa_nm_per_v, p.inertia_kgm2, p.dead_time_s) == tuple(paper.TABLE2_PLANT.values())
    assert tuple((m.freq_hz, m.damping, m.coefficient) for m in p.modes) == paper.TABLE2_MODES


def test_discretization_is_memoized_per_argument():
    """Equal plants and arguments share one (immutable) result; any difference is its own."""
    from ddff import FeedbackDesign

    a, b = ModalPlant().discretize(DT), ModalPlant().discretize(DT)
    assert a is b
    assert ModalPlant().discretize(DT, thiran_order=2) is not a
    assert ModalPlant().discretize(DT, prewarp=None) is not a
    assert ModalPlant(dead_time_s=30e-6).discretize(DT) is not a
    assert FeedbackDesign().discretize(DT) is FeedbackDesign().discretize(DT)
    assert FeedbackDesign(prewarp_hz=None).discretize(DT) is not FeedbackDesign().discretize(DT)
    with pytest.raises(ValueError):
        a.delay_free.num[0] = 1.0  # shared, so read-only
    with pytest.raises(DDFFInputError, match="thiran_order"):
        ModalPlant().discretize(DT, thiran_order=[1])  # unhashable: the uncached path names it


@pytest.mark.parametrize("rel", [-1e-15, 0.0, 1e-15])
def test_whole_samples_of_dead_time_to_round_off_are_a_pure_delay(rel):
    """"integer+thiran" takes a dead time of whole samples as a pure delay; L / dt is that
    to round-off from either side (0.3e-3 / 20e-6 is 14.999999999999998), which gave a
    Thiran section with a 9e-16 pole instead of z^-15."""
    for samples in (3, 15, 1000):
        g = dead_time_tf(samples * 20e-6 * (1.0 + rel), 20e-6, method="integer+thiran")
        assert g.is_fir and g.num.tolist() == [0.0] * samples + [1.0]
    g = dead_time_tf(0.3e-3, 20e-6, method="integer+thiran")
    assert g.is_fir and g.delay_samples == 15
    assert not dead_time_tf(15.5 * 20e-6, 20e-6, method="integer+thiran").is_fir  # a real fraction stays
