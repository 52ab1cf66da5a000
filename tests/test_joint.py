"""Joint and stroke-scheduled designs (``ddff.design_joint``).

References: an independent simulation of the linear twin with the designed F_a (the
prediction of every run must be exact), the single-run design (``design_additive_ff``,
another code path: blockwise QR of the paper's problem), and the decoupling identity of
a schedule with as many functions as strokes.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import ddff
from ddff import DDFFInputError, DesignLimits, LearningRun, design_additive_ff, design_joint
from ddff.loop import simulate_loop
from ddff.twin import GalvoTwin, TwinParams

MODEL = ddff.ModalPlant().discretize(20e-6)
CTRL = ddff.default_feedback()
TWIN = GalvoTwin(TwinParams().linear())


def _runs(rho0=None, twin=TWIN, tail=61):
    out = []
    for name in ("C1", "C2", "C3"):
        c = ddff.CONDITIONS[name]
        ff = c.design_ff(MODEL, horizon=c.window[1] + tail)
        fa = None if rho0 is None else ddff.fir_basis(7).tf(rho0, 20e-6)
        run = simulate_loop(twin, CTRL, u_mff=ff.u_mff, r=ff.r, r_prime=ff.r_prime, fa=fa, rng=0)
        out.append(
            (
                LearningRun(
                    ff.r,
                    run.y_mot,
                    c.window,
                    stroke_rad=c.stroke_rad,
                    y_mir=run.y_mir,
                    u=run.u,
                    fa_input=ff.r_prime,
                    rho0=rho0,
                ),
                ff,
                c,
            )
        )
    return out


RUNS = _runs()


@pytest.mark.parametrize("schedule", [None, ("1", "log"), ("1", "log", "log2")])
def test_every_runs_prediction_is_exact_on_the_linear_twin(schedule):
    """The stacked prediction of each run against the twin run with the designed F_a:
    1e-9 of the stroke (measured ~2e-11: the prediction filter's rounding times the taps)."""
    d = design_joint([r for r, _, _ in RUNS], model=MODEL, controller=CTRL, schedule=schedule)
    for k, (_, ff, c) in enumerate(RUNS):
        v = simulate_loop(TWIN, CTRL, u_mff=ff.u_mff, r=ff.r, r_prime=ff.r_prime, fa=d.tf(c.stroke_rad), rng=0)
        for name, meas in (("y_mot", v.y_mot), ("y_mir", v.y_mir), ("u", v.u)):
            scale = c.stroke_rad if name != "u" else np.max(np.abs(v.u))
            assert np.max(np.abs(d.predict_signal(k, name) - meas)) <= 1e-9 * scale, (k, name)


def test_prediction_is_exact_from_runs_made_with_rho0():
    """Learning runs made with an F_a active (rho0 != 0): each run's own prediction filter.

    That operator is non-minimum phase here (its inverse runs partly backwards from the
    record's end), so the records are long enough for the end effect to vanish (4,000
    samples after M_ed) and no PredictionAccuracyWarning may come."""
    first = design_joint([r for r, _, _ in RUNS], model=MODEL, controller=CTRL)
    runs = _runs(rho0=first.rho, tail=4000)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ddff.errors.PredictionAccuracyWarning)
        d = design_joint([r for r, _, _ in runs], model=MODEL, controller=CTRL, schedule=("1", "log"))
    for k, (_, ff, c) in enumerate(runs):
        v = simulate_loop(TWIN, CTRL, u_mff=ff.u_mff, r=ff.r, r_prime=ff.r_prime, fa=d.tf(c.stroke_rad), rng=0)
        assert np.max(np.abs(d.predict_signal(k) - v.y_mot)) <= 1e-9 * c.stroke_rad


def test_joint_design_of_copies_of_one_run_is_the_single_design():
    """K copies of one run: the same least squares (rows repeated). Against the single-run
    design's own solver, 1e-9 relative (cond ~1e6 times eps; measured 3e-11)."""
    run, _, c = RUNS[1]
    single = design_additive_ff(run.r, run.y_mot, model=MODEL, controller=CTRL, window=c.window)
    for k in (1, 3):
        d = design_joint([LearningRun(run.r, run.y_mot, c.window)] * k, model=MODEL, controller=CTRL)
        np.testing.assert_allclose(d.rho, single.rho, rtol=0, atol=1e-9 * np.max(np.abs(single.rho)))
        np.testing.assert_allclose(d.predict_signal(0)[: c.window[1] + 1], single.predict(), rtol=0, atol=1e-12)


def test_a_schedule_with_one_function_per_stroke_interpolates_the_single_designs():
    """J = K distinct strokes: the joint problem decouples, rho(s_k) is run k's own optimum
    (motor only, as the single design): 1e-8 relative (cond ~7e6)."""
    runs = [LearningRun(r.r, r.y_mot, r.window, stroke_rad=r.stroke_rad) for r, _, _ in RUNS]
    d = design_joint(runs, model=MODEL, controller=CTRL, schedule=("1", "log", "log2"))
    for run in runs:
        single = design_additive_ff(run.r, run.y_mot, model=MODEL, controller=CTRL, window=run.window)
        np.testing.assert_allclose(d.rho_at(run.stroke_rad), single.rho, rtol=0, atol=1e-8 * np.max(np.abs(single.rho)))


def test_the_schedule_keeps_fa_at_dc_zero_for_every_stroke():
    d = design_joint([r for r, _, _ in RUNS], model=MODEL, controller=CTRL, schedule=("1", "log", "log2"))
    size = np.max(np.abs(d.coefficients))
    for s in np.geomspace(1e-5, 1e-1, 200):
        rho = d.rho_at(s)
        assert abs(rho.sum()) <= 1e-14 * size * max(1.0, np.log(s / d.schedule.stroke_ref_rad) ** 2)
    assert np.all(np.abs(d.coefficients.sum(axis=1)) <= 1e-15 * size)


def test_the_safe_limits_hold_for_every_run():
    """u_aff limit and the band, on the noisy nonlinear twin's runs: each run's prediction
    keeps |u_aff| within the limit (to 1e-9 V) and the outputs in the (margin-reduced) band."""
    runs = _runs(twin=GalvoTwin())
    lim = DesignLimits(u_limit=12.0, u_aff_limit=1.0, band=13.2e-6)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ddff.errors.DDFFWarning)
        d = design_joint([r for r, _, _ in runs], model=MODEL, controller=CTRL, limits=lim, schedule=("1", "log"))
    assert d.feasible and d.active
    for k, (run, _ff, c) in enumerate(runs):
        u_aff = d.basis.tf(d.rho_at(c.stroke_rad), 20e-6).filter(run.fa_input)
        assert np.max(np.abs(u_aff)) <= 1.0 + 1e-9
        assert np.max(np.abs(d.predict_signal(k, "u"))) <= 12.0 + 1e-9
        m_st, m_ed = c.window
        for name in ("y_mot", "y_mir"):
            e = c.stroke_rad - d.predict_signal(k, name)[m_st : m_ed + 1]
            assert np.max(np.abs(e)) <= 13.2e-6 * (1 + 1e-9)


def test_bad_joint_inputs_name_the_run_or_argument():
    run = RUNS[0][0]
    with pytest.raises(DDFFInputError, match="non-empty sequence"):
        design_joint([], model=MODEL, controller=CTRL)
    with pytest.raises(DDFFInputError, match=r"needs runs of at least 2 distinct strokes, got 1"):
        design_joint([run, run], model=MODEL, controller=CTRL, schedule=("1", "log"))
    bad = LearningRun(run.r, run.y_mot[:-1], run.window)
    with pytest.raises(DDFFInputError, match=r"runs\[1\]: r and y_mot must have the same length"):
        design_joint([run, bad], model=MODEL, controller=CTRL)
    with pytest.raises(DDFFInputError, match="unknown function"):
        design_joint([r for r, _, _ in RUNS], model=MODEL, controller=CTRL, schedule=("1", "sqrt"))
    with pytest.raises(DDFFInputError, match=r"weights\['y_mot'\] must be a number >= 0"):
        design_joint([run], model=MODEL, controller=CTRL, weights={"motor": -1.0})
    d = design_joint([run], model=MODEL, controller=CTRL, schedule=None)
    with pytest.raises(DDFFInputError, match="run must be in 0..0"):
        d.predict_signal(1)
    ds = design_joint([r for r, _, _ in RUNS], model=MODEL, controller=CTRL, schedule=("1", "log"))
    with pytest.raises(DDFFInputError, match="no single rho"):
        _ = ds.rho


def test_bad_schedule_reference_and_runs_container():
    runs = [r for r, _, _ in RUNS]
    with pytest.raises(DDFFInputError, match="stroke_ref_rad"):
        design_joint(runs, model=MODEL, controller=CTRL, schedule=("1", "log"), stroke_ref_rad=-1.0)
    with pytest.raises(DDFFInputError, match="runs must be a non-empty sequence of ddff.LearningRun, got LearningRun"):
        design_joint(runs[0], model=MODEL, controller=CTRL)
