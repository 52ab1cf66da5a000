"""Plant forms: ModalPlant's exact ZOH discretization and TFPlant (a TF in s or z).

Every reference is computed independently of ddff's discretization code: python-control's
``c2d`` (on a transfer function or on a state space built here from the mode
parameters), a 40-digit closed-form ZOH (mpmath), closed-form or scipy step responses.

Frequency grids start at 100 Hz: below that, the rounding of any expanded z^-1
polynomial with the rigid-body double pole at z = 1 dominates (it grows as
eps / (w dt)^2: ~1e-8 relative at 10 Hz for Table II at 20 us, for Tustin as for ZOH),
which says nothing about the discretization itself.
"""

import math

import control
import mpmath as mp
import numpy as np
import pytest
from scipy import linalg, signal

from ddff import DDFFInputError, DiscreteTF, ModalPlant, Mode, TFPlant, dead_time_tf

DT = 20e-6
ONE_MODE = ModalPlant(modes=(Mode(3000.0, 0.01, 0.5),))
CASES = [(ModalPlant(), 20e-6), (ONE_MODE, 50e-6)]
CASE_IDS = ["table2-20us", "one-mode-50us"]

# a well-conditioned third-order TF with a zero, for comparisons with python-control's
# own c2d (whose state-space round trip is accurate on such a system)
LOW_NUM = (2e6, 2e6 * 500.0)
LOW_DEN = tuple(np.polymul([1.0, 200.0], [1.0, 2 * 0.05 * 2 * np.pi * 1000.0, (2 * np.pi * 1000.0) ** 2]))
LOW_DT = 50e-6


def _grid(dt, lo=100.0, n=20):
    return np.geomspace(lo, 0.45 / dt, n)


def _zinv(f, dt):
    return np.exp(2j * np.pi * f * dt)  # z on the unit circle, for python-control's evaluation


def _modal_ss(plant):
    """Block-diagonal state space of eq. (1), straight from the parameters (not from ddff)."""
    blocks, b, c = [np.array([[0.0, 1.0], [0.0, 0.0]])], [0.0, 1.0], [plant.gain, 0.0]
    for m in plant.modes:
        w = 2 * np.pi * m.freq_hz
        blocks.append(np.array([[0.0, 1.0], [-w * w, -2 * m.damping * w]]))
        b += [0.0, 1.0]
        c += [plant.gain * m.coefficient, 0.0]
    return control.ss(linalg.block_diag(*blocks), np.array(b)[:, None], np.array(c)[None, :], 0.0)


def _ss_response(sysd, f, dt):
    return np.array([complex(np.squeeze(sysd(z))) for z in _zinv(f, dt)])


def _exact_zoh(plant, dt, f):
    """Closed-form ZOH of each term of eq. (1) in 40-digit arithmetic (underdamped modes)."""
    with mp.workdps(40):
        t = mp.mpf(dt)
        out = []
        for fi in f:
            q = mp.exp(-2j * mp.pi * mp.mpf(fi) * t)  # z^-1
            h = t**2 / 2 * (q + q**2) / (1 - q) ** 2
            for m in plant.modes:
                w = 2 * mp.pi * mp.mpf(m.freq_hz)
                sig = mp.mpf(m.damping) * w
                wd = w * mp.sqrt(1 - mp.mpf(m.damping) ** 2)
                e, co, si = mp.exp(-sig * t), mp.cos(wd * t), mp.sin(wd * t)
                b1 = (1 - e * (co + sig / wd * si)) / w**2
                b2 = (e**2 + e * (sig / wd * si - co)) / w**2
                h += mp.mpf(m.coefficient) * (b1 * q + b2 * q**2) / (1 - 2 * e * co * q + e**2 * q**2)
            out.append(complex(h * mp.mpf(plant.gain)))
    return np.array(out)


def _tf_of(plant):
    g = plant.to_control()
    return TFPlant(tuple(g.num[0][0]), tuple(g.den[0][0]), dead_time_s=plant.dead_time_s)


def _rel(a, b):
    return float(np.max(np.abs(np.asarray(a) / np.asarray(b) - 1.0)))


# --------------------------------------------------------------- (1) ModalPlant ZOH
@pytest.mark.parametrize(("plant", "dt"), CASES, ids=CASE_IDS)
def test_modal_zoh_matches_c2d_of_the_modal_state_space(plant, dt):
    # both are the exact ZOH (matrix exponential) of the same eq. (1); the reference is a
    # well-scaled block-diagonal state space evaluated as such. What is left is the
    # rounding of ddff's expanded z^-1 polynomials (measured <= 1.4e-10): 1e-8
    f = _grid(dt)
    ref = _ss_response(control.c2d(_modal_ss(plant), dt, method="zoh"), f, dt)
    got = plant.discretize(dt, method="zoh").delay_free.freqresp(f)
    assert _rel(got, ref) < 1e-8


@pytest.mark.parametrize(("plant", "dt"), CASES, ids=CASE_IDS)
def test_modal_zoh_matches_40_digit_closed_form(plant, dt):
    # the textbook closed form b1, b2, a1, a2 of each term's ZOH, evaluated in 40 digits:
    # the same 1e-8 as above (measured <= 1.4e-10 for Table II, 4e-13 one mode)
    f = _grid(dt)
    assert _rel(plant.discretize(dt, method="zoh").delay_free.freqresp(f), _exact_zoh(plant, dt, f)) < 1e-8


@pytest.mark.parametrize(("plant", "dt", "rtol"), [(ModalPlant(), 20e-6, 5e-7), (ONE_MODE, 50e-6, 1e-8)], ids=CASE_IDS)
def test_modal_zoh_matches_control_c2d_of_the_transfer_function(plant, dt, rtol):
    # control.c2d(to_control(), "zoh") is the reference the brief names. It realises the
    # expanded 6th-order TF in companion form (coefficients up to 5e17) and converts
    # back with ss2tf, which costs it digits: for Table II it is itself off the
    # 40-digit closed form by up to 1.4e-7 (measured), so 5e-7 there; the one-mode
    # plant's reference is good to ~1e-9, so 1e-8
    f = _grid(dt)
    ref = control.c2d(plant.to_control(), dt, method="zoh")(_zinv(f, dt))
    assert _rel(plant.discretize(dt, method="zoh").delay_free.freqresp(f), ref) < rtol


def test_modal_zoh_overdamped_mode():
    # damping >= 1 has no oscillatory closed form; the matrix exponential covers it.
    # Reference as above, same reason for 1e-8 (measured 1.3e-12)
    plant, dt = ModalPlant(modes=(Mode(3000.0, 1.5, 0.5),)), 50e-6
    f = _grid(dt)
    ref = _ss_response(control.c2d(_modal_ss(plant), dt, method="zoh"), f, dt)
    assert _rel(plant.discretize(dt, method="zoh").delay_free.freqresp(f), ref) < 1e-8


def test_modal_zoh_structure_and_dead_time():
    p = ModalPlant(dead_time_s=29.49e-6 - DT / 2)
    m = p.discretize(DT, method="zoh")
    # the hold is inside: strictly proper, one whole sample of delay, same order as Tustin
    assert m.delay_free.num[0] == 0.0 and m.delay_free.delay_samples == 1 and m.delay_free.order == 6
    # rigid body exactly K dt^2/2 (z^-1 + z^-2)/(1 - z^-1)^2
    rigid = ModalPlant(modes=()).discretize(DT, method="zoh").delay_free
    k = ModalPlant().gain * DT**2 / 2
    np.testing.assert_allclose(rigid.num, [0.0, k, k], rtol=1e-15)
    assert rigid.den.tolist() == [1.0, -2.0, 1.0]
    # the dead-time part is today's approximant of the given (transport) delay
    ref = dead_time_tf(p.dead_time_s, DT, method="integer+thiran")
    assert np.array_equal(m.dead_time.num, ref.num) and np.array_equal(m.dead_time.den, ref.den)
    assert m.dead_time_s == p.dead_time_s
    pade = p.discretize(DT, method="zoh", dead_time="pade", pade_order=3).dead_time
    ref = dead_time_tf(p.dead_time_s, DT, method="pade", pade_order=3)
    assert np.array_equal(pade.num, ref.num) and np.array_equal(pade.den, ref.den)


# --------------------------------------------------------------- (2) step invariance
def _modal_step(plant, t):
    y = t**2 / 2
    for m in plant.modes:
        w = 2 * np.pi * m.freq_hz
        sig, wd = m.damping * w, w * math.sqrt(1 - m.damping**2)
        y = y + m.coefficient / w**2 * (1 - np.exp(-sig * t) * (np.cos(wd * t) + sig / wd * np.sin(wd * t)))
    return plant.gain * y


@pytest.mark.parametrize(("plant", "dt", "n"), [(ModalPlant(), 20e-6, 500), (ONE_MODE, 50e-6, 1000)], ids=CASE_IDS)
def test_modal_zoh_is_step_invariant(plant, dt, n):
    # ZOH is by definition exact for a step: the sampled continuous step response
    # (closed form: t^2/2 for the rigid body, the second-order step per mode). 1e-9 of
    # the peak; measured 3.9e-10 (Table II, 500 samples) and 8e-12 (one mode). The
    # expanded denominator's rounding leaves the double pole ~1e-15 off z = 1, an error
    # that grows like t^2 (2e-9 at 1000 samples of 20 us), hence 500 samples there
    t = np.arange(n) * dt
    y = plant.discretize(dt, method="zoh").delay_free.filter(np.ones(n))
    ref = _modal_step(plant, t)
    assert np.max(np.abs(y - ref)) < 1e-9 * np.max(np.abs(ref))


def test_tf_zoh_is_step_invariant():
    # scipy.signal.step integrates the continuous system exactly for a constant input;
    # 1e-9 of the peak (measured 1e-12)
    n = 400
    t = np.arange(n) * LOW_DT
    _, ref = signal.step((LOW_NUM, LOW_DEN), T=t)
    y = TFPlant(LOW_NUM, LOW_DEN).discretize(LOW_DT, method="zoh").delay_free.filter(np.ones(n))
    assert np.max(np.abs(y - ref)) < 1e-9 * np.max(np.abs(ref))


def test_tf_zoh_rigid_body_step_is_t_squared_over_two():
    # closed form: the sampled step response of K/s^2 is K t^2/2; the ZOH model has the
    # double pole exactly at z = 1 (den [1, -2, 1]), so only the rounding of lfilter's
    # running sums over 2000 samples is left (measured 4.6e-12): 1e-10
    n, k = 2000, 1851.85
    y = TFPlant((k,), (1.0, 0.0, 0.0)).discretize(DT, method="zoh").delay_free.filter(np.ones(n))
    t = np.arange(n) * DT
    np.testing.assert_allclose(y, k * t**2 / 2, rtol=1e-10, atol=0.0)


# --------------------------------------------------------------- (3) TFPlant "s" vs control.c2d
@pytest.mark.parametrize("prewarp_hz", [None, 1000.0, 5000.0])
def test_tf_tustin_matches_control_c2d(prewarp_hz):
    # the same bilinear map (python-control takes the prewarp in rad/s); on this
    # well-conditioned system both are good to ~1e-11 (measured <= 2.3e-11): 1e-9
    f = _grid(LOW_DT, lo=10.0)
    wp = None if prewarp_hz is None else 2 * np.pi * prewarp_hz
    ref = control.c2d(control.tf(LOW_NUM, LOW_DEN), LOW_DT, method="tustin", prewarp_frequency=wp)
    got = TFPlant(LOW_NUM, LOW_DEN).discretize(LOW_DT, prewarp=prewarp_hz).delay_free
    assert _rel(got.freqresp(f), ref(_zinv(f, LOW_DT))) < 1e-9
    if prewarp_hz is not None:  # prewarped Tustin is exact at the prewarp frequency
        exact = control.tf(LOW_NUM, LOW_DEN)(2j * np.pi * prewarp_hz)
        assert abs(complex(got.freqresp(prewarp_hz)) / exact - 1) < 1e-12


def test_tf_zoh_matches_control_c2d():
    # both exact ZOH; measured 1.6e-12 on this system: 1e-9
    f = _grid(LOW_DT, lo=10.0)
    ref = control.c2d(control.tf(LOW_NUM, LOW_DEN), LOW_DT, method="zoh")
    got = TFPlant(LOW_NUM, LOW_DEN).discretize(LOW_DT, method="zoh").delay_free
    assert _rel(got.freqresp(f), ref(_zinv(f, LOW_DT))) < 1e-9
    assert got.num[0] == 0.0 and got.delay_samples == 1  # strictly proper: the hold's sample, exactly


def test_tf_zoh_proper_and_static():
    # a biproper TF: D != 0 enters num[0]; against control.c2d, 1e-9 (measured 1.2e-14)
    num, den, dt = (3.0, 2.0), (1.0, 5000.0), 1e-4
    f = _grid(dt, lo=10.0)
    got = TFPlant(num, den).discretize(dt, method="zoh").delay_free
    ref = control.c2d(control.tf(num, den), dt, method="zoh")(_zinv(f, dt))
    assert got.num[0] == pytest.approx(3.0, rel=1e-15)
    assert _rel(got.freqresp(f), ref) < 1e-9
    static = TFPlant((6.0,), (2.0,)).discretize(dt, method="zoh").delay_free
    assert static.num.tolist() == [3.0] and static.den.tolist() == [1.0]


# --------------------------------------------------------------- (4) TFPlant of eq. (1) == ModalPlant
@pytest.mark.parametrize(("plant", "dt"), CASES, ids=CASE_IDS)
def test_tf_of_eq1_tustin_equals_modal_plain_tustin(plant, dt):
    # the bilinear map is the same map whether applied per term or to the expanded TF
    # (num/den from python-control's own expansion of eq. (1)); measured <= 6e-10: 1e-8
    f = _grid(dt)
    got = _tf_of(plant).discretize(dt, prewarp=None)
    ref = plant.discretize(dt, prewarp=None)
    assert _rel(got.delay_free.freqresp(f), ref.delay_free.freqresp(f)) < 1e-8
    assert _rel(got.freqresp(f), ref.freqresp(f)) < 1e-8  # same dead-time approximant
    assert got.delay_free.order == ref.delay_free.order


@pytest.mark.parametrize(("plant", "dt"), CASES, ids=CASE_IDS)
def test_tf_of_eq1_zoh_equals_modal_zoh_and_exact(plant, dt):
    # ZOH is linear, so the ZOH of the expanded TF is the sum of the terms' ZOHs. The TF
    # path (poles e^{p dt}, Markov parameters of a balanced realisation) keeps the
    # continuous TF's accuracy: measured <= 1.5e-10 vs ModalPlant, 5e-11 vs the modal
    # state-space c2d; 1e-8
    f = _grid(dt)
    got = _tf_of(plant).discretize(dt, method="zoh").delay_free.freqresp(f)
    assert _rel(got, plant.discretize(dt, method="zoh").delay_free.freqresp(f)) < 1e-8
    assert _rel(got, _ss_response(control.c2d(_modal_ss(plant), dt, method="zoh"), f, dt)) < 1e-8


# --------------------------------------------------------------- (5) TFPlant "z"
def test_tf_z_passthrough():
    zoh = ModalPlant().discretize(DT, method="zoh").delay_free
    p = TFPlant(tuple(zoh.num), tuple(zoh.den), domain="z", dead_time_s=19.49e-6, dt=DT)
    m = p.discretize(DT)
    assert np.array_equal(m.delay_free.num, zoh.num) and np.array_equal(m.delay_free.den, zoh.den)
    assert m.dt == DT and m.dead_time_s == 19.49e-6
    ref = dead_time_tf(19.49e-6, DT, method="integer+thiran")
    assert np.array_equal(m.dead_time.num, ref.num) and np.array_equal(m.dead_time.den, ref.den)
    # den[0] != 1 is normalised exactly as DiscreteTF does
    q = TFPlant((0.0, 2.0), (2.0, -1.0), domain="z", dt=DT).discretize(DT).delay_free
    assert q.num.tolist() == [0.0, 1.0] and q.den.tolist() == [1.0, -0.5]
    # equal to 1e-9 relative is equal (check_same_dt's tolerance)
    assert p.discretize(DT * (1 + 1e-12)).delay_free.num.tolist() == zoh.num.tolist()


def test_tf_z_dt_mismatch_names_both():
    p = TFPlant((0.0, 1.0), (1.0, -0.5), domain="z", dt=20e-6)
    with pytest.raises(DDFFInputError, match=r"dt = 2\.5e-05 s.*dt = 2e-05 s"):
        p.discretize(25e-6)


# --------------------------------------------------------------- (6) freqresp
def test_tf_s_freqresp_matches_control():
    # the same rational function evaluated two ways, plus e^{-jwL}: 1e-12 (measured 1e-16)
    p = TFPlant(LOW_NUM, LOW_DEN, dead_time_s=30e-6)
    f = np.geomspace(1.0, 1e5, 30)
    s = 2j * np.pi * f
    g = p.to_control()
    assert g.isctime()
    np.testing.assert_allclose(p.freqresp(f, with_dead_time=False), g(s), rtol=1e-12)
    np.testing.assert_allclose(p.freqresp(f), g(s) * np.exp(-s * 30e-6), rtol=1e-12)


def test_tf_s_of_eq1_freqresp_matches_modal():
    # the expanded TF of eq. (1) against ModalPlant's term-wise evaluation: 1e-8, as
    # tests/test_plant.py's check of to_control (the expansion's rounding)
    p = ModalPlant()
    f = np.geomspace(10.0, 20e3, 40)
    np.testing.assert_allclose(_tf_of(p).freqresp(f), p.freqresp(f), rtol=1e-8)


def test_tf_z_freqresp_matches_control():
    # discrete response at self.dt (python-control's evaluation at z = e^{jw dt}) times
    # the exact e^{-jwL}: 1e-12
    p = TFPlant((0.0, 0.3, 0.2), (1.0, -1.2, 0.5), domain="z", dead_time_s=10e-6, dt=DT)
    f = np.linspace(10.0, 24e3, 25)
    g = p.to_control()
    assert g.dt == DT
    h = g(_zinv(f, DT))
    np.testing.assert_allclose(p.freqresp(f, with_dead_time=False), h, rtol=1e-12)
    np.testing.assert_allclose(p.freqresp(f), h * np.exp(-2j * np.pi * f * 10e-6), rtol=1e-12)
    assert DiscreteTF.from_control(g).num.tolist() == [0.0, 0.3, 0.2]


# --------------------------------------------------------------- (7) bad inputs
BAD_TF = {
    "improper s": (lambda: TFPlant((1.0, 2.0, 3.0), (1.0, 2.0)), r"num.*proper|proper.*num"),
    "den[0] = 0 s": (lambda: TFPlant((1.0,), (0.0, 1.0)), r"den\[0\]"),
    "den[0] = 0 z": (lambda: TFPlant((1.0,), (0.0, 1.0), domain="z", dt=DT), r"den\[0\]"),
    "nan num": (lambda: TFPlant((math.nan,), (1.0, 1.0)), r"num"),
    "inf den": (lambda: TFPlant((1.0,), (1.0, math.inf)), r"den"),
    "empty den": (lambda: TFPlant((1.0,), ()), r"den"),
    "zero num": (lambda: TFPlant((0.0, 0.0), (1.0, 1.0)), r"num"),
    "z without dt": (lambda: TFPlant((1.0,), (1.0, -0.5), domain="z"), r"dt"),
    "z with bad dt": (lambda: TFPlant((1.0,), (1.0, -0.5), domain="z", dt=-1.0), r"dt"),
    "s with dt": (lambda: TFPlant((1.0,), (1.0, 1.0), dt=DT), r"dt"),
    "domain": (lambda: TFPlant((1.0,), (1.0, 1.0), domain="w"), r"domain"),
    "dead_time_s": (lambda: TFPlant((1.0,), (1.0, 1.0), dead_time_s=-1e-6), r"dead_time_s"),
}
_Z = TFPlant((0.0, 1.0), (1.0, -0.5), domain="z", dt=DT)
_S = TFPlant((1.0,), (1.0, 1.0))
BAD_DISCRETIZE = {
    "method on z": (lambda: _Z.discretize(DT, method="zoh"), r"method.*domain 'z'"),
    "tustin on z": (lambda: _Z.discretize(DT, method="tustin"), r"method.*domain 'z'"),
    "prewarp on z": (lambda: _Z.discretize(DT, prewarp=1000.0), r"prewarp.*domain 'z'"),
    "tf prewarp with zoh": (lambda: _S.discretize(DT, method="zoh", prewarp=1000.0), r"prewarp.*tustin"),
    "tf unknown method": (lambda: _S.discretize(DT, method="euler"), r"method"),
    "tf prewarp above nyquist": (lambda: _S.discretize(DT, prewarp=30e3), r"prewarp"),
    "tf prewarp string": (lambda: _S.discretize(DT, prewarp="modes"), r"prewarp"),
    "tf bad dt": (lambda: _S.discretize(0.0), r"dt"),
    "tf bad dead_time": (
        lambda: TFPlant((1.0,), (1.0, 1.0), dead_time_s=30e-6).discretize(DT, dead_time="sinc"),
        r"dead_time",
    ),
    "modal prewarp with zoh": (lambda: ModalPlant().discretize(DT, method="zoh", prewarp=1000.0), r"prewarp.*tustin"),
    "modal prewarp string with zoh": (lambda: ModalPlant().discretize(DT, method="zoh", prewarp="x"), r"prewarp"),
    "modal unknown method": (lambda: ModalPlant().discretize(DT, method="euler"), r"method"),
    "modal unhashable method": (lambda: ModalPlant().discretize(DT, method=["zoh"]), r"method"),
}


@pytest.mark.parametrize(("build", "pattern"), list(BAD_TF.values()), ids=list(BAD_TF))
def test_bad_tfplant_names_the_field(build, pattern):
    with pytest.raises(DDFFInputError, match=pattern):
        build()


@pytest.mark.parametrize(("call", "pattern"), list(BAD_DISCRETIZE.values()), ids=list(BAD_DISCRETIZE))
def test_bad_discretize_names_the_argument(call, pattern):
    with pytest.raises(DDFFInputError, match=pattern):
        call()


def test_zoh_accepts_default_prewarp_silently():
    p = ModalPlant()
    a = p.discretize(DT, method="zoh")
    b = p.discretize(DT, method="zoh", prewarp=None)
    assert np.array_equal(a.delay_free.num, b.delay_free.num)


def test_tfplant_normalises_and_is_hashable():
    p = TFPlant(np.array([0.0, 0.0, 2]), [1, 3.0, 0])
    assert p.num == (2.0,) and p.den == (1.0, 3.0, 0.0) and all(type(v) is float for v in p.num + p.den)
    assert p == TFPlant((2.0,), (1.0, 3.0, 0.0)) and hash(p) == hash(TFPlant((2.0,), (1.0, 3.0, 0.0)))
    assert p.order == 2


def test_tfplant_discretize_is_memoized_and_immutable():
    p = TFPlant(LOW_NUM, LOW_DEN)
    a = p.discretize(LOW_DT, method="zoh")
    assert p.discretize(LOW_DT, method="zoh") is a
    assert p.discretize(LOW_DT) is not a
    with pytest.raises(ValueError):
        a.delay_free.num[0] = 1.0


# --------------------------------------------------------------- (8) the default is unchanged
def test_default_discretization_is_tustin_unchanged():
    p = ModalPlant()
    a = p.discretize(20e-6)
    b = p.discretize(20e-6, method="tustin")
    assert a is b  # the same cache entry: method is part of the key, default "tustin"
    c = p.discretize(20e-6, method="zoh")
    assert not np.array_equal(c.delay_free.den, a.delay_free.den)
    # the Tustin model has no whole sample of delay, the ZOH model one
    assert a.delay_free.delay_samples == 0 and c.delay_free.delay_samples == 1
