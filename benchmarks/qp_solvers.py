"""Which QP solver for the constrained additive-FF design: DAQP, Clarabel or OSQP.

Run from the repository root::

    .venv/bin/python benchmarks/qp_solvers.py            # the figures (~2 min)
    .venv/bin/python benchmarks/qp_solvers.py --quick    # fewer repetitions (smoke run)

The problem is the one ddff solves per constrained design, built from a real learning
run (nonlinear ``GalvoTwin``, default controller, deadbeat model FF of condition C1, C2
or C3, 2,125 samples) with ddff's own functions::

    minimise 0.5 |v|^2   subject to   lo <= A v <= hi,   v in R^7

``v = R (theta - theta_LS) / sqrt(J_LS)``: ``R`` is the R factor of the window's
least-squares matrix ``[Q_mot Z; Q_mir Z]`` (FIR basis, N = 7, ``Z`` the null space of
``sum(rho) = 0``), so ``v = 0`` is the plain least-squares design and
``|v|^2 = J / J_LS - 1`` is the relative increase of the window cost. Rows of ``A``
(each scaled to unit norm, bounds with it):

* command ``|u_hat_t| <= u_max`` for every sample of the record (2,125 rows),
  ``u_hat = u_0 + Q_u rho`` with ``Q_u`` the basis applied to the prediction-filtered
  ``u`` (the same filter as ``y_S``);
* slew ``|u_hat_t - u_hat_{t-1}| <= s`` (2,124 rows);
* settling ``|Y_r - y_hat_t| <= band`` over the window, motor and mirror (2 x 101 rows).

Each case is solved by each solver at its default settings and at tight settings, the
calls interleaved in a random order, best of k wall times (from the dense arrays to the solution; for
the sparse solvers the CSC conversion is included, since ddff holds dense arrays).
Accuracy is against a reference that does not trust any solver's tolerance: the active
set of tight DAQP, solved again in 40-digit arithmetic (minimum-norm point of the active
rows) and certified (primal feasible to 1e-13 on every row, multiplier signs right), then
compared with tight Clarabel. Infeasibility is certified independently by HiGHS
(``scipy.optimize.linprog``). Then import time (fresh interpreters) and installed size
and dependencies (package metadata, what ``pip show`` prints).

BLAS threads are pinned to one, as in ``run.py``. Not a test: it prints, it does not
assert.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "RAYON_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import importlib.metadata as md  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import re  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from dataclasses import dataclass  # noqa: E402

import clarabel  # noqa: E402
import daqp  # noqa: E402
import mpmath  # noqa: E402
import numpy as np  # noqa: E402
import osqp  # noqa: E402
import scipy  # noqa: E402
import scipy.sparse as sp  # noqa: E402
from scipy.optimize import linprog  # noqa: E402

import ddff  # noqa: E402
from ddff._lstsq import reflector  # noqa: E402
from ddff.additive import apply_prediction_filter, prediction_filter  # noqa: E402
from ddff.basis import fir_basis  # noqa: E402

DT = 20e-6
N_ORDER = 7
BAND = 0.9 * 13.2e-6  # settling rows: 90 % of the +-13.2 urad specification band
TAIL = 2000  # samples recorded after M_ed
BUDGET = 2.0  # s of solves per configuration and case, beyond 3 runs


# --------------------------------------------------------------------------- problem
@dataclass
class Problem:
    """Rows of ``A`` (unnormalised) and the affine data their bounds are built from."""

    name: str
    rows: np.ndarray  # (m, 7): G M_v, G the constraint rows in rho
    offset: np.ndarray  # (m,): the constrained quantity at v = 0 (the LS design)
    kind: np.ndarray  # (m,): 0 command, 1 slew, 2 settling
    u_mff_peak: float
    ls_peaks: tuple[float, float, float]  # |u_hat|, |slew|, |window error| of the LS design
    cost_ls: float

    def bounds(self, u_max: float, slew: float, band: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unit-norm rows and their bounds ``(A, lo, hi)`` for these limits."""
        lim = np.array([u_max, slew, band])[self.kind]
        norms = np.linalg.norm(self.rows, axis=1)
        if np.any(norms == 0.0):
            raise RuntimeError("a constraint row is zero")
        a = self.rows / norms[:, None]
        return a, (-lim - self.offset) / norms, (lim - self.offset) / norms


def build_problem(name: str) -> Problem:
    """The constrained design of condition ``name`` from one learning run of the twin."""
    model = ddff.ModalPlant().discretize(DT)
    ctrl = ddff.default_feedback(DT)
    cond = ddff.CONDITIONS[name]
    ff = cond.design_ff(model, horizon=cond.window[1] + 1 + TAIL)
    run = ddff.simulate_loop(ddff.GalvoTwin(dt=DT), ctrl, u_mff=ff.u_mff, r=ff.r, r_prime=ff.r_prime, rng=0)
    filt = prediction_filter(model, ctrl, None)
    sig = apply_prediction_filter(filt, np.vstack([run.y_mot, run.y_mir, run.u]), run.y_mot.size - 1)
    psi = fir_basis(N_ORDER)
    q_mot, q_mir, q_u = (psi.apply_rows(s, 0) for s in sig)
    z = reflector(psi.dc_gains())[0][:, :N_ORDER]
    m_st, m_ed = cond.window
    win = slice(m_st, m_ed + 1)
    e_mot, e_mir = cond.stroke_rad - run.y_mot, cond.stroke_rad - run.y_mir
    a_ls = np.vstack([q_mot[win] @ z, q_mir[win] @ z])
    b = np.r_[e_mot[win], e_mir[win]]
    qf, r = np.linalg.qr(a_ls)
    theta_ls = np.linalg.solve(r, qf.T @ b)
    sigma = float(np.linalg.norm(b - a_ls @ theta_ls))  # sqrt(J_LS)
    rho_ls = z @ theta_ls
    m_v = sigma * z @ np.linalg.inv(r)  # rho = rho_LS + m_v v
    d_u = np.diff(q_u, axis=0)
    g = np.vstack([q_u, d_u, -q_mot[win], -q_mir[win]])  # rows in rho
    g0 = np.r_[run.u, np.diff(run.u), e_mot[win], e_mir[win]]  # quantity at rho = 0
    kind = np.r_[np.zeros(len(q_u)), np.ones(len(d_u)), np.full(2 * (m_ed + 1 - m_st), 2)].astype(int)
    offset = g0 + g @ rho_ls
    peaks = tuple(float(np.max(np.abs(offset[kind == k]))) for k in range(3))
    return Problem(name, g @ m_v, offset, kind, float(np.max(np.abs(ff.u_mff))), peaks, sigma**2)


# --------------------------------------------------------------------------- solvers
@dataclass
class Result:
    status: str
    solved: bool
    infeasible: bool
    v: np.ndarray | None
    lam: np.ndarray | None  # convention v + A^T lam = 0, lam > 0 at an upper bound
    iters: int
    internal: float  # the solver's own solve time, s


def run_daqp(a: np.ndarray, lo: np.ndarray, hi: np.ndarray, tight: bool) -> Result:
    k = a.shape[1]
    kw = {"primal_tol": 1e-12, "dual_tol": 1e-14} if tight else {}
    x, _, flag, info = daqp.solve(np.eye(k), np.zeros(k), a, hi, lo, np.zeros(a.shape[0], dtype=np.intc), **kw)
    ok = flag == 1
    lam = np.asarray(info["lam"]) if ok else None
    return Result(
        f"exitflag {flag}",
        ok,
        flag == -1,
        np.asarray(x) if ok else None,
        lam,
        int(info["iterations"]),
        float(info["solve_time"]),
    )


def run_clarabel(a: np.ndarray, lo: np.ndarray, hi: np.ndarray, tight: bool) -> Result:
    m, k = a.shape
    s = clarabel.DefaultSettings()
    s.verbose = False
    if tight:
        # 1e-11 ends in InsufficientProgress on 3 of the 5 feasible cases
        s.tol_gap_abs = s.tol_gap_rel = s.tol_feas = 1e-10
        s.tol_ktratio = 1e-8
    p = sp.identity(k, format="csc")
    a_st = sp.csc_matrix(np.vstack([a, -a]))
    sol = clarabel.DefaultSolver(p, np.zeros(k), a_st, np.r_[hi, -lo], [clarabel.NonnegativeConeT(2 * m)], s).solve()
    status = str(sol.status)
    ok = status == "Solved"
    z = np.asarray(sol.z)
    return Result(
        status,
        ok,
        status == "PrimalInfeasible",
        np.asarray(sol.x) if ok else None,
        z[:m] - z[m:] if ok else None,
        int(sol.iterations),
        float(sol.solve_time),
    )


def run_osqp(a: np.ndarray, lo: np.ndarray, hi: np.ndarray, tight: bool) -> Result:
    k = a.shape[1]
    kw = {"eps_abs": 1e-10, "eps_rel": 1e-10, "polishing": True, "max_iter": 100_000} if tight else {}
    prob = osqp.OSQP()
    prob.setup(P=sp.identity(k, format="csc"), q=np.zeros(k), A=sp.csc_matrix(a), l=lo, u=hi, verbose=False, **kw)
    res = prob.solve()
    status = res.info.status
    ok = status == "solved"
    return Result(
        status,
        ok,
        status == "primal infeasible",
        np.array(res.x) if ok else None,
        np.array(res.y) if ok else None,
        int(res.info.iter),
        float(res.info.run_time),
    )


SOLVERS: dict[str, Callable[..., Result]] = {"daqp": run_daqp, "clarabel": run_clarabel, "osqp": run_osqp}


# --------------------------------------------------------------------------- checks
def kkt(a: np.ndarray, lo: np.ndarray, hi: np.ndarray, v: np.ndarray, lam: np.ndarray) -> tuple[float, float, float]:
    """Max violation of stationarity, complementarity (with the multiplier's sign), feasibility."""
    av = a @ v
    stat = float(np.max(np.abs(v + a.T @ lam)))
    up, dn = np.maximum(lam, 0.0), np.maximum(-lam, 0.0)
    compl = float(np.max(up * np.abs(hi - av) + dn * np.abs(av - lo)))
    feas = float(max(np.max(av - hi), np.max(lo - av), 0.0))
    return stat, compl, feas


def reference(a: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """``(v, lam, active rows, certified)``: the active set of tight DAQP re-solved in 40 digits.

    Certified: feasible on every row to 1e-13 and every multiplier of the right sign
    (stationarity holds by construction), i.e. the KKT conditions hold.
    """
    res = run_daqp(a, lo, hi, tight=True)
    if not res.solved:
        raise RuntimeError(f"reference: daqp {res.status}")
    act = np.flatnonzero(res.lam != 0.0)
    v, lam = np.zeros(a.shape[1]), np.zeros(a.shape[0])
    if act.size:
        with mpmath.workdps(40):
            aw = mpmath.matrix(a[act].tolist())
            bw = mpmath.matrix([hi[i] if res.lam[i] > 0 else lo[i] for i in act])
            y = mpmath.lu_solve(aw * aw.T, bw)  # lam_W = -y, v = A_W^T y
            vm = aw.T * y
            v = np.array([float(t) for t in vm])
            lam[act] = [-float(t) for t in y]
    av = a @ v
    feas = float(max(np.max(av - hi), np.max(lo - av), 0.0))
    signs = bool(np.all(lam[act] * res.lam[act] > 0))  # lam > 0 exactly where the upper bound was taken
    return v, lam, act, feas <= 1e-13 and signs


def infeasible_by_highs(a: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> str:
    r = linprog(np.zeros(a.shape[1]), A_ub=np.vstack([a, -a]), b_ub=np.r_[hi, -lo], bounds=(None, None), method="highs")
    return {0: "feasible", 2: "infeasible"}.get(r.status, f"status {r.status}")


def min_peak(p: Problem, slew: float, band: float) -> float:
    """Smallest achievable max |u_hat| under the slew and settling rows (HiGHS LP in v, t)."""
    cmd = p.kind == 0
    a, lo, hi = p.bounds(1.0, slew, band)
    rows_c = p.rows[cmd]
    k = a.shape[1]
    # -t <= offset + rows v <= t on the command rows; the other rows with their bounds
    a_ub = np.vstack(
        [
            np.c_[rows_c, -np.ones(cmd.sum())],
            np.c_[-rows_c, -np.ones(cmd.sum())],
            np.c_[a[~cmd], np.zeros((~cmd).sum())],
            np.c_[-a[~cmd], np.zeros((~cmd).sum())],
        ]
    )
    b_ub = np.r_[-p.offset[cmd], p.offset[cmd], hi[~cmd], -lo[~cmd]]
    r = linprog(np.r_[np.zeros(k), 1.0], A_ub=a_ub, b_ub=b_ub, bounds=(None, None), method="highs")
    return float(r.x[-1]) if r.status == 0 else math.nan


# --------------------------------------------------------------------------- packaging
def _dist_name(req: str) -> str | None:
    if "extra ==" in req:
        return None
    return re.split(r"[\s;<>=!~\[(]", req, maxsplit=1)[0].lower().replace("_", "-")


def closure(name: str) -> set[str]:
    """The package and everything it requires (installed distributions, no extras)."""
    seen, todo = set(), [name.lower()]
    while todo:
        n = todo.pop()
        if n in seen:
            continue
        seen.add(n)
        try:
            todo.extend(d for d in (_dist_name(r) for r in md.requires(n) or []) if d)
        except md.PackageNotFoundError:
            pass
    return seen


def installed_size(name: str) -> int:
    total = 0
    for f in md.distribution(name).files or []:
        path = f.locate()
        if os.path.isfile(path):
            total += os.path.getsize(path)
    return total


def import_time(module: str, pre: str, n: int) -> float:
    """Best of n fresh interpreters: time of ``import module`` after ``pre``."""
    code = f"{pre}\nimport time\nt0 = time.perf_counter()\nimport {module}\nprint(time.perf_counter() - t0)"
    return min(
        float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)
        for _ in range(n)
    )


# --------------------------------------------------------------------------- main
class SilentStdout:
    """Redirect file descriptor 1 (OSQP's C code prints "Polishing not needed ...")."""

    def __enter__(self) -> None:
        sys.stdout.flush()
        self.saved = os.dup(1)
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.close(null)

    def __exit__(self, *exc: object) -> None:
        os.dup2(self.saved, 1)
        os.close(self.saved)


KINDS = ("command", "slew", "settling")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions (not the figures)")
    args = ap.parse_args()
    k_rep = 3 if args.quick else 30
    n_imp = 2 if args.quick else 7

    print(
        f"ddff QP-solver benchmark: daqp {md.version('daqp')}, clarabel {md.version('clarabel')}, "
        f"osqp {md.version('osqp')}; numpy {np.__version__}, scipy {scipy.__version__}, "
        f"Python {platform.python_version()}; best of {k_rep}"
    )

    probs = {n: build_problem(n) for n in ("C1", "C2", "C3")}
    print("\n[1] Problems (one learning run of the nonlinear twin each; v in R^7)")
    for p in probs.values():
        u, s, e = p.ls_peaks
        print(
            f"  {p.name}: {p.rows.shape[0]} rows; model FF peak {p.u_mff_peak:.2f} V; LS design: "
            f"peak |u| {u:.2f} V, peak slew {s:.2f} V/sample, peak window error {e * 1e6:.2f} urad, "
            f"sqrt(J_LS) {math.sqrt(p.cost_ls):.1e} rad"
        )
    c3 = probs["C3"]
    u3, s3, e3 = c3.ls_peaks

    def free_slew(p: Problem) -> float:
        return 1.25 * p.ls_peaks[1]

    cases = [  # (label, problem, (u_max, slew, band), feasible)
        ("C3 nothing active", c3, (1.25 * u3, free_slew(c3), max(BAND, 1.25 * e3)), True),
        ("C3 u_max 12 V", c3, (12.0, free_slew(c3), BAND), True),
        ("C3 u_max 12 V, slew 5 V", c3, (12.0, 5.0, BAND), True),
        ("C2 u_max 12 V", probs["C2"], (12.0, free_slew(probs["C2"]), BAND), True),
        ("C1 u_max 11 V", probs["C1"], (11.0, free_slew(probs["C1"]), BAND), True),
        ("C3 u_max 10 V", c3, (10.0, free_slew(c3), BAND), False),
        ("C3 u_max 12 V, slew 4 V", c3, (12.0, 4.0, BAND), False),
    ]
    print(
        f"  C3: smallest achievable peak |u| (HiGHS LP; settling rows {BAND * 1e6:.2f} urad, slew "
        f"{free_slew(c3):.1f} V/sample): {min_peak(c3, free_slew(c3), BAND):.2f} V"
    )

    configs = [(s, t) for s in SOLVERS for t in (False, True)]
    rng = np.random.default_rng(0)
    names = {c: c[0] + (" tight" if c[1] else "") for c in configs}
    keys = ("t", "it", "err", "kkt", "free", "inf", "tinf", "fail")
    summary: dict[tuple[str, bool], dict[str, list]] = {c: {key: [] for key in keys} for c in configs}
    print("\n[2] Solves. time: wall, dense arrays -> solution, best of k (calls interleaved in a random order;")
    print(f"    [n]: only n runs, a configuration stops repeating after {BUDGET:.0f} s); internal: the solver's own")
    print("    timer, best of the same runs; err = |v - v_ref| / max(1, |v_ref|); KKT: max violation of")
    print("    stationarity |v + A^T lam|, complementarity |lam_i| * slack_i, primal feasibility (unit-norm rows)")
    hdr = (
        f"  {'solver':<16}{'status':<27}{'iters':>7}{'time':>16}{'internal':>12}{'err v':>10}"
        f"{'stat':>9}{'compl':>9}{'feas':>9}"
    )
    for label, p, lims, feasible in cases:
        a, lo, hi = p.bounds(*lims)
        print(
            f"\n  -- {label}: u_max {lims[0]:.2f} V, slew {lims[1]:.2f} V/sample, band {lims[2] * 1e6:.2f} urad; "
            f"A {a.shape[0]} x {a.shape[1]}; HiGHS: {infeasible_by_highs(a, lo, hi)}"
        )
        v_ref = None
        if feasible:
            v_ref, lam_ref, act, certified = reference(a, lo, hi)
            cl = run_clarabel(a, lo, hi, tight=True)
            cross = np.linalg.norm(cl.v - v_ref) / max(1.0, np.linalg.norm(v_ref)) if cl.solved else math.nan
            counts = np.bincount(p.kind[act], minlength=3)
            kinds = ", ".join(f"{n} {k}" for k, n in zip(KINDS, counts, strict=True) if n)
            cert = "certified" if certified else "** NOT CERTIFIED **"
            print(
                f"     reference: {act.size} active ({kinds or 'none'}), {cert} "
                f"(KKT {max(kkt(a, lo, hi, v_ref, lam_ref)):.0e}); |v_ref| = {np.linalg.norm(v_ref):.4f}, "
                f"J/J_LS = {1 + np.linalg.norm(v_ref) ** 2:.4f}; tight clarabel: {cross:.1e} from it"
            )
        best = {c: math.inf for c in configs}
        internal = {c: math.inf for c in configs}
        spent = {c: 0.0 for c in configs}
        reps = {c: 0 for c in configs}
        last: dict[tuple[str, bool], Result] = {}
        with SilentStdout():
            for _ in range(k_rep):
                for j in rng.permutation(len(configs)):
                    c = configs[j]
                    if reps[c] >= 3 and spent[c] > BUDGET:
                        continue
                    t0 = time.perf_counter()
                    last[c] = SOLVERS[c[0]](a, lo, hi, c[1])
                    dt = time.perf_counter() - t0
                    best[c], spent[c], reps[c] = min(best[c], dt), spent[c] + dt, reps[c] + 1
                    internal[c] = min(internal[c], last[c].internal)
        print(hdr)
        for c in configs:
            r, sm = last[c], summary[c]
            t_str = f"{best[c] * 1e3:.3f}ms" + ("" if reps[c] == k_rep else f"[{reps[c]}]")
            line = f"  {names[c]:<16}{r.status:<27}{r.iters:>7}{t_str:>16}{internal[c] * 1e3:>10.3f}ms"
            if not feasible:
                sm["inf"].append(r.infeasible)
                sm["tinf"].append(best[c])
                line += "   infeasibility detected" if r.infeasible else "   infeasibility NOT detected"
            elif not r.solved:
                sm["fail"].append(label)
                line += "   FAILED"
            else:
                err = np.linalg.norm(r.v - v_ref) / max(1.0, np.linalg.norm(v_ref))
                viol = kkt(a, lo, hi, r.v, r.lam)
                if np.linalg.norm(v_ref) == 0.0:
                    sm["free"].append(float(np.max(np.abs(r.v))))
                else:
                    sm["t"].append(best[c])
                    sm["it"].append(r.iters)
                    sm["err"].append(err)
                    sm["kkt"].append(max(viol))
                line += f"{err:>10.1e}" + "".join(f"{x:>9.0e}" for x in viol)
            print(line)

    n_feas = sum(1 for c in cases if c[3])
    n_inf = len(cases) - n_feas
    print(f"\n[3] Summary. solved: of the {n_feas} feasible cases; time, iters: min-max over the {n_feas - 1} with")
    print("    active constraints (per-case best); err, KKT: worst over those solved; free: max |v_i| when")
    print(f"    nothing is active (must be 0); infeasible: detected of {n_inf}, and the time to say so")
    print(f"  {'solver':<16}{'solved':>7}{'time':>18}{'iters':>11}{'err v':>10}{'KKT':>8}{'free':>8}{'infeasible':>26}")
    for c in configs:
        sm = summary[c]
        solved = f"{n_feas - len(sm['fail'])}/{n_feas}"
        t = f"{min(sm['t']) * 1e3:.2f}-{max(sm['t']) * 1e3:.2f} ms" if sm["t"] else "-"
        it = f"{min(sm['it'])}-{max(sm['it'])}" if sm["it"] else "-"
        err = f"{max(sm['err']):.1e}" if sm["err"] else "-"
        kk = f"{max(sm['kkt']):.0e}" if sm["kkt"] else "-"
        free = f"{max(sm['free']):.0e}" if sm["free"] else "failed"
        inf = f"{sum(sm['inf'])}/{n_inf} in {min(sm['tinf']) * 1e3:.2f}-{max(sm['tinf']) * 1e3:.2f} ms"
        print(f"  {names[c]:<16}{solved:>7}{t:>18}{it:>11}{err:>10}{kk:>8}{free:>8}{inf:>26}")
        if sm["fail"]:
            print(f"  {'':<16}  failed: {'; '.join(sm['fail'])}")

    print(f"\n[4] Import time (fresh interpreter, best of {n_imp}) and installed size (package metadata, as pip show)")
    base = closure("ddff")
    print(f"  {'package':<10}{'alone':>10}{'after ddff':>12}{'size':>10}  requires (new: not already needed by ddff)")
    for mod in SOLVERS:
        t_alone = import_time(mod, "", n_imp)
        t_after = import_time(mod, "import ddff", n_imp)
        deps = sorted(closure(mod) - {mod})
        extra = [d for d in deps if d not in base]
        size = installed_size(mod)
        extra_size = sum(installed_size(d) for d in extra)
        req = ", ".join(deps) or "nothing"
        add = f"; new: {', '.join(extra)} (+{extra_size / 1e6:.1f} MB)" if extra else ""
        print(f"  {mod:<10}{t_alone * 1e3:>8.1f}ms{t_after * 1e3:>10.1f}ms{size / 1e6:>8.2f}MB  {req}{add}")
    print(
        f"  license: daqp {md.metadata('daqp')['License']}, clarabel {md.metadata('clarabel')['License']}, "
        f"osqp {md.metadata('osqp').get('License') or md.metadata('osqp').get('License-Expression') or '?'}"
    )


if __name__ == "__main__":
    main()
