"""Real-machine path: config, data files, simulate -> design -> export round trip, errors."""

import json
import re
import shutil
import subprocess

import numpy as np
import pytest
import tomllib
from scipy.io import savemat

from ddff.cli import main
from ddff.config import TEMPLATE, ConfigError, load_config, parse_config
from ddff.data import load_run
from ddff.errors import DDFFInputError


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    d = tmp_path_factory.mktemp("axis")
    assert main(["init", str(d / "axis.toml")]) == 0
    assert main(["simulate", "--config", str(d / "axis.toml"), "--condition", "C3", "--out", str(d / "run0.csv")]) == 0
    args = ["design", "--config", str(d / "axis.toml"), "--data", str(d / "run0.csv"), "--condition", "C3"]
    assert main([*args, "--out", str(d / "fa.json")]) == 0
    return d


def test_template_is_the_paper_axis_and_round_trips(tmp_path):
    cfg = parse_config(tomllib.loads(TEMPLATE))
    assert cfg.dt == 20e-6 and cfg.plant.modes[0].coefficient == 0.40
    assert set(cfg.conditions) == {"C1", "C2", "C3"} and cfg.conditions["C3"].window == (36, 136)
    from ddff.config import config_to_toml

    again = parse_config(tomllib.loads(config_to_toml(cfg)))
    assert again.plant == cfg.plant and again.feedback == cfg.feedback and again.conditions == cfg.conditions


def test_template_is_generated_from_the_paper_module():
    """One home for the paper's numbers: the init template says what ddff.paper says."""
    from ddff import FeedbackDesign, ModalPlant, paper

    cfg = parse_config(tomllib.loads(TEMPLATE))
    assert cfg.dt == paper.SAMPLE_TIME_S and cfg.order == paper.FIR_ORDER
    assert cfg.plant == ModalPlant()
    assert tuple((m.freq_hz, m.damping, m.coefficient) for m in cfg.plant.modes) == paper.TABLE2_MODES
    assert cfg.feedback == FeedbackDesign()
    assert {k: getattr(cfg.feedback.pid, k) for k in paper.DEFAULT_PID} == dict(paper.DEFAULT_PID)
    assert cfg.feedback.prewarp_hz == paper.DEFAULT_PID_PREWARP_HZ
    assert {n: (c.stroke_rad, c.settling_samples) for n, c in cfg.conditions.items()} == dict(paper.CONDITIONS_TABLE1)
    assert all(c.window_length == paper.WINDOW_LENGTH_SAMPLES for c in cfg.conditions.values())


@pytest.mark.parametrize("name", ["galvo 'X'", 'stage "Y"', "back\\slash", "tab\there", "ü-axis"])
def test_config_to_toml_quotes_any_name(name):
    """Bug of 0.1: a name with ' or " gave invalid TOML (the writer swapped quotes by hand)."""
    import dataclasses

    from ddff.config import config_to_toml

    cfg = dataclasses.replace(parse_config(tomllib.loads(TEMPLATE)), name=name)
    again = parse_config(tomllib.loads(config_to_toml(cfg, header="a header\nwith 'quotes' and \"more\"")))
    assert again.name == name and again.plant == cfg.plant and again.twin_settings == cfg.twin_settings


def test_axis_config_builds_its_twin():
    from ddff import ConfigError, GalvoTwin

    text = TEMPLATE.replace("seed = 0", 'seed = 4\ncoulomb_friction_nm = 0.0\nu_limit_v = "off"')
    cfg = parse_config(tomllib.loads(text))
    twin = cfg.twin()
    assert isinstance(twin, GalvoTwin) and twin.dt == cfg.dt and cfg.twin_seed == 4
    assert twin.params.coulomb_friction_nm == 0.0 and twin.params.u_limit_v is None
    bad = parse_config(tomllib.loads(TEMPLATE.replace("seed = 0", "seed = 0\nfriction_substeps = 0")))
    with pytest.raises(ConfigError, match="twin.friction_substeps"):
        bad.twin()


@pytest.mark.parametrize(
    "edit, match",
    [
        (("dt_s = 20e-6", "dt_s = 20e-6\nspeed = 3"), "axis.speed: unknown key"),
        (("damping = 6.77e-3", 'damping = "low"'), r"plant.modes\[0\].damping: expected"),
        (("inertia_kgm2 = 1.62e-6", ""), "plant.inertia_kgm2: missing required value"),
        (('basis = "fir"', 'basis = "chebyshev"'), "design.basis"),
        (("settling_samples = 24", "settling_samples = 2.5"), "conditions.C1.settling_samples: expected int"),
        (("seed = 0", "seed = 0\nwarp_drive = 1.0"), "twin.warp_drive: unknown key"),
        (("dt_s = 20e-6", "dt_s = 1e-320"), r"axis.dt_s: 1e-320 s is outside"),  # found by the long fuzz profile
    ],
)
def test_config_errors_name_the_key(edit, match):
    text = TEMPLATE.replace(*edit, 1)
    with pytest.raises(ConfigError, match=match):
        parse_config(tomllib.loads(text))


def test_data_formats_agree(work, tmp_path):
    run = load_run(work / "run0.csv", dt=20e-6)
    assert {"r", "y_mot", "r_prime", "u_mff", "u", "y_mir", "t"} <= set(run.signals)
    np.savez(tmp_path / "run.npz", **{k: v for k, v in run.signals.items() if k != "t"})
    savemat(tmp_path / "run.mat", {k: v for k, v in run.signals.items()})
    for f in ("run.npz", "run.mat"):
        other = load_run(tmp_path / f, dt=20e-6)
        np.testing.assert_array_equal(other["y_mot"], run["y_mot"])


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda t: t.replace("y_mot", "y_motor", 1), "missing required column 'y_mot'"),
        (lambda t: _nan_line(t), "not finite"),
        (lambda t: "\n".join(t.splitlines()[:-1] + [t.splitlines()[-1] + ",1"]), "fields"),
    ],
)
def test_bad_data_files(work, tmp_path, mutate, match):
    text = (work / "run0.csv").read_text()
    bad = tmp_path / "bad.csv"
    bad.write_text(mutate(text))
    with pytest.raises(DDFFInputError, match=match):
        load_run(bad, dt=20e-6)


def _nan_line(text):
    lines = text.splitlines()
    header_at = next(i for i, ln in enumerate(lines) if not ln.startswith("#"))
    fields = lines[header_at + 5].split(",")
    fields[-1] = "nan"
    lines[header_at + 5] = ",".join(fields)
    return "\n".join(lines) + "\n"


def test_t_column_checked_against_config(work, tmp_path):
    with pytest.raises(DDFFInputError, match="sample time"):
        load_run(work / "run0.csv", dt=10e-6)


def test_design_json_contents(work):
    doc = json.loads((work / "fa.json").read_text())
    assert len(doc["rho"]) == 8 and doc["window"] == [36, 136]
    assert doc["predicted_rms_rad"] < doc["measured_rms_rad"]
    for key in ("predicted_settling_s", "condition_number", "peak_u_aff_v", "provenance"):
        assert doc[key] is not None
    assert abs(sum(doc["fir_taps"])) <= 1e-9 * max(abs(v) for v in doc["fir_taps"])


def test_simulated_run_with_fa_meets_the_prediction(work):
    assert (
        main(
            [
                "simulate",
                "--config",
                str(work / "axis.toml"),
                "--condition",
                "C3",
                "--fa",
                str(work / "fa.json"),
                "--out",
                str(work / "run1.csv"),
            ]
        )
        == 0
    )
    cfg = load_config(work / "axis.toml")
    cond = cfg.condition("C3")
    before = cond.evaluate(load_run(work / "run0.csv", dt=cfg.dt)["y_mot"])
    after = cond.evaluate(load_run(work / "run1.csv", dt=cfg.dt)["y_mot"])
    predicted = json.loads((work / "fa.json").read_text())["predicted_rms_rad"]
    assert after.rms_rad < 0.5 * before.rms_rad and after.meets_spec
    assert abs(after.rms_rad - predicted) < 0.2 * predicted  # twin nonlinearity: ~6 % measured in C3


@pytest.mark.parametrize("fmt", ["json", "csv", "c"])
def test_export(work, fmt):
    out = work / f"exported.{fmt if fmt != 'c' else 'h'}"  # not fa.json itself: export refuses to overwrite its input
    assert main(["export", str(work / "fa.json"), "--format", fmt, "--out", str(out)]) == 0
    text = out.read_text()
    taps = json.loads((work / "fa.json").read_text())["fir_taps"]
    if fmt == "c":
        assert "DDFF_FA_N 7" in text and "DDFF_FA_TS_S 2e-05" in text and "run0.csv" in text
        assert repr(taps[0]) in text
    elif fmt == "csv":
        assert text.splitlines()[1] == "k,fir_tap_v_per_rad,rho"


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_c_header_compiles_and_taps_are_exact(work, tmp_path):
    header = work / "fa.h"
    assert main(["export", str(work / "fa.json"), "--format", "c", "--out", str(header)]) == 0
    src = tmp_path / "use.c"
    src.write_text(
        f'#include "{header}"\n#include <stdio.h>\nint main(void){{for(int k=0;k<DDFF_FA_NTAPS;k++)'
        'printf("%.17g %.17g\\n", ddff_fa_taps_f64[k], (double)ddff_fa_taps_f32[k]);return 0;}\n'
    )
    subprocess.run(
        [
            "cc",
            "-c",
            "-Wall",
            "-Werror",
            "-Wno-unused-const-variable",
            "-x",
            "c",
            str(header),
            "-o",
            str(tmp_path / "h.o"),
        ],
        check=True,
    )
    subprocess.run(["cc", "-Wall", "-o", str(tmp_path / "use"), str(src)], check=True)
    out = subprocess.run([str(tmp_path / "use")], capture_output=True, text=True, check=True).stdout.split()
    taps = json.loads((work / "fa.json").read_text())["fir_taps"]
    np.testing.assert_array_equal(np.array(out[0::2], float), taps)  # doubles are bit-exact
    np.testing.assert_array_equal(np.array(out[1::2], float), np.float32(taps).astype(float))


def _run_cli(args, capsys):
    code = main(args)
    err = capsys.readouterr().err.strip().splitlines()
    return code, err


@pytest.mark.parametrize(
    "args, match",
    [
        (
            [
                "design",
                "--config",
                "{d}/axis.toml",
                "--data",
                "{d}/missing.csv",
                "--condition",
                "C3",
                "--out",
                "{d}/o.json",
            ],
            "not found",
        ),
        (
            ["design", "--config", "{d}/nope.toml", "--data", "{d}/run0.csv", "--out", "{d}/o.json"],
            "not found",
        ),
        (
            [
                "design",
                "--config",
                "{d}/axis.toml",
                "--data",
                "{d}/run0.csv",
                "--window",
                "36:9999",
                "--out",
                "{d}/o.json",
            ],
            "outside the data",
        ),
        (
            [
                "design",
                "--config",
                "{d}/axis.toml",
                "--data",
                "{d}/run0.csv",
                "--condition",
                "C3",
                "--out",
                "/nonexistent/dir/o.json",
            ],
            "--out",
        ),
        (["simulate", "--config", "{d}/axis.toml", "--condition", "C9", "--out", "{d}/o.csv"], "C9"),
        (["export", "{d}/run0.csv", "--format", "c", "--out", "{d}/o.h"], "FA file"),
    ],
)
def test_bad_input_one_line_no_output(work, capsys, args, match):
    args = [a.format(d=work) for a in args]
    code, err = _run_cli(args, capsys)
    assert code != 0 and len(err) == 1 and match in err[0] and "Traceback" not in err[0]
    assert not (work / "o.json").exists() and not (work / "o.csv").exists() and not (work / "o.h").exists()
    assert not list(work.glob(".*.tmp"))


@pytest.mark.parametrize("cond", ["C1", "C2", "C3"])
def test_iteration_with_rho0_lowers_or_keeps_rms(work, capsys, cond):
    """On the default nonlinear twin, a second (guarded) design from the
    run made with F_a(rho0) lowers or keeps the window RMS in each of C1-C3: it steps only as
    far as the last prediction's miss allows (here: not at all, friction and noise dominate),
    and the next run differs from the last by its noise only (2 % of the RMS)."""
    cfg = str(work / "axis.toml")
    w = lambda name: str(work / name)  # noqa: E731
    assert main(["simulate", "--config", cfg, "--condition", cond, "--out", w(f"{cond}r0.csv")]) == 0
    assert (
        main(
            ["design", "--config", cfg, "--data", w(f"{cond}r0.csv"), "--condition", cond, "--out", w(f"{cond}f0.json")]
        )
        == 0
    )
    assert (
        main(
            ["simulate", "--config", cfg, "--condition", cond, "--fa", w(f"{cond}f0.json"), "--out", w(f"{cond}r1.csv")]
        )
        == 0
    )
    capsys.readouterr()
    assert (
        main(
            [
                "design",
                "--config",
                cfg,
                "--data",
                w(f"{cond}r1.csv"),
                "--condition",
                cond,
                "--rho0",
                w(f"{cond}f0.json"),
                "--out",
                w(f"{cond}f1.json"),
            ]
        )
        == 0
    )
    said = capsys.readouterr()
    assert "iteration" in said.out
    assert (
        main(
            ["simulate", "--config", cfg, "--condition", cond, "--fa", w(f"{cond}f1.json"), "--out", w(f"{cond}r2.csv")]
        )
        == 0
    )
    c = load_config(cfg).condition(cond)
    runs = (f"{cond}r0.csv", f"{cond}r1.csv", f"{cond}r2.csv")
    rms = [c.evaluate(load_run(w(f), dt=20e-6)["y_mot"]).rms_rad for f in runs]
    assert rms[2] <= 1.02 * rms[1] and rms[1] < 0.5 * rms[0]


SIM = ["simulate", "--config", "{w}/axis.toml", "--condition", "C1"]
DESIGN = ["design", "--config", "{w}/axis.toml", "--data", "{w}/run0.csv"]


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["measure-frf", "--out", "{d}/m", "--periods", "1"], "--periods"),
        (["measure-frf", "--out", "{d}/m", "--rms-v", "-1"], "--rms-v"),
        (["measure-frf", "--out", "{d}/m", "--f-max-hz", "40000"], "--f-max-hz"),
        ([*SIM, "--out", "{d}/r.csv", "--tail", "-5"], "--tail"),
        ([*DESIGN, "--window", "30:32", "--out", "{d}/f"], "--window"),
        ([*DESIGN, "--condition", "C3", "--order", "0", "--out", "{d}/f"], "--order"),
        (["design", "--config", "{w}/axis.toml", "--data", "{d}/none.csv", "--out", "{d}/f"], "--data"),
        (["design", "--config", "{d}/none.toml", "--data", "{w}/run0.csv", "--out", "{d}/f"], "--config"),
        ([*DESIGN, "--condition", "C3", "--rho0", "{w}/axis.toml", "--out", "{d}/f"], "--rho0"),
        ([*SIM, "--fa", "{w}/run0.csv", "--out", "{d}/r.csv"], "--fa"),
        (["reproduce", "--order", "0", "--out", "{d}/o"], "--order"),
    ],
)
def test_cli_errors_name_the_flag_typed(work, tmp_path, capsys, argv, flag):
    """Every error a user causes from the CLI is one line naming the flag."""
    args = [a.format(d=tmp_path, w=work) for a in argv]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and flag in err[0], err
    assert not (tmp_path / "f").exists()


def test_an_error_is_one_line_whatever_the_user_typed(tmp_path, capsys):
    """Found by the long fuzz profile: a flag value with a line-breaking control character
    (\\x1e, \\u2028, a newline) split the error over two lines."""
    typed = "a\x1eb\nc\u2028d"
    assert main(["simulate", "--config", typed, "--condition", "C1", "--out", str(tmp_path / "r.csv")]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and err.startswith("ddff simulate: error: --config ")


@pytest.mark.parametrize("flag", ["--out", "--config"])
def test_a_nul_in_a_path_is_one_line(work, tmp_path, capsys, flag):
    """Found by the long fuzz profile: a NUL character in a path raised ValueError."""
    argv = {"--config": str(work / "axis.toml"), "--out": str(tmp_path / "r.csv")}
    argv[flag] = "x\x00y"
    assert main(["simulate", "--condition", "C1", *(a for kv in argv.items() for a in kv)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "NUL" in err[0] and flag in err[0]


def test_a_mode_at_a_denormal_frequency_does_not_divide_by_zero():
    """Found by the long fuzz profile: freq_hz = 1e-320 made tan(w dt / 2) underflow to 0."""
    from ddff import ModalPlant, Mode

    d = ModalPlant(modes=(Mode(1e-320, 0.01, 0.1),)).discretize(20e-6)
    assert np.all(np.isfinite(d.delay_free.den))


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda s: {**s, "r_prime": s["r"]}, "r_prime does not follow .* looks like r itself"),
        (lambda s: {**s, "u_mff": 1.05 * s["u_mff"]}, "u_mff does not follow the declared structure"),
    ],
)
def test_design_verifies_the_logged_commands_against_the_structure(work, tmp_path, capsys, change, match):
    """F_a fed by r instead of r', or a u_mff that r was not made from."""
    from ddff.data import save_run

    run = load_run(work / "run0.csv", dt=20e-6)
    bad = tmp_path / "bad.csv"
    save_run(bad, change({k: v for k, v in run.signals.items() if k != "t"}), dt=run.dt)
    argv = ["design", "--config", str(work / "axis.toml"), "--data", str(bad), "--condition", "C3"]
    assert main([*argv, "--out", str(tmp_path / "fa.json")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and re.search(match, err[0]) and not (tmp_path / "fa.json").exists()
    f32 = tmp_path / "f32.csv"  # logged in float32: accepted
    save_run(f32, {k: v.astype(np.float32).astype(float) for k, v in run.signals.items() if k != "t"}, dt=run.dt)
    assert (
        main(
            [
                "design",
                "--config",
                str(work / "axis.toml"),
                "--data",
                str(f32),
                "--condition",
                "C3",
                "--out",
                str(tmp_path / "ok.json"),
            ]
        )
        == 0
    )


def test_validate_compares_prediction_and_measurement(work, tmp_path, capsys):
    """ddff validate on the twin: a run with F_a confirms the prediction
    (measured within 11 % of the predicted window RMS, gap ~1 urad against a 13.2 urad
    band); the learning run itself (no F_a) does not."""
    cfg, fa = str(work / "axis.toml"), str(work / "fa.json")
    sim = ["simulate", "--config", cfg, "--condition", "C3", "--fa", fa, "--tail", "50"]
    assert main([*sim, "--out", str(tmp_path / "with_fa.csv")]) == 0
    capsys.readouterr()
    png = tmp_path / "val.png"
    assert (
        main(["validate", "--config", cfg, "--fa", fa, "--data", str(tmp_path / "with_fa.csv"), "--png", str(png)]) == 0
    )
    out = capsys.readouterr().out
    assert "the prediction holds" in out and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["validate", "--config", cfg, "--fa", fa, "--data", str(work / "run0.csv")]) == 0
    assert "does NOT hold" in capsys.readouterr().out
    assert main(["validate", "--config", cfg, "--fa", fa, "--data", str(work / "run0.csv"), "--png", fa]) == 2
    assert "--png" in capsys.readouterr().err  # never over an input


def _linear_c1_design():
    """C1 designed from a run of the linear, noise-free twin: controller, twin, the model FF,
    the design and its FA file."""
    import ddff
    from ddff.fafile import FAFile, fa_document

    model, c = ddff.ModalPlant().discretize(20e-6), ddff.default_feedback()
    twin = ddff.GalvoTwin(ddff.TwinParams().linear())
    ff = ddff.CONDITIONS["C1"].design_ff(model, horizon=200)
    run0 = ddff.simulate_loop(twin, c, u_mff=ff.u_mff, r=ff.r)
    d = ddff.design_additive_ff(ff.r, run0.y_mot, model=model, controller=c, window=(24, 124))
    return c, twin, ff, d, FAFile(fa_document(d, stroke_rad=0.5e-3, r_prime=ff.r_prime))


def test_validate_run_is_exact_on_a_linear_plant():
    """The library: on a linear, noise-free twin the validation run is what was predicted."""
    import ddff
    from ddff.validation import validate_run

    c, twin, ff, d, fa = _linear_c1_design()
    run1 = ddff.simulate_loop(twin, c, u_mff=ff.u_mff, r=ff.r, r_prime=ff.r_prime, fa=d.tf())
    v = validate_run(fa, run1.y_mot)
    assert v.holds and v.max_gap_rad < 1e-9 * 0.5e-3  # measured ~1e-14 of the stroke: rounding
    assert v.measured_rms_rad == pytest.approx(v.predicted_rms_rad, rel=1e-6)
    # a gap of round-off prints as the bound, whatever its last digits; a real gap as its figure
    gap_line = "  max |y_hat - y_mot| < 1e-9 x stroke (500 frad, round-off: the prediction is exact) over t = 0..M_ed"
    assert v.exact_to_roundoff and gap_line in v.summary().splitlines()
    noisy = validate_run(fa, run1.y_mot + 2e-9 * np.sin(np.arange(run1.y_mot.size)))
    assert not noisy.exact_to_roundoff
    assert "max |y_hat - y_mot| 2.00 nrad over" in noisy.summary()


@pytest.mark.parametrize("rel", [-1e-15, 1e-15])
def test_validate_run_verdict_at_its_limits(rel):
    """"The prediction holds" at its limits, on both sides to round-off (the run perturbed
    by 1e-15): a measured RMS exactly 1.25 times the predicted one agrees, a gap exactly
    the band is inside it; 1e-9 beyond, each fails."""
    from ddff.validation import AGREEMENT_RTOL, validate_run

    fa = _linear_c1_design()[-1]
    pred = np.asarray(fa.doc["predicted_error_rad"])
    stroke = fa.doc["stroke_rad"]
    for k, ok in ((1.0 + AGREEMENT_RTOL, True), ((1.0 + AGREEMENT_RTOL) * (1 + 1e-9), False)):
        y = stroke - k * pred  # the measured error is k times the predicted
        assert validate_run(fa, y * (1 + rel), band_rad=1.0).holds is ok
    p_rms = float(np.sqrt(np.mean(pred[24:125] ** 2)))
    band = 1e-3 * p_rms  # a spike of the band leaves the RMS within 1e-6 of the prediction
    for size, ok in ((1.0, True), (1 + 1e-9, False)):
        y = stroke - pred
        y[60] -= band * size  # the gap is the band at one sample
        assert validate_run(fa, y * (1 + rel), band_rad=band).holds is ok


def test_axis_unit_and_band_are_read_and_shown(tmp_path, capsys):
    """[axis] unit and band: a stage in metres prints nm/µm, the
    band drives the settling verdict; both round-trip through config_to_toml."""
    from ddff.config import config_to_toml

    text = TEMPLATE.replace('# unit = "rad"', 'unit = "m"').replace("# band = 13.2e-6", "band = 2e-6")
    cfg = parse_config(tomllib.loads(text))
    assert (cfg.unit, cfg.band) == ("m", 2e-6)
    again = parse_config(tomllib.loads(config_to_toml(cfg)))
    assert (again.unit, again.band) == ("m", 2e-6)
    (tmp_path / "stage.toml").write_text(text)
    argv = ["simulate", "--config", str(tmp_path / "stage.toml"), "--condition", "C1", "--tail", "10"]
    assert main([*argv, "--out", str(tmp_path / "r.csv")]) == 0
    out = capsys.readouterr().out
    assert "µm" in out and "+-2.00 µm" in out and "rad" not in out.split("samples")[1]
    with pytest.raises(ConfigError, match="axis.band"):
        parse_config(tomllib.loads(TEMPLATE.replace("# band = 13.2e-6", "band = -1.0")))


def test_feedback_as_sos_or_tf_coefficients(tmp_path):
    """Any controller as SOS or z^-1 coefficients in the config."""
    from ddff.config import config_to_toml

    base = parse_config(tomllib.loads(TEMPLATE))
    c = base.controller()
    pid, n1, n2 = base.feedback.blocks(base.dt)
    sos = [
        [float(v) for v in np.r_[b.num, np.zeros(3 - b.num.size), b.den, np.zeros(3 - b.den.size)]]
        for b in (pid, n1, n2)
    ]
    start, end = TEMPLATE.index("[feedback]"), TEMPLATE.index("[design]")
    for block in (
        f'[feedback]\nform = "sos"\nsos = {sos!r}\n\n',
        f'[feedback]\nform = "tf"\nnum = {c.num.tolist()!r}\nden = {c.den.tolist()!r}\n\n',
    ):
        cfg = parse_config(tomllib.loads(TEMPLATE[:start] + block + TEMPLATE[end:]))
        got = cfg.controller()
        np.testing.assert_allclose(got.freqresp([10.0, 1e3, 5e3]), c.freqresp([10.0, 1e3, 5e3]), rtol=1e-9)
        again = parse_config(tomllib.loads(config_to_toml(cfg)))
        np.testing.assert_array_equal(again.controller().num, got.num)
    bad = TEMPLATE[:start] + '[feedback]\nform = "sos"\nsos = [[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]]\n\n' + TEMPLATE[end:]
    with pytest.raises(ConfigError, match=r"feedback.sos\[0\]"):
        parse_config(tomllib.loads(bad))
    mixed = TEMPLATE.replace("[feedback]", '[feedback]\nform = "tf"\nnum = [1.0]\nden = [1.0]', 1)
    with pytest.raises(ConfigError, match="only with feedback.form = 'pid\\+notch'"):
        parse_config(tomllib.loads(mixed))


def test_filters_structure_from_the_config_designs_exactly(tmp_path, capsys):
    """[feedforward] structure = "filters": a motion profile with an
    acceleration feedforward, F_a fed by the profile; the run is simulated on an LTI plant
    (ddff.simulate_loop with the model as plant), designed by the CLI, and the FA.json's
    prediction is checked against a run with F_a applied to the profile."""
    from ddff import ModalPlant, simulate_loop
    from ddff.data import save_run
    from ddff.fafile import load_fa

    ts, k = 20e-6, 1.0 / ModalPlant().gain
    d2 = [1.0 / ts**2, -2.0 / ts**2, 1.0 / ts**2]
    block = (
        '[feedforward]\nstructure = "filters"\n[feedforward.reference]\nnum = [1.0]\nden = [1.0]\n'
        f"[feedforward.feedforward]\nnum = {[k * v for v in d2]!r}\nden = [1.0]\n"
        "[feedforward.fa_input]\nnum = [1.0]\nden = [1.0]\n\n"
    )
    # the paper's design: exactness of the structure is the point (the safe one adds limits)
    text = TEMPLATE.replace("[twin]", block + "[twin]", 1).replace('method = "safe"', 'method = "paper"')
    cfg_path = tmp_path / "stage.toml"
    cfg_path.write_text(text)
    cfg = parse_config(tomllib.loads(text))
    structure = cfg.structure()
    tau = np.clip(np.arange(300) / 24.0, 0.0, 1.0)
    x = 0.5e-3 * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
    sig = structure.signals(x)
    plant, c = cfg.model().full, cfg.controller()  # the model as the "true" LTI plant
    run0 = simulate_loop(plant, c, u_mff=sig["u_ff"], r=sig["r"])
    save_run(tmp_path / "run0.csv", {"r": sig["r"], "y_mot": run0.y_mot}, dt=ts)
    argv = ["design", "--config", str(cfg_path), "--data", str(tmp_path / "run0.csv"), "--condition", "C1"]
    assert main([*argv, "--out", str(tmp_path / "fa.json")]) == 0
    fa = load_fa(tmp_path / "fa.json")
    run1 = simulate_loop(plant, c, u_mff=sig["u_ff"] + fa.tf().filter(sig["fa_input"]), r=sig["r"])
    predicted = 0.5e-3 - np.asarray(fa.doc["predicted_error_rad"])
    assert np.max(np.abs(predicted - run1.y_mot[: predicted.size])) < 1e-9 * 0.5e-3
    # ddff simulate drives the structure with the minimum-jerk x of the condition and logs it
    assert main(["simulate", "--config", str(cfg_path), "--condition", "C1", "--out", str(tmp_path / "s.csv")]) == 0
    from ddff.data import load_run
    from ddff.structure import point_to_point

    logged = load_run(tmp_path / "s.csv", dt=ts)
    x_ref = point_to_point(0.5e-3, 24, logged.n_samples)
    assert np.max(np.abs(logged["x"] - x_ref)) < 1e-15  # repr floats: the CSV round-trips exactly
    assert np.max(np.abs(logged["u_ff"] - structure.tf("feedforward").filter(x_ref))) < 1e-12 * k / ts**2
    # a logged F_a input that is not the declared one (the acceleration instead of x) is refused
    save_run(
        tmp_path / "bad.csv",
        {"r": logged["r"], "y_mot": logged["y_mot"], "fa_input": logged["u_ff"] / k},
        dt=ts,
    )
    capsys.readouterr()
    bad = ["design", "--config", str(cfg_path), "--data", str(tmp_path / "bad.csv"), "--condition", "C1"]
    assert main([*bad, "--out", str(tmp_path / "bad.json")]) == 2
    err = capsys.readouterr().err
    assert "fa_input does not follow the declared structure" in err and "--data" in err
    assert not (tmp_path / "bad.json").exists()


def test_several_runs_of_one_move_are_averaged(work, capsys):
    """--data repeated averages runs made with the same F_a (here: two noise seeds);
    a run made with another F_a is refused with the difference against the noise."""
    cfg = str(work / "axis.toml")
    w = lambda name: str(work / name)  # noqa: E731
    other = work / "seed5.toml"
    other.write_text((work / "axis.toml").read_text().replace("seed = 0", "seed = 5"))
    assert main(["simulate", "--config", cfg, "--condition", "C1", "--out", w("a0.csv")]) == 0
    assert main(["simulate", "--config", str(other), "--condition", "C1", "--out", w("b0.csv")]) == 0
    argv = ["design", "--config", cfg, "--condition", "C1", "--data", w("a0.csv"), "--data", w("b0.csv")]
    assert main([*argv, "--out", w("fa.json")]) == 0
    from ddff.fafile import load_fa

    doc = load_fa(w("fa.json")).doc
    assert len(doc["provenance"]["data_sha256"].split()) == 2
    assert main(["simulate", "--config", cfg, "--condition", "C1", "--fa", w("fa.json"), "--out", w("a1.csv")]) == 0
    capsys.readouterr()
    bad = ["design", "--config", cfg, "--condition", "C1", "--data", w("a0.csv"), "--data", w("a1.csv")]
    assert main([*bad, "--out", w("bad.json")]) == 2
    err = capsys.readouterr().err
    assert "runs averaged must be made with the same F_a" in err and "\n" not in err.strip()
    assert not (work / "bad.json").exists()
