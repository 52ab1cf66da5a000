"""Robustness of the one-shot additive FF design over the plant spread.

Run from the repository root::

    .venv/bin/python benchmarks/robustness.py                       # 500 draws, 0.1 urad noise
    .venv/bin/python benchmarks/robustness.py --noise-rad 1e-6      # the 1 urad variant
    .venv/bin/python benchmarks/robustness.py --draws 100 --out robustness.jsonl

Each draw ``i`` is a machine ``ddff.spread.PlantSpread().draw(TwinParams(), seed, i)``
(modal frequencies, dampings and gains, overall gain, amplifier bandwidth, dead time,
friction), with the encoder and mirror noise set to ``--noise-rad``. For each draw and
each condition C1-C3 the paper's experiment runs on that machine with the nominal
design model (Table II) and the default controller:

* ``ff_only``: the learning run, model-based deadbeat FF only;
* ``one_run``: the validation run with ``F_a`` designed from the learning run;
* ``two_runs``: a second design from the validation run's data (``rho0`` = the first
  design's ``rho``), then a third run with it.

A draw whose true closed loop (controller with the drawn twin) is unstable is counted
and excluded from every fraction. "Meets spec" is motor AND mirror inside +-13.2 urad
from the target settling time to the window end M_ed; "motor alone" is the motor's
check only. Warnings from the design (``PredictionAccuracyWarning``, ``DataWarning``)
are counted, not raised. The draws are split in chunks over ``--workers`` processes
(``concurrent.futures.ProcessPoolExecutor``); each worker imports ddff and builds the
model, controller and deadbeat FFs once.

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
from ddff.errors import DataWarning, DDFFInputError, PredictionAccuracyWarning, UnstableLoopError  # noqa: E402
from ddff.experiment import TAIL_SAMPLES  # noqa: E402
from ddff.loop import STABILITY_TOLERANCE  # noqa: E402
from ddff.spread import PlantSpread  # noqa: E402
from ddff.twin import GalvoTwin, TwinParams  # noqa: E402

DT = 20e-6
BAND_RAD = 13.2e-6
RUNS = ("ff_only", "one_run", "two_runs")
CONDITION_NAMES = ("C1", "C2", "C3")


# --------------------------------------------------------------------------- designs
def design_paper(ff: Any, run: Any, *, model: Any, controller: Any, window: tuple[int, int], rho0: Any = None) -> Any:
    """The paper's design: motor data only, unconstrained least squares (Sect. III)."""
    return ddff.design_additive_ff(ff.r, run.y_mot, model=model, controller=controller, window=window, rho0=rho0)


#: Design functions by name (``--design``). Each takes the condition's deadbeat FF
#: (``.r``, ``.r_prime``, ``.u_mff``), the measured LoopRun (``.y_mot``, ``.y_mir``,
#: ``.u``) and the keyword arguments of :func:`design_paper`, and returns an
#: AdditiveFFDesign (``.rho``, ``.tf()``, ``.predict()``).
DESIGNS: dict[str, Callable[..., Any]] = {
    "paper": design_paper,
    # ---- "safe" goes here (next issue) ---------------------------------------------
    # "safe": a function like design_paper that calls ddff.design_additive_ff with its
    # extra keyword arguments (constraints, mirror data ...), e.g.
    #     def design_safe(ff, run, *, model, controller, window, rho0=None):
    #         return ddff.design_additive_ff(ff.r, run.y_mot, model=model, controller=controller,
    #                                        window=window, rho0=rho0, <extra keywords>)
    # ---------------------------------------------------------------------------------
}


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


def _metrics(cond: Any, run: Any) -> dict[str, Any]:
    mot = cond.evaluate(run.y_mot, band_rad=BAND_RAD)
    mir = cond.evaluate(run.y_mir, band_rad=BAND_RAD)
    return {
        "meets_motor": bool(mot.meets_spec),
        "meets_mirror": bool(mir.meets_spec),
        "meets": bool(mot.meets_spec and mir.meets_spec),
        "rms_motor_rad": mot.rms_rad,
        "rms_mirror_rad": mir.rms_rad,
        "settling_motor_s": mot.settling_s,
        "settling_mirror_s": mir.settling_s,
        "peak_u_v": float(np.max(np.abs(run.u))),
    }


def _prediction_miss(design: Any, run: Any, window: tuple[int, int]) -> float:
    """RMS over the window of the design's predicted y_mot against the measured one."""
    m_st, m_ed = window
    miss = design.predict()[m_st : m_ed + 1] - run.y_mot[m_st : m_ed + 1]
    return float(math.sqrt(float(np.mean(miss**2))))


def run_condition(
    params: TwinParams, cond_name: str, design_name: str, noise: float, seed: int | Sequence[int]
) -> dict[str, Any]:
    """Learning run, design, validation run, second design and third run for one condition.

    Parameters
    ----------
    params : TwinParams
        The drawn machine (its noise fields are replaced by ``noise``).
    cond_name : str
        ``"C1"``, ``"C2"`` or ``"C3"``.
    design_name : str
        Key of :data:`DESIGNS`.
    noise : float
        RMS of the encoder and mirror noise, rad.
    seed : int or sequence of int
        Entropy of the runs' noise: run ``k`` (0, 1, 2) uses ``default_rng([*seed, k])``.

    Returns
    -------
    dict
        ``stable``; when stable, ``ff_only``, ``one_run`` and ``two_runs`` metrics (each
        None if its design failed), the prediction misses, the warning counts and
        design errors.
    """
    model, controller, ffs = _setup()
    cond, ff = ffs[cond_name]
    design = DESIGNS[design_name]
    window = cond.window
    twin = GalvoTwin(dataclasses.replace(params, encoder_noise_rms_rad=noise, mirror_noise_rms_rad=noise), dt=DT)
    entropy = [int(seed)] if isinstance(seed, (int, np.integer)) else [int(s) for s in seed]
    out: dict[str, Any] = {"condition": cond_name, "stable": True}
    radius = float(np.max(np.abs(ddff.closed_loop_poles(twin, controller))))
    out["max_pole_radius"] = radius
    if radius > 1.0 + STABILITY_TOLERANCE:
        out["stable"] = False
        return out
    counts = {"PredictionAccuracyWarning": 0, "DataWarning": 0, "other_warnings": 0}
    errors: list[str] = []

    def sim(k: int, fa: Any = None) -> Any:
        return ddff.simulate_loop(
            twin,
            controller,
            u_mff=ff.u_mff,
            r=ff.r,
            r_prime=ff.r_prime,
            fa=fa,
            rng=np.random.default_rng([*entropy, k]),
        )

    def designed(run: Any, rho0: Any, label: str) -> Any:
        try:
            return design(ff, run, model=model, controller=controller, window=window, rho0=rho0)
        except DDFFInputError as exc:  # rank deficiency, a non-invertible operator for rho0 ...
            errors.append(f"{label}: {type(exc).__name__}: {exc}")
            return None

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            run0 = sim(0)
            out["ff_only"] = _metrics(cond, run0)
            d1 = designed(run0, None, "design 1")
            out["one_run"] = out["two_runs"] = None
            out["prediction_miss_rad"] = out["prediction_miss_2_rad"] = None
            if d1 is not None:
                run1 = sim(1, d1.tf())
                out["one_run"] = _metrics(cond, run1)
                out["prediction_miss_rad"] = _prediction_miss(d1, run1, window)
                d2 = designed(run1, d1.rho, "design 2")
                if d2 is not None:
                    run2 = sim(2, d2.tf())
                    out["two_runs"] = _metrics(cond, run2)
                    out["prediction_miss_2_rad"] = _prediction_miss(d2, run2, window)
        except UnstableLoopError:  # the eigenvalue check above should have caught it
            out["stable"] = False
            return out
    for w in caught:
        key = w.category.__name__
        if issubclass(w.category, (PredictionAccuracyWarning, DataWarning)):
            key = "PredictionAccuracyWarning" if issubclass(w.category, PredictionAccuracyWarning) else "DataWarning"
        else:
            key = "other_warnings"
        counts[key] += 1
    out["warnings"] = counts
    out["design_errors"] = errors
    return out


def run_chunk(indices: Sequence[int], design_name: str, noise: float, seed: int) -> list[dict[str, Any]]:
    """Every condition of draws ``indices``: one record per draw and condition."""
    base = TwinParams()
    spread = PlantSpread()
    records = []
    for i in indices:
        params = spread.draw(base, seed, i)
        described = PlantSpread.describe(params, base)
        for c_idx, name in enumerate(CONDITION_NAMES):
            rec = {"draw": int(i), **run_condition(params, name, design_name, noise, (seed, i, c_idx))}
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


def summarize(label: str, recs: list[dict[str, Any]], unit: str = "draws") -> list[str]:
    """The printed block of one condition (or of all pooled): fractions over the stable cases."""
    stable = [r for r in recs if r["stable"]]
    n, n_st = len(recs), len(stable)
    lines = [f"{label}: {n} {unit}, {n - n_st} unstable ({_pct(n - n_st, n).strip()}), {n_st} stable"]
    if not n_st:
        return lines
    head = f"  {'':28s}" + "".join(f"{name:>11s}" for name in RUNS)
    lines.append(head)

    def row(title: str, fn: Callable[[dict[str, Any]], str]) -> None:
        lines.append(f"  {title:28s}" + "".join(f"{fn(name):>11s}" for name in RUNS))

    def frac(key: str) -> Callable[[str], str]:
        return lambda run: _pct(sum(bool(r[run] and r[run][key]) for r in stable), n_st)

    row("meets spec (motor+mirror)", frac("meets"))
    row("motor alone", frac("meets_motor"))
    row("mirror alone", frac("meets_mirror"))

    def stat(key: str, f: Callable[[np.ndarray], float], scale: float, fmt: str) -> Callable[[str], str]:
        def cell(run: str) -> str:
            v = np.array([r[run][key] for r in stable if r[run] is not None], dtype=float)
            v = v[np.isfinite(v)]
            return format(f(v) * scale, fmt) if v.size else "-"

        return cell

    row("peak |u| median [V]", stat("peak_u_v", np.median, 1.0, ".2f"))
    row("peak |u| max [V]", stat("peak_u_v", np.max, 1.0, ".2f"))
    row("rms motor median [urad]", stat("rms_motor_rad", np.median, 1e6, ".2f"))
    row("rms mirror median [urad]", stat("rms_mirror_rad", np.median, 1e6, ".2f"))
    row("design failed", lambda run: str(sum(r[run] is None for r in stable)) if run != "ff_only" else "-")
    miss1 = np.array([r["prediction_miss_rad"] for r in stable if r["prediction_miss_rad"] is not None])
    miss2 = np.array([r["prediction_miss_2_rad"] for r in stable if r["prediction_miss_2_rad"] is not None])
    for title, m in (("design 1 -> run 2", miss1), ("design 2 -> run 3", miss2)):
        if m.size:
            lines.append(
                f"  prediction miss {title}: median {np.median(m) * 1e6:.2f} urad, "
                f"95th percentile {np.percentile(m, 95) * 1e6:.2f} urad, max {np.max(m) * 1e6:.2f} urad"
            )
    w = {k: sum(r["warnings"][k] for r in stable) for k in stable[0]["warnings"]}
    lines.append("  warnings: " + ", ".join(f"{k} {v}" for k, v in w.items()))
    return lines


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
    ap.add_argument("--design", choices=sorted(DESIGNS), default="paper", help="design function (default paper)")
    ap.add_argument("--out", help="write one JSON line per draw and condition to this file")
    args = ap.parse_args(argv)
    if args.draws < 1 or args.workers < 1 or args.seed < 0 or not (args.noise_rad >= 0.0):
        ap.error("--draws and --workers must be >= 1, --seed and --noise-rad >= 0")
    spread = PlantSpread()
    print(
        f"ddff robustness: design {args.design!r}, {args.draws} draws (seed {args.seed}), "
        f"noise {args.noise_rad * 1e6:g} urad RMS, {args.workers} worker(s)"
    )
    print(f"spread: {json.dumps(spread.to_dict())}")
    t0 = time.perf_counter()
    records: list[dict[str, Any]] = []
    chunks = _chunks(args.draws, args.workers)
    if args.workers == 1:
        for ch in chunks:
            records += run_chunk(ch, args.design, args.noise_rad, args.seed)
    else:
        with ProcessPoolExecutor(max_workers=args.workers) as ex:
            futures = [ex.submit(run_chunk, ch, args.design, args.noise_rad, args.seed) for ch in chunks]
            for fut in as_completed(futures):
                records += fut.result()
    wall = time.perf_counter() - t0
    records.sort(key=lambda r: (r["draw"], r["condition"]))
    for name in CONDITION_NAMES:
        print("\n".join(summarize(name, [r for r in records if r["condition"] == name])))
    print("\n".join(summarize("pooled", records, unit="draw-conditions")))
    n_unstable_draws = len({r["draw"] for r in records if not r["stable"]})
    print(f"draws with an unstable true loop: {n_unstable_draws} of {args.draws}")
    print(f"wall time {wall:.1f} s, {args.draws / wall:.2f} draws/s ({len(records) / wall:.1f} conditions/s)")
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            for r in records:
                fh.write(json.dumps(_json_safe(r)) + "\n")
        print(f"wrote {len(records)} lines to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
