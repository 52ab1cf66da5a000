"""Bad input to the public API is a DDFFInputError naming the argument, never a raw
TypeError, KeyError, IndexError, AttributeError or OverflowError from inside ddff.

Every public entry point is called with ~15 kinds of wrong values (None, strings, empty
and nested lists, NaN, negatives, zero, 1e300, dicts, arbitrary objects, booleans,
infinities, non-integer floats, tuples, mixed lists). Each call must either succeed (some
values are legal for some arguments) or raise :class:`ddff.DDFFInputError`.
"""

import warnings

import numpy as np
import pytest

import ddff
from ddff.scenarios import Condition

model = ddff.ModalPlant().discretize(20e-6)
C = ddff.default_feedback()
u = np.zeros(200)
u[:12] = 5e-3
u[12:24] = -5e-3
r = model.filter(u)
_F = np.arange(100.0, 1e4, 10)
_EQ1 = ddff.FRFData(_F, ddff.ModalPlant().freqresp(_F))
BAD = [None, "x", [], [[1.0, 2.0]], np.nan, -1, 0, 1e300, {"a": 1}, object(), True, np.array([np.inf]), 3.5, (1,),
       [1, "a"]]
CALLS = {
 "design r": lambda b: ddff.design_additive_ff(b, r, model=model, controller=C, window=(24, 124)),
 "design y": lambda b: ddff.design_additive_ff(r, b, model=model, controller=C, window=(24, 124)),
 "design model": lambda b: ddff.design_additive_ff(r, r, model=b, controller=C, window=(24, 124)),
 "design ctrl": lambda b: ddff.design_additive_ff(r, r, model=model, controller=b, window=(24, 124)),
 "design window": lambda b: ddff.design_additive_ff(r, r, model=model, controller=C, window=b),
 "design order": lambda b: ddff.design_additive_ff(r, r, model=model, controller=C, window=(24, 124), order=b),
 "design basis": lambda b: ddff.design_additive_ff(r, r, model=model, controller=C, window=(24, 124), basis=b),
 "design rho0": lambda b: ddff.design_additive_ff(r, r, model=model, controller=C, window=(24, 124), rho0=b),
 "batch y": lambda b: ddff.design_additive_ff_batch(r, b, model=model, controller=C, window=(24, 124)),
 "deadbeat stroke": lambda b: ddff.deadbeat_ff(model, b, 24),
 "deadbeat ns": lambda b: ddff.deadbeat_ff(model, 1e-3, b),
 "deadbeat model": lambda b: ddff.deadbeat_ff(b, 1e-3, 24),
 "deadbeat bands": lambda b: ddff.deadbeat_ff(model, 1e-3, 24, shaping_bands=b),
 "deadbeat horizon": lambda b: ddff.deadbeat_ff(model, 1e-3, 24, horizon=b),
 "tf num": lambda b: ddff.DiscreteTF(b, [1.0], 20e-6),
 "tf den": lambda b: ddff.DiscreteTF([1.0], b, 20e-6),
 "tf dt": lambda b: ddff.DiscreteTF([1.0], [1.0], b),
 "tf filter": lambda b: C.filter(b),
 "freqresp": lambda b: C.freqresp(b),
 "as_discrete_tf": lambda b: ddff.as_discrete_tf(b),
 "plant ksa": lambda b: ddff.ModalPlant(ksa_nm_per_v=b),
 "plant modes": lambda b: ddff.ModalPlant(modes=b),
 "mode": lambda b: ddff.Mode(b, 0.01, 0.1),
 "discretize dt": lambda b: ddff.ModalPlant().discretize(b),
 "discretize prewarp": lambda b: ddff.ModalPlant().discretize(20e-6, prewarp=b),
 "discretize dead": lambda b: ddff.ModalPlant().discretize(20e-6, dead_time=b),
 "discretize thiran": lambda b: ddff.ModalPlant().discretize(20e-6, thiran_order=b),
 "dead_time_tf": lambda b: ddff.dead_time_tf(b, 20e-6),
 "thiran": lambda b: ddff.thiran(b, 1, 20e-6),
 "condition": lambda b: Condition("C", b, 24),
 "condition ns": lambda b: Condition("C", 1e-3, b),
 "get_condition": lambda b: ddff.get_condition(b),
 "window_rms e": lambda b: ddff.window_rms(b, (0, 1)),
 "window_rms w": lambda b: ddff.window_rms([1.0, 2.0], b),
 "settling": lambda b: ddff.settling_time(b, dt=20e-6),
 "settling dt": lambda b: ddff.settling_time([1.0], dt=b),
 "evaluate": lambda b: ddff.evaluate_positioning(b, 1e-3, (0, 1), 0, 20e-6),
 "evaluate stroke": lambda b: ddff.evaluate_positioning(np.zeros(5), b, (0, 1), 0, 20e-6),
 "evaluate ns": lambda b: ddff.evaluate_positioning(np.zeros(5), 1e-3, (0, 1), b, 20e-6),
 "peak": lambda b: ddff.peak_error_after([1.0, 2.0], b),
 "custom_basis": lambda b: ddff.custom_basis(b),
 "fir_basis": lambda b: ddff.fir_basis(b),
 "load_config": lambda b: ddff.load_config(b),
 "load_run": lambda b: ddff.load_run(b),
 "load_fa": lambda b: ddff.load_fa(b),
 "read_frf": lambda b: ddff.read_frf(b),
 "multisine": lambda b: ddff.multisine(b),
 "multisine rms": lambda b: ddff.multisine(rms_v=b),
 "frfdata f": lambda b: ddff.FRFData(b, [1.0, 2.0]),
 "frfdata h": lambda b: ddff.FRFData([1.0, 2.0], b),
 "vector_fit": lambda b: ddff.vector_fit(b, [1.0, 2.0], n_pairs=1),
 "vector_fit n": lambda b: ddff.vector_fit([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], n_pairs=b),
 "fit_modal": lambda b: ddff.fit_modal(b),
 "fit_modal band": lambda b: ddff.fit_modal(_EQ1, band_hz=b),
 "fit_modal n": lambda b: ddff.fit_modal(_EQ1, n_modes=b),
 "twinparams": lambda b: ddff.TwinParams(coulomb_friction_nm=b),
 "twinparams modes": lambda b: ddff.TwinParams(modes=b),
 "twinparams mir": lambda b: ddff.TwinParams(mirror_coefficients=b),
 "galvotwin": lambda b: ddff.GalvoTwin(b),
 "galvotwin dt": lambda b: ddff.GalvoTwin(dt=b),
 "simulate plant": lambda b: ddff.simulate_loop(b, C, u_mff=u, r=r),
 "simulate ctrl": lambda b: ddff.simulate_loop(model, b, u_mff=u, r=r),
 "simulate u": lambda b: ddff.simulate_loop(model, C, u_mff=b, r=r),
 "simulate fa": lambda b: ddff.simulate_loop(model, C, u_mff=u, r=r, r_prime=r, fa=b),
 "simulate engine": lambda b: ddff.simulate_loop(model, C, u_mff=u, r=r, engine=b),
 "simulate rng": lambda b: ddff.simulate_loop(ddff.GalvoTwin(), C, u_mff=u, r=r, rng=b),
 "margins": lambda b: ddff.loop_margins(b, C),
 "margins n": lambda b: ddff.loop_margins(model, C, n_freq=b),
 "measure_frf": lambda b: ddff.measure_frf(ddff.GalvoTwin(ddff.TwinParams().linear()), C, n_periods=b),
 "pid": lambda b: ddff.PID(b, 1.0, 1.0, 1.0),
 "notch": lambda b: ddff.Notch(b, 1.0, 1.0),
 "feedback": lambda b: ddff.FeedbackDesign(pid=b),
 "feedback disc": lambda b: ddff.FeedbackDesign().discretize(b),
 "split": lambda b: ddff.split_dead_time(b, model.delay_free),
 "experiment": lambda b: ddff.run_experiment(ddff.ExperimentSettings(conditions=b)),
 "experiment2": lambda b: ddff.run_experiment(ddff.ExperimentSettings(twin_overrides=b)),
 "experiment order": lambda b: ddff.ExperimentSettings(order=b),
 "experiment seed": lambda b: ddff.ExperimentSettings(seed=b),
}


@pytest.mark.parametrize("name", sorted(CALLS))
def test_bad_values_are_ddff_input_errors(name):
    escaped = []
    for bad in BAD:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                CALLS[name](bad)
            except ddff.DDFFInputError as exc:
                assert str(exc) and "\n" not in str(exc), (name, bad, str(exc))
            except Exception as exc:  # noqa: BLE001 - what this test exists to catch
                escaped.append(f"{type(exc).__name__} for {bad!r}: {exc}")
    assert not escaped, escaped
