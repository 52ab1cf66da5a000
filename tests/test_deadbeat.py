"""Tests of the deadbeat model-based FF (ddff.deadbeat, Sect. II-D)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import signal

from ddff.deadbeat import DEFAULT_SHAPING_BANDS, Band, DeadbeatFF, deadbeat_ff, min_settling_samples
from ddff.errors import DDFFInputError
from ddff.plant import ModalPlant, Mode
from ddff.systems import DelayedSystem, DiscreteTF

DT = 20e-6
# (name, stroke_rad, settling_samples): docs/paper-notes.md, "Conditions (Table I)"
CONDITIONS = [("C1", 0.5e-3, 24), ("C2", 1.0e-3, 32), ("C3", 2.0e-3, 36)]


@pytest.fixture(scope="module")
def model() -> DelayedSystem:
    return ModalPlant().discretize(DT)


@pytest.fixture(scope="module")
def designs(model: DelayedSystem) -> dict[str, DeadbeatFF]:
    return {name: deadbeat_ff(model, y_r, n_s) for name, y_r, n_s in CONDITIONS}


def _check_deadbeat(ff: DeadbeatFF, model: DelayedSystem) -> None:
    """The deadbeat identities every design must satisfy."""
    y_r, n_s = ff.stroke_rad, ff.settling_samples
    # r and r' reach Y_r at N_s and stay there: the requirement is 1e-12 relative
    assert np.max(np.abs(ff.r[n_s:] / y_r - 1.0)) <= 1e-12
    assert np.max(np.abs(ff.r_prime[n_s:] / y_r - 1.0)) <= 1e-12
    # u_mff has finite support, exactly zero afterwards; it sums to zero (double pole)
    # to rounding: 1e-12 of sum |u| leaves room for the cancellation in A_1 * x
    assert ff.u_mff_length == ff.x.size + model.full.den.size - 2
    assert np.all(ff.u_mff[ff.u_mff_length :] == 0.0)
    assert ff.u_mff[ff.u_mff_length - 1] != 0.0
    assert abs(np.sum(ff.u_mff)) <= 1e-12 * np.sum(np.abs(ff.u_mff))
    # constraint B(1) sum(x) = 1, to rounding
    assert np.sum(model.full.num) * np.sum(ff.x) == pytest.approx(1.0, rel=1e-12)
    # u_mff = F_m r_c with r_c a step of height Y_r (Fig. 3)
    step = np.full(ff.horizon, y_r)
    assert np.max(np.abs(ff.fm.filter(step) - ff.u_mff)) <= 1e-12 * ff.peak_u_mff


@pytest.mark.parametrize("name", [c[0] for c in CONDITIONS])
def test_deadbeat_identities_for_paper_conditions(name, designs, model):
    ff = designs[name]
    _check_deadbeat(ff, model)
    assert ff.horizon == ff.settling_samples + 200
    # r settles exactly at N_s, not before (deadbeat in N_s samples, not fewer)
    assert abs(ff.r[ff.settling_samples - 1] / ff.stroke_rad - 1.0) > 1e-6
    assert ff.x.size == ff.settling_samples - min_settling_samples(model) + 1


@pytest.mark.parametrize("name", [c[0] for c in CONDITIONS])
def test_r_and_r_prime_equal_model_outputs(name, designs, model):
    # Independent check: filter u_mff through P~ and P~' (lfilter on the exact,
    # marginally stable coefficients). Rounding accumulates in the double integrator,
    # hence 1e-8 of the stroke rather than 1e-12.
    ff = designs[name]
    assert np.max(np.abs(model.full.filter(ff.u_mff) - ff.r)) <= 1e-8 * ff.stroke_rad
    assert np.max(np.abs(model.delay_free.filter(ff.u_mff) - ff.r_prime)) <= 1e-8 * ff.stroke_rad


@pytest.mark.parametrize("name", [c[0] for c in CONDITIONS])
def test_fm_equals_a_times_x(name, designs, model):
    # F_m(z) = A(z) X(z) (docs/paper-notes.md); the library builds it as (1 - z^-1) u_mff / Y_r.
    # conv(A, x) cancels ~4 digits (x is large and alternating), so compare to 1e-9
    ff = designs[name]
    ax = np.convolve(model.full.den, ff.x)
    ax = np.r_[ax, np.zeros(max(0, ff.fm.num.size - ax.size))]
    fm = np.r_[ff.fm.num, np.zeros(ax.size - ff.fm.num.size)]
    assert np.max(np.abs(fm - ax)) <= 1e-9 * np.max(np.abs(ax))
    f = np.array([100.0, 1000.0, 2925.0, 6053.0, 20000.0])
    expected = np.polyval(ax[::-1], np.exp(-2j * np.pi * f * DT))
    np.testing.assert_allclose(ff.freqresp(f), expected, rtol=1e-6, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("name", [c[0] for c in CONDITIONS])
def test_default_fm_has_notches_at_resonances(name, designs):
    # Fig. 4: F_m suppresses 2.9 and 6.0 kHz; the defaults were chosen for >= 20 dB
    ff = designs[name]
    for band in DEFAULT_SHAPING_BANDS:
        assert ff.notch_depth_db(band.center_hz, band.width_hz) >= 20.0


def test_fm_is_a_differentiator_at_low_frequency(designs):
    # F_m(1) = A(1) X(1) = 0 and F_m ~ 1/P~ ~ s^2 at low frequency: +40 dB/decade. Not exact:
    # the higher-order terms of F_m bend the slope by ~f^2 (measured -0.0186 dB over 10-100 Hz,
    # -1.9e-4 dB over 1-10 Hz); 0.05 dB is 2.7x that, deterministic
    ff = designs["C1"]
    g = np.abs(ff.freqresp([10.0, 100.0]))
    assert 20 * np.log10(g[1] / g[0]) == pytest.approx(40.0, abs=0.05)


def test_x_is_the_constrained_minimiser_of_a_brute_force_cost(model):
    # Independent dense formulation: build u_mff and W_i u_mff column by column with
    # lfilter over a horizon long enough for the band-pass tails to die out (the
    # library uses exact Lyapunov autocorrelations instead), then solve the KKT system.
    n_s, bands = 28, DEFAULT_SHAPING_BANDS
    ff = deadbeat_ff(model, 1e-3, n_s)
    n_x = ff.x.size
    long = 4000  # slowest band pole decays as exp(-pi * 500 Hz * t): 1e-27 after 80 ms
    a, b = model.full.den, model.full.num
    cols_u, cols_du = [], []
    for j in range(n_x):
        e = np.zeros(long)
        e[j] = 1.0
        du = signal.lfilter(a, [1.0], e)
        cols_du.append(du)
        cols_u.append(np.cumsum(du))
    u, du = np.array(cols_u).T, np.array(cols_du).T
    u[ff.u_mff_length :] = 0.0  # the exact support (cumsum leaves ~1e-15 residue)
    h = du.T @ du
    for band in bands:
        w = band.tf(DT)
        wu = signal.lfilter(w.num, w.den, u, axis=0)
        h += band.weight * wu.T @ wu
    kkt = np.block([[2 * h, np.full((n_x, 1), np.sum(b))], [np.full((1, n_x), np.sum(b)), 0.0]])
    rhs = np.r_[np.zeros(n_x), 1.0]
    x_ref = np.linalg.solve(kkt, rhs)[:n_x]
    # cond(H) ~ 1e8: agreement to ~1e-6 of the largest coefficient is what rounding allows
    assert np.max(np.abs(ff.x - x_ref)) <= 1e-6 * np.max(np.abs(x_ref))


def test_signals_scale_with_stroke_and_x_does_not(model):
    a = deadbeat_ff(model, 0.5e-3, 30)
    b = deadbeat_ff(model, 2.0e-3, 30)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_allclose(b.u_mff, 4.0 * a.u_mff, rtol=1e-14, atol=0.0)
    assert b.peak_u_mff == pytest.approx(4.0 * a.peak_u_mff, rel=1e-14)


def test_minimum_settling_time_gives_a_single_coefficient(model):
    n_min = min_settling_samples(model)
    # the index of the last nonzero numerator coefficient of P~ (leading zeros count)
    assert n_min == int(np.flatnonzero(model.full.num)[-1])
    ff = deadbeat_ff(model, 1e-3, n_min)
    assert ff.x.size == 1
    assert ff.x[0] == pytest.approx(1.0 / np.sum(model.full.num), rel=1e-12)
    _check_deadbeat(ff, model)


def test_jerk_only_and_bands_only_designs(model):
    jerk_only = deadbeat_ff(model, 1e-3, 30, shaping_bands=())
    bands_only = deadbeat_ff(model, 1e-3, 30, jerk_weight=0.0)
    for ff in (jerk_only, bands_only):
        _check_deadbeat(ff, model)
    assert jerk_only.condition_number > 0.0 and np.isfinite(bands_only.condition_number)


def test_integer_dead_time_counts_leading_zeros_in_deg_b():
    # z^-2 dead time: B = z^-2 B', so deg B = deg B' + 2 and r' settles 2 samples early
    model = ModalPlant(dead_time_s=40e-6).discretize(DT, dead_time="integer")
    assert model.full.delay_samples == 2
    assert min_settling_samples(model) == model.delay_free.num.size - 1 + 2
    ff = deadbeat_ff(model, 1e-3, 30)
    _check_deadbeat(ff, model)
    assert np.max(np.abs(ff.r_prime[28:] / 1e-3 - 1.0)) <= 1e-12
    np.testing.assert_allclose(ff.r[2:], ff.r_prime[:-2], rtol=0, atol=1e-15)


def test_random_settings_are_deadbeat():
    rng = np.random.default_rng(20240611)
    methods = ["thiran", "integer+thiran", "pade", "integer"]
    for trial in range(12):
        f1 = rng.uniform(1500.0, 4000.0)
        modes = (
            Mode(f1, rng.uniform(0.003, 0.05), rng.uniform(-1.0, 1.0)),
            Mode(rng.uniform(1.5, 3.0) * f1, rng.uniform(0.003, 0.05), rng.uniform(-2.0, 1.0)),
        )
        plant = ModalPlant(dead_time_s=rng.uniform(5e-6, 50e-6), modes=modes)
        model = plant.discretize(DT, dead_time=methods[trial % 4])
        n_s = int(rng.integers(min_settling_samples(model), 60))
        bands = tuple(
            Band(m.freq_hz, rng.uniform(50.0, 0.3 * m.freq_hz), rng.uniform(0.0, 300.0))
            for m in modes
            if m.freq_hz < 20000.0
        )
        ff = deadbeat_ff(
            model,
            rng.uniform(1e-4, 5e-3),
            n_s,
            jerk_weight=rng.uniform(0.1, 10.0),
            shaping_bands=bands,
            horizon=n_s + int(rng.integers(1, 50)),
        )
        _check_deadbeat(ff, model)


def test_result_is_frozen_and_read_only(designs):
    ff = designs["C1"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        ff.stroke_rad = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        ff.u_mff[0] = 0.0
    assert "notch at 2925 Hz" in ff.summary()
    assert ff.time_s[1] == DT and ff.target_settling_s == pytest.approx(0.48e-3)


# ------------------------------------------------------------------ bad settings
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"settling_samples": 6}, "settling_samples=6 is shorter than the model allows"),
        ({"settling_samples": 0}, "settling_samples"),
        ({"settling_samples": 24.5}, "settling_samples"),
        ({"stroke_rad": 0.0}, "stroke_rad"),
        ({"stroke_rad": -1e-3}, "stroke_rad"),
        ({"jerk_weight": -1.0}, "jerk_weight"),
        ({"jerk_weight": float("nan")}, "jerk_weight"),
        ({"shaping_bands": (Band(2925.0, 500.0, 1.0), Band(24900.0, 500.0, 1.0))}, r"shaping_bands\[1\]"),
        ({"shaping_bands": ("2925",)}, r"shaping_bands\[0\] must be a Band"),
        ({"shaping_bands": 3}, "shaping_bands must be a sequence"),
        ({"jerk_weight": 0.0, "shaping_bands": ()}, "cost is empty"),
        ({"horizon": 20}, "horizon=20 is too short"),
    ],
)
def test_bad_settings_raise_naming_the_argument(model, kwargs, match):
    args = {"stroke_rad": 1e-3, "settling_samples": 24, **kwargs}
    with pytest.raises(DDFFInputError, match=match):
        deadbeat_ff(model, args.pop("stroke_rad"), args.pop("settling_samples"), **args)


@pytest.mark.parametrize(
    ("args", "match"),
    [((2925.0, 500.0, -1.0), "weight"), ((0.0, 500.0, 1.0), "center_hz"), ((2925.0, 0.0, 1.0), "width_hz")],
)
def test_bad_band_raises(args, match):
    with pytest.raises(DDFFInputError, match=match):
        Band(*args)


def test_model_must_be_a_delayed_system_with_a_rigid_body(model):
    with pytest.raises(DDFFInputError, match="model must be a DelayedSystem"):
        deadbeat_ff(model.full, 1e-3, 24)  # type: ignore[arg-type]
    no_integrator = DelayedSystem(DiscreteTF([0.0, 0.1], [1.0, -0.9], DT), DiscreteTF([1.0], [1.0], DT))
    with pytest.raises(DDFFInputError, match="no pole at z = 1"):
        deadbeat_ff(no_integrator, 1e-3, 24)


def test_notch_depth_checks_its_flanks(designs):
    with pytest.raises(DDFFInputError, match="flanks"):
        designs["C1"].notch_depth_db(20000.0, 3000.0)


@pytest.mark.parametrize("rel", [-1e-15, 0.0, 1e-15])
def test_a_numerator_zero_at_one_to_round_off_is_refused(rel):
    """B(1) = 0.3 - 0.1 - 0.2 is 0 to round-off (5.6e-17 or, a coefficient perturbed by
    1e-15, -3e-16): the design divides by it. With one rounding it gave u_mff peaks of
    4e11 V, with another 'lost to rounding'; now it is refused as the zero it is, every time."""
    from ddff.errors import RankDeficientError

    dt = 20e-6
    free = DiscreteTF([0.0, 0.3 * (1.0 + rel), -0.1, -0.2], [1.0, -2.0, 1.0], dt)
    model = DelayedSystem(free, DiscreteTF([0.0, 1.0], [1.0], dt))
    with pytest.raises(RankDeficientError, match=r"^the model's numerator B cancels at z = 1 to round-off"):
        deadbeat_ff(model, 1e-3, 10)
