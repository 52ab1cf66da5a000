"""Benchmark: start-up, ``import ddff`` against ``import numpy, scipy.linalg``, and short commands.

Run from the repository root::

    .venv/bin/python benchmarks/startup.py          # ~15 s

Each figure is the median of 7 fresh interpreters, the candidates interleaved (one
round runs each once), one BLAS thread. The baseline, ``import numpy, scipy.linalg``,
is what any ddff process needs at least; the target is ``import ddff`` <= 2x it.
Commands run as the ``ddff`` console script in a subprocess, wall time including the
interpreter's own start. The first design of a fresh process is timed inside it, after
``import ddff, scipy.signal`` and building the model, the controller and C1's deadbeat
FF: the prediction filter (expanded in integers, roots polished in fixed point, no
mpmath) and the solve. Not a test: it prints.
"""

from __future__ import annotations

import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROUNDS = 7
ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _import_time(stmt: str) -> float:
    code = f"import time\nt0 = time.perf_counter()\n{stmt}\nprint(time.perf_counter() - t0)"
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, env=ENV)
    return float(out.stdout.split()[-1])


_FIRST_DESIGN = """
import ddff, scipy.signal
model = ddff.ModalPlant().discretize(20e-6)
ctrl = ddff.default_feedback()
c = ddff.CONDITIONS["C1"]
ff = c.design_ff(model)
y = 0.98 * ff.r
t0 = time.perf_counter()
d = ddff.design_additive_ff(ff.r, y, model=model, controller=ctrl, window=c.window)
"""


def _first_design() -> float:
    code = f"import time\n{_FIRST_DESIGN}\nprint(time.perf_counter() - t0)"
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, env=ENV)
    return float(out.stdout.split()[-1])


def _wall(argv: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True, env=ENV)
    return time.perf_counter() - t0


def main() -> None:
    ddff_bin = str(Path(sys.executable).with_name("ddff"))
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "axis.toml"
        cases = {
            "import numpy, scipy.linalg (baseline)": lambda: _import_time("import numpy, scipy.linalg"),
            "import ddff": lambda: _import_time("import ddff"),
            "import scipy.signal (what ddff no longer imports at start)": lambda: _import_time("import scipy.signal"),
            "ddff --help (wall)": lambda: _wall([ddff_bin, "--help"]),
            "ddff init (wall)": lambda: _wall([ddff_bin, "init", "--force", str(cfg)]),
            "python -c pass (wall: the interpreter alone)": lambda: _wall([sys.executable, "-c", "pass"]),
            "first design in a fresh process, beyond import and setup": _first_design,
        }
        times: dict[str, list[float]] = {k: [] for k in cases}
        for _ in range(ROUNDS):
            for k, fn in cases.items():
                times[k].append(fn())
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, {platform.platform()}")
    print(f"python {platform.python_version()}; medians of {ROUNDS} fresh processes, interleaved")
    med = {k: statistics.median(v) for k, v in times.items()}
    base = med["import numpy, scipy.linalg (baseline)"]
    for k, v in med.items():
        print(f"  {k:<60s} {v * 1e3:7.0f} ms  ({v / base:4.2f}x the baseline)")
    print(f"import ddff / baseline: {med['import ddff'] / base:.2f} (target <= 2)")
    first = med["first design in a fresh process, beyond import and setup"]
    print(f"first design (prediction filter built, mpmath not imported): {first * 1e3:.1f} ms (target <= 50 ms)")


if __name__ == "__main__":
    main()
