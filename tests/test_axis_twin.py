"""The twin of any axis (``ddff.axis_twin``) against independent samplers and simulators.

References: python-control's ``c2d(method="zoh")`` (integer delays), scipy's ``lsim`` on a
grid fine enough that the fractional dead time falls on grid points (exact for a
piecewise-constant input), DiscreteTF products for z-domain plants, and the design's
own exact prediction (a linear twin leaves nothing unpredicted).
"""

import control
import numpy as np
import pytest
from scipy import signal

from ddff import DDFFInputError, ModalPlant, TFPlant, simulate_loop
from ddff.axis_twin import AxisTwin, axis_twin
from ddff.plant import dead_time_tf
from ddff.systems import DiscreteTF

DT = 50e-6
STAGE = TFPlant((2.0,), (1.0, 0.0, 0.0))  # 1 / (m s^2), m = 0.5 kg
RESONANT = TFPlant((2.0, 4e3, 4e8), (1.0, 60.0, 2e8, 0.0, 0.0))  # rigid body + a 2.25 kHz mode


def _lti_response(twin, u):
    a, b, c, d = twin.linear_ss()
    x = np.zeros(a.shape[0])
    y = np.empty(u.size)
    for k, uk in enumerate(u):
        y[k] = c[0] @ x
        x = a @ x + b[:, 0] * uk
    return y


@pytest.mark.parametrize("plant", [STAGE, RESONANT], ids=["stage", "resonant"])
@pytest.mark.parametrize("delay_samples", [0, 2])
def test_integer_delay_matches_python_control_zoh(plant, delay_samples):
    """Whole-sample delays: the twin is python-control's c2d(zoh) of the plant's state space
    times z^-m. Measured agreement 1e-16 (stage) / 1.3e-14 (resonant); 1e-11 leaves room for
    another BLAS. (c2d of the *transfer function* is worse, 6e-9 near DC and 5.6e-7 at
    Nyquist for 1/s^2: its polynomial (z - 1)^2 form loses digits; the state space does not.)"""
    twin = AxisTwin(plant, DT, dead_time_s=delay_samples * DT)
    ref = control.c2d(control.ss(control.tf(list(plant.num), list(plant.den))), DT, method="zoh")
    f = np.linspace(10.0, 0.45 / DT, 40)
    z = np.exp(2j * np.pi * f * DT)
    h_ref = np.array([complex(np.squeeze(ref(zk))) for zk in z]) * z ** (-delay_samples)
    h = twin.freqresp(f)
    assert np.max(np.abs(h / h_ref - 1.0)) < 1e-11


@pytest.mark.parametrize("frac", [0.25, 0.5])
def test_fractional_delay_matches_fine_grid_lsim(frac):
    """A dead time of 1 + frac samples: scipy lsim on a grid of dt/4 (the delay on grid
    points, the input piecewise constant there, so lsim's ZOH is exact) gives the samples."""
    plant = RESONANT
    twin = AxisTwin(plant, DT, gain_error=0.02, lag_hz=4e3, dead_time_s=(1 + frac) * DT)
    rng = np.random.default_rng(1)
    u = rng.standard_normal(300)
    y = _lti_response(twin, u)
    sub = 4
    h = DT / sub
    w = 2 * np.pi * 4e3
    num = np.polymul(np.asarray(plant.num) * 1.02, [w])
    den = np.polymul(plant.den, [1.0, w])
    shift = round((1 + frac) * sub)
    u_fine = np.concatenate([np.zeros(shift), np.repeat(u, sub)])[: u.size * sub]
    t = np.arange(u_fine.size) * h
    _, y_fine, _ = signal.lsim((num, den), u_fine, t, interp=False)
    y_ref = y_fine[::sub]
    assert np.max(np.abs(y - y_ref)) < 1e-9 * np.max(np.abs(y_ref))


def test_z_domain_twin_is_the_product_of_its_parts():
    """domain z: (1 + e) P'(z) x lag x dead-time approximant, as DiscreteTF products (1e-10)."""
    p = STAGE.discretize(DT, method="zoh").delay_free
    zplant = TFPlant(tuple(p.num), tuple(p.den), domain="z", dead_time_s=60e-6, dt=DT)
    twin = AxisTwin(zplant, DT, gain_error=-0.04, lag_hz=3e3)
    a = np.exp(-2 * np.pi * 3e3 * DT)
    ref = (
        DiscreteTF(p.num * 0.96, p.den, DT)
        * DiscreteTF([1 - a], [1, -a], DT)
        * dead_time_tf(60e-6, DT, method="integer+thiran")
    )
    f = np.linspace(20.0, 0.45 / DT, 30)
    assert np.max(np.abs(twin.freqresp(f) / ref.freqresp(f) - 1.0)) < 1e-10


def test_modal_axis_twin_is_the_model_with_its_hold():
    """A modal model (Tustin, L includes the hold's half sample) gives a GalvoTwin whose dead
    time is L - dt/2 and whose mirror output is the motor output; deviations land in its params."""
    plant = ModalPlant()
    twin = axis_twin(plant, 20e-6, hold_in_model=True)
    assert twin.params.dead_time_s == pytest.approx(plant.dead_time_s - 10e-6, rel=1e-12)
    a, b, c, d = twin.linear_ss()
    assert np.array_equal(c[0], c[1])
    assert twin.is_linear
    dev = axis_twin(plant, 20e-6, hold_in_model=True, mode_freq_error=0.02, coulomb_friction=0.01, gain_error=-0.05)
    assert dev.params.modes[0].freq_hz == pytest.approx(plant.modes[0].freq_hz * 1.02, rel=1e-12)
    assert dev.params.coulomb_friction_nm == pytest.approx(0.01 * plant.ksa_nm_per_v * 0.95, rel=1e-12)
    assert not dev.is_linear
    # the modal twin without deviations reproduces the ZOH-sampled model (independent: c2d)
    ref = control.c2d(control.ss(plant.to_control()), 20e-6, method="zoh")
    zoh_twin = axis_twin(plant, 20e-6, dead_time_s=0.0)
    f = np.linspace(50.0, 20e3, 25)
    z = np.exp(2j * np.pi * f * 20e-6)
    h_ref = np.array([complex(np.squeeze(ref(zk))) for zk in z])
    assert np.max(np.abs(zoh_twin.freqresp(f) / h_ref - 1.0)) < 1e-9


def test_stepper_matches_the_linear_engine_and_saturates():
    """The per-sample engine (quantization/saturation off in effect) equals the LTI one to
    rounding; a tight limit clips every command to it and counts the samples."""
    c = DiscreteTF([2000.0, -1990.0], [1.0, -0.5], DT)
    x = np.concatenate([np.zeros(10), np.linspace(0, 1e-3, 200), np.full(300, 1e-3)])
    lin = AxisTwin(STAGE, DT, dead_time_s=75e-6)
    big = AxisTwin(STAGE, DT, dead_time_s=75e-6, u_limit=1e6)  # nonlinear engine, limit never reached
    r_lin = simulate_loop(lin, c, u_mff=np.zeros(x.size), r=x)
    r_big = simulate_loop(big, c, u_mff=np.zeros(x.size), r=x)
    assert np.max(np.abs(r_lin.y_mot - r_big.y_mot)) < 1e-12 * 1e-3
    tight = AxisTwin(STAGE, DT, dead_time_s=75e-6, u_limit=0.01)  # peak command unclipped: 0.04
    r_t = simulate_loop(tight, c, u_mff=np.zeros(x.size), r=x)
    assert np.max(np.abs(r_t.u)) == pytest.approx(0.01, rel=1e-15)
    q = AxisTwin(STAGE, DT, dead_time_s=75e-6, quantization=1e-6)
    r_q = simulate_loop(q, c, u_mff=np.zeros(x.size), r=x)
    assert np.allclose(np.round(r_q.y_mot / 1e-6) * 1e-6, r_q.y_mot, rtol=0, atol=1e-15)


def test_noise_is_on_the_measurement_only():
    twin = AxisTwin(STAGE, DT, dead_time_s=75e-6, noise_rms=1e-7)
    nm, nr = twin.measurement_noise(20000, np.random.default_rng(0))
    assert np.std(nm) == pytest.approx(1e-7, rel=0.03)  # 20,000 samples: 1 % standard error
    assert not nr.any()


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"gain_error": -1.0}, "gain_error"),
        ({"lag_hz": 0.0}, "lag_hz"),
        ({"dead_time_s": -1e-6}, "dead_time_s"),
        ({"noise_rms": -1.0}, "noise_rms"),
        ({"quantization": float("nan")}, "quantization"),
        ({"u_limit": 0.0}, "u_limit"),
    ],
)
def test_bad_twin_values_are_named(kwargs, word):
    with pytest.raises(DDFFInputError, match=word):
        AxisTwin(STAGE, DT, **kwargs)


def test_improper_and_modal_only_refused():
    with pytest.raises(DDFFInputError, match="strictly proper"):
        AxisTwin(TFPlant((1.0, 0.0), (1.0, 5.0)), DT)
    with pytest.raises(DDFFInputError, match="mode_freq_error needs a modal plant"):
        axis_twin(STAGE, DT, mode_freq_error=0.01)
    with pytest.raises(DDFFInputError, match="coulomb_friction needs a modal plant"):
        axis_twin(STAGE, DT, coulomb_friction=0.1)
