"""Benchmark: one long design against the floor any implementation must pay, and its memory.

Run from the repository root::

    .venv/bin/python benchmarks/design_floor.py            # M = 1e6 and 1e7 (~1 min, ~1.5 GB)
    .venv/bin/python benchmarks/design_floor.py --quick    # M = 1e5 and 1e6

The floor of one design of ``M`` samples (N = 7, the FIR basis, window 24 .. M - 1), written
here and run in the same process:

1. one pass of ``y_0`` through the prediction filter (``scipy.signal.sosfilt`` on its
   second-order sections, the delay as a shift): ``y_S``;
2. the N + 1 regressors as shifted copies of ``y_S`` and the error ``e_0``, built 4096 rows
   at a time into one Fortran-order block;
3. each block factored by LAPACK ``dgeqrf`` (``scipy.linalg.lapack``), the R factors
   stacked and factored again; ``rho`` and the cost from the final (N + 2)^2 R factor.

ddff's design (``ddff.design_additive_ff``, the prediction filter cached: built once) is
timed on the same data; both are the median of 9 interleaved runs. "Before" (ddff's
general row-block path, which long FIR windows took before the one-pass path) is timed apart,
median of 3. Peak memory is
measured with ``tracemalloc`` over one call (the inputs are allocated before), in bytes
per sample. The two ``rho`` are compared. Not a test: it prints.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
import tracemalloc  # noqa: E402

import numpy as np  # noqa: E402
import scipy.linalg  # noqa: E402
from scipy import signal  # noqa: E402

import ddff  # noqa: E402
from ddff import additive  # noqa: E402
from ddff.additive import prediction_filter  # noqa: E402

N = 7
M_ST = 24
BLOCK = 4096


def _data(m: int) -> tuple[np.ndarray, np.ndarray]:
    """A learning run of m samples: back-and-forth moves on the linear twin (r, y_mot)."""
    import sys

    sys.path.insert(0, os.path.dirname(__file__))
    from _common import moves

    from ddff.loop import simulate_loop
    from ddff.twin import GalvoTwin, TwinParams

    model = ddff.ModalPlant().discretize(20e-6)
    u = moves(m, 20e-6)
    r = model.filter(u)
    run = simulate_loop(GalvoTwin(TwinParams().linear()), ddff.default_feedback(), u_mff=u, r=r, engine="modal")
    return np.ascontiguousarray(r), np.ascontiguousarray(run.y_mot)


def floor(r: np.ndarray, y0: np.ndarray, sos: np.ndarray, delay: int, g: np.ndarray) -> tuple[np.ndarray, float]:
    """The floor of one design: one filter pass, shifted columns, blocked dgeqrf (see the module doc)."""
    m = y0.size
    ys = np.empty(m)
    ys[:delay] = 0.0
    ys[delay:] = signal.sosfilt(sos, y0[: m - delay])
    n = N + 1
    work = np.empty((BLOCK, n + 1), order="F")
    stack = np.empty((2 * (n + 1), n + 1), order="F")
    r_acc = None
    for t0 in range(M_ST, m, BLOCK):
        t1 = min(t0 + BLOCK, m)
        a = work[: t1 - t0]
        for i in range(n):
            a[:, i] = ys[t0 - i : t1 - i]
        np.subtract(r[t0:t1], y0[t0:t1], out=a[:, n])
        qr = scipy.linalg.lapack.dgeqrf(a, overwrite_a=1)[0]
        rb = np.triu(qr[: n + 1])
        if r_acc is None:
            r_acc = rb
        else:
            stack[: n + 1], stack[n + 1 :] = r_acc, rb
            r_acc = np.triu(scipy.linalg.lapack.dgeqrf(stack, overwrite_a=0)[0][: n + 1])
    # the constrained solve on the (N + 2)^2 factor: rho = Z theta, Z spans {g rho = 0}
    q_g, _ = np.linalg.qr(np.column_stack([g, np.eye(n)[:, 1:]]))
    z = q_g[:, 1:]
    rw, qtb = r_acc[:n, :n], r_acc[:n, n]
    theta = np.linalg.lstsq(rw @ z, qtb, rcond=None)[0]
    rho = z @ theta
    res = rw @ rho - qtb
    cost = float(res @ res + r_acc[n, n] ** 2)
    return rho, cost


def _median_interleaved(fns: dict[str, object], rounds: int = 5) -> dict[str, float]:
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(rounds):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
    return {k: statistics.median(v) for k, v in times.items()}


def _peak_bytes(fn: object) -> int:
    tracemalloc.start()
    tracemalloc.reset_peak()
    fn()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="M = 1e5 and 1e6 (not the reported figures)")
    args = ap.parse_args()
    sizes = [100_000, 1_000_000] if args.quick else [1_000_000, 10_000_000]
    model, ctrl = ddff.ModalPlant().discretize(20e-6), ddff.default_feedback()
    filt = prediction_filter(model, ctrl)
    sos, delay = filt._sos(), filt.delay_samples
    g = ddff.fir_basis(N).dc_gains()
    print(f"machine: {platform.machine()}, {os.cpu_count()} CPUs, {platform.platform()}; one BLAS thread")
    print(f"python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}")
    for m in sizes:
        r, y0 = _data(m)

        def run_ddff(r: np.ndarray = r, y0: np.ndarray = y0, m: int = m) -> object:
            return ddff.design_additive_ff(r, y0, model=model, controller=ctrl, window=(M_ST, m - 1), order=N)

        def run_floor(r: np.ndarray = r, y0: np.ndarray = y0) -> object:
            return floor(r, y0, sos, delay, g)

        def run_before(r: np.ndarray = r, y0: np.ndarray = y0, m: int = m) -> object:
            additive._LONG_FIR_FAST = False  # the general row-block path (ddff before the one-pass path)
            try:
                return run_ddff(r, y0, m)
            finally:
                additive._LONG_FIR_FAST = True

        d, (rho_f, cost_f), d_before = run_ddff(), run_floor(), run_before()
        t = _median_interleaved({"ddff": run_ddff, "floor": run_floor}, rounds=9)
        # the old path apart: its large work arrays would fragment the heap of the pair above
        t["before"] = _median_interleaved({"before": run_before}, rounds=3)["before"]
        peak = {"ddff": _peak_bytes(run_ddff), "floor": _peak_bytes(run_floor), "before": _peak_bytes(run_before)}
        diff = float(np.max(np.abs(d.rho - rho_f)) / np.max(np.abs(rho_f)))
        print(f"[M = {m:,d}]")
        print(f"  ddff design   {t['ddff']:.3f} s  peak {peak['ddff'] / m:5.1f} B/sample")
        print(f"  floor         {t['floor']:.3f} s  peak {peak['floor'] / m:5.1f} B/sample")
        print(f"  ratio ddff / floor: {t['ddff'] / t['floor']:.2f} (target <= 1.0); peak target <= 32 B/sample")
        print(f"  rho: max |ddff - floor| / max |rho| = {diff:.1e}; cost {d.cost:.6e} vs {cost_f:.6e}")
        same = float(np.max(np.abs(d.rho - d_before.rho)) / np.max(np.abs(d_before.rho)))
        print(
            f"  before (row-block path, W H_p formed): {t['before']:.3f} s, peak {peak['before'] / m:5.1f} B/sample; "
            f"ddff / before {t['ddff'] / t['before']:.2f}; rho vs before {same:.1e} (target <= 1e-10)"
        )


if __name__ == "__main__":
    main()
