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
Draws run in local processes (``workers``) or on a Dask cluster (``scheduler``):
:func:`ddff._executors.map_unordered`.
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

from ._io import write_atomic
from .errors import DataWarning, DDFFInputError, DDFFWarning, PredictionAccuracyWarning, UnstableLoopError

__all__ = ["sweep", "SweepResult", "run_draw", "summarize", "DESIGNS", "RUNS"]

#: The designs compared, ddff's default first.
DESIGNS = ("safe", "paper")
#: The stages of a record: the learning run, the first design's run, the second's.
RUNS = ("ff_only", "one_run", "two_runs")
#: Samples simulated after M_ed (the command limit and the prediction's end effect).
TAIL_SAMPLES = 60
_QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)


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
@functools.lru_cache(maxsize=4)
def _setup(doc_json: str, source: str) -> dict[str, Any]:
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
    if cfg.feedforward.get("structure", "paper") != "paper":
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
        "n_clipped": 0 if u_limit is None else int(np.count_nonzero(np.abs(run.u) >= u_limit)),
    }


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _miss(design: Any, run: Any, window: tuple[int, int]) -> float:
    m_st, m_ed = window
    e = run.y_mot[: m_ed + 1] - design.predict()
    return float(np.sqrt(np.mean(e[m_st : m_ed + 1] ** 2)))


def _design(name: str, s: dict[str, Any], ff: Any, cond: Any, run: Any, rho0: Any, miss: float | None) -> Any:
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


def _chain(
    name: str, s: dict[str, Any], cond: Any, ff: Any, run0: Any, sim: Callable[..., Any], validation: tuple
) -> dict:
    """Design 1 from the learning run, its run; design 2 (``rho0`` = design 1) from that, its run."""
    cfg = s["cfg"]
    u_limit, twin = validation
    out: dict[str, Any] = {"one_run": None, "two_runs": None, "prediction_miss_rad": None, "errors": []}
    try:
        d1 = _design(name, s, ff, cond, run0, None, None)
        run1 = sim(twin, 1, d1.tf())
        out["one_run"] = _metrics(cond, run1, cfg.band, u_limit)
        out["order_1"] = d1.basis.order
        miss1 = _miss(d1, run1, cond.window)
        out["prediction_miss_rad"] = miss1
        d2 = _design(name, s, ff, cond, run1, d1.rho, miss1)
        run2 = sim(twin, 2, d2.tf())
        out["two_runs"] = _metrics(cond, run2, cfg.band, u_limit)
        out["step_2"] = float(getattr(d2, "step", 1.0))
        out["prediction_miss_2_rad"] = _miss(d2, run2, cond.window)
    except (DDFFInputError, UnstableLoopError) as exc:  # rank deficiency, an operator that cannot be inverted
        out["errors"].append(f"{type(exc).__name__}: {exc}")
    return out


def validation_twin(cfg: Any, params: Any, design: str, twin: Any = None) -> tuple[float | None, Any]:
    """``(u_limit, twin)`` of a design's validation runs: the safe design's saturate at the amplifier's limit.

    ``twin``, the draw's twin already built from ``params``, is returned as it is when the
    design's runs do not saturate (building a twin costs ~2 ms).
    """
    from .twin import GalvoTwin

    u_limit = cfg.safe_design["actuator"].get("u_limit_v") if design == "safe" else None
    if u_limit is None and twin is not None:
        return None, twin
    params = params if u_limit is None else dataclasses.replace(params, u_limit_v=u_limit)
    return u_limit, GalvoTwin(params, dt=cfg.dt)


def run_draw(job: tuple[str, str, int, int, float | None]) -> list[dict[str, Any]]:
    """Every condition of one draw: one record each (the unit of work of a sweep).

    Parameters
    ----------
    job : (config document as JSON, source, seed, draw index, noise RMS or None)
        ``noise`` None keeps the twin's own noise.

    Returns
    -------
    list of dict
    """
    from .closedloop import closed_loop_poles
    from .loop import STABILITY_TOLERANCE
    from .twin import GalvoTwin

    doc_json, source, seed, i, noise = job
    s = _setup(doc_json, source)
    cfg = s["cfg"]
    params = drawn_params(s, seed, i, noise)
    described = s["spread"].describe(params, s["base"])
    twin = GalvoTwin(params, dt=cfg.dt)
    radius = float(np.max(np.abs(closed_loop_poles(twin, s["controller"]))))
    stable = radius <= 1.0 + STABILITY_TOLERANCE
    records = []
    validation = {d: validation_twin(cfg, params, d, twin) for d in DESIGNS} if stable else {}
    for c_idx, (name, (cond, ff)) in enumerate(s["conds"].items()):
        rec: dict[str, Any] = {"draw": int(i), "condition": name, "stable": bool(stable), "params": described}
        rec["max_pole_radius"] = radius
        if stable:
            sim = simulator(s, ff, seed, i, c_idx)
            t0 = time.perf_counter()
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                run0 = sim(twin, 0)
                rec["ff_only"] = _metrics(cond, run0, cfg.band, None)
                rec["designs"] = {d: _chain(d, s, cond, ff, run0, sim, validation[d]) for d in DESIGNS}
            rec["warnings"] = _count(caught)
            rec["time_s"] = time.perf_counter() - t0
        records.append(rec)
    return records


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
def _stage(rec: dict[str, Any], design: str, stage: str) -> dict[str, Any] | None:
    if not rec.get("stable"):
        return None
    if stage == "ff_only":
        return rec.get("ff_only")
    return rec.get("designs", {}).get(design, {}).get(stage)


def _fraction(recs: list[dict[str, Any]], design: str, stage: str) -> float | None:
    stable = [r for r in recs if r.get("stable")]
    if not stable:
        return None
    ok = sum(1 for r in stable if (_stage(r, design, stage) or {}).get("meets"))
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
        return {st: _quantiles([(_stage(r, design, st) or {}).get(key) for r in recs]) for st in RUNS}

    clipped = {
        d: {st: sum(1 for r in recs if ((_stage(r, d, st) or {}).get("n_clipped") or 0) > 0) for st in RUNS[1:]}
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
def _read_done(path: Path, n_conditions: int) -> tuple[list[dict[str, Any]], int]:
    """Valid records of an earlier run of the same study, complete draws only; lines dropped."""
    if not path.exists():
        return [], 0
    recs: list[dict[str, Any]] = []
    dropped = 0
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            rec = json.loads(line)
            if isinstance(rec, dict) and "draw" in rec and "condition" in rec:
                recs.append(rec)
                continue
        except json.JSONDecodeError:
            pass
        dropped += 1
    count: dict[int, set[str]] = {}
    for r in recs:
        count.setdefault(r["draw"], set()).add(r["condition"])
    complete = {d for d, c in count.items() if len(c) == n_conditions}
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
    _setup(doc_json, cfg.source)  # refuse a config the sweep cannot run, here and not in a worker
    settings = {
        "config_sha256": hashlib.sha256(doc_json.encode()).hexdigest(),
        "seed": int(seed),
        "noise_rad": noise_rad,
    }
    files: dict[str, Path] = {}
    done: list[dict[str, Any]] = []
    fh = None
    n_cond = len(cfg.conditions)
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
        if not meta.exists():
            created.insert(0, meta)
        if not files["draws"].exists():
            created.insert(0, files["draws"])
        if meta.exists():
            old = json.loads(meta.read_text(encoding="utf-8"))
            if {k: old.get(k) for k in settings} != settings:
                raise DDFFInputError(
                    f"{out_dir}: holds a sweep of another config, seed or noise ({meta}); choose another directory"
                )
        write_atomic(meta, json.dumps(settings, indent=2) + "\n")
        done, dropped = _read_done(files["draws"], n_cond)
        if dropped:  # an interrupted line or an incomplete draw: keep only whole draws
            write_atomic(files["draws"], "".join(json.dumps(r) + "\n" for r in done))
        fh = files["draws"].open("a", encoding="utf-8")
    have = {r["draw"] for r in done}
    todo = [(doc_json, cfg.source, int(seed), i, noise_rad) for i in range(int(draws)) if i not in have]
    records = [r for r in done if r["draw"] < draws]
    t0 = time.perf_counter()
    n_done = len({r["draw"] for r in records})
    report = progress if callable(progress) else None
    n_new = 0
    try:
        for _job, recs in map_unordered(run_draw, todo, workers=int(workers), scheduler=scheduler):
            records.extend(recs)
            n_done += 1
            n_new += 1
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
