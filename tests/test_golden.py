"""The twin and the loop give the same numbers as ddff 0.1 did, to what the arithmetic allows.

``tests/data/golden_v0_1.npz`` was written by ddff 0.1 (commit ebf5f45, before the twin's
physics moved out of the loop): closed-loop runs of C1 and C3 on four twins (default,
saturated, without the amplifier lag and with strong friction, integer dead time with
5 sub-steps), with and without an additive FF, on the sample engine; the linear twin on
the "lti" and "modal" engines; an LTI plant with a mirror; the twin's exact sampled state
space and frequency responses.

These values are not a reference of correctness (ddff wrote them; the independent checks
are in test_twin.py, test_loop.py and test_batch_loop.py). They guard the nonlinear twin
(friction sticking and slipping, saturation, sub-stepped dead time), which no closed form
covers, against a restructuring that changes what is computed. A restructuring that only
moves code, or another BLAS kernel summing its matrix products in another order, changes
the last bits of each sample, and a closed loop carries them on for 400 samples:

* the simulations (``TOL_RUN``): the spread measured by ``benchmarks/golden_spread.py``
  over OpenBLAS's kernels (``OPENBLAS_CORETYPE``: this CPU's own, Zen, Haswell,
  Sandybridge, Prescott) and the two dependency sets CI installs: at most 1.8e-9 of a
  signal's peak with the newest releases and 2.9e-9 with ``ci/oldest.txt`` (numpy 1.24,
  scipy 1.10), each time a C3 run with the 4 V saturation. A one-ulp change of ``r`` at
  every sample already moves the saturated C3 run by 2e-10 of its peak: that is the
  loop's own amplification of round-off. The tolerance is 7x the largest spread.
* the matrices and frequency responses (``TOL_MATRIX``): one matrix exponential and one
  evaluation each, nothing carried from sample to sample; the measured spread is at most
  2.5e-16 of the peak (one ulp) on every kernel and both sets: 1e-12 is 4,000 ulp.
* the friction-event count must be the same: a changed count means the stick/slip
  decisions moved, which round-off of 1e-9 did not do on any kernel measured.
"""

from pathlib import Path

import numpy as np
import pytest

from ddff import DiscreteTF, ModalPlant
from ddff.feedback import default_feedback
from ddff.loop import simulate_loop
from ddff.scenarios import CONDITIONS
from ddff.twin import GalvoTwin, TwinParams

GOLDEN = np.load(Path(__file__).parent / "data" / "golden_v0_1.npz")
TOL_RUN = 2e-8
TOL_MATRIX = 1e-12

CASES = {
    "default": TwinParams(),
    "saturated": TwinParams(u_limit_v=4.0),
    "no_amp": TwinParams(amp_bandwidth_hz=None, coulomb_friction_nm=2e-4),
    "int_delay": TwinParams(dead_time_s=20e-6, friction_substeps=5),
}
TAPS = np.array([1e5, -3e5, 2.5e5, 0.2e5, -1.0e5, 0.3e5, 0.1e5, -0.05e5])
FA = DiscreteTF(TAPS - TAPS.mean(), [1.0], 20e-6)
MODEL = ModalPlant().discretize(20e-6)
C = default_feedback(20e-6)


def deviation(tag: str, sig: str, value: np.ndarray) -> float:
    """``max |value - golden|`` over the golden signal's peak."""
    ref = GOLDEN[f"{tag}/{sig}"]
    scale = max(float(np.max(np.abs(ref))), 1e-300)
    return float(np.max(np.abs(np.asarray(value) - ref))) / scale


def sample_engine_signals(cname: str, key: str):
    """``(tag, signal name, values, friction events)`` of the sample engine's runs of one case."""
    ff = CONDITIONS[cname].design_ff(MODEL, horizon=400)
    twin = GalvoTwin(CASES[key])
    for use_fa in (False, True):
        run = simulate_loop(twin, C, u_mff=ff.u_mff, r=ff.r, r_prime=ff.r_prime, fa=FA if use_fa else None, rng=3)
        tag = f"{cname}_{key}_{'fa' if use_fa else 'nofa'}"
        for sig in ("u", "y_mot", "y_mot_true", "y_mir", "y_mir_true", "u_aff"):
            yield tag, sig, getattr(run, sig), run.friction_events


def linear_signals(cname: str):
    """``(tag, signal name, values)`` of the linear twin on both linear engines and of an LTI plant."""
    ff = CONDITIONS[cname].design_ff(MODEL, horizon=400)
    lin = GalvoTwin(TwinParams().linear(noise=True))
    for eng in ("lti", "modal"):
        run = simulate_loop(lin, C, u_mff=ff.u_mff, r=ff.r, r_prime=ff.r_prime, fa=FA, rng=5, engine=eng)
        for sig in ("u", "y_mot", "y_mir"):
            yield f"{cname}_linear_{eng}", sig, getattr(run, sig)
    run = simulate_loop(MODEL, C, u_mff=ff.u_mff, r=ff.r, r_prime=ff.r_prime, fa=FA, mirror=MODEL.delay_free)
    for sig in ("u", "y_mot", "y_mir"):
        yield f"{cname}_tfplant", sig, getattr(run, sig)


def matrix_signals():
    """``(tag, name, values)`` of the twin's sampled state space and frequency responses."""
    twin = GalvoTwin()
    a, b, c, _ = twin.linear_ss()
    for name, m in (("a", a), ("b", b), ("c", c)):
        yield "linear_ss", name, m
    f = GOLDEN["freqresp/f"]
    yield "freqresp", "motor", twin.freqresp(f, output="y_mot")
    yield "freqresp", "mirror", twin.freqresp(f, output="y_mir")
    yield "freqresp", "motor_cont", twin.freqresp(f, output="y_mot", discrete=False)


@pytest.mark.parametrize("cname", ["C1", "C3"])
@pytest.mark.parametrize("key", sorted(CASES))
def test_sample_engine_unchanged(cname, key):
    for tag, sig, value, events in sample_engine_signals(cname, key):
        err = deviation(tag, sig, value)
        assert err <= TOL_RUN, f"{tag}/{sig}: {err:.3g} of its peak (tolerance {TOL_RUN:g})"
        assert events == int(GOLDEN[f"{tag}/events"]), f"{tag}: the friction events changed"


@pytest.mark.parametrize("cname", ["C1", "C3"])
def test_linear_engines_and_lti_plant_unchanged(cname):
    for tag, sig, value in linear_signals(cname):
        err = deviation(tag, sig, value)
        assert err <= TOL_RUN, f"{tag}/{sig}: {err:.3g} of its peak (tolerance {TOL_RUN:g})"


def test_sampled_matrices_and_frequency_response_unchanged():
    for tag, sig, value in matrix_signals():
        err = deviation(tag, sig, value)
        assert err <= TOL_MATRIX, f"{tag}/{sig}: {err:.3g} of its peak (tolerance {TOL_MATRIX:g})"
