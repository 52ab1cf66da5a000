"""The twin and the loop give the same numbers as ddff 0.1 did (restructuring guard).

``tests/data/golden_v0_1.npz`` was written by ddff 0.1 (commit ebf5f45, before the twin's
physics moved out of the loop): closed-loop runs of C1 and C3 on four twins (default,
saturated, without the amplifier lag and with strong friction, integer dead time with
5 sub-steps), with and without an additive FF, on the sample engine; the linear twin on
the "lti" and "modal" engines; an LTI plant with a mirror; the twin's exact sampled state
space and frequency responses. Moving code must not move a number: 1e-12 of each
signal's peak (the arithmetic is the same, in the same order; what is left is the
last-bit freedom of BLAS in matrix products).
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
TOL = 1e-12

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


def _close(tag: str, sig: str, value: np.ndarray) -> None:
    ref = GOLDEN[f"{tag}/{sig}"]
    scale = max(float(np.max(np.abs(ref))), 1e-300)
    err = float(np.max(np.abs(np.asarray(value) - ref))) / scale
    assert err <= TOL, f"{tag}/{sig}: {err:.3g} of its peak"


@pytest.mark.parametrize("cname", ["C1", "C3"])
@pytest.mark.parametrize("key", sorted(CASES))
def test_sample_engine_unchanged(cname, key):
    ff = CONDITIONS[cname].design_ff(MODEL, horizon=400)
    twin = GalvoTwin(CASES[key])
    for use_fa in (False, True):
        run = simulate_loop(twin, C, u_mff=ff.u_mff, r=ff.r, r_prime=ff.r_prime, fa=FA if use_fa else None, rng=3)
        tag = f"{cname}_{key}_{'fa' if use_fa else 'nofa'}"
        for sig in ("u", "y_mot", "y_mot_true", "y_mir", "y_mir_true", "u_aff"):
            _close(tag, sig, getattr(run, sig))
        assert run.friction_events == int(GOLDEN[f"{tag}/events"])


@pytest.mark.parametrize("cname", ["C1", "C3"])
def test_linear_engines_and_lti_plant_unchanged(cname):
    ff = CONDITIONS[cname].design_ff(MODEL, horizon=400)
    lin = GalvoTwin(TwinParams().linear(noise=True))
    for eng in ("lti", "modal"):
        run = simulate_loop(lin, C, u_mff=ff.u_mff, r=ff.r, r_prime=ff.r_prime, fa=FA, rng=5, engine=eng)
        for sig in ("u", "y_mot", "y_mir"):
            _close(f"{cname}_linear_{eng}", sig, getattr(run, sig))
    run = simulate_loop(MODEL, C, u_mff=ff.u_mff, r=ff.r, r_prime=ff.r_prime, fa=FA, mirror=MODEL.delay_free)
    for sig in ("u", "y_mot", "y_mir"):
        _close(f"{cname}_tfplant", sig, getattr(run, sig))


def test_sampled_matrices_and_frequency_response_unchanged():
    twin = GalvoTwin()
    a, b, c, _ = twin.linear_ss()
    for name, m in (("a", a), ("b", b), ("c", c)):
        _close("linear_ss", name, m)
    f = GOLDEN["freqresp/f"]
    _close("freqresp", "motor", twin.freqresp(f, output="y_mot"))
    _close("freqresp", "mirror", twin.freqresp(f, output="y_mir"))
    _close("freqresp", "motor_cont", twin.freqresp(f, output="y_mot", discrete=False))
