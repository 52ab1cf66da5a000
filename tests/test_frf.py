"""Closed-loop multisine FRF measurement and the FRF file format."""

import warnings

import numpy as np
import pytest

from ddff import ModalPlant
from ddff.errors import DDFFInputError
from ddff.feedback import default_feedback
from ddff.frf import (
    FRFData,
    estimate_frf,
    format_frf,
    measure_frf,
    multisine,
    parse_frf,
    read_frf,
    write_frf,
)
from ddff.loop import simulate_loop
from ddff.twin import GalvoTwin, TwinParams

DT = 20e-6


@pytest.fixture(scope="module")
def noisy():
    """The default measurement (8 periods) on the linear twin with its default noise."""
    twin = GalvoTwin(TwinParams().linear(noise=True))
    return twin, measure_frf(twin, default_feedback(), rng=7)


def test_multisine_spectrum():
    ms = multisine(DT, resolution_hz=20.0, f_min_hz=100.0, f_max_hz=5e3, rms_v=1.5)
    assert ms.n_period == 2500 and ms.freq_hz[0] == 100.0 and ms.freq_hz[-1] == 5000.0
    spec = np.abs(np.fft.rfft(ms.period))
    on = np.zeros(spec.size, bool)
    on[ms.bins] = True
    np.testing.assert_allclose(spec[on], spec[on][0], rtol=1e-9)  # flat
    assert spec[~on].max() < 1e-9 * spec[on][0]  # nothing elsewhere
    assert np.sqrt(np.mean(ms.period**2)) == pytest.approx(1.5)
    crest = np.abs(ms.period).max() / 1.5
    assert crest < 2.0  # Schroeder phases, measured 1.90 (a random-phase multisine is about 3-4)
    assert ms.signal(3).size == 7500
    with pytest.raises(DDFFInputError, match="Nyquist"):
        multisine(DT, f_max_hz=30e3)


def test_noise_free_closed_loop_estimate_is_the_plant():
    """Linear plant, no noise: mean(Y)/mean(U) is P exactly (the loop cancels out)."""
    model = ModalPlant().discretize(DT)
    ms = multisine(DT, resolution_hz=25.0, f_min_hz=100.0, f_max_hz=10e3)
    d = ms.signal(6)
    run = simulate_loop(model, default_feedback(), u_mff=d, r=np.zeros(d.size))
    # 4 transient periods = 8000 samples, 38 time constants of the slowest closed-loop pole
    frf = estimate_frf(ms, run.u, run.y_mot, n_transient_periods=4)
    np.testing.assert_allclose(frf.response, model.full.freqresp(frf.freq_hz), rtol=1e-9)  # 5e-11
    np.testing.assert_allclose(frf.coherence, 1.0, atol=1e-9)
    assert frf.dt_s == DT and frf.n_averages == 2


def test_noise_free_twin_measurement_matches_its_sampled_frf():
    twin = GalvoTwin(TwinParams().linear())
    m = measure_frf(twin, default_feedback(), n_periods=2)
    f = m.motor.freq_hz
    # exact sampled response of the twin (ZOH, fractional delay); residue of the transient
    np.testing.assert_allclose(m.motor.response, twin.freqresp(f, output="y_mot"), rtol=1e-6)
    np.testing.assert_allclose(m.mirror.response, twin.freqresp(f, output="y_mir"), rtol=1e-6)


def test_noisy_estimate_is_unbiased_and_coherence_predicts_its_error(noisy):
    twin, m = noisy
    for frf, true in ((m.motor, "y_mot"), (m.mirror, "y_mir")):
        err = np.abs(frf.response / twin.freqresp(frf.freq_hz, output=true) - 1)
        g2 = frf.coherence
        predicted = np.sqrt((1 - g2) / (2 * frf.n_averages * g2))  # Bendat-Piersol, |H| error
        # the complex error is sqrt(2) x the magnitude error: with the true coherence the
        # median ratio would be the Rayleigh median sqrt(2 ln 2) = 1.18; measured 1.09 (motor)
        # and 1.10 (mirror) with seed 7, 1.02-1.12 over seeds 0-2 (g2 is itself estimated
        # from 8 averages). Over 1196 lines the median's sigma is ~0.03: 0.7..1.6 is > 10 sigma
        assert 0.7 < np.median(err / predicted) < 1.6
        # measured 1.7e-3 (motor) and 4.6e-3 (mirror), seed 7; 4.4e-3..4.6e-3 over seeds 0-2
        assert np.median(err) < 0.01
        # unbiased: the mean relative error over many lines is far below its spread (5 sigma;
        # measured 1.3 and 1.2 sigma)
        rel = frf.response / twin.freqresp(frf.freq_hz, output=true) - 1
        assert abs(np.mean(rel)) < 5 * np.std(rel) / np.sqrt(rel.size)
        # measured min 0.89 (motor) and 0.97 (mirror), median 0.99997 and 0.99972
        assert 0.5 < g2.min() and np.median(g2) > 0.999


def test_estimate_frf_errors():
    ms = multisine(DT, resolution_hz=100.0)
    x = np.ones(3 * ms.n_period)
    with pytest.raises(DDFFInputError, match="whole periods"):
        estimate_frf(ms, x[:-1], x[:-1])
    with pytest.raises(DDFFInputError, match="at least 2 must remain"):
        estimate_frf(ms, x, x, n_transient_periods=2)
    with pytest.raises(DDFFInputError, match="excitation must be a Multisine"):
        estimate_frf("ms", x, x)


def test_estimate_frf_subnormal_u_is_one_clear_error():
    """A u of subnormal size (a u_limit of 1e-320): Y/U is not finite, even for y = 0 (0 * inf inside
    the complex division); one error, no "invalid value encountered" warning on the way."""
    ms = multisine(DT, resolution_hz=200.0)
    d = ms.signal(3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for y in (np.zeros_like(d), 1e-6 * d):
            with pytest.raises(DDFFInputError, match="not finite on .* lines [(]u too small against y"):
                estimate_frf(ms, 1e-320 * np.sign(d), y)


def test_file_round_trip(tmp_path, noisy):
    _, m = noisy
    p = write_frf(tmp_path / "frf.csv", m.motor)
    back = read_frf(p)
    np.testing.assert_array_equal(back.freq_hz, m.motor.freq_hz)
    np.testing.assert_array_equal(back.response, m.motor.response)  # repr floats: exact
    np.testing.assert_array_equal(back.coherence, m.motor.coherence)
    assert (back.dt_s, back.n_averages, back.output_name, back.unit) == (DT, 8, "y_mot", "rad/V")
    text = p.read_text()
    assert text.startswith("# ddff-frf: 1\n") and "\nfreq_hz,re,im,coherence\n" in text


def test_reading_a_users_file_in_db_and_degrees():
    text = "freq_hz, mag_db, phase_deg\n100, -40, -180\n200,-52.0412,-181\n"
    frf = parse_frf(text)
    assert frf.coherence is None and frf.dt_s is None and frf.output_name == "y_mot"
    assert frf.response[0] == pytest.approx(-0.01, abs=1e-15)
    assert abs(frf.response[1]) == pytest.approx(10 ** (-52.0412 / 20))
    assert np.degrees(np.angle(frf.response[1])) == pytest.approx(179.0)
    assert format_frf(frf).splitlines()[-3] == "freq_hz,re,im"


@pytest.mark.parametrize(
    "text, match",
    [
        ("freq,re,im\n1,2,3\n", "line 1: header must be"),
        ("freq_hz,re,im\n1,2\n", "line 2: expected 3 values, got 2"),
        ("freq_hz,re,im\n1,x,3\n", "line 2: expected numbers"),
        ("freq_hz,re,im\n2,1,0\n1,1,0\n", "strictly increasing"),
        ("freq_hz,re,im,coherence\n1,1,0,1.5\n2,1,0,1\n", r"coherence must lie in \[0, 1\]"),
        ("# ddff-frf: 2\nfreq_hz,re,im\n1,1,0\n2,1,0\n", "version '2' is not supported"),
        ("# only comments\n", "no data"),
    ],
)
def test_bad_files_name_the_file_and_line(text, match):
    with pytest.raises(DDFFInputError, match=match) as info:
        parse_frf(text, source="user.csv")
    assert str(info.value).startswith("user.csv")


def test_missing_file(tmp_path):
    with pytest.raises(DDFFInputError, match="cannot read FRF file"):
        read_frf(tmp_path / "nope.csv")


def test_frfdata_validation_and_select():
    f = np.array([10.0, 20.0, 30.0])
    frf = FRFData(f, np.ones(3), coherence=np.ones(3))
    sel = frf.select(15.0, 30.0)
    assert sel.freq_hz.tolist() == [20.0, 30.0] and sel.coherence.size == 2
    with pytest.raises(DDFFInputError, match="at least 2 are needed"):
        frf.select(25.0, 30.0)
    with pytest.raises(DDFFInputError, match="one value per frequency"):
        FRFData(f, np.ones(2))
    with pytest.raises(DDFFInputError, match="finite"):
        FRFData(f, [1, np.nan, 1])


@pytest.mark.parametrize("rel", [-1e-15, 1e-15])
def test_an_excited_line_without_content_to_round_off_is_refused(rel):
    """A u with no content on one excited line has a spectrum of round-off there (1e-13 of
    its lines), not 0: it was divided by, giving |H| 1e13 times too large. It is refused as
    having no content, the signal perturbed by 1e-15 either way; a line 1e-6 of the others
    is content."""
    ms = multisine(20e-6, resolution_hz=100.0, f_min_hz=100.0, f_max_hz=2000.0)
    n = ms.n_period
    spec = np.fft.rfft(ms.period)
    for weak, ok in ((0.0, False), (1e-6, True)):
        cut = spec.copy()
        cut[ms.bins[3]] *= weak
        u = np.tile(np.fft.irfft(cut, n), 4) * (1.0 + rel)
        if ok:
            estimate_frf(ms, u, 2.0 * u)
        else:
            with pytest.raises(DDFFInputError, match="u has no content on some excited line"):
                estimate_frf(ms, u, 2.0 * u)
