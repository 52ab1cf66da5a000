"""Numbers no measurement has, found by an audit: each one clear error naming the
argument or flag (they were a ZeroDivisionError, an SVD that did not converge, numpy
overflow warnings, a MemoryError, a ComplexWarning)."""

import warnings

import numpy as np
import pytest

import ddff
from ddff.errors import DDFFInputError

MODEL = ddff.ModalPlant().discretize(20e-6)
R = ddff.CONDITIONS["C1"].design_ff(MODEL).r


def _design(**kw):
    return ddff.design_additive_ff(R, 0.98 * R, model=MODEL, controller=ddff.default_feedback(), window=(24, 124), **kw)


@pytest.mark.parametrize("rho0", [np.full(8, 1e-300), np.geomspace(1e-150, 1e-300, 8)])
@pytest.mark.parametrize("safe", [False, True])
def test_numerically_zero_rho0_is_named(rho0, safe):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(DDFFInputError, match="rho0: the prediction filter of these taps cannot be factored"):
            _design(rho0=rho0, **({"effort": 0.0} if safe else {}))


def test_signals_beyond_double_precision_squares_are_named():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(DDFFInputError, match=r"outputs\['y_mir'\] has values up to .* a unit or scaling error"):
            _design(outputs={"y_mir": 1e300 * R})
        with pytest.raises(DDFFInputError, match=r"^u has values up to 1e\+300"):
            _design(outputs={"y_mir": 0.98 * R}, u=np.full(R.size, 1e300))


def test_complex_signals_are_refused_not_cast():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(DDFFInputError, match="y_mot must be real numbers, got complex values"):
            ddff.design_additive_ff(
                R, (0.98 * R).astype(complex), model=MODEL, controller=ddff.default_feedback(), window=(24, 124)
            )
        with pytest.raises(DDFFInputError, match="y_mot must be real numbers"):
            ddff.design_additive_ff_batch(
                R[None],
                (0.98 * R)[None].astype(complex),
                model=MODEL,
                controller=ddff.default_feedback(),
                window=(24, 124),
            )


def test_measurement_and_simulation_sizes_are_bounded(tmp_path, capsys):
    """A line spacing, a period count or a tail that would need terabytes: refused naming
    the flag before anything is allocated or written."""
    from ddff.cli import main

    cfg = tmp_path / "axis.toml"
    assert main(["init", str(cfg)]) == 0
    cases = [
        (["measure-frf", "--out", str(tmp_path / "m"), "--resolution-hz", "1e-9"], "--resolution-hz"),
        (["measure-frf", "--out", str(tmp_path / "m"), "--periods", "100000000"], "--periods"),
        (
            [
                "simulate",
                "--config",
                str(cfg),
                "--condition",
                "C1",
                "--out",
                str(tmp_path / "x.csv"),
                "--tail",
                "1000000000",
            ],
            "--tail must be an integer in 0..",
        ),
    ]
    for argv, flag in cases:
        capsys.readouterr()
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert flag in err and err.count("\n") == 1, err
    assert not (tmp_path / "m").exists() and not (tmp_path / "x.csv").exists()


def test_absurd_taps_and_excitation_are_refused(tmp_path):
    """An FA.json tap of 1e200 (finite, but the run overflowed with a numpy warning and
    exit 0) and a multisine of 1e300 V RMS (four lines ending in a coherence error): each
    one clear error naming the field or the argument."""
    import json

    from ddff.errors import FAFileError
    from ddff.fafile import MAX_COEFFICIENT, load_fa, save_fa
    from ddff.frf import MAX_RMS_V, multisine

    d = ddff.design_additive_ff(R, 0.98 * R, model=MODEL, controller=ddff.default_feedback(), window=(24, 124))
    path = save_fa(d, tmp_path / "fa.json")
    doc = json.loads(path.read_text())
    doc["fir_taps"][0] = 1e200
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(FAFileError, match=r"field 'fir_taps\[0\]' = 1e\+200: beyond any designed F_a"):
        load_fa(tmp_path / "bad.json")
    assert MAX_COEFFICIENT >= 1e12 > np.max(np.abs(d.fir_coefficients))  # real taps are far below the bound
    with pytest.raises(DDFFInputError, match="rms_v must be at most"):
        multisine(20e-6, rms_v=10 * MAX_RMS_V)


def test_cli_design_names_the_data_file_of_an_unfit_run(tmp_path, capsys):
    """A run whose y_mot has the wrong sign: the data check's RunDataError, reported by the
    CLI naming --data and the file (it named neither for a single run)."""
    from ddff.cli import main
    from ddff.data import load_run, save_run
    from ddff.errors import RunDataError

    cfg = tmp_path / "axis.toml"
    assert main(["init", str(cfg)]) == 0
    assert main(["simulate", "--config", str(cfg), "--condition", "C1", "--out", str(tmp_path / "run.csv")]) == 0
    run = load_run(tmp_path / "run.csv")
    sig = {k: (-v if k == "y_mot" else v) for k, v in run.signals.items() if k != "t"}
    save_run(tmp_path / "neg.csv", sig, dt=run.dt)
    capsys.readouterr()
    argv = ["design", "--config", str(cfg), "--data", str(tmp_path / "neg.csv"), "--condition", "C1"]
    assert main([*argv, "--out", str(tmp_path / "fa.json")]) == 2
    err = capsys.readouterr().err
    assert f"--data {tmp_path / 'neg.csv'}: y_mot does not follow r" in err and err.count("\n") == 1
    assert issubclass(RunDataError, DDFFInputError) and not (tmp_path / "fa.json").exists()


def test_cli_design_refuses_a_run_in_another_unit(tmp_path, capsys):
    """Every position column in µrad (so y_mot still follows r, and without u_mff no
    structure check applies): r settles at 1e6 times the condition's stroke, refused naming
    --data, the factor and the unit (it was designed, with a misleading warning)."""
    from ddff.cli import main
    from ddff.data import load_run, save_run
    from ddff.runs import check_stroke

    cfg = tmp_path / "axis.toml"
    assert main(["init", str(cfg)]) == 0
    assert main(["simulate", "--config", str(cfg), "--condition", "C1", "--out", str(tmp_path / "run.csv")]) == 0
    run = load_run(tmp_path / "run.csv")
    sig = {k: v * 1e6 for k, v in run.signals.items() if k in ("r", "y_mot", "y_mir")}
    sig["u"] = run.signals["u"]
    save_run(tmp_path / "urad.csv", sig, dt=run.dt)
    capsys.readouterr()
    argv = ["design", "--config", str(cfg), "--data", str(tmp_path / "urad.csv"), "--condition", "C1"]
    assert main([*argv, "--out", str(tmp_path / "fa.json")]) == 2
    err = capsys.readouterr().err
    assert "r settles at" in err and "1e+06 times the condition's stroke" in err and err.count("\n") == 1
    check_stroke(run, 500e-6, 124)  # the run as simulated: at its stroke


@pytest.mark.parametrize(("factor", "hint"), [(-1.0, "the wrong sign"), (1e6, "a different unit")])
def test_mirror_with_the_wrong_sign_or_unit_is_refused(factor, hint):
    """y_mir in the cost is held to the same follows-r check as y_mot (it was not checked:
    a sign-flipped or µrad mirror column went into the design)."""
    from ddff.errors import RunDataError

    with pytest.raises(RunDataError, match=rf"^y_mir does not follow r: .*{hint}"):
        _design(outputs={"y_mir": factor * R})
    _design(outputs={"y_mir": 0.99 * R})  # a mirror that follows: designed


# ------------------------------------------------------------------ decisions at their thresholds
def _smooth(n=300, stroke=1e-3):
    """A raised-cosine move of ``stroke`` over 100 samples, then at rest."""
    k = np.arange(n)
    return stroke * 0.5 * (1.0 - np.cos(np.pi * np.minimum(k / 100.0, 1.0)))


def _check(r, y, window=(24, 250)):
    from ddff.errors import DataWarning
    from ddff.sanity import check_learning_runs

    with warnings.catch_warnings():
        warnings.simplefilter("error", DataWarning)
        check_learning_runs(np.atleast_2d(r), np.atleast_2d(y), window)


@pytest.mark.parametrize("rel", [-1e-15, 1e-15])
def test_learning_run_checks_at_their_thresholds(rel):
    """Each check of ddff.sanity judges a figure within round-off of its threshold as the
    threshold's case, on both sides (the data perturbed by 1e-15 relative): an r whose
    samples differ by a few ulps does not move; r(0) of exactly REST_TOL of the stroke is at
    rest; a level of exactly 0.5 or 2 times r follows it; r moving by exactly END_MOTION_TOL
    of the stroke over its last samples is not still moving. 1e-9 beyond, each turns."""
    from ddff.errors import DataWarning, RunDataError
    from ddff.sanity import END_MOTION_TOL, FOLLOW_RANGE, REST_TOL

    flat = np.full(300, 1e-3)
    flat[7] *= 1.0 + rel
    with pytest.raises(RunDataError, match=r"^r does not move \(every sample is 0\.001 to round-off"):
        _check(flat, flat)
    r = _smooth()
    for size, ok in ((1.0 + rel, True), (1.0 + 1e-9, False)):
        r0 = r.copy()
        r0[0] = REST_TOL * 1e-3 * size
        if ok:
            _check(r0, r0)
        else:
            with pytest.raises(RunDataError, match="does not start at rest"):
                _check(r0, r0)
    for level in FOLLOW_RANGE:
        _check(r, level * (1.0 + rel) * r)
        with pytest.raises(RunDataError, match="does not follow r"):
            _check(r, level * (1.0 + (1e-9 if level > 1 else -1e-9)) * r)
    for size, ok in ((1.0 + rel, True), (1.0 + 1e-9, False)):
        end = r.copy()
        end[-1] = 1e-3 * (1.0 - END_MOTION_TOL * size)
        if ok:
            _check(end, end)
        else:
            with pytest.raises(DataWarning, match="r still moves at the end"):
                _check(end, end)


def test_round_off_roughness_is_no_roughness():
    """An r exactly settled but for one-ulp steps (a computed reference) against an exactly
    smooth y_mot: both roughnesses are round-off, no "r rougher than y_mot" warning."""
    r = _smooth()
    y = r.copy()
    r[150::2] = np.nextafter(r[150::2], 1.0)  # one ulp up on every other sample
    _check(r, y)


@pytest.mark.parametrize("rel", [-1e-15, 1e-15])
def test_stroke_check_at_its_limits(rel):
    """``r(M_ed)`` of exactly 0.5 or 2 times the stroke is within the factor 2 (perturbed by
    1e-15 either way); 1e-9 beyond it is refused."""
    from ddff.data import MeasuredRun
    from ddff.errors import RunDataError
    from ddff.runs import check_stroke

    r = _smooth()
    run = MeasuredRun({"r": r, "y_mot": r}, 20e-6)
    for k in (0.5, 2.0):
        check_stroke(run, 1e-3 / (k * (1.0 + rel)), 250)
        with pytest.raises(RunDataError, match="times the condition's stroke"):
            check_stroke(run, 1e-3 / (k * (1.0 + (1e-9 if k > 1 else -1e-9))), 250)
