"""Any two-degree-of-freedom structure: the generalized prediction is exact.

Independent reference: the loop ``u = C (r - y) + u_ff + F_a s``, ``y = P u`` run sample by
sample in 60-digit mpmath arithmetic (``_truth._MPFilter``, not ddff's loop), with a true
plant a few per cent off the model in every parameter *and* an unmodelled first-order
lag. Four structures (the paper's; a motion profile with an acceleration feedforward and
F_a fed by the profile; the same with F_a fed by the acceleration; a reference path with
a pure delay), each at 20 us and 50 us.
"""

import numpy as np
import pytest

from _truth import _MPFilter
from ddff import PID, DDFFInputError, DiscreteTF, FeedbackDesign, ModalPlant, Mode, Notch, design_additive_ff
from ddff.structure import FeedforwardStructure, check_structure

STROKE = 1e-3
# the paper's x = u_mff here is the inverse of a smooth profile, not a deadbeat design: its
# reference rings at the model's modes to the end of the record, which the data checks warn about
pytestmark = pytest.mark.filterwarnings("ignore::ddff.errors.DataWarning")


def _bench(ts):
    model = ModalPlant().discretize(ts)
    # a softer PID at 50 us: the default's crossover leaves no margin with the longer delay
    pid = PID(5000.0, 100.0, 250.0, 3000.0) if ts < 30e-6 else PID(2000.0, 60.0, 150.0, 2500.0)
    notches = tuple(Notch(f, 20.0, 800.0) for f in (2925.0, 6053.0) if f < 0.45 / ts)
    c = FeedbackDesign(pid, notches, 1000.0 if ts < 30e-6 else 500.0).discretize(ts)
    true = ModalPlant(
        ksa_nm_per_v=3e-3 * 1.03,
        dead_time_s=29.49e-6 * 1.04,
        modes=(Mode(2925 * 1.02, 6.77e-3 * 1.05, 0.40 * 0.96), Mode(6053 * 0.98, 8.23e-3 * 1.03, -1.54 * 1.03)),
    ).discretize(ts)
    a = np.exp(-2 * np.pi * 8e3 * ts)  # unmodelled current-loop lag, 8 kHz
    lag = DiscreteTF([0.0, 1.0 - a], [1.0, -a], ts)  # one sample of it: strictly proper
    return model, c, true.full * lag


def _profile(n_move, n_total):
    t = np.arange(n_total) / n_move
    tau = np.clip(t, 0.0, 1.0)
    return STROKE * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)  # at rest at 0, settles at the stroke


def _structures(model, ts):
    k = 1.0 / ModalPlant().gain  # V per rad/s^2: the rigid-body inverse
    d2 = (np.array([1.0, -2.0, 1.0]) / ts**2, [1.0])  # Delta^2 / Ts^2
    one = DiscreteTF([1.0], [1.0], ts)
    acc_ff = (k * d2[0], d2[1])
    return {
        "paper": FeedforwardStructure.paper(model),
        "profile, F_a fed by the profile": FeedforwardStructure(one, acc_ff, one),
        "profile, F_a fed by the acceleration": FeedforwardStructure(one, acc_ff, d2),
        "delayed reference path": FeedforwardStructure(DiscreteTF([0.0, 0.0, 1.0], [1.0], ts), acc_ff, one),
    }


def _simulate_mp(p_true, c, structure, x, fa=None, dps=60):
    """The loop in mpmath: x -> r, u_ff, s through the structure's filters, then the loop."""
    import mpmath

    mpmath.mp.dps = dps
    g_r, g_u, g_s = (_MPFilter(structure.tf(w)) for w in ("reference", "feedforward", "fa_input"))
    cc, pp = _MPFilter(c), _MPFilter(p_true)
    ff = _MPFilter(fa) if fa is not None else None
    ys = []
    for t in range(len(x)):
        xt = mpmath.mpf(float(x[t]))
        r, u_ff, s = g_r.step(xt), g_u.step(xt), g_s.step(xt)
        y = pp.direct()  # strictly proper plant: y(t) from past inputs
        u = cc.step(r - y) + u_ff + (ff.step(s) if ff is not None else 0)
        pp.x.append(u)
        pp.y.append(y)
        ys.append(y)
    return np.array([float(v) for v in ys])


@pytest.mark.parametrize("ts", [20e-6, 50e-6])
@pytest.mark.parametrize("name", list(_structures(ModalPlant().discretize(20e-6), 20e-6)))
def test_generalized_prediction_is_exact(ts, name):
    model, c, p_true = _bench(ts)
    structure = _structures(model, ts)[name]
    n_move = int(round(0.5e-3 / ts))
    window = (n_move, n_move + int(round(2e-3 / ts)))
    x = _profile(n_move, window[1] + 60)
    if name == "paper":  # the paper's x is u_mff: the model's inverse of the profile's acceleration
        x = np.diff(np.r_[0.0, np.diff(np.r_[0.0, x])]) / ts**2 / ModalPlant().gain
    y0 = _simulate_mp(p_true, c, structure, x)
    r = structure.tf("reference").filter(x)
    d = design_additive_ff(r, y0, controller=c, window=window, structure=structure, basis="difference")
    y1 = _simulate_mp(p_true, c, structure, x, fa=d.tf())
    stroke = float(np.max(np.abs(r)))
    err = float(np.max(np.abs(d.predict() - y1[: window[1] + 1]))) / stroke
    # measured 4e-14 .. 1.3e-10 of the stroke over the 8 cases; the acceptance bound is 1e-9
    assert err <= 1e-9, f"{name} at {ts * 1e6:g} us: {err:.3g}"
    assert d.predicted_rms < 0.8 * d.measured_rms  # and F_a does something (measured 0.14-0.35)
    # the check of the logged signals passes for the declared structure
    sig = structure.signals(x)
    res = check_structure(structure, sig["r"], u_ff=sig["u_ff"], fa_input=sig["fa_input"])
    assert max(res.values()) < 1e-9  # float64 rounding of the filters (measured <= 1.4e-11)


def test_the_paper_structure_is_the_model_argument():
    model, c, p_true = _bench(20e-6)
    x = _profile(24, 200)
    x = np.diff(np.r_[0.0, np.diff(np.r_[0.0, x])]) / (20e-6) ** 2 / ModalPlant().gain
    paper = FeedforwardStructure.paper(model)
    y0 = _simulate_mp(p_true, c, paper, x)
    r = model.full.filter(x)
    a = design_additive_ff(r, y0, model=model, controller=c, window=(24, 124))
    b = design_additive_ff(r, y0, structure=paper, controller=c, window=(24, 124))
    np.testing.assert_array_equal(a.rho, b.rho)
    with pytest.raises(DDFFInputError, match="not both"):
        design_additive_ff(r, y0, model=model, structure=paper, controller=c, window=(24, 124))


def test_structure_check_catches_the_two_industrial_mistakes():
    """Structures the paper's design gets wrong: F_a fed by r instead of r' (paper), and an acceleration
    feedforward whose logged u_ff is not K Delta^2 r / Ts^2 of the declared structure."""
    ts = 20e-6
    model, c, _ = _bench(ts)
    x = _profile(24, 200)
    u_mff = np.diff(np.r_[0.0, np.diff(np.r_[0.0, x])]) / ts**2 / ModalPlant().gain
    paper = FeedforwardStructure.paper(model)
    r, r_prime = model.full.filter(u_mff), model.delay_free.filter(u_mff)
    # float64 filtering through the double integrator of P~: measured 1.4e-11
    assert max(check_structure(paper, r, u_ff=u_mff, fa_input=r_prime).values()) < 1e-9
    f32 = check_structure(paper, r, u_ff=u_mff.astype(np.float32), fa_input=r_prime.astype(np.float32))
    assert max(f32.values()) < 1e-5  # logged in float32: accepted (measured ~1e-7)
    with pytest.raises(DDFFInputError, match="looks like r itself"):
        check_structure(paper, r, fa_input=r)
    profile = _structures(model, ts)["profile, F_a fed by the profile"]
    sig = profile.signals(x)
    with pytest.raises(DDFFInputError, match="u_ff does not follow the declared structure"):
        check_structure(profile, sig["r"], u_ff=1.05 * sig["u_ff"])  # another gain K than declared


@pytest.mark.parametrize("rel", [-1e-15, 1e-15])
def test_structure_residual_at_rtol_to_round_off_is_accepted(rel):
    """A relative residual of exactly rtol is accepted (the limit is inclusive), on both
    sides of it to round-off: rtol set to the measured residual of a float32 log times
    1 +- 1e-15 (measured 3.7e-10, good to ROUNDOFF: 1.8e-15); 1e-3 of it below, refused."""
    ts = 20e-6
    model, _, _ = _bench(ts)
    x = _profile(24, 200)
    u_mff = np.diff(np.r_[0.0, np.diff(np.r_[0.0, x])]) / ts**2 / ModalPlant().gain
    paper = FeedforwardStructure.paper(model)
    r, u32 = model.full.filter(u_mff), u_mff.astype(np.float32)
    res = check_structure(paper, r, u_ff=u32)["u_ff"]
    check_structure(paper, r, u_ff=u32, rtol=res * (1.0 + rel))
    with pytest.raises(DDFFInputError, match="u_ff does not follow the declared structure"):
        check_structure(paper, r, u_ff=u32, rtol=res * (1.0 - 1e-3))
