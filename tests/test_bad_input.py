"""Bad input to the public API is a DDFFInputError naming the argument, never a raw
TypeError, KeyError, IndexError, AttributeError, OverflowError, ZeroDivisionError or
UnicodeDecodeError from inside ddff.

Every public entry point is called with ~15 kinds of wrong values (None, strings, empty
and nested lists, NaN, negatives, zero, 1e300, dicts, arbitrary objects, booleans,
infinities, non-integer floats, tuples, mixed lists). Each call must either succeed (some
values are legal for some arguments) or raise :class:`ddff.DDFFInputError` with a
one-line message.

Two layers:

* ``CALLS``: hand-written calls, one argument at a time hostile, the others valid; the
  first word of each key is the public name called (``Class.method`` for a method), so
  :func:`test_every_public_callable_has_hostile_value_calls` can check that each public
  callable taking arguments has some (or is in ``EXEMPT``, with the reason).
* the systematic tests: every callable in ``ddff.__all__`` and in the ``__all__`` of
  each public submodule, called with an unknown keyword, with no arguments and with one
  positional argument from ``BAD``.
"""

from __future__ import annotations

import functools
import importlib
import inspect
import pkgutil
import re
import typing
import warnings

import numpy as np
import pytest

import ddff
from ddff.fafile import FAFile, fa_document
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
W = (24, 124)


# Valid objects to call methods on, built once on first use (the file stays fast to import).
@functools.cache
def design():
    return ddff.design_additive_ff(r, 0.98 * r, model=model, controller=C, window=W)


@functools.cache
def batch():
    return ddff.design_additive_ff_batch(r, np.stack([0.98 * r, 0.97 * r]), model=model, controller=C, window=W)


@functools.cache
def joint():
    runs = [ddff.LearningRun(r, 0.98 * r, W), ddff.LearningRun(2 * r, 1.96 * r, W)]
    return ddff.design_joint(runs, model=model, controller=C, schedule=("1", "log"))


@functools.cache
def fa():
    return FAFile(fa_document(design()))


@functools.cache
def identified():
    return ddff.fit_modal(_EQ1)


@functools.cache
def deadbeat():
    return ddff.deadbeat_ff(model, 1e-3, 24)


@functools.cache
def twin():
    return ddff.GalvoTwin()


@functools.cache
def tfplant():
    return ddff.TFPlant((1.0,), (1.0, 0.0, 0.0))


def _structure():
    return ddff.FeedforwardStructure.paper(model)


def _schedule(coefficients=None):
    return ddff.StrokeSchedule(("1", "log"), 1e-3, np.ones((2, 8)) if coefficients is None else coefficients)


def _run(signals=None, dt=20e-6):
    return ddff.MeasuredRun({"r": r, "y_mot": 0.98 * r} if signals is None else signals, dt)


CALLS = {
 "design_additive_ff r": lambda b: ddff.design_additive_ff(b, r, model=model, controller=C, window=W),
 "design_additive_ff y": lambda b: ddff.design_additive_ff(r, b, model=model, controller=C, window=W),
 "design_additive_ff model": lambda b: ddff.design_additive_ff(r, r, model=b, controller=C, window=W),
 "design_additive_ff ctrl": lambda b: ddff.design_additive_ff(r, r, model=model, controller=b, window=W),
 "design_additive_ff window": lambda b: ddff.design_additive_ff(r, r, model=model, controller=C, window=b),
 "design_additive_ff order": lambda b: ddff.design_additive_ff(r, r, model=model, controller=C, window=W, order=b),
 "design_additive_ff basis": lambda b: ddff.design_additive_ff(r, r, model=model, controller=C, window=W, basis=b),
 "design_additive_ff rho0": lambda b: ddff.design_additive_ff(r, r, model=model, controller=C, window=W, rho0=b),
 "design_additive_ff_batch y": lambda b: ddff.design_additive_ff_batch(r, b, model=model, controller=C, window=W),
 "design_joint runs": lambda b: ddff.design_joint(b, model=model, controller=C),
 "design_joint run": lambda b: ddff.design_joint([b], model=model, controller=C),
 "design_joint schedule": lambda b: ddff.design_joint(
     [ddff.LearningRun(r, 0.98 * r, W), ddff.LearningRun(2 * r, 1.96 * r, W)], model=model, controller=C, schedule=b),
 "LearningRun r": lambda b: ddff.design_joint([ddff.LearningRun(b, r, W)], model=model, controller=C),
 "LearningRun window": lambda b: ddff.design_joint([ddff.LearningRun(r, r, b)], model=model, controller=C),
 "LearningRun stroke": lambda b: ddff.design_joint([ddff.LearningRun(r, r, W, stroke_rad=b)], model=model,
                                                   controller=C),
 "LearningRun weight": lambda b: ddff.design_joint([ddff.LearningRun(r, r, W, weight=b)], model=model, controller=C),
 "DesignLimits u_limit": lambda b: ddff.DesignLimits(u_limit=b),
 "DesignLimits margin": lambda b: ddff.DesignLimits(margin=b),
 "DesignLimits band": lambda b: ddff.DesignLimits(band=b),
 "DesignLimits settle_from": lambda b: ddff.DesignLimits(settle_from=b),
 "StrokeSchedule functions": lambda b: ddff.StrokeSchedule(b, 1e-3, np.ones((2, 8))),
 "StrokeSchedule stroke_ref": lambda b: ddff.StrokeSchedule(("1", "log"), b, np.ones((2, 8))),
 "StrokeSchedule coefficients": lambda b: _schedule(b),
 "StrokeSchedule.rho": lambda b: _schedule().rho(b),
 "StrokeSchedule.values": lambda b: _schedule().values(b),
 "StrokeSchedule.from_dict": lambda b: ddff.StrokeSchedule.from_dict(b),
 "deadbeat_ff stroke": lambda b: ddff.deadbeat_ff(model, b, 24),
 "deadbeat_ff ns": lambda b: ddff.deadbeat_ff(model, 1e-3, b),
 "deadbeat_ff model": lambda b: ddff.deadbeat_ff(b, 1e-3, 24),
 "deadbeat_ff bands": lambda b: ddff.deadbeat_ff(model, 1e-3, 24, shaping_bands=b),
 "deadbeat_ff horizon": lambda b: ddff.deadbeat_ff(model, 1e-3, 24, horizon=b),
 "deadbeat_ff jerk": lambda b: ddff.deadbeat_ff(model, 1e-3, 24, jerk_weight=b),
 "min_settling_samples": lambda b: ddff.min_settling_samples(b),
 "DeadbeatFF.freqresp": lambda b: deadbeat().freqresp(b),
 "DeadbeatFF.notch_depth_db": lambda b: deadbeat().notch_depth_db(b, 100.0),
 "Band center": lambda b: ddff.Band(b, 100.0, 1.0),
 "Band width": lambda b: ddff.Band(1000.0, b, 1.0),
 "Band weight": lambda b: ddff.Band(1000.0, 100.0, b),
 "Band.tf": lambda b: ddff.Band(1000.0, 100.0, 1.0).tf(b),
 "Band.check_nyquist": lambda b: ddff.Band(1000.0, 100.0, 1.0).check_nyquist(b),
 "DiscreteTF num": lambda b: ddff.DiscreteTF(b, [1.0], 20e-6),
 "DiscreteTF den": lambda b: ddff.DiscreteTF([1.0], b, 20e-6),
 "DiscreteTF dt": lambda b: ddff.DiscreteTF([1.0], [1.0], b),
 "DiscreteTF.filter": lambda b: C.filter(b),
 "DiscreteTF.filter name": lambda b: C.filter(u, name=b),
 "DiscreteTF.freqresp": lambda b: C.freqresp(b),
 "DiscreteTF.impulse": lambda b: C.impulse(b),
 "DiscreteTF.is_stable": lambda b: C.is_stable(margin=b),
 "DiscreteTF.from_control": lambda b: ddff.DiscreteTF.from_control(b),
 "DiscreteTF.from_control dt": lambda b: ddff.DiscreteTF.from_control(C, dt=b),
 "DelayedSystem delay_free": lambda b: ddff.DelayedSystem(b, model.dead_time),
 "DelayedSystem dead_time": lambda b: ddff.DelayedSystem(model.delay_free, b),
 "DelayedSystem dead_time_s": lambda b: ddff.DelayedSystem(model.delay_free, model.dead_time, b),
 "DelayedSystem.filter": lambda b: model.filter(b),
 "DelayedSystem.freqresp": lambda b: model.freqresp(b),
 "as_discrete_tf": lambda b: ddff.as_discrete_tf(b),
 "as_discrete_tf dt": lambda b: ddff.as_discrete_tf(C, dt=b),
 "split_dead_time": lambda b: ddff.split_dead_time(b, model.delay_free),
 "split_dead_time free": lambda b: ddff.split_dead_time(model.delay_free * model.dead_time, b),
 "ModalPlant ksa": lambda b: ddff.ModalPlant(ksa_nm_per_v=b),
 "ModalPlant modes": lambda b: ddff.ModalPlant(modes=b),
 "ModalPlant inertia": lambda b: ddff.ModalPlant(inertia_kgm2=b),
 "ModalPlant dead_time_s": lambda b: ddff.ModalPlant(dead_time_s=b),
 "ModalPlant.discretize dt": lambda b: ddff.ModalPlant().discretize(b),
 "ModalPlant.discretize prewarp": lambda b: ddff.ModalPlant().discretize(20e-6, prewarp=b),
 "ModalPlant.discretize dead": lambda b: ddff.ModalPlant().discretize(20e-6, dead_time=b),
 "ModalPlant.discretize thiran": lambda b: ddff.ModalPlant().discretize(20e-6, thiran_order=b),
 "ModalPlant.freqresp": lambda b: ddff.ModalPlant().freqresp(b),
 "ModalPlant.with_modes": lambda b: ddff.ModalPlant().with_modes(b),
 "Mode": lambda b: ddff.Mode(b, 0.01, 0.1),
 "Mode damping": lambda b: ddff.Mode(1000.0, b, 0.1),
 "Mode coefficient": lambda b: ddff.Mode(1000.0, 0.01, b),
 "Mode mirror": lambda b: ddff.Mode(1000.0, 0.01, 0.1, b),
 "TFPlant num": lambda b: ddff.TFPlant(b, (1.0, 0.0, 0.0)),
 "TFPlant den": lambda b: ddff.TFPlant((1.0,), b),
 "TFPlant domain": lambda b: ddff.TFPlant((1.0,), (1.0, 0.0, 0.0), domain=b),
 "TFPlant dead_time": lambda b: ddff.TFPlant((1.0,), (1.0, 0.0, 0.0), dead_time_s=b),
 "TFPlant dt": lambda b: ddff.TFPlant((1.0,), (1.0, -1.0), domain="z", dt=b),
 "TFPlant.discretize dt": lambda b: tfplant().discretize(b),
 "TFPlant.discretize method": lambda b: tfplant().discretize(20e-6, method=b),
 "TFPlant.discretize prewarp": lambda b: tfplant().discretize(20e-6, prewarp=b),
 "TFPlant.freqresp": lambda b: tfplant().freqresp(b),
 "dead_time_tf": lambda b: ddff.dead_time_tf(b, 20e-6),
 "dead_time_tf dt": lambda b: ddff.dead_time_tf(30e-6, b),
 "dead_time_tf method": lambda b: ddff.dead_time_tf(30e-6, 20e-6, method=b),
 "dead_time_tf pade": lambda b: ddff.dead_time_tf(30e-6, 20e-6, method="pade", pade_order=b),
 "dead_time_filter": lambda b: ddff.dead_time_filter(b, 20e-6),
 "thiran": lambda b: ddff.thiran(b, 1, 20e-6),
 "thiran order": lambda b: ddff.thiran(1.5, b, 20e-6),
 "thiran dt": lambda b: ddff.thiran(1.5, 1, b),
 "Condition": lambda b: Condition("C", b, 24),
 "Condition ns": lambda b: Condition("C", 1e-3, b),
 "Condition name": lambda b: Condition(b, 1e-3, 24),
 "Condition window": lambda b: Condition("C", 1e-3, 24, window_length=b),
 "Condition dt": lambda b: Condition("C", 1e-3, 24, dt=b),
 "Condition.design_ff": lambda b: ddff.CONDITIONS["C1"].design_ff(b),
 "Condition.evaluate": lambda b: ddff.CONDITIONS["C1"].evaluate(b),
 "Condition.evaluate band": lambda b: ddff.CONDITIONS["C1"].evaluate(r, band_rad=b),
 "get_condition": lambda b: ddff.get_condition(b),
 "get_condition override": lambda b: ddff.get_condition("C1", stroke_rad=b),
 "window_rms e": lambda b: ddff.window_rms(b, (0, 1)),
 "window_rms w": lambda b: ddff.window_rms([1.0, 2.0], b),
 "settling_time": lambda b: ddff.settling_time(b, dt=20e-6),
 "settling_time dt": lambda b: ddff.settling_time([1.0], dt=b),
 "settling_time band": lambda b: ddff.settling_time([1.0], dt=20e-6, band_rad=b),
 "evaluate_positioning": lambda b: ddff.evaluate_positioning(b, 1e-3, (0, 1), 0, 20e-6),
 "evaluate_positioning stroke": lambda b: ddff.evaluate_positioning(np.zeros(5), b, (0, 1), 0, 20e-6),
 "evaluate_positioning window": lambda b: ddff.evaluate_positioning(np.zeros(5), 1e-3, b, 0, 20e-6),
 "evaluate_positioning ns": lambda b: ddff.evaluate_positioning(np.zeros(5), 1e-3, (0, 1), b, 20e-6),
 "evaluate_positioning dt": lambda b: ddff.evaluate_positioning(np.zeros(5), 1e-3, (0, 1), 0, b),
 "evaluate_positioning band": lambda b: ddff.evaluate_positioning(np.zeros(5), 1e-3, (0, 1), 0, 20e-6, band_rad=b),
 "PositioningMetrics.summary": lambda b: ddff.CONDITIONS["C1"].evaluate(r).summary(b),
 "peak_error_after": lambda b: ddff.peak_error_after([1.0, 2.0], b),
 "peak_error_after error": lambda b: ddff.peak_error_after(b, 0),
 "peak_error_after end": lambda b: ddff.peak_error_after([1.0, 2.0], 0, end_sample=b),
 "custom_basis": lambda b: ddff.custom_basis(b),
 "custom_basis dt": lambda b: ddff.custom_basis([C], dt=b),
 "fir_basis": lambda b: ddff.fir_basis(b),
 "difference_basis": lambda b: ddff.difference_basis(b),
 "Basis kind": lambda b: ddff.Basis(b, 7),
 "Basis order": lambda b: ddff.Basis("fir", b),
 "Basis filters": lambda b: ddff.Basis("custom", 0, b),
 "Basis.tf rho": lambda b: ddff.fir_basis(7).tf(b, 20e-6),
 "Basis.tf dt": lambda b: ddff.fir_basis(7).tf(np.zeros(8), b),
 "Basis.apply": lambda b: ddff.fir_basis(7).apply(b),
 "Basis.apply_rows": lambda b: ddff.fir_basis(7).apply_rows(b),
 "Basis.apply_rows start": lambda b: ddff.fir_basis(7).apply_rows(np.zeros((1, 20)), b),
 "Basis.check_dt": lambda b: ddff.fir_basis(7).check_dt(b),
 "AdditiveFFDesign.predict": lambda b: design().predict(b),
 "AdditiveFFDesign.predicted_error": lambda b: design().predicted_error(b),
 "AdditiveFFDesign.u_aff": lambda b: design().u_aff(b),
 "BatchDesign.design": lambda b: batch().design(b),
 "BatchDesign.predict": lambda b: batch().predict(b),
 "JointDesign.design": lambda b: joint().design(b),
 "JointDesign.rho_at": lambda b: joint().rho_at(b),
 "JointDesign.tf": lambda b: joint().tf(b),
 "JointDesign.measured_rms": lambda b: joint().measured_rms(b),
 "JointDesign.measured_rms name": lambda b: joint().measured_rms(0, b),
 "JointDesign.predicted_rms": lambda b: joint().predicted_rms(b),
 "JointDesign.predict_signal": lambda b: joint().predict_signal(b),
 "JointDesign.predict_signal rho": lambda b: joint().predict_signal(0, rho=b),
 "load_config": lambda b: ddff.load_config(b),
 "load_run": lambda b: ddff.load_run(b),
 "load_run dt": lambda b: ddff.load_run("missing.csv", dt=b),
 "save_run path": lambda b: ddff.save_run(b, {"r": r, "y_mot": r}, dt=20e-6),
 "save_run signals": lambda b: ddff.save_run("run.csv", b, dt=20e-6),
 "save_run signal": lambda b: ddff.save_run("run.csv", {"r": b, "y_mot": r}, dt=20e-6),
 "save_run dt": lambda b: ddff.save_run("run.csv", {"r": r, "y_mot": r}, dt=b),
 "save_run comment": lambda b: ddff.save_run("run.csv", {"r": r, "y_mot": r}, dt=20e-6, comment=b),
 "MeasuredRun signals": lambda b: _run(b),
 "MeasuredRun signal": lambda b: _run({"r": b, "y_mot": r}),
 "MeasuredRun dt": lambda b: _run(dt=b),
 "MeasuredRun source": lambda b: ddff.MeasuredRun({"r": r, "y_mot": r}, 20e-6, source=b),
 "MeasuredRun meta": lambda b: ddff.MeasuredRun({"r": r, "y_mot": r}, 20e-6, meta=b),
 "MeasuredRun.get": lambda b: _run().get(b),
 "MeasuredRun.require_length": lambda b: _run().require_length(b, "why"),
 "load_fa": lambda b: ddff.load_fa(b),
 "save_fa design": lambda b: ddff.save_fa(b, "fa.json"),
 "save_fa path": lambda b: ddff.save_fa(design(), b),
 "save_fa stroke": lambda b: ddff.save_fa(design(), "fa.json", stroke_rad=b),
 "save_fa r_prime": lambda b: ddff.save_fa(design(), "fa.json", r_prime=b),
 "save_fa band": lambda b: ddff.save_fa(design(), "fa.json", band_rad=b),
 "save_fa provenance": lambda b: ddff.save_fa(design(), "fa.json", provenance=b),
 "save_fa unit": lambda b: ddff.save_fa(design(), "fa.json", unit=b),
 "save_fa command_unit": lambda b: ddff.save_fa(design(), "fa.json", command_unit=b),
 "save_fa schedule": lambda b: ddff.save_fa(design(), "fa.json", schedule=b),
 "FAFile doc": lambda b: FAFile(b),
 "FAFile source": lambda b: FAFile(fa().doc, source=b),
 "FAFile.rho_at": lambda b: fa().rho_at(b),
 "FAFile.fir_taps_at": lambda b: fa().fir_taps_at(b),
 "FAFile.prediction_miss_rms": lambda b: fa().prediction_miss_rms(b, W),
 "FAFile.prediction_miss_rms window": lambda b: fa().prediction_miss_rms(r, b),
 "FAFile.iteration_order basis": lambda b: fa().iteration_order(basis=b, order=7, dt=20e-6),
 "FAFile.iteration_order order": lambda b: fa().iteration_order(basis="fir", order=b, dt=20e-6),
 "FAFile.iteration_order dt": lambda b: fa().iteration_order(basis="fir", order=7, dt=b),
 "read_frf": lambda b: ddff.read_frf(b),
 "write_frf path": lambda b: ddff.write_frf(b, _EQ1),
 "write_frf frf": lambda b: ddff.write_frf("frf.csv", b),
 "multisine": lambda b: ddff.multisine(b),
 "multisine rms": lambda b: ddff.multisine(rms_v=b),
 "FRFData f": lambda b: ddff.FRFData(b, [1.0, 2.0]),
 "FRFData h": lambda b: ddff.FRFData([1.0, 2.0], b),
 "vector_fit": lambda b: ddff.vector_fit(b, [1.0, 2.0], n_pairs=1),
 "vector_fit n": lambda b: ddff.vector_fit([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], n_pairs=b),
 "VectorFit.evaluate": lambda b: identified().vf.evaluate(b),
 "fit_modal": lambda b: ddff.fit_modal(b),
 "fit_modal band": lambda b: ddff.fit_modal(_EQ1, band_hz=b),
 "fit_modal n": lambda b: ddff.fit_modal(_EQ1, n_modes=b),
 "IdentificationResult.freqresp": lambda b: identified().freqresp(b),
 "IdentificationResult.freqresp output": lambda b: identified().freqresp(_F, output=b),
 "identify_twin twin": lambda b: ddff.identify_twin(b, C),
 "identify_twin ctrl": lambda b: ddff.identify_twin(twin(), b),
 # dt=None is the default (a whole identification, a second): not a bad value
 "identify_twin dt": lambda b: None if b is None else ddff.identify_twin(twin(), C, dt=b),
 "identify_twin n_periods": lambda b: ddff.identify_twin(twin(), C, n_periods=b),
 "identify_twin band": lambda b: ddff.identify_twin(twin(), C, band_hz=b),
 "TwinParams": lambda b: ddff.TwinParams(coulomb_friction_nm=b),
 "TwinParams modes": lambda b: ddff.TwinParams(modes=b),
 "TwinParams mir": lambda b: ddff.TwinParams(mirror_coefficients=b),
 "TwinParams substeps": lambda b: ddff.TwinParams(friction_substeps=b),
 "TwinParams.equivalent_delay_s": lambda b: ddff.TwinParams().equivalent_delay_s(b),
 "TwinParams.from_model": lambda b: ddff.TwinParams.from_model(b, 20e-6),
 "TwinParams.from_model dt": lambda b: ddff.TwinParams.from_model(ddff.ModalPlant(), b),
 "GalvoTwin": lambda b: ddff.GalvoTwin(b),
 "GalvoTwin dt": lambda b: ddff.GalvoTwin(dt=b),
 "GalvoTwin.freqresp": lambda b: twin().freqresp(b),
 "GalvoTwin.freqresp output": lambda b: twin().freqresp(_F, output=b),
 "GalvoTwin.tf": lambda b: twin().tf(b),
 "GalvoTwin.measurement_noise": lambda b: twin().measurement_noise(b, np.random.default_rng(0)),
 "GalvoTwin.measurement_noise rng": lambda b: twin().measurement_noise(10, b),
 "GalvoTwin.batch_stepper": lambda b: ddff.GalvoTwin.batch_stepper(b),
 "relative_deviations": lambda b: ddff.relative_deviations(b, ddff.ModalPlant()),
 "relative_deviations reference": lambda b: ddff.relative_deviations(ddff.TwinParams(), b),
 "relative_deviations dt": lambda b: ddff.relative_deviations(ddff.TwinParams(), ddff.ModalPlant(), dt=b),
 "twin_deviations": lambda b: ddff.twin_deviations(b),
 "axis_twin plant": lambda b: ddff.axis_twin(b, 20e-6),
 "axis_twin dt": lambda b: ddff.axis_twin(ddff.ModalPlant(), b),
 "axis_twin gain": lambda b: ddff.axis_twin(ddff.ModalPlant(), 20e-6, gain_error=b),
 "axis_twin lag": lambda b: ddff.axis_twin(ddff.ModalPlant(), 20e-6, lag_hz=b),
 "axis_twin noise": lambda b: ddff.axis_twin(tfplant(), 20e-6, noise_rms=b),
 "axis_twin limit": lambda b: ddff.axis_twin(tfplant(), 20e-6, u_limit=b),
 "AxisTwin plant": lambda b: ddff.AxisTwin(b, 20e-6),
 "AxisTwin dt": lambda b: ddff.AxisTwin(tfplant(), b),
 "AxisTwin quantization": lambda b: ddff.AxisTwin(tfplant(), 20e-6, quantization=b),
 "AxisTwin.freqresp": lambda b: ddff.AxisTwin(tfplant(), 20e-6).freqresp(b),
 "AxisTwin.measurement_noise": lambda b: ddff.AxisTwin(tfplant(), 20e-6).measurement_noise(b, None),
 "simulate_loop plant": lambda b: ddff.simulate_loop(b, C, u_mff=u, r=r),
 "simulate_loop ctrl": lambda b: ddff.simulate_loop(model, b, u_mff=u, r=r),
 "simulate_loop u": lambda b: ddff.simulate_loop(model, C, u_mff=b, r=r),
 "simulate_loop r": lambda b: ddff.simulate_loop(model, C, u_mff=u, r=b),
 "simulate_loop fa": lambda b: ddff.simulate_loop(model, C, u_mff=u, r=r, r_prime=r, fa=b),
 "simulate_loop mirror": lambda b: ddff.simulate_loop(model, C, u_mff=u, r=r, mirror=b),
 "simulate_loop engine": lambda b: ddff.simulate_loop(model, C, u_mff=u, r=r, engine=b),
 "simulate_loop rng": lambda b: ddff.simulate_loop(ddff.GalvoTwin(), C, u_mff=u, r=r, rng=b),
 "closed_loop_ss plant": lambda b: ddff.closed_loop_ss(b, C),
 "closed_loop_ss ctrl": lambda b: ddff.closed_loop_ss(twin().linear_ss(), b),
 "closed_loop_poles plant": lambda b: ddff.closed_loop_poles(b, C),
 "closed_loop_poles ctrl": lambda b: ddff.closed_loop_poles(model, b),
 "loop_margins": lambda b: ddff.loop_margins(b, C),
 "loop_margins ctrl": lambda b: ddff.loop_margins(model, b),
 "loop_margins n": lambda b: ddff.loop_margins(model, C, n_freq=b),
 "LoopMargins.summary": lambda b: ddff.loop_margins(model, C, n_freq=100).summary(b),
 "measure_frf": lambda b: ddff.measure_frf(ddff.GalvoTwin(ddff.TwinParams().linear()), C, n_periods=b),
 "PID": lambda b: ddff.PID(b, 1.0, 1.0, 1.0),
 "PID integral": lambda b: ddff.PID(1.0, b, 1.0, 1.0),
 "PID.freqresp": lambda b: ddff.PID(1.0, 100.0, 1000.0, 5000.0).freqresp(b),
 "Notch": lambda b: ddff.Notch(b, 1.0, 1.0),
 "Notch depth": lambda b: ddff.Notch(1000.0, b, 100.0),
 "LowPass": lambda b: ddff.LowPass(b),
 "LowPass order": lambda b: ddff.LowPass(5000.0, order=b),
 "LowPass damping": lambda b: ddff.LowPass(5000.0, damping=b),
 "pid_tf pid": lambda b: ddff.pid_tf(b, 20e-6),
 "pid_tf dt": lambda b: ddff.pid_tf(ddff.PID(1.0, 100.0, 1000.0, 5000.0), b),
 "pid_tf prewarp": lambda b: ddff.pid_tf(ddff.PID(1.0, 100.0, 1000.0, 5000.0), 20e-6, prewarp_hz=b),
 "notch_tf notch": lambda b: ddff.notch_tf(b, 20e-6),
 "notch_tf dt": lambda b: ddff.notch_tf(ddff.Notch(1000.0, -10.0, 100.0), b),
 "lowpass_tf lowpass": lambda b: ddff.lowpass_tf(b, 20e-6),
 "lowpass_tf dt": lambda b: ddff.lowpass_tf(ddff.LowPass(5000.0), b),
 "default_feedback": lambda b: ddff.default_feedback(b),
 "FeedbackDesign": lambda b: ddff.FeedbackDesign(pid=b),
 "FeedbackDesign notches": lambda b: ddff.FeedbackDesign(notches=b),
 "FeedbackDesign lowpasses": lambda b: ddff.FeedbackDesign(lowpasses=b),
 "FeedbackDesign prewarp": lambda b: ddff.FeedbackDesign(prewarp_hz=b),
 "FeedbackDesign.discretize": lambda b: ddff.FeedbackDesign().discretize(b),
 "FeedbackDesign.blocks": lambda b: ddff.FeedbackDesign().blocks(b),
 "FeedforwardStructure reference": lambda b: ddff.FeedforwardStructure(b, _structure().feedforward,
                                                                       _structure().fa_input),
 "FeedforwardStructure feedforward": lambda b: ddff.FeedforwardStructure(_structure().reference, b,
                                                                         _structure().fa_input),
 "FeedforwardStructure fa_input": lambda b: ddff.FeedforwardStructure(_structure().reference,
                                                                      _structure().feedforward, b),
 "FeedforwardStructure.paper": lambda b: ddff.FeedforwardStructure.paper(b),
 "FeedforwardStructure.signals": lambda b: _structure().signals(b),
 "FeedforwardStructure.tf": lambda b: _structure().tf(b),
 "check_structure structure": lambda b: ddff.check_structure(b, r),
 "check_structure r": lambda b: ddff.check_structure(_structure(), b),
 "check_structure u_ff": lambda b: ddff.check_structure(_structure(), r, u_ff=b),
 "check_structure rtol": lambda b: ddff.check_structure(_structure(), r, rtol=b),
 "run_experiment conditions": lambda b: ddff.run_experiment(ddff.ExperimentSettings(conditions=b)),
 "run_experiment twin_overrides": lambda b: ddff.run_experiment(ddff.ExperimentSettings(twin_overrides=b)),
 # run_experiment(None) is the whole experiment with defaults (seconds): not a bad value
 "run_experiment settings": lambda b: None if b is None else ddff.run_experiment(b),
 "run_experiment model": lambda b: ddff.run_experiment(model=b, conditions=()),
 "ExperimentSettings order": lambda b: ddff.ExperimentSettings(order=b),
 "ExperimentSettings seed": lambda b: ddff.ExperimentSettings(seed=b),
 "ExperimentSettings dt": lambda b: ddff.ExperimentSettings(dt=b),
 "ExperimentSettings basis": lambda b: ddff.ExperimentSettings(basis=b),
 "ExperimentSettings u_limit": lambda b: ddff.ExperimentSettings(u_limit_v=b),
 # a string is a valid output directory (the whole reproduction, seconds), None the default settings
 "reproduce out_dir": lambda b: None if isinstance(b, str) else ddff.reproduce(b),
 "reproduce settings": lambda b: None if b is None else ddff.reproduce("out", b),
 # submodules' public functions (key: module.name)
 "additive.prediction_filter model": lambda b: ddff.additive.prediction_filter(b, C),
 "additive.prediction_filter controller": lambda b: ddff.additive.prediction_filter(model, b),
 "additive.prediction_filter fa0": lambda b: ddff.additive.prediction_filter(model, C, b),
 "additive.structure_prediction_filter": lambda b: ddff.additive.structure_prediction_filter(b, C),
 "additive.structure_prediction_filter controller": lambda b: ddff.additive.structure_prediction_filter(
     _structure(), b),
 "additive.apply_prediction_filter filt": lambda b: ddff.additive.apply_prediction_filter(b, r, 10),
 "additive.apply_prediction_filter y0": lambda b: ddff.additive.apply_prediction_filter(C, b, 10),
 "additive.apply_prediction_filter m_ed": lambda b: ddff.additive.apply_prediction_filter(C, r, b),
 "systems.check_same_dt": lambda b: ddff.systems.check_same_dt(("a", 20e-6), ("b", b)),
 "units.format_si": lambda b: ddff.units.format_si(b, "rad"),
 "units.format_si unit": lambda b: ddff.units.format_si(1e-6, b),
 "units.format_si digits": lambda b: ddff.units.format_si(1e-6, "rad", digits=b),
 "vectfit.relative_weights": lambda b: ddff.vectfit.relative_weights(b),
 "identify.frf_weights": lambda b: ddff.identify.frf_weights(b),
 "identify.frf_weights floor": lambda b: ddff.identify.frf_weights(_EQ1, floor=b),
 "identify.known_factors": lambda b: ddff.identify.known_factors(b, zoh_dt_s=20e-6, known_lag_hz=None),
 "fafile.fa_document": lambda b: ddff.fafile.fa_document(b),
 "fafile.fa_document stroke": lambda b: ddff.fafile.fa_document(design(), stroke_rad=b),
}

#: Public callables taking arguments that have no hand-written hostile calls, and why.
#: (Each is still called by the systematic tests below: unknown keyword, no arguments,
#: one positional argument from BAD.)
EXEMPT = {
    # results: built by ddff from checked inputs, not by users from their data
    "AdditiveFFDesign", "BatchDesign", "JointDesign", "DeadbeatFF", "IdentificationResult", "VectorFit",
    "LoopRun", "LoopMargins", "PositioningMetrics", "ConditionResult", "Reproduction", "PaperResult",
    # built by load_config from a checked file (its hostile input is test_config_forms / test_fuzz)
    "AxisConfig",
}


def _public_modules():
    names = [m.name for m in pkgutil.iter_modules(ddff.__path__) if not m.name.startswith(("_", "cli"))]
    return [importlib.import_module(f"ddff.{n}") for n in sorted(names)]


def _is_target(obj) -> bool:
    """A public callable the user may call: not a module, constant, exception or typing construct."""
    if inspect.ismodule(obj) or not callable(obj) or typing.get_origin(obj) is not None:
        return False
    if inspect.isclass(obj) and (issubclass(obj, BaseException) or getattr(obj, "_is_protocol", False)):
        return False  # exceptions take a message; typing.Protocol classes are not instantiated
    return True


def _public_callables() -> dict[str, object]:
    """``qualified name -> callable`` for ``ddff.__all__`` and every public submodule's ``__all__``."""
    out: dict[str, object] = {}
    seen: set[int] = set()
    for prefix, mod in [("ddff", ddff)] + [(m.__name__, m) for m in _public_modules()]:
        for name in getattr(mod, "__all__", ()):
            obj = getattr(mod, name)
            if _is_target(obj) and id(obj) not in seen:
                seen.add(id(obj))
                out[f"{prefix}.{name}"] = obj
    return out


PUBLIC = _public_callables()

#: Calls the systematic tests must not make: they start real work that takes seconds.
#: (Their hostile values are covered in CALLS, which skips the same values.)
LONG = {
    ("ddff.run_experiment", "none"): "run_experiment() runs the whole experiment with the default settings",
    ("ddff.run_experiment", "None"): "run_experiment(None) is run_experiment()",
    ("ddff.reproduce", "'x'"): "reproduce('x') writes the whole reproduction into ./x",
}

#: Known escapes, in modules this test's change could not edit: ``name -> (tests, reason)``,
#: the tests among "kw" (unknown keyword), "none" (no arguments), "bad" (one BAD
#: positional). Most are Python's TypeError for arguments that do not bind: the module
#: lacks the ``checked_api(globals())`` line the other modules end with. The xfail is
#: strict: once fixed, the test XPASSes (fails) until the entry is removed.
_BINDING = "TypeError for arguments that do not bind: {} needs checked_api(globals()) at its end"
KNOWN_ESCAPES: dict[str, tuple[str, str]] = {}


def _outcome(call) -> str | None:
    """None if ``call()`` succeeds or raises a one-line DDFFInputError, else what escaped."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            call()
        except ddff.DDFFInputError as exc:
            if not str(exc) or "\n" in str(exc):
                return f"DDFFInputError without a one-line message: {str(exc)!r}"
        except Exception as exc:  # noqa: BLE001 - what this test exists to catch
            return f"{type(exc).__name__}: {exc}"
    return None


def _names(test: str) -> list:
    """The public names for ``test`` ("kw", "none", "bad"), known escapes marked xfail (strict)."""
    out = []
    for name in sorted(PUBLIC):
        tests, reason = KNOWN_ESCAPES.get(name, ("", ""))
        out.append(pytest.param(name, marks=pytest.mark.xfail(strict=True, reason=reason)) if test in tests.split()
                   else name)
    return out


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    """Every call runs in a fresh directory: a call that writes files never writes into the repository."""
    monkeypatch.chdir(tmp_path)


@pytest.mark.parametrize("name", sorted(CALLS))
def test_bad_values_are_ddff_input_errors(name):
    escaped = [f"{bad!r}: {why}" for bad in BAD if (why := _outcome(lambda bad=bad: CALLS[name](bad)))]
    assert not escaped, escaped


@pytest.mark.parametrize("name", _names("kw"))
def test_unknown_keyword_is_ddff_input_error(name):
    with pytest.raises(ddff.DDFFInputError) as info:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            PUBLIC[name](__bogus__=1)
    assert str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("name", _names("none"))
def test_no_arguments_succeed_or_are_ddff_input_errors(name):
    if (name, "none") in LONG:
        pytest.skip(LONG[name, "none"])
    assert _outcome(PUBLIC[name]) is None


@pytest.mark.parametrize("name", _names("bad"))
def test_one_bad_positional_argument_is_ddff_input_error(name):
    escaped = [
        f"{bad!r}: {why}"
        for bad in BAD
        if (name, repr(bad)) not in LONG and (why := _outcome(lambda bad=bad: PUBLIC[name](bad)))
    ]
    assert not escaped, escaped


def _takes_arguments(obj) -> bool:
    try:
        return bool(inspect.signature(obj).parameters)
    except (TypeError, ValueError):
        return False


def test_every_public_callable_has_hostile_value_calls():
    """A new public function or class gets hostile-value calls in CALLS (or a reason in EXEMPT)."""
    called = {key.split()[0] for key in CALLS if "." not in key.split()[0]}  # the function or constructor
    covered = called | {key.split()[0].split(".")[0] for key in CALLS}  # or a method of the class
    missing = [
        name
        for name in ddff.__all__
        if _is_target(getattr(ddff, name)) and _takes_arguments(getattr(ddff, name))
        and name not in covered and name not in EXEMPT
    ]
    assert not missing, f"add calls with BAD values to CALLS (or a reason to EXEMPT) for {missing}"
    assert not EXEMPT & called, f"exempt and covered: {EXEMPT & called}"
    stale = EXEMPT - set(ddff.__all__)
    assert not stale, f"EXEMPT names that are not public: {stale}"
    unknown = {key.split()[0] for key in CALLS} - {
        f"{cls}.{m}" for cls in ddff.__all__ for m in dir(getattr(ddff, cls)) if inspect.isclass(getattr(ddff, cls))
    } - set(ddff.__all__) - {name.removeprefix("ddff.") for name in PUBLIC}
    assert not unknown, f"CALLS keys must start with a public name (Class.method, module.name): {unknown}"


# ------------------------------------------------------------------ the audit's reproducers
@pytest.mark.parametrize(
    ("call", "named"),
    [
        (lambda p: ddff.axis_twin("x", 1e-5), "plant"),
        (lambda p: ddff.save_fa("x", p / "fa.json"), "design"),
        (lambda p: ddff.save_run(p / "run.csv", 5, dt=1), "signals"),
        (lambda p: ddff.save_run(p / "run.csv", {"r": r, "y_mot": r}, dt="a"), "dt"),
        (lambda p: ddff.check_structure(1, r), "structure"),
        (lambda p: ddff.identify_twin(1, 2), "twin"),
        (lambda p: ddff.ModalPlant(foo=1), "ModalPlant has no parameter 'foo'"),
        (lambda p: ddff.ExperimentSettings(foo=1), "ExperimentSettings has no parameter 'foo'"),
        (lambda p: ddff.PID(), "PID is missing the required arguments 'kp'"),
        (lambda p: ddff.Notch(1000.0), "Notch is missing the required arguments 'depth_db', 'width_hz'"),
        (lambda p: ddff.Mode(1000.0, 0.01), "Mode is missing the required argument 'coefficient'"),
        (lambda p: ddff.Band(), "Band is missing the required arguments 'center_hz'"),
        (lambda p: ddff.LowPass(), "LowPass is missing the required argument 'freq_hz'"),
        (lambda p: ddff.LowPass(1.0, 2, 0.5, 4), "LowPass takes at most 3 positional arguments, got 4"),
        (lambda p: ddff.TwinParams(0.003, ksa_nm_per_v=0.003), "TwinParams got 'ksa_nm_per_v' twice"),
        (lambda p: ddff.design_additive_ff(r, r, model=model, controller=C, window=W, oder=7),
         "unexpected keyword argument 'oder'"),
        (lambda p: ddff.deadbeat_ff(model, 1e-3), "missing 1 required positional argument: 'settling_samples'"),
    ],
)
def test_audited_escapes_are_named_input_errors(tmp_path, call, named):
    with pytest.raises(ddff.DDFFInputError) as info:
        call(tmp_path)
    assert named in str(info.value) and "\n" not in str(info.value)
    assert not list(tmp_path.iterdir())  # refused before anything is written


def test_the_argument_check_converts_binding_errors_only():
    """A TypeError from inside a public function is a bug: it is not turned into an input error."""
    from ddff._checks import checked_call

    @checked_call
    def f(x):
        return len(x)  # TypeError inside, for an int

    with pytest.raises(ddff.DDFFInputError, match="unexpected keyword argument 'y'"):
        f(1, y=2)
    with pytest.raises(TypeError) as info:
        f(1)
    assert not isinstance(info.value, ddff.DDFFInputError)
    assert inspect.signature(f) == inspect.signature(f.__wrapped__)


def test_checked_classes_keep_signature_pickling_and_replace():
    import copy
    import dataclasses
    import pickle

    m = ddff.Mode(1000.0, 0.01, 0.3)
    assert pickle.loads(pickle.dumps(m)) == m and copy.deepcopy(m) == m
    assert list(inspect.signature(ddff.Mode).parameters) == ["freq_hz", "damping", "coefficient", "mirror_coefficient"]
    assert dataclasses.replace(m, damping=0.02).damping == 0.02
    with pytest.raises(ddff.DDFFInputError, match="Mode has no parameter 'dampin'"):
        dataclasses.replace(m, dampin=0.02)


def _warning_categories():
    """``(file:line, category name)`` of every ``warnings.warn`` / ``warn`` call in src/ddff."""
    import ast
    from pathlib import Path

    for path in sorted(Path(ddff.__file__).parent.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.Call):
                continue
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) and getattr(f.value, "id", "") == "warnings" else (
                f.id if isinstance(f, ast.Name) else "")
            if name != "warn":
                continue
            cat = node.args[1] if len(node.args) > 1 else next((k.value for k in node.keywords if k.arg == "category"),
                                                              None)
            yield f"{path.name}:{node.lineno}", getattr(cat, "id", getattr(cat, "attr", repr(cat)))


def test_every_warning_is_a_ddff_warning():
    """ddff warns with its own classes (``ddff.DDFFWarning`` subclasses); deprecations use
    Python's DeprecationWarning, which the test suite turns into errors inside ddff."""
    found = list(_warning_categories())
    assert found
    bad = [
        (where, cat)
        for where, cat in found
        if cat != "DeprecationWarning"
        and not (where.startswith("_checks.py:") and cat == "category")  # the helper ddff._checks.warn
        and not (isinstance(getattr(ddff.errors, cat, None), type) and issubclass(getattr(ddff.errors, cat),
                                                                                  ddff.DDFFWarning))
    ]
    assert not bad, f"warnings that are not ddff warnings (or deprecations): {bad}"


def test_vector_fit_warns_with_a_ddff_warning_at_the_callers_line():
    f = np.arange(100.0, 1e4, 10)
    noisy = ddff.ModalPlant().freqresp(f) * (1 + 0.01 * np.random.default_rng(0).standard_normal(f.size))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ddff.vector_fit(f, noisy, n_pairs=6, n_iter=1)
    assert [w.category for w in caught] == [ddff.IdentificationWarning] and caught[0].filename == __file__


def test_public_methods_bind_their_arguments_as_functions_do():
    """A public method (plain, static or class) called with an unknown keyword or a missing
    argument is a DDFFInputError naming it, as a function is (checked_api wraps them too)."""
    c = ddff.default_feedback()
    for call, says in (
        (lambda: c.filter([1.0], bogus=1), "DiscreteTF.filter() got an unexpected keyword argument 'bogus'"),
        (lambda: ddff.DiscreteTF.from_control(bogus=1), "DiscreteTF.from_control() got an unexpected keyword"),
        (lambda: ddff.ModalPlant().discretize(), "ModalPlant.discretize() missing 1 required positional argument"),
    ):
        with pytest.raises(ddff.DDFFInputError, match=re.escape(says)):
            call()
