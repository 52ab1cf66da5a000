"""Benchmark: ``ddff reproduce`` wall time, figures drawn by worker processes against one process.

Run from the repository root::

    .venv/bin/python benchmarks/reproduce_time.py      # ~1 min

Medians of 5 interleaved fresh runs of ``ddff reproduce --out DIR`` (the README's main
command), wall time including the interpreter's start. Baseline: the same command with
``DDFF_FIGURES_SERIAL=1`` (every figure drawn in the main process, as before the
parallel drawing). Target: <= 3 s. Not a test: it prints.

The package's bytecode is compiled first (``compileall``), as a user's first run writes
it: where ``PYTHONDONTWRITEBYTECODE`` is set (this sandbox sets it), stale or missing
``.pyc`` files would otherwise make every run recompile ddff (~0.15 s).
"""

from __future__ import annotations

import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROUNDS = 5


def _run(out: Path, serial: bool) -> float:
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir()
    env = {**os.environ, "DDFF_FIGURES_SERIAL": "1" if serial else "0"}
    t0 = time.perf_counter()
    subprocess.run(
        [str(Path(sys.executable).with_name("ddff")), "reproduce", "--out", str(out)],
        check=True,
        capture_output=True,
        env=env,
    )
    return time.perf_counter() - t0


def main() -> None:
    import compileall

    import ddff

    compileall.compile_dir(str(Path(ddff.__file__).parent), quiet=1)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        par, ser = [], []
        for _ in range(ROUNDS):
            par.append(_run(out, serial=False))
            ser.append(_run(out, serial=True))
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} CPUs, {platform.platform()}; "
        f"python {platform.python_version()}"
    )
    mp, ms = statistics.median(par), statistics.median(ser)
    runs = ", ".join(f"{x:.2f}" for x in par)
    print(f"ddff reproduce, figures by two worker processes: median {mp:.2f} s  (runs {runs})")
    print(f"ddff reproduce, figures in one (baseline): median {ms:.2f} s  (runs {', '.join(f'{x:.2f}' for x in ser)})")
    print(f"ratio {mp / ms:.2f}; target <= 3 s")


if __name__ == "__main__":
    main()
