"""``ddff identify`` and ``ddff measure-frf``: from a measured FRF to the axis config.

* ``ddff measure-frf --out DIR`` measures ``u -> y_mot`` and ``u -> y_mir`` on the
  digital twin in closed loop (multisine added to the controller output), as a user
  does on the machine, and writes ``DIR/frf_mot.csv`` and ``DIR/frf_mir.csv`` in the FRF
  file format of :mod:`ddff.frf`.
* ``ddff identify --config C --frf FRF.csv --out C2.toml`` fits eq. (1) to the FRF
  (:func:`ddff.identify.fit_modal`) and writes ``C`` with its ``[plant]`` replaced by
  the identified model, plus a plot of measured vs fitted FRF.
* ``ddff reproduce --identified`` (when this module is registered) runs the paper's
  experiment with the model identified from the twin's measured FRF
  (:func:`identified_design_plant`).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ._cliutil import CLIError, output_dir, output_file
from .errors import DDFFInputError

__all__ = ["add_parser", "plot_identification", "identified_design_plant", "IDENTIFY_SEED"]

#: Second entropy word of the identification run's noise seed in ``reproduce
#: --identified``: ``default_rng([seed, IDENTIFY_SEED])``, a stream of its own (the
#: learning run uses ``seed``, the validation run ``seed + 1``).
IDENTIFY_SEED = 29


def plot_identification(result: Any, path: str | Path, *, full: Any = None, title: str = "") -> Path:
    """Measured vs fitted FRF: magnitude, phase and coherence, PNG at ``path``.

    Parameters
    ----------
    result : IdentificationResult
    path : str or Path
        PNG file to write.
    full : FRFData, optional
        The whole measured FRF (``result.frf`` is only the fitted band); drawn in grey
        outside the band.
    title : str
        Figure title (default: the identified parameters).
    """
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    fit_band = result.frf
    data = fit_band if full is None else full
    f = data.freq_hz
    h = data.response
    model = result.response(f)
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
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _write(path: Path, text: str) -> None:
    from .report import write_atomic

    try:
        write_atomic(path, text)
    except OSError as exc:
        raise CLIError(f"cannot write {path} ({exc.strerror})") from exc


# ----------------------------------------------------------------------------- identify
def _dead_time(text: str, dt: float) -> float | None:
    from .identify import latency_dead_time

    if text == "estimate":
        return None
    if text == "latency":
        return latency_dead_time(dt)
    try:
        value = float(text)
    except ValueError as exc:
        raise CLIError(f"--dead-time must be 'estimate', 'latency' or seconds (e.g. 29.49e-6), got {text!r}") from exc
    if not (math.isfinite(value) and value >= 0):
        raise CLIError(f"--dead-time must be >= 0 seconds, got {text!r}")
    return value


def _identify(args: argparse.Namespace) -> int:
    from .config import config_to_toml, load_config
    from .frf import read_frf
    from .identify import fit_modal

    cfg = load_config(args.config)
    out = output_file(args.out)
    plot = output_file(args.plot, flag="--plot") if args.plot else out.with_name(out.stem + "_fit.png")
    frf = read_frf(args.frf)
    if args.zoh == "yes" and frf.dt_s is None:
        frf = dataclasses.replace(frf, dt_s=cfg.dt)  # measured through the DSP at the axis' rate
    n_modes = args.n_modes if args.n_modes is not None else (len(cfg.plant.modes) or None)
    band = tuple(args.band_hz) if args.band_hz else None
    res = fit_modal(
        frf,
        n_modes=n_modes,
        band_hz=band,
        dead_time_s=_dead_time(args.dead_time, cfg.dt),
        known_lag_hz=args.known_lag_hz,
        zoh=None if args.zoh == "auto" else args.zoh == "yes",
        inertia_kgm2=cfg.plant.inertia_kgm2,
        refine=not args.no_refine,
    )
    header = (
        f"identified by ddff identify from {args.frf} ({res.frf.freq_hz.size} lines, "
        f"{res.band_hz[0]:g}-{res.band_hz[1]:g} Hz)\n"
        f"dead time: {res.dead_time_source}; weighted RMS misfit {res.rms_error:.3g}\n"
        f"everything but [plant] is copied from {args.config}"
    )
    _write(out, config_to_toml(dataclasses.replace(cfg, plant=res.plant), header=header))
    plot_identification(res, plot, full=frf)
    print(res.report())
    print(f"wrote {out} and {plot}")
    return 0


# ----------------------------------------------------------------------------- measure
def _measure(args: argparse.Namespace) -> int:
    from .frf import measure_frf, multisine, write_frf

    out = output_dir(args.out)
    if args.config:
        from .cli_axis import twin_from_config
        from .config import load_config

        cfg = load_config(args.config)
        dt, controller = cfg.dt, cfg.controller()
        twin, seed = twin_from_config(cfg)
    else:
        from .feedback import default_feedback
        from .twin import GalvoTwin

        dt, seed = 20e-6, 0
        controller, twin = default_feedback(dt), GalvoTwin(dt=dt)
    seed = args.seed if args.seed is not None else seed
    ms = multisine(
        dt, resolution_hz=args.resolution_hz, f_min_hz=args.f_min_hz, f_max_hz=args.f_max_hz, rms_v=args.rms_v
    )
    m = measure_frf(twin, controller, excitation=ms, n_periods=args.periods, rng=seed)
    files = []
    for frf, name in ((m.motor, "frf_mot.csv"), (m.mirror, "frf_mir.csv")):
        if frf is None:
            continue
        files.append(write_frf(out / name, frf))
        c = frf.coherence
        print(
            f"{frf.input_name} -> {frf.output_name}: {frf.freq_hz.size} lines {frf.band_hz[0]:g}-"
            f"{frf.band_hz[1]:g} Hz, coherence min {c.min():.4f} median {np.median(c):.6f}"
        )
    print(
        f"closed-loop multisine on the twin: {ms.bins.size} lines, {args.rms_v:g} V RMS, "
        f"{args.periods} periods + 1 transient, {m.n_samples} samples ({m.n_samples * dt:.2f} s), seed {seed}"
    )
    print("wrote " + ", ".join(str(f) for f in files))
    return 0


# ----------------------------------------------------------------------------- reproduce
def identified_design_plant(
    mode: str,
    *,
    settings: Any,
    controller: Any,
    twin: Any,
    out: Path | None = None,
    progress: Callable[[str], None] | None = None,
) -> tuple[Any, dict[str, Any]]:
    """The design model of ``ddff reproduce --identified``: identified from the twin's FRF.

    Parameters
    ----------
    mode : {"latency", "estimate"}
        Dead time of the fit: the DSP latency 1.5 dt, as the paper's L (default of the
        flag), or estimated from the phase slope (absorbs the twin's amplifier lag).
    settings : ExperimentSettings
        ``dt`` and ``seed`` (noise of the FRF measurement: ``default_rng([seed,
        IDENTIFY_SEED])``).
    controller, twin
        The loop the FRF is measured in.
    out : Path, optional
        Directory for ``frf_mot.csv``, ``frf_mir.csv`` and ``fig_identified_frf.png``.
    progress : callable, optional
        One-line progress messages.

    Returns
    -------
    (ModalPlant, dict)
        The identified plant and an ``{"identification": {...}}`` entry for results.json.
    """
    from .frf import write_frf
    from .identify import identify_twin

    if mode not in ("latency", "estimate"):
        raise DDFFInputError(f"mode must be 'latency' or 'estimate', got {mode!r}")
    say = progress or (lambda msg: None)
    say(f"identification: closed-loop multisine FRF on the twin, vector fitting (dead time: {mode})")
    rng = np.random.default_rng([int(settings.seed), IDENTIFY_SEED])
    res = identify_twin(twin, controller, dt=settings.dt, rng=rng, dead_time_s="latency" if mode == "latency" else None)
    files: list[str] = []
    if out is not None:
        files.append(str(write_frf(Path(out) / "frf_mot.csv", res.measurement.motor)))
        if res.measurement.mirror is not None:
            files.append(str(write_frf(Path(out) / "frf_mir.csv", res.measurement.mirror)))
        files.append(str(plot_identification(res, Path(out) / "fig_identified_frf.png", full=res.measurement.motor)))
    for line in res.report().splitlines():
        say(line)
    extra = {
        "identification": {
            "dead_time_mode": mode,
            "dead_time_source": res.dead_time_source,
            "band_hz": list(res.band_hz),
            "rms_error": res.rms_error,
            "plant": dataclasses.asdict(res.plant),
            "dropped_poles": [{"freq_hz": v.freq_hz, "damping": v.damping, "reason": v.reason} for v in res.dropped],
            "files": files,
            "report": res.report(),
        }
    }
    return res.plant, extra


# ----------------------------------------------------------------------------- parsers
def add_parser(sub: Any) -> None:
    """Register ``identify`` and ``measure-frf``; add ``--identified`` to ``reproduce``."""
    p = sub.add_parser("identify", help="fit the modal model eq. (1) to a measured FRF; write an axis config")
    p.add_argument("--config", required=True, help="axis config (TOML) whose [plant] is replaced")
    p.add_argument("--frf", required=True, help="FRF file (CSV: freq_hz,re,im[,coherence]; docs/identify.md)")
    p.add_argument("--out", required=True, help="axis config (TOML) to write")
    p.add_argument("--plot", help="PNG of measured vs fitted FRF (default: OUT's name + _fit.png)")
    p.add_argument("--n-modes", type=int, help="modes to keep (default: as many as the config has)")
    p.add_argument("--band-hz", type=float, nargs=2, metavar=("LO", "HI"), help="fitted band (default: all)")
    p.add_argument(
        "--dead-time",
        default="estimate",
        help="'estimate' (phase slope, default), 'latency' (1.5 samples: computation + ZOH) or seconds",
    )
    p.add_argument("--known-lag-hz", type=float, help="bandwidth of a known first-order lag to divide out")
    p.add_argument(
        "--zoh",
        choices=("auto", "yes", "no"),
        default="auto",
        help="divide out the ZOH droop sinc(f dt): auto = when the file has dt_s (default)",
    )
    p.add_argument("--no-refine", action="store_true", help="skip the final nonlinear least-squares polish")
    p.set_defaults(func=_identify)

    p = sub.add_parser("measure-frf", help="measure u->y_mot and u->y_mir on the twin in closed loop")
    p.add_argument("--out", required=True, help="directory for frf_mot.csv and frf_mir.csv")
    p.add_argument("--config", help="axis config: dt, feedback and [twin] (default: the paper's axis)")
    p.add_argument("--seed", type=int, help="noise seed (default: the config's [twin] seed, or 0)")
    p.add_argument("--periods", type=int, default=8, help="averaged periods (default 8)")
    p.add_argument("--rms-v", type=float, default=2.0, help="excitation RMS in V (default 2.0)")
    p.add_argument("--resolution-hz", type=float, default=10.0, help="line spacing (default 10 Hz)")
    p.add_argument("--f-min-hz", type=float, default=50.0, help="lowest line (default 50 Hz)")
    p.add_argument("--f-max-hz", type=float, default=12e3, help="highest line (default 12 kHz)")
    p.set_defaults(func=_measure)

    rep = sub.choices.get("reproduce")
    if rep is not None:
        try:
            rep.add_argument(
                "--identified",
                nargs="?",
                const="latency",
                choices=("latency", "estimate"),
                help="design with the model identified from the twin's measured FRF; the dead time "
                "is the DSP latency (default) or estimated",
            )
        except argparse.ArgumentError:  # cli.py defines the flag itself
            pass
