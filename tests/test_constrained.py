"""The safe design (``ddff.constrained``): predictions of every signal, limits, effort, guard.

Everything is checked against something the design does not compute itself: a
simulation of the loop with the designed F_a (the prediction), the plain least-squares
design (no active limit), a QP built here by hand from the design's measured signals and
solved independently (KKT conditions via NNLS, SLSQP), the effort curve's own figures.
"""

import dataclasses
import math
import warnings

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

import ddff
from ddff.constrained import DesignLimits
from ddff.errors import DDFFInputError, DDFFWarning

DT = 20e-6
WINDOW = (24, 124)  # C1: target time 24, 100-sample window
HORIZON = WINDOW[1] + 1 + 300  # 300 samples after M_ed: ample for the prediction filter
MODEL = ddff.ModalPlant().discretize(DT)
C = ddff.default_feedback(DT)
FF = ddff.CONDITIONS["C1"].design_ff(MODEL, horizon=HORIZON)
TWIN = ddff.GalvoTwin(ddff.TwinParams().linear(), dt=DT)  # linear, deterministic, != MODEL


def _lti_plant():
    """An LTI true plant 3 % off the model's gain, its mirror a rigid body of another gain."""
    true = ddff.ModalPlant(ksa_nm_per_v=0.97 * ddff.ModalPlant().ksa_nm_per_v)
    mirror = dataclasses.replace(true, ksa_nm_per_v=0.95 * true.ksa_nm_per_v).with_modes(())
    return true.discretize(DT).full, mirror.discretize(DT).full


def _simulate(plant, fa=None):
    if plant == "twin":
        return ddff.simulate_loop(TWIN, C, u_mff=FF.u_mff, r=FF.r, r_prime=FF.r_prime, fa=fa)
    p_mot, p_mir = _lti_plant()
    return ddff.simulate_loop(p_mot, C, u_mff=FF.u_mff, r=FF.r, r_prime=FF.r_prime, fa=fa, mirror=p_mir)


def _design(run, **kw):
    """The safe design of ``run`` with every signal given (motor and mirror weighted)."""
    kw.setdefault("outputs", {"y_mir": run.y_mir})
    kw.setdefault("weights", {"motor": 1.0, "mirror": 1.0})
    kw.setdefault("u", run.u)
    kw.setdefault("fa_input", FF.r_prime)
    return ddff.design_additive_ff(run.r, run.y_mot, model=MODEL, controller=C, window=WINDOW, **kw)


def _peak(x):
    return float(np.max(np.abs(x)))


@pytest.fixture(scope="module")
def run0():
    """The learning run on the linear twin, F_a = 0."""
    return _simulate("twin")


@pytest.fixture(scope="module")
def free(run0):
    """The safe design without limits (motor + mirror cost)."""
    return _design(run0)


# --------------------------------------------------------------------------- 1. exactness
@pytest.mark.parametrize("plant", ["twin", "lti"])
def test_predicted_u_and_mirror_are_exact_for_a_linear_plant(plant):
    run = _simulate(plant)
    d = _design(run)
    assert isinstance(d, ddff.additive.ConstrainedDesign)
    check = _simulate(plant, fa=d.tf())
    # exact up to rounding: F_a's FIR taps are ~1e8 with alternating signs, so double
    # precision leaves ~1e-11 of each signal's peak (measured); 1e-9 is the acceptance bound
    for pred, meas in (
        (d.predict_u(), check.u),
        (d.predict_signal("y_mir"), check.y_mir),
        (d.predict_signal("y_mot"), check.y_mot),
        (d.u_aff_signal(), check.u_aff),
    ):
        assert pred.shape == meas.shape == (HORIZON,)
        assert _peak(pred - meas) <= 1e-9 * _peak(meas)
    # the motor over the whole record is the plain prediction on 0..M_ed (same formula)
    np.testing.assert_allclose(d.predict_signal("y_mot")[: WINDOW[1] + 1], d.predict(), rtol=0, atol=1e-14)
    # and the design changed something worth predicting (measured 1.34 twin, 4.5 lti)
    assert _peak(check.u - run.u) > 0.1 * _peak(run.u)


# --------------------------------------------------------------- 2. no active limit = LS
def test_without_active_limit_the_design_is_the_least_squares_optimum(run0, free):
    plain = ddff.design_additive_ff(run0.r, run0.y_mot, model=MODEL, controller=C, window=WINDOW)
    scale = _peak(plain.rho)
    # only u= given: a ConstrainedDesign of the motor alone, the same LS problem
    only_u = ddff.design_additive_ff(run0.r, run0.y_mot, model=MODEL, controller=C, window=WINDOW, u=run0.u)
    assert isinstance(only_u, ddff.additive.ConstrainedDesign)
    # 1e-9: both solve the same least squares (cond ~7e5) by different factorisations
    np.testing.assert_allclose(only_u.rho, plain.rho, rtol=0, atol=1e-9 * scale)
    # generous limits, the mirror measured but unweighted: still the motor's LS optimum
    generous = DesignLimits(u_limit=1e3, u_aff_limit=1e3, band=1.0)
    d = _design(run0, weights={"motor": 1.0}, limits=generous)
    np.testing.assert_allclose(d.rho, plain.rho, rtol=0, atol=1e-9 * scale)
    assert d.feasible and d.active == {} and d.violations == {} and d.step == 1.0
    # no limit active: no QP, the LS optimum itself (up to the final re-projection on sum = 0)
    np.testing.assert_allclose(d.rho, d.rho_ls, rtol=0, atol=1e-14 * scale)
    # cost: the motor's, recomputed as |res|^2, res = e0 - W (rho - rho0), which cancels:
    # |(|e0| + |W| |rho - rho0|)| / |res| = 1.4e7, so rounding leaves each of the two costs a
    # relative error of up to 2 eps times that ratio, 6.3e-9 (a backward-stable LS solve moves
    # its residual by the same order): rtol = 2 eps ratio. Measured 1.4e-9 with numpy 1.24 /
    # scipy 1.10 and 3.5e-10 with numpy 2.4 / scipy 1.17.
    m_st, m_ed = d.window
    w, x = d.basis.apply_rows(d.y_s, m_st), d.rho - d.rho0
    e0 = d.r[m_st : m_ed + 1] - d.y0[m_st : m_ed + 1]
    ratio = np.linalg.norm(np.abs(e0) + np.abs(w) @ np.abs(x)) / np.linalg.norm(e0 - w @ x)
    np.testing.assert_allclose(d.cost, plain.cost, rtol=2 * np.finfo(float).eps * ratio)
    # motor + mirror with generous limits: identical to the same design without limits
    d2 = _design(run0, limits=generous)
    np.testing.assert_allclose(d2.rho, free.rho, rtol=0, atol=1e-12 * scale)
    assert d2.active == {}
    np.testing.assert_allclose(d2.rho, d2.rho_ls, rtol=0, atol=1e-14 * scale)


# ------------------------------------------------------------------- 3. KKT, brute force
def _qp_by_hand(d, u_lim, ua_lim):
    """The design's QP from its measured signals and ``basis.apply`` alone.

    Returns ``(A, b, G, h, bound, gain)``: minimise ``|b - A rho|^2`` s.t. ``G rho <= h``
    and ``gain @ rho = 0``; ``bound`` is each inequality row's limit (for relative slack).
    """
    psi, (m_st, m_ed) = d.basis, d.window
    rows, rhs = [], []
    for key, name in (("motor", "y_mot"), ("mirror", "y_mir")):
        sw = math.sqrt(d.weights[key])
        v0, v_s = d.signals[name]
        q = psi.apply(v_s)[m_st : m_ed + 1]
        rows.append(sw * q)
        rhs.append(sw * ((d.r - v0[: m_ed + 1])[m_st : m_ed + 1] + q @ d.rho0))
    s = psi.apply(d.fa_input)  # u_aff = s @ rho over the record
    if d.effort:
        rows.append(math.sqrt(d.effort) * s)
        rhs.append(np.zeros(s.shape[0]))
    u0, u_s = d.signals["u"]
    qu = psi.apply(u_s)
    c = u0 - qu @ d.rho0  # u_hat = c + qu @ rho
    g_rows, h, bound = [], [], []
    if u_lim is not None:
        g_rows += [qu, -qu]
        h += [u_lim - c, u_lim + c]
        bound += [np.full(2 * c.size, u_lim)]
    if ua_lim is not None:
        g_rows += [s, -s]
        h += [np.full(2 * s.shape[0], ua_lim)]
        bound += [np.full(2 * s.shape[0], ua_lim)]
    return (
        np.vstack(rows),
        np.concatenate(rhs),
        np.vstack(g_rows),
        np.concatenate(h),
        np.concatenate(bound),
        psi.dc_gains(),
    )


@pytest.mark.parametrize("basis", ["difference", "fir"])
@pytest.mark.parametrize(
    ("fu", "fa", "effort", "expect"),
    [
        (0.9, None, None, {"u_limit": 1}),
        (None, 0.8, None, {"u_aff_limit": 1}),
        (0.76, None, None, {"u_limit": 2}),
        (0.79, 0.55, 3e-14, {"u_limit": 1, "u_aff_limit": 1}),
        (0.85, 0.6, None, {"u_aff_limit": 1}),
    ],
    ids=["u", "u_aff", "u-twice", "both+effort", "tight-u_aff"],
)
def test_active_limits_solve_the_qp(run0, basis, fu, fa, effort, expect):
    """fu, fa: the limits as fractions of the unconstrained design's predicted peaks."""
    d_free = _design(run0, basis=basis, effort=effort)
    u_limit = None if fu is None else fu * _peak(d_free.predict_u()) / (1.0 - ddff.constrained.U_MARGIN)
    ua_limit = None if fa is None else fa * _peak(d_free.u_aff_signal())
    lim = DesignLimits(u_limit=u_limit, u_aff_limit=ua_limit)
    d = _design(run0, basis=basis, effort=effort, limits=lim)
    assert d.feasible and d.active == expect and d.step == 1.0
    u_lim = None if u_limit is None else (1.0 - lim.u_margin) * u_limit
    a, b, g, h, bound, gain = _qp_by_hand(d, u_lim, ua_limit)

    # whitened coordinates of the equality-reduced problem: rho = T x, |b - A rho|^2 = const + |x - xb|^2
    z = scipy.linalg.null_space(gain[None, :])
    az = a @ z
    sc = np.linalg.norm(az, axis=0)
    qa, ra = np.linalg.qr(az / sc)
    t = z @ (np.linalg.solve(ra, np.eye(ra.shape[0])) / sc[:, None])
    xb = qa.T @ b
    x_d = ra @ (sc * (z.T @ d.rho))
    gx = g @ t
    keep = np.linalg.norm(gx, axis=1) > 1e-12 * np.max(np.linalg.norm(gx, axis=1))  # rows r' = 0: trivial

    # primal feasibility (1e-9 of the limit: DAQP's tolerance, met to rounding) and F_a(1) = 0
    slack = (h - g @ d.rho) / bound
    assert slack.min() >= -1e-9
    assert abs(gain @ d.rho) <= 1e-12 * np.abs(d.rho).max()
    if u_lim is not None:
        assert _peak(d.predict_u()) <= u_lim * (1 + 1e-9)
    if ua_limit is not None:
        assert _peak(d.u_aff_signal()) <= ua_limit * (1 + 1e-9)

    # stationarity: -grad = sum mu_i n_i over the active rows, mu >= 0 (NNLS)
    active = slack <= 1e-8
    assert active.sum() == sum(expect.values())  # the rows found tight here are the ones reported
    grad = 2.0 * (x_d - xb)
    normals = gx[active] / np.linalg.norm(gx[active], axis=1)[:, None]
    mu, res = scipy.optimize.nnls(normals.T, -grad)
    # difference basis (cond ~30): rounding, measured ~1e-14; FIR (taps ~1e8, cond ~7e5):
    # x_d carries ~1e-16 * 7e5 of |x| ~ 10 |grad|, measured <= 4e-10
    tol = 1e-12 if basis == "difference" else 1e-8
    assert res <= tol * np.linalg.norm(grad)
    assert np.all(mu >= 0.0) and mu.max() > 0.0

    # an independent solver on the same problem, in units of |xb| (SLSQP's tolerances are
    # absolute), from the strictly feasible rho = 0
    xs = float(np.linalg.norm(xb))
    gk, hk = gx[keep], h[keep]
    nk = np.linalg.norm(gk, axis=1)
    yb = xb / xs
    out = scipy.optimize.minimize(
        lambda y: float((y - yb) @ (y - yb)),
        np.zeros_like(yb),
        jac=lambda y: 2.0 * (y - yb),
        constraints=[{"type": "ineq", "fun": lambda y: (hk / xs - gk @ y) / nk, "jac": lambda y: -gk / nk[:, None]}],
        method="SLSQP",
        options={"ftol": 1e-15, "maxiter": 500},
    )
    assert out.success, out.message
    x_s = xs * out.x
    assert np.min((hk - gk @ x_s) / bound[keep]) >= -1e-9  # SLSQP's answer is feasible too
    j_d, j_s = float((x_d - xb) @ (x_d - xb)), float((x_s - xb) @ (x_s - xb))
    # not above SLSQP's (1e-9: the same vertex, up to rounding; measured |j_d / j_s - 1| <= 4e-12)
    assert j_d <= j_s * (1 + 1e-9)
    # and the same point (a strictly convex problem has one minimiser; measured <= 3e-12)
    np.testing.assert_allclose(t @ x_s, d.rho, rtol=0, atol=1e-9 * _peak(d.rho))
    # and the limit cost something: the LS optimum is strictly better but infeasible
    x_ls = ra @ (sc * (z.T @ d.rho_ls))
    assert float((x_ls - xb) @ (x_ls - xb)) < j_d
    assert np.min((h - g @ d.rho_ls) / bound) < -1e-6


# ------------------------------------------------------------------------ 4. infeasible
def test_infeasible_limits_warn_and_return_the_least_squares_optimum(run0):
    lim = DesignLimits(u_limit=0.7 * _peak(FF.u_mff))  # far below the model FF's own peak
    with pytest.warns(DDFFWarning, match="cannot all be met"):
        d = _design(run0, limits=lim)
    assert not d.feasible
    assert "u_limit" in d.violations and d.violations["u_limit"] > 0.0
    assert d.active == {}
    free = _design(run0)
    # the LS optimum (returned, not recomputed: only the re-projection on sum = 0, rounding)
    np.testing.assert_allclose(d.rho, d.rho_ls, rtol=0, atol=1e-14 * _peak(free.rho))
    np.testing.assert_allclose(d.rho, free.rho, rtol=0, atol=1e-12 * _peak(free.rho))
    # the violation reported is the LS optimum's excess over the aimed-at limit
    excess = _peak(d.predict_u()) - (1 - lim.u_margin) * lim.u_limit
    np.testing.assert_allclose(d.violations["u_limit"], excess, rtol=1e-9)


# ---------------------------------------------------------------------------- 5. effort
def test_auto_effort_picks_the_knee_and_effort_shrinks_u_aff(run0, free):
    d = _design(run0, effort="auto")
    cv = d.effort_curve
    rms, w, i = cv.rms, cv.weight, cv.chosen
    assert rms.shape == w.shape == cv.peak_u_aff.shape and np.all(np.diff(w) > 0)
    # ridge residual is monotone in the weight; 1e-9 of rms[0] allows rounding only
    assert np.all(np.diff(rms) >= -1e-9 * rms[0])
    inc = 1.0 + ddff.constrained.AUTO_EFFORT_RMS_INCREASE
    assert rms[i] <= inc * rms[0]
    if i + 1 < rms.size:
        assert rms[i + 1] > inc * rms[0]
    assert d.effort == w[i] and 0 < i < rms.size - 1  # an interior knee for this data
    # the curve's RMS is the weighted window RMS of the predicted errors (independent: predictions)
    e_mot = d.r[WINDOW[0] :] - d.predict()[WINDOW[0] :]
    e_mir = d.r[WINDOW[0] :] - d.predict_signal("y_mir")[WINDOW[0] : WINDOW[1] + 1]
    np.testing.assert_allclose(rms[i], math.sqrt((e_mot @ e_mot + e_mir @ e_mir) / (2 * e_mot.size)), rtol=1e-9)
    np.testing.assert_allclose(cv.peak_u_aff[i], _peak(d.u_aff_signal()), rtol=1e-9)
    # more effort weight, less command: |u_aff|_2 is monotone (exact), the peak here too
    u_free, u_knee = free.u_aff_signal(), d.u_aff_signal()
    u_more = _design(run0, effort=100 * d.effort).u_aff_signal()
    assert np.linalg.norm(u_more) < np.linalg.norm(u_knee) < np.linalg.norm(u_free)
    assert _peak(u_more) < _peak(u_knee) < _peak(u_free)


def test_effort_curve_solutions_equal_each_stacked_least_squares_problem():
    """All weights at once from the R factors (the batched solve) against scipy's lstsq of
    each full stacked problem ``[A; sqrt(lam) S] theta = [b; 0]``: 1e-9 relative allows the
    conditioning (~1e6 here) times double rounding."""
    from ddff.constrained import _effort_solutions

    rng = np.random.default_rng(3)
    a = rng.normal(size=(300, 8)) @ np.diag(np.logspace(0, -6, 8))
    b = rng.normal(size=300)
    s = rng.normal(size=(500, 8))
    weights = np.logspace(-10, 2, 13)
    got = _effort_solutions(a, b, s, weights)
    for j, lam in enumerate(weights):
        ref = scipy.linalg.lstsq(np.vstack([a, math.sqrt(lam) * s]), np.r_[b, np.zeros(500)])[0]
        np.testing.assert_allclose(got[:, j], ref, rtol=1e-9, atol=1e-9 * np.max(np.abs(ref)))
    a[:, 3] = 0.0
    s[:, 3] = 0.0
    with pytest.raises(ddff.errors.RankDeficientError, match="zero column"):
        _effort_solutions(a, b, s, weights)


# ------------------------------------------------------------------ 6. settling as limit
@pytest.mark.parametrize(("settle_from", "frac"), [(24, 0.7), (40, 0.5)])
def test_settling_band_holds_for_motor_and_mirror(run0, free, settle_from, frac):
    m_ed = WINDOW[1]

    def worst(d):
        e_mot = d.r - d.predict()
        e_mir = d.r - d.predict_signal("y_mir")[: m_ed + 1]
        return _peak(e_mot[settle_from:]), _peak(e_mir[settle_from:])

    band = frac * max(worst(free)) / (1 - ddff.constrained.CONSTRAINT_MARGIN)
    lim = DesignLimits(band=band, settle_from=settle_from)
    d = _design(run0, limits=lim)
    assert d.feasible and {"band:y_mot", "band:y_mir"} <= set(d.active)
    aim = (1 - lim.margin) * band
    # within the aimed-at band up to the prediction's rounding, ~1e-11 of the stroke
    # (test 1), i.e. ~1e-9 of this micro-radian band
    for e in worst(d):
        assert e <= aim + 1e-10 * FF.stroke_rad
    # and it bound: the unconstrained design did not meet it
    assert max(worst(free)) > aim * 1.1


# ---------------------------------------------------------------------- 7. guarded step
@pytest.fixture(scope="module")
def run_half(free):
    rho0 = 0.5 * free.rho
    return rho0, _simulate("twin", fa=free.basis.tf(rho0, DT))


def test_guarded_iteration_takes_no_step_or_the_full_step(run_half):
    rho0, run = run_half
    scale = _peak(rho0)
    held = _design(run, rho0=rho0, rho0_miss_rms=1.0)  # 1 rad: no predicted gain beats it
    assert held.step == 0.0
    # rho0 itself (only re-projected onto sum(rho) = 0, rounding of ~1e8 taps)
    np.testing.assert_allclose(held.rho, rho0, rtol=0, atol=1e-12 * scale)
    full = _design(run, rho0=rho0, rho0_miss_rms=0.0)  # a perfect prediction: the whole step
    assert full.step == 1.0
    unguarded = _design(run, rho0=rho0)
    np.testing.assert_allclose(full.rho, unguarded.rho, rtol=0, atol=1e-12 * scale)
    # the linear plant's optimum does not depend on the run (0.5 rho* -> rho*), cond ~7e5
    np.testing.assert_allclose(full.rho, 2 * rho0, rtol=0, atol=1e-8 * scale)
    # a miss below the predicted gain: part of the step, on the line from rho0 to the optimum
    gain_rms = held.measured_rms - full.predicted_rms  # the motor's predicted gain: a scale
    part = _design(run, rho0=rho0, rho0_miss_rms=0.5 * gain_rms)
    assert 0.0 < part.step < 1.0
    np.testing.assert_allclose(part.rho, rho0 + part.step * (full.rho - rho0), rtol=0, atol=1e-9 * scale)


# ------------------------------------------------------------------------- 8. bad inputs
@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"weights": {"motor": 1.0, "lens": 1.0}}, "weights: 'lens'"),
        ({"weights": {"motor": 1.0, "mirror": -1.0}}, r"weights\['mirror'\]"),
        ({"limits": {"u_limit": 10.0}}, "limits must be"),
        ({"u": np.zeros(HORIZON - 1)}, "^u must have"),
        ({"fa_input": None, "effort": 1e-14}, "^effort needs"),
        ({"fa_input": None, "effort": "auto"}, "^effort"),
        ({"u": None, "limits": DesignLimits(u_limit=10.0)}, "^u_limit and slew_limit need"),
        ({"fa_input": None, "limits": DesignLimits(u_aff_limit=10.0)}, "^u_aff_limit needs"),
        ({"limits": DesignLimits(band=1e-5, settle_from=WINDOW[1] + 1)}, "^settle_from must be"),
    ],
    ids=[
        "weight-key",
        "weight-negative",
        "limits-type",
        "u-length",
        "effort-no-input",
        "auto-no-input",
        "u_limit-no-u",
        "u_aff-no-input",
        "settle_from",
    ],
)
def test_bad_inputs_name_the_argument(run0, kwargs, name):
    with pytest.raises(DDFFInputError, match=name):
        _design(run0, **kwargs)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"margin": 1.0}, "margin"),
        ({"u_margin": -0.1}, "u_margin"),
        ({"u_limit": -1.0}, "u_limit"),
        ({"band": 0.0}, "band"),
        ({"slew_limit": math.nan}, "slew_limit"),
        ({"settle_from": 2.5}, "settle_from"),
    ],
)
def test_bad_limits_name_the_field(kwargs, name):
    with pytest.raises(DDFFInputError, match=f"^{name} must be"):
        DesignLimits(**kwargs)


def test_no_warning_on_the_clean_path(run0):
    # the feasible designs above are silent: no DDFFWarning unless a limit cannot be met
    with warnings.catch_warnings():
        warnings.simplefilter("error", DDFFWarning)
        _design(run0, limits=DesignLimits(u_limit=1e3))


# ------------------------------------------------------------------------- slew limit
def test_slew_limit_holds_in_prediction_and_in_the_loop(run0, free):
    slew_free = _peak(np.diff(free.predict_u())) / DT
    lim = DesignLimits(slew_limit=0.6 * slew_free / (1 - ddff.constrained.U_MARGIN))
    d = _design(run0, limits=lim)
    assert d.feasible and d.active.get("slew_limit", 0) >= 1
    aim = (1 - lim.u_margin) * lim.slew_limit * DT
    # 1e-9: DAQP's feasibility, met to rounding (measured ~1e-13)
    assert _peak(np.diff(d.predict_u())) <= aim * (1 + 1e-9)
    # the loop with this F_a has that slew: the prediction is exact (test 1, ~1e-12 of the peak)
    check = _simulate("twin", fa=d.tf())
    assert _peak(np.diff(check.u)) <= aim * (1 + 1e-9) + 1e-9 * _peak(check.u)


# ------------------------------------------------------------------ unit independence
@pytest.mark.parametrize("scale", [1e-3])
def test_limits_do_not_depend_on_the_unit(run0, free, scale):
    """Positions and commands times ``scale`` (other units, same loop): the same F_a."""
    sf = 40
    worst = max(_peak((free.r - free.predict())[sf:]), _peak((free.r - free.predict_signal("y_mir")[:125])[sf:]))
    band = 0.5 * worst / (1 - ddff.constrained.CONSTRAINT_MARGIN)
    ref = _design(run0, limits=DesignLimits(band=band, settle_from=sf))
    d = ddff.design_additive_ff(
        scale * run0.r,
        scale * run0.y_mot,
        model=MODEL,
        controller=C,
        window=WINDOW,
        outputs={"y_mir": scale * run0.y_mir},
        u=scale * run0.u,
        fa_input=scale * FF.r_prime,
        limits=DesignLimits(band=scale * band, settle_from=sf),
    )
    # F_a maps r' to u_aff: both scaled alike, so rho is unchanged; 1e-6 is far above the
    # rounding (measured 1e-9 at scale 1e3) and far below the failure (2e-3 at 1e-3)
    np.testing.assert_allclose(d.rho, ref.rho, rtol=0, atol=1e-6 * _peak(ref.rho))


def test_band_against_command_limit_keeps_the_limit_and_widens_the_band(run0, free):
    """When the command limit and the settling band conflict, the amplifier wins: the band
    is widened by the smallest factor (bisection to 2 %) that is feasible, the command limit
    holds in the prediction, and the warning says so (not the least-squares fallback)."""
    u_free = _peak(free.predict_u())
    lim = DesignLimits(u_limit=0.97 * u_free, band=0.3e-6)  # a band far too narrow for this run
    with pytest.warns(DDFFWarning, match="the limits are kept, the settling band is widened"):
        d = _design(run0, limits=lim)
    assert not d.feasible and d.violations["band"] > 1.0
    assert _peak(d.predict_u()) <= (1 - lim.u_margin) * lim.u_limit * (1 + 1e-9)
    # the widened band (plus the 2 % bisection tolerance) is feasible as a plain limit
    wide = DesignLimits(u_limit=lim.u_limit, band=lim.band * d.violations["band"] * 1.02)
    assert _design(run0, limits=wide).feasible


def test_max_order_raises_n_only_when_the_limits_need_it():
    """A plant of the spread (PlantSpread draw 1, seed 0: 5 % low gain) in C3 cannot meet
    |u| <= 12 V and the band with N = 7; max_order lets the design try a richer F_a, which
    meets them and, run on the twin saturating at 12 V, meets the spec (measured: N = 9).
    Where N = 7 suffices (the default twin), max_order changes nothing."""
    import dataclasses
    import warnings

    from ddff.spread import PlantSpread
    from ddff.twin import GalvoTwin, TwinParams

    model, c = ddff.ModalPlant().discretize(20e-6), ddff.default_feedback(20e-6)
    cond = ddff.CONDITIONS["C3"]
    ff = cond.design_ff(model, horizon=cond.window[1] + 61)
    params = PlantSpread().draw(TwinParams(), 0, 1)
    run = ddff.simulate_loop(GalvoTwin(params, dt=20e-6), c, u_mff=ff.u_mff, r=ff.r, r_prime=ff.r_prime, rng=1)
    lim = DesignLimits(u_limit=12.0, u_aff_limit=3.0, band=13.2e-6)
    kw = dict(
        model=model,
        controller=c,
        window=cond.window,
        outputs={"y_mir": run.y_mir},
        u=run.u,
        fa_input=ff.r_prime,
        effort="auto",
        limits=lim,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ddff.DDFFWarning)
        d7 = ddff.design_additive_ff(ff.r, run.y_mot, **kw)
    assert not d7.feasible and d7.basis.order == 7
    d = ddff.design_additive_ff(ff.r, run.y_mot, max_order=15, **kw)
    assert d.feasible and 7 < d.basis.order <= 15
    assert _peak(d.predict_u()) <= (1 - lim.u_margin) * 12.0 * (1 + 1e-9)
    sat = GalvoTwin(dataclasses.replace(params, u_limit_v=12.0), dt=20e-6)
    check = ddff.simulate_loop(sat, c, u_mff=ff.u_mff, r=ff.r, r_prime=ff.r_prime, fa=d.tf(), rng=2)
    assert cond.evaluate(check.y_mot).meets_spec and cond.evaluate(check.y_mir).meets_spec
    # an iteration starts from the richer F_a: rho0 of d.basis.size taps is accepted
    with warnings.catch_warnings():  # (this run was not made with rho0: only the sizes matter here)
        warnings.simplefilter("ignore")
        again = ddff.design_additive_ff(ff.r, run.y_mot, max_order=15, rho0=d.rho, **kw)
    assert again.basis.order >= d.basis.order  # (never below the rho0 it starts from)


@pytest.mark.parametrize("rel", [-1e-15, 1e-15])
def test_guarded_step_at_a_miss_equal_to_the_gain_takes_no_step(rel):
    """The guarded iteration steps only when the predicted gain exceeds the last miss: a
    miss equal to the gain to round-off is the boundary (no step), on both sides; a miss
    1e-9 smaller takes part of the step (about half: the gain's energy equals the miss's)."""
    from ddff.constrained import _guarded_step

    rng = np.random.default_rng(3)
    a = rng.standard_normal((60, 3))
    b = a @ np.array([1.0, -2.0, 0.5]) + 0.1 * rng.standard_normal(60)
    z = np.eye(3)
    rho0, rho = np.zeros(3), np.linalg.lstsq(a, b, rcond=None)[0]
    outputs = {"y_mot": (1.0, None, None)}
    gain = math.sqrt(float(np.sum(b**2)) / 60) - math.sqrt(float(np.sum((b - a @ rho) ** 2)) / 60)
    assert _guarded_step(a, b, z, rho0, rho, gain * (1 + rel), outputs) == 0.0
    assert 0.0 < _guarded_step(a, b, z, rho0, rho, gain * (1 - 1e-9), outputs) < 1.0
