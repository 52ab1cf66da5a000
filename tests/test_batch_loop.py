"""``ddff.loop.simulate_loops``: many twins at once, each run bit for bit as ``simulate_loop``.

Reference: the per-sample engine of ``simulate_loop`` on each plant alone (an independent
code path: Python floats and one ``ndarray.dot`` per sample), with friction stops and
reversals, quantization, saturation and every parameter of the spread differing between
the runs of one batch.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ddff import DDFFInputError, ModalPlant
from ddff.errors import UnstableLoopError
from ddff.feedback import default_feedback
from ddff.loop import _MIN_BATCH, simulate_loop, simulate_loops
from ddff.spread import PlantSpread
from ddff.twin import GalvoTwin, TwinParams

FIELDS = ("u", "u_aff", "y_mot", "y_mot_true", "y_mir", "y_mir_true", "e_mot")


def _moves():
    model = ModalPlant().discretize(20e-6)
    u = np.zeros(240)
    u[5:20], u[20:35] = 4e-2, -4e-2
    return model, u, model.filter(u)


def _twins(n, seed=3):
    """Stable twins of the default spread, some saturating, one without friction or encoder."""
    base, spread, ctrl = TwinParams(), PlantSpread(), default_feedback()
    _, u, r = _moves()
    out, i = [], 0
    while len(out) < n:
        p = spread.draw(base, seed, i)
        i += 1
        if len(out) % 3 == 1:
            p = dataclasses.replace(p, u_limit_v=0.03)  # below the FF peak: clips
        if len(out) == 4:
            p = dataclasses.replace(p, coulomb_friction_nm=0.0, encoder_resolution_rad=0.0)
        tw = GalvoTwin(p)
        try:
            simulate_loop(tw, ctrl, u_mff=u, r=r, rng=0)
        except UnstableLoopError:
            continue
        out.append(tw)
    return out


def _same(a, b):
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        assert (x is None) == (y is None), f
        if x is not None:
            assert np.array_equal(x, y), f"{f}: {np.max(np.abs(x - y))}"
    assert a.friction_events == b.friction_events and a.engine == b.engine


def test_every_run_of_a_batch_is_the_per_sample_engines_bit_for_bit():
    twins = _twins(2 * _MIN_BATCH + 3)
    model, u, r = _moves()
    ctrl = default_feedback()
    fa = [None if k % 2 else ddff_fir(k) for k in range(len(twins))]
    rp = model.delay_free.filter(u)
    seeds = [np.random.default_rng([7, k]) for k in range(len(twins))]
    got = simulate_loops(twins, ctrl, u_mff=u, r=r, r_prime=rp, fa=fa, rng=seeds)
    events = 0
    for k, (tw, run) in enumerate(zip(twins, got, strict=True)):
        ref = simulate_loop(tw, ctrl, u_mff=u, r=r, r_prime=rp, fa=fa[k], rng=np.random.default_rng([7, k]))
        _same(run, ref)
        events += ref.friction_events
    assert events > 50  # the batch exercised the friction sub-steps, not only the linear path
    assert any(np.max(np.abs(run.u)) == 0.03 for run in got)  # and the saturation


def test_a_run_does_not_depend_on_the_other_runs_of_its_batch():
    """A sweep's draw must not depend on the block it is in (same summary whatever the workers)."""
    twins = _twins(_MIN_BATCH + 4, seed=11)
    _, u, r = _moves()
    ctrl = default_feedback()
    full = simulate_loops(twins, ctrl, u_mff=u, r=r, rng=list(range(len(twins))))
    part = simulate_loops(twins[2 : 2 + _MIN_BATCH], ctrl, u_mff=u, r=r, rng=list(range(2, 2 + _MIN_BATCH)))
    for a, b in zip(full[2 : 2 + _MIN_BATCH], part, strict=True):
        _same(a, b)


def test_rows_per_run_and_lti_plants_mix():
    """Per-run signals (one row each) and an LTI plant among twins (run alone, "lti")."""
    twins = _twins(_MIN_BATCH)
    model, u, r = _moves()
    ctrl = default_feedback()
    scale = np.linspace(0.5, 1.5, _MIN_BATCH + 1)[:, None]
    plants = [*twins, model]
    got = simulate_loops(plants, ctrl, u_mff=scale * u, r=scale * r, rng=list(range(_MIN_BATCH + 1)))
    assert got[-1].engine == "lti"
    for k, p in enumerate(plants):
        _same(got[k], simulate_loop(p, ctrl, u_mff=scale[k, 0] * u, r=scale[k, 0] * r, rng=k))


def test_bad_batches_name_the_argument_and_the_run():
    twins = _twins(2)
    _, u, r = _moves()
    ctrl = default_feedback()
    with pytest.raises(DDFFInputError, match=r"rng must give one generator or seed per run \(2\), got 1"):
        simulate_loops(twins, ctrl, u_mff=u, r=r, rng=[0])
    with pytest.raises(DDFFInputError, match=r"u_mff must have shape \(n,\) or \(2, n\)"):
        simulate_loops(twins, ctrl, u_mff=np.zeros((3, u.size)), r=r)
    with pytest.raises(DDFFInputError, match=r"fa must be one filter or one per run \(2\), got 3"):
        simulate_loops(twins, ctrl, u_mff=u, r=r, fa=[None] * 3)
    with pytest.raises(DDFFInputError, match=r"run 1: r must have the same length"):
        simulate_loops(twins, ctrl, u_mff=u, r=[r, r[:-1]])
    assert simulate_loops([], ctrl, u_mff=u, r=r) == []


def ddff_fir(k):
    from ddff import DiscreteTF

    taps = np.array([1.0, -2.0, 1.0]) * 1e-3 * (1 + k)
    return DiscreteTF(taps, [1.0], 20e-6)
