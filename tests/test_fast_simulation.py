"""simulate_loop(engine="modal") and ddff._lsim against python-control and plain iteration."""

from __future__ import annotations

import control
import numpy as np
import pytest

from ddff import DDFFInputError, DiscreteTF, ModalPlant
from ddff import _lsim as lsim
from ddff.feedback import default_feedback
from ddff.loop import simulate_loop
from ddff.twin import GalvoTwin, TwinParams

DT = 20e-6
MODEL = ModalPlant().discretize(DT)
C = default_feedback(DT)
FA = DiscreteTF([2e-4, -5e-4, 1e-4, 3e-4, -1e-4, 0.0, -0.5e-4, -0.5e-4], [1.0], DT)


def moves(n: int) -> np.ndarray:
    """u_mff of a move every 1000 samples (back and forth), ends at rest."""
    u = np.zeros(n)
    t = np.arange(28) * DT
    pulse = 2 * np.pi * 1e-3 / (28 * DT) ** 2 * np.sin(2 * np.pi * t / (28 * DT)) / ModalPlant().gain
    for k, start in enumerate(range(0, n - 1000, 1000)):
        u[start : start + 28] = pulse * (-1) ** k
    return u


def _tf_pos(tf: DiscreteTF):
    c = tf.to_control()
    return c.num[0][0], c.den[0][0]


def control_reference(plant_sys, outputs, u_mff, r, r_prime):
    """The Fig. 3 interconnection built and simulated by python-control (as test_loop)."""
    cc = control.tf(*_tf_pos(C), DT, inputs="e", outputs="uc")
    fa = control.tf(*_tf_pos(FA), DT, inputs="rp", outputs="uaff")
    sum_u = control.summing_junction(inputs=["uc", "uaff", "umff"], output="u")
    err = control.summing_junction(inputs=["r", "-y_mot"], output="e")
    sys = control.interconnect(
        [plant_sys, cc, fa, sum_u, err], inputs=["r", "rp", "umff"], outputs=outputs + ["u", "uaff", "e"]
    )
    t = np.arange(u_mff.size) * DT
    return control.forced_response(sys, t, np.vstack([r, r_prime, u_mff])).outputs


def test_linear_twin_matches_python_control_over_chunks():
    """3 chunks of the modal path (carried filter states). The modal path's rounding is
    ~cond(V) eps ~ 1e-11 of max |y| (measured 1.5e-12 for y, 2.8e-12 for u)."""
    n = 2 * lsim._CHUNK + 1234
    u = moves(n)
    r, rp = MODEL.full.filter(u), MODEL.delay_free.filter(u)
    twin = GalvoTwin(TwinParams().linear())
    ref = control_reference(twin.to_control(), ["y_mot", "y_mir"], u, r, rp)
    run = simulate_loop(twin, C, u_mff=u, r=r, r_prime=rp, fa=FA, engine="modal")
    assert run.engine == "modal"
    scale = np.max(np.abs(ref[0]))
    for i, name in enumerate(["y_mot", "y_mir", "u", "u_aff", "e_mot"]):
        s = scale if name in ("y_mot", "y_mir", "e_mot") else np.max(np.abs(ref[i]))
        np.testing.assert_allclose(getattr(run, name), ref[i], rtol=0, atol=3e-11 * s, err_msg=name)


def test_lti_plant_with_mirror_and_noise_free_outputs():
    u = moves(3000)
    r = MODEL.full.filter(u)
    a = simulate_loop(MODEL.full, C, u_mff=u, r=r, mirror=MODEL.delay_free, engine="modal")
    b = simulate_loop(MODEL.full, C, u_mff=u, r=r, mirror=MODEL.delay_free, engine="lti")
    # the mirror lies outside the loop: filtered from u on its exact coefficients
    np.testing.assert_array_equal(a.y_mir, MODEL.delay_free.filter(a.u))
    # measured: 2.9e-12 (y_mot, e_mot) and 3.0e-11 (u) of the peak
    for name, scale in (("y_mot", b.y_mot), ("u", b.u), ("e_mot", b.y_mot)):  # e_mot ~ 0: plant = model
        tol = 3e-10 * np.max(np.abs(scale))
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=tol, err_msg=name)
    assert a.y_mot is a.y_mot_true  # no noise: one frozen array serves both
    with pytest.raises(ValueError):
        a.u[0] = 1.0


def test_noisy_linear_twin_agrees_with_the_lti_engine():
    twin = GalvoTwin(TwinParams().linear(noise=True))
    u = moves(2500)
    r = MODEL.full.filter(u)
    a = simulate_loop(twin, C, u_mff=u, r=r, rng=5, engine="modal")
    b = simulate_loop(twin, C, u_mff=u, r=r, rng=5, engine="lti")
    for name in ("y_mot", "y_mot_true", "y_mir", "u"):  # measured <= 2.7e-12 of the peak
        ref = getattr(b, name)
        np.testing.assert_allclose(getattr(a, name), ref, rtol=0, atol=3e-11 * np.max(np.abs(ref)), err_msg=name)


def test_modal_needs_a_linear_twin():
    with pytest.raises(DDFFInputError, match="engine='modal' needs a linear plant"):
        simulate_loop(GalvoTwin(), C, u_mff=np.zeros(10), r=np.zeros(10), engine="modal")


@pytest.mark.parametrize("seed", [0, 1])
def test_lsim_equals_iteration_for_random_stable_systems(seed):
    """Real and complex modes, three inputs (one identically zero), two outputs."""
    rng = np.random.default_rng(seed)
    n = 9
    a = rng.standard_normal((n, n))
    a *= 0.97 / np.max(np.abs(np.linalg.eigvals(a)))
    b, c, d = rng.standard_normal((n, 3)), rng.standard_normal((2, n)), rng.standard_normal((2, 3))
    w = rng.standard_normal((3, 20000))
    w[1] = 0.0
    assert lsim._modal_form(a) is not None
    got = lsim.lsim_from_rest(a, b, c, d, w)
    ref = lsim.iterate_states(a, b, c, w) + d @ w
    # well-conditioned random modes: measured 2.1e-14 and 3.8e-14 of the peak
    np.testing.assert_allclose(got, ref, rtol=0, atol=5e-13 * np.max(np.abs(ref)))


def test_lsim_falls_back_to_iteration_when_defective():
    """A double integrator (Jordan block at z = 1): no eigenvector basis; iterate exactly."""
    a = np.array([[1.0, 1.0], [0.0, 1.0]])
    b, c, d = np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]), np.zeros((1, 1))
    assert lsim._modal_form(a) is None
    w = np.ones((1, 50))
    y = lsim.lsim_from_rest(a, b, c, d, w)
    k = np.arange(50)
    np.testing.assert_array_equal(y[0], k * (k - 1) / 2)  # sum of a ramp, exact in doubles


def test_lsim_iterates_a_nearly_real_pair():
    """A pair with |lambda| / Im(lambda) > PAIR_GAIN_MAX would lose digits in Im(zeta)."""
    lam = 0.99 * np.exp(1j * 1e-6)
    a = np.array([[lam.real, -lam.imag], [lam.imag, lam.real]])
    assert lsim._modal_form(a) is None
    b, c, d = np.array([[1.0], [0.5]]), np.array([[1.0, -2.0]]), np.zeros((1, 1))
    w = np.random.default_rng(0).standard_normal((1, 300))
    np.testing.assert_array_equal(lsim.lsim_from_rest(a, b, c, d, w), lsim.iterate_states(a, b, c, w))
