"""Values no machine has, found by the absurd-values audit: each is one clear DDFFInputError
naming the argument or key (they were a MemoryError, an OverflowError, numpy overflow
warnings, a message naming nothing, or a silently absurd result such as "RMS inf rad").

API level first, then the CLI where cheap: exit 2, exactly one stderr line
``ddff CMD: error: ...``, no output file.
"""

from __future__ import annotations

import json
import math
import re
import warnings

import numpy as np
import pytest

import ddff
from ddff.cli import main
from ddff.errors import DataFileError, DataWarning, DDFFInputError, FAFileError, RankDeficientError

DT = 20e-6
MODEL = ddff.ModalPlant().discretize(DT)


@pytest.fixture(autouse=True)
def _no_warnings():
    """No numpy RuntimeWarning (or any other warning) on the way to the error."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


def _config(tmp_path, *edits, append=""):
    """``ddff init``'s config with ``(pattern, replacement)`` edits (first match each) and
    lines appended (the last table of the template is ``[twin]``)."""
    cfg = tmp_path / "axis.toml"
    assert main(["init", str(cfg)]) == 0
    text = cfg.read_text()
    for pattern, new in edits:
        text, n = re.subn(pattern, new, text, count=1, flags=re.MULTILINE)
        assert n == 1, pattern
    cfg.write_text(text + append)
    return cfg


def _cli_error(capsys, argv, out, *words):
    """``main(argv)`` exits 2 with one stderr line naming ``words``; ``out`` not written."""
    capsys.readouterr()
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith(f"ddff {argv[0]}: error: "), lines[0]
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert not out.exists()
    return lines[0]


def _simulate(cfg, out, condition="C1", *extra):
    return ["simulate", "--config", str(cfg), "--condition", condition, "--out", str(out), *extra]


# --------------------------------------------------------------- 1. conditions, deadbeat
@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"settling_samples": 100_000_000}, "settling_samples must be at most 100,000"),
        ({"window_length": 100_000_000}, "window_length must be at most 1,000,000"),
        ({"stroke_rad": 1e300}, "stroke_rad must be at most 1e+06"),
        ({"stroke_rad": float("inf")}, "stroke_rad"),
        ({"dt": 5e-324}, "dt must be a sample time in 1e-09..10 s"),
    ],
)
def test_condition_bounds(kwargs, words):
    args = {"name": "C", "stroke_rad": 1e-3, "settling_samples": 24, **kwargs}
    with pytest.raises(DDFFInputError, match=re.escape(words)):
        ddff.Condition(**args)
    c = ddff.Condition("C", 1e6, 100_000, 1_000_000)  # the bounds themselves are accepted
    assert c.n_samples == 1_100_001


def test_deadbeat_bounds():
    with pytest.raises(DDFFInputError, match="settling_samples=1,000,000 is beyond the deadbeat design's 2,000"):
        ddff.deadbeat_ff(MODEL, 1e-3, 10**6)
    with pytest.raises(DDFFInputError, match="settling_samples=2,001"):
        ddff.deadbeat_ff(MODEL, 1e-3, 2001)
    with pytest.raises(DDFFInputError, match="stroke_rad must be at most"):
        ddff.deadbeat_ff(MODEL, 1e300, 24)
    with pytest.raises(DDFFInputError, match="horizon=1,000,000,000,000 must be at most 10,000,000"):
        ddff.deadbeat_ff(MODEL, 1e-3, 24, horizon=10**12)
    with pytest.raises(DDFFInputError, match="settling_samples=5,000"):
        ddff.get_condition("C1", settling_samples=5000).design_ff(MODEL)


@pytest.mark.parametrize(
    ("key", "value", "words"),
    [
        ("settling_samples", "100000000", "conditions.C1: settling_samples must be at most 100,000"),
        ("window_length", "100000000", "conditions.C1: window_length must be at most 1,000,000"),
        ("stroke_rad", "1e300", "conditions.C1: stroke_rad must be at most 1e+06"),
        ("settling_samples", "5000", "conditions.C1: settling_samples=5,000 is beyond the deadbeat"),
    ],
)
def test_simulate_refuses_absurd_conditions(tmp_path, capsys, key, value, words):
    cfg = _config(tmp_path, (rf"^{key} = .*$", f"{key} = {value}"))
    out = tmp_path / "run.csv"
    _cli_error(capsys, _simulate(cfg, out), out, words)


# --------------------------------------------------------------- 2. axis twin
@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"mode_freq_error": 1e300}, "mode_freq_error must be a relative error in (-1, 10]"),
        ({"mode_damping_error": 1e300}, "mode_damping_error must be a relative error"),
        ({"gain_error": 1e300}, "gain_error must be a relative error"),
        ({"gain_error": -1.0}, "gain_error must be a relative error"),
        ({"lag_hz": 1e300}, "lag_hz must be at most 1e+09"),
        ({"noise_rms": 1e300}, "noise_rms must be at most 1000"),
        ({"quantization": 1e300}, "quantization must be at most 1000"),
        ({"coulomb_friction": 1e300}, "coulomb_friction must be at most 1000"),
        ({"dt": 1e-300}, "dt must be a sample time"),
    ],
)
def test_axis_twin_deviations_are_bounded(kwargs, word):
    args = {"dt": DT, **kwargs}
    with pytest.raises(DDFFInputError, match=re.escape(word)):
        ddff.axis_twin(ddff.ModalPlant(), args.pop("dt"), hold_in_model=True, **args)
    if "mode_" not in word and "coulomb" not in word:  # the same checks for a transfer-function plant
        stage = ddff.TFPlant((2.0,), (1.0, 0.0, 0.0), dead_time_s=30e-6)
        args = {"dt": 50e-6, **kwargs}
        with pytest.raises(DDFFInputError, match=re.escape(word)):
            ddff.axis_twin(stage, args.pop("dt"), **args)
    twin = ddff.axis_twin(ddff.ModalPlant(), DT, gain_error=10.0, lag_hz=1e9, noise_rms=1e3)  # the bounds
    assert twin.params.amp_bandwidth_hz == 1e9


@pytest.mark.parametrize(("key", "value"), [("lag_hz", "1e300"), ("mode_freq_error", "1e300"), ("noise_rms", "1e300")])
def test_simulate_refuses_absurd_axis_twin(tmp_path, capsys, key, value):
    cfg = _config(tmp_path, (r'^model = "galvo"', 'model = "axis"'), append=f"{key} = {value}\n")
    out = tmp_path / "run.csv"
    _cli_error(capsys, _simulate(cfg, out), out, key)


# --------------------------------------------------------------- 3. galvo twin
@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"coulomb_friction_nm": 5e-5 * 1e300}, "coulomb_friction_nm = "),
        ({"viscous_friction_nms_per_rad": 2e-6 * 1e300}, "viscous_friction_nms_per_rad = "),
        ({"ksa_nm_per_v": 1e300}, "ksa_nm_per_v = "),
        ({"inertia_kgm2": 1e-300}, "over inertia_kgm2 = 1e-300"),
        ({"amp_bandwidth_hz": 1e300}, "amp_bandwidth_hz must be at most 1e+09"),
        ({"encoder_noise_rms_rad": 1e300}, "encoder_noise_rms_rad must be at most 1000"),
        ({"mirror_coefficients": (1e300, 0.5)}, "mirror_coefficients[0] must be at most 1e+12"),
        ({"modes": (ddff.Mode(2925.0, 0.01, 1e300),), "mirror_coefficients": (0.5,)}, "modes[0].coefficient"),
    ],
)
def test_twin_params_are_bounded(kwargs, word):
    with pytest.raises(DDFFInputError, match=re.escape(word)):
        ddff.GalvoTwin(ddff.TwinParams(**kwargs))


@pytest.mark.parametrize("dt", [1e-9, DT, 10.0])
def test_twin_samples_at_every_bound_at_once(dt):
    """Every bound at its extreme together: the sampled matrices stay finite (no overflow)."""
    from ddff.twin import TwinParams

    extreme = TwinParams(
        ksa_nm_per_v=1e2,
        inertia_kgm2=1e-18,  # K_sa / J = 1e20, the bound
        viscous_friction_nms_per_rad=1e2,
        coulomb_friction_nm=1e2,
        amp_bandwidth_hz=1e9,
        modes=(ddff.Mode(1e9, 1e3, 1e12), ddff.Mode(1e9, 0.0, -1e12)),
        mirror_coefficients=(1e12, -1e12),
        dead_time_s=0.0,
    )
    a, b, c, d = ddff.GalvoTwin(extreme, dt=dt).linear_ss()
    assert all(np.all(np.isfinite(m)) for m in (a, b, c, d))


def test_sweep_friction_scale_overflow_is_named(tmp_path, capsys):
    cfg = _config(tmp_path, (r"^friction_scale = .*$", "friction_scale = [1e300, 1e300]"))
    out = tmp_path / "study"
    _cli_error(
        capsys, ["sweep", "--config", str(cfg), "--draws", "1", "--out", str(out), "--workers", "1"], out, "friction"
    )


# --------------------------------------------------------------- 4. plant, feedback
def test_controller_overflow_names_the_pid():
    for kw, word in (
        ({"kp": 1e308}, "PID kp = 1e+308"),
        ({"integral_hz": 1e305}, "integral_hz = 1e+305"),
        ({"derivative_filter_hz": 1e-320}, "derivative_filter_hz = 1e-320"),
    ):
        pid = ddff.PID(
            **{"kp": 5000.0, "integral_hz": 100.0, "derivative_hz": 250.0, "derivative_filter_hz": 3e3, **kw}
        )
        with pytest.raises(DDFFInputError, match=re.escape(word) + ".*non-finite"):
            ddff.FeedbackDesign(pid=pid).discretize(DT)
    with pytest.raises(DDFFInputError, match="low-pass freq_hz = 1e-300"):
        ddff.feedback.lowpass_tf(ddff.feedback.LowPass(1e-300), DT)


def test_plant_extremes_are_named():
    with pytest.raises(DDFFInputError, match="dt must be a sample time in 1e-09..10 s"):
        ddff.ModalPlant().discretize(1e-300)
    with pytest.raises(DDFFInputError, match="dt must be a sample time"):
        ddff.TFPlant((1.0,), (1.0, 0.0, 0.0)).discretize(1e-300, method="zoh")
    with pytest.raises(
        DDFFInputError, match=r"plant mode 1 \(freq_hz = 2925.0, damping = 0.00677, coefficient = 1e\+300"
    ):
        ddff.ModalPlant(modes=(ddff.Mode(2925.0, 0.00677, 1e300),)).discretize(DT)
    with pytest.raises(DDFFInputError, match="ksa_nm_per_v = 3e"):
        ddff.ModalPlant(ksa_nm_per_v=3e300).discretize(DT)
    with pytest.raises(DDFFInputError, match="freq_hz must be at most 1e"):
        ddff.Mode(1e300, 0.01, 0.4)
    with pytest.raises(DDFFInputError, match="damping must be at most 1000"):
        ddff.Mode(2925.0, 1e300, 0.4)
    # a mode coefficient that swamps the rigid body: the deadbeat refuses a reference it
    # cannot make (it missed the stroke by 5e-5 silently at k = 1e12, by 4 % at 1e15)
    model = ddff.ModalPlant(modes=(ddff.Mode(2925.0, 0.00677, 1e12),)).discretize(DT)
    with pytest.raises(RankDeficientError, match="lost to rounding"):
        ddff.deadbeat_ff(model, 1e-3, 32)


@pytest.mark.parametrize(
    ("pattern", "new", "words"),
    [
        (r"^kp = 5000.0", "kp = 1e308", ("PID kp = 1e+308",)),
        (r"^coefficient = 0.4$", "coefficient = 1e300", ("plant mode 1", "coefficient = 1e+300")),
        (r"^damping = 6.77e-3$", "damping = 1e300", ("plant.modes[0]", "damping")),
    ],
)
def test_simulate_refuses_absurd_plant_and_controller(tmp_path, capsys, pattern, new, words):
    cfg = _config(tmp_path, (pattern, new))
    out = tmp_path / "run.csv"
    _cli_error(capsys, _simulate(cfg, out), out, *words)


# --------------------------------------------------------------- 5. save_run formats
@pytest.mark.parametrize("suffix", [".csv", ".npz", ".mat", ".NPZ"])
def test_save_run_writes_the_format_its_suffix_names(tmp_path, suffix):
    rng = np.random.default_rng(1)
    sig = {"r": rng.standard_normal(40), "y_mot": rng.standard_normal(40), "u": rng.standard_normal(40)}
    path = ddff.save_run(tmp_path / f"run{suffix}", sig, dt=DT, comment="source: test")
    run = ddff.load_run(path, dt=DT)
    assert all(np.array_equal(run[k], v) for k, v in sig.items())
    assert run.dt == pytest.approx(DT, rel=1e-12) and run.ignored == ()
    if suffix == ".csv":
        assert run.meta == {"source": "test"}


@pytest.mark.parametrize("name", ["run.txt", "run"])
def test_save_run_refuses_another_suffix(tmp_path, name):
    sig = {"r": np.ones(4), "y_mot": np.ones(4)}
    with pytest.raises(DataFileError, match="unknown format.*save_run writes .csv, .npz or .mat"):
        ddff.save_run(tmp_path / name, sig, dt=DT)
    assert not (tmp_path / name).exists()


def test_simulate_out_suffix(tmp_path, capsys):
    cfg = _config(tmp_path)
    out = tmp_path / "run.txt"
    _cli_error(capsys, _simulate(cfg, out), out, "unknown format '.txt'")
    assert main(_simulate(cfg, tmp_path / "run.npz")) == 0
    assert ddff.load_run(tmp_path / "run.npz", dt=DT).n_samples == 2125


# --------------------------------------------------------------- 6. y_mot not settled
@pytest.fixture(scope="module")
def c3_run(tmp_path_factory):
    """A C3 learning run of the default twin with a 40-sample tail (as ``ddff simulate --tail 40``)."""
    tmp = tmp_path_factory.mktemp("c3")
    cfg = tmp / "axis.toml"
    assert main(["init", str(cfg)]) == 0
    assert main(_simulate(cfg, tmp / "c3.csv", "C3", "--tail", "40")) == 0
    return ddff.load_run(tmp / "c3.csv", dt=DT)


def _check(run, n, window):
    from ddff.sanity import check_learning_runs

    check_learning_runs(run["r"][None, :n], run["y_mot"][None, :n], window)


def test_settled_runs_do_not_warn(c3_run):
    _check(c3_run, c3_run.n_samples, (36, 136))  # the autouse fixture turns a warning into an error
    _check(c3_run, 137, (36, 136))  # cut at M_ed: settled too


def test_a_record_cut_while_y_mot_rings_warns(c3_run):
    with pytest.warns(DataWarning, match="y_mot has not settled at the end of the record"):
        _check(c3_run, 41, (36, 40))  # 4 samples after r settles


def test_a_drift_after_the_move_warns(c3_run):
    r, y = c3_run["r"], c3_run["y_mot"].copy()
    y[137:] += np.linspace(0.0, 1e-3, y.size - 137)  # 1 mrad in 40 samples after the window
    run = ddff.MeasuredRun({"r": r, "y_mot": y}, DT)
    with pytest.warns(DataWarning, match="y_mot has not settled at the end of the record: its last 40 samples span"):
        _check(run, run.n_samples, (36, 136))
    # a slow drift, 1 mrad over 2000 samples (0.5 urad a sample): the tail's middle against its end
    r_long = np.r_[r, np.full(2000, r[-1])]
    y_long = np.r_[c3_run["y_mot"], c3_run["y_mot"][-1] + np.linspace(0.0, 1e-3, 2000)]
    run = ddff.MeasuredRun({"r": r_long, "y_mot": y_long}, DT)
    with pytest.warns(DataWarning, match="moved by .* from the middle of the record's tail after M_ed to its end"):
        _check(run, run.n_samples, (36, 136))


def test_a_steady_offset_is_no_motion(c3_run):
    """``y_mot = 0.98 r`` (a synthetic gain error) does not move at the end: no warning."""
    r = c3_run["r"]
    _check(ddff.MeasuredRun({"r": r, "y_mot": 0.98 * r}, DT), r.size, (36, 136))


def test_noise_is_not_motion(c3_run):
    r = c3_run["r"]
    noisy = c3_run["y_mot"] + np.random.default_rng(0).standard_normal(r.size) * 20e-6  # 1 % of the stroke
    _check(ddff.MeasuredRun({"r": r, "y_mot": noisy}, DT), r.size, (36, 136))


# --------------------------------------------------------------- 7. FA.json dt_s
@pytest.mark.parametrize("dt_s", [5e-324, 1e308, 1e-10, 11.0])
def test_fa_file_dt_s_range(tmp_path, capsys, dt_s):
    r = ddff.CONDITIONS["C1"].design_ff(MODEL).r
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        d = ddff.design_additive_ff(r, 0.98 * r, model=MODEL, controller=ddff.default_feedback(), window=(24, 124))
    fa = tmp_path / "fa.json"
    ddff.save_fa(d, fa)
    doc = json.loads(fa.read_text())
    doc["dt_s"] = dt_s
    fa.write_text(json.dumps(doc))
    with pytest.raises(FAFileError, match="field 'dt_s': expected a sample time in 1e-09..10 s"):
        ddff.load_fa(fa)
    out = tmp_path / "fa.h"
    _cli_error(capsys, ["export", str(fa), "--format", "c", "--out", str(out)], out, "dt_s")


# --------------------------------------------------------------- 8. identification
def test_identification_factors_and_dead_time_are_bounded():
    from ddff.frf import FRFData
    from ddff.identify import fit_modal

    f = np.arange(100.0, 10e3, 10.0)
    frf = FRFData(f, ddff.ModalPlant().freqresp(f))
    with pytest.raises(DDFFInputError, match=r"^known_lag_hz = 1e-300 Hz makes the known factor"):
        fit_modal(frf, known_lag_hz=1e-300)
    with pytest.raises(DDFFInputError, match=r"^dead_time_s must be at most 1 s"):
        fit_modal(frf, dead_time_s=1e300)
    with pytest.raises(DDFFInputError, match=r"^zoh_dt_s = 0.001 s makes the known factor"):
        ddff.identify.known_factors(f, zoh_dt_s=1e-3, known_lag_hz=None)
    res = fit_modal(frf, known_lag_hz=1e300, dead_time_s=29.49e-6)  # no lag, the true dead time: fine
    assert [round(m.freq_hz) for m in res.plant.modes] == [2925, 6053]


# --------------------------------------------------------------- 9. printed numbers
def test_format_si_uses_exponents_beyond_the_prefixes():
    from ddff.units import format_si

    assert format_si(-4.48e300, "rad") == "-4.48e+300 rad"
    assert format_si(2e-20, "m") == "2.00e-20 m"
    assert format_si(999.6e6, "rad") == "1.00e+09 rad"
    assert format_si(13.2e-6, "rad") == "13.2 µrad"
    with pytest.raises(DDFFInputError, match="digits must be at most 17"):
        format_si(1.0, "rad", digits=10**15)


def test_rms_of_huge_errors_is_finite():
    from ddff.metrics import window_rms

    assert window_rms([3e300, -4e300], (0, 1)) == pytest.approx(math.sqrt(12.5) * 1e300)
    assert window_rms([3e-300, -4e-300], (0, 1)) == pytest.approx(math.sqrt(12.5) * 1e-300)


def test_a_subnormal_quantization_step_is_refused():
    """The long fuzz profile's finding: [twin] quantization = 1e-320 made y / step infinite
    (an OverflowError in the per-sample quantizer, exit 3)."""
    import ddff
    from ddff.twin import quantize

    for call in (
        lambda: ddff.axis_twin(ddff.ModalPlant(), 20e-6, quantization=1e-320),
        lambda: ddff.TwinParams(encoder_resolution_rad=1e-320),
        lambda: quantize(1.0, 1e-320),
    ):
        with pytest.raises(ddff.DDFFInputError, match="must be 0 \\(off\\) or at least 1e-30"):
            call()
    assert quantize(0.3, 0.25) == 0.25 and quantize(0.3, 0.0) == 0.3
