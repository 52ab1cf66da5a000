"""Relaxed vector fitting with fixed rigid-body poles, and the spurious-pole tests."""

import json
import math
import warnings
from pathlib import Path

import control
import numpy as np
import pytest

from ddff.errors import DDFFInputError, IdentificationWarning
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
        exact = vector_fit(F, _eq1(), n_pairs=2, n_iter=1)
    # one iteration on exact data already fits to rounding: converged, no warning
    assert not caught and exact.converged and exact.rms_error < 1e-12
    noisy = _eq1() * (1 + 0.01 * np.random.default_rng(0).standard_normal(F.size))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        vector_fit(F, noisy, n_pairs=6, n_iter=1)  # the misfit fell 44-fold in that one iteration
    assert caught and caught[0].category is IdentificationWarning and caught[0].filename == __file__
    assert "misfit still fell" in str(caught[0].message)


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


# ------------------------------------------------------------------ generic vector fitting
_GUSTAVSEN = Path(__file__).parent / "data" / "gustavsen1999_vf_test.json"


def _gustavsen(points=100):
    """The Gustavsen-Semlyen (1999, Sect. 4.1) test function on its standard grid, and the
    toolbox's standard starting poles (tests/data/gustavsen1999_vf_test.json: source inside)."""
    d = json.loads(_GUSTAVSEN.read_text())
    p = 2 * np.pi * np.array([complex(*x) for x in d["poles_over_2pi"]])
    r = 2 * np.pi * np.array([complex(*x) for x in d["residues_over_2pi"]])
    grid = d["frequency_grid_hz"]
    f = np.linspace(grid["start"], grid["stop"], points)
    s = 2j * np.pi * f
    h = np.sum(r / (s[:, None] - p), axis=1) + d["d"] + d["e"] * s
    beta = np.linspace(2 * np.pi * f[0], 2 * np.pi * f[-1], 9)
    return f, h, p, r, d, -beta / 100 + 1j * beta


@pytest.mark.parametrize("weights", ["unit", "relative"])
def test_gustavsen_test_function_fitted_directly(weights):
    """The published 18 poles (2 real, 8 pairs), D = 0.2, E = 2e-5, fitted as they are
    (no rigid body, constant and proportional terms) from the standard start: exact
    rational data, so poles, residues and terms come back to rounding (measured ~3e-14;
    the acceptance bound is 1e-9)."""
    f, h, p, r, d, start = _gustavsen()
    w = np.ones(f.size) if weights == "unit" else None
    fit = vector_fit(f, h, poles=start, rigid_body=False, direct=True, proportional=True, weights=w)
    true = p[p.imag >= 0]
    assert fit.poles.size == true.size == 10
    err = np.array([np.min(np.abs(fit.poles - q)) / abs(q) for q in true])
    assert err.max() <= 1e-9
    for q, rq in zip(p[p.imag >= 0], r[p.imag >= 0], strict=True):
        j = int(np.argmin(np.abs(fit.poles - q)))
        assert abs(fit.residues[j] - rq) <= 1e-8 * abs(rq)
    assert fit.direct == pytest.approx(d["d"], rel=1e-9)
    assert fit.proportional == pytest.approx(d["e"], rel=1e-9)
    assert np.all(fit.rigid == 0.0)
    assert fit.converged and fit.rms_error < 1e-10 * np.sqrt(np.mean(np.abs(h) ** 2)) + 1e-12
    # the two real poles are real
    assert np.sum(fit.poles.imag == 0.0) == 2


def _shared_system():
    """Three responses of one structure: shared poles (a real one included), each its own
    residues, rigid body, constant and proportional terms."""
    poles = np.array([-300.0, -2 * np.pi * 40 + 2j * np.pi * 2900, -2 * np.pi * 70 + 2j * np.pi * 6000])
    res = np.array(
        [
            [2.0e3, 1.0e5 - 3e4j, -4.0e5 + 1e4j],
            [-1.0e3, -2.5e5 + 8e4j, 3.0e5 - 2e4j],
            [5.0e2, 4.0e4 + 1e4j, 9.0e4 + 5e4j],
        ]
    )
    rigid = np.array([[0.0, 1.8e3], [10.0, 1.8e3], [0.0, -900.0]])
    direct = np.array([1e-6, -2e-6, 0.0])
    prop = np.array([0.0, 1e-10, -3e-10])
    return poles, res, rigid, direct, prop


def _pole_residue(f, poles, res, rigid, direct, prop):
    """Independent evaluation: scipy.signal.invres -> (b, a), then freqs, per response."""
    from scipy import signal as sg

    s = 2j * np.pi * f
    out = []
    for i in range(res.shape[0]):
        r_all, p_all = [], []
        for a, r in zip(poles, res[i], strict=True):
            r_all.append(r)
            p_all.append(a)
            if a.imag != 0:
                r_all.append(np.conj(r))
                p_all.append(np.conj(a))
        b, a = sg.invres(r_all, p_all, [])
        h = sg.freqs(np.real(b), np.real(a), worN=2 * np.pi * f)[1]
        out.append(h + rigid[i, 0] / s + rigid[i, 1] / s**2 + direct[i] + prop[i] * s)
    return np.array(out)


def test_shared_poles_several_responses_exact():
    """R = 3 responses sharing a real pole and two pairs: one fit recovers the shared
    poles and every response's residues and terms (exact rational data: ~1e-12 measured,
    1e-9 asked), and evaluate() equals an independent scipy (invres + freqs) evaluation."""
    poles, res, rigid, direct, prop = _shared_system()
    f = np.geomspace(20.0, 20e3, 600)
    h = _pole_residue(f, poles, res, rigid, direct, prop)
    fit = vector_fit(f, h, n_pairs=2, n_real=1, proportional=True)
    assert fit.poles.shape == (3,) and fit.residues.shape == (3, 3) and fit.rigid.shape == (3, 2)
    assert fit.n_responses == 3
    order = np.argsort(np.abs(poles))
    np.testing.assert_allclose(fit.poles, poles[order], rtol=1e-9)
    np.testing.assert_allclose(fit.residues, res[:, order], rtol=1e-8)
    np.testing.assert_allclose(fit.rigid, rigid, rtol=1e-8, atol=1e-8 * np.abs(rigid).max())
    np.testing.assert_allclose(fit.direct, direct, atol=1e-12)
    np.testing.assert_allclose(fit.proportional, prop, atol=1e-16)
    assert fit.evaluate(f).shape == (3, f.size)
    np.testing.assert_allclose(fit.evaluate(f), h, rtol=1e-9)
    # one response alone: the same poles; its evaluate() is 1-D
    one = vector_fit(f, h[1], n_pairs=2, n_real=1, proportional=True)
    np.testing.assert_allclose(one.poles, poles[order], rtol=1e-9)
    assert one.evaluate(f).shape == (f.size,) and np.ndim(one.direct) == 0


def test_shared_fit_weights_per_response_and_bad_shapes():
    """Weights of shape (K,) apply to every response, (R, K) one row each; other shapes,
    a response of the wrong length, or no free pole are one clear error."""
    poles, res, rigid, direct, prop = _shared_system()
    f = np.geomspace(20.0, 20e3, 300)
    h = _pole_residue(f, poles, res, rigid, direct, prop)
    a = vector_fit(f, h, n_pairs=2, n_real=1, proportional=True, weights=np.ones(f.size))
    b = vector_fit(f, h, n_pairs=2, n_real=1, proportional=True, weights=np.ones(h.shape))
    np.testing.assert_allclose(a.poles, b.poles, rtol=1e-12)
    with pytest.raises(DDFFInputError, match="weights"):
        vector_fit(f, h, weights=np.ones((2, f.size)))
    with pytest.raises(DDFFInputError, match=r"shape \(K,\) or \(R, K\)"):
        vector_fit(f, h[:, :-1])
    with pytest.raises(DDFFInputError, match="n_pairs"):
        vector_fit(f, h, n_pairs=0, n_real=0)


def test_dc_sample_without_rigid_body():
    """A 0 Hz line is refused only where it is infinite: with rigid_body=True (naming the
    way out), accepted without the rigid body (a grounded structure's static response)."""
    f = np.r_[0.0, np.linspace(10.0, 5e3, 200)]
    s = 2j * np.pi * f
    w1 = 2 * np.pi * 1500.0
    h = 2.0 / (s**2 + 2 * 0.02 * w1 * s + w1**2) * w1**2 + 0.1
    fit = vector_fit(f, h, n_pairs=1, rigid_body=False)
    assert abs(fit.poles[0]) == pytest.approx(w1, rel=1e-9)
    assert fit.evaluate(np.array([0.0]))[0] == pytest.approx(2.1, rel=1e-9)
    with pytest.raises(DDFFInputError, match="rigid_body=False"):
        vector_fit(f, h, n_pairs=1)


def test_hostile_inputs_are_one_clear_error():
    """More free poles than the data determine, a starting pole at 0, complex frequencies,
    a non-finite response: each a DDFFInputError naming the argument (no overfit returned,
    no ComplexWarning, no numpy repr in the message)."""
    f = np.linspace(10.0, 1000.0, 50)
    h = _eq1(2j * np.pi * f)
    with pytest.raises(DDFFInputError, match="400 free poles .* need at least 402 frequencies, got 50"):
        vector_fit(f, h, n_pairs=200)
    with pytest.raises(DDFFInputError, match="poles must be nonzero"):
        vector_fit(f, h, poles=[0.0, -1.0 + 5e3j])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(DDFFInputError, match="freq_hz must be real numbers"):
            vector_fit(f + 0j, h)
    with pytest.raises(DDFFInputError, match=r"response must be finite, got \(inf\+0j\) at response\[0\] \(10 Hz\)"):
        vector_fit(f, np.r_[np.inf, h[1:]])
    with pytest.raises(DDFFInputError, match=r"response\[1, 3\]"):
        vector_fit(f, np.vstack([h, np.r_[h[:3], np.nan, h[4:]]]))


@pytest.mark.parametrize("rel", [-1e-15, 1e-15])
def test_pole_verdicts_at_their_limits(rel):
    """A pole's figure within round-off of a limit gets the limit's case on both sides: a
    mode exactly at the band's edge is inside, at exactly max_damping or min_contribution
    it is a mode, a second pole at exactly the half-power half-width is no duplicate."""
    fit = vector_fit(F, _eq1(), n_pairs=2)
    v = classify_poles(fit, band_hz=(100.0, 10e3))
    f0, f1 = v[0].freq_hz, v[1].freq_hz
    assert all(x.is_mode for x in classify_poles(fit, band_hz=(f0 * (1 + rel), f1 * (1 - rel))))
    assert classify_poles(fit, band_hz=(f0 * (1 + 1e-9), 10e3))[0].reason.startswith("outside the band")
    zeta = max(x.damping for x in v)
    assert all(x.is_mode for x in classify_poles(fit, band_hz=(100.0, 10e3), max_damping=zeta * (1 + rel)))
    weakest = min(x.contribution for x in v)
    kept = classify_poles(fit, band_hz=(100.0, 10e3), min_contribution=weakest * (1 + rel))
    assert all(x.is_mode for x in kept)
    a = fit.poles[0]
    b = a + abs(a.real) * (1 + rel) * 1j  # |b - a| = |Re a| to round-off
    pair = type(fit)(
        np.r_[fit.poles, b], np.r_[fit.residues, fit.residues[0] * 1e-2], fit.rigid, fit.direct, fit.rms_error, 1, True
    )
    assert [x.is_mode for x in classify_poles(pair, band_hz=(100.0, 10e3), min_contribution=1e-4)] == [True] * 3
