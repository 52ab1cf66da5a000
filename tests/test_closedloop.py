"""The closed-loop builder: the plant protocol, closed_loop_ss, loop_denominator, closed_loop_poles."""

from __future__ import annotations

import warnings

import control
import mpmath
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from ddff import DDFFInputError, DiscreteTF, ModalPlant, SampleTimeError
from ddff._exact import exact_poly, to_float
from ddff.closedloop import PlantStepper, SampledPlant, closed_loop_poles, closed_loop_ss, loop_denominator
from ddff.feedback import default_feedback
from ddff.loop import simulate_loop
from ddff.twin import GalvoTwin, TwinParams

DT = 20e-6
MODEL = ModalPlant().discretize(DT)
C = default_feedback(DT)


def match_poles(ours: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Distance of each of our poles to its counterpart in ``ref`` (one-to-one, the
    assignment that minimises the total distance); both sets must have the same size."""
    assert ours.size == ref.size
    d = np.abs(ours[:, None] - ref[None, :])
    i, j = linear_sum_assignment(d)
    return d[i, j]


def control_poles(plant_control, c: DiscreteTF) -> np.ndarray:
    """Poles of python-control's ``feedback(P C, 1)`` (a state-space P keeps it state space)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return control.feedback(plant_control * c.to_control(), 1).poles()


def root_condition(products, roots: np.ndarray) -> np.ndarray:
    """``kappa_i = sum_k abar_k |z_i|^(n-k) / |chi'(z_i)|`` for each root of the loop polynomial
    ``chi = sum prod`` (``abar``: the same products of the factors' |coefficients|): a
    perturbation of each coefficient by at most ``e`` times its ``abar_k`` (the rounding error
    of expanding the products in floating point) moves the simple root ``z_i`` by at most
    ``e kappa_i``, to first order. ``chi'(z_i) = a_0 prod_(j != i) (z_i - z_j)``, from the roots."""
    a0 = abs(to_float(exact_poly(products))[0])
    abar = to_float(exact_poly([[np.abs(f) for f in prod] for prod in products]))
    gaps = np.abs(roots[:, None] - roots[None, :]) + np.eye(roots.size)
    return np.polyval(abar, np.abs(roots)) / (a0 * np.prod(gaps, axis=1))


# ----------------------------------------------------------------------------- poles
@pytest.mark.parametrize("gain", [1.0, 4.0, 0.02])
def test_closed_loop_poles_match_python_control(gain):
    c = C * gain
    ref = control_poles(MODEL.full.to_control(), c)
    # python-control's poles are numpy.roots of the rounded, expanded polynomial, which
    # misplaces the poles clustered near z = 1: kappa (root_condition) up to 6.3e8 for the
    # default loop, 1.2e8 for x4, 6.3e9 for x0.02 (a real pole at 0.992 next to the
    # integrator's). Its coefficients are off by at most 0.63 eps abar_k (measured, both
    # dependency sets) and numpy.roots adds a backward error of the same order, so
    # tol = 2 eps max(kappa): 2.8e-7, 5.3e-8 and 2.8e-6. Measured, largest over the poles
    # (always the worst-conditioned one): 0.77, 0.83, 0.64 eps max(kappa) with numpy 1.24 /
    # python-control 0.10.0, and 0.48, 0.16, 0.88 with numpy 2.4 / python-control 0.10.2;
    # the error is the arithmetic's, its size varies with the numpy and LAPACK builds.
    # Ours are the exact polynomial's roots (next test).
    exact = closed_loop_poles(MODEL, c)
    kappa = root_condition(loop_denominator([MODEL.delay_free, MODEL.dead_time], c), exact)
    tol = 2 * np.finfo(float).eps * np.max(kappa)
    for plant in (MODEL, MODEL.full, MODEL.full.to_control()):
        ours = closed_loop_poles(plant, c)
        assert ours.dtype == complex and ours.size == 14
        assert np.max(match_poles(ours, ref)) < tol
    # the DelayedSystem's exact expansion factor by factor and that of its rounded
    # product differ by the product's rounding only (measured 3e-14)
    assert np.max(match_poles(closed_loop_poles(MODEL, c), closed_loop_poles(MODEL.full, c))) < 1e-12


@pytest.mark.filterwarnings("ignore:Descending:DeprecationWarning")  # mpmath >= 1.4 prefers asc=True
@pytest.mark.parametrize("gain", [1.0, 0.02])
def test_closed_loop_poles_are_the_exact_roots(gain):
    """Against mpmath.polyroots at 60 digits on the exactly expanded polynomial: the
    same doubles (measured: identical; a few ulps allowed)."""
    c = C * gain
    chi = exact_poly(loop_denominator([MODEL.delay_free, MODEL.dead_time], c))
    with mpmath.workdps(60):
        roots = mpmath.polyroots([mpmath.mpf(v.numerator) / v.denominator for v in chi], maxsteps=500, extraprec=300)
        ref = np.array([complex(r) for r in roots])
    assert np.max(match_poles(closed_loop_poles(MODEL, c), ref)) < 1e-15


def test_twin_poles_are_the_closed_loop_state_space_eigenvalues():
    twin = GalvoTwin(TwinParams().linear())
    ours = closed_loop_poles(twin, C)
    np.testing.assert_array_equal(ours, np.linalg.eigvals(closed_loop_ss(twin.linear_ss(), C)[0]))
    # python-control's eigenvalues of its own realisation of the loop: measured 5.7e-12
    ref = control_poles(twin.to_control()[0, 0], C)
    assert np.max(match_poles(ours, ref)) < 5e-11
    assert np.all(np.abs(ours) < 1.0)


def test_poles_at_the_origin_are_kept():
    """C = 0.2 (1 + z^-1) / (1 + 0.4 z^-1), P = z^-1 / (1 - 0.5 z^-1): the trailing
    coefficient of A_c A_p + B_c B_p cancels exactly, which puts a pole at z = 0."""
    p = DiscreteTF([0.0, 1.0], [1.0, -0.5], DT)
    c = DiscreteTF([0.2, 0.2], [1.0, 0.4], DT)
    ours = closed_loop_poles(p, c)
    assert ours.size == 2
    np.testing.assert_allclose(np.sort_complex(ours), [-0.1, 0.0], atol=1e-15)
    np.testing.assert_allclose(np.sort_complex(control_poles(p.to_control(), c)), [-0.1, 0.0], atol=1e-15)


def test_loop_denominator_structure_and_expansion():
    dead, free = MODEL.dead_time, MODEL.delay_free
    prods = loop_denominator([free, dead], C)
    assert len(prods) == 2 and [len(p) for p in prods] == [3, 3]
    for got, want in zip(prods[0], (C.den, free.den, dead.den), strict=True):
        np.testing.assert_array_equal(got, want)
    for got, want in zip(prods[1], (C.num, free.num, dead.num), strict=True):
        np.testing.assert_array_equal(got, want)
    # a small case by hand: P = 0.5 z^-1 / (1 - z^-1), C = 2: 1 - z^-1 + z^-1 = 1
    p = DiscreteTF([0.0, 0.5], [1.0, -1.0], DT)
    assert to_float(exact_poly(loop_denominator([p], DiscreteTF([2.0], [1.0], DT)))).tolist() == [1.0]


@pytest.mark.parametrize(
    ("call", "exc", "match"),
    [
        (lambda: loop_denominator([], C), DDFFInputError, "at least one"),
        (lambda: loop_denominator(MODEL.full, C), DDFFInputError, "sequence of DiscreteTF"),
        (lambda: loop_denominator([MODEL.full, "x"], C), DDFFInputError, r"plant_factors\[1\]"),
        (lambda: loop_denominator([MODEL.full], MODEL), DDFFInputError, "controller must be a DiscreteTF"),
        (lambda: loop_denominator([default_feedback(1e-5)], C), SampleTimeError, "plant_factors"),
        (lambda: closed_loop_poles("plant", C), DDFFInputError, "plant must be a SampledPlant"),
        (lambda: closed_loop_poles(C, GalvoTwin()), DDFFInputError, "the plant is the first argument"),
        (lambda: closed_loop_poles(MODEL, None), DDFFInputError, "controller must be"),
        (lambda: closed_loop_poles(GalvoTwin(dt=1e-5), C), SampleTimeError, "sample time"),
        (lambda: closed_loop_poles(MODEL, default_feedback(1e-5)), SampleTimeError, "sample time"),
        (
            lambda: closed_loop_poles(DiscreteTF([1.0], [1.0], DT), DiscreteTF([-1.0], [1.0], DT)),
            DDFFInputError,
            "algebraic",
        ),
        (
            lambda: closed_loop_ss(_tf_ss(DiscreteTF([1.0], [1.0], DT)), DiscreteTF([-1.0], [1.0], DT)),
            DDFFInputError,
            "algebraic",
        ),
        (lambda: closed_loop_ss((np.eye(2), np.ones((2, 1))), C), DDFFInputError, r"\(A, B, C, D\)"),
        (lambda: closed_loop_ss((np.eye(2), np.ones((3, 1)), np.ones((1, 2)), 0.0), C), DDFFInputError, "shapes"),
        (lambda: closed_loop_ss((np.eye(2), np.ones((2, 1)), "c", 0.0), C), DDFFInputError, "plant_ss C"),
        (lambda: closed_loop_ss(GalvoTwin().linear_ss(), "C"), DDFFInputError, "controller"),
    ],
)
def test_errors_name_the_argument(call, exc, match):
    with pytest.raises(exc, match=match):
        call()


def _tf_ss(tf: DiscreteTF):
    return (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[tf.num[0]]]))


# ----------------------------------------------------------------------------- protocol
class FirstOrderPlant:
    """A SampledPlant that is not the twin: x+ = a x + b u, y_mot = y_mir = x, quantized."""

    def __init__(self, a: float, b: float, dt: float, step: float = 0.0) -> None:
        self.a, self.b, self.dt, self.step = a, b, dt, step

    @property
    def is_linear(self) -> bool:
        return self.step == 0.0

    def linear_ss(self):
        return np.array([[self.a]]), np.array([[self.b]]), np.array([[1.0], [1.0]]), np.zeros((2, 1))

    def freqresp(self, freq_hz):
        z = np.exp(2j * np.pi * np.asarray(freq_hz, dtype=float) * self.dt)
        return self.b / (z - self.a)

    def measurement_noise(self, n, rng):
        return np.zeros(n), np.zeros(n)

    def stepper(self) -> FirstOrderStepper:
        return FirstOrderStepper(self)


class FirstOrderStepper:
    def __init__(self, plant: FirstOrderPlant) -> None:
        self.plant, self.y_mot, self.y_mir, self.events = plant, 0.0, 0.0, 0

    def advance(self, u: float) -> float:
        self.y_mot = self.y_mir = self.plant.a * self.y_mot + self.plant.b * u
        return u

    def measure(self, y: float) -> float:
        q = self.plant.step
        return round(y / q) * q if q else y


def test_the_twin_and_its_stepper_satisfy_the_protocol():
    twin = GalvoTwin()
    assert isinstance(twin, SampledPlant) and isinstance(twin.stepper(), PlantStepper)
    assert not isinstance(MODEL, SampledPlant) and not isinstance(MODEL.full, SampledPlant)
    assert isinstance(FirstOrderPlant(0.5, 1.0, DT), SampledPlant)


def test_any_sampled_plant_runs_in_the_loop():
    """The loop knows only the protocol: a plant of its own runs on every engine, and the
    per-sample engine (its stepper) equals the closed-loop state space (its linear_ss)."""
    plant = FirstOrderPlant(0.9, 0.2, DT)
    c = DiscreteTF([0.5, -0.2], [1.0, -0.3], DT)
    r = np.sin(np.arange(300) * 0.05)
    runs = {e: simulate_loop(plant, c, u_mff=np.zeros(300), r=r, engine=e) for e in ("lti", "modal", "sample")}
    assert simulate_loop(plant, c, u_mff=np.zeros(300), r=r).engine == "lti"
    for e in ("modal", "sample"):
        # different realisations of a 2-state loop; measured 4e-16 of the peak
        np.testing.assert_allclose(runs[e].y_mot, runs["lti"].y_mot, rtol=0, atol=1e-14)
        np.testing.assert_allclose(runs[e].u, runs["lti"].u, rtol=0, atol=1e-14)
    quantized = simulate_loop(FirstOrderPlant(0.9, 0.2, DT, step=1e-3), c, u_mff=np.zeros(300), r=r)
    assert quantized.engine == "sample"
    np.testing.assert_allclose(quantized.y_mot / 1e-3, np.round(quantized.y_mot / 1e-3), atol=1e-9)
    assert closed_loop_poles(plant, c).size == 2


class BadNoisePlant(FirstOrderPlant):
    def measurement_noise(self, n, rng):
        return np.zeros(n - 1), np.zeros(n)


class BadMatricesPlant(FirstOrderPlant):
    def linear_ss(self):
        return np.eye(2), np.ones((2, 1)), np.ones((2, 3)), np.zeros((2, 1))


def test_a_misbehaving_sampled_plant_is_an_input_error():
    c = DiscreteTF([0.5], [1.0], DT)
    with pytest.raises(DDFFInputError, match="must return 10 samples each"):
        simulate_loop(BadNoisePlant(0.5, 1.0, DT), c, u_mff=np.zeros(10), r=np.zeros(10), engine="sample")
    with pytest.raises(DDFFInputError, match="plant_ss must have shapes"):
        simulate_loop(BadMatricesPlant(0.5, 1.0, DT), c, u_mff=np.zeros(10), r=np.zeros(10))
    with pytest.raises(DDFFInputError, match="plant_ss must have shapes"):
        closed_loop_poles(BadMatricesPlant(0.5, 1.0, DT), c)
