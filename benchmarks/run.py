"""Performance benchmarks of ddff: every figure with its baseline, measured in one process.

Run from the repository root::

    .venv/bin/python benchmarks/run.py            # all items, ~1 min
    .venv/bin/python benchmarks/run.py --quick    # smaller sizes, ~15 s (not the figures)

Items (see benchmarks/README.md for the results and the machine):

1. (this script) every figure below with its baseline, same process, best of k runs.
2. Scaling: design time for M = 1e3 ... 1e6 samples (N = 7) against the floor of one
   design (``benchmarks/design_floor.py``: one ``sosfilt`` pass, the shifted columns, a
   blocked LAPACK ``dgeqrf``), the same process.
3. Against the literal formula: a dense implementation of eqs. (7)-(20) (lifted
   Toeplitz matrices, dense solve, Lagrange form with explicit inverses) at
   M = 1e3, 2e3, 4e3; same rho (compared at N = 3, where the dense normal equations are
   still accurate) and the same y_S. Beside it the same formula done sensibly (the lifted
   matrices are lower-triangular Toeplitz: convolutions and one triangular solve).
4. Batch: 10,000 designs with M_ed = 136, N = 7 against a Python loop over the
   single-run API (and the same designs).
5. Simulation: the linear 2-DoF loop over 100,000 samples, ``engine="modal"`` against
   python-control's ``forced_response`` of the same interconnection (and the exact
   ``engine="lti"`` iteration); the nonlinear twin's throughput.

BLAS threads are pinned to one (``OPENBLAS_NUM_THREADS=1`` etc., unless already set in
the environment) so that timings on a shared machine are reproducible; every baseline
runs under the same setting. Not a test: it prints, it does not assert.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Callable  # noqa: E402

import control  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402
import scipy.linalg  # noqa: E402
import scipy.signal  # noqa: E402, F401  (imported here so that no timing below includes its import)
from _common import moves  # noqa: E402
from design_floor import floor  # noqa: E402

from ddff import DiscreteTF, ModalPlant, design_additive_ff, fir_basis  # noqa: E402
from ddff.additive import _prediction_filter_cached, prediction_filter  # noqa: E402
from ddff.batch import design_additive_ff_batch  # noqa: E402
from ddff.deadbeat import deadbeat_ff  # noqa: E402
from ddff.errors import DataWarning  # noqa: E402
from ddff.feedback import default_feedback  # noqa: E402
from ddff.loop import simulate_loop  # noqa: E402
from ddff.twin import GalvoTwin, TwinParams  # noqa: E402

DT = 20e-6
N_ORDER = 7
# the benchmark records end in a dwell that is still settling: the data check's warning
# (``r still moves at the end of the record``) is not what is measured here
warnings.simplefilter("ignore", DataWarning)


# --------------------------------------------------------------------------- helpers
def best_of(n: int, fn: Callable[[], object]) -> tuple[float, object]:
    """Smallest wall time of ``n`` calls, and the last result."""
    best, out = math.inf, None
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def fmt_t(t: float) -> str:
    return f"{t * 1e3:9.3f} ms" if t < 10 else f"{t:9.2f} s "


def rel(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / max |b|."""
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


def learning_run(n_samples: int, model, controller, twin) -> tuple[np.ndarray, np.ndarray]:
    """(r, y_mot) of the linear twin in the loop over ``n_samples`` (modal engine)."""
    u = moves(n_samples, DT)
    r = model.full.filter(u)
    run = simulate_loop(twin, controller, u_mff=u, r=r, engine="modal")
    return r, run.y_mot


def cpu_name() -> str:
    """The CPU's model name (``/proc/cpuinfo``), or what ``platform`` knows."""
    cpu = platform.processor() or "?"
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next(line.split(":", 1)[1].strip() for line in fh if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return cpu


def header(args: argparse.Namespace) -> None:
    cpu = cpu_name()
    print("ddff performance benchmarks" + (" (--quick: smaller sizes, not the reported figures)" if args.quick else ""))
    print(f"  machine: {cpu}, {os.cpu_count()} logical CPUs, {platform.system()} {platform.release()}")
    print(
        f"  python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
        f"python-control {control.__version__}"
    )
    threads = {v: os.environ.get(v) for v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    print(f"  BLAS threads: {threads}; timings are the best of k runs (k in brackets)")
    print(f"  command: {sys.executable} {' '.join(sys.argv)}")


def machine() -> str:
    """One line: the CPU and the BLAS threads (printed under every block's title)."""
    return f"  ({cpu_name()}, {os.cpu_count()} logical CPUs, BLAS threads {os.environ.get('OPENBLAS_NUM_THREADS')})"


def row(name: str, value: str, note: str = "") -> None:
    print(f"  {name:<58s} {value}  {note}")


# --------------------------------------------------------------------------- [2] scaling
def bench_scaling(model, controller, twin, sizes: list[int]) -> None:
    print(f"\n[2] Scaling of the single-run design, N = {N_ORDER} (prediction filter built once, cached)")
    print(machine())
    r0, y0 = learning_run(2000, model, controller, twin)
    _prediction_filter_cached.cache_clear()
    t0 = time.perf_counter()
    design_additive_ff(r0, y0, model=model, controller=controller, window=(24, 1999))
    cold = time.perf_counter() - t0
    t_warm, _ = best_of(5, lambda: design_additive_ff(r0, y0, model=model, controller=controller, window=(24, 1999)))
    row("one-time: exact prediction filter (first design, M = 2000)", fmt_t(cold), f"(warm design {fmt_t(t_warm)})")
    filt = prediction_filter(model, controller)
    sos, delay, g = filt._sos(), filt.delay_samples, fir_basis(N_ORDER).dc_gains()
    prev = None
    for m in sizes:
        r, y = learning_run(m, model, controller, twin)
        k = 3 if m >= 1_000_000 else 5
        t_d, d = best_of(
            k, lambda r=r, y=y, m=m: design_additive_ff(r, y, model=model, controller=controller, window=(24, m - 1))
        )
        base, (rho_f, _) = best_of(k, lambda r=r, y=y: floor(r, y, sos, delay, g))
        growth = f", x{t_d / prev:5.1f} for x10 samples" if prev else ""
        row(
            f"M = {m:>9,d}: design [{k}]",
            fmt_t(t_d),
            f"{t_d / m * 1e9:6.1f} ns/sample{growth}; floor (sosfilt + shifted columns + blocked dgeqrf, "
            f"benchmarks/design_floor.py) {fmt_t(base).strip()}, design/floor = {t_d / base:.2f}; "
            f"rho vs floor {rel(d.rho, rho_f):.0e}",
        )
        prev = t_d


# --------------------------------------------------------------------------- [3] against the dense oracle
def lifted(sys: DiscreteTF, n: int) -> np.ndarray:
    """Dense lower-triangular Toeplitz matrix of eq. (5) from the impulse response."""
    h = sys.impulse(n)
    out = np.zeros((n, n))
    for i in range(n):
        out[i:, i] = h[: n - i]
    return out


def dense_design(r, y, model, controller, window, order):
    """Eqs. (7)-(20) literally: lifted matrices, y_S by a dense solve, the Lagrange form."""
    n = window[1] + 1
    pf, pn, cl = lifted(model.full, n), lifted(model.delay_free, n), lifted(controller, n)
    y0 = y[:n]
    y_s = pn @ np.linalg.solve(np.eye(n) + cl @ pf, y0)  # eq. (10)
    return dense_ls(r, y0, y_s, window, order), y_s


def dense_ls(r, y0, y_s, window, order):
    """Eqs. (11)-(20): Q of shifted copies, window selector V, corrected eq. (20)."""
    n = y_s.size
    shift = np.eye(n, k=-1)  # lifted z^-1
    cols, col = [], y_s
    for _ in range(order + 1):  # Psi_i y_S = z^-i y_S, eq. (21)
        cols.append(col)
        col = shift @ col
    q = np.column_stack(cols)
    v = np.zeros((n, n))
    v[window[0] :, window[0] :] = np.eye(n - window[0])  # eq. (13)
    w = v @ q
    hi = np.linalg.inv(w.T @ w)
    sig = np.ones((1, order + 1))
    e0 = r[:n] - y0
    rho_ls = hi @ w.T @ v @ e0
    return (rho_ls - hi @ sig.T @ np.linalg.solve(sig @ hi @ sig.T, sig @ rho_ls)).ravel()


def sensible_dense_design(r, y, model, controller, window, order):
    """The same formula, eqs. (7)-(20), done sensibly: the lifted matrices are lower-triangular
    Toeplitz, so products are convolutions and ``(I + C P~)^{-1} y_0`` one triangular solve."""
    n = window[1] + 1
    h_pf, h_pn, h_c = model.full.impulse(n), model.delay_free.impulse(n), controller.impulse(n)
    col = np.convolve(h_c, h_pf)[:n]
    col[0] += 1.0  # first column of I + C P~
    lower = scipy.linalg.toeplitz(col, np.zeros(n))
    x = scipy.linalg.solve_triangular(lower, y[:n], lower=True, check_finite=False)
    y_s = np.convolve(h_pn, x)[:n]  # eq. (10)
    return dense_ls_sensible(r, y[:n], y_s, window, order), y_s


def dense_ls_sensible(r, y0, y_s, window, order):
    """Eqs. (11)-(20) without the lifted selector and shift matrices: shifted copies, the window rows."""
    n = y_s.size
    m_st = window[0]
    q = np.zeros((n, order + 1))
    for i in range(order + 1):
        q[i:, i] = y_s[: n - i]
    w = q[m_st:]
    hi = np.linalg.inv(w.T @ w)
    sig = np.ones((1, order + 1))
    e0 = (r[:n] - y0)[m_st:]
    rho_ls = hi @ (w.T @ e0)
    return (rho_ls - hi @ sig.T @ np.linalg.solve(sig @ hi @ sig.T, sig @ rho_ls)).ravel()


def bench_dense(model, controller, twin, sizes: list[int]) -> None:
    print(f"\n[3] Against a dense implementation of eqs. (7)-(20) (N = {N_ORDER} timed; rho compared at N = 3)")
    print(machine())
    for m in sizes:
        r, y = learning_run(m, model, controller, twin)
        window = (24, m - 1)
        t_dense, (rho_dense7, y_s_dense) = best_of(
            1, lambda r=r, y=y, w=window: dense_design(r, y, model, controller, w, N_ORDER)
        )
        _prediction_filter_cached.cache_clear()
        t0 = time.perf_counter()
        design_additive_ff(r, y, model=model, controller=controller, window=window)
        t_cold = time.perf_counter() - t0
        t_ours, d7 = best_of(
            20, lambda r=r, y=y, w=window: design_additive_ff(r, y, model=model, controller=controller, window=w)
        )
        t_sens, (rho_sens7, y_s_sens) = best_of(
            3, lambda r=r, y=y, w=window: sensible_dense_design(r, y, model, controller, w, N_ORDER)
        )
        d3 = design_additive_ff(r, y, model=model, controller=controller, window=window, order=3)
        rho_dense3 = dense_ls(r, y[:m], y_s_dense, window, 3)
        pred_dense7 = y + d7.q @ rho_dense7  # the dense rho* pushed through the same Q
        row(
            f"M = {m:>5,d}: dense [1] {fmt_t(t_dense).strip()}, design [20]",
            fmt_t(t_ours),
            f"dense/design = {t_dense / t_ours:7.0f} (first design incl. the filter: {fmt_t(t_cold).strip()}, "
            f"ratio {t_dense / t_cold:.0f})",
        )
        row(
            f"    dense done sensibly (convolutions, one triangular solve) [3] {fmt_t(t_sens).strip()}",
            "",
            f"literal/sensible = {t_dense / t_sens:.0f}; sensible/design = {t_sens / t_ours:.0f}; "
            f"its y_S vs the literal one {rel(y_s_sens, y_s_dense):.0e}, rho {rel(rho_sens7, rho_dense7):.0e}",
        )
        row(
            "    agreement",
            "",
            f"N = 3 rho: {rel(d3.rho, rho_dense3):.1e} (dense normal matrix cond {d3.condition_number_normal:.0e}); "
            f"y_S: {rel(d7.y_s, y_s_dense):.1e}; N = 7 rho: "
            f"{rel(d7.rho, rho_dense7):.1e} (normal equations, cond {d7.condition_number_normal:.1e}); "
            f"N = 7 predicted error RMS: {d7.predicted_rms * 1e6:.4f} vs "
            f"{np.sqrt(np.mean((r - pred_dense7)[24:] ** 2)) * 1e6:.4f} urad",
        )


# --------------------------------------------------------------------------- [4] batch
def bench_batch(model, controller, twin, n_runs: int) -> None:
    m_st, m_ed = 36, 136  # condition C3: target settling 36 samples, window 36..136
    print(f"\n[4] Batch: {n_runs:,d} designs, M_ed = {m_ed}, N = {N_ORDER}")
    print(machine())
    ff = deadbeat_ff(model, 2e-3, m_st, horizon=212)
    base = simulate_loop(twin, controller, u_mff=ff.u_mff, r=ff.r, engine="modal").y_mot
    rng = np.random.default_rng(0)
    gain = 1.0 + 0.02 * rng.standard_normal((n_runs, 1))  # run-to-run variation, encoder noise
    ys = ff.r + (base - ff.r) * gain + 0.1e-6 * rng.standard_normal((n_runs, ff.r.size))
    kw = dict(model=model, controller=controller, window=(m_st, m_ed))
    design_additive_ff_batch(ff.r, ys[:10], **kw)  # build the (cached) filter, warm up
    t_batch, out = best_of(3, lambda: design_additive_ff_batch(ff.r, ys, **kw))
    t_loop, singles = best_of(1, lambda: [design_additive_ff(ff.r, y, **kw) for y in ys])
    rho = np.array([d.rho for d in singles])
    cond = np.array([d.condition_number for d in singles])
    row(
        "batch API, one model and controller [3]",
        fmt_t(t_batch),
        f"{t_batch / n_runs * 1e6:6.1f} us/design, target < 1 s {'met' if t_batch < 1.0 else 'MISSED'}",
    )
    row(
        "baseline: Python loop over design_additive_ff [1]",
        fmt_t(t_loop),
        f"{t_loop / n_runs * 1e6:6.1f} us/design, loop/batch = {t_loop / t_batch:.1f} (target >= 10)",
    )
    row(
        "    agreement with the loop",
        "",
        f"rho {rel(out.rho, rho):.1e}, condition number {rel(out.condition_number, cond):.1e}",
    )
    ctrls = [controller * (0.8 + 0.02 * (i % 10)) for i in range(10)]
    per_run = [ctrls[i % 10] for i in range(n_runs)]
    design_additive_ff_batch(ff.r, ys, model=model, controller=per_run, window=(m_st, m_ed))  # build 10 filters
    t_per, _ = best_of(
        3, lambda: design_additive_ff_batch(ff.r, ys, model=model, controller=per_run, window=(m_st, m_ed))
    )
    row(
        "batch API, one controller per run (10 distinct, grouped) [3]",
        fmt_t(t_per),
        f"{t_per / n_runs * 1e6:6.1f} us/design",
    )


# --------------------------------------------------------------------------- [5] loop simulation
def _tf_pos(tf: DiscreteTF):
    c = tf.to_control()
    return c.num[0][0], c.den[0][0]


def bench_simulation(model, controller, n_samples: int, n_twin: int) -> None:
    print(f"\n[5] Simulation of the linear 2-DoF loop (linear twin, F_a active), {n_samples:,d} samples")
    print(machine())
    twin = GalvoTwin(TwinParams().linear(), dt=DT)
    fa = DiscreteTF([2e-4, -5e-4, 1e-4, 3e-4, -1e-4, 0.0, -0.5e-4, -0.5e-4], [1.0], DT)
    u = moves(n_samples, DT)
    r, rp = model.full.filter(u), model.delay_free.filter(u)

    def reference():
        cc = control.tf(*_tf_pos(controller), DT, inputs="e", outputs="uc")
        fc = control.tf(*_tf_pos(fa), DT, inputs="rp", outputs="uaff")
        sum_u = control.summing_junction(inputs=["uc", "uaff", "umff"], output="u")
        err = control.summing_junction(inputs=["r", "-y_mot"], output="e")
        sys_ = control.interconnect(
            [twin.to_control(), cc, fc, sum_u, err], inputs=["r", "rp", "umff"], outputs=["y_mot", "y_mir", "u"]
        )
        return control.forced_response(sys_, np.arange(n_samples) * DT, np.vstack([r, rp, u])).outputs

    def ours(engine):
        return lambda: simulate_loop(twin, controller, u_mff=u, r=r, r_prime=rp, fa=fa, engine=engine)

    t_ref, ref = best_of(3, reference)
    t_modal, run = best_of(7, ours("modal"))
    t_lti, run_lti = best_of(1, ours("lti"))
    diff = max(rel(run.y_mot, ref[0]), rel(run.y_mir, ref[1]), rel(run.u, ref[2]))
    diff_lti = max(rel(run_lti.y_mot, ref[0]), rel(run_lti.y_mir, ref[1]), rel(run_lti.u, ref[2]))
    row(
        "simulate_loop(engine='modal') [7]",
        fmt_t(t_modal),
        f"{n_samples / t_modal / 1e6:5.2f} M samples/s; forced_response/modal = {t_ref / t_modal:.0f} (target >= 50)",
    )
    row(
        "baseline: control.forced_response of the interconnection [3]",
        fmt_t(t_ref),
        f"max rel. difference of y_mot, y_mir, u (to their peaks): {diff:.1e}",
    )
    row(
        "reference: simulate_loop(engine='lti'), exact iteration [1]",
        fmt_t(t_lti),
        f"forced_response/lti = {t_ref / t_lti:.1f}; max rel. difference {diff_lti:.1e}",
    )
    u_t = moves(n_twin, DT)
    r_t, rp_t = model.full.filter(u_t), model.delay_free.filter(u_t)
    nonlinear = GalvoTwin(TwinParams(), dt=DT)
    t_nl, res = best_of(3, lambda: simulate_loop(nonlinear, controller, u_mff=u_t, r=r_t, r_prime=rp_t, rng=0))
    row(
        f"nonlinear twin (friction, lag, quantization, noise), {n_twin:,d} samples [3]",
        fmt_t(t_nl),
        f"{n_twin / t_nl:8.0f} samples/s ({res.friction_events} samples with friction events)",
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller sizes (a smoke test, not the figures)")
    args = parser.parse_args()
    header(args)
    model = ModalPlant().discretize(DT)
    controller = default_feedback(DT)
    twin = GalvoTwin(TwinParams().linear(), dt=DT)
    if args.quick:
        bench_scaling(model, controller, twin, [1_000, 10_000, 100_000])
        bench_dense(model, controller, twin, [1_000])
        bench_batch(model, controller, twin, 1_000)
        bench_simulation(model, controller, 20_000, 5_000)
    else:
        bench_scaling(model, controller, twin, [1_000, 10_000, 100_000, 1_000_000])
        bench_dense(model, controller, twin, [1_000, 2_000, 4_000])
        bench_batch(model, controller, twin, 10_000)
        bench_simulation(model, controller, 100_000, 25_000)


if __name__ == "__main__":
    main()
