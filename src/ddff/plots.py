"""Every figure of ddff: the paper's figures (2, 4-11) from an experiment's results and
the identification plot (measured vs fitted FRF). matplotlib is imported inside the
functions so the core imports fast. Angles are shown in urad or mrad."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ._checks import checked_api
from .experiment import ConditionResult
from .metrics import SETTLING_BAND_RAD
from .paper import TABLE2_MODES

__all__ = ["write_figures", "plot_identification", "plot_validation"]

URAD = 1e6
MS = 1e3
COLORS = {"C1": "tab:blue", "C2": "tab:orange", "C3": "tab:green"}


class _Figures:
    """pyplot's ``subplots`` without pyplot: a bare :class:`matplotlib.figure.Figure`.

    No backend is chosen and no figure is registered with pyplot, so writing the PNGs
    neither changes the user's backend nor keeps figures alive, and ``matplotlib.pyplot``
    (slow to import) is not needed.
    """

    @staticmethod
    def figure(figsize: Any = None) -> Any:
        from matplotlib.figure import Figure

        return Figure(figsize=figsize)

    @staticmethod
    def subplots(nrows: int = 1, ncols: int = 1, *, figsize: Any = None, **kwargs: Any) -> tuple[Any, Any]:
        from matplotlib.figure import Figure

        fig = Figure(figsize=figsize)
        return fig, fig.subplots(nrows, ncols, **kwargs)


def _plt() -> type[_Figures]:
    import matplotlib

    matplotlib.rcParams.update({"font.size": 9, "axes.grid": True, "grid.alpha": 0.3, "figure.dpi": 110})
    return _Figures


def _save(fig: Any, path: Path) -> Path:
    """Lay ``fig`` out, draw it once and write it atomically to ``path`` (PNG, or by suffix).

    A PNG is drawn by one ``FigureCanvasAgg.draw`` (the tight layout runs inside it) and
    its buffer encoded as ``savefig`` encodes it: the same bytes as ``fig.savefig``, which
    would first make a full dry-run draw for the layout engine and then the real one
    (~15 % of the time of ``ddff reproduce``'s figures). Axes on matplotlib's default
    tick locator get at most 6 intervals, the text drawn most.
    """
    import matplotlib as mpl
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.ticker import AutoLocator, MaxNLocator

    from ._io import write_atomic_with

    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if type(axis.get_major_locator()) is AutoLocator:
                axis.set_major_locator(MaxNLocator(nbins=_MAX_TICK_INTERVALS, steps=[1, 2, 2.5, 5, 10]))
    fig.set_layout_engine("tight")
    fmt = Path(path).suffix[1:].lower() or "png"
    if fmt != "png":
        write_atomic_with(path, lambda fh: fig.savefig(fh, format=fmt))
        return path
    canvas = FigureCanvasAgg(fig)

    def write(fh: Any) -> None:
        canvas.draw()
        software = f"Matplotlib version{mpl.__version__}, https://matplotlib.org/"  # what savefig writes
        mpl.image.imsave(
            fh, canvas.buffer_rgba(), format="png", origin="upper", dpi=fig.dpi, metadata={"Software": software}
        )

    write_atomic_with(path, write)
    return path


#: Most major tick intervals on an axis left to matplotlib's default locator.
_MAX_TICK_INTERVALS = 6


def _color(name: str) -> str:
    return COLORS.get(name, "k")


def fig2_frf(model: Any, twin: Any, path: Path) -> Path:
    """Fig. 2: FRF of the design model vs the twin, u -> y_mot and u -> y_mir."""
    plt = _plt()
    f = np.geomspace(50, 20000, 1500)
    fig, ax = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    curves = [
        (twin.freqresp(f, output="y_mot"), "twin u→y_mot", "tab:blue", "-"),
        (twin.freqresp(f, output="y_mir"), "twin u→y_mir", "tab:purple", "-"),
        (model.freqresp(f), "model P~ (Tustin)", "k", "--"),
    ]
    for h, label, col, ls in curves:
        ax[0].semilogx(f, 20 * np.log10(np.abs(h)), ls, color=col, label=label, lw=1)
        ax[1].semilogx(f, np.degrees(np.unwrap(np.angle(h))), ls, color=col, lw=1)
    ax[0].set_ylabel("gain [dB rad/V]")
    ax[1].set_ylabel("phase [deg]")
    ax[1].set_xlabel("frequency [Hz]")
    ax[0].legend(loc="lower left")
    ax[0].set_title("Fig. 2 — plant frequency response: model vs digital twin")
    return _save(fig, path)


def fig4_fm(results: Sequence[ConditionResult], path: Path) -> Path:
    """Fig. 4: gain of the model-based FF F_m(z) per condition."""
    plt = _plt()
    f = np.geomspace(50, 24000, 2000)
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for res in results:
        h = res.ff.freqresp(f)
        ax.semilogx(
            f,
            20 * np.log10(np.abs(h) / np.abs(h[0])),
            color=_color(res.condition.name),
            label=res.condition.name,
        )
    for fr, _, _ in TABLE2_MODES:
        ax.axvline(fr, color="grey", ls=":", lw=1)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("gain re. 50 Hz [dB]")
    ax.set_title("Fig. 4 — model-based FF F_m(z): notches at 2.9 and 6.0 kHz (dotted)")
    ax.legend()
    return _save(fig, path)


def fig5_trajectories(results: Sequence[ConditionResult], path: Path) -> Path:
    """Fig. 5: position reference r and model-based FF input u_mff."""
    plt = _plt()
    fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for res in results:
        t = res.ff.time_s * MS
        c = _color(res.condition.name)
        ax[0].plot(t, res.ff.r * 1e3, color=c, label=res.condition.name)
        ax[1].plot(t, res.ff.u_mff, color=c)
        ax[0].axvline(res.condition.target_settling_s * MS, color=c, ls=":", lw=1)
    ax[0].set_ylabel("r [mrad]")
    ax[1].set_ylabel("u_mff [V]")
    ax[1].set_xlabel("time [ms]")
    ax[0].legend()
    ax[0].set_title("Fig. 5 — deadbeat trajectories (dotted: target settling time)")
    ax[1].set_xlim(0, 1.2)
    return _save(fig, path)


def _positions(results: Sequence[ConditionResult], path: Path, *, with_fa: bool, number: int) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(2, len(results), figsize=(3.6 * len(results), 5.5), squeeze=False)
    for j, res in enumerate(results):
        run = res.validation if with_fa else res.learning
        c = res.condition
        t = np.arange(run.y_mot.size) * c.dt * MS
        ax[0, j].plot(t, run.y_mot * 1e3, label="y_mot")
        ax[0, j].plot(t, run.y_mir * 1e3, label="y_mir", color="tab:purple", ls="--")
        ax[0, j].set_title(f"{c.name}: stroke {c.stroke_rad * 1e3:g} mrad")
        ax[0, j].set_ylabel("position [mrad]")
        ax[1, j].plot(t, (c.stroke_rad - run.y_mot) * URAD, label="Y_r − y_mot")
        ax[1, j].plot(t, (c.stroke_rad - run.y_mir) * URAD, label="Y_r − y_mir", color="tab:purple", ls="--")
        band = SETTLING_BAND_RAD * URAD
        ax[1, j].axhspan(-band, band, color="tab:green", alpha=0.12, label=f"±{SETTLING_BAND_RAD * 1e6:.3g} µrad")
        for a in ax[:, j]:
            a.axvline(c.target_settling_s * MS, color="red", ls=":", lw=1.2)
        ax[1, j].set_ylim(-6 * band, 6 * band)
        ax[1, j].set_xlim(0, t[-1])
        ax[1, j].set_xlabel("time [ms]  (red: target settling time)")
        ax[1, j].set_ylabel("error [µrad]")
    ax[0, 0].legend(loc="lower right")
    ax[1, 0].legend(loc="lower right", fontsize=7)
    what = "with additive FF F_a" if with_fa else "model-based FF only"
    fig.suptitle(f"Fig. {number} — positions and errors, {what}")
    return _save(fig, path)


def fig7_fa(results: Sequence[ConditionResult], path: Path) -> Path:
    """Fig. 7: frequency response of the designed F_a(z)."""
    plt = _plt()
    f = np.geomspace(50, 24000, 2000)
    fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for res in results:
        h = res.design.tf().freqresp(f)
        c = _color(res.condition.name)
        ax[0].semilogx(f, 20 * np.log10(np.abs(h)), color=c, label=res.condition.name)
        ax[1].semilogx(f, np.degrees(np.angle(h)), color=c)
    ax[0].set_ylabel("gain [dB V/rad]")
    ax[1].set_ylabel("phase [deg]")
    ax[1].set_xlabel("frequency [Hz]")
    ax[0].legend()
    ax[0].set_title("Fig. 7 — additive FF F_a(z, ρ*)")
    return _save(fig, path)


def fig8_uaff(results: Sequence[ConditionResult], path: Path) -> Path:
    """Fig. 8: additive FF input u_aff in the validation run."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for res in results:
        u = res.validation.u_aff
        ax.plot(
            np.arange(u.size) * res.condition.dt * MS,
            u,
            color=_color(res.condition.name),
            label=res.condition.name,
        )
    ax.set_xlabel("time [ms]")
    ax.set_ylabel("u_aff [V]")
    ax.legend()
    ax.set_title("Fig. 8 — additive FF input u_aff (zero once r' is constant)")
    return _save(fig, path)


def fig10_emot(results: Sequence[ConditionResult], path: Path) -> Path:
    """Fig. 10: motor tracking error e_mot = r - y_mot in time and its spectrum."""
    plt = _plt()
    fig, ax = plt.subplots(2, len(results), figsize=(3.6 * len(results), 5.5), squeeze=False)
    for j, res in enumerate(results):
        c = res.condition
        for run, label, col in (
            (res.learning, "without F_a", "tab:red"),
            (res.validation, "with F_a", "tab:blue"),
        ):
            e = run.e_mot
            t = np.arange(e.size) * c.dt * MS
            ax[0, j].plot(t, e * URAD, color=col, label=label)
            n = 4096
            spec = np.abs(np.fft.rfft(e, n)) * c.dt
            f = np.fft.rfftfreq(n, c.dt)
            ax[1, j].semilogx(f[1:], 20 * np.log10(spec[1:] + 1e-30), color=col, label=label)
        ax[1, j].axvspan(500, 1200, color="grey", alpha=0.15, label="0.5–1.2 kHz")
        ax[0, j].set_title(c.name)
        ax[0, j].set_xlabel("time [ms]")
        ax[0, j].set_ylabel("e_mot [µrad]")
        ax[1, j].set_xlabel("frequency [Hz]")
        ax[1, j].set_ylabel("|E(f)| [dB rad·s]")
        ax[1, j].set_xlim(100, 25000)
    ax[0, 0].legend()
    ax[1, 0].legend(fontsize=7)
    fig.suptitle("Fig. 10 — motor tracking error e_mot without / with F_a")
    return _save(fig, path)


def fig11_prediction(results: Sequence[ConditionResult], path: Path) -> Path:
    """Fig. 11: predicted error Y_r - y_hat(rho*) against the measured one with F_a."""
    plt = _plt()
    fig, ax = plt.subplots(1, len(results), figsize=(3.6 * len(results), 3.3), squeeze=False)
    for j, res in enumerate(results):
        c = res.condition
        pred = res.predicted_error
        meas = c.stroke_rad - res.validation.y_mot[: pred.size]
        before = c.stroke_rad - res.learning.y_mot[: pred.size]
        t = np.arange(pred.size) * c.dt * MS
        ax[0, j].plot(t, before * URAD, color="tab:red", lw=0.8, label="measured, without F_a")
        ax[0, j].plot(t, meas * URAD, color="tab:blue", label="measured, with F_a")
        ax[0, j].plot(t, pred * URAD, "k--", label="predicted, eq. (11)")
        band = SETTLING_BAND_RAD * URAD
        ax[0, j].axhspan(-band, band, color="tab:green", alpha=0.12)
        ax[0, j].axvline(c.target_settling_s * MS, color="red", ls=":", lw=1.2)
        ax[0, j].set_ylim(-5 * band, 5 * band)
        ax[0, j].set_title(c.name)
        ax[0, j].set_xlabel("time [ms]")
        ax[0, j].set_ylabel("Y_r − y_mot [µrad]")
    ax[0, 0].legend(fontsize=7, loc="lower right")
    fig.suptitle("Fig. 11 — predicted vs measured motor error with F_a")
    return _save(fig, path)


def plot_identification(result: Any, path: str | Path, *, full: Any = None, title: str = "") -> Path:
    """Measured vs fitted FRF: magnitude, phase and coherence, PNG at ``path``.

    Parameters
    ----------
    result : IdentificationResult
        The fit to draw (its ``frf``, ``band_hz``, ``plant`` and ``freqresp``; further
        responses fitted with shared poles, ``outputs``, are drawn too, in the fitted band).
    path : str or Path
        PNG file to write.
    full : FRFData, optional
        The whole measured FRF (``result.frf`` is only the fitted band); drawn in grey
        outside the band.
    title : str
        Figure title (default: the identified parameters).

    Returns
    -------
    Path
        ``path``, written.
    """
    plt = _plt()
    fit_band = result.frf
    data = fit_band if full is None else full
    f = data.freq_hz
    h = data.response
    model = result.freqresp(f)
    ph_model = np.degrees(np.unwrap(np.angle(model)))
    ph_data = ph_model + np.degrees(np.angle(h / model))  # same branch as the model
    inside = (f >= result.band_hz[0]) & (f <= result.band_hz[1])
    fig, ax = plt.subplots(3, 1, figsize=(7.5, 7.5), sharex=True, gridspec_kw={"height_ratios": [3, 3, 1.4]})
    for k, col, lab in ((inside, "tab:blue", "measured"), (~inside, "0.65", "measured, not fitted")):
        if k.any():
            ax[0].semilogx(f[k], 20 * np.log10(np.abs(h[k])), ".", ms=2.5, color=col, label=lab)
            ax[1].semilogx(f[k], ph_data[k], ".", ms=2.5, color=col)
    ax[0].semilogx(f, 20 * np.log10(np.abs(model)), "k-", lw=1, label="fitted eq. (1)")
    ax[1].semilogx(f, ph_model, "k-", lw=1)
    for i, out in enumerate(getattr(result, "outputs", ()), start=1):  # further responses, shared poles
        fo, ho = out.frf.freq_hz, out.frf.response
        mo = result.freqresp(fo, output=i)
        ph_mo = np.degrees(np.unwrap(np.angle(mo)))
        col = ("tab:purple", "tab:green", "tab:brown")[(i - 1) % 3]
        ax[0].semilogx(fo, 20 * np.log10(np.abs(ho)), ".", ms=2.0, color=col, alpha=0.6, label=f"measured {out.name}")
        ax[1].semilogx(fo, ph_mo + np.degrees(np.angle(ho / mo)), ".", ms=2.0, color=col, alpha=0.6)
        ax[0].semilogx(fo, 20 * np.log10(np.abs(mo)), "--", color="0.2", lw=0.9, label=f"fitted {out.name}")
        ax[1].semilogx(fo, ph_mo, "--", color="0.2", lw=0.9)
    if data.coherence is not None:
        ax[2].semilogx(f, data.coherence, "-", color="tab:blue", lw=0.8)
    ax[2].set_ylim(max(0.0, float(np.min(data.coherence)) - 0.02) if data.coherence is not None else 0, 1.005)
    for a in ax:
        for m in result.plant.modes:
            a.axvline(m.freq_hz, color="tab:red", ls=":", lw=0.8)
        a.grid(True, which="both", alpha=0.3)
    ax[0].set_ylabel(f"gain [dB {data.unit}]")
    ax[1].set_ylabel("phase [deg]")
    ax[2].set_ylabel("coherence")
    ax[2].set_xlabel("frequency [Hz]")
    ax[0].legend(loc="lower left", fontsize=8)
    p = result.plant
    ax[0].set_title(
        title
        or (
            f"{data.input_name} → {data.output_name}: K/J = {p.gain:.5g}, L = {p.dead_time_s * 1e6:.2f} µs, "
            + ", ".join(f"{m.freq_hz:.1f} Hz ζ={m.damping:.3g} k={m.coefficient:.3g}" for m in p.modes)
        ),
        fontsize=8,
    )
    return _save(fig, Path(path))


def fig_safe(results: Sequence[ConditionResult], path: Path) -> Path:
    """The paper's design against ddff's safe design: motor and mirror errors, and the command u."""
    plt = _plt()
    fig, ax = plt.subplots(2, len(results), figsize=(3.6 * len(results), 5.5), squeeze=False)
    band = SETTLING_BAND_RAD * URAD
    for j, res in enumerate(results):
        c = res.condition
        for run, label, ls in ((res.validation, "paper", "-"), (res.safe_validation, "safe", "--")):
            t = np.arange(run.y_mot.size) * c.dt * MS
            ax[0, j].plot(t, (c.stroke_rad - run.y_mot) * URAD, ls=ls, color="tab:blue", label=f"motor, {label}")
            ax[0, j].plot(t, (c.stroke_rad - run.y_mir) * URAD, ls=ls, color="tab:purple", label=f"mirror, {label}")
            ax[1, j].plot(t, run.u, ls=ls, color="tab:red" if label == "paper" else "tab:green", label=f"u, {label}")
        ax[0, j].axhspan(-band, band, color="tab:green", alpha=0.12)
        ax[0, j].set_ylim(-4 * band, 4 * band)
        lim = 12.0
        for sign in (-1, 1):
            ax[1, j].axhline(sign * lim, color="k", ls=":", lw=1)
        for a in ax[:, j]:
            a.axvline(c.target_settling_s * MS, color="red", ls=":", lw=1.2)
        ax[0, j].set_title(f"{c.name}: stroke {c.stroke_rad * 1e3:g} mrad")
        ax[0, j].set_ylabel("error [µrad]")
        ax[1, j].set_ylabel("command u [V]")
        ax[1, j].set_xlabel("time [ms]")
    ax[0, 0].legend(fontsize=6, loc="lower right")
    ax[1, 0].legend(fontsize=7, loc="lower right")
    fig.suptitle("The paper's design vs ddff's safe design (dotted: the 12 V limit)")
    return _save(fig, path)


def fig_effort(results: Sequence[ConditionResult], path: Path) -> Path:
    """The effort trade-off of the safe design: predicted RMS against peak |u_aff|, the knee chosen."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    for res in results:
        curve = res.safe_design.effort_curve
        if curve is None:
            continue
        col = _color(res.condition.name)
        ax.plot(curve.peak_u_aff, curve.rms * URAD, "-", color=col, label=res.condition.name)
        k = curve.chosen
        ax.plot(curve.peak_u_aff[k], curve.rms[k] * URAD, "o", color=col, mfc="none", ms=9)
    ax.set_xscale("log")
    ax.set_xlabel("peak |u_aff| of the unconstrained solution [V]")
    ax.set_ylabel("predicted window RMS, motor and mirror [µrad]")
    ax.set_title("Effort weight: the largest within +10 % of the optimum's RMS (circles)")
    ax.legend()
    return _save(fig, path)


def fig_joint(joint: Any, path: Path) -> Path:
    """``reproduce --joint``: window RMS against stroke, motor and mirror, for the three designs."""
    from matplotlib.ticker import NullFormatter

    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    styles = {
        "per_move": ("per-move design (a learning run of each move)", "tab:grey", "s"),
        "fixed": ("fixed joint F_a", "tab:orange", "^"),
        "scheduled": ("F_a scheduled on the stroke", "tab:blue", "o"),
    }
    for j, (output, key) in enumerate((("motor", "motor"), ("mirror", "mirror"))):
        a = ax[j]
        v_any = joint.validation["fixed"]
        order = np.argsort([v.condition.stroke_rad for v in v_any])
        strokes = np.array([v_any[i].condition.stroke_rad for i in order]) * 1e3
        without = [getattr(v_any[i], f"{key}_without").rms_rad * URAD for i in order]
        a.plot(strokes, without, "x:", color="k", label="model FF alone")
        for name, (label, col, mk) in styles.items():
            vals = [getattr(joint.validation[name][i], f"{key}_with") for i in order]
            a.plot(strokes, [m.rms_rad * URAD for m in vals], "-", color=col, marker=mk, mfc="none", label=label)
            bad = [k for k, m in enumerate(vals) if not m.meets_spec]
            if bad:
                a.plot(strokes[bad], [vals[k].rms_rad * URAD for k in bad], "x", color="red", ms=10, mew=2)
        seen = [v_any[i].seen for i in order]
        for xs, sn in zip(strokes, seen, strict=True):
            if sn:
                a.axvline(xs, color="tab:green", alpha=0.25, lw=6)
        a.set_xscale("log")
        a.set_xticks(strokes)
        a.set_xticklabels([f"{x:g}" for x in strokes])
        a.xaxis.set_minor_formatter(NullFormatter())
        a.set_xlabel("stroke [mrad] (green: learned from)")
        a.set_ylabel(f"window RMS, {output} [µrad]")
        a.set_title(f"{output}: red x = misses the ±13.2 µrad spec")
    ax[0].legend(fontsize=7)
    fig.suptitle("One feedforward for every move: learned from C1-C3, validated on moves not learned too")
    return _save(fig, path)


def write_figures(
    results: Sequence[ConditionResult],
    out_dir: Path,
    *,
    model: Any,
    twin: Any,
    worker: FigureWorker | tuple[FigureWorker, ...] | None = None,
) -> dict[str, Path]:
    """Write every figure as PNG into ``out_dir``; returns {figure number: path}.

    Figures 2 and 4-11 of the paper, as ``fig2_frf.png`` ... ``fig11_prediction.png``;
    existing files are overwritten.

    Parameters
    ----------
    results : sequence of ConditionResult
        The conditions of an experiment (:func:`ddff.experiment.run_experiment`); one
        curve or panel per condition.
    out_dir : str or os.PathLike
        Existing directory the PNG files are written to.
    model : DelayedSystem
        The design model ``P~`` drawn in Fig. 2 (anything with ``freqresp(freq_hz)``
        returning rad/V).
    twin : GalvoTwin
        The plant drawn in Fig. 2 (needs ``freqresp(freq_hz, output="y_mot"|"y_mir")``).
    worker : FigureWorker or tuple of FigureWorker, optional
        One or two processes started earlier (:func:`start_figure_workers`) that draw the
        figures with (or for) this one; they are stopped when the figures are done.

    Returns
    -------
    dict of str to Path
        Figure number (``"2"``, ``"4"`` ... ``"11"``) to the file written.
    """
    out_dir = Path(out_dir)
    jobs: list[tuple[str, Any, tuple]] = [
        ("2", fig2_frf, (model, twin, out_dir / "fig2_frf.png")),
        ("4", fig4_fm, (results, out_dir / "fig4_fm.png")),
        ("5", fig5_trajectories, (results, out_dir / "fig5_trajectories.png")),
        ("6", _fig6, (results, out_dir / "fig6_without_fa.png")),
        ("7", fig7_fa, (results, out_dir / "fig7_fa.png")),
        ("8", fig8_uaff, (results, out_dir / "fig8_uaff.png")),
        ("9", _fig9, (results, out_dir / "fig9_with_fa.png")),
        ("10", fig10_emot, (results, out_dir / "fig10_emot.png")),
        ("11", fig11_prediction, (results, out_dir / "fig11_prediction.png")),
    ]
    if results and all(r.safe_design is not None for r in results):
        jobs += [
            ("safe", fig_safe, (results, out_dir / "fig_safe.png")),
            ("effort", fig_effort, (results, out_dir / "fig_effort.png")),
        ]
    return render_parallel(jobs, worker)


def _fig6(results: Sequence[ConditionResult], path: Path) -> Path:
    return _positions(results, path, with_fa=False, number=6)


def _fig9(results: Sequence[ConditionResult], path: Path) -> Path:
    return _positions(results, path, with_fa=True, number=9)


class FigureWorker:
    """A forked process that imports matplotlib while the caller still computes.

    ``ddff reproduce`` starts two before its simulations (:func:`start_figure_workers`) and
    hands them the figures when they are due (:func:`render_parallel`): their matplotlib
    import then overlaps this process's work. The figures are the same bytes whichever process
    draws them. Where a second process may not draw (see :func:`render_parallel`),
    :meth:`start` returns None.
    """

    def __init__(self, proc: Any, conn: Any) -> None:
        self._proc, self._conn, self._sent = proc, conn, False

    @classmethod
    def start(cls) -> FigureWorker | None:
        """Fork the worker (None where a second process may not draw)."""
        import multiprocessing as mp

        if not _may_fork():
            return None
        parent, child = mp.get_context("fork").Pipe()
        proc = _fork(_worker_main, (child,))
        if proc is None:
            return None
        child.close()
        return cls(proc, parent)

    def send(self, jobs: list[tuple[str, Any, tuple]]) -> bool:
        """Hand ``jobs`` to the worker; False (nothing sent) if it cannot take them."""
        import pickle

        if self._sent or not self._proc.is_alive():
            return False
        try:
            payload = pickle.dumps(jobs)
            self._conn.send_bytes(payload)
        except Exception:  # noqa: BLE001 - unpicklable, or the pipe is gone: drawn here instead
            return False
        self._sent = True
        return True

    def wait(self) -> bool:
        """True once the worker has drawn every job it was sent."""
        try:
            done = self._conn.recv()
        except (EOFError, OSError):
            done = False
        self.close()
        return done is True

    def close(self) -> None:
        """Stop the worker (idempotent); one never sent any job just exits."""
        if self._conn.closed:
            return
        if not self._sent:
            try:
                self._conn.send_bytes(b"")
            except OSError:
                pass
            self._sent = True
        self._conn.close()
        self._proc.join(timeout=10)
        if self._proc.is_alive():  # pragma: no cover - a hung child
            self._proc.terminate()
            self._proc.join()


def start_figure_workers(n: int = 2) -> tuple[FigureWorker, ...]:
    """Up to ``n`` started :class:`FigureWorker` (none where a second process may not draw).

    Two, for ``ddff reproduce``: they import matplotlib while this process imports
    ``scipy.signal`` and computes, then draw the figures between them.
    """
    out: list[FigureWorker] = []
    for _ in range(n):
        w = FigureWorker.start()
        if w is None:
            break
        out.append(w)
    return tuple(out)


def _worker_main(conn: Any) -> None:
    """The worker: import matplotlib, then draw what arrives (an empty message: exit)."""
    import pickle

    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.figure  # noqa: F401

    try:
        payload = conn.recv_bytes()
    except (EOFError, OSError):
        return
    if not payload:
        return
    try:
        _render_all(pickle.loads(payload))
    except BaseException:  # noqa: BLE001 - the caller draws them again and reports the error itself, once
        conn.send(False)
        return
    conn.send(True)


def _may_fork() -> bool:
    """A second process may draw: fork exists, two CPUs, no other Python thread, not serial."""
    import multiprocessing as mp
    import threading

    serial = os.environ.get("DDFF_FIGURES_SERIAL", "") not in ("", "0")  # benchmarks/reproduce_time.py's baseline
    # a fork copies only the calling thread: with other Python threads running (a GUI, a
    # Dask client) one of them may hold a lock the child needs, so draw here instead
    alone = threading.active_count() == 1
    return not serial and alone and "fork" in mp.get_all_start_methods() and (os.cpu_count() or 1) > 1


def _fork(target: Any, args: tuple) -> Any:
    """A started, forked daemon process running ``target(*args)``, or None."""
    import multiprocessing as mp
    import warnings

    try:
        with warnings.catch_warnings():
            # Python >= 3.12 warns on fork() whenever native threads exist; the only ones
            # here are the BLAS pool's, which OpenBLAS shuts down and restarts around a fork
            warnings.simplefilter("ignore", DeprecationWarning)
            proc = mp.get_context("fork").Process(target=target, args=args, daemon=True)
            proc.start()
    except OSError:
        return None
    return proc


def render_parallel(
    jobs: list[tuple[str, Any, tuple]], worker: FigureWorker | tuple[FigureWorker, ...] | None = None
) -> dict[str, Path]:
    """Run the figure functions ``(key, fn, args)``, about half of them in a second process.

    Drawing is ~95 % of ``ddff reproduce``'s figures and Agg holds the GIL, so the second
    core needs a process. With two started :class:`FigureWorker` (matplotlib already
    imported there) the jobs are pickled to them, shared between the two, and this
    process only waits; with one, this process draws a share too (counted behind by the
    matplotlib import it still has to make); without any, a ``fork`` of this process
    takes half (the data and the imported matplotlib come along). The figures of
    :func:`write_figures` are shared by their measured drawing times, any others every
    other one. Each figure is written atomically by its own function; the child reports which
    it wrote. Where ``fork`` does not exist (Windows, or a child that fails for any
    reason), on one CPU, while other Python threads run, or with the environment variable
    ``DDFF_FIGURES_SERIAL=1``, the figures are drawn here, in order.

    Parameters
    ----------
    jobs : list of (str, callable, tuple)
        Key, figure function and its arguments (the path written last).
    worker : FigureWorker or tuple of FigureWorker, optional
        One or two workers started earlier (:func:`start_figure_workers`); closed when
        the figures are done.

    Returns
    -------
    dict of str to Path
        In the order of ``jobs``.
    """
    import sys

    out: dict[str, Path] = {}
    workers = [w for w in (worker if isinstance(worker, tuple) else (worker,)) if w is not None]
    if workers and len(jobs) > 1:
        # two workers share the figures and this process waits; with one, this process
        # draws a share too, counted behind by the matplotlib import it still has to make
        if len(workers) >= 2:
            drawers: list[FigureWorker | None] = workers[:2]
            handicap = 0.0
        else:
            drawers = [None, workers[0]]
            handicap = 0.0 if "matplotlib.backends.backend_agg" in sys.modules else _MATPLOTLIB_IMPORT_S
        for w in workers[len(drawers) :]:
            w.close()
        parts = _split(jobs, handicap)
        sent = [d is not None and d.send(part) for d, part in zip(drawers, parts, strict=True)]
        for d, ok, part in zip(drawers, sent, parts, strict=True):
            if not ok:  # this process's share, or one a worker could not take
                if d is not None:
                    d.close()
                out.update((key, fn(*args)) for key, fn, args in part)
        for d, ok, part in zip(drawers, sent, parts, strict=True):
            if ok and d is not None and d.wait():
                out.update((key, Path(args[-1])) for key, _fn, args in part)
            elif ok:  # the worker failed: draw them here, same files, same content
                out.update((key, fn(*args)) for key, fn, args in part)
        return {key: out[key] for key, _fn, _args in jobs}
    for w in workers:
        w.close()
    import matplotlib.backends.backend_agg  # noqa: F401 - imported once, before the fork, for both processes
    import matplotlib.figure  # noqa: F401

    mine, child_part = _split(jobs)
    proc = _fork(_render_all, (child_part,)) if _may_fork() and len(jobs) > 1 else None
    if proc is None:
        mine = jobs
    for key, fn, args in mine:
        out[key] = fn(*args)
    if proc is not None:
        proc.join()
        if proc.exitcode != 0:  # draw them here: same files, same content
            for key, fn, args in child_part:
                out[key] = fn(*args)
        else:
            for key, _fn, args in child_part:
                out[key] = Path(args[-1])
    return {key: out[key] for key, _fn, _args in jobs}


#: What importing matplotlib costs a process that has not yet (s, reference machine; a
#: parameter of the split, measured by ``benchmarks/reproduce_time.py``).
_MATPLOTLIB_IMPORT_S = 0.3


#: Drawing time of each figure of :func:`write_figures` in s, measured on the reference
#: machine (``benchmarks/reproduce_time.py``). Only how the figures are shared between the
#: two processes depends on it, never what is drawn; an unknown key counts as 0.2 s.
_FIGURE_COST_S = {
    "2": 0.26,
    "4": 0.12,
    "5": 0.12,
    "6": 0.36,
    "7": 0.18,
    "8": 0.07,
    "9": 0.29,
    "10": 0.42,
    "11": 0.19,
    "safe": 0.39,
    "effort": 0.15,
}


def _split(jobs: list[tuple[str, Any, tuple]], handicap_s: float = 0.0) -> tuple[list, list]:
    """(this process's, the child's) jobs: longest first to the less loaded one (this one
    ``handicap_s`` behind), each in the order of ``jobs``; without known costs, every other one."""
    if not all(key in _FIGURE_COST_S for key, _fn, _args in jobs):
        return jobs[0::2], jobs[1::2]
    load, side = [handicap_s, 0.0], {}
    for i in sorted(range(len(jobs)), key=lambda i: -_FIGURE_COST_S[jobs[i][0]]):
        k = 0 if load[0] <= load[1] else 1
        side[i] = k
        load[k] += _FIGURE_COST_S[jobs[i][0]]
    return [j for i, j in enumerate(jobs) if side[i] == 0], [j for i, j in enumerate(jobs) if side[i] == 1]


def _render_all(jobs: list[tuple[str, Any, tuple]]) -> None:
    for _key, fn, args in jobs:
        fn(*args)


def plot_validation(validation: Any, path: str | Path, *, title: str = "", unit: str = "rad") -> Path:
    """Predicted against measured error of a validation run (``ddff validate --png``).

    Parameters
    ----------
    validation : Validation
        From :func:`ddff.validation.validate_run`.
    path : str or Path
        PNG file to write.
    title : str
        Figure title (default: the verdict).
    unit : str
        The axis' position unit (default ``"rad"``); the plot uses the SI prefix that
        shows the band as 1..999.

    Returns
    -------
    Path
    """
    from .units import si_prefix

    plt = _plt()
    v = validation
    scale, prefix = si_prefix(v.band_rad)
    k, u = 1.0 / scale, f"{prefix}{unit}"
    t = np.arange(v.predicted_error.size) * v.dt * MS
    fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True, gridspec_kw={"height_ratios": [3, 1.3]})
    ax[0].plot(t, v.measured_error * k, color="tab:blue", label="measured, with F_a")
    ax[0].plot(t, v.predicted_error * k, "k--", label="predicted by the design")
    band = v.band_rad * k
    ax[0].axhspan(-band, band, color="tab:green", alpha=0.12, label=f"±{band:.3g} {u}")
    ax[0].axvspan(v.window[0] * v.dt * MS, v.window[1] * v.dt * MS, color="grey", alpha=0.08, label="window")
    ax[0].set_ylim(-5 * band, 5 * band)
    ax[0].set_ylabel(f"Y_r − y_mot [{u}]")
    ax[0].legend(fontsize=7, loc="lower right")
    ax[1].plot(t, (v.measured_error - v.predicted_error) * k, color="tab:red")
    ax[1].set_ylabel(f"measured − predicted [{u}]")
    ax[1].set_xlabel("time [ms]")
    ax[0].set_title(title or ("prediction holds" if v.holds else "prediction does NOT hold"))
    return _save(fig, Path(path))


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
