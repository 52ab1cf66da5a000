"""Robustness of the one-shot additive FF designs over the plant spread.

Run from the repository root::

    .venv/bin/python benchmarks/robustness.py                       # 500 draws, 0.1 urad noise, paper design
    .venv/bin/python benchmarks/robustness.py --design both         # paper and safe design, side by side
    .venv/bin/python benchmarks/robustness.py --noise-rad 1e-6      # the 1 urad variant
    .venv/bin/python benchmarks/robustness.py --draws 100 --out robustness.jsonl

Each draw ``i`` is a machine ``ddff.spread.PlantSpread().draw(TwinParams(), seed, i)``
(modal frequencies, dampings and gains, overall gain, amplifier bandwidth, dead time,
friction), with the encoder and mirror noise set to ``--noise-rad``. For each draw and
each condition C1-C3 the paper's experiment runs on that machine with the nominal
design model (Table II) and the default controller:

* ``ff_only``: the learning run, model-based deadbeat FF only (no command saturation);
* ``one_run``: the validation run with ``F_a`` designed from the learning run;
* ``two_runs``: a second design from the validation run's data (``rho0`` = the first
  design's ``rho``), then a third run with it.

Designs (``--design``; ``both`` runs every design on the *same* learning run, so the
columns compare the designs on identical machines and noise):

* ``paper``: motor data only, unconstrained least squares (Sect. III); its second design
  takes the full step from ``rho0``. Runs on the twin without saturation.
* ``safe``: :func:`ddff.design_additive_ff` with the mirror data, the measured command,
  ``effort="auto"`` and :data:`SAFE_LIMITS` (``|u| <= 12 V``, ``|u_aff| <= 3 V``, both
  outputs in +-13.2 urad from the target time); its second design is guarded
  (``rho0_miss_rms`` = the measured RMS miss of the first design's prediction of the
  validation run's ``y_mot`` over the window). Its validation runs are made on the twin
  *with* the hardware's command saturation, ``u_limit_v`` = 12 V. Whenever the twin clipped
  the command, the same run (same noise) is repeated without saturation to record the
  peak ``|u|`` the design actually asked for ("unsaturated peak"); when nothing was
  clipped the two runs are identical, so the measured peak is that peak.

A draw whose true closed loop (controller with the drawn twin) is unstable is counted
and excluded from every fraction. "Meets spec" is motor AND mirror inside +-13.2 urad
from the target settling time to the window end M_ed; "motor alone" is the motor's
check only. Warnings from the designs (``PredictionAccuracyWarning``, ``DataWarning``,
the safe design's "limits cannot all be met" ``DDFFWarning``: an infeasible design, whose
least-squares optimum is used) are counted per design, not raised. After the summary
blocks, every failing case of every design is analysed (condition, which output, how
late, infeasible designs, prediction misses, clipping). The draws are split in chunks
over ``--workers`` processes (``concurrent.futures.ProcessPoolExecutor``); each worker
imports ddff and builds the model, controller and deadbeat FFs once.

BLAS threads are pinned to one (``OPENBLAS_NUM_THREADS=1`` etc., unless already set).
Not a test: it prints, it does not assert.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Callable, Sequence  # noqa: E402
from concurrent.futures import ProcessPoolExecutor, as_completed  # noqa: E402
from functools import lru_cache  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

import ddff  # noqa: E402
from ddff.constrained import DesignLimits  # noqa: E402
from ddff.errors import (  # noqa: E402
    DataWarning,
    DDFFInputError,
    DDFFWarning,
    PredictionAccuracyWarning,
    UnstableLoopError,
)
from ddff.experiment import TAIL_SAMPLES  # noqa: E402
from ddff.loop import STABILITY_TOLERANCE  # noqa: E402
from ddff.spread import PlantSpread  # noqa: E402
from ddff.twin import GalvoTwin, TwinParams  # noqa: E402

DT = 20e-6
BAND_RAD = 13.2e-6
#: The amplifier's command limit, V: the safe design's ``u_limit`` and the twin's saturation.
U_LIMIT_V = 12.0
RUNS = ("ff_only", "one_run", "two_runs")
CONDITION_NAMES = ("C1", "C2", "C3")
#: The limits of the safe design.
SAFE_LIMITS = DesignLimits(u_limit=U_LIMIT_V, u_aff_limit=3.0, band=BAND_RAD)
#: The safe design may raise N up to this when its limits cannot be met (the template's).
MAX_ORDER = 15
#: Message of the safe design's warning for limits it cannot meet.
INFEASIBLE_TEXT = "cannot all be met"


# --------------------------------------------------------------------------- designs
def design_paper(
    ff: Any,
    run: Any,
    *,
    model: Any,
    controller: Any,
    window: tuple[int, int],
    rho0: Any = None,
    rho0_miss_rms: float | None = None,
) -> Any:
    """The paper's design: motor data only, unconstrained least squares (Sect. III).

    ``rho0_miss_rms`` is accepted for the common signature and ignored: the paper's
    second design takes the full step from ``rho0``.
    """
    del rho0_miss_rms
    return ddff.design_additive_ff(ff.r, run.y_mot, model=model, controller=controller, window=window, rho0=rho0)


def design_safe(
    ff: Any,
    run: Any,
    *,
    model: Any,
    controller: Any,
    window: tuple[int, int],
    rho0: Any = None,
    rho0_miss_rms: float | None = None,
) -> Any:
    """The safe design: motor and mirror data, the measured command, automatic effort, :data:`SAFE_LIMITS`.

    With ``rho0`` and ``rho0_miss_rms`` (the second design) the step from ``rho0`` is guarded.
    """
    return ddff.design_additive_ff(
        ff.r,
        run.y_mot,
        model=model,
        controller=controller,
        window=window,
        outputs={"y_mir": run.y_mir},
        u=run.u,
        fa_input=ff.r_prime,
        effort="auto",
        limits=SAFE_LIMITS,
        rho0=rho0,
        rho0_miss_rms=rho0_miss_rms,
        max_order=MAX_ORDER,
    )


#: Design functions by name (``--design``). Each takes the condition's deadbeat FF
#: (``.r``, ``.r_prime``, ``.u_mff``), the measured LoopRun (``.y_mot``, ``.y_mir``,
#: ``.u``) and the keyword arguments of :func:`design_paper`, and returns an
#: AdditiveFFDesign (``.rho``, ``.tf()``, ``.predict()``).
DESIGNS: dict[str, Callable[..., Any]] = {
    "paper": design_paper,
    "safe": design_safe,
}
#: The twin's command saturation (``TwinParams.u_limit_v``) in each design's validation
#: runs; None: no saturation. The learning run is never saturated.
VALIDATION_U_LIMIT_V: dict[str, float | None] = {"paper": None, "safe": U_LIMIT_V}


# --------------------------------------------------------------------------- per worker
@lru_cache(maxsize=1)
def _setup() -> tuple[Any, Any, dict[str, tuple[Any, Any]]]:
    """Model, controller and (condition, deadbeat FF) per name: built once per process."""
    model = ddff.ModalPlant().discretize(DT)
    controller = ddff.default_feedback(DT)
    ffs = {}
    for name in CONDITION_NAMES:
        cond = ddff.CONDITIONS[name]
        ffs[name] = (cond, cond.design_ff(model, horizon=cond.window[1] + 1 + TAIL_SAMPLES))
    return model, controller, ffs


def _metrics(cond: Any, run: Any, u_limit: float | None = None) -> dict[str, Any]:
    """Spec checks, RMS, settling and peaks of one run; ``n_clipped``: samples at the twin's limit."""
    mot = cond.evaluate(run.y_mot, band_rad=BAND_RAD)
    mir = cond.evaluate(run.y_mir, band_rad=BAND_RAD)
    peak = float(np.max(np.abs(run.u)))
    return {
        "meets_motor": bool(mot.meets_spec),
        "meets_mirror": bool(mir.meets_spec),
        "meets": bool(mot.meets_spec and mir.meets_spec),
        "rms_motor_rad": mot.rms_rad,
        "rms_mirror_rad": mir.rms_rad,
        "settling_motor_s": mot.settling_s,
        "settling_mirror_s": mir.settling_s,
        "peak_after_motor_rad": mot.peak_after_target_rad,
        "peak_after_mirror_rad": mir.peak_after_target_rad,
        "peak_u_v": peak,
        "peak_u_aff_v": None if run.u_aff is None else float(np.max(np.abs(run.u_aff))),
        "n_clipped": 0 if u_limit is None else int(np.count_nonzero(np.abs(run.u) >= u_limit)),
        "peak_u_unsat_v": peak,  # replaced by the unsaturated repeat's peak when clipped
        "meets_unsat": bool(mot.meets_spec and mir.meets_spec),
    }


def _window_rms(x: np.ndarray, window: tuple[int, int]) -> float:
    m_st, m_ed = window
    return float(math.sqrt(float(np.mean(x[m_st : m_ed + 1] ** 2))))


def _prediction_miss(design: Any, run: Any, window: tuple[int, int]) -> float:
    """RMS over the window of the design's predicted y_mot against the measured one."""
    m_ed = window[1]
    return _window_rms(run.y_mot[: m_ed + 1] - design.predict(), window)


def _mirror_miss(design: Any, run: Any, window: tuple[int, int]) -> float | None:
    """The same for the mirror, when the design predicts it (the safe design)."""
    if "y_mir" not in getattr(design, "signals", {}):
        return None
    m_ed = window[1]
    return _window_rms(run.y_mir[: m_ed + 1] - design.predict_signal("y_mir")[: m_ed + 1], window)


def _diagnostics(design: Any, ff: Any, cond: Any) -> dict[str, Any]:
    """What the design predicted and how it solved: peaks after the target, peak u, limits."""
    m_st, m_ed = cond.window
    y_r = cond.stroke_rad
    out: dict[str, Any] = {
        "pred_peak_after_motor_rad": float(np.max(np.abs(y_r - design.predict()[m_st : m_ed + 1]))),
        "peak_u_aff_v": float(np.max(np.abs(design.u_aff(ff.r_prime)))),
        "feasible": True,
    }
    signals = getattr(design, "signals", {})
    if "y_mir" in signals:
        y_mir = design.predict_signal("y_mir")
        out["pred_peak_after_mirror_rad"] = float(np.max(np.abs(y_r - y_mir[m_st : m_ed + 1])))
    if "u" in signals:
        out["pred_peak_u_v"] = float(np.max(np.abs(design.predict_signal("u"))))
    for name in ("feasible", "active", "violations", "step", "effort"):
        if hasattr(design, name):
            v = getattr(design, name)
            out[name] = dict(v) if isinstance(v, dict) else (bool(v) if isinstance(v, (bool, np.bool_)) else float(v))
    return out


def _count_warnings(caught: Sequence[warnings.WarningMessage]) -> dict[str, int]:
    counts = {"PredictionAccuracyWarning": 0, "DataWarning": 0, "infeasible": 0, "other_warnings": 0}
    for w in caught:
        if issubclass(w.category, PredictionAccuracyWarning):
            counts["PredictionAccuracyWarning"] += 1
        elif issubclass(w.category, DataWarning):
            counts["DataWarning"] += 1
        elif issubclass(w.category, DDFFWarning) and INFEASIBLE_TEXT in str(w.message):
            counts["infeasible"] += 1
        else:
            counts["other_warnings"] += 1
    return counts


def _design_chain(
    design_name: str, cond: Any, ff: Any, run0: Any, noisy: TwinParams, sim: Callable[..., Any]
) -> dict[str, Any]:
    """Design 1 from the learning run, its validation run, design 2 from that, the third run."""
    model, controller, _ = _setup()
    design = DESIGNS[design_name]
    window = cond.window
    u_limit = VALIDATION_U_LIMIT_V[design_name]
    twin_free = GalvoTwin(noisy, dt=DT)
    twin_val = twin_free if u_limit is None else GalvoTwin(dataclasses.replace(noisy, u_limit_v=u_limit), dt=DT)
    res: dict[str, Any] = {
        "one_run": None,
        "two_runs": None,
        "prediction_miss_rad": None,
        "prediction_miss_2_rad": None,
        "prediction_miss_mirror_rad": None,
        "prediction_miss_mirror_2_rad": None,
        "d1": None,
        "d2": None,
    }
    errors: list[str] = []

    def designed(run: Any, rho0: Any, miss: float | None, label: str) -> Any:
        try:
            return design(ff, run, model=model, controller=controller, window=window, rho0=rho0, rho0_miss_rms=miss)
        except DDFFInputError as exc:  # rank deficiency, a non-invertible operator for rho0 ...
            errors.append(f"{label}: {type(exc).__name__}: {exc}")
            return None

    def validate(k: int, d: Any) -> tuple[Any, dict[str, Any]]:
        run = sim(twin_val, k, d.tf())
        m = _metrics(cond, run, u_limit)
        if m["n_clipped"]:  # the same run without saturation: the command the design asked for
            free = _metrics(cond, sim(twin_free, k, d.tf()))
            m["peak_u_unsat_v"], m["meets_unsat"] = free["peak_u_v"], free["meets"]
        return run, m

    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            d1 = designed(run0, None, None, "design 1")
            if d1 is not None:
                res["d1"] = _diagnostics(d1, ff, cond)
                run1, res["one_run"] = validate(1, d1)
                miss1 = _prediction_miss(d1, run1, window)
                res["prediction_miss_rad"] = miss1
                res["prediction_miss_mirror_rad"] = _mirror_miss(d1, run1, window)
                d2 = designed(run1, d1.rho, miss1, "design 2")
                if d2 is not None:
                    res["d2"] = _diagnostics(d2, ff, cond)
                    run2, res["two_runs"] = validate(2, d2)
                    res["prediction_miss_2_rad"] = _prediction_miss(d2, run2, window)
                    res["prediction_miss_mirror_2_rad"] = _mirror_miss(d2, run2, window)
        except UnstableLoopError as exc:  # the eigenvalue check should have caught it
            errors.append(f"validation: {type(exc).__name__}: {exc}")
    res["warnings"] = _count_warnings(caught)
    res["design_errors"] = errors
    res["time_s"] = time.perf_counter() - t0
    return res


def run_condition(
    params: TwinParams,
    cond_name: str,
    design_names: str | Sequence[str],
    noise: float,
    seed: int | Sequence[int],
) -> dict[str, Any]:
    """Learning run, then per design: design, validation run, second design and third run.

    Parameters
    ----------
    params : TwinParams
        The drawn machine (its noise fields are replaced by ``noise``).
    cond_name : str
        ``"C1"``, ``"C2"`` or ``"C3"``.
    design_names : str or sequence of str
        Keys of :data:`DESIGNS`; every design starts from the same learning run.
    noise : float
        RMS of the encoder and mirror noise, rad.
    seed : int or sequence of int
        Entropy of the runs' noise: run ``k`` (0, 1, 2) uses ``default_rng([*seed, k])``
        (the same for every design).

    Returns
    -------
    dict
        ``stable``; when stable, the learning run's metrics ``ff_only`` and per design
        (``designs[name]``) the ``one_run`` and ``two_runs`` metrics (each None if its
        design failed), the prediction misses, the designs' diagnostics ``d1``/``d2``,
        the warning counts, design errors and the time taken.
    """
    model, controller, ffs = _setup()
    cond, ff = ffs[cond_name]
    names = [design_names] if isinstance(design_names, str) else list(design_names)
    noisy = dataclasses.replace(params, encoder_noise_rms_rad=noise, mirror_noise_rms_rad=noise)
    twin = GalvoTwin(noisy, dt=DT)
    entropy = [int(seed)] if isinstance(seed, (int, np.integer)) else [int(s) for s in seed]
    out: dict[str, Any] = {"condition": cond_name, "stable": True}
    radius = float(np.max(np.abs(ddff.closed_loop_poles(twin, controller))))
    out["max_pole_radius"] = radius
    if radius > 1.0 + STABILITY_TOLERANCE:
        out["stable"] = False
        return out

    def sim(plant: Any, k: int, fa: Any = None) -> Any:
        return ddff.simulate_loop(
            plant,
            controller,
            u_mff=ff.u_mff,
            r=ff.r,
            r_prime=ff.r_prime,
            fa=fa,
            rng=np.random.default_rng([*entropy, k]),
        )

    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            run0 = sim(twin, 0)
        except UnstableLoopError:  # the eigenvalue check above should have caught it
            out["stable"] = False
            return out
    out["ff_only"] = _metrics(cond, run0)
    out["learning_warnings"] = _count_warnings(caught)
    out["learning_time_s"] = time.perf_counter() - t0
    out["designs"] = {name: _design_chain(name, cond, ff, run0, noisy, sim) for name in names}
    return out


def run_chunk(indices: Sequence[int], design_names: Sequence[str], noise: float, seed: int) -> list[dict[str, Any]]:
    """Every condition of draws ``indices``: one record per draw and condition."""
    base = TwinParams()
    spread = PlantSpread()
    records = []
    for i in indices:
        params = spread.draw(base, seed, i)
        described = PlantSpread.describe(params, base)
        for c_idx, name in enumerate(CONDITION_NAMES):
            rec = {"draw": int(i), **run_condition(params, name, design_names, noise, (seed, i, c_idx))}
            rec["params"] = described
            records.append(rec)
    return records


# --------------------------------------------------------------------------- summary
def _json_safe(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    return x


def _pct(k: int, n: int) -> str:
    return f"{100.0 * k / n:5.1f} %" if n else "   -  "


#: A column of the summary: (label, design name or None for the learning run, run key).
Column = tuple[str, str | None, str]


def _columns(designs: Sequence[str]) -> list[Column]:
    cols: list[Column] = [("ff_only", None, "ff_only")]
    for d in designs:
        cols += [(f"{d}:1", d, "one_run"), (f"{d}:2", d, "two_runs")]
    return cols


def _get(rec: dict[str, Any], col: Column) -> dict[str, Any] | None:
    _, design, key = col
    return rec["ff_only"] if design is None else rec["designs"][design][key]


def _diag(rec: dict[str, Any], design: str, key: str) -> dict[str, Any] | None:
    return rec["designs"][design]["d1" if key == "one_run" else "d2"]


def _dist(v: Sequence[float], scale: float = 1e6) -> str:
    a = np.asarray([x for x in v if x is not None and math.isfinite(x)], dtype=float) * scale
    if not a.size:
        return "-"
    return f"median {np.median(a):.2f}, 95th percentile {np.percentile(a, 95):.2f}, max {np.max(a):.2f}"


def summarize(
    label: str, recs: list[dict[str, Any]], designs: Sequence[str] = ("paper",), unit: str = "draws"
) -> list[str]:
    """The printed block of one condition (or of all pooled): fractions over the stable cases."""
    stable = [r for r in recs if r["stable"]]
    n, n_st = len(recs), len(stable)
    lines = [f"{label}: {n} {unit}, {n - n_st} unstable ({_pct(n - n_st, n).strip()}), {n_st} stable"]
    if not n_st:
        return lines
    cols = _columns(designs)
    lines.append(f"  {'':30s}" + "".join(f"{c[0]:>11s}" for c in cols))

    def row(title: str, fn: Callable[[Column], str]) -> None:
        lines.append(f"  {title:30s}" + "".join(f"{fn(c):>11s}" for c in cols))

    def metrics(col: Column) -> list[dict[str, Any]]:
        return [m for r in stable if (m := _get(r, col)) is not None]

    def frac(key: str) -> Callable[[Column], str]:
        return lambda col: _pct(sum(bool(m[key]) for m in metrics(col)), n_st)

    def stat(key: str, f: Callable[[np.ndarray], float], scale: float, fmt: str) -> Callable[[Column], str]:
        def cell(col: Column) -> str:
            v = np.array([m[key] for m in metrics(col) if m[key] is not None], dtype=float)
            v = v[np.isfinite(v)]
            return format(f(v) * scale, fmt) if v.size else "-"

        return cell

    def designs_only(fn: Callable[[Column], str]) -> Callable[[Column], str]:
        return lambda col: "-" if col[1] is None else fn(col)

    def saturated_only(fn: Callable[[Column], str]) -> Callable[[Column], str]:
        return lambda col: fn(col) if col[1] is not None and VALIDATION_U_LIMIT_V[col[1]] is not None else "-"

    def diag_count(pred: Callable[[dict[str, Any]], bool]) -> Callable[[Column], str]:
        def cell(col: Column) -> str:
            assert col[1] is not None
            return str(sum(bool(d is not None and pred(d)) for r in stable if (d := _diag(r, col[1], col[2]))))

        return cell

    row("meets spec (motor+mirror)", frac("meets"))
    row("motor alone", frac("meets_motor"))
    row("mirror alone", frac("meets_mirror"))
    row("peak |u| median [V]", stat("peak_u_v", np.median, 1.0, ".2f"))
    row("peak |u| max [V]", stat("peak_u_v", np.max, 1.0, ".2f"))
    row("unsaturated peak |u| med [V]", stat("peak_u_unsat_v", np.median, 1.0, ".2f"))
    row("unsaturated peak |u| max [V]", stat("peak_u_unsat_v", np.max, 1.0, ".2f"))
    row(
        f"cases unsat. |u| > {U_LIMIT_V:g} V",
        lambda col: str(sum(m["peak_u_unsat_v"] > U_LIMIT_V for m in metrics(col))),
    )
    row("cases clipped by the twin", saturated_only(lambda col: str(sum(m["n_clipped"] > 0 for m in metrics(col)))))
    row("peak |u_aff| max [V]", designs_only(stat("peak_u_aff_v", np.max, 1.0, ".2f")))
    row("rms motor median [urad]", stat("rms_motor_rad", np.median, 1e6, ".2f"))
    row("rms mirror median [urad]", stat("rms_mirror_rad", np.median, 1e6, ".2f"))
    row("design failed", designs_only(lambda col: str(sum(_get(r, col) is None for r in stable))))
    row("infeasible design", designs_only(diag_count(lambda d: not d["feasible"])))
    row(
        "guarded step 0 (no change)",
        lambda col: diag_count(lambda d: d.get("step") == 0.0)(col) if col[2] == "two_runs" else "-",
    )
    for d in designs:
        dd = [r["designs"][d] for r in stable]
        for title, key in (
            ("design 1 -> run 2", "prediction_miss_rad"),
            ("design 2 -> run 3", "prediction_miss_2_rad"),
            ("design 1 -> run 2, mirror", "prediction_miss_mirror_rad"),
            ("design 2 -> run 3, mirror", "prediction_miss_mirror_2_rad"),
        ):
            v = [x[key] for x in dd if x[key] is not None]
            if v:
                lines.append(f"  {d}: prediction miss {title} [urad]: {_dist(v)}")
        w = {k: sum(x["warnings"][k] for x in dd) for k in dd[0]["warnings"]}
        lines.append(f"  {d}: warnings: " + ", ".join(f"{k} {v}" for k, v in w.items()))
    w = {k: sum(r["learning_warnings"][k] for r in stable) for k in stable[0]["learning_warnings"]}
    if any(w.values()):
        lines.append("  learning runs: warnings: " + ", ".join(f"{k} {v}" for k, v in w.items()))
    return lines


def _late_samples(settling_s: float | None, target_s: float) -> float:
    """Samples after the target time at which the output settled (inf: not settled by M_ed)."""
    if settling_s is None or not math.isfinite(settling_s):
        return math.inf
    return round((settling_s - target_s) / DT)


def analyse_failures(recs: list[dict[str, Any]], design: str, key: str) -> list[str]:
    """Why the cases of one design and run that miss the spec miss it."""
    stable = [r for r in recs if r["stable"]]
    tag = f"{design}:{1 if key == 'one_run' else 2}"
    miss_key = "prediction_miss_rad" if key == "one_run" else "prediction_miss_2_rad"
    fails = [r for r in stable if (m := r["designs"][design][key]) is None or not m["meets"]]
    passes = [r for r in stable if r not in fails]
    lines = [f"{tag} ({key}): {len(fails)} of {len(stable)} stable cases miss the spec"]
    if not fails:
        return lines
    for c in CONDITION_NAMES:
        fc = [r for r in fails if r["condition"] == c]
        nc = sum(r["condition"] == c for r in stable)
        ms = [r["designs"][design][key] for r in fc]
        lines.append(
            f"  {c}: {len(fc)} of {nc} (motor only {sum(m is not None and m['meets_mirror'] for m in ms)}, "
            f"mirror only {sum(m is not None and m['meets_motor'] for m in ms)}, "
            f"both {sum(m is not None and not m['meets_motor'] and not m['meets_mirror'] for m in ms)}, "
            f"no design {sum(m is None for m in ms)})"
        )
    for out in ("motor", "mirror"):
        late, peak = [], []
        for r in fails:
            m = r["designs"][design][key]
            if m is None or m[f"meets_{out}"]:
                continue
            target = ddff.CONDITIONS[r["condition"]].target_settling_s
            late.append(_late_samples(m[f"settling_{out}_s"], target))
            peak.append(m[f"peak_after_{out}_rad"])
        if late:
            fin = [x for x in late if math.isfinite(x)]
            late_txt = (
                f"settles late by median {np.median(fin):.0f}, max {max(fin):.0f} samples (x 20 us)" if fin else ""
            )
            lines.append(
                f"  {out} misses ({len(late)}): {late_txt}"
                f"{'; ' if fin else ''}not settled by M_ed {len(late) - len(fin)}; "
                f"peak error after the target median {np.median(peak) * 1e6:.2f}, max {max(peak) * 1e6:.2f} urad "
                f"(band {BAND_RAD * 1e6:.1f})"
            )

    def pred_in_band(d: dict[str, Any] | None) -> bool:
        if d is None:
            return False
        pk = [d["pred_peak_after_motor_rad"], d.get("pred_peak_after_mirror_rad", 0.0)]
        return max(pk) <= BAND_RAD

    diags = [_diag(r, design, key) for r in fails]
    n_inf = sum(d is not None and not d["feasible"] for d in diags)
    n_inf_pass = sum(d is not None and not d["feasible"] for r in passes if (d := _diag(r, design, key)))
    n_pred = sum(pred_in_band(d) for d in diags)
    lines.append(
        f"  infeasible design: {n_inf} of the failures ({n_inf_pass} of the passes); design predicted the run in the "
        f"band: {n_pred} of the failures (a prediction miss), not in the band: {len(fails) - n_pred}"
    )
    mf = [r["designs"][design][miss_key] for r in fails if r["designs"][design][miss_key] is not None]
    mp = [r["designs"][design][miss_key] for r in passes if r["designs"][design][miss_key] is not None]
    lines.append(f"  prediction miss [urad], failures: {_dist(mf)}")
    lines.append(f"  prediction miss [urad], passes:   {_dist(mp)}")
    ms = [r["designs"][design][key] for r in fails]
    clipped = [m for m in ms if m is not None and m["n_clipped"] > 0]
    if VALIDATION_U_LIMIT_V[design] is not None:
        lines.append(
            f"  clipped by the twin: {len(clipped)} of the failures "
            f"({sum(m['meets_unsat'] for m in clipped)} of them would meet the spec unsaturated)"
        )
    if key == "two_runs":
        first_failed = sum((m1 := r["designs"][design]["one_run"]) is None or not m1["meets"] for r in fails)
        steps = [d.get("step") for d in diags if d is not None and d.get("step") is not None]
        lines.append(
            f"  already failed after one run: {first_failed}; guarded step 0: {sum(s == 0.0 for s in steps)}"
            + (f", step median {np.median(steps):.2f}" if steps else "")
        )

    def badness(r: dict[str, Any]) -> float:
        m = r["designs"][design][key]
        return math.inf if m is None else max(m["peak_after_motor_rad"], m["peak_after_mirror_rad"])

    worst = sorted(fails, key=badness, reverse=True)[:6]
    lines.append("  worst: draw cond | peak after target motor/mirror [urad] | infeasible | miss [urad] | clipped")
    for r in worst:
        m, d, miss = r["designs"][design][key], _diag(r, design, key), r["designs"][design][miss_key]
        if m is None:
            lines.append(f"    {r['draw']:4d} {r['condition']} | no design: {r['designs'][design]['design_errors']}")
            continue
        lines.append(
            f"    {r['draw']:4d} {r['condition']} | {m['peak_after_motor_rad'] * 1e6:7.2f} / "
            f"{m['peak_after_mirror_rad'] * 1e6:7.2f} | {'yes' if d is not None and not d['feasible'] else 'no ':3s} | "
            f"{'-' if miss is None else f'{miss * 1e6:.2f}'} | {m['n_clipped']}"
        )
    return lines


def analyse_command(recs: list[dict[str, Any]], design: str) -> list[str]:
    """The cases where the design's command (unsaturated) exceeds the limit."""
    stable = [r for r in recs if r["stable"]]
    lines = []
    for key in ("one_run", "two_runs"):
        over = [r for r in stable if (m := r["designs"][design][key]) is not None and m["peak_u_unsat_v"] > U_LIMIT_V]
        tag = f"{design}:{1 if key == 'one_run' else 2}"
        draws = len({r["draw"] for r in over})
        lines.append(f"{tag}: unsaturated peak |u| > {U_LIMIT_V:g} V in {len(over)} cases ({draws} draws)")
        if not over:
            continue
        by_c = ", ".join(f"{c} {sum(r['condition'] == c for r in over)}" for c in CONDITION_NAMES)
        diags = [_diag(r, design, key) for r in over]
        ex = [r["designs"][design][key]["peak_u_unsat_v"] - U_LIMIT_V for r in over]
        pred = [d["pred_peak_u_v"] for d in diags if d is not None and "pred_peak_u_v" in d]
        lines.append(
            f"  by condition: {by_c}; infeasible design {sum(d is not None and not d['feasible'] for d in diags)}; "
            f"excess over the limit median {np.median(ex) * 1e3:.0f} mV, max {max(ex) * 1e3:.0f} mV"
            + (f"; predicted peak |u| median {np.median(pred):.2f} V, max {max(pred):.2f} V" if pred else "")
        )
    return lines


def analyse_learning_command(recs: list[dict[str, Any]]) -> str:
    """How often the learning run (model FF only, never saturated) exceeds the limit."""
    stable = [r for r in recs if r["stable"]]
    ff_over = [r for r in stable if r["ff_only"]["peak_u_v"] > U_LIMIT_V]
    by_c = ", ".join(f"{c} {sum(r['condition'] == c for r in ff_over)}" for c in CONDITION_NAMES)
    return f"learning runs (model FF only, unsaturated): peak |u| > {U_LIMIT_V:g} V in {len(ff_over)} cases ({by_c})"


def _chunks(n: int, workers: int) -> list[list[int]]:
    size = max(1, min(25, math.ceil(n / (4 * max(1, workers)))))
    return [list(range(s, min(n, s + size))) for s in range(0, n, size)]


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--draws", type=int, default=500, help="number of drawn machines (default 500)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the spread and of the noise (default 0)")
    ap.add_argument(
        "--noise-rad", type=float, default=TwinParams().encoder_noise_rms_rad, help="encoder and mirror noise RMS, rad"
    )
    ap.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument(
        "--design",
        choices=[*sorted(DESIGNS), "both"],
        default="paper",
        help="design function, or 'both' (paper and safe side by side on the same draws; default paper)",
    )
    ap.add_argument("--out", help="write one JSON line per draw and condition to this file")
    args = ap.parse_args(argv)
    if args.draws < 1 or args.workers < 1 or args.seed < 0 or not (args.noise_rad >= 0.0):
        ap.error("--draws and --workers must be >= 1, --seed and --noise-rad >= 0")
    designs = ["paper", "safe"] if args.design == "both" else [args.design]
    spread = PlantSpread()
    print(
        f"ddff robustness: design {args.design!r}, {args.draws} draws (seed {args.seed}), "
        f"noise {args.noise_rad * 1e6:g} urad RMS, {args.workers} worker(s)"
    )
    print(f"spread: {json.dumps(spread.to_dict())}")
    if "safe" in designs:
        print(
            f"safe design: limits {SAFE_LIMITS}, effort 'auto', outputs motor+mirror, guarded second design; "
            f"validation runs on the twin with u_limit_v = {VALIDATION_U_LIMIT_V['safe']} V"
        )
    print("columns: X:1 = one_run (validation run of design X), X:2 = two_runs (after the second design)")
    t0 = time.perf_counter()
    records: list[dict[str, Any]] = []
    chunks = _chunks(args.draws, args.workers)
    if args.workers == 1:
        for ch in chunks:
            records += run_chunk(ch, designs, args.noise_rad, args.seed)
    else:
        with ProcessPoolExecutor(max_workers=args.workers) as ex:
            futures = [ex.submit(run_chunk, ch, designs, args.noise_rad, args.seed) for ch in chunks]
            for fut in as_completed(futures):
                records += fut.result()
    wall = time.perf_counter() - t0
    records.sort(key=lambda r: (r["draw"], r["condition"]))
    for name in CONDITION_NAMES:
        print("\n".join(summarize(name, [r for r in records if r["condition"] == name], designs)))
    print("\n".join(summarize("pooled", records, designs, unit="draw-conditions")))
    n_unstable_draws = len({r["draw"] for r in records if not r["stable"]})
    print(f"draws with an unstable true loop: {n_unstable_draws} of {args.draws}")
    print("--- failure analysis (stable cases that miss the spec)")
    for d in designs:
        for key in ("one_run", "two_runs"):
            print("\n".join(analyse_failures(records, d, key)))
    print("--- command limit")
    for d in designs:
        print("\n".join(analyse_command(records, d)))
    print(analyse_learning_command(records))
    stable = [r for r in records if r["stable"]]
    per = ", ".join(f"{d} {sum(r['designs'][d]['time_s'] for r in stable):.1f} s" for d in designs)
    print(
        f"time in the workers: learning runs {sum(r['learning_time_s'] for r in stable):.1f} s, {per} "
        f"(each design: its designs and validation runs)"
    )
    print(f"wall time {wall:.1f} s, {args.draws / wall:.2f} draws/s ({len(records) / wall:.1f} conditions/s)")
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            for r in records:
                fh.write(json.dumps(_json_safe(r)) + "\n")
        print(f"wrote {len(records)} lines to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
