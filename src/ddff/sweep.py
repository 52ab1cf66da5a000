"""Robustness studies over a spread of plants: ``ddff sweep`` and :func:`sweep`.

Before one trusts a one-shot tuning method on a production line, the question is: over
the spread of units, how often does it meet spec after one learning run? :func:`sweep`
draws ``N`` true plants around the config's twin (``[sweep]``: a
:class:`ddff.spread.PlantSpread`; draw ``i`` depends only on ``(seed, i)``) and runs, per
draw and condition, what a user would: the model-based FF alone (the learning run), the
design from it -- ddff's safe design and the paper's, from the same run -- its
validation run, and a second design with guarded iteration and its run. Meets spec:
motor and mirror inside the band from the target time to the window end.

Records go to ``DIR/draws.jsonl`` as they come (one JSON object per draw and condition;
an interrupted study is resumed by the same command: finished draws are kept, none is
computed twice), the study's figures to ``DIR/summary.json`` and ``DIR/report.html``.
Draws run in blocks (:func:`run_block`, up to :data:`BLOCK_DRAWS`): the runs of a block
are simulated together (:func:`ddff.loop.simulate_loops`, each run exactly as alone) and
designed one by one; blocks run in local processes (``workers``) or on a Dask cluster
(``scheduler``): :func:`ddff._executors.map_unordered`. Its speed against a draw-by-draw
engine is measured by ``benchmarks/sweep_speed.py`` (``benchmarks/README.md``).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._checks import ROUNDOFF, checked_api, side
from ._io import write_atomic
from .errors import DataWarning, DDFFInputError, DDFFWarning, PredictionAccuracyWarning, UnstableLoopError

__all__ = ["sweep", "SweepResult", "run_draw", "run_block", "summarize", "DESIGNS", "RUNS"]

#: The designs compared, ddff's default first.
DESIGNS = ("safe", "paper")
#: The stages of a record: the learning run, the first design's run, the second's.
RUNS = ("ff_only", "one_run", "two_runs")
#: Samples simulated after M_ed (the command limit and the prediction's end effect).
TAIL_SAMPLES = 60
_QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)
#: Most draws in one unit of work (:func:`run_block`): their runs are simulated together.
BLOCK_DRAWS = 50


@dataclass(frozen=True, eq=False)
class SweepResult:
    """What :func:`sweep` produced.

    Attributes
    ----------
    records : list of dict
        One per draw and condition, sorted by draw then condition (``draws.jsonl``).
    summary : dict
        The ``summary.json`` document.
    files : dict of str to Path
        ``"draws"``, ``"summary"``, ``"report"`` (when ``out`` was given).
    """

    records: list[dict[str, Any]]
    summary: dict[str, Any]
    files: dict[str, Path]


# --------------------------------------------------------------------------- one draw
def _check_outputs(paths: list[Path], config_source: str) -> None:
    """Refuse, before any draw, an output that is not a regular file (a FIFO would hang the
    appends) or that is the config itself (through a link): a sweep never replaces its input."""
    import os

    from ._io import writable_target

    config = Path(config_source) if config_source else None
    for path in paths:
        writable_target(path)
        if config is not None and config.exists() and path.exists() and os.path.samefile(path, config):
            raise DDFFInputError(f"{path}: is the same file as the config {config}; refusing to overwrite an input")


@functools.lru_cache(maxsize=4)
def study_setup(doc_json: str, source: str) -> dict[str, Any]:
    """Everything a worker needs, built once per process from the config document."""
    from .config import parse_config
    from .twin import GalvoTwin

    cfg = parse_config(json.loads(doc_json), source)
    twin = cfg.twin()
    if not isinstance(twin, GalvoTwin):
        raise DDFFInputError(
            f"{source}: ddff sweep draws plants around a modal twin (a GalvoTwin: [twin] model = 'galvo' or a "
            "modal [plant]); this config's twin is a transfer function"
        )
    if not cfg.paper_structure:
        raise DDFFInputError(f"{source}: ddff sweep runs the paper's structure (deadbeat u_mff) only")
    model, controller = cfg.model(), cfg.controller()
    conds = {}
    for name, cond in cfg.conditions.items():
        conds[name] = (cond, cond.design_ff(model, horizon=cond.window[1] + 1 + TAIL_SAMPLES))
    return {
        "cfg": cfg,
        "model": model,
        "controller": controller,
        "base": twin.params,
        "spread": cfg.spread(),
        "conds": conds,
    }


def drawn_params(s: dict[str, Any], seed: int, i: int, noise: float | None) -> Any:
    """The twin parameters of draw ``i`` (with the noise override): what the sweep runs."""
    params = s["spread"].draw(s["base"], seed, i)
    if noise is not None:
        params = dataclasses.replace(params, encoder_noise_rms_rad=noise, mirror_noise_rms_rad=noise)
    return params


def simulator(s: dict[str, Any], ff: Any, seed: int, i: int, c_idx: int) -> Callable[..., Any]:
    """``sim(plant, k, fa=None)``: run ``k`` of draw ``i``, condition ``c_idx``.

    Its noise comes from ``(seed, i, c_idx, k)`` only.
    """
    from .loop import simulate_loop

    def sim(plant: Any, k: int, fa: Any = None) -> Any:
        rng = np.random.default_rng([seed, i, c_idx, k])
        return simulate_loop(plant, s["controller"], u_mff=ff.u_mff, r=ff.r, r_prime=ff.r_prime, fa=fa, rng=rng)

    return sim


def _n_clipped(u: np.ndarray, u_limit: float | None) -> int:
    """Samples of ``u`` at the limit (to round-off: the twin's clip gives the limit itself) or beyond."""
    return 0 if u_limit is None else int(np.count_nonzero(side(np.abs(u), u_limit, ROUNDOFF * u_limit) >= 0))


def _metrics(cond: Any, run: Any, band: float, u_limit: float | None) -> dict[str, Any]:
    mot = cond.evaluate(run.y_mot, band_rad=band)
    mir = cond.evaluate(run.y_mir, band_rad=band)
    return {
        "meets": bool(mot.meets_spec and mir.meets_spec),
        "meets_motor": bool(mot.meets_spec),
        "meets_mirror": bool(mir.meets_spec),
        "rms_motor_rad": mot.rms_rad,
        "rms_mirror_rad": mir.rms_rad,
        "settling_motor_s": _finite(mot.settling_s),
        "settling_mirror_s": _finite(mir.settling_s),
        "peak_after_motor_rad": mot.peak_after_target_rad,
        "peak_after_mirror_rad": mir.peak_after_target_rad,
        "peak_u_v": float(np.max(np.abs(run.u))),
        "peak_u_aff_v": float(np.max(np.abs(run.u_aff))) if run.u_aff is not None else 0.0,
        "n_clipped": _n_clipped(run.u, u_limit),
    }


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def draw_design(name: str, s: dict[str, Any], ff: Any, cond: Any, run: Any, rho0: Any, miss: float | None) -> Any:
    from .additive import design_additive_ff

    kw: dict[str, Any] = {}
    if name == "safe":
        kw, _ = s["cfg"].design_options({"y_mir": run.y_mir, "u": run.u}, fa_input=ff.r_prime, rho0_miss_rms=miss)
    order = s["cfg"].order if rho0 is None else max(s["cfg"].order, int(np.size(rho0)) - 1)
    return design_additive_ff(
        ff.r,
        run.y_mot,
        model=s["model"],
        controller=s["controller"],
        window=cond.window,
        order=order,
        basis=s["cfg"].basis,
        rho0=rho0,
        **kw,
    )


def validation_twin(cfg: Any, params: Any, design: str, twin: Any = None) -> tuple[float | None, Any]:
    """``(u_limit, twin)`` of a design's validation runs: the safe design's saturate at the amplifier's limit.

    ``twin``, the draw's twin already built from ``params``, is returned as it is when the
    design's runs do not saturate (building a twin is not free).
    """
    from .twin import GalvoTwin

    u_limit = cfg.safe_design["actuator"].get("u_limit_v") if design == "safe" else None
    if u_limit is None and twin is not None:
        return None, twin
    params = params if u_limit is None else dataclasses.replace(params, u_limit_v=u_limit)
    return u_limit, GalvoTwin(params, dt=cfg.dt)


def _job(job: object, name: str) -> tuple[Any, ...]:
    """A task of :func:`run_draw` / :func:`run_block`: five fields, the first two strings."""
    if not (isinstance(job, tuple) and len(job) == 5 and all(isinstance(x, str) for x in job[:2])):
        raise DDFFInputError(
            f"{name}: job must be a tuple (config JSON, source, seed, draws, noise), got {type(job).__name__}"
        )
    return job


def run_draw(job: tuple[str, str, int, int, float | None]) -> list[dict[str, Any]]:
    """Every condition of one draw: one record each (:func:`run_block` of one draw).

    Parameters
    ----------
    job : (config document as JSON, source, seed, draw index, noise RMS or None)
        ``noise`` None keeps the twin's own noise.

    Returns
    -------
    list of dict
    """
    doc_json, source, seed, i, noise = _job(job, "run_draw")
    return run_block((doc_json, source, seed, (int(i),), noise))


def run_block(job: tuple[str, str, int, Sequence[int], float | None]) -> list[dict[str, Any]]:
    """Every condition of a block of draws: one record per draw and condition (the unit of work).

    The draws of a block are simulated together (:func:`ddff.loop.simulate_loops`: each
    run exactly as alone, so a draw's record does not depend on the block it is in) and
    designed one by one, stage by stage: learning runs, first designs, their runs,
    second designs, their runs.

    Parameters
    ----------
    job : (config document as JSON, source, seed, draw indices, noise RMS or None)
        ``noise`` None keeps the twin's own noise.

    Returns
    -------
    list of dict
        Sorted by draw, then condition.
    """
    from .closedloop import closed_loop_poles
    from .loop import STABILITY_TOLERANCE
    from .twin import GalvoTwin

    doc_json, source, seed, draws, noise = _job(job, "run_block")
    s = study_setup(doc_json, source)
    cfg = s["cfg"]
    base: dict[int, dict[str, Any]] = {}
    twins, validation = {}, {}
    for i in (int(v) for v in draws):
        params = drawn_params(s, seed, i, noise)
        twin = GalvoTwin(params, dt=cfg.dt)
        radius = float(np.max(np.abs(closed_loop_poles(twin, s["controller"]))))
        stable = radius <= 1.0 + STABILITY_TOLERANCE
        base[i] = {"stable": bool(stable), "params": s["spread"].describe(params, s["base"]), "max_pole_radius": radius}
        if stable:
            twins[i] = twin
            validation[i] = {d: validation_twin(cfg, params, d, twin) for d in DESIGNS}
    by_cond = []
    for c_idx, (name, (cond, ff)) in enumerate(s["conds"].items()):
        recs = {
            i: {"draw": i, "condition": name, "stable": b["stable"], "params": b["params"]} for i, b in base.items()
        }
        for i, b in base.items():
            recs[i]["max_pole_radius"] = b["max_pole_radius"]
        if twins:
            _run_condition(s, cond, ff, seed, c_idx, twins, validation, recs)
        by_cond.append(recs)
    return [recs[i] for i in sorted(base) for recs in by_cond]


def _run_condition(
    s: dict[str, Any],
    cond: Any,
    ff: Any,
    seed: int,
    c_idx: int,
    twins: dict[int, Any],
    validation: dict[int, dict[str, tuple]],
    recs: dict[int, dict[str, Any]],
) -> None:
    """One condition of a block's stable draws, stage by stage; fills ``recs``."""
    cfg = s["cfg"]
    t0 = time.perf_counter()
    stable = sorted(twins)
    caught: dict[int, list[warnings.WarningMessage]] = {i: [] for i in stable}
    runs0 = _simulate(s, ff, seed, c_idx, 0, [(i, twins[i], None) for i in stable], caught)
    chains: dict[tuple[int, str], dict[str, Any]] = {}
    for i in stable:
        recs[i]["ff_only"] = _metrics(cond, runs0[i], cfg.band, None)
        for d in DESIGNS:
            chains[(i, d)] = {"one_run": None, "two_runs": None, "prediction_miss_rad": None, "errors": []}
    # stage 1: the first designs (rho0 = 0) and their runs
    first = {}
    for (i, d), out in chains.items():
        first[(i, d)] = _guarded(out, caught[i], draw_design, d, s, ff, cond, runs0[i], None, None)
    lanes = [(i, d) for (i, d), d1 in first.items() if d1 is not None]
    jobs = [((i, d), validation[i][d][1], first[(i, d)].tf()) for i, d in lanes]
    runs1 = _simulate(s, ff, seed, c_idx, 1, jobs, caught)
    second = {}
    for i, d in lanes:
        out, d1, run1 = chains[(i, d)], first[(i, d)], runs1.get((i, d))
        if run1 is None:
            continue
        out["one_run"] = _metrics(cond, run1, cfg.band, validation[i][d][0])
        out["order_1"] = d1.basis.order
        miss1 = d1.prediction_miss_rms(run1.y_mot)
        out["prediction_miss_rad"] = miss1
        second[(i, d)] = _guarded(out, caught[i], draw_design, d, s, ff, cond, run1, d1.rho, miss1)
    # stage 2: the second designs (rho0 = the first) and their runs
    lanes = [key for key, d2 in second.items() if d2 is not None]
    jobs = [(key, validation[key[0]][key[1]][1], second[key].tf()) for key in lanes]
    runs2 = _simulate(s, ff, seed, c_idx, 2, jobs, caught)
    for i, d in lanes:
        out, d2, run2 = chains[(i, d)], second[(i, d)], runs2.get((i, d))
        if run2 is None:
            continue
        out["two_runs"] = _metrics(cond, run2, cfg.band, validation[i][d][0])
        out["step_2"] = float(getattr(d2, "step", 1.0))
        out["prediction_miss_2_rad"] = d2.prediction_miss_rms(run2.y_mot)
    share = (time.perf_counter() - t0) / len(stable)  # the block's time, shared by its draws
    for i in stable:
        recs[i]["designs"] = {d: chains[(i, d)] for d in DESIGNS}
        recs[i]["warnings"] = _count(caught[i])
        recs[i]["time_s"] = share


def _guarded(out: dict[str, Any], caught: list, fn: Callable[..., Any], *args: Any) -> Any:
    """``fn(*args)`` with its warnings recorded; a design that cannot be made ends the chain (None)."""
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        try:
            return fn(*args)
        except (DDFFInputError, UnstableLoopError) as exc:  # rank deficiency, an operator that cannot be inverted
            out["errors"].append(f"{type(exc).__name__}: {exc}")
            return None
        finally:
            caught.extend(got)


def _simulate(
    s: dict[str, Any], ff: Any, seed: int, c_idx: int, k: int, lanes: list[tuple[Any, Any, Any]], caught: dict
) -> dict[Any, Any]:
    """Run ``k`` of every lane ``(key, twin, F_a)`` at once; keys are draws or (draw, design).

    The noise of a lane comes from ``(seed, draw, c_idx, k)`` only (:func:`simulator`).
    """
    from .loop import simulate_loops

    if not lanes:
        return {}
    draw_of = [key if isinstance(key, int) else key[0] for key, _, _ in lanes]
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        runs = simulate_loops(
            [tw for _, tw, _ in lanes],
            s["controller"],
            u_mff=ff.u_mff,
            r=ff.r,
            r_prime=ff.r_prime,
            fa=[fa for _, _, fa in lanes],
            rng=[np.random.default_rng([seed, i, c_idx, k]) for i in draw_of],
        )
    for i in set(draw_of):  # a simulation's warning (none is known) is charged to every draw it ran
        caught[i].extend(got)
    return {key: run for (key, _, _), run in zip(lanes, runs, strict=True)}


def _count(caught: Sequence[warnings.WarningMessage]) -> dict[str, int]:
    out = {"prediction_accuracy": 0, "data": 0, "limits": 0, "other": 0}
    for w in caught:
        if issubclass(w.category, PredictionAccuracyWarning):
            out["prediction_accuracy"] += 1
        elif issubclass(w.category, DataWarning):
            out["data"] += 1
        elif issubclass(w.category, DDFFWarning):
            out["limits"] += 1
        else:
            out["other"] += 1
    return out


# --------------------------------------------------------------------------- summary
def record_stage(rec: dict[str, Any], design: str, stage: str) -> dict[str, Any] | None:
    if not rec.get("stable"):
        return None
    if stage == "ff_only":
        return rec.get("ff_only")
    return rec.get("designs", {}).get(design, {}).get(stage)


def _fraction(recs: list[dict[str, Any]], design: str, stage: str) -> float | None:
    stable = [r for r in recs if r.get("stable")]
    if not stable:
        return None
    ok = sum(1 for r in stable if (record_stage(r, design, stage) or {}).get("meets"))
    return ok / len(stable)


def _quantiles(values: list[float]) -> dict[str, float] | None:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return None
    return {f"q{int(q * 100):02d}": float(np.quantile(v, q)) for q in _QUANTILES}


def summarize(records: list[dict[str, Any]], *, draws: int, seed: int, noise_rad: float | None) -> dict[str, Any]:
    """The ``summary.json`` document of a sweep's records (fractions over stable draws).

    Parameters
    ----------
    records : list of dict
        The records of :func:`run_draw`, any order.
    draws : int
        Number of draws of the study.
    seed : int
        Its seed.
    noise_rad : float or None
        The noise override (None: the twin's).

    Returns
    -------
    dict
        ``draws``, ``stable``, ``unstable``, ``success`` (the safe design: ``ff_only``,
        ``one_run``, ``two_runs``), ``by_condition``, ``paper`` (the same for the paper's
        design), ``rms_motor_rad`` / ``rms_mirror_rad`` / ``peak_u_v`` quantiles per
        stage, ``clipped`` (cases the twin clipped at the command limit), ``seed``.
    """
    recs = sorted(records, key=lambda r: (r["draw"], r["condition"]))
    by_draw: dict[int, bool] = {}
    for r in recs:
        by_draw[r["draw"]] = by_draw.get(r["draw"], True) and bool(r.get("stable"))
    n_stable = sum(by_draw.values())
    conds = sorted({r["condition"] for r in recs})

    def block(design: str) -> dict[str, Any]:
        out: dict[str, Any] = {stage: _fraction(recs, design, stage) for stage in RUNS}
        return out

    def per_condition(design: str) -> dict[str, Any]:
        return {c: {st: _fraction([r for r in recs if r["condition"] == c], design, st) for st in RUNS} for c in conds}

    def dist(key: str, design: str) -> dict[str, Any]:
        return {st: _quantiles([(record_stage(r, design, st) or {}).get(key) for r in recs]) for st in RUNS}

    clipped = {
        d: {st: sum(1 for r in recs if ((record_stage(r, d, st) or {}).get("n_clipped") or 0) > 0) for st in RUNS[1:]}
        for d in DESIGNS
    }
    return {
        "draws": int(draws),
        "stable": int(n_stable),
        "unstable": int(draws - n_stable),
        "success": block("safe"),
        "by_condition": per_condition("safe"),
        "paper": {**block("paper"), "by_condition": per_condition("paper")},
        "rms_motor_rad": dist("rms_motor_rad", "safe"),
        "rms_mirror_rad": dist("rms_mirror_rad", "safe"),
        "peak_u_v": dist("peak_u_v", "safe"),
        "paper_peak_u_v": dist("peak_u_v", "paper"),
        "clipped": clipped,
        "seed": int(seed),
        "noise_rad": noise_rad,
    }


# --------------------------------------------------------------------------- the study
def _is_number(x: Any, none: bool = False) -> bool:
    if x is None:
        return none
    if isinstance(x, int) and not isinstance(x, bool):
        return abs(x) < 2**53
    return isinstance(x, float) and math.isfinite(x)


_METRIC_NUMBERS = ("rms_motor_rad", "rms_mirror_rad", "peak_after_motor_rad", "peak_after_mirror_rad", "peak_u_v",
                   "peak_u_aff_v")


def _is_metrics(m: Any) -> bool:
    """A metrics dict as :func:`_metrics` writes it."""
    return (
        isinstance(m, dict)
        and all(isinstance(m.get(k), bool) for k in ("meets", "meets_motor", "meets_mirror"))
        and all(_is_number(m.get(k)) for k in _METRIC_NUMBERS)
        and all(_is_number(m.get(k), none=True) for k in ("settling_motor_s", "settling_mirror_s"))
        and isinstance(m.get("n_clipped"), int)
        and not isinstance(m.get("n_clipped"), bool)
    )


def _is_record(rec: Any, conditions: Sequence[str], param_keys: set[str]) -> bool:
    """A draws.jsonl record of this study (its conditions, its drawn parameters), as a draw writes it."""
    if not (
        isinstance(rec, dict)
        and isinstance(rec.get("draw"), int)
        and not isinstance(rec["draw"], bool)
        and rec["draw"] >= 0
        and rec.get("condition") in conditions
        and isinstance(rec.get("stable"), bool)
    ):
        return False
    params = rec.get("params")
    numbers = isinstance(params, dict) and all(_is_number(v, True) for v in params.values())
    if not (numbers and set(params) == param_keys):
        return False
    if not rec["stable"]:
        return True
    designs = rec.get("designs")
    if not (_is_metrics(rec.get("ff_only")) and isinstance(designs, dict)):
        return False
    for d in DESIGNS:
        chain = designs.get(d)
        if not isinstance(chain, dict) or not all(chain.get(r) is None or _is_metrics(chain[r]) for r in RUNS[1:]):
            return False
    return True


def _read_done(path: Path, conditions: Sequence[str], param_keys: set[str]) -> tuple[list[dict[str, Any]], int]:
    """Valid records of an earlier run of the same study, complete draws only; lines dropped.

    A line is kept only if it is a record this study writes (:func:`_is_record`): an
    interrupted line, bad UTF-8, or a record of another shape (hand-edited, another
    version) is dropped like an incomplete draw, and that draw is made again.
    """
    if not path.exists():
        return [], 0
    recs: list[dict[str, Any]] = []
    dropped = 0
    for raw in path.read_bytes().splitlines():  # line by line: a damaged line is dropped, not fatal
        try:
            rec = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError):
            rec = None
        if _is_record(rec, conditions, param_keys):
            recs.append(rec)
        else:
            dropped += 1
    count: dict[int, set[str]] = {}
    for r in recs:
        count.setdefault(r["draw"], set()).add(r["condition"])
    complete = {d for d, c in count.items() if len(c) == len(conditions)}
    keep, seen = [], set()
    for r in recs:
        key = (r["draw"], r["condition"])
        if r["draw"] in complete and key not in seen:
            keep.append(r)
            seen.add(key)
    return keep, dropped + len(recs) - len(keep)


def _progress_line(done: int, total: int, t0: float) -> str:
    rate = done / max(time.perf_counter() - t0, 1e-9)
    eta = (total - done) / rate if rate > 0 else math.inf
    eta_text = f"{eta:.0f} s" if math.isfinite(eta) else "?"
    return f"\r[ddff sweep] {done}/{total} draws, {rate:.2f} draws/s, ETA {eta_text}   "


def sweep(
    config: Any,
    *,
    draws: int,
    seed: int = 0,
    out: str | Path | None = None,
    noise_rad: float | None = None,
    workers: int = 2,
    scheduler: str | None = None,
    progress: bool | Callable[[int, int], None] = False,
) -> SweepResult:
    """Run a robustness study of the config's axis over its plant spread.

    Parameters
    ----------
    config : AxisConfig or str or Path
        The axis (its twin, model, controller, conditions, ``[design]``, ``[actuator]``
        and ``[sweep]``), or a config file.
    draws : int
        Number of plants drawn (>= 1).
    seed : int
        Seed: draw ``i`` and its noise depend only on ``(seed, i)``.
    out : str or Path, optional
        Directory for ``draws.jsonl``, ``summary.json`` and ``report.html`` (created);
        an earlier, interrupted run of the same study there is resumed.
    noise_rad : float, optional
        RMS of the encoder and mirror noise of every draw (default: the twin's).
    workers : int
        Local worker processes (1: in this process).
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://host:8786``): the draws run there.
    progress : bool or callable
        True: a progress line on stderr; a callable gets ``(done, total)``.

    Returns
    -------
    SweepResult
    """
    from ._executors import map_unordered
    from .config import AxisConfig, config_to_dict, load_config

    cfg = config if isinstance(config, AxisConfig) else load_config(config)
    if isinstance(draws, bool) or not isinstance(draws, (int, np.integer)) or draws < 1:
        raise DDFFInputError(f"draws must be an integer >= 1, got {draws!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise DDFFInputError(f"seed must be an integer >= 0, got {seed!r}")
    if noise_rad is not None and not (math.isfinite(noise_rad) and noise_rad >= 0):
        raise DDFFInputError(f"noise_rad must be a number >= 0, got {noise_rad!r}")
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise DDFFInputError(f"workers must be an integer >= 1, got {workers!r}")
    doc_json = json.dumps(config_to_dict(cfg), sort_keys=True)
    setup = study_setup(doc_json, cfg.source)  # refuse a config the sweep cannot run, here and not in a worker
    settings = {
        "config_sha256": hashlib.sha256(doc_json.encode()).hexdigest(),
        "seed": int(seed),
        "noise_rad": noise_rad,
    }
    files: dict[str, Path] = {}
    done: list[dict[str, Any]] = []
    fh = None
    created: list[Path] = []  # what this call made, removed again if it fails before a draw is done
    if out is not None:
        out_dir = Path(out)
        if not out_dir.exists():
            created.append(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        files["draws"], files["summary"], files["report"] = (
            out_dir / "draws.jsonl",
            out_dir / "summary.json",
            out_dir / "report.html",
        )
        meta = out_dir / "sweep.json"
        _check_outputs([meta, files["draws"], files["summary"], files["report"]], cfg.source)
        if not meta.exists():
            created.insert(0, meta)
        if not files["draws"].exists():
            created.insert(0, files["draws"])
        if meta.exists():
            try:
                old = json.loads(meta.read_text(encoding="utf-8"))
            except (ValueError, UnicodeDecodeError) as exc:
                raise DDFFInputError(
                    f"{meta}: not a sweep.json that ddff wrote ({exc}); choose another directory"
                ) from exc
            if not isinstance(old, dict):
                raise DDFFInputError(f"{meta}: not a sweep.json that ddff wrote; choose another directory")
            if {k: old.get(k) for k in settings} != settings:
                raise DDFFInputError(
                    f"{out_dir}: holds a sweep of another config, seed or noise ({meta}); choose another directory"
                )
        write_atomic(meta, json.dumps(settings, indent=2) + "\n")
        param_keys = set(setup["spread"].describe(setup["base"], setup["base"]))
        done, dropped = _read_done(files["draws"], tuple(cfg.conditions), param_keys)
        if dropped:  # an interrupted line or an incomplete draw: keep only whole draws
            write_atomic(files["draws"], "".join(json.dumps(r) + "\n" for r in done))
        fh = files["draws"].open("a", encoding="utf-8")
    have = {r["draw"] for r in done}
    left = [i for i in range(int(draws)) if i not in have]
    # blocks of draws simulated together; at least ~4 blocks per local worker for the
    # balance, at least ~64 tasks for a cluster (whose size the client does not know)
    size = max(1, min(BLOCK_DRAWS, math.ceil(len(left) / (4 * int(workers) if scheduler is None else 64))))
    todo = [(doc_json, cfg.source, int(seed), tuple(left[k : k + size]), noise_rad) for k in range(0, len(left), size)]
    records = [r for r in done if r["draw"] < draws]
    t0 = time.perf_counter()
    n_done = len({r["draw"] for r in records})
    report = progress if callable(progress) else None
    n_new = 0
    try:
        for job, recs in map_unordered(run_block, todo, workers=int(workers), scheduler=scheduler):
            records.extend(recs)
            n_done += len(job[3])
            n_new += len(job[3])
            if fh is not None:
                fh.write("".join(json.dumps(_json_safe(r)) + "\n" for r in recs))
                fh.flush()
            if report is not None:
                report(n_done, int(draws))
            elif progress:
                sys.stderr.write(_progress_line(n_done, int(draws), t0))
                sys.stderr.flush()
    except BaseException:
        if fh is not None:
            fh.close()
            fh = None
        if n_new == 0:  # nothing computed: leave the directory as it was
            for path in created:
                if path.is_dir():
                    if not any(path.iterdir()):
                        path.rmdir()
                elif path.exists():
                    path.unlink()
        raise
    finally:
        if fh is not None:
            fh.close()
        if progress is True and n_new:
            sys.stderr.write("\n")
    records = [_json_safe(r) for r in sorted(records, key=lambda r: (r["draw"], r["condition"]))]
    summary = summarize(records, draws=int(draws), seed=int(seed), noise_rad=noise_rad)
    if out is not None:
        from .sweep_report import report_html

        write_atomic(files["summary"], json.dumps(summary, indent=2) + "\n")
        write_atomic(files["report"], report_html(records, summary, cfg))
    return SweepResult(records, summary, files)


def _json_safe(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
