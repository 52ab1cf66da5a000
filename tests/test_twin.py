"""Digital twin: parameters, exact sampling with fractional delay, friction, measurement."""

from __future__ import annotations

import dataclasses
import math

import control
import numpy as np
import pytest
import scipy.linalg
from scipy import signal

from ddff import DDFFInputError, DiscreteTF, ModalPlant, Mode, paper
from ddff._twin_step import SampledTwin
from ddff.closedloop import PlantStepper, SampledPlant
from ddff.loop import simulate_loop
from ddff.twin import (
    TWIN_MIRROR_COEFFICIENTS,
    TWIN_MODES,
    GalvoTwin,
    TwinParams,
    TwinStepper,
    quantize,
    relative_deviations,
    twin_deviations,
)

DT = 20e-6
ZERO_C = DiscreteTF([0.0], [1.0], DT)  # open loop: u = u_mff


def open_loop(twin: GalvoTwin, u: np.ndarray, rng: int = 0):
    """Open-loop run through the per-sample engine (C = 0, r = 0)."""
    return simulate_loop(twin, ZERO_C, u_mff=u, r=np.zeros(u.size), engine="sample", rng=rng)


def continuous_tf(p: TwinParams, output: str = "motor") -> control.TransferFunction:
    """P(s) written from the parameters as a transfer function, independently of twin.py.

    Every torque-driven coordinate sees the same net torque, so viscous friction b turns
    the torque into ``K_sa i s / (s + b/J)`` and multiplies the whole of eq. (1).
    """
    s = control.tf("s")
    g = 1 / s**2
    coeffs = [m.coefficient for m in p.modes] if output == "motor" else p.mirror_coefficients
    for m, k in zip(p.modes, coeffs, strict=True):
        w = m.omega_rad_s
        g = g + k / (s**2 + 2 * m.damping * w * s + w**2)
    g = g * p.gain * s / (s + p.viscous_friction_nms_per_rad / p.inertia_kgm2)
    if p.amp_bandwidth_hz is not None:
        g = g / (1 + s / (2 * math.pi * p.amp_bandwidth_hz))
    return control.minreal(g, verbose=False)


def balanced_ss(g: control.TransferFunction) -> tuple[np.ndarray, ...]:
    """Continuous (A, B, C, D) of ``g``, balanced.

    The companion form of this 7th-order P(s) has coefficients up to 1e25; without
    balancing, expm (hence c2d and lsim) loses 9 % of the low-frequency gain.
    """
    a, b, c, d = (np.asarray(m, dtype=float) for m in control.ssdata(control.ss(g)))
    ab, t = scipy.linalg.matrix_balance(a)
    return ab, np.linalg.solve(t, b), c @ t, d


def iterate_ss(ss: tuple[np.ndarray, ...], u: np.ndarray) -> np.ndarray:
    a, b, c, d = ss
    x = np.zeros(a.shape[0])
    y = np.zeros((c.shape[0], u.size))
    for k, uk in enumerate(u):
        y[:, k] = c @ x + d[:, 0] * uk
        x = a @ x + b[:, 0] * uk
    return y


# ----------------------------------------------------------------------------- parameters
def test_defaults_deviate_by_the_documented_amounts():
    dev = relative_deviations(TwinParams(), ModalPlant(), dt=DT)
    expected = {
        "ksa_nm_per_v": -0.01,
        "inertia_kgm2": 0.01,
        "gain": 0.99 / 1.01 - 1,
        "mode1.freq_hz": 0.01,
        "mode1.damping": 0.30,
        "mode1.coefficient": -0.05,
        "mode2.freq_hz": -0.015,
        "mode2.damping": 0.20,
        "mode2.coefficient": -0.03,
    }
    for key, val in expected.items():
        assert dev[key] == pytest.approx(val, abs=1e-12), key
    # dead time 19 us + ZOH 10 us + lag 1/(2 pi 14 kHz) = 40.37 us vs L = 29.49 us
    p = TwinParams()
    assert p.equivalent_delay_s(DT) == pytest.approx(19e-6 + 10e-6 + 1 / (2 * math.pi * 14e3), rel=1e-12)
    assert p.mirror_coefficients == TWIN_MIRROR_COEFFICIENTS and p.modes == TWIN_MODES


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"inertia_kgm2": -1.0}, "inertia_kgm2"),
        ({"ksa_nm_per_v": 0.0}, "ksa_nm_per_v"),
        ({"mirror_coefficients": (1.0,)}, "mirror_coefficients"),
        ({"modes": (1.0, 2.0), "mirror_coefficients": (1.0, 2.0)}, r"modes\[0\]"),
        ({"dead_time_s": -1e-6}, "dead_time_s"),
        ({"amp_bandwidth_hz": 0.0}, "amp_bandwidth_hz"),
        ({"coulomb_friction_nm": -1.0}, "coulomb_friction_nm"),
        ({"viscous_friction_nms_per_rad": math.nan}, "viscous_friction_nms_per_rad"),
        ({"encoder_resolution_rad": -1.0}, "encoder_resolution_rad"),
        ({"encoder_noise_rms_rad": "x"}, "encoder_noise_rms_rad"),
        ({"u_limit_v": -5.0}, "u_limit_v"),
        ({"friction_substeps": 0}, "friction_substeps"),
        ({"friction_substeps": 2.5}, "friction_substeps"),
    ],
)
def test_bad_parameters_name_the_field(kwargs, match):
    with pytest.raises(DDFFInputError, match=match):
        TwinParams(**kwargs)


def test_twin_constructor_errors():
    with pytest.raises(DDFFInputError, match="params must be a TwinParams"):
        GalvoTwin(params={"dead_time_s": 1e-6})
    with pytest.raises(DDFFInputError, match="dt"):
        GalvoTwin(dt=0.0)
    with pytest.raises(DDFFInputError, match="plant.dead_time_s"):
        TwinParams.from_model(ModalPlant(dead_time_s=5e-6), DT)


def test_linear_switches_off_only_the_nonlinear_effects():
    p = TwinParams(u_limit_v=10.0)
    lin = p.linear()
    assert not p.is_linear and lin.is_linear and not lin.has_noise
    assert (lin.coulomb_friction_nm, lin.encoder_resolution_rad, lin.u_limit_v) == (0.0, 0.0, None)
    # linear effects stay: viscous friction, amplifier lag, dead time, modes
    for name in ("viscous_friction_nms_per_rad", "amp_bandwidth_hz", "dead_time_s", "modes", "inertia_kgm2"):
        assert getattr(lin, name) == getattr(p, name)
    assert p.linear(noise=True).encoder_noise_rms_rad == p.encoder_noise_rms_rad


# ----------------------------------------------------------------------------- exact sampling
def test_integer_delay_matches_control_c2d():
    """Dead time of exactly one sample: twin == c2d(P, zoh) * z^-1 (python-control)."""
    p = dataclasses.replace(TwinParams().linear(), dead_time_s=DT)
    twin = GalvoTwin(p)
    assert twin.delay == (1, 0.0)
    z = control.tf([1.0], [1.0, 0.0], DT)
    for out, output in (("motor", "y_mot"), ("mirror", "y_mir")):
        ref = control.c2d(control.ss(*balanced_ss(continuous_tf(p, out))), DT, "zoh") * z
        f = np.geomspace(5.0, 24e3, 300)
        h_ref = ref(np.exp(2j * np.pi * f * DT))
        # both are exact ZOH discretizations; differences are expm/rounding level
        # (measured 1.1e-13)
        np.testing.assert_allclose(twin.freqresp(f, output=output), h_ref, rtol=1e-12)


def test_fractional_delay_is_exact_against_a_fine_zoh_simulation():
    """Default dead time 19 us = 0.95 samples: compare with lsim on a 0.2 us grid.

    The delayed input is piecewise constant with breakpoints on the fine grid, so a ZOH
    simulation on that grid is exact as well; both agree to rounding.
    """
    p = TwinParams().linear()
    twin = GalvoTwin(p)
    assert twin.delay == (0, pytest.approx(0.95))
    n, n_fine = 60, 100
    u = np.random.default_rng(3).standard_normal(n)
    y = iterate_ss(twin.linear_ss(), u)
    shift = round(p.dead_time_s / DT * n_fine)  # 95 fine steps
    u_fine = np.concatenate([np.zeros(shift), np.repeat(u, n_fine)])[: n * n_fine]
    t_fine = np.arange(n * n_fine) * DT / n_fine
    for row, out in ((0, "motor"), (1, "mirror")):
        g = continuous_tf(p, out)
        sys = signal.StateSpace(*balanced_ss(g))
        _, y_fine, _ = signal.lsim(sys, u_fine, t_fine, interp=False)
        y_ref = y_fine[::n_fine]
        # measured 2.1e-13 of the peak
        np.testing.assert_allclose(y[row], y_ref, rtol=0, atol=2e-12 * np.max(np.abs(y_ref)))


def test_frequency_responses_are_consistent():
    twin = GalvoTwin()
    f = np.geomspace(20.0, 20e3, 200)
    # ss2tf transfer function vs the state-space evaluation: conversion rounding only
    # (measured 2.7e-6 for y_mot: the rigid body's poles at z = 1 are split by rounding)
    np.testing.assert_allclose(twin.tf("y_mot").freqresp(f), twin.freqresp(f), rtol=1e-5)
    np.testing.assert_allclose(twin.tf("y_mir").freqresp(f), twin.freqresp(f, output="y_mir"), rtol=1e-5)
    # continuous response written independently
    g = continuous_tf(twin.params)
    h_c = g(2j * np.pi * f) * np.exp(-2j * np.pi * f * twin.params.dead_time_s)
    np.testing.assert_allclose(twin.freqresp(f, discrete=False), h_c, rtol=1e-12)  # measured 1.0e-13
    # at low frequency the ZOH is half a sample of delay (error ~ (w dt)^2 / 24 = 2.63e-5
    # at 200 Hz; measured 2.57e-5)
    lo = f < 200
    ratio = twin.freqresp(f[lo]) / (h_c[lo] * np.exp(-1j * np.pi * f[lo] * DT))
    np.testing.assert_allclose(ratio, 1.0, atol=3e-5)


def test_twin_frf_stays_close_to_the_design_model_below_2khz():
    """The documented mismatch (docs/twin.md): 0.18 dB and 7.7 deg at most up to 2 kHz
    (measured 0.175 dB, 7.71 deg)."""
    model = ModalPlant().discretize(DT)
    twin = GalvoTwin()
    f = np.geomspace(10.0, 2000.0, 500)
    ratio = twin.freqresp(f) / model.freqresp(f)
    assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) < 0.2
    assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 8.0
    # the resonance peaks move with the modes (2925 -> 2954.25 Hz, 6053 -> 5962.2 Hz); the
    # rigid body and the other mode shift each peak by 1.5-2 Hz from the mode frequency:
    # on a 0.1 Hz grid the peaks are at 2955.8 and 5960.3 Hz
    fr = np.linspace(2800, 3100, 3001)
    assert fr[np.argmax(np.abs(twin.freqresp(fr)))] == pytest.approx(2955.8, abs=0.15)
    fr = np.linspace(5800, 6200, 4001)
    assert fr[np.argmax(np.abs(twin.freqresp(fr)))] == pytest.approx(5960.3, abs=0.15)


def test_from_model_twin_reproduces_the_design_model_at_low_frequency():
    """No mismatch: only the discretization (Tustin + Thiran vs exact ZOH) differs."""
    model_c = ModalPlant()
    twin = GalvoTwin(TwinParams.from_model(model_c, DT))
    f = np.geomspace(10.0, 1000.0, 100)
    ratio = twin.freqresp(f) / model_c.discretize(DT).freqresp(f)
    # measured 0.0172 dB (Tustin's warping of the modes) and 0.0033 deg
    assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) < 0.025
    assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 0.01


# ----------------------------------------------------------------------------- friction
def _rigid(**kw) -> TwinParams:
    base = dict(
        modes=(),
        mirror_coefficients=(),
        encoder_resolution_rad=0.0,
        encoder_noise_rms_rad=0.0,
        mirror_noise_rms_rad=0.0,
    )
    base.update(kw)
    return TwinParams(**base)


def test_below_break_away_nothing_moves():
    p = dataclasses.replace(TwinParams(), encoder_resolution_rad=0.0, encoder_noise_rms_rad=0.0)
    u = np.full(300, 0.9 * p.coulomb_friction_nm / p.ksa_nm_per_v)
    run = open_loop(GalvoTwin(p), u)
    assert np.all(run.y_mot_true == 0.0) and np.all(run.y_mir_true == 0.0)


def test_slipping_from_rest_equals_the_linear_twin_with_an_offset_command():
    """Amplifier off, breakpoint on the sub-step grid: the shaft breaks away exactly when
    the delayed step arrives and never reverses, so friction is a constant torque and
    the response equals the linear twin driven by ``u - T_c / K_sa`` (modes included)."""
    p = dataclasses.replace(TwinParams(), amp_bandwidth_hz=None, dead_time_s=0.5 * DT, encoder_resolution_rad=0.0)
    p = p.linear(noise=False)
    p = dataclasses.replace(p, coulomb_friction_nm=5e-5)
    u = np.full(200, 0.2)
    run = open_loop(GalvoTwin(p), u)
    lin = open_loop(GalvoTwin(p.linear()), u - p.coulomb_friction_nm / p.ksa_nm_per_v)
    # the same products in another association: measured 3.8e-15 of the peak
    np.testing.assert_allclose(run.y_mot_true, lin.y_mot_true, rtol=0, atol=4e-14 * np.abs(lin.y_mot_true).max())
    np.testing.assert_allclose(run.y_mir_true, lin.y_mir_true, rtol=0, atol=4e-14 * np.abs(lin.y_mir_true).max())


def test_coasting_shaft_stops_where_the_analytic_solution_says_and_sticks():
    p = _rigid(amp_bandwidth_hz=None, dead_time_s=0.5 * DT, viscous_friction_nms_per_rad=0.0)
    u_v, n_pulse = 1.0, 10
    u = np.zeros(900)
    u[:n_pulse] = u_v
    run = open_loop(GalvoTwin(p), u)
    j, tc = p.inertia_kgm2, p.coulomb_friction_nm
    t_pulse = n_pulse * DT
    a1 = (p.ksa_nm_per_v * u_v - tc) / j
    w_peak = a1 * t_pulse
    t_stop = w_peak * j / tc
    theta_final = 0.5 * a1 * t_pulse**2 + 0.5 * w_peak * t_stop
    k_stop = int(np.ceil((p.dead_time_s + t_pulse + t_stop) / DT)) + 1
    assert k_stop < 850
    # the stop lands inside a 2.5 us sub-step; its friction impulse is kept exact
    assert run.y_mot_true[-1] == pytest.approx(theta_final, rel=1e-7)
    assert np.all(run.y_mot_true[k_stop:] == run.y_mot_true[-1])  # stuck: not a rounding drift


def _reference_rigid(p: TwinParams, u: np.ndarray, n_fine: int = 1000) -> np.ndarray:
    """Rigid body + first-order amplifier with Coulomb friction and stiction, integrated
    on a 20 ns grid (exact linear steps, friction sign and stick checked every step)."""
    j, ksa, tc = p.inertia_kgm2, p.ksa_nm_per_v, p.coulomb_friction_nm
    b, wa, h = p.viscous_friction_nms_per_rad, 2 * math.pi * p.amp_bandwidth_hz, DT / n_fine

    def step(a: np.ndarray, bm: np.ndarray) -> tuple[list, list]:
        m = np.zeros((5, 5))
        m[:3, :3], m[:3, 3:] = a * h, bm * h
        e = scipy.linalg.expm(m)
        return e[:3, :3].tolist(), e[:3, 3:].tolist()

    a = np.array([[0, 1, 0], [0, -b / j, ksa / j], [0, 0, -wa]])
    bm = np.array([[0, 0], [0, 1 / j], [wa, 0]])
    a_s, b_s = a.copy(), bm.copy()
    a_s[1, :], b_s[1, :] = 0.0, 0.0
    slip, stick = step(a, bm), step(a_s, b_s)
    delay = round(p.dead_time_s / h)
    x, stuck, s, y = [0.0, 0.0, 0.0], True, 1.0, []
    for k in range(u.size):
        y.append(x[0])
        for jf in range(n_fine):
            kk = (k * n_fine + jf - delay) // n_fine
            ud = u[kk] if kk >= 0 else 0.0
            if stuck and abs(ksa * x[2]) > tc:
                stuck, s = False, (1.0 if ksa * x[2] > 0 else -1.0)
            (ph, g), f = (stick, 0.0) if stuck else (slip, -s * tc)
            x = [ph[i][0] * x[0] + ph[i][1] * x[1] + ph[i][2] * x[2] + g[i][0] * ud + g[i][1] * f for i in range(3)]
            if stuck:
                x[1] = 0.0
            elif x[1] * s <= 0.0:
                if abs(ksa * x[2]) <= tc:
                    x[1], stuck = 0.0, True
                else:
                    s = -s
    return np.array(y)


def test_friction_is_integrated_inside_the_sample():
    """Stick-slip under a biased 1.5 kHz drive (reversals and sticking, amplifier lag,
    fractional delay): the sub-step scheme matches a 20 ns reference, and is far better
    than resolving friction only once per sample (friction_substeps=1)."""
    p = _rigid()
    n = 150
    t = np.arange(n) * DT
    amp_v = 1.3 * p.coulomb_friction_nm / p.ksa_nm_per_v
    u = amp_v * np.sin(2 * np.pi * 1500 * t) + 0.3 * amp_v
    y_ref = _reference_rigid(p, u)
    lin = open_loop(GalvoTwin(p.linear()), u).y_mot_true
    effect = np.max(np.abs(lin - y_ref))  # size of the friction effect, ~60 urad
    err = {}
    for ns in (1, 8):
        run = open_loop(GalvoTwin(dataclasses.replace(p, friction_substeps=ns)), u)
        assert run.friction_events >= 5  # several stick/slip events happened
        err[ns] = np.max(np.abs(run.y_mot_true - y_ref))
    # measured: 5.6e-10 rad (8 sub-steps, 9.2e-6 of the 61 urad effect) vs 4.7e-8 rad (1
    # sub-step, 84 times more); the 20 ns reference itself errs by ~1e-11
    assert err[8] < 1e-5 * effect
    assert err[8] < err[1] / 60


# ----------------------------------------------------------------------------- measurement
def _quantized_gauss_rms(sigma: float, q: float) -> float:
    """RMS of round(n / q) q for n ~ N(0, sigma^2), summed exactly over the levels."""
    from scipy.stats import norm

    k = np.arange(-60, 61)
    prob = norm.cdf((k + 0.5) * q / sigma) - norm.cdf((k - 0.5) * q / sigma)
    return float(np.sqrt(np.sum(prob * (k * q) ** 2)))


def test_encoder_quantization_and_seeded_noise():
    p = dataclasses.replace(TwinParams(), coulomb_friction_nm=0.0)
    twin = GalvoTwin(p)
    u = np.zeros(20000)
    a, b, c = open_loop(twin, u, rng=7), open_loop(twin, u, rng=7), open_loop(twin, u, rng=8)
    q = p.encoder_resolution_rad
    assert q == pytest.approx(2 * math.pi / 2**24)
    np.testing.assert_allclose(a.y_mot / q, np.round(a.y_mot / q), atol=1e-6)  # on the encoder grid
    np.testing.assert_array_equal(a.y_mot, b.y_mot)
    assert np.any(a.y_mot != c.y_mot)
    # 0.1 urad noise on a 0.375 urad grid (sigma < q: not the dithered q^2/12 law). Only
    # 6 % of the samples leave level 0, so 20000 samples estimate this RMS to 1.4 % (one
    # standard error; measured -1.5 %) and the mirror's Gaussian RMS to 0.5 % (measured
    # -0.1 %): 3.6 and 4 standard errors
    expected = _quantized_gauss_rms(p.encoder_noise_rms_rad, q)
    assert np.sqrt(np.mean(a.y_mot**2)) == pytest.approx(expected, rel=0.05)
    assert np.std(a.y_mir) == pytest.approx(p.mirror_noise_rms_rad, rel=0.02)
    assert np.all(a.y_mot_true == 0.0)


def test_command_saturation():
    p = dataclasses.replace(TwinParams().linear(), u_limit_v=2.0)
    u = 5.0 * np.sin(np.linspace(0, 6, 100))
    run = open_loop(GalvoTwin(p), u)
    np.testing.assert_array_equal(run.u, np.clip(u, -2.0, 2.0))
    lin = open_loop(GalvoTwin(p.linear()), np.clip(u, -2.0, 2.0))
    np.testing.assert_allclose(run.y_mot_true, lin.y_mot_true, rtol=1e-13, atol=0)


def test_extra_modes_are_supported():
    p = dataclasses.replace(
        TwinParams().linear(),
        modes=TWIN_MODES + (Mode(12e3, 0.01, 0.2),),
        mirror_coefficients=TWIN_MIRROR_COEFFICIENTS + (0.1,),
    )
    twin = GalvoTwin(p)
    assert twin.linear_ss()[0].shape == (10, 10)
    f = np.linspace(11e3, 13e3, 2001)
    # the peak sits 9 Hz below the mode (measured 11991 Hz on the 1 Hz grid)
    assert f[np.argmax(np.abs(twin.freqresp(f)))] == pytest.approx(12e3, rel=1e-3)


# ----------------------------------------------------------------------------- deviations
def test_twin_deviations_is_a_deprecated_wrapper_that_uses_the_given_sample_time():
    """ddff 0.1 computed the equivalent delay at 20 us whatever the twin's sample time."""
    p = TwinParams()
    lag = 1 / (2 * math.pi * 14e3)
    for dt in (20e-6, 50e-6):
        with pytest.warns(DeprecationWarning, match="relative_deviations"):
            dev = twin_deviations(p, dt=dt)
        assert dev == relative_deviations(p, ModalPlant(), dt=dt)
        assert dev["equivalent_delay_s"] == pytest.approx((19e-6 + dt / 2 + lag) / 29.49e-6 - 1, rel=1e-12)
    # the default stays the paper's 20 us
    with pytest.warns(DeprecationWarning):
        assert twin_deviations(p) == relative_deviations(p, ModalPlant(), dt=paper.SAMPLE_TIME_S)
    with pytest.warns(DeprecationWarning), pytest.raises(DDFFInputError, match="params must be"):
        twin_deviations(ModalPlant())
    with pytest.warns(DeprecationWarning), pytest.raises(DDFFInputError, match="design must be"):
        twin_deviations(TwinParams(), TwinParams())


def test_relative_deviations_compares_models_and_twins_either_way():
    model, twin = ModalPlant(), TwinParams()
    dev = relative_deviations(twin, model, dt=DT)
    assert set(dev) == {
        "ksa_nm_per_v",
        "inertia_kgm2",
        "gain",
        "equivalent_delay_s",
        *(f"mode{i}.{k}" for i in (1, 2) for k in ("freq_hz", "damping", "coefficient")),
    }
    back = relative_deviations(model, twin, dt=DT)
    for key, val in dev.items():  # (1 + x)(1 + y) = 1 both ways
        assert (1 + val) * (1 + back[key]) == pytest.approx(1.0, rel=1e-14), key
    # without dt a TwinParams has no equivalent delay; two ModalPlants need none
    assert "equivalent_delay_s" not in relative_deviations(twin, model)
    other = dataclasses.replace(model, dead_time_s=1.1 * model.dead_time_s, ksa_nm_per_v=2 * model.ksa_nm_per_v)
    dev2 = relative_deviations(other, model)
    assert dev2["equivalent_delay_s"] == pytest.approx(0.1, rel=1e-12)
    assert dev2["gain"] == pytest.approx(1.0, rel=1e-12) and dev2["mode1.freq_hz"] == 0.0
    # two twins: the equivalent delay at dt includes the lag of each
    no_lag = dataclasses.replace(twin, amp_bandwidth_hz=None)
    assert relative_deviations(no_lag, twin, dt=DT)["equivalent_delay_s"] == pytest.approx(
        29e-6 / twin.equivalent_delay_s(DT) - 1, rel=1e-12
    )
    # a zero reference: 0 if both are zero, else an infinity with the actual's sign
    undamped = model.with_modes((Mode(2925.0, 0.0, 0.40), Mode(6053.0, 0.0, -1.54)))
    dev3 = relative_deviations(model, undamped)
    assert dev3["mode1.damping"] == math.inf and relative_deviations(undamped, undamped)["mode1.damping"] == 0.0


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: relative_deviations(ModalPlant(), "model"), "reference must be"),
        (lambda: relative_deviations(GalvoTwin(), ModalPlant()), "actual must be"),
        (lambda: relative_deviations(TwinParams(), ModalPlant(modes=())), "modes"),
        (lambda: relative_deviations(TwinParams(), ModalPlant(), dt=0.0), "dt"),
    ],
)
def test_deviation_errors(call, match):
    with pytest.raises(DDFFInputError, match=match):
        call()


# ----------------------------------------------------------------------------- API
def test_defaults_come_from_the_paper_constants():
    p = TwinParams()
    assert p.ksa_nm_per_v == 3.00e-3 * 0.99 and p.inertia_kgm2 == 1.62e-6 * 1.01
    for mode, (f, zeta, k), scale in zip(
        TWIN_MODES, paper.TABLE2_MODES, ((1.010, 1.30, 0.95), (0.985, 1.20, 0.97)), strict=True
    ):
        assert (mode.freq_hz, mode.damping, mode.coefficient) == (f * scale[0], zeta * scale[1], k * scale[2])
    assert GalvoTwin().dt == paper.SAMPLE_TIME_S


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: TwinParams(bogus=1.0), "no parameter 'bogus'"),
        (lambda: TwinParams(**{"ksa_nm_per_v": 1e-3, "dead_time": 1e-6}), "no parameter 'dead_time'"),
        (lambda: TwinParams(*range(14)), "at most 13 positional"),
        (lambda: TwinParams(1e-3, ksa_nm_per_v=1e-3), "twice"),
        (lambda: dataclasses.replace(TwinParams(), coulomb=0.0), "no parameter 'coulomb'"),
        (lambda: TwinParams(modes=5), "modes must be a sequence"),
        (lambda: TwinParams(mirror_coefficients=None), "mirror_coefficients must be a sequence"),
        (lambda: TwinParams(mirror_coefficients="ab"), "mirror_coefficients must be a sequence"),
        (lambda: TwinParams(friction_substeps=101), "friction_substeps must be at most 100"),
        (lambda: GalvoTwin(TwinParams(), 20e-6, 3), "at most 2 positional"),
        (lambda: GalvoTwin(param=TwinParams()), "no parameter 'param'"),
        (lambda: GalvoTwin(TwinParams(dead_time_s=0.1)), "at most 1000 samples"),
        (lambda: TwinParams.from_model(ModalPlant(), DT, mirror_coefficients=1.0), "mirror_coefficients"),
        (lambda: TwinParams.from_model(TwinParams(), DT), "plant must be"),
        (lambda: TwinParams().equivalent_delay_s(None), "dt"),
        (lambda: GalvoTwin().freqresp("1 kHz"), "freq_hz"),
        (lambda: GalvoTwin().freqresp([1.0, math.nan]), "freq_hz must be finite"),
        (lambda: GalvoTwin().freqresp(1.0, output="mirror"), "output must be 'y_mot' or 'y_mir'"),
        (lambda: GalvoTwin().tf(output=0), "output must be"),
        (lambda: GalvoTwin().measurement_noise(10, 3), "rng must be"),
        (lambda: GalvoTwin().measurement_noise(2.5, np.random.default_rng()), "n must be an integer"),
        (lambda: TwinStepper(GalvoTwin()), "sampled must be a SampledTwin"),
        (lambda: GalvoTwin(dt=1e300), "dt must be a sample time"),
        (lambda: quantize(1.0, -0.1), "step_rad"),
        (lambda: quantize(1.0, "q"), "step_rad"),
        (lambda: quantize("y", 0.1), "y must be a number"),
    ],
)
def test_bad_arguments_are_input_errors(make, match):
    """User input errors are DDFFInputError, never Python's TypeError (a misspelt key in
    TwinParams(**overrides), say)."""
    with pytest.raises(DDFFInputError, match=match):
        make()


def test_the_argument_check_keeps_the_signatures():
    import inspect

    assert list(inspect.signature(GalvoTwin).parameters) == ["params", "dt"]
    assert list(inspect.signature(TwinParams).parameters) == [f.name for f in dataclasses.fields(TwinParams)]
    assert TwinParams(2e-3, 1e-6).ksa_nm_per_v == 2e-3 and GalvoTwin(TwinParams(), 1e-5).dt == 1e-5


def test_twin_is_a_sampled_plant_with_typed_read_only_matrices():
    twin = GalvoTwin()
    assert isinstance(twin, SampledPlant) and twin.is_linear is False and GalvoTwin(TwinParams().linear()).is_linear
    st = twin.stepper()
    assert isinstance(st, TwinStepper) and isinstance(st, PlantStepper)
    assert (st.y_mot, st.y_mir, st.events) == (0.0, 0.0, 0)
    mm = twin.sampled
    assert isinstance(mm, SampledTwin) and mm.delay == twin.delay and mm.friction_substeps == 8
    assert mm.n_states == 7 and mm.sample_slip.shape == (7 + 2 + 8, 10) and mm.sample_stuck.shape == (9, 10)
    with pytest.raises(ValueError):
        mm.phi[0, 0] = 2.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        mm.dt = 1.0
    # pickling and copying go through __new__ without arguments
    import copy
    import pickle

    for clone in (pickle.loads(pickle.dumps(twin)), copy.deepcopy(twin)):
        np.testing.assert_array_equal(clone.linear_ss()[0], twin.linear_ss()[0])
        assert clone.params == twin.params


def test_measurement_is_the_quantize_function():
    q = TwinParams().encoder_resolution_rad
    y = np.random.default_rng(1).standard_normal(1000) * 1e-6
    arr = quantize(y, q)
    st = GalvoTwin().stepper()
    assert [st.measure(v) for v in y.tolist()] == arr.tolist()
    assert quantize(0.3, 0.0) == 0.3 and quantize(y, 0.0) is y and quantize(1, 0.5) == 1.0
    assert quantize(np.float64(0.26), 0.5) == 0.5 and quantize([0.2, 0.3], 0.5).tolist() == [0.0, 0.5]
    assert GalvoTwin(TwinParams().linear()).stepper().measure(0.123) == 0.123


def test_frequency_response_at_dc_is_infinite():
    twin = GalvoTwin()
    assert twin.freqresp(0.0) == np.inf and twin.freqresp(0.0, discrete=False) == np.inf
    assert twin.freqresp(0.0, discrete=False).dtype == complex
    assert twin.freqresp([[10.0, 20.0]]).shape == (1, 2)


def test_deprecated_names_warn_and_agree():
    twin = GalvoTwin()
    f = np.geomspace(10.0, 20e3, 11)
    for old, kwargs in (("freqresp_motor", {"output": "y_mot"}), ("freqresp_mirror", {"output": "y_mir"})):
        for discrete in (True, False):
            with pytest.warns(DeprecationWarning, match=r"GalvoTwin.freqresp\(freq_hz, output="):
                got = getattr(twin, old)(f, discrete=discrete)
            np.testing.assert_array_equal(got, twin.freqresp(f, discrete=discrete, **kwargs))
    for old, output in (("linear_motor", "y_mot"), ("linear_mirror", "y_mir")):
        with pytest.warns(DeprecationWarning, match=rf"GalvoTwin.tf\(output='{output}'\)"):
            got = getattr(twin, old)()
        new = twin.tf(output)
        np.testing.assert_array_equal(got.num, new.num)
        np.testing.assert_array_equal(got.den, new.den)


@pytest.mark.parametrize("rel", [-1e-15, 1e-15])
def test_a_dead_time_of_half_a_sample_to_round_off_is_the_holds_alone(rel):
    """from_model needs plant.dead_time_s >= dt / 2 (the ZOH's delay): exactly dt / 2 to
    round-off, from either side, is the hold alone (transport delay 0), not an error."""
    dt = 20e-6
    params = TwinParams.from_model(ModalPlant(dead_time_s=dt / 2 * (1.0 + rel)), dt)
    assert 0.0 <= params.dead_time_s < 1e-19  # 0, or the 1e-20 s above dt / 2 given
    with pytest.raises(DDFFInputError, match="must be >= dt/2"):
        TwinParams.from_model(ModalPlant(dead_time_s=dt / 2 * (1.0 - 1e-9)), dt)
