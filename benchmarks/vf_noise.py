"""Benchmark: poles lost by ddff's vector fitting and by scikit-rf's under 1 % complex noise.

Run from the repository root (scikit-rf is a benchmark-only dependency, not in
``pyproject.toml``; ``.venv/bin/pip install scikit-rf`` first)::

    .venv/bin/python benchmarks/vf_noise.py            # 20 seeds, every variant (~100 s)
    .venv/bin/python benchmarks/vf_noise.py --seeds 3  # a smoke run

The acceptance item: *with 1 % complex noise at 1,000 points, no more poles lost than
scikit-rf on the same data (report both, 20 seeds)*.

**Data.** The Gustavsen & Semlyen (1999) test function of
``tests/data/gustavsen1999_vf_test.json``: ``H(s) = sum_i r_i/(s - p_i) + d + e s``,
18 poles (2 real, 8 complex pairs), ``d = 0.2``, ``e = 2e-5 s``, ``s = j 2 pi f``, on
1,000 points from 1 Hz to 100 kHz, linearly spaced (``lin``; also logarithmically,
``log``). Noise, seeds 0..19, ``rng = numpy.random.default_rng(seed)``,
``n1 = rng.standard_normal(K)``, then ``n2 = rng.standard_normal(K)``:

* ``rel`` (the item's definition): ``H_noisy = H + 0.01 |H| (n1 + j n2) / sqrt(2)``, i.e.
  complex Gaussian noise of RMS 1 % of ``|H|`` at every point;
* ``abs`` (the alternative): ``H_noisy = H + 0.01 rms(|H|) (n1 + j n2) / sqrt(2)``, the
  same absolute level at every point (1 % of the RMS of ``|H|`` over the grid), so the
  anti-resonances are buried and the peaks see less than 1 %.

The same noisy samples go to every fitter.

**Fitters.** All start from the same 9 complex pairs ``-b/100 +- j b``,
``b = linspace(2 pi f_1, 2 pi f_K, 9)`` (the standard start; scikit-rf's
``init_pole_spacing='lin'`` builds exactly these) and fit a constant and a proportional
term:

* ``ddff w=1``: ``ddff.vector_fit(f, h, poles=start, rigid_body=False, direct=True,
  proportional=True, weights=np.ones(K))`` with its default ``n_iter=30``;
* ``ddff w=1 n_iter=100``: the same with ``n_iter=100`` (scikit-rf's default cap);
* ``ddff w=1/abs(H)``: ``weights=None``, ddff's default relative weights ``1/|H_noisy|``;
* ``skrf``: ``skrf.vectorFitting.VectorFitting(Network(s=h))``, ``vector_fit(
  n_poles_real=0, n_poles_cmplx=9, init_pole_spacing='lin', fit_constant=True,
  fit_proportional=True)`` at its defaults (``max_iterations = 100``, ``max_tol = 1e-6``
  on the relative change of the largest singular value, uniform weights over frequency,
  ``enforce_dc`` inert since the grid has no 0 Hz point). scikit-rf fits whatever is in
  ``network.s``; its ``vf.poles`` are in rad/s (it normalises ``f`` by its mean during
  the iterations and multiplies back), one per pair with ``Im >= 0``, like ddff's.

**Poles lost.** The 10 true poles with ``Im >= 0`` (2 real + 8 complex) are matched one
to one to the fitted poles with ``Im >= 0`` by the assignment of minimum total relative
distance (``scipy.optimize.linear_sum_assignment`` on ``|p_fit - p_true| / |p_true|``);
a true pole is *found* when its matched fitted pole lies within 1 % relative distance
(also counted at 10 %); a true pole left unmatched (fewer fitted poles than 10) is not
found. ``lost = 10 - found``. Because the distance is relative to ``|p_true|``, one
far-off fitted pole (a real pole at -200 kHz, say) is cheapest to pair with a
high-frequency true pole, and the assignment can then shift every pole above it by one:
the fit of seed 19 (lin/rel) has 8 true poles within 1 % of a fitted one but counts 8
lost. The column *gated* counts the same at 1 % with the distances above 1 % set to a
constant 1e3 before the assignment (the most poles within 1 %, then the least total
distance), which no outlier can shift.

**Output.** Block [1]: per variant and fitter, every seed's lost count at 1 % (at 10 %)
[gated, when different], the iterations used, the fitters' RuntimeWarnings and which true
poles were lost in how many seeds. Block [2]: the table (sums over the seeds, the median
relative error of the poles found at 1 %, the median wall time of one fit, the call only,
data and Network built before, the median iteration count), then per seed whether each
ddff fit lost more or fewer poles than scikit-rf's. Block [3], for lin/rel, lin/abs and
log/rel: the poles lost (and gated) after 10, 20, .., 100 iterations of ddff
(``weights=1``) and of scikit-rf with the early stop disabled
(each restarted from its own previous poles every 10 iterations: a relocation step
depends on the current poles only), with the mean misfit ``rms(H_fit - H_noisy) /
rms(H_noisy - H)``, and the count at each seed's lowest-misfit checkpoint.

BLAS threads are pinned to one (``OPENBLAS_NUM_THREADS=1`` etc., unless already set).
Warnings of the fitters (iteration caps) are counted, not raised. Not a test: it prints.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import logging  # noqa: E402
import pathlib  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections import Counter  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402
from scipy.optimize import linear_sum_assignment  # noqa: E402

import ddff  # noqa: E402

K = 1000
N_PAIRS = 9
DATA = pathlib.Path(__file__).resolve().parents[1] / "tests" / "data" / "gustavsen1999_vf_test.json"


def _truth() -> tuple[np.ndarray, np.ndarray, float, float]:
    spec = json.loads(DATA.read_text())
    p = 2 * np.pi * np.array([complex(*x) for x in spec["poles_over_2pi"]])
    r = 2 * np.pi * np.array([complex(*x) for x in spec["residues_over_2pi"]])
    return p, r, float(spec["d"]), float(spec["e"])


P, R, D, E = _truth()
TRUE = np.sort_complex(P[P.imag >= 0])  # 10 poles: 2 real, 8 with Im > 0
assert TRUE.size == 10


def _h(f: np.ndarray) -> np.ndarray:
    s = 2j * np.pi * f
    return (R[None, :] / (s[:, None] - P[None, :])).sum(axis=1) + D + E * s


def _grid(spacing: str) -> np.ndarray:
    return np.linspace(1.0, 1e5, K) if spacing == "lin" else np.geomspace(1.0, 1e5, K)


def _noisy(h: np.ndarray, kind: str, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    n1 = rng.standard_normal(h.size)
    n2 = rng.standard_normal(h.size)
    scale = 0.01 * np.abs(h) if kind == "rel" else 0.01 * np.sqrt(np.mean(np.abs(h) ** 2))
    return h + scale * (n1 + 1j * n2) / np.sqrt(2)


def _start(f: np.ndarray) -> np.ndarray:
    b = np.linspace(2 * np.pi * f[0], 2 * np.pi * f[-1], N_PAIRS)
    return -b / 100 + 1j * b


def _score(fitted: np.ndarray) -> dict:
    """Found/lost counts of one fit against the 10 true poles (see the module doc).

    ``found``/``found10``: the brief's assignment (minimum total relative distance), found
    within 1 %/10 %; ``err``: the relative errors of the poles found at 1 %; ``lost``: the
    indices of the true poles lost at 1 %; ``gated``: found at 1 % by the gated assignment
    (distances above 1 % cost a constant 1e3: the most poles within 1 %, then the least
    total distance), which a far-off outlier cannot shift.
    """
    q = np.asarray(fitted, dtype=complex)
    q = q[q.imag >= 0]
    cost = np.abs(q[None, :] - TRUE[:, None]) / np.abs(TRUE)[:, None]
    rows, cols = linear_sum_assignment(cost)
    err = np.full(TRUE.size, np.inf)
    err[rows] = cost[rows, cols]
    ok = err <= 0.01
    gate = np.where(cost <= 0.01, cost, 1e3)
    g_rows, g_cols = linear_sum_assignment(gate)
    return {
        "found": int(ok.sum()),
        "found10": int((err <= 0.1).sum()),
        "err": [float(x) for x in err[ok]],
        "lost": [int(i) for i in np.flatnonzero(~ok)],
        "gated": int((gate[g_rows, g_cols] <= 0.01).sum()),
    }


def _fit_ddff(f: np.ndarray, h: np.ndarray, weights: str, n_iter: int) -> tuple[np.ndarray, int, float]:
    w = np.ones(f.size) if weights == "1" else None
    t0 = time.perf_counter()
    fit = ddff.vector_fit(
        f, h, poles=_start(f), rigid_body=False, direct=True, proportional=True, weights=w, n_iter=n_iter
    )
    return fit.poles, fit.iterations, time.perf_counter() - t0


def _fit_skrf(f: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, int, float]:
    import skrf

    nw = skrf.Network(frequency=skrf.Frequency.from_f(f, unit="hz"), s=h.reshape(-1, 1, 1))
    vf = skrf.vectorFitting.VectorFitting(nw)
    t0 = time.perf_counter()
    vf.vector_fit(
        n_poles_real=0, n_poles_cmplx=N_PAIRS, init_pole_spacing="lin", fit_constant=True, fit_proportional=True
    )
    return np.asarray(vf.poles), len(vf.d_res_history), time.perf_counter() - t0


FITTERS = {
    "ddff w=1": lambda f, h: _fit_ddff(f, h, "1", 30),
    "ddff w=1 n_iter=100": lambda f, h: _fit_ddff(f, h, "1", 100),
    "ddff w=1/abs(H)": lambda f, h: _fit_ddff(f, h, "rel", 30),
    "skrf": _fit_skrf,
}


def _label(i: int) -> str:
    p = TRUE[i] / (2 * np.pi)
    return f"{p.real:.0f}{p.imag:+.0f}j"


def _misfit(model: np.ndarray, h: np.ndarray, h0: np.ndarray) -> float:
    """RMS misfit to the noisy data over the RMS of the noise added (1: fits to the noise level)."""
    return float(np.sqrt(np.mean(np.abs(model - h) ** 2) / np.mean(np.abs(h - h0) ** 2)))


def _trajectory(f: np.ndarray, h: np.ndarray, h0: np.ndarray, tool: str, chunks: int) -> list[tuple[int, dict, float]]:
    """(iterations so far, score, misfit) every 10 iterations, never stopping early.

    Each chunk restarts the fitter from the previous chunk's poles (ddff: ``poles=``,
    ``tol = tol_rms = 1e-300``; scikit-rf: ``init_pole_spacing='custom'``, ``max_tol = 0``).
    A relocation step depends on the current poles only, so this is the plain iteration
    up to the rounding of the unit conversions.
    """
    out, done = [], 0
    if tool == "skrf":
        import skrf

        nw = skrf.Network(frequency=skrf.Frequency.from_f(f, unit="hz"), s=h.reshape(-1, 1, 1))
        vf = skrf.vectorFitting.VectorFitting(nw)
        vf.max_iterations, vf.max_tol = 10, 0.0
        for c in range(chunks):
            vf.vector_fit(
                n_poles_real=0,
                n_poles_cmplx=N_PAIRS,
                init_pole_spacing="lin" if c == 0 else "custom",
                fit_constant=True,
                fit_proportional=True,
            )
            done += len(vf.d_res_history)
            out.append((done, _score(vf.poles), _misfit(vf.get_model_response(0, 0, freqs=f), h, h0)))
        return out
    poles, w = _start(f), (np.ones(f.size) if tool == "ddff w=1" else None)
    for _ in range(chunks):
        fit = ddff.vector_fit(
            f,
            h,
            poles=poles,
            rigid_body=False,
            direct=True,
            proportional=True,
            weights=w,
            n_iter=10,
            tol=1e-300,
            tol_rms=1e-300,
        )
        poles, done = fit.poles, done + fit.iterations
        out.append((done, _score(poles), _misfit(fit.evaluate(f), h, h0)))
    return out


def _table(rows: list[tuple]) -> None:
    head = (
        "variant",
        "tool",
        "lost 1 %",
        "lost 10 %",
        "lost 1 % gated",
        "seeds >= 1 lost",
        "median rel. err (found)",
        "median t/fit",
        "median iterations",
    )
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join(" --- " if i < 2 else " ---: " for i in range(len(head))) + "|")
    for v, name, lost, lost10, gated, bad, err, t, it in rows:
        print(f"| {v} | {name} | {lost} | {lost10} | {gated} | {bad} | {err:.1e} | {t * 1e3:.0f} ms | {it:g} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--no-trajectory", action="store_true", help="skip block [3]")
    args = ap.parse_args()
    import skrf

    logging.getLogger("skrf").setLevel(logging.WARNING)
    print(f"machine: {platform.machine()}, {os.cpu_count()} CPUs, {platform.platform()}; one BLAS thread")
    print(
        f"python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
        f"scikit-rf {skrf.__version__}, ddff {ddff.__version__}"
    )
    print(f"true poles with Im >= 0, /(2 pi) in Hz: {', '.join(_label(i) for i in range(TRUE.size))}")
    print(
        f"{K} points 1 Hz-100 kHz; seeds 0..{args.seeds - 1}; lost = 10 - found, found = matched "
        "(min. total relative distance) within 1 %"
    )
    rows: list[tuple] = []
    diffs: list[str] = []
    print("\n[1] Per seed: poles lost at 1 % (at 10 %) [gated, if different]; iterations used")
    for spacing in ("lin", "log"):
        f = _grid(spacing)
        h0 = _h(f)
        for kind in ("rel", "abs"):
            variant = f"{spacing}/{kind}"
            keys = ("lost", "lost10", "gated", "err", "t", "it")
            stats = {name: {**{k: [] for k in keys}, "which": Counter(), "warn": 0} for name in FITTERS}
            for seed in range(args.seeds):
                h = _noisy(h0, kind, seed)
                for name, fitter in FITTERS.items():
                    with warnings.catch_warnings(record=True) as caught:
                        warnings.simplefilter("always")
                        poles, its, dt = fitter(f, h)
                    sc = _score(poles)
                    st = stats[name]
                    st["lost"].append(10 - sc["found"])
                    st["lost10"].append(10 - sc["found10"])
                    st["gated"].append(10 - sc["gated"])
                    st["err"].extend(sc["err"])
                    st["t"].append(dt)
                    st["it"].append(its)
                    st["which"].update(sc["lost"])
                    st["warn"] += sum(issubclass(w.category, RuntimeWarning) for w in caught)
            print(f"[{variant}]")
            for name, st in stats.items():
                per = " ".join(
                    f"{a}({b})" + (f"[{g}]" if g != a else "")
                    for a, b, g in zip(st["lost"], st["lost10"], st["gated"], strict=True)
                )
                print(f"  {name:19s} lost: {per}")
                print(f"  {'':19s} iterations: {' '.join(str(i) for i in st['it'])}; RuntimeWarnings {st['warn']}")
                which = ", ".join(f"{_label(i)} x{c}" for i, c in sorted(st["which"].items()))
                print(f"  {'':19s} true poles lost at 1 % (seeds): {which or 'none'}")
                rows.append(
                    (
                        variant,
                        name,
                        sum(st["lost"]),
                        sum(st["lost10"]),
                        sum(st["gated"]),
                        sum(x > 0 for x in st["lost"]),
                        statistics.median(st["err"]) if st["err"] else float("nan"),
                        statistics.median(st["t"]),
                        statistics.median(st["it"]),
                    )
                )
            ref = stats["skrf"]["lost"]
            for name in FITTERS:
                if name == "skrf":
                    continue
                mine = stats[name]["lost"]
                more = [i for i, (a, b) in enumerate(zip(mine, ref, strict=True)) if a > b]
                fewer = [i for i, (a, b) in enumerate(zip(mine, ref, strict=True)) if a < b]
                diffs.append(
                    f"  {variant} {name:19s} vs skrf: more lost in seeds {more or '-'}, fewer in {fewer or '-'}, "
                    f"same in {args.seeds - len(more) - len(fewer)}"
                )
    print(f"\n[2] Summary: {args.seeds} seeds x 10 true poles; sums over the seeds; times per fit")
    _table(rows)
    print("per seed against skrf (lost at 1 %):")
    print("\n".join(diffs))
    if args.no_trajectory:
        return
    print(
        "\n[3] Lost against the iteration count (no early stop; restarted from the last poles every 10 "
        "iterations): total lost at 1 % over the seeds / the same gated, mean misfit / noise RMS"
    )
    chunks = 10
    for variant in ("lin/rel", "lin/abs", "log/rel"):
        spacing, kind = variant.split("/")
        f = _grid(spacing)
        h0 = _h(f)
        tools = ("ddff w=1", "skrf")
        lost = {t: np.zeros(chunks, int) for t in tools}
        gated = {t: np.zeros(chunks, int) for t in tools}
        fit_rms = {t: np.zeros(chunks) for t in tools}
        best = dict.fromkeys(tools, 0)
        short = 0
        for seed in range(args.seeds):
            h = _noisy(h0, kind, seed)
            for t in tools:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    traj = _trajectory(f, h, h0, t, chunks)
                short += sum(k != 10 * (c + 1) for c, (k, _, _) in enumerate(traj))
                lost[t] += [10 - sc["found"] for _, sc, _ in traj]
                gated[t] += [10 - sc["gated"] for _, sc, _ in traj]
                fit_rms[t] += [m / args.seeds for _, _, m in traj]
                best[t] += 10 - min(traj, key=lambda x: x[2])[1]["found"]
        print(f"[{variant}]  iterations: " + " ".join(f"{10 * (c + 1):>14d}" for c in range(chunks)))
        for t in tools:
            cells = " ".join(f"{lost[t][c]:>4d}/{gated[t][c]:<3d} {fit_rms[t][c]:.4f}" for c in range(chunks))
            print(f"  {t:10s}            {cells}   lowest-misfit checkpoint: {best[t]} lost")
        print(f"  checkpoints not at 10 k iterations (a chunk stopped early): {short}")


if __name__ == "__main__":
    main()
