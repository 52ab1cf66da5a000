"""Identification of eq. (1) from an FRF: accuracy on the twin, dead time, CLI, the identified model."""

import argparse
import math
import warnings

import numpy as np
import pytest

from ddff import ModalPlant
from ddff.errors import DDFFInputError, SampleTimeError
from ddff.feedback import default_feedback
from ddff.frf import FRFData, measure_frf, multisine, write_frf
from ddff.identify import (
    TWIN_FIT_BAND_HZ,
    IdentificationWarning,
    estimate_dead_time,
    fit_modal,
    identify_twin,
    latency_dead_time,
)
from ddff.twin import GalvoTwin, TwinParams, relative_deviations

DT = 20e-6
LINES = multisine(DT).freq_hz  # the default measurement's lines, 50 Hz - 12 kHz


def relative_errors(identified, reference):
    """The identifiable deviations: an FRF gives K_sa / J, not K_sa and J apart."""
    out = relative_deviations(identified, reference)
    del out["ksa_nm_per_v"], out["inertia_kgm2"]
    return out


def _within(errors, f_tol, z_tol, k_tol):
    bad = {}
    for name, e in errors.items():
        tol = {"freq_hz": f_tol, "damping": z_tol, "coefficient": k_tol}.get(name.split(".")[-1])
        if tol is not None and abs(e) > tol:
            bad[name] = e
    return bad


def test_exact_eq1_data_is_recovered_exactly():
    true = ModalPlant()  # Table II, continuous, with its dead time
    res = fit_modal(FRFData(LINES, true.freqresp(LINES)))
    errs = relative_errors(res.plant, true)
    assert max(abs(v) for v in errs.values()) < 1e-8, errs  # the model class is exact
    assert res.dead_time_source == "phase slope, refined by the fit"
    # the phase slope alone is biased by the modal damping (measured -2.0 %); the refined L is
    # exact (checked above through relative_errors)
    assert res.dead_time_phase_slope_s == pytest.approx(true.dead_time_s, rel=0.05)


def test_noise_free_twin_with_its_lag_known_meets_the_accuracy_bounds():
    """Noise-free: f 0.1 %, zeta 5 %, k 2 % of the twin's (measured: < 3e-4 %)."""
    params = TwinParams().linear()
    twin = GalvoTwin(params)
    frf = FRFData(LINES, twin.freqresp(LINES), dt_s=DT)  # the exact sampled FRF
    res = fit_modal(frf, band_hz=TWIN_FIT_BAND_HZ, known_lag_hz=params.amp_bandwidth_hz)
    errs = relative_errors(res.plant, params)
    assert not _within(errs, 1e-3, 0.05, 0.02), errs
    # what is left is the twin's viscous friction and ZOH aliasing: 1e-5 level (measured: f
    # 7.5e-7, zeta 1.1e-4, k 2.9e-5, gain -1.1e-5; deterministic, 3.5-13x below the bounds)
    assert not _within(errs, 1e-5, 1e-3, 1e-4), errs
    assert abs(errs["gain"]) < 1e-4
    # dead time + ZOH half sample: the twin's delay (the lag was divided out); measured
    # -0.012 us, 0.05 us = 4x that
    assert res.dead_time_s == pytest.approx(params.dead_time_s + DT / 2, abs=0.05e-6)
    assert {v.reason.split(" ")[0] for v in res.dropped} <= {"real", "outside", "contribution", "duplicate"}


def test_noise_free_twin_without_the_lag_absorbs_it():
    """Unknown lag 1/(1 + s/w_a): eq. (1) has no such factor. The fit puts its phase into
    L and its gain droop |A(j w_i)| into k_i: this, not the twin's physical k_i, is what
    an eq. (1) fit of the twin can give (k_2 -8 % at 14 kHz bandwidth)."""
    params = TwinParams().linear()
    twin = GalvoTwin(params)
    res = fit_modal(FRFData(LINES, twin.freqresp(LINES), dt_s=DT), band_hz=TWIN_FIT_BAND_HZ)
    fa = params.amp_bandwidth_hz
    for fitted, true in zip(res.plant.modes, params.modes, strict=True):
        droop = 1 / math.hypot(1.0, true.freq_hz / fa)
        # noise-free, deterministic: measured f 1.8e-5 and 3.2e-6; the lag's gain droop is
        # only what eq. (1) can absorb of it (the rest goes to the other parameters):
        # measured 7.6e-4 and 1.7e-3 off |A(j w_i)|, a model floor
        assert fitted.freq_hz == pytest.approx(true.freq_hz, rel=1e-4)
        assert fitted.coefficient / true.coefficient == pytest.approx(droop, abs=5e-3)
    lag = 1 / (2 * math.pi * fa)
    extra = res.dead_time_s - (params.dead_time_s + DT / 2)
    # the lag's group delay, 1/w_a at DC, less at the modes (measured 0.992 / w_a)
    assert 0.7 * lag < extra < 1.05 * lag


def test_default_noise_meets_the_accuracy_bounds(tmp_path):
    """The same bounds with the twin's default measurement noise (0.1 urad encoder and PSD):
    f 1 %, zeta 20 %, k 10 %. Measured over seeds 0-4: f 1e-5, zeta 5e-4, k 2e-4."""
    params = TwinParams().linear(noise=True)
    twin = GalvoTwin(params)
    m = measure_frf(twin, default_feedback(), rng=11)
    path = write_frf(tmp_path / "frf.csv", m.motor)  # through the file, as a user would
    from ddff.frf import read_frf

    res = fit_modal(read_frf(path), band_hz=TWIN_FIT_BAND_HZ, known_lag_hz=params.amp_bandwidth_hz)
    errs = relative_errors(res.plant, params)
    assert not _within(errs, 0.01, 0.20, 0.10), errs
    assert not _within(errs, 1e-4, 0.01, 0.01), errs  # the margin is large
    # the mirror FRF identifies too: same poles, the mirror's coefficients
    mir = fit_modal(m.mirror, band_hz=TWIN_FIT_BAND_HZ, known_lag_hz=params.amp_bandwidth_hz)
    ks = [md.coefficient for md in mir.plant.modes]
    np.testing.assert_allclose(ks, params.mirror_coefficients, rtol=2e-3)  # measured 2.6e-4 (seed 11)


@pytest.fixture(scope="module")
def full_twin_id():
    """identify_twin on the full default twin (friction, quantization, noise)."""
    twin = GalvoTwin(TwinParams())
    return twin, identify_twin(twin, default_feedback(), dt=DT, rng=5)


def test_full_twin_accuracy_with_the_lag_known(full_twin_id):
    """Friction and quantization too: still within the noisy tolerances (measured < 0.5 %)."""
    twin, res = full_twin_id
    params = twin.params
    again = fit_modal(res.measurement.motor, band_hz=TWIN_FIT_BAND_HZ, known_lag_hz=params.amp_bandwidth_hz)
    errs = relative_errors(again.plant, params)
    assert not _within(errs, 0.01, 0.20, 0.10), errs  # the bounds above (measured <= 3.1e-3, zeta)
    # measured -5.6e-4 (seed 5), a bias of friction and quantization more than noise (the
    # 2-period CLI measurement below: -7.4e-4 .. -1.1e-3 over seeds 0, 1, 3)
    assert abs(errs["gain"]) < 3e-3


def test_identify_twin_defaults(full_twin_id):
    twin, res = full_twin_id
    assert res.dead_time_s == latency_dead_time(DT) == pytest.approx(30e-6)
    assert res.dead_time_source == "given" and math.isnan(res.dead_time_phase_slope_s)
    assert res.band_hz == (300.0, 10e3) and res.measurement.mirror is not None
    assert len(res.plant.modes) == 2 and res.zoh_dt_s == DT
    assert "dead time L = 30.000 us (given)" in res.summary()
    with pytest.raises(SampleTimeError):
        identify_twin(twin, default_feedback(), dt=1e-5)
    with pytest.raises(DDFFInputError, match="dead_time_s must be 'latency'"):
        identify_twin(twin, default_feedback(), dead_time_s="guess")


def test_phase_slope_estimate():
    f = np.linspace(100.0, 10e3, 500)
    h = ModalPlant(dead_time_s=0.0).freqresp(f)
    # the modal damping bends the phase near each resonance: the raw estimate is off by
    # 0.7 us here; fit_modal then refines it on the fit residual (exact, test above)
    for lag in (0.0, 7.3e-6, 123.4e-6):
        assert estimate_dead_time(f, h * np.exp(-2j * np.pi * f * lag)) == pytest.approx(lag, abs=1e-6)
    pure = np.full(f.size, -1.0 + 0j) * np.exp(-2j * np.pi * f * 42e-6)  # no modes: exact
    assert estimate_dead_time(f, pure) == pytest.approx(42e-6, abs=1e-12)


def test_known_dead_time_is_used_as_given():
    true = ModalPlant()
    res = fit_modal(FRFData(LINES, true.freqresp(LINES)), dead_time_s=true.dead_time_s, refine=False)
    assert res.dead_time_s == true.dead_time_s and res.dead_time_source == "given"
    assert max(abs(v) for v in relative_errors(res.plant, true).values()) < 1e-8


def test_asking_for_more_modes_than_there_are_warns():
    true = ModalPlant()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = fit_modal(FRFData(LINES, true.freqresp(LINES)), n_modes=3)
    assert [w.category for w in caught] == [IdentificationWarning] and caught[0].filename == __file__
    assert len(res.plant.modes) == 2


def test_bad_inputs():
    true = ModalPlant()
    frf = FRFData(LINES, true.freqresp(LINES))
    with pytest.raises(DDFFInputError, match="frf must be an FRFData"):
        fit_modal(true.freqresp(LINES))
    with pytest.raises(DDFFInputError, match="zoh=True needs frf.dt_s"):
        fit_modal(frf, zoh=True)
    with pytest.raises(DDFFInputError, match="expected > 0"):
        fit_modal(FRFData(LINES, -true.freqresp(LINES)))
    with pytest.raises(DDFFInputError, match="n_modes"):
        fit_modal(frf, n_modes=0)
    rigid = FRFData(LINES, 1e3 / (2j * np.pi * LINES) ** 2)
    with pytest.raises(DDFFInputError, match="no vibration mode found in 50-12000 Hz"):
        fit_modal(rigid)


# ----------------------------------------------------------------------------- CLI
def _cli(argv):
    from ddff import cli_axis, cli_identify

    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("reproduce")
    cli_axis.add_parser(sub)
    cli_identify.add_parser(sub)
    args = parser.parse_args(argv)
    return args.func(args) if hasattr(args, "func") else args


def test_cli_measure_then_identify(tmp_path, capsys):
    from ddff.config import load_config

    cfg_path = tmp_path / "axis.toml"
    assert _cli(["init", str(cfg_path)]) == 0
    assert _cli(["measure-frf", "--out", str(tmp_path / "m"), "--periods", "2", "--seed", "3"]) == 0
    assert (tmp_path / "m" / "frf_mir.csv").exists()
    out = tmp_path / "identified.toml"
    argv = ["identify", "--config", str(cfg_path), "--frf", str(tmp_path / "m" / "frf_mot.csv")]
    assert _cli(argv + ["--out", str(out), "--band-hz", "300", "10000"]) == 0
    printed = capsys.readouterr().out
    assert "mode 2: f = 59" in printed and f"wrote {out}" in printed
    cfg, before = load_config(out), load_config(cfg_path)
    twin = TwinParams()
    # full twin, 2 periods, seed 3: measured f 3.2e-5 and 4.9e-5 (<= 5.0e-5 over seeds 0, 1),
    # gain -1.07e-3 (-9.7e-4, -7.4e-4 over seeds 0, 1): noise and the friction bias
    assert [m.freq_hz for m in cfg.plant.modes] == pytest.approx([m.freq_hz for m in twin.modes], rel=3e-4)
    assert cfg.plant.inertia_kgm2 == before.plant.inertia_kgm2  # only K_sa / J is identifiable
    assert cfg.plant.gain == pytest.approx(twin.gain, rel=5e-3)
    assert cfg.feedback == before.feedback and cfg.conditions == before.conditions  # the rest is kept
    assert out.read_text().startswith("# identified by ddff identify from")
    assert (tmp_path / "identified_fit.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # a known dead time as the DSP latency
    assert _cli(argv + ["--out", str(out), "--dead-time", "latency", "--plot", str(tmp_path / "p.png")]) == 0
    assert load_config(out).plant.dead_time_s == pytest.approx(30e-6)
    from ddff._cliutil import CLIError

    with pytest.raises(CLIError, match="--dead-time must be"):
        _cli(argv + ["--out", str(out), "--dead-time", "soon"])


def test_reproduce_declares_the_identified_flag():
    from ddff.cli import _parser

    assert _parser().parse_args(["reproduce", "--identified"]).identified == "latency"
    assert _parser().parse_args(["reproduce", "--identified", "estimate"]).identified == "estimate"
    assert _parser().parse_args(["reproduce"]).identified is None


def test_experiment_with_the_identified_model(tmp_path):
    """The paper's experiment with the model identified from the twin's FRF
    (dead time = DSP latency, as Table II's L): every condition settles by its target with
    F_a and the window RMS drops by >= 50 % (measured: 76-88 %). This is what
    ``ddff reproduce --identified`` runs (the README's block runs that command itself)."""
    from ddff.experiment import ExperimentSettings, identified_design_plant, run_experiment

    s = ExperimentSettings(seed=0)
    controller = default_feedback(s.dt)
    twin = GalvoTwin(TwinParams(**s.twin_overrides), dt=s.dt)
    plant, extra = identified_design_plant("latency", settings=s, controller=controller, twin=twin, out=tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig_identified_frf.png", "frf_mir.csv", "frf_mot.csv"]
    ident = extra["identification"]
    assert ident["plant"]["dead_time_s"] == pytest.approx(30e-6) and ident["dead_time_mode"] == "latency"
    model = plant.discretize(s.dt, dead_time=s.model_dead_time)
    for c in run_experiment(s, model=model, controller=controller, twin=twin):
        target = c.condition.target_settling_s
        for w, wo in ((c.with_motor, c.without_motor), (c.with_mirror, c.without_mirror)):
            assert w.settling_s <= target + 1e-12, c.condition.name
            assert w.rms_rad <= 0.5 * wo.rms_rad, c.condition.name
            assert wo.settling_s is None or wo.settling_s > target  # the model-based FF alone misses


@pytest.mark.parametrize("rel", [-1e-15, 1e-15])
def test_known_factor_at_its_limit_to_round_off_is_accepted(rel):
    """A known lag attenuating the highest line by exactly 1e-6 (-120 dB, the limit,
    inclusive) is accepted on both sides of it to round-off; 1e-9 weaker, refused."""
    from ddff.identify import known_factors

    f = np.array([100.0, 1e4])
    fa = 1e4 / math.sqrt(1e12 - 1.0)  # |1 / (1 + j f / fa)| = 1e-6 at 10 kHz
    assert abs(known_factors(f, zoh_dt_s=None, known_lag_hz=fa * (1.0 + rel))[1]) == pytest.approx(1e-6, rel=1e-12)
    with pytest.raises(DDFFInputError, match=r"^known_lag_hz = .* below 1e-06 \(-120 dB\)"):
        known_factors(f, zoh_dt_s=None, known_lag_hz=fa * (1.0 - 1e-9))
