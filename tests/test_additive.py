"""Data-driven additive FF design, Sect. III: exactness, oracle, constraint, errors."""

import warnings

import control
import numpy as np
import pytest

from _truth import DT, MODEL, TRUE, U_MFF, WINDOW, C, lifted, simulate_loop_mp
from ddff import DDFFInputError, DiscreteTF, RankDeficientError, SampleTimeError, UnstableLoopError
from ddff.additive import PredictionAccuracyWarning, design_additive_ff, prediction_filter

# The exactness bench's reference r = P~ u_mff rings at the model's lightly damped modes
# to the end of the record (its u_mff is a smooth pulse, not a deadbeat design), which the
# data checks rightly warn about; here that is the point of the bench, not a defect.
pytestmark = pytest.mark.filterwarnings("ignore::ddff.errors.DataWarning")


@pytest.fixture(scope="module")
def run0():
    return simulate_loop_mp(TRUE.full, C, MODEL, U_MFF)


def _max_pred_error(design, fa_params):
    """max |y_hat - y| / stroke, y from a 60-digit simulation of the loop with F_a."""
    r, _, y = simulate_loop_mp(TRUE.full, C, MODEL, U_MFF, design.basis.tf(fa_params, DT))
    m_ed = design.window[1]
    return np.max(np.abs(design.predict(fa_params) - y[: m_ed + 1])) / abs(r[-1]), (r, y)


@pytest.mark.parametrize("basis", ["fir", "difference"])
def test_prediction_is_exact_for_linear_plant(run0, basis):
    r, _, y = run0
    d = design_additive_ff(r, y, model=MODEL, controller=C, window=WINDOW, basis=basis)
    # exact up to rounding: the FIR taps are ~1e8 and alternate, so double precision
    # leaves ~1e-11 of the stroke; 1e-9 is the acceptance bound
    err, _ = _max_pred_error(d, d.rho)
    assert err <= 1e-9
    assert d.predicted_rms < 0.5 * d.measured_rms


def test_prediction_exact_with_rho0_and_redesign_recovers_optimum(run0):
    r, _, y = run0
    d0 = design_additive_ff(r, y, model=MODEL, controller=C, window=WINDOW)
    rho0 = 0.1 * d0.rho
    r1, _, y1 = simulate_loop_mp(TRUE.full, C, MODEL, U_MFF, d0.basis.tf(rho0, DT))
    d1 = design_additive_ff(r1, y1, model=MODEL, controller=C, window=WINDOW, rho0=rho0)
    np.testing.assert_allclose(d1.predict(rho0), y1[:125], rtol=0, atol=1e-12 * abs(r[-1]))
    err, _ = _max_pred_error(d1, d1.rho)
    assert err <= 1e-9
    # the optimum is a property of the plant, not of the run: same rho* from either run
    np.testing.assert_allclose(d1.rho, d0.rho, rtol=1e-8)


@pytest.mark.parametrize("scale", [0.8, 1.0])
def test_non_minimum_phase_rho0_uses_the_bounded_inverse(run0, scale):
    """With rho0 = 0.8 rho* or rho*, I + C P~ + F_a(rho0) P~' has zeros outside the
    unit circle (radius ~1.3-1.4): its causal inverse would grow ~1e19 over the record.
    The anti-causal treatment keeps the prediction exact; the 75 samples recorded after
    M_ed leave an end effect of ~1.34^-75 = 3e-10 of the tail's deviation."""
    r, _, y = run0
    d0 = design_additive_ff(r, y, model=MODEL, controller=C, window=WINDOW)
    rho0 = scale * d0.rho
    r1, _, y1 = simulate_loop_mp(TRUE.full, C, MODEL, U_MFF, d0.basis.tf(rho0, DT))
    with warnings.catch_warnings():
        warnings.simplefilter("error", PredictionAccuracyWarning)
        d1 = design_additive_ff(r1, y1, model=MODEL, controller=C, window=WINDOW, rho0=rho0)
    assert np.any(np.abs(prediction_filter(MODEL, C, d0.basis.tf(rho0, DT)).poles()) > 1.2)
    err, _ = _max_pred_error(d1, d1.rho)
    assert err <= 1e-9
    np.testing.assert_allclose(d1.rho, d0.rho, rtol=1e-8)


def test_short_tail_after_window_is_warned(run0):
    r, _, y = run0
    d0 = design_additive_ff(r, y, model=MODEL, controller=C, window=WINDOW)
    rho0 = 0.3 * d0.rho  # zero radius ~1.04: the backward recursion decays slowly
    r1, _, y1 = simulate_loop_mp(TRUE.full, C, MODEL, U_MFF, d0.basis.tf(rho0, DT))
    with pytest.warns(PredictionAccuracyWarning, match="samples after M_ed"):
        design_additive_ff(r1, y1, model=MODEL, controller=C, window=WINDOW, rho0=rho0)


def test_constraint_and_fir_difference_equivalence(run0):
    r, _, y = run0
    fir = design_additive_ff(r, y, model=MODEL, controller=C, window=WINDOW)
    dif = design_additive_ff(r, y, model=MODEL, controller=C, window=WINDOW, basis="difference")
    assert abs(fir.rho.sum()) <= 1e-9 * np.max(np.abs(fir.rho))
    assert dif.rho[0] == 0.0 or abs(dif.rho[0]) <= 1e-9 * np.max(np.abs(dif.rho))
    # same span, same constraint -> same filter; agreement limited by cond ~3.5e5 of FIR
    np.testing.assert_allclose(dif.fir_coefficients, fir.rho, rtol=1e-6, atol=1e-6 * np.max(np.abs(fir.rho)))
    assert dif.condition_number < 1e3 < fir.condition_number
    assert fir.condition_number_normal > 1e13  # docs/paper-notes.md: cond(W^T W) ~ 1e15 at N = 7


@pytest.mark.parametrize("order", [1, 2, 3])
def test_matches_dense_lifted_oracle(run0, order):
    """Brute force eqs. (7)-(20): lifted Toeplitz matrices, y_S by a dense solve, the
    Lagrange solution with explicit inverses. The oracle is well conditioned for
    N <= 3 (cond(W^T W) <= 6e7), so it is trusted to ~1e-8 there."""
    r, _, y = run0
    n = WINDOW[1] + 1
    pf, pn, cl = lifted(MODEL.full, n), lifted(MODEL.delay_free, n), lifted(C, n)
    y0 = y[:n]
    y_s = pn @ np.linalg.solve(np.eye(n) + cl @ pf, y0)  # eq. (10)
    q = np.column_stack([np.r_[np.zeros(i), y_s[: n - i]] for i in range(order + 1)])  # eq. (11)
    v = np.zeros((n, n))
    v[WINDOW[0] :, WINDOW[0] :] = np.eye(n - WINDOW[0])  # eq. (13)
    w = v @ q
    hi = np.linalg.inv(w.T @ w)
    sig = np.ones((1, order + 1))
    e0 = r[:n] - y0
    rho_ls = hi @ w.T @ v @ e0
    rho = rho_ls - hi @ sig.T @ np.linalg.solve(sig @ hi @ sig.T, sig @ rho_ls)  # eq. (20), corrected
    d = design_additive_ff(r, y, model=MODEL, controller=C, window=WINDOW, order=order)
    # measured: rho 1.3e-10 / 5.1e-11 / 1.5e-9 of its peak (N = 1/2/3: the oracle's normal
    # equations lose cond(W^T W) eps), y_S 2.2e-10 (its dense solve); bounds 10x those
    np.testing.assert_allclose(d.rho, rho.ravel(), rtol=0, atol=2e-8 * np.max(np.abs(rho)))
    np.testing.assert_allclose(d.y_s, y_s, rtol=0, atol=3e-9 * np.max(np.abs(y_s)))


def test_python_control_objects_give_the_same_design(run0):
    r, _, y = run0
    ours = design_additive_ff(r, y, model=MODEL, controller=C, window=WINDOW)
    theirs = design_additive_ff(
        r,
        y,
        model=MODEL.full.to_control(),
        model_delay_free=MODEL.delay_free.to_control(),
        controller=control.ss(C.to_control()),
        window=WINDOW,
    )
    np.testing.assert_allclose(theirs.rho, ours.rho, rtol=3e-10)  # measured 3.4e-11: tf<->ss rounding
    assert isinstance(ours.to_control(), control.TransferFunction)


def test_u_aff_and_predict_shapes(run0):
    r, rp, y = run0
    d = design_additive_ff(r, y, model=MODEL, controller=C, window=WINDOW)
    np.testing.assert_allclose(d.u_aff(rp), np.convolve(d.rho, rp)[: rp.size], atol=1e-9 * np.max(np.abs(rp)))
    assert d.predict().shape == (125,) and d.q.shape == (125, 8)
    np.testing.assert_allclose(d.predict(d.rho0), y[:125])
    assert "condition number" in str(d)


@pytest.mark.parametrize("basis", ["fir", "difference"])
def test_memory_is_what_the_algorithm_needs(basis):
    """M = 200,000: an (M+1)^2 matrix would need 320 GB, even Q (M x 8) 64 bytes/sample.

    The design keeps r, y_0 and y_S (24 bytes/sample) and builds the least-squares data
    block by block: measured peak 11.2 (FIR: the long-record path, y_S and views of the
    inputs) and 26.4 (difference: the row-block path with its copies of r and y_0)
    bytes/sample; held 8.2 and 24.0. The bound is 40.
    """
    import tracemalloc

    m = 200_000
    rng = np.random.default_rng(0)
    y = np.cumsum(rng.standard_normal(m)) * 1e-9
    y -= y[0]  # at rest at t = 0
    r = y + 1e-9 * np.r_[0.0, rng.standard_normal(m - 1)]
    design_additive_ff(r[:1000], y[:1000], model=MODEL, controller=C, window=(10, 999))  # filter cached
    tracemalloc.start()
    d = design_additive_ff(r, y, model=MODEL, controller=C, window=(10, m - 1), basis=basis)
    held, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak <= 40 * m, f"{peak / m:.1f} bytes per sample"
    assert held <= 25 * m and d.y_s.size == m


class TestBadInput:
    def _ok(self):
        r = MODEL.full.filter(U_MFF)
        return r, 0.98 * r

    def _call(self, r, y, **kw):
        args = dict(model=MODEL, controller=C, window=WINDOW)
        args.update(kw)
        return design_additive_ff(r, y, **args)

    @pytest.mark.parametrize("bad", [np.nan, np.inf])
    def test_non_finite(self, bad):
        r, y = self._ok()
        y[50] = bad
        with pytest.raises(DDFFInputError, match="y_mot must be finite"):
            self._call(r, y)

    def test_length_mismatch(self):
        r, y = self._ok()
        with pytest.raises(DDFFInputError, match="same length"):
            self._call(r, y[:-1])

    @pytest.mark.parametrize(
        "window, match",
        [
            ((24, 500), "outside the data"),
            ((50, 50), "fewer than"),
            ((60, 50), "M_st <= M_ed"),
            ((24, 28), "fewer than"),
            ((-1, 40), "M_st"),
        ],
    )
    def test_window(self, window, match):
        r, y = self._ok()
        with pytest.raises(DDFFInputError, match=match):
            self._call(r, y, window=window)

    def test_sample_time_mismatch(self):
        r, y = self._ok()
        with pytest.raises(SampleTimeError, match="controller"):
            self._call(r, y, controller=control.tf([1.0], [1.0, -0.5], 1e-4))

    def test_unstable_nominal_loop(self):
        r, y = self._ok()
        with pytest.raises(UnstableLoopError, match="nominal loop"):
            self._call(r, y, controller=C * 20.0)

    def test_rank_deficient(self):
        r, y = self._ok()
        silent = [DiscreteTF([1.0], [1.0], DT), DiscreteTF([0.0], [1.0], DT)]  # a basis filter with no output
        with pytest.raises(RankDeficientError, match="rank deficient: a basis function has zero response"):
            self._call(r, y, basis=silent)

    @pytest.mark.parametrize(
        ("mutate", "match"),
        [
            (lambda r, y: (np.zeros_like(r), y), "r does not move"),
            (lambda r, y: (r, np.zeros_like(y)), "y_mot does not follow r: .* 0 times"),
            (lambda r, y: (r, -y), "the wrong sign"),
            (lambda r, y: (r, 1e6 * y), "a different unit"),
            (lambda r, y: (r[30:], y[30:]), "does not start at rest"),
            (lambda r, y: (r + 1e-4, y + 1e-4), "does not start at rest"),
        ],
    )
    def test_data_that_cannot_be_a_learning_run_is_refused(self, mutate, match):
        """Runs no design can come from: all-zero r, y_mot not following r, a record cut mid-move."""
        r, y = mutate(*self._ok())
        with pytest.raises(DDFFInputError, match=match):
            self._call(r, y, window=(24, min(124, r.size - 1)))

    def test_unusual_data_is_warned(self):
        from ddff import CONDITIONS, DataWarning

        ff = CONDITIONS["C1"].design_ff(MODEL, horizon=200)  # an exact, settled reference
        measured = 0.99 * ff.r + 0.5e-6 * np.r_[0.0, np.random.default_rng(1).standard_normal(ff.r.size - 1)]
        with warnings.catch_warnings():
            warnings.simplefilter("error", DataWarning)
            self._call(ff.r, measured)  # the right way round: no warning
        with pytest.warns(DataWarning, match="swapped"):
            self._call(measured, ff.r)  # the measured position given as r, the reference as y_mot
        with pytest.warns(DataWarning, match="still moves at the end"):
            self._call(ff.r[:22], measured[:22], window=(8, 20))  # cut before r settles (at sample 24)


    def test_rho0_length_and_missing_delay_free(self):
        r, y = self._ok()
        with pytest.raises(DDFFInputError, match="rho0"):
            self._call(r, y, rho0=[1.0, -1.0])
        with pytest.raises(DDFFInputError, match="model_delay_free"):
            self._call(r, y, model=MODEL.full)


def test_order_is_not_a_sentinel_for_custom_bases(run0):
    """Bug of 0.1: ``order=7`` meant "not given", so an explicit 7 with 3 filters passed."""
    r, _, y = run0
    filters = [DiscreteTF(b, [1.0], DT) for b in ([1.0], [1.0, -1.0], [1.0, -2.0, 1.0])]
    with pytest.raises(DDFFInputError, match="order=7 disagrees"):
        design_additive_ff(r, y, model=MODEL, controller=C, window=WINDOW, basis=filters, order=7)
    d = design_additive_ff(r, y, model=MODEL, controller=C, window=WINDOW, basis=filters)
    assert d.rho.size == 3 and d.basis.order == 2
    assert design_additive_ff(r, y, model=MODEL, controller=C, window=WINDOW, basis=filters, order=2).rho.size == 3


@pytest.mark.parametrize("basis", ["fir", "difference"])
def test_order_zero_is_a_clean_error(run0, basis):
    """Bug of 0.1: N = 0 leaves no free parameter under F_a(1) = 0 and raised IndexError."""
    r, _, y = run0
    with pytest.raises(DDFFInputError, match="order=0 leaves no free parameter"):
        design_additive_ff(r, y, model=MODEL, controller=C, window=WINDOW, order=0, basis=basis)


def test_to_dict_save_fa_and_load_fa_round_trip(run0, tmp_path):
    import json

    from ddff import load_fa, save_fa

    r, rp, y = run0
    d = design_additive_ff(r, y, model=MODEL, controller=C, window=WINDOW)
    doc = d.to_dict()
    json.dumps(doc)  # JSON-able
    assert doc["rho"] == d.rho.tolist() and doc["window"] == list(WINDOW) and doc["order"] == 7
    assert doc["predicted_rms_rad"] == d.predicted_rms and doc["condition_number"] == d.condition_number
    path = save_fa(d, tmp_path / "fa.json", stroke_rad=float(r[-1]), r_prime=rp, provenance={"data": "run0"})
    fa = load_fa(path)
    np.testing.assert_array_equal(fa.rho, d.rho)
    np.testing.assert_array_equal(fa.fir_taps, d.fir_coefficients)
    assert fa.dt == d.dt and fa.basis.kind == "fir" and fa.doc["provenance"] == {"data": "run0"}
    np.testing.assert_array_equal(fa.tf().num, d.tf().num)
    np.testing.assert_allclose(fa.doc["predicted_error_rad"], float(r[-1]) - d.predict(), rtol=0, atol=0)
    assert fa.doc["peak_u_aff_v"] == pytest.approx(float(np.max(np.abs(d.u_aff(rp)))), rel=1e-15)
    # the run made with this F_a on the linear plant is what was predicted: the miss is rounding
    _, _, y1 = simulate_loop_mp(TRUE.full, C, MODEL, U_MFF, d.tf())
    assert fa.prediction_miss_rms(y1, WINDOW) < 1e-9 * abs(r[-1])
    assert fa.prediction_miss_rms(y1, (WINDOW[0] + 1, WINDOW[1])) is None


def test_deprecated_filter_property_warns_and_equals_tf(run0):
    r, _, y = run0
    d = design_additive_ff(r, y, model=MODEL, controller=C, window=WINDOW)
    with pytest.warns(DeprecationWarning, match=r"AdditiveFFDesign.tf\(\)"):
        old = d.filter
    np.testing.assert_array_equal(old.num, d.tf().num)
    with pytest.warns(DeprecationWarning, match="Basis.tf"):
        np.testing.assert_array_equal(d.basis.filter(d.rho, DT).num, d.tf().num)
    assert str(d) == d.summary() and "condition number" in d.summary()


def test_state_space_models_are_accepted(run0):
    """python-control StateSpace models. Their conversion to a transfer
    function moves the numerator by ~1.5e-7, so the dead-time factor is split off to that
    accuracy: measured rho within 3e-7 and the prediction within 3e-8 of the stroke of the
    transfer-function design (bounds 1e-5 and 1e-6)."""
    r, _, y = run0
    ours = design_additive_ff(r, y, model=MODEL, controller=C, window=WINDOW)
    ss = design_additive_ff(
        r, y, model=control.ss(MODEL.full.to_control()), model_delay_free=control.ss(MODEL.delay_free.to_control()),
        controller=control.ss(C.to_control()), window=WINDOW,
    )
    np.testing.assert_allclose(ss.rho, ours.rho, rtol=0, atol=1e-5 * np.max(np.abs(ours.rho)))
    assert np.max(np.abs(ss.predict() - ours.predict())) < 1e-6 * np.max(np.abs(r))
    with pytest.raises(DDFFInputError, match="pure dead time"):  # a free model that is not the model's part
        design_additive_ff(r, y, model=control.ss(MODEL.full.to_control()),
                           model_delay_free=control.ss((0.9 * MODEL.delay_free).to_control()),
                           controller=C, window=WINDOW)


def test_apply_prediction_filter_direct():
    """apply_prediction_filter on its own: for the nominal (minimum-phase) prediction filter
    it is the causal filter. Against scipy's own sections (zpk2sos of the filter's zeros
    and poles, sosfilt, the delay as a shift): 1e-12 of the peak. Against lfilter on the
    polynomial coefficients: 1e-6 (the high-order polynomial form itself loses digits:
    measured 3e-7). Several runs at once equal one by one bit for bit; M_ed outside the
    record, and a label (deprecated, ignored), are named."""
    import scipy.signal as sg

    from ddff.additive import apply_prediction_filter, prediction_filter

    filt = prediction_filter(MODEL, C)
    rng = np.random.default_rng(3)
    y0 = np.cumsum(rng.standard_normal((2, 3000)), axis=1) * 1e-6
    ys = apply_prediction_filter(filt, y0, 2499)
    assert ys.shape == (2, 2500)
    d = filt.delay_samples
    sos = sg.zpk2sos(filt.zeros(), filt.poles(), filt.num[d] / filt.den[0])
    ref = np.concatenate([np.zeros((2, d)), sg.sosfilt(sos, y0[:, : 2500 - d], axis=-1)], axis=1)
    assert np.max(np.abs(ys - ref)) <= 1e-12 * np.max(np.abs(ref))
    poly = sg.lfilter(filt.num, filt.den, y0[:, :2500], axis=-1)
    assert np.max(np.abs(ys - poly)) <= 1e-6 * np.max(np.abs(poly))
    for j in range(2):
        assert np.array_equal(ys[j], apply_prediction_filter(filt, y0[j], 2499))
    with pytest.raises(DDFFInputError, match="m_ed=3000 is outside y0"):
        apply_prediction_filter(filt, y0, 3000)
    with pytest.warns(DeprecationWarning, match="label"):
        apply_prediction_filter(filt, y0[0], 10, label="run 0: ")


def test_prediction_miss_rms_of_the_design_and_of_its_file(run0):
    """AdditiveFFDesign.prediction_miss_rms of the validation run of a linear plant is ~0
    (the prediction is exact); on a perturbed run it is the window RMS of the perturbation,
    and FAFile.prediction_miss_rms of the design's FA.json gives the same figure."""
    from ddff.fafile import FAFile, fa_document
    from ddff.metrics import window_rms

    r, _, y = run0
    d = design_additive_ff(r, y, model=MODEL, controller=C, window=WINDOW)
    _, (_, y1) = _max_pred_error(d, d.rho)
    assert d.prediction_miss_rms(y1) <= 1e-9 * abs(r[-1])  # exact up to rounding (~1e-11 measured)
    bump = 1e-6 * np.sin(np.arange(y1.size) / 3.0)
    miss = d.prediction_miss_rms(y1 + bump)
    assert miss == pytest.approx(window_rms(bump, WINDOW), rel=1e-4)  # the rounding above, against 7e-7
    fa = FAFile(fa_document(d, r_prime=r))
    assert fa.prediction_miss_rms(y1 + bump, WINDOW) == pytest.approx(miss, rel=1e-9, abs=1e-15)
    with pytest.raises(DDFFInputError, match="fewer than the window's end"):
        d.prediction_miss_rms(y1[: WINDOW[1]])


@pytest.mark.parametrize("rel", [-1e-15, 1e-15])
def test_a_pole_on_the_unit_circle_to_round_off_is_causal_and_unstable(rel):
    """A pole on the unit circle to round-off gets the boundary's verdict on both sides:
    the bounded inverse keeps it causal (it was run backwards when computed at 1 + 1e-15,
    causally at 1 - 1e-15, and dropped at exactly 1), and the stability check of the
    nominal loop calls it unstable "(1 to round-off)" (a computed 1 - 1e-15 passed)."""
    from ddff.additive import _check_stable, apply_prediction_filter

    y0 = np.sin(np.linspace(0.0, 3.0, 400)) ** 2
    out = {}
    for r in (rel, 0.0):
        filt = DiscreteTF([1.0], np.real(np.poly([1.0 + r, 2.0])), DT)  # a pole at 2: two-sided
        out[r] = apply_prediction_filter(filt, y0, 299)
        with pytest.raises(UnstableLoopError, match=r"pole radius 1\.0+ >= 1 \(1 to round-off\)"):
            _check_stable(DiscreteTF([1.0], [1.0, -(1.0 + r)], DT), "the loop")
    np.testing.assert_allclose(out[rel], out[0.0], rtol=1e-9, atol=0)
    _check_stable(DiscreteTF([1.0], [1.0, -(1.0 - 1e-12)], DT), "the loop")  # 1e-12 inside: stable


@pytest.mark.parametrize("rel", [-1e-15, 1e-15])
def test_rank_and_unit_circle_limits_to_round_off(rel):
    """A condition number at RANK_TOL to its round-off (n eps RANK_TOL of it relative:
    the SVD's smallest singular value is good to n eps of the largest) is at it, rank
    deficient; 5 % below is not. A prediction pole exactly 1e-6 from the unit circle (the
    gap) is invertible, on both sides of it to round-off; 1e-12 closer, refused."""
    from ddff._lstsq import RANK_TOL, rank_deficient
    from ddff.additive import _check_invertible, _check_rank

    assert rank_deficient(RANK_TOL * (1.0 + rel), 8) and rank_deficient(RANK_TOL * (1.0 - 1e-3), 8)
    assert not rank_deficient(RANK_TOL * 0.95, 8) and rank_deficient(np.nan, 8)
    assert rank_deficient(np.array([RANK_TOL * (1.0 + rel), 1e3]), 8).tolist() == [True, False]
    with pytest.raises(RankDeficientError, match=r"condition number 1e\+13 >= 1e\+13( to its round-off)?\)"):
        _check_rank(False, RANK_TOL * (1.0 + rel), n=8)
    _check_invertible(DiscreteTF([1.0], [1.0, -(1.0 + 1e-6 * (1.0 + rel))], DT), "filt", "this case")
    with pytest.raises(UnstableLoopError, match="has a zero on the unit circle"):
        _check_invertible(DiscreteTF([1.0], [1.0, -(1.0 + 1e-6 * (1.0 - 1e-6))], DT), "filt", "this case")
