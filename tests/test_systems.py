"""DiscreteTF / DelayedSystem: alignment, interop with python-control, errors."""

import control
import numpy as np
import pytest
from scipy import signal

from ddff import DDFFInputError, DelayedSystem, DiscreteTF, SampleTimeError, as_discrete_tf, split_dead_time
from ddff.plant import ModalPlant

DT = 20e-6


def assert_close(a, b, tol=1e-7):
    """Pointwise relative agreement. Evaluating the degree-8 denominator near z = 1
    (the rigid-body double pole) cancels: relative error ~ eps * |den|_1 / |den(e^jwT)|
    ~ 1e-16 * 100 / (w T)^2 = 6e-9 at 10 Hz, so 1e-7 leaves a margin of 10."""
    np.testing.assert_allclose(a, b, rtol=tol)


def test_filter_alignment_matches_lfilter_and_delay():
    rng = np.random.default_rng(0)
    x = rng.standard_normal(50)
    g = DiscreteTF([0.0, 0.0, 0.3, -0.1], [1.0, -0.5, 0.06], DT)
    # scipy.signal.lfilter uses the same z^-1 convention: exact agreement expected
    np.testing.assert_allclose(g.filter(x), signal.lfilter(g.num, g.den, x), rtol=0, atol=1e-15)
    assert g.delay_samples == 2
    assert np.all(g.filter(x)[:2] == 0.0)


def test_sos_path_matches_lfilter_for_stable_high_order():
    # product of well-damped sections: both forms are accurate, agreement to 1e-12
    g = DiscreteTF([1.0], [1.0, -0.5], DT)
    for p in (0.6, 0.7, 0.8):
        g = g * DiscreteTF([0.2, 0.1], np.poly([p * np.exp(0.3j), p * np.exp(-0.3j)]).real, DT)
    x = np.random.default_rng(1).standard_normal(300)
    np.testing.assert_allclose(g.filter(x), signal.lfilter(g.num, g.den, x), atol=1e-12)


def test_roundtrip_control_freqresp():
    plant = ModalPlant().discretize(DT).full
    sys_c = plant.to_control()
    f = np.array([10.0, 500.0, 2925.0, 6053.0, 20000.0])
    # python-control evaluates the same rational function independently
    ref = sys_c(np.exp(2j * np.pi * f * DT))
    assert_close(plant.freqresp(f), ref)
    back = as_discrete_tf(sys_c, dt=DT)
    assert_close(back.freqresp(f), plant.freqresp(f))
    # a StateSpace converts too
    ss = control.tf2ss(control.tf([0.5, 0.1], [1.0, -0.3], DT))
    g = as_discrete_tf(ss)
    np.testing.assert_allclose(
        g.freqresp(f), control.tf([0.5, 0.1], [1.0, -0.3], DT)(np.exp(2j * np.pi * f * DT))
    )


def test_control_strictly_proper_alignment():
    # 1/(z - 0.5) = z^-1 / (1 - 0.5 z^-1): one sample of delay
    g = as_discrete_tf(control.tf([1.0], [1.0, -0.5], DT))
    assert g.delay_samples == 1
    np.testing.assert_allclose(g.impulse(4), [0.0, 1.0, 0.5, 0.25])


@pytest.mark.parametrize(
    "sys, match",
    [
        (control.tf([1.0], [1.0, 1.0]), "continuous"),
        (control.tf([1.0], [1.0, 0.5], True), "unspecified"),
        (control.tf([1.0], [1.0, 0.5], 1e-4), "sample time"),
        (control.tf([1.0, 0.0, 0.0], [1.0, 0.5], DT), "improper"),
        ("not a system", "must be"),
    ],
)
def test_conversion_errors(sys, match):
    with pytest.raises(DDFFInputError, match=match):
        as_discrete_tf(sys, dt=DT, name="controller")


def test_sample_time_error_is_value_error_naming_argument():
    with pytest.raises(ValueError, match="controller"):
        as_discrete_tf(control.tf([1.0], [1.0, 0.5], 1e-4), dt=DT, name="controller")
    with pytest.raises(SampleTimeError):
        DiscreteTF([1.0], [1.0], DT) * DiscreteTF([1.0], [1.0], 2 * DT)


def test_bad_coefficients():
    with pytest.raises(DDFFInputError, match="den"):
        DiscreteTF([1.0], [0.0, 1.0], DT)
    with pytest.raises(DDFFInputError, match="num"):
        DiscreteTF([np.nan], [1.0], DT)
    with pytest.raises(DDFFInputError, match="dt"):
        DiscreteTF([1.0], [1.0], -1.0)


def test_delayed_system_consistency_and_split():
    model = ModalPlant().discretize(DT)
    f = np.geomspace(10, 20000, 50)
    assert_close(model.full.freqresp(f), model.delay_free.freqresp(f) * model.dead_time.freqresp(f))
    again = split_dead_time(model.full, model.delay_free)
    np.testing.assert_allclose(again.dead_time.freqresp(f), model.dead_time.freqresp(f), rtol=1e-9)
    other_gain = ModalPlant(inertia_kgm2=2e-6).discretize(DT).delay_free
    with pytest.raises(DDFFInputError, match="pure dead time"):
        split_dead_time(model.full, other_gain)
    other_modes = ModalPlant(modes=ModalPlant().modes[:1]).discretize(DT).delay_free
    with pytest.raises(DDFFInputError, match="inconsistent"):
        split_dead_time(model.full, other_modes)
    with pytest.raises(DDFFInputError, match="unit DC gain"):
        DelayedSystem(model.delay_free, DiscreteTF([0.0, 2.0], [1.0], DT))


def test_zpk_sos_filters_as_scipys_zpk2sos():
    """ddff.systems.zpk_sos (written for speed) against scipy.signal.zpk2sos on 200 random
    real/complex pole-zero sets of unequal counts: the same sections (the same pairing and
    order), so the same filtering to 1e-14 of the peak (measured: bit for bit)."""
    import scipy.signal as sg

    from ddff.systems import zpk_sos

    rng = np.random.default_rng(1)

    def roots(rmax):
        real = list(rng.uniform(-rmax, rmax, rng.integers(0, 5)))
        c = rng.uniform(0.2, rmax, rng.integers(0, 6)) * np.exp(1j * rng.uniform(0.05, 3.1))
        return np.array(real + list(c) + list(c.conj()), complex)

    for _ in range(200):
        z, p, k = roots(1.5), roots(0.999), rng.normal()
        ours, ref = zpk_sos(z, p, k), sg.zpk2sos(z, p, k)
        assert ours.shape == ref.shape
        np.testing.assert_allclose(ours, ref, rtol=1e-15, atol=1e-15)
        x = rng.normal(size=300)
        y_ref = sg.sosfilt(ref, x)
        assert np.max(np.abs(sg.sosfilt(ours, x) - y_ref)) <= 1e-14 * np.max(np.abs(y_ref))
    with pytest.raises(DDFFInputError, match="conjugate pairs"):
        zpk_sos([1j], [0.5], 1.0)


def test_sosfilt_inplace_is_scipys_sosfilt_bit_for_bit():
    """ddff.systems.sosfilt_inplace runs scipy's private kernel in place (one pass over
    memory less than the public function, which copies first); the public function is
    the reference: the same kernel on the same zero state, so equal bit for bit. The
    fallback (kernel not found) is exercised too, and a DiscreteTF with a delay equals
    the delay applied to scipy's output."""
    import scipy.signal as sg

    from ddff import systems

    rng = np.random.default_rng(7)
    poles = 0.9 * np.exp(1j * np.array([0.3, -0.3, 1.1, -1.1]))
    sos = sg.zpk2sos([], np.r_[poles, 0.5], 0.5)  # three sections, one real pole
    x = rng.normal(size=(3, 5000))
    for kernel in (None, False):  # None: look the private kernel up; False: the public copy
        systems._SOSFILT_KERNEL[0] = kernel
        out = x.copy()
        systems.sosfilt_inplace(sos, out)
        assert np.array_equal(out, sg.sosfilt(sos, x, axis=-1))
    systems._SOSFILT_KERNEL[0] = None
    filt = DiscreteTF(np.r_[0.0, 0.0, 0.3, 0.2], [1.0, -1.2, 0.5, -0.05], DT)  # delay 2, stable, order 3
    assert filt.delay_samples == 2
    y = filt.filter(x[0])
    expect = np.r_[0.0, 0.0, sg.sosfilt(filt._sos(), x[0, :-2])]
    assert np.array_equal(y, expect)


@pytest.mark.parametrize("rel", [-1e-15, 1e-15])
def test_a_pole_on_the_unit_circle_to_round_off_is_not_stable(rel):
    """``is_stable`` asks ``|z| < 1 - margin``; a pole on that circle to round-off (the
    coefficients perturbed by 1e-15 either way: a simple pole, a double one, one on the
    margin's circle) is the boundary case, not inside, whatever side the root finder put
    it on. A pole 1e-12 inside is well inside (the tolerance is round-off, not a margin)."""
    dt = 1e-3
    assert not DiscreteTF([1.0], [1.0, -(1.0 + rel)], dt).is_stable()
    assert not DiscreteTF([1.0], [1.0, -2.0 * (1.0 + rel), 1.0 + 2.0 * rel], dt).is_stable()
    assert not DiscreteTF([1.0], [1.0, -0.9 * (1.0 + rel)], dt).is_stable(margin=0.1)
    pair = 0.7 * (1.0 + rel) * np.exp(1j * np.array([0.3, -0.3]))  # a complex pair on |z| = 0.7
    assert not DiscreteTF([1.0], np.real(np.poly(pair)), dt).is_stable(margin=0.3)
    assert DiscreteTF([1.0], [1.0, -(1.0 - 1e-12)], dt).is_stable()
    assert DiscreteTF([1.0], np.real(np.poly(pair * (1 - 1e-12))), dt).is_stable(margin=0.3 - 1e-11)
    assert DiscreteTF([1.0, 2.0], [1.0], dt).is_stable()  # no poles


@pytest.mark.parametrize("rel", [-1e-15, 1e-15])
def test_dc_gain_of_coefficients_summing_to_zero_to_round_off(rel):
    """``num(1)`` or ``den(1)`` within their round-off of 0 are a zero or a pole at z = 1:
    the DC gain is 0, inf or nan, not the 5.6e-17 or 1e15 that the rounding leaves."""
    dt = 1e-3
    assert DiscreteTF([0.3 * (1 + rel), -0.1, -0.2], [1.0], dt).dcgain() == 0.0
    assert DiscreteTF([1.0], [1.0, -1.9 * (1 + rel), 0.9], dt).dcgain() == np.inf
    assert DiscreteTF([-1.0], [1.0, -(1.0 + rel)], dt).dcgain() == -np.inf
    assert np.isnan(DiscreteTF([0.3, -0.1 * (1 + rel), -0.2], [1.0, -(1.0 + rel)], dt).dcgain())
    assert DiscreteTF([1.0, -1.0 + 1e-12], [1.0], dt).dcgain() == pytest.approx(1e-12, rel=1e-3)
    assert DiscreteTF([0.5], [1.0, -0.5], dt).dcgain() == 1.0
