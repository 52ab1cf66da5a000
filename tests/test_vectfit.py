"""Relaxed vector fitting with fixed rigid-body poles, and the spurious-pole tests."""

import math
import warnings

import control
import numpy as np
import pytest

from ddff.errors import DDFFInputError
from ddff.vectfit import classify_poles, initial_poles, refit_residues, relative_weights, vector_fit

F = np.arange(100.0, 10e3, 10.0)
S = 2j * np.pi * F
K = 1851.85
MODES = ((2925.0, 6.77e-3, 0.40), (6053.0, 8.23e-3, -1.54))


def _eq1(s=S, modes=MODES, gain=K):
    h = 1.0 / s**2
    for f, z, k in modes:
        w = 2 * np.pi * f
        h = h + k / (s**2 + 2 * z * w * s + w**2)
    return gain * h


def _true_poles():
    """Poles of eq. (1) from python-control (an independent computation), Im > 0."""
    s = control.tf("s")
    out = []
    for f, z, _ in MODES:
        w = 2 * np.pi * f
        p = control.poles(1 / (s**2 + 2 * z * w * s + w**2))
        out.append(p[np.argmax(p.imag)])
    return np.array(out)


def test_exact_rational_data_recovers_poles_residues_and_rigid_body():
    fit = vector_fit(F, _eq1(), n_pairs=2)
    # exact data of the fitted form: poles to rounding (1e-10 relative is 1e-7 Hz)
    np.testing.assert_allclose(fit.poles, _true_poles(), rtol=1e-10)
    assert fit.rigid[1] == pytest.approx(K, rel=1e-10)
    assert abs(fit.rigid[0]) < 1e-8 * K * 2 * np.pi * F.max()  # no 1/s term in eq. (1)
    # residue of K k / ((s - a)(s - a*)) at a is K k / (a - a*)
    for a, r, (_, _, k) in zip(fit.poles, fit.residues, MODES, strict=True):
        assert r == pytest.approx(K * k / (a - np.conj(a)), rel=1e-8)
    np.testing.assert_allclose(fit.freqresp(F), _eq1(), rtol=1e-9)
    assert fit.converged and fit.rms_error < 1e-9


def test_rigid_body_poles_stay_fixed_at_zero():
    fit = vector_fit(F, _eq1(), n_pairs=4)
    assert np.all(np.abs(fit.poles) > 2 * np.pi * 10.0)  # no free pole wanders to s = 0
    assert np.all(fit.poles.real < 0)


def test_far_off_and_unstable_starting_poles_still_converge():
    start = np.array([2 * np.pi * 200.0 * (1 + 0.05j) * 1j + 50.0, 2 * np.pi * 9e3 * 1j + 400.0])  # Re > 0
    fit = vector_fit(F, _eq1(), poles=start)
    np.testing.assert_allclose(fit.poles, _true_poles(), rtol=1e-9)


def test_weights_ignore_a_corrupted_band():
    h = _eq1()
    bad = (F > 4000) & (F < 4500)
    h_bad = h.copy()
    h_bad[bad] *= 1.5
    w = relative_weights(h)
    w[bad] = 0.0
    fit = vector_fit(F, h_bad, n_pairs=2, weights=w)
    np.testing.assert_allclose(fit.poles, _true_poles(), rtol=1e-9)
    unweighted = vector_fit(F, h_bad, n_pairs=2)
    assert np.max(np.abs(unweighted.poles / _true_poles() - 1)) > 1e-4


def test_spurious_poles_are_classified():
    rng = np.random.default_rng(3)
    h = _eq1() * (1 + 1e-3 * (rng.standard_normal(F.size) + 1j * rng.standard_normal(F.size)))
    fit = vector_fit(F, h, n_pairs=6)
    verdicts = classify_poles(fit, band_hz=(F[0], F[-1]))
    modes = [v for v in verdicts if v.is_mode]
    assert [round(v.freq_hz) for v in modes] == [2925, 6053]
    assert all(v.reason for v in verdicts if not v.is_mode)
    assert all(0.5 < v.contribution < 2.0 for v in modes)
    keep = np.array([v.is_mode for v in verdicts])
    clean = refit_residues(fit, F, h, keep=keep)
    assert clean.poles.size == 2
    # 0.1 % noise: a fit with only the two modes misfits by about the noise (1.4e-3 RMS)
    assert 1.0e-3 < clean.rms_error < 2.0e-3


def test_classify_reasons():
    fit = vector_fit(F, _eq1(), n_pairs=2)
    inside = classify_poles(fit, band_hz=(100.0, 10e3))
    assert all(v.is_mode for v in inside)
    narrow = classify_poles(fit, band_hz=(100.0, 4000.0))
    assert narrow[1].reason.startswith("outside the band")
    strict = classify_poles(fit, band_hz=(100.0, 10e3), max_damping=0.005)
    assert strict[0].reason.startswith("damping")
    with pytest.raises(DDFFInputError, match="band_hz"):
        classify_poles(fit, band_hz=(5e3, 1e3))


def test_duplicate_modes_are_marked():
    fit = vector_fit(F, _eq1(), n_pairs=2)
    a = fit.poles[0]
    twin_fit = type(fit)(
        np.r_[fit.poles, a * (1 + 1e-4j * a.real / abs(a))],
        np.r_[fit.residues, fit.residues[0] * 1e-2],
        fit.rigid,
        fit.direct,
        fit.rms_error,
        1,
        True,
    )
    v = classify_poles(twin_fit, band_hz=(100.0, 10e3), min_contribution=1e-4)
    assert [x.is_mode for x in v] == [True, True, False]
    assert v[2].reason.startswith("duplicate of the mode at 2925")


def test_bad_inputs_and_non_convergence_warning():
    with pytest.raises(DDFFInputError, match="freq_hz"):
        vector_fit(-F, _eq1())
    with pytest.raises(DDFFInputError, match="response"):
        vector_fit(F, _eq1()[:-1])
    with pytest.raises(DDFFInputError, match="weights"):
        vector_fit(F, _eq1(), weights=-np.ones(F.size))
    with pytest.raises(DDFFInputError, match="spacing"):
        initial_poles(F, 2, spacing="cubic")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        vector_fit(F, _eq1(), n_pairs=2, n_iter=1)
    assert caught and caught[0].category is RuntimeWarning and caught[0].filename == __file__


def test_against_scikit_rf_vector_fitting():
    """Same noise-free twin data, scikit-rf's VectorFitting (skipped when not installed).

    scikit-rf has no fixed poles, so it fits ``s^2 H`` (rigid body removed, proper,
    constant term); ddff fits ``H`` with the double pole at 0 fixed.
    """
    pytest.importorskip("skrf")
    from skrf import Frequency, Network
    from skrf.vectorFitting import VectorFitting

    from ddff.frf import FRFData
    from ddff.identify import fit_modal, known_factors
    from ddff.twin import GalvoTwin, TwinParams

    params = TwinParams().linear()
    twin = GalvoTwin(params)
    f = np.arange(100.0, 10001.0, 10.0)
    frf = FRFData(f, twin.freqresp(f, output="y_mot"), dt_s=twin.dt)
    ours = fit_modal(frf, known_lag_hz=params.amp_bandwidth_hz)
    s = 2j * np.pi * f
    g = known_factors(f, zoh_dt_s=twin.dt, known_lag_hz=params.amp_bandwidth_hz)
    h2 = frf.response / g * np.exp(s * ours.dead_time_s) * s**2
    vf = VectorFitting(Network(frequency=Frequency.from_f(f, unit="hz"), s=h2.reshape(-1, 1, 1)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # one real pole for the twin's viscous friction (s / (s + b/J) in s^2 H)
        vf.vector_fit(n_poles_real=1, n_poles_cmplx=2, init_pole_spacing="lin", fit_constant=True)
    cplx = np.abs(vf.poles.imag) > 0
    p, r = vf.poles[cplx], vf.residues[0][cplx]
    q = r * (p - np.conj(p)) / p**2  # K k_i: residue of K k s^2 / ((s - p)(s - p*)) at p
    gain = float(np.real(vf.constant_coeff[0] - np.sum(q)))  # constant = K (1 + sum k)
    order = np.argsort(np.abs(p))
    for i, mode in zip(order, ours.plant.modes, strict=True):
        # both fit the same noise-free data; tolerances far below the acceptance ones
        assert abs(p[i]) / (2 * math.pi) == pytest.approx(mode.freq_hz, rel=1e-5)
        assert -p[i].real / abs(p[i]) == pytest.approx(mode.damping, rel=1e-3)
        assert float(np.real(q[i])) / gain == pytest.approx(mode.coefficient, rel=1e-3)
    assert gain == pytest.approx(ours.plant.gain, rel=1e-4)
