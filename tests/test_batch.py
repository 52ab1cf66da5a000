"""Batch design (ddff.batch): equal to the single-run API run by run, grouping, errors.

The batch runs the same code as the single-run design (prediction filter along the last
axis, ``ddff._lstsq`` on a stack), so rho agrees to rounding (1e-12 relative is the
bound; measured ~3e-16). The predicted cost is a small difference of large terms
(alternating FIR taps ~1e8): the batch takes it from the R factor, the single run from
the residual vector, and the two agree to ~1e-8 relative (bound 1e-6).
"""

from __future__ import annotations

import warnings

import control
import numpy as np
import pytest

from _truth import DT, MODEL, TRUE, U_MFF, WINDOW, C, simulate_loop_mp
from ddff import DDFFInputError, DiscreteTF, RankDeficientError, SampleTimeError, UnstableLoopError
from ddff import _lstsq as lstsq
from ddff.additive import PredictionAccuracyWarning, design_additive_ff
from ddff.batch import BatchDesign, design_additive_ff_batch
from ddff.feedback import default_feedback

# The exactness bench's reference r = P~ u_mff rings at the model's lightly damped modes
# to the end of the record (its u_mff is a smooth pulse, not a deadbeat design), which the
# data checks rightly warn about; here that is the point of the bench, not a defect.
pytestmark = pytest.mark.filterwarnings("ignore::ddff.errors.DataWarning")


@pytest.fixture(scope="module")
def runs():
    """Five learning runs: one exact (60-digit) run, four with scaled error and noise."""
    r, _, y = simulate_loop_mp(TRUE.full, C, MODEL, U_MFF)
    rng = np.random.default_rng(3)
    ys = [y] + [r + (y - r) * (0.7 + 0.2 * k) + 2e-8 * rng.standard_normal(y.size) for k in range(4)]
    return r, np.vstack(ys)


def _assert_same_design(batch, i, single, cost_rtol=1e-6):
    d = batch.design(i)
    np.testing.assert_allclose(batch.rho[i], single.rho, rtol=1e-12, atol=1e-12 * np.max(np.abs(single.rho)))
    np.testing.assert_allclose(d.rho, single.rho, rtol=1e-12, atol=1e-12 * np.max(np.abs(single.rho)))
    np.testing.assert_allclose(d.y_s, single.y_s, rtol=0, atol=1e-15 * np.max(np.abs(single.y_s)))
    np.testing.assert_array_equal(d.q.shape, single.q.shape)
    np.testing.assert_allclose(d.q, single.q, rtol=0, atol=1e-15 * np.max(np.abs(single.q)))
    # y_hat sums taps ~1e8 times data ~1e-3: its rounding is ~1e-11 of the stroke
    np.testing.assert_allclose(d.predict(), single.predict(), rtol=0, atol=1e-10 * np.max(np.abs(single.r)))
    assert d.condition_number == pytest.approx(single.condition_number, rel=1e-10)
    assert d.condition_number_normal == pytest.approx(single.condition_number_normal, rel=1e-8)
    assert d.cost == pytest.approx(single.cost, rel=cost_rtol)
    assert d.cost0 == pytest.approx(single.cost0, rel=1e-14)
    assert d.window == single.window and d.dt == single.dt and d.basis.kind == single.basis.kind


@pytest.mark.parametrize("basis", ["fir", "difference"])
def test_each_run_equals_the_single_run_design(runs, basis):
    r, ys = runs
    out = design_additive_ff_batch(r, ys, model=MODEL, controller=C, window=WINDOW, basis=basis)
    assert isinstance(out, BatchDesign) and len(out) == out.n_runs == 5
    assert out.rho.shape == (5, 8) and out.cost.shape == out.condition_number.shape == (5,)
    for i in range(5):
        single = design_additive_ff(r, ys[i], model=MODEL, controller=C, window=WINDOW, basis=basis)
        _assert_same_design(out, i, single)
        assert out.condition_number_normal[i] == pytest.approx(single.condition_number_normal, rel=1e-8)
    np.testing.assert_allclose(out.predicted_rms, np.sqrt(out.cost / out.n_window))
    assert np.all(out.predicted_rms < out.measured_rms)
    assert out.predict().shape == (5, 125) and out.predict(out.rho0).shape == (5, 125)
    np.testing.assert_allclose(out.predict(out.rho0), ys[:, :125], rtol=0, atol=0)
    assert "5 designs" in str(out)


def test_shared_reference_equals_per_run_reference(runs):
    r, ys = runs
    a = design_additive_ff_batch(r, ys, model=MODEL, controller=C, window=WINDOW)
    b = design_additive_ff_batch(np.tile(r, (5, 1)), ys, model=MODEL, controller=C, window=WINDOW)
    np.testing.assert_array_equal(a.rho, b.rho)
    np.testing.assert_array_equal(a.r, b.r)


def test_one_model_and_controller_per_run_grouped(runs, monkeypatch):
    """Runs with equal systems share one prediction filter, found by coefficients too."""
    import ddff.additive as batch_mod

    r, ys = runs
    c2 = default_feedback(DT) * 0.8  # a different controller (still stabilising)
    c_copy = DiscreteTF(C.num.copy(), C.den.copy(), DT)  # same coefficients as C, another object
    ctrls = [C, c2, C, c_copy, c2]
    calls = []
    real = batch_mod.prediction_filter
    monkeypatch.setattr(batch_mod, "prediction_filter", lambda *a: calls.append(a) or real(*a))
    out = design_additive_ff_batch(r, ys, model=[MODEL] * 5, controller=ctrls, window=WINDOW)
    assert len(calls) == 2  # C (and its copy) and c2
    for i in range(5):
        single = design_additive_ff(r, ys[i], model=MODEL, controller=ctrls[i], window=WINDOW)
        np.testing.assert_allclose(out.rho[i], single.rho, rtol=1e-12, atol=1e-12 * np.max(np.abs(single.rho)))
    calls.clear()
    design_additive_ff_batch(r, ys, model=MODEL, controller=C, window=WINDOW)
    assert len(calls) == 1  # one model and controller: one filter for the whole batch


def test_python_control_models_per_run(runs):
    r, ys = runs
    full, free = MODEL.full.to_control(), MODEL.delay_free.to_control()
    out = design_additive_ff_batch(r, ys[:2], model=[full, full], model_delay_free=free, controller=C, window=WINDOW)
    ref = design_additive_ff_batch(r, ys[:2], model=MODEL, controller=C, window=WINDOW)
    np.testing.assert_allclose(out.rho, ref.rho, rtol=3e-10)  # as test_additive: rounding of the split


def test_rho0_per_run_including_non_minimum_phase(runs):
    """rho0 = 0.1 rho* (causal inverse) and 0.8 rho* (anti-causal part) in one batch."""
    r, _, _ = simulate_loop_mp(TRUE.full, C, MODEL, U_MFF)
    d0 = design_additive_ff(r, runs[1][0], model=MODEL, controller=C, window=WINDOW)
    rho0 = np.vstack([0.1 * d0.rho, 0.8 * d0.rho, np.zeros(8)])
    ys = np.vstack(
        [simulate_loop_mp(TRUE.full, C, MODEL, U_MFF, d0.basis.tf(p, DT))[2] for p in rho0[:2]] + [runs[1][0]]
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error", PredictionAccuracyWarning)
        out = design_additive_ff_batch(r, ys, model=MODEL, controller=C, window=WINDOW, rho0=rho0)
    for i in range(3):
        single = design_additive_ff(r, ys[i], model=MODEL, controller=C, window=WINDOW, rho0=rho0[i])
        _assert_same_design(out, i, single)
    # the optimum is a property of the plant: every run returns rho*
    np.testing.assert_allclose(out.rho, np.tile(d0.rho, (3, 1)), rtol=1e-8)


def test_long_windows_are_blocked_like_the_single_run(monkeypatch):
    """Windows longer than a block go run by run through the blocked (TSQR) factorisation."""
    import ddff.additive as batch_mod

    monkeypatch.setattr(lstsq, "BLOCK_ROWS", 64)
    monkeypatch.setattr(batch_mod, "BLOCK_ROWS", 64)
    monkeypatch.setattr(lstsq, "_CHUNK_ROWS", 16)
    rng = np.random.default_rng(0)
    m = 700
    ys = np.cumsum(rng.standard_normal((2, m)), axis=1) * 1e-9
    ys -= ys[:, :1]  # at rest at t = 0
    rs = ys + 1e-9 * np.hstack([np.zeros((2, 1)), rng.standard_normal((2, m - 1))])
    out = design_additive_ff_batch(rs, ys, model=MODEL, controller=C, window=(10, m - 1))
    for i in range(2):
        single = design_additive_ff(rs[i], ys[i], model=MODEL, controller=C, window=(10, m - 1))
        np.testing.assert_allclose(out.rho[i], single.rho, rtol=1e-12, atol=1e-12 * np.max(np.abs(single.rho)))
    monkeypatch.undo()
    direct = design_additive_ff_batch(rs, ys, model=MODEL, controller=C, window=(10, m - 1))
    # TSQR and one QR differ by rounding only (cond of this FIR problem ~1e4)
    np.testing.assert_allclose(out.rho, direct.rho, rtol=1e-9, atol=1e-9 * np.max(np.abs(direct.rho)))


def test_stacked_solver_against_dense_reference():
    """_lstsq on a stack vs lstsq on an explicit null-space basis, well-conditioned data."""
    rng = np.random.default_rng(1)
    w = rng.standard_normal((6, 40, 5)) * np.array([1.0, 10.0, 1e-3, 5.0, 1e2])
    b = rng.standard_normal((6, 40))
    g = np.array([1.0, 1.0, 1.0, 1.0, 1.0])
    rho, cond, zero, r_w = lstsq.solve_constrained(w, b, g)
    z = np.linalg.svd(g[None, :])[2][1:].T  # orthonormal null space of g
    for j in range(6):
        theta = np.linalg.lstsq(w[j] @ z, b[j], rcond=None)[0]
        np.testing.assert_allclose(rho[j], z @ theta, rtol=1e-12, atol=1e-12)
        a = w[j] @ z
        eq = a / np.linalg.norm(a, axis=0)
        assert cond[j] == pytest.approx(np.linalg.cond(eq), rel=1e-10)
        assert lstsq.condition_number_normal(r_w[j]) == pytest.approx(np.linalg.cond(w[j]) ** 2, rel=1e-10)
        resid = b[j] - w[j] @ rho[j]
        hp = lstsq.reflector(g)[0]
        r_a = lstsq.augmented_r(w[j], b[j], hp)
        assert lstsq.residual_norm2(r_a, rho[j], hp) == pytest.approx(resid @ resid, rel=1e-12)
    assert not zero.any() and np.all(np.abs(rho @ g) < 1e-14 * np.max(np.abs(rho)))


def test_results_are_read_only(runs):
    r, ys = runs
    out = design_additive_ff_batch(r, ys[:2], model=MODEL, controller=C, window=WINDOW)
    with pytest.raises(ValueError):
        out.rho[0, 0] = 1.0
    with pytest.raises(ValueError):
        out.condition_number_normal[0] = 1.0
    d = out.design(-1)
    with pytest.raises(ValueError):  # a single design shares the batch's read-only arrays
        d.rho[0] = 1.0
    with pytest.raises(ValueError):
        d.y_s[0] = 1.0


class TestBadInput:
    def _ok(self, n=3):
        r = MODEL.full.filter(U_MFF)
        return r, np.vstack([r * (0.95 + 0.02 * k) + 1e-6 for k in range(n)])

    def _call(self, r, y, **kw):
        args = dict(model=MODEL, controller=C, window=WINDOW)
        args.update(kw)
        return design_additive_ff_batch(r, y, **args)

    @pytest.mark.parametrize("bad", [np.nan, np.inf])
    def test_non_finite_names_run_and_sample(self, bad):
        r, y = self._ok()
        y[2, 50] = bad
        with pytest.raises(DDFFInputError, match=r"y_mot\[2\] must be finite, got .* at sample 50"):
            self._call(r, y)
        r2 = np.tile(r, (3, 1))
        r2[1, 7] = bad
        with pytest.raises(DDFFInputError, match=r"r\[1\] must be finite"):
            self._call(r2, self._ok()[1])

    @pytest.mark.parametrize(
        ("r_shape", "y_shape", "match"),
        [
            ((200,), (200,), "y_mot must be 2-D"),
            ((200,), (3, 4, 200), "y_mot must be 2-D"),
            ((199,), (3, 200), "r must have the 200 samples"),
            ((2, 200), (3, 200), r"r must have shape \(runs, M\) = \(3, 200\)"),
        ],
    )
    def test_shapes(self, r_shape, y_shape, match):
        with pytest.raises(DDFFInputError, match=match):
            self._call(np.ones(r_shape), np.ones(y_shape))

    def test_per_run_sequences_of_wrong_length(self):
        r, y = self._ok()
        with pytest.raises(DDFFInputError, match=r"controller must be one system or a sequence of one per run \(3"):
            self._call(r, y, controller=[C, C])
        with pytest.raises(DDFFInputError, match="model must be one system"):
            self._call(r, y, model=[MODEL])

    def test_bad_run_is_named(self):
        r, y = self._ok()
        y[1] = 0.0
        with pytest.raises(DDFFInputError, match=r"run 1 \(of 3\): y_mot does not follow r"):
            self._call(r, y)

    def test_rank_deficient_run_is_named(self):
        r, y = self._ok()
        silent = [DiscreteTF([1.0], [1.0], DT), DiscreteTF([0.0], [1.0], DT)]
        with pytest.raises(RankDeficientError, match=r"run 0 \(of 3\): .*rank deficient"):
            self._call(r, y, basis=silent)

    def test_unstable_loop_of_one_run_is_named(self):
        r, y = self._ok()
        with pytest.raises(UnstableLoopError, match="run 2: the nominal loop"):
            self._call(r, y, controller=[C, C, C * 20.0])
        with pytest.raises(UnstableLoopError, match="^the nominal loop"):
            self._call(r, y, controller=C * 20.0)  # shared by all runs: the single-run message

    def test_sample_time_of_one_run(self):
        r, y = self._ok()
        with pytest.raises(SampleTimeError, match=r"controller\[1\]"):
            self._call(r, y, controller=[C, control.tf([1.0], [1.0, -0.5], 1e-4), C])

    def test_rho0_and_window(self):
        r, y = self._ok()
        with pytest.raises(DDFFInputError, match=r"rho0 must have shape \(N\+1,\) = \(8,\) or \(runs, N\+1\)"):
            self._call(r, y, rho0=np.zeros((2, 8)))
        with pytest.raises(DDFFInputError, match="rho0 must have N"):
            self._call(r, y, rho0=[1.0, -1.0])
        bad = np.zeros((3, 8))
        bad[1, 3] = np.nan
        with pytest.raises(DDFFInputError, match=r"rho0\[1\] must be finite"):
            self._call(r, y, rho0=bad)
        with pytest.raises(DDFFInputError, match="outside the data"):
            self._call(r, y, window=(24, 500))
        with pytest.raises(DDFFInputError, match="model_delay_free"):
            self._call(r, y, model=MODEL.full)

    def test_design_index(self):
        r, y = self._ok()
        out = self._call(r, y)
        with pytest.raises(DDFFInputError, match=r"i must be a run index in \[-3, 3\), got 3"):
            out.design(3)


@pytest.mark.parametrize("with_rho0", [False, True])
def test_long_fir_one_pass_path_equals_the_row_block_path(monkeypatch, with_rho0):
    """The long-window FIR path (Delta y_S columns, Fortran dgeqrf blocks, the small factor
    rotated to [W H_p, b]) against the general row-block path (W H_p formed from the data):
    rho to 1e-10 relative, the costs and condition numbers to 1e-9."""
    import ddff.additive as add

    rng = np.random.default_rng(4)
    m = 40_000
    y = np.cumsum(rng.standard_normal(m)) * 1e-9
    y -= y[0]
    r = y + 2e-9 * np.concatenate([[0.0], rng.standard_normal(m - 1)])
    rho0 = None
    if with_rho0:
        first = design_additive_ff(r, y, model=MODEL, controller=C, window=(24, m - 1))
        rho0 = 0.5 * first.rho
    fast = design_additive_ff(r, y, model=MODEL, controller=C, window=(24, m - 1), rho0=rho0)
    called = []
    real = add._r_factor_fir_long
    monkeypatch.setattr(add, "_r_factor_fir_long", lambda *a: called.append(1) or real(*a))
    design_additive_ff(r, y, model=MODEL, controller=C, window=(24, m - 1), rho0=rho0)
    assert called  # the fast path is the one taken
    monkeypatch.setattr(add, "_LONG_FIR_FAST", False)
    ref = design_additive_ff(r, y, model=MODEL, controller=C, window=(24, m - 1), rho0=rho0)
    np.testing.assert_allclose(fast.rho, ref.rho, rtol=0, atol=1e-10 * np.max(np.abs(ref.rho)))
    np.testing.assert_allclose(fast.cost, ref.cost, rtol=1e-9)
    np.testing.assert_allclose(fast.condition_number, ref.condition_number, rtol=1e-9)
    np.testing.assert_allclose(fast.condition_number_normal, ref.condition_number_normal, rtol=1e-9)
    np.testing.assert_allclose(fast.cost0, ref.cost0, rtol=1e-12)  # J(rho0) from the R factor, or summed
    np.testing.assert_allclose(fast.predict(), ref.predict(), rtol=0, atol=1e-12 * np.max(np.abs(y)))


@pytest.mark.parametrize("extra", [0, 5, 9])
def test_long_fir_path_with_a_short_last_block(monkeypatch, extra):
    """A window whose last block has fewer rows than the factor (5 < N + 2) or exactly as
    many: its rows join the stack as they are; rho equals the row-block path's (1e-10)."""
    import ddff.additive as add

    rng = np.random.default_rng(5)
    m = 24 + 3 * add._FIR_BLOCK_ROWS + extra
    y = np.cumsum(rng.standard_normal(m)) * 1e-9
    y -= y[0]
    r = y + 2e-9 * np.concatenate([[0.0], rng.standard_normal(m - 1)])
    fast = design_additive_ff(r, y, model=MODEL, controller=C, window=(24, m - 1))
    monkeypatch.setattr(add, "_LONG_FIR_FAST", False)
    ref = design_additive_ff(r, y, model=MODEL, controller=C, window=(24, m - 1))
    np.testing.assert_allclose(fast.rho, ref.rho, rtol=0, atol=1e-10 * np.max(np.abs(ref.rho)))
    np.testing.assert_allclose(fast.cost0, ref.cost0, rtol=1e-12)


def test_long_record_design_keeps_views_and_refuses_changed_inputs():
    """A long record's design holds read-only views of the caller's r and y_mot (no
    copies: the design's floor); a later change to either array makes every prediction a
    DDFFInputError instead of a silently wrong answer; unchanged, predictions work. The
    batch design and its single designs are guarded the same way; a short record keeps
    copies (no guard)."""
    rng = np.random.default_rng(6)
    m = 40_000
    y = np.cumsum(rng.standard_normal(m)) * 1e-9
    y -= y[0]
    r = y + 2e-9 * np.concatenate([[0.0], rng.standard_normal(m - 1)])
    d = design_additive_ff(r, y, model=MODEL, controller=C, window=(24, m - 1))
    assert d.inputs is not None and np.shares_memory(d.r, r) and np.shares_memory(d.y0, y)
    assert not d.r.flags.writeable and not d.y0.flags.writeable and r.flags.writeable
    before = d.predict().copy()
    np.testing.assert_array_equal(d.predict(), before)
    for arr, where in ((r, 0), (r, 30_000), (y, 5), (y, m - 1)):
        old = arr[where]
        arr[where] = old + 1e-12
        with pytest.raises(DDFFInputError, match="changed after the design"):
            d.predict()
        with pytest.raises(DDFFInputError, match="changed after the design"):
            d.predicted_error()
        arr[where] = old
    np.testing.assert_array_equal(d.predict(), before)  # restored: the same again
    # the same change to both (an offset) is seen too
    r += 1e-9
    y += 1e-9
    with pytest.raises(DDFFInputError, match="changed after the design"):
        d.predict()
    r -= 1e-9
    y -= 1e-9
    batch = design_additive_ff_batch(
        np.vstack([r, r]), np.vstack([y, y]), model=MODEL, controller=C, window=(24, m - 1)
    )
    assert batch.inputs is not None
    batch.predict()
    one = batch.design(1)
    one.predict()
    short = design_additive_ff(r[:2000], y[:2000], model=MODEL, controller=C, window=(24, 1999))
    assert short.inputs is None and not np.shares_memory(short.r, r)

    """The roughness check reads 16 pieces of a long record (not all of it): r and y_mot
    swapped in a 300,000-sample record still give the DataWarning; unswapped, none."""
    from ddff.errors import DataWarning
    from ddff.sanity import check_learning_runs

    rng = np.random.default_rng(2)
    m = 300_000
    t = np.arange(m)
    r = 1e-3 * (1.0 - np.exp(-t / 50.0))
    y = r + 1e-8 * rng.standard_normal(m)
    y[0] = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("error", DataWarning)
        check_learning_runs(r[None, :], y[None, :], (24, m - 1))
    with pytest.warns(DataWarning, match="swapped"):
        check_learning_runs(y[None, :], r[None, :], (24, m - 1))


@pytest.mark.parametrize("where", [3, 100, 30_000, 39_999])
@pytest.mark.parametrize("name", ["r", "y_mot"])
def test_long_record_non_finite_sample_is_the_usual_error(name, where):
    """A long record's y_mot is judged finite by the fingerprints the design takes anyway,
    r by its max and min (no extra pass over either): a NaN or an infinity anywhere is
    still the one message naming the array and the sample, before any other finding, and
    no numpy RuntimeWarning on the way."""
    rng = np.random.default_rng(6)
    m = 40_000
    y = np.cumsum(rng.standard_normal(m)) * 1e-9
    y -= y[0]
    r = y + 2e-9 * np.concatenate([[0.0], rng.standard_normal(m - 1)])
    for bad in (np.nan, np.inf):
        rr, yy = r.copy(), y.copy()
        (rr if name == "r" else yy)[where] = bad
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            with pytest.raises(DDFFInputError, match=rf"^{name} must be finite, got {bad} at sample {where} "):
                design_additive_ff(rr, yy, model=MODEL, controller=C, window=(24, m - 1))
    yy = y.copy()
    yy[-1] = np.inf  # after the window: not used, still refused
    with pytest.raises(DDFFInputError, match="y_mot must be finite, got inf at sample 39999"):
        design_additive_ff(r, yy, model=MODEL, controller=C, window=(24, m - 100))
