"""Benchmark: accuracy of ``fit_modal`` on the twin, complex against real residues.

Run from the repository root::

    .venv/bin/python benchmarks/identify_accuracy.py     # ~15 s; output in benchmarks/out/identify_accuracy.txt

For ``residues="complex"`` (the default) and ``residues="real"`` (eq. (1) itself) it prints:

1. The table of ``docs/identify.md``, *Accuracy on the twin*: max |relative
   error| in % of the gain ``K_sa / J``, ``f_i``, ``zeta_i`` and ``k_i`` against the twin's
   ``TwinParams`` (the helper ``relative_errors`` of ``tests/test_identify.py``: K_sa and J
   apart are not identifiable), fit band 300 Hz - 10 kHz, default measurement, and the fitted
   ``L`` in us. The rows are made as in ``tests/test_identify.py``:

   * noise-free, lag known: the exact sampled FRF ``GalvoTwin(TwinParams().linear())
     .freqresp(f, output="y_mot")`` on the default multisine's lines, ``dt_s = twin.dt``,
     ``known_lag_hz = params.amp_bandwidth_hz``;
   * default noise (linear twin), lag known: ``measure_frf`` on
     ``GalvoTwin(TwinParams().linear(noise=True))``, seeds 0-4;
   * full twin (friction, quantization, noise), lag known: ``identify_twin(GalvoTwin(TwinParams()),
     ...)``, seeds 0-4, its ``measurement.motor`` refitted with the lag known;
   * noise-free and default noise with the lag unknown: the same data, no ``known_lag_hz``
     (the errors are then mostly the lag's gain droop put into ``k_i``, see the docs).

   The 5-seed rows give the max |error| over the seeds and the mean ``L``.
2. Shared poles against the motor alone: on the noise-free and the default-noise linear twin
   (lag known), the motor's parameter errors fitted alone (``fit_modal(motor)``) and together
   with the mirror (``fit_modal([motor, mirror])``), and the mirror's coefficients and gain
   ratio against ``TwinParams().mirror_coefficients`` (and 1), fitted together and alone
   (``fit_modal(mirror)``, whose own poles are also shown).
3. The median wall time of one fit per configuration (the measurement is not included;
   its time is printed apart).

Not a test: it prints.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import platform  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections import defaultdict  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402

from ddff.errors import DDFFInputError, IdentificationWarning  # noqa: E402
from ddff.feedback import default_feedback  # noqa: E402
from ddff.frf import FRFData, measure_frf, multisine  # noqa: E402
from ddff.identify import TWIN_FIT_BAND_HZ, fit_modal, identify_twin  # noqa: E402
from ddff.twin import GalvoTwin, TwinParams, relative_deviations  # noqa: E402

DT = 20e-6
SEEDS = range(5)
FORMS = ("complex", "real")
REPEATS = 7  # timed repeats of a single-data (noise-free) fit
COLS = ("gain", "mode1.freq_hz", "mode1.damping", "mode1.coefficient", "mode2.freq_hz", "mode2.damping")
COLS = (*COLS, "mode2.coefficient")
HEAD = ("gain", "f1", "ζ1", "k1", "f2", "ζ2", "k2")

TIMES: dict[tuple[str, str], list[float]] = defaultdict(list)
REFUSED: dict[tuple[str, str], str] = {}  # refused fits, redone with force=True


def relative_errors(identified, reference) -> dict[str, float]:
    """The identifiable deviations (tests/test_identify.py): an FRF gives K_sa / J, not K_sa and J apart."""
    out = relative_deviations(identified, reference)
    del out["ksa_nm_per_v"], out["inertia_kgm2"]
    return out


def timed_fit(config: str, residues: str, frf, repeats: int = 1, **kw):
    """fit_modal(frf, residues=..., **kw), its wall time recorded under (config, residues).

    A fit that ``fit_modal`` refuses for its model structure (the modal form misfits the data
    far more than the vector fit) is redone with ``force=True``, timed, and noted in REFUSED.
    """
    for _ in range(repeats):
        opts = {"force": True} if (config, residues) in REFUSED else {}
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", IdentificationWarning)
                res = fit_modal(frf, band_hz=TWIN_FIT_BAND_HZ, residues=residues, **kw, **opts)
        except DDFFInputError as exc:
            if "misfits" not in str(exc):
                raise
            REFUSED[(config, residues)] = str(exc)
            return timed_fit(config, residues, frf, repeats, **kw)
        TIMES[(config, residues)].append(time.perf_counter() - t0)
    return res


def fmt(v: float) -> str:
    """A percentage to two significant digits, as in docs/identify.md."""
    return f"{v:.2g}"


def table(header: tuple[str, ...], rows: list[tuple[str, list[str]]]) -> None:
    print("| " + " | ".join(header) + " |")
    print("| " + " | ".join(["---"] + ["---:"] * (len(header) - 1)) + " |")
    for label, cells in rows:
        print("| " + " | ".join([label, *cells]) + " |")


def summarize(results: list, params: TwinParams) -> tuple[list[float], float, list[float]]:
    """Max |relative error| in % over the fits per column, mean L in us, and the mean signed errors."""
    errs = np.array([[relative_errors(r.plant, params)[c] for c in COLS] for r in results]) * 100
    lag = float(np.mean([r.plant.dead_time_s for r in results])) * 1e6
    return list(np.max(np.abs(errs), axis=0)), lag, list(np.mean(errs, axis=0))


def main() -> None:
    t_start = time.perf_counter()
    print(f"machine: {platform.machine()}, {os.cpu_count()} CPUs, {platform.platform()}; one BLAS thread")
    print(f"python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}")
    ctrl = default_feedback()
    lines = multisine(DT).freq_hz

    # ---------------------------------------------------------------- the data
    lin = TwinParams().linear()
    lin_twin = GalvoTwin(lin)
    exact_mot = FRFData(lines, lin_twin.freqresp(lines, output="y_mot"), dt_s=lin_twin.dt)
    exact_mir = FRFData(lines, lin_twin.freqresp(lines, output="y_mir"), output_name="y_mir", dt_s=lin_twin.dt)
    noisy = TwinParams().linear(noise=True)
    noisy_twin = GalvoTwin(noisy)
    t0 = time.perf_counter()
    noisy_m = [measure_frf(noisy_twin, ctrl, rng=seed) for seed in SEEDS]
    t_noisy = (time.perf_counter() - t0) / len(SEEDS)
    full = TwinParams()
    full_twin = GalvoTwin(full)
    t0 = time.perf_counter()
    full_m = [identify_twin(full_twin, ctrl, dt=DT, rng=seed).measurement for seed in SEEDS]
    t_full = (time.perf_counter() - t0) / len(SEEDS)  # measurement + one fit with L given
    fa = lin.amp_bandwidth_hz
    print(
        f"data: {lines.size} lines ({lines[0]:g}-{lines[-1]:g} Hz), fitted on "
        f"{TWIN_FIT_BAND_HZ[0]:g}-{TWIN_FIT_BAND_HZ[1]:g} Hz; seeds {SEEDS.start}-{SEEDS.stop - 1}; "
        f"amplifier lag {fa:g} Hz"
    )
    print(
        f"measurement time per seed: measure_frf on the noisy linear twin {t_noisy:.2f} s, "
        f"identify_twin on the full twin {t_full:.2f} s"
    )

    # ---------------------------------------------------------------- [1] item-4 table
    rows_spec = [
        ("noise-free (exact sampled FRF), lag known", "noise-free, lag known", [exact_mot], fa, REPEATS),
        (
            "default noise (linear twin), lag known, 5 seeds",
            "default noise, lag known",
            [m.motor for m in noisy_m],
            fa,
            1,
        ),
        (
            "full twin (friction, quantization, noise), lag known, 5 seeds",
            "full twin, lag known",
            [m.motor for m in full_m],
            fa,
            1,
        ),
        ("noise-free, lag unknown", "noise-free, lag unknown", [exact_mot], None, REPEATS),
        ("default noise, lag unknown, 5 seeds", "default noise, lag unknown", [m.motor for m in noisy_m], None, 1),
    ]
    signed = {}
    for form in FORMS:
        print(f"\n[1] residues={form!r}: max |relative error| in %, fit band 300 Hz-10 kHz, L in us")
        rows = []
        for label, config, frfs, lag_hz, repeats in rows_spec:
            results = [timed_fit(config, form, frf, repeats, known_lag_hz=lag_hz) for frf in frfs]
            errs, lag, mean_signed = summarize(results, lin)
            signed[(config, form)] = mean_signed
            mark = " (refused; with force=True)" if (config, form) in REFUSED else ""
            rows.append((label + mark, [fmt(e) for e in errs] + [f"{lag:.2f}"]))
        table(("data", *HEAD, "L [µs]"), rows)
        for (config, f), why in REFUSED.items():
            if f == form:
                print(f"refused by fit_modal ({config}): {why}")

    print("\n[1b] mean signed relative error in % (same fits), to see which way each form is off")
    rows = []
    for _, config, *_rest in rows_spec:
        for form in FORMS:
            rows.append((f"{config}, {form}", [f"{e:+.2g}" for e in signed[(config, form)]]))
    table(("data, residues", *HEAD), rows)
    droop = [1 / np.hypot(1.0, m.freq_hz / fa) for m in lin.modes]
    print(
        "lag unknown: the lag's gain droop |A(j w_i)| - 1 alone is "
        + ", ".join(f"k{i} {100 * (d - 1):+.2f} %" for i, d in enumerate(droop, start=1))
    )

    # ---------------------------------------------------------------- [2] shared poles vs alone
    mir_ref = lin.mirror_coefficients
    assert mir_ref == full.mirror_coefficients
    for form in FORMS:
        print(
            f"\n[2] residues={form!r}: shared poles vs alone, lag known; max |relative error| in % "
            f"(5-seed rows: over the seeds), L in us; mirror k against {mir_ref}, gain ratio against 1"
        )
        rows = []
        for data, mot, mir in (
            ("noise-free", [exact_mot], [exact_mir]),
            ("default noise, 5 seeds", [m.motor for m in noisy_m], [m.mirror for m in noisy_m]),
        ):
            reps = REPEATS if data == "noise-free" else 1
            key = data.split(",")[0]
            alone = [timed_fit(f"{key}, motor alone", form, f, reps, known_lag_hz=fa) for f in mot]
            shared = [
                timed_fit(f"{key}, [motor, mirror]", form, [a, b], reps, known_lag_hz=fa)
                for a, b in zip(mot, mir, strict=True)
            ]
            mir_alone = [timed_fit(f"{key}, mirror alone", form, f, reps, known_lag_hz=fa) for f in mir]
            # the mirror's coefficients and its gain relative to the motor's
            m_sh = np.array([[*r.outputs[0].coefficients, r.outputs[0].gain_ratio] for r in shared])
            m_al = np.array([[md.coefficient for md in r.plant.modes] + [r.plant.gain / lin.gain] for r in mir_alone])
            ref = np.array([*mir_ref, 1.0])
            for what, results, mrow in (
                ("motor alone", alone, None),
                ("[motor, mirror], shared poles", shared, m_sh),
                ("mirror alone (its poles; gain vs the motor's K)", mir_alone, m_al),
            ):
                errs, lag, _ = summarize(results, lin)
                if what.startswith("mirror alone"):
                    errs = errs[:1] + errs[1:3] + ["—"] + errs[4:6] + ["—"]  # its k are the mirror's
                cells = [e if isinstance(e, str) else fmt(e) for e in errs] + [f"{lag:.2f}"]
                if mrow is None:
                    cells += ["—"] * 3
                else:
                    mx = np.max(np.abs(mrow / ref - 1), axis=0) * 100
                    cells += [fmt(v) for v in mx]
                rows.append((f"{data}: {what}", cells))
        table(("data: fit", *HEAD, "L [µs]", "mirror k1", "mirror k2", "mirror K_r/K"), rows)

    # ---------------------------------------------------------------- [3] time per fit
    print("\n[3] wall time of one fit_modal call, median (n fits), ms")
    configs = list(dict.fromkeys(c for c, _ in TIMES))
    rows = []
    for c in configs:
        cells = []
        for form in FORMS:
            ts = TIMES[(c, form)]
            cells.append(f"{1e3 * statistics.median(ts):.0f} ({len(ts)})")
        rows.append((c, cells))
    table(("configuration", *(f"residues={f!r}" for f in FORMS)), rows)
    print(f"\ntotal run time {time.perf_counter() - t_start:.1f} s")


if __name__ == "__main__":
    main()
