"""Benchmark: 25,000 samples (0.5 s) of the full nonlinear twin in the Fig. 3 loop.

Run from the repository root::

    PYTHONPATH=src .venv/bin/python benchmarks/bench_twin.py

The run is 25 point-to-point moves (strokes 0.5, 1 and 2 mrad back and forth, each
move 24-36 samples, then a dwell) of the default ``GalvoTwin()`` (friction with
stiction, amplifier lag, fractional dead time, quantization, noise) under the default
controller. Target: under 1 s on the development machine. Baselines measured in the
same process: the linear twin through the closed-loop state-space engine
(``engine="lti"``) and through the same per-sample engine (``engine="sample"``).
Not a test: it prints, it does not assert.
"""

from __future__ import annotations

import math
import time

from _common import moves

from ddff import ModalPlant
from ddff.feedback import default_feedback
from ddff.loop import simulate_loop
from ddff.twin import GalvoTwin, TwinParams

DT = 20e-6
N_SAMPLES = 25_000


def best_of(n: int, fn) -> tuple[float, object]:
    best, out = math.inf, None
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    model = ModalPlant().discretize(DT)
    controller = default_feedback(DT)
    u_mff = moves(N_SAMPLES, DT)
    r, r_prime = model.full.filter(u_mff), model.delay_free.filter(u_mff)
    t0 = time.perf_counter()
    twin = GalvoTwin(TwinParams(), dt=DT)
    t_build = time.perf_counter() - t0
    lin = GalvoTwin(TwinParams().linear(), dt=DT)

    def run(plant, engine):
        return lambda: simulate_loop(plant, controller, u_mff=u_mff, r=r, r_prime=r_prime, rng=0, engine=engine)

    t_nl, res = best_of(3, run(twin, "sample"))
    t_lti, _ = best_of(3, run(lin, "lti"))
    t_lin_sample, _ = best_of(3, run(lin, "sample"))
    t_np, _ = best_of(3, lambda: model.full.filter(u_mff))
    rows = [
        ("twin construction (matrix exponentials)", f"{t_build * 1e3:8.1f} ms", ""),
        (
            "full nonlinear twin in the loop (sample engine)",
            f"{t_nl:8.3f} s",
            f"{N_SAMPLES / t_nl:7.0f} samples/s, {t_nl / N_SAMPLES * 1e6:4.1f} us/sample, "
            f"target < 1 s {'met' if t_nl < 1.0 else 'MISSED'}",
        ),
        ("  samples with a friction event (stick/slip/reversal)", f"{res.friction_events:8d}", ""),
        ("baseline: linear twin, lti engine", f"{t_lti:8.3f} s", f"nonlinear / this = {t_nl / t_lti:.1f}"),
        (
            "baseline: linear twin, sample engine",
            f"{t_lin_sample:8.3f} s",
            f"ratio {t_nl / t_lin_sample:.1f}",
        ),
        ("baseline: scipy filter of u_mff through P~", f"{t_np * 1e3:8.2f} ms", f"ratio {t_nl / t_np:.0f}"),
    ]
    print(f"ddff twin benchmark: {N_SAMPLES} samples ({N_SAMPLES * DT:.2f} s of machine time), best of 3")
    for name, value, note in rows:
        print(f"  {name:<53s} {value}  {note}")


if __name__ == "__main__":
    main()
