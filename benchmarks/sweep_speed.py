"""Benchmark: a robustness sweep's draws, today's engine against the per-draw path it replaced.

Run from the repository root (a git clone: the baseline is read from its history)::

    .venv/bin/python benchmarks/sweep_speed.py            # 60 draws each, one process each (~25 s)
    .venv/bin/python benchmarks/sweep_speed.py --full     # + the 1,000-draw study with 2 workers (~1 min)
    .venv/bin/python benchmarks/sweep_speed.py --full --full-baseline   # + the baseline's (~2 min more)

The workload is what ``ddff sweep`` does per draw of the ``ddff init`` template's
default study (seed 1): the stability of the drawn loop, then for each of the three
conditions the learning run (model FF alone), the safe and the paper's design from
it, their validation runs, the second (guarded) designs and their runs: 15 runs of the
nonlinear twin and 12 designs, 6 of them with a new ``rho0``.

Baseline: the code of commit ``BASELINE`` (the tree before the sweep's speed work:
``ddff.sweep.run_draw`` one draw at a time, each run on the per-sample engine, the
prediction filter of every new ``rho0`` polished in 40-digit mpmath, ``scipy``'s
``zpk2sos``, one QR per effort weight), exported with ``git archive`` to a temporary
directory and run in a subprocess with the same interpreter and packages. Current: this
tree's ``ddff.sweep.run_block`` on the same draws (their runs simulated together). Both
in one process with one BLAS thread, after one warm-up draw (the per-process setup is
not timed). The records of both are compared: they must be identical (all but the
timing field), which is the check that the faster engine computes the same study.

Not a test: it prints, it does not assert.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: The tree before the sweep's speed work.
BASELINE = "2bf42c0"
FIRST_DRAW = 100  # draws FIRST_DRAW .. FIRST_DRAW + n - 1 (draw 0 warms up)

_CHILD = r"""
import json, sys, time, tomllib
sys.path.insert(0, sys.argv[1])
import ddff
from ddff import sweep as sw
doc = json.dumps(tomllib.load(open(sys.argv[2], "rb")))
first, n = int(sys.argv[3]), int(sys.argv[4])
assert ddff.__file__.startswith(sys.argv[1]), ddff.__file__
sw.run_draw((doc, "axis.toml", 1, 0, None))
t0 = time.perf_counter()
recs = [r for i in range(first, first + n) for r in sw.run_draw((doc, "axis.toml", 1, i, None))]
dt = time.perf_counter() - t0
print(json.dumps({"seconds": dt, "records": [sw._json_safe(r) for r in recs]}))
"""


def _strip(records: list[dict]) -> list[str]:
    return sorted(json.dumps({k: v for k, v in r.items() if k != "time_s"}, sort_keys=True) for r in records)


def _template(tmp: Path) -> Path:
    from ddff.config import TEMPLATE

    path = tmp / "axis.toml"
    path.write_text(TEMPLATE, encoding="utf-8")
    return path


def _baseline(tmp: Path, config: Path, n: int) -> dict | None:
    src = tmp / "baseline"
    src.mkdir()
    try:
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", BASELINE, "src/ddff"], check=True, capture_output=True
        ).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        print(f"baseline: cannot read commit {BASELINE} from git ({exc}); skipped")
        return None
    subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(src / "src"), str(config), str(FIRST_DRAW), str(n)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return json.loads(out.splitlines()[-1])


def _current(config: Path, n: int) -> dict:
    from ddff import sweep as sw

    doc = json.dumps(__import__("tomllib").loads(config.read_text(encoding="utf-8")))
    sw.run_block((doc, "axis.toml", 1, (0,), None))
    t0 = time.perf_counter()
    recs = sw.run_block((doc, "axis.toml", 1, tuple(range(FIRST_DRAW, FIRST_DRAW + n)), None))
    dt = time.perf_counter() - t0
    return {"seconds": dt, "records": [sw._json_safe(r) for r in recs]}


def _new_rho0(config: Path) -> None:
    """[3] A design with a new rho0, its prediction filter built each time (warm process)."""
    import warnings

    import numpy as np

    from ddff import sweep as sw
    from ddff.twin import GalvoTwin

    s = sw._setup(json.dumps(__import__("tomllib").loads(config.read_text(encoding="utf-8"))), "axis.toml")
    twin = GalvoTwin(sw.drawn_params(s, 1, 4, None), dt=s["cfg"].dt)
    cond, ff = s["conds"]["C2"]
    sim = sw.simulator(s, ff, 1, 4, 1)
    run0 = sim(twin, 0)
    print("[3] one design with a new rho0 (draw 4, C2; a new prediction filter each time), 30 repeats")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name in sw.DESIGNS:
            d1 = sw._design(name, s, ff, cond, run0, None, None)
            run1 = sim(twin, 1, d1.tf())
            times = []
            for k in range(30):
                rho0 = d1.rho * (1.0 + 1e-6 * (k + 1))  # never seen: not in the filter cache
                t0 = time.perf_counter()
                sw._design(name, s, ff, cond, run1, rho0, 1e-7)
                times.append(time.perf_counter() - t0)
            print(f"    {name}: median {1e3 * np.median(times):.2f} ms, max {1e3 * max(times):.2f} ms (target <= 5 ms)")


def _full(config: Path, tmp: Path, baseline_src: Path | None) -> None:
    from ddff.sweep import sweep

    t0 = time.perf_counter()
    res = sweep(config, draws=1000, seed=1, workers=2, out=tmp / "study")
    wall = time.perf_counter() - t0
    print(f"[2] ddff.sweep(template, draws=1000, seed=1, workers=2, out=DIR): {wall:.1f} s wall (target <= 30 s)")
    print(f"    success one run {res.summary['success']['one_run']:.4f}, paper {res.summary['paper']['one_run']:.4f}")
    if baseline_src is None:
        return
    code = (
        "import sys, time; sys.path.insert(0, sys.argv[1]); from ddff.sweep import sweep\n"
        "if __name__ == '__main__':\n"
        "    t0 = time.perf_counter(); sweep(sys.argv[2], draws=1000, seed=1, workers=2, out=sys.argv[3])\n"
        "    print(time.perf_counter() - t0)\n"
    )
    script = tmp / "full_baseline.py"
    script.write_text(code, encoding="utf-8")
    out = subprocess.run(
        [sys.executable, str(script), str(baseline_src), str(config), str(tmp / "study_baseline")],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    base_wall = float(out.split()[-1])
    same = (tmp / "study" / "summary.json").read_text() == (tmp / "study_baseline" / "summary.json").read_text()
    print(f"    baseline, same call: {base_wall:.1f} s wall; ratio {wall / base_wall:.3f}")
    print(f"    summary.json identical: {same}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--draws", type=int, default=60, help="draws timed in block [1] (default 60)")
    ap.add_argument("--full", action="store_true", help="also the 1,000-draw study with 2 workers, block [2]")
    ap.add_argument("--full-baseline", action="store_true", help="with --full: the baseline's 1,000 draws too")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        config = _template(tmp)
        base = _baseline(tmp, config, args.draws)
        cur = _current(config, args.draws)
        n = args.draws
        print(f"[1] {n} draws of the template's study (3 conditions, 15 runs and 12 designs each), one process")
        print(f"    current (run_block, runs batched): {cur['seconds']:.2f} s = {1e3 * cur['seconds'] / n:.1f} ms/draw")
        if base is not None:
            print(
                f"    baseline {BASELINE} (run_draw per draw): {base['seconds']:.2f} s = "
                f"{1e3 * base['seconds'] / n:.1f} ms/draw"
            )
            same = _strip(cur["records"]) == _strip(base["records"])
            print(f"    ratio current / baseline: {cur['seconds'] / base['seconds']:.3f}; records identical: {same}")
        _new_rho0(config)
        if args.full:
            _full(config, tmp, tmp / "baseline" / "src" if (base is not None and args.full_baseline) else None)


if __name__ == "__main__":
    main()
