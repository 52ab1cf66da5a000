"""Benchmark: the measurements behind constants and limits in the code, and the suite's time.

Run from the repository root::

    .venv/bin/python benchmarks/limits.py              # ~3 min
    .venv/bin/python benchmarks/limits.py --no-suite   # ~1 min, without the test suite
    .venv/bin/python benchmarks/limits.py --suite-only # ~2 min, block [3] alone

Each block prints what a constant or a limit in ``src/ddff`` was chosen from, so that its
comment can point here instead of holding a figure that drifts:

* ``[1]`` ``ddff.identify.estimate_dead_time`` on 10,000 lines reaching 12 kHz, 1 MHz and
  9.99 MHz (the grid search's work limit ``_MAX_COST_TERMS``): median of 5 and peak
  memory (tracemalloc).
* ``[2]`` the thread pools of the sweep's worker processes (``ddff._executors._ONE_THREAD``):
  a 30-draw ``ddff sweep`` on 2 workers with one BLAS thread per worker (ddff's default)
  against two (``OPENBLAS_NUM_THREADS=2``, which ddff keeps as the user's choice).
* ``[3]`` the wall time of the README's test command (``python -m pytest``), of the long
  profile (``python -m pytest -m long``: the whole fuzz campaign) and of the README's main
  job (``ddff reproduce``), each run once here, after the machine's 1-minute load average.

Not a test: it prints. The machine's load changes the figures by 20-30 %.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _dead_time() -> None:
    from ddff.identify import estimate_dead_time

    print("[1] estimate_dead_time, 10,000 lines, dead time 30 us: median of 5, peak memory")
    for f_max in (12e3, 1e6, 9.99e6):
        f = np.linspace(f_max / 1e4, f_max, 10_000)
        h = -1.0 / (2 * np.pi * f) ** 2 * np.exp(-2j * np.pi * f * 30e-6)
        times = []
        for _ in range(5):
            t0 = time.perf_counter()
            est = estimate_dead_time(f, h)
            times.append(time.perf_counter() - t0)
        tracemalloc.start()
        estimate_dead_time(f, h)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        print(
            f"    f_max {f_max:>9.3g} Hz: {statistics.median(times) * 1e3:8.1f} ms, peak {peak / 1e6:6.1f} MB, "
            f"estimate {est * 1e6:.6f} us"
        )


def _sweep_threads() -> None:
    ddff = str(Path(sys.executable).with_name("ddff"))
    print("[2] ddff sweep --draws 30 --workers 2 (wall, s): BLAS threads per worker")
    with tempfile.TemporaryDirectory() as d:
        cfg = Path(d) / "axis.toml"
        subprocess.run([ddff, "init", str(cfg)], check=True, capture_output=True)
        for label, threads in (("1 (ddff's default)", None), ("2 (OPENBLAS_NUM_THREADS=2)", "2")):
            env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
            if threads is not None:
                env["OPENBLAS_NUM_THREADS"] = env["OMP_NUM_THREADS"] = threads
            out = Path(d) / f"s{threads}"
            t0 = time.perf_counter()
            argv = [ddff, "sweep", "--config", str(cfg), "--draws", "30", "--workers", "2", "--out", str(out)]
            subprocess.run(argv, check=True, capture_output=True, env=env)
            print(f"    {label:28s} {time.perf_counter() - t0:6.1f} s")


def _suite_and_main_job() -> None:
    print("[3] the README's commands and the long profile, once each (wall, s; the set-up excluded)")
    print(f"    load average (1 min) before: {os.getloadavg()[0]:.2f}")
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:randomly"], cwd=ROOT,
                          capture_output=True, text=True)
    print(f"    python -m pytest          {time.perf_counter() - t0:6.1f} s (exit {done.returncode})")
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:randomly", "-m", "long"], cwd=ROOT,
                          capture_output=True, text=True)
    print(f"    python -m pytest -m long  {time.perf_counter() - t0:6.1f} s (exit {done.returncode})")
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        subprocess.run([str(Path(sys.executable).with_name("ddff")), "reproduce", "--out", d], check=True,
                       capture_output=True)
        print(f"    ddff reproduce --out DIR  {time.perf_counter() - t0:6.1f} s")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--no-suite", action="store_true", help="skip block [3] (the test suite, ~2 min)")
    p.add_argument("--suite-only", action="store_true", help="only block [3]")
    args = p.parse_args()
    print(f"{platform.python_version()} on {platform.machine()}, {os.cpu_count()} CPUs")
    if not args.suite_only:
        _dead_time()
        _sweep_threads()
    if not args.no_suite:
        _suite_and_main_job()


if __name__ == "__main__":
    main()
