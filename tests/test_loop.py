"""2-DoF loop of Fig. 3: both engines against python-control, the e_mot = 0 identity, errors."""

from __future__ import annotations

import dataclasses
import warnings

import control
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from ddff import DDFFInputError, DiscreteTF, ModalPlant, SampleTimeError, UnstableLoopError
from ddff.feedback import default_feedback
from ddff.loop import LoopRun, closed_loop_ss, simulate_loop
from ddff.twin import GalvoTwin, TwinParams

DT = 20e-6
N = 800
MODEL = ModalPlant().discretize(DT)
C = default_feedback(DT)
FA = DiscreteTF([2e-4, -5e-4, 1e-4, 3e-4, -1e-4, 0.0, -0.5e-4, -0.5e-4], [1.0], DT)  # sum = 0


def s_curve(n_move: int = 28, stroke_rad: float = 1e-3) -> np.ndarray:
    """u_mff of a finite move: acceleration A sin(2 pi t / T), zero mean, ends at rest."""
    t = np.arange(n_move) * DT
    tm = n_move * DT
    u = np.zeros(N)
    u[:n_move] = 2 * np.pi * stroke_rad / tm**2 * np.sin(2 * np.pi * t / tm) / ModalPlant().gain
    return u


U_MFF = s_curve()
R = MODEL.full.filter(U_MFF)  # r = P~ u_mff
R_PRIME = MODEL.delay_free.filter(U_MFF)  # r' = P~' u_mff


def control_reference(plant_sys, outputs):
    """The Fig. 3 interconnection built and simulated by python-control."""
    cc = control.tf(*_tf_pos(C), DT, inputs="e", outputs="uc")
    fa = control.tf(*_tf_pos(FA), DT, inputs="rp", outputs="uaff")
    sum_u = control.summing_junction(inputs=["uc", "uaff", "umff"], output="u")
    err = control.summing_junction(inputs=["r", "-y_mot"], output="e")
    sys = control.interconnect(
        [plant_sys, cc, fa, sum_u, err], inputs=["r", "rp", "umff"], outputs=outputs + ["u", "uaff", "e"]
    )
    t = np.arange(N) * DT
    return control.forced_response(sys, t, np.vstack([R, R_PRIME, U_MFF])).outputs


def _tf_pos(tf: DiscreteTF):
    c = tf.to_control()
    return c.num[0][0], c.den[0][0]


@pytest.mark.parametrize("engine", ["lti", "sample"])
def test_linear_twin_matches_python_control(engine):
    """Every nonlinear effect off: both engines equal forced_response of the same
    interconnection. The two are different realisations (canonical controller form vs
    control's tf2ss; DF2T floats in the sample engine) of the same 14-state loop, so
    rounding differs: measured 2.1e-13 of max |y| (u, lti engine), 1.4e-13 (sample)."""
    twin = GalvoTwin(TwinParams().linear())
    ref = control_reference(twin.to_control(), ["y_mot", "y_mir"])
    run = simulate_loop(twin, C, u_mff=U_MFF, r=R, r_prime=R_PRIME, fa=FA, engine=engine)
    assert run.engine == engine
    scale = np.max(np.abs(ref[0]))
    for i, name in enumerate(["y_mot", "y_mir", "u", "u_aff", "e_mot"]):
        s = scale if name in ("y_mot", "y_mir", "e_mot") else np.max(np.abs(ref[i]))
        np.testing.assert_allclose(getattr(run, name), ref[i], rtol=0, atol=2e-12 * s, err_msg=name)


def test_linear_tf_plant_matches_python_control_and_accepts_control_objects():
    p_true = GalvoTwin(TwinParams().linear()).tf("y_mot")  # any LTI "true" plant
    ref = control_reference(control.tf(*_tf_pos(p_true), DT, inputs="u", outputs="y_mot"), ["y_mot"])
    run = simulate_loop(p_true.to_control(), C.to_control(), u_mff=U_MFF, r=R, r_prime=R_PRIME, fa=FA.to_control())
    assert run.y_mir is None and run.engine == "lti" and run.friction_events == 0
    # the ss2tf plant's companion form rounds more than the twin's own matrices:
    # measured 7.5e-12 (y_mot) and 1.2e-11 (u) of the peak
    np.testing.assert_allclose(run.y_mot, ref[0], rtol=0, atol=1e-10 * np.max(np.abs(ref[0])))
    np.testing.assert_allclose(run.u, ref[1], rtol=0, atol=1e-10 * np.max(np.abs(ref[1])))


def test_no_model_error_means_no_tracking_error():
    """If the true plant is the design model, y_mot = P~ u_mff = r exactly (Sect. II-D)."""
    run = simulate_loop(MODEL, C, u_mff=U_MFF, r=R)
    # rounding of two realisations of P~ (lfilter for r, the loop's state space): measured
    # 8.2e-12 of max |r| and 7.5e-12 of max |u_mff|
    assert np.max(np.abs(run.e_mot)) < 1e-10 * np.max(np.abs(R))
    np.testing.assert_allclose(run.u, U_MFF, rtol=0, atol=1e-10 * np.max(np.abs(U_MFF)))


def test_mirror_for_an_lti_plant():
    mirror = MODEL.delay_free  # any LTI u -> y_mir; exact double pole at z = 1 for filter()
    run = simulate_loop(MODEL.full, C, u_mff=U_MFF, r=R, mirror=mirror)
    # both sides run an open-loop double integrator (canonical form vs lfilter) for 800
    # samples; their rounding differs by ~1.5e-9 of the peak (measured), hence 1e-8
    np.testing.assert_allclose(run.y_mir, mirror.filter(run.u), rtol=0, atol=1e-8 * np.max(np.abs(run.y_mir)))


def test_engines_agree_on_a_linear_twin_with_noise():
    twin = GalvoTwin(TwinParams().linear(noise=True))
    a = simulate_loop(twin, C, u_mff=U_MFF, r=R, rng=5, engine="lti")
    b = simulate_loop(twin, C, u_mff=U_MFF, r=R, rng=5, engine="sample")
    # 800 samples estimate the 0.1 urad RMS to 2.5 % (one standard error); measured -1.3 %
    assert np.std(a.y_mot - a.y_mot_true) == pytest.approx(twin.params.encoder_noise_rms_rad, rel=0.1)
    for name in ("y_mot", "y_mot_true", "y_mir", "u"):
        ref = getattr(a, name)
        # as test_linear_twin_matches_python_control: measured 1.4e-13 of the peak
        np.testing.assert_allclose(getattr(b, name), ref, rtol=0, atol=2e-12 * np.max(np.abs(ref)))


def test_full_nonlinear_twin_run():
    twin = GalvoTwin()
    run = simulate_loop(twin, C, u_mff=U_MFF, r=R, r_prime=R_PRIME, fa=FA, rng=1)
    again = simulate_loop(twin, C, u_mff=U_MFF, r=R, r_prime=R_PRIME, fa=FA, rng=1)
    assert run.engine == "sample" and run.friction_events > 0
    np.testing.assert_array_equal(run.y_mot, again.y_mot)  # seeded
    q = twin.params.encoder_resolution_rad
    np.testing.assert_allclose(run.y_mot / q, np.round(run.y_mot / q), atol=1e-6)
    np.testing.assert_allclose(run.u_aff, FA.filter(R_PRIME), rtol=1e-12)
    np.testing.assert_array_equal(run.e_mot, run.r - run.y_mot)
    # u = C e + u_mff + u_aff (no saturation by default): C applied to the recorded error
    # (DF2T in floats vs sosfilt; measured 5.8e-12 V on an 11.4 V peak)
    np.testing.assert_allclose(run.u, C.filter(run.e_mot) + run.u_mff + run.u_aff, rtol=0, atol=1e-10)
    # friction, quantization and noise move the response by ~2 urad (docs/twin.md: 2.2-2.5
    # urad in the window; measured here 2.12-2.18 urad over seeds 0-5)
    lin = simulate_loop(GalvoTwin(twin.params.linear()), C, u_mff=U_MFF, r=R, r_prime=R_PRIME, fa=FA)
    assert 1.5e-6 < np.max(np.abs(run.y_mot_true - lin.y_mot_true)) < 3e-6
    assert run.time_s[1] == pytest.approx(DT) and run.n_samples == N
    with pytest.raises(ValueError):
        run.y_mot[0] = 1.0  # frozen arrays


def test_saturation_in_the_loop():
    twin = GalvoTwin(dataclasses.replace(TwinParams(), u_limit_v=1.0))
    run = simulate_loop(twin, C, u_mff=U_MFF, r=R, rng=0)
    assert np.max(np.abs(run.u)) == pytest.approx(1.0)


def test_closed_loop_ss_poles_match_python_control():
    cl = closed_loop_ss(GalvoTwin(TwinParams().linear()).linear_ss(), C)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loop = control.feedback(GalvoTwin(TwinParams().linear()).to_control()[0, 0] * C.to_control(), 1)
    ours, ref = np.linalg.eigvals(cl[0]), loop.poles()
    # 14 poles, compared as complex numbers: each of ours against its counterpart in the
    # one-to-one assignment of least total distance (measured largest 5.7e-12)
    assert ours.size == ref.size == 14
    dist = np.abs(ours[:, None] - ref[None, :])
    rows, cols = linear_sum_assignment(dist)
    assert np.max(dist[rows, cols]) < 5e-11
    assert np.all(np.abs(ours) < 1.0)


def test_plot_returns_axes():
    import matplotlib

    matplotlib.use("Agg")
    run = simulate_loop(MODEL, C, u_mff=U_MFF, r=R, mirror=MODEL.full)
    assert run.plot(stroke_rad=1e-3) is not None and run.plot() is not None


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"r": R[:-1]}, DDFFInputError, "r must have the same length as u_mff"),
        ({"u_mff": np.full(N, np.nan)}, DDFFInputError, "u_mff must be finite"),
        ({"r": np.zeros((N, 2))}, DDFFInputError, "r must be 1-D"),
        ({"fa": FA}, DDFFInputError, "r_prime is required when fa is given"),
        ({"r_prime": R_PRIME[:10]}, DDFFInputError, "r_prime must have the same length"),
        ({"engine": "fast"}, DDFFInputError, "engine must be"),
        ({"plant": MODEL, "engine": "sample"}, DDFFInputError, "engine='sample' needs a SampledPlant"),
        ({"engine": "lti"}, DDFFInputError, "engine='lti' needs a linear plant"),
        ({"mirror": MODEL.full}, DDFFInputError, "mirror must be None"),
        ({"controller": default_feedback(1e-5)}, SampleTimeError, "sample time"),
        ({"plant": MODEL, "fa": DiscreteTF([1.0], [1.0], 1e-5), "r_prime": R_PRIME}, SampleTimeError, "fa"),
        ({"plant": "twin"}, DDFFInputError, "plant must be"),
        ({"plant": GalvoTwin, "engine": "lti"}, DDFFInputError, "plant must be"),
        ({"controller": GalvoTwin()}, DDFFInputError, "controller must be"),
        ({"rng": "seed"}, DDFFInputError, "rng must be"),
        ({"rng": -1}, DDFFInputError, "rng must be"),
        ({"engine": ["lti"]}, DDFFInputError, "engine must be"),
        ({"u_mff": "u"}, DDFFInputError, "u_mff"),
    ],
)
def test_errors_name_the_argument(kwargs, exc, match):
    args = dict(plant=GalvoTwin(), controller=C, u_mff=U_MFF, r=R)
    args.update(kwargs)
    plant, controller = args.pop("plant"), args.pop("controller")
    with pytest.raises(exc, match=match):
        simulate_loop(plant, controller, **args)


def test_looprun_validates_shapes():
    z = np.zeros(3)
    with pytest.raises(DDFFInputError, match="u must have shape"):
        LoopRun(DT, z, z, z, z, z, np.zeros(2), z, z, None, None, z)
    with pytest.raises(DDFFInputError, match="r must be an array of numbers"):
        LoopRun(DT, z, [None, "a", 1], z, z, z, z, z, z, None, None, z)
    with pytest.raises(DDFFInputError, match="dt"):
        LoopRun("20 us", z, z, z, z, z, z, z, z, None, None, z)


@pytest.mark.parametrize("engine", ["sample", "lti", "modal"])
def test_an_unstable_loop_is_refused_before_it_overflows(engine):
    """Four times the default gain destabilises the loop (poles at |z| = 1.06); ddff 0.1's
    sample engine ran into an OverflowError after the state blew up."""
    twin = GalvoTwin() if engine == "sample" else GalvoTwin(TwinParams().linear())
    u = np.zeros(20000)
    with pytest.raises(UnstableLoopError, match=r"largest pole radius is \|z\| = 1\.0"):
        simulate_loop(twin, C * 4.0, u_mff=u, r=np.full(u.size, 1e-3), engine=engine)
    with pytest.raises(UnstableLoopError, match="pole radius"):
        simulate_loop(MODEL, C * 4.0, u_mff=u, r=u)


def test_a_loop_left_open_is_not_unstable():
    """C = 0 leaves the rigid body's double pole at z = 1: marginal, simulated."""
    zero = DiscreteTF([0.0], [1.0], DT)
    run = simulate_loop(MODEL, zero, u_mff=U_MFF, r=R)
    np.testing.assert_array_equal(run.u, U_MFF)
    run = simulate_loop(GalvoTwin(), zero, u_mff=U_MFF, r=np.zeros(N), rng=0)
    assert run.engine == "sample"


def test_time_axis_and_its_deprecated_alias():
    run = simulate_loop(MODEL, C, u_mff=U_MFF, r=R)
    np.testing.assert_array_equal(run.time_s, np.arange(N) * DT)
    with pytest.warns(DeprecationWarning, match="LoopRun.time_s"):
        old = run.t_s
    assert old is run.time_s
