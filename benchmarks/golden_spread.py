"""How far the twin's runs move from tests/data/golden_v0_1.npz with the BLAS kernel.

The tolerances of tests/test_golden.py rest on these figures. For each OpenBLAS kernel
(``OPENBLAS_CORETYPE``; the kernel this CPU picks when unset), in a fresh process each:
the largest deviation of any signal from the stored values, as a fraction of the
signal's peak, for the simulations and for the sampled matrices and frequency responses,
and the case where the largest simulation deviation occurs. Then the loop's own
amplification of round-off: how far the saturated C3 run moves when ``r`` changes by one
ulp at every sample (random signs), as a fraction of the peak. Run it under each
dependency set CI installs (the newest, and ``ci/oldest.txt``)::

    .venv/bin/python benchmarks/golden_spread.py
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KERNELS = ("", "Zen", "Haswell", "Sandybridge", "Prescott")


def measure() -> dict:
    """The largest deviations under the kernel of this process."""
    sys.path.insert(0, str(ROOT / "tests"))
    import test_golden as g

    runs = [(t, s, g.deviation(t, s, v)) for c in ("C1", "C3") for k in sorted(g.CASES)
            for t, s, v, _ in g.sample_engine_signals(c, k)]  # fmt: skip
    runs += [(t, s, g.deviation(t, s, v)) for c in ("C1", "C3") for t, s, v in g.linear_signals(c)]
    worst = max(runs, key=lambda r: r[2])
    matrices = max(g.deviation(t, s, v) for t, s, v in g.matrix_signals())
    return {"runs": worst[2], "where": f"{worst[0]}/{worst[1]}", "matrices": matrices}


def one_ulp_sensitivity() -> float:
    """The saturated C3 run's largest change for a one-ulp change of ``r`` at each sample."""
    sys.path.insert(0, str(ROOT / "tests"))
    import numpy as np

    import test_golden as g

    ff = g.CONDITIONS["C3"].design_ff(g.MODEL, horizon=400)
    twin = g.GalvoTwin(g.CASES["saturated"])
    base = g.simulate_loop(twin, g.C, u_mff=ff.u_mff, r=ff.r, r_prime=ff.r_prime, rng=3)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(3):
        r = ff.r * (1 + np.finfo(float).eps * rng.choice([-1.0, 1.0], ff.r.size))
        run = g.simulate_loop(twin, g.C, u_mff=ff.u_mff, r=r, r_prime=ff.r_prime, rng=3)
        for sig in ("u", "y_mot_true", "y_mir"):
            a, b = getattr(run, sig), getattr(base, sig)
            worst = max(worst, float(np.max(np.abs(a - b)) / np.max(np.abs(b))))
    return worst


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--one":
        print(json.dumps(measure()))
        return
    import numpy
    import scipy

    print(f"numpy {numpy.__version__}, scipy {scipy.__version__}, Python {sys.version.split()[0]}")
    print(f"{'OPENBLAS_CORETYPE':<18} {'runs':>9}  {'matrices':>9}  largest run deviation in")
    for kernel in KERNELS:
        env = dict(os.environ)
        env.pop("OPENBLAS_CORETYPE", None)
        if kernel:
            env["OPENBLAS_CORETYPE"] = kernel
        out = subprocess.run([sys.executable, __file__, "--one"], env=env, capture_output=True, text=True, check=True)
        m = json.loads(out.stdout.strip().splitlines()[-1])
        print(f"{kernel or '(unset)':<18} {m['runs']:9.2e}  {m['matrices']:9.2e}  {m['where']}")
    print(f"one ulp of r at every sample moves the saturated C3 run by {one_ulp_sensitivity():.2e} of its peak")


if __name__ == "__main__":
    main()
