"""``ddff identify`` and ``ddff measure-frf``: from a measured FRF to the axis config.

* ``ddff measure-frf --out DIR`` measures ``u -> y_mot`` and ``u -> y_mir`` on the
  digital twin in closed loop (multisine added to the controller output), as a user
  does on the machine, and writes ``DIR/frf_mot.csv`` and ``DIR/frf_mir.csv`` in the FRF
  file format of :mod:`ddff.frf`.
* ``ddff identify --config C --frf FRF.csv --out C2.toml`` fits eq. (1) to the FRF
  (:func:`ddff.identify.fit_modal`) and writes ``C`` with its ``[plant]`` replaced by
  the identified model, plus a plot of measured vs fitted FRF.

Both only parse, call the library (:mod:`ddff.frf`, :mod:`ddff.identify`,
:func:`ddff.plots.plot_identification`) and print.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ._cliutil import (
    CLIError,
    distinct_files,
    flag_names,
    from_flag,
    input_file,
    output_dir,
    output_file,
    seed_flag,
    unstable_feedback,
    written,
)
from ._io import all_or_none, write_atomic
from .errors import DDFFInputError, UnstableLoopError

__all__ = ["add_parser"]


def _plot_file(path: Path) -> Path:
    """--plot: a format matplotlib writes (by the file's extension; none: PNG)."""
    from matplotlib.backend_bases import FigureCanvasBase

    formats = FigureCanvasBase.get_supported_filetypes()
    ext = path.suffix[1:].lower()
    if ext and ext not in formats:
        raise CLIError(f"--plot {path}: unknown image format {ext!r}; use one of {', '.join(sorted(formats))}")
    return path


# ----------------------------------------------------------------------------- identify
@contextlib.contextmanager
def _frf_flags(paths: list[str]) -> Iterator[None]:
    """A library error naming ``frf[i]`` (fit_modal's i-th response) names ``--frf PATH`` as typed."""
    try:
        yield
    except DDFFInputError as exc:
        text = re.sub(
            r"\bfrf\[(\d+)\]",
            lambda m: f"--frf {paths[int(m[1])]}" if int(m[1]) < len(paths) else m[0],
            str(exc),
        )
        if text == str(exc) and re.search(r"\b(frf|freq_hz|response|coherence)\b", text):
            text = f"--frf {paths[0] if len(paths) == 1 else ', '.join(paths)}: {text}"  # about the data
        if text == str(exc):
            raise
        raise CLIError(text) from exc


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
    from .plant import ModalPlant
    from .plots import plot_identification

    input_file(args.config, flag="--config")
    for path in args.frf:
        input_file(path, flag="--frf")
    out = output_file(args.out)
    plot = output_file(args.plot or out.with_name(out.stem + "_fit.png"), flag="--plot")
    distinct_files(
        [("--out", out), ("--plot", plot)], [("--config", args.config)] + [("--frf", path) for path in args.frf]
    )
    _plot_file(plot)
    cfg = from_flag("--config", load_config, args.config)
    if not isinstance(cfg.plant, ModalPlant):
        raise CLIError(
            f"--config {args.config}: plant.form = 'tf'; ddff identify fits eq. (1) modes and writes a modal "
            "[plant] (start from a config with plant.form = 'modal', e.g. ddff init)"
        )
    frfs = [from_flag("--frf", read_frf, path) for path in args.frf]
    for path, frf in zip(args.frf, frfs, strict=True):  # measured through a DSP: at the axis' rate
        if frf.dt_s is not None and not math.isclose(frf.dt_s, cfg.dt, rel_tol=1e-9):
            raise CLIError(f"--frf {path}: measured at dt_s = {frf.dt_s} s; the config's axis.dt_s is {cfg.dt} s")
        if frf.dt_s is not None and frf.freq_hz[-1] >= 0.5 / frf.dt_s:
            raise CLIError(
                f"--frf {path}: a line at {frf.freq_hz[-1]:g} Hz, at or above the Nyquist frequency "
                f"{0.5 / frf.dt_s:g} Hz of its dt_s = {frf.dt_s} s: a sampled measurement has none"
            )
    if args.zoh == "yes":  # measured through the DSP at the axis' rate
        frfs = [frf if frf.dt_s is not None else dataclasses.replace(frf, dt_s=cfg.dt) for frf in frfs]
    n_modes = args.n_modes if args.n_modes is not None else (len(cfg.plant.modes) or None)
    band = tuple(args.band_hz) if args.band_hz else None
    flags = {
        "band_hz": "--band-hz",
        "n_modes": "--n-modes",
        "known_lag_hz": "--known-lag-hz",
        "n_pairs": "--pairs",
        "n_iter": "--n-iter",
        "min_contribution": "--min-contribution",
        "max_damping": "--max-damping",
    }
    with _frf_flags(args.frf), flag_names(flags):
        res = fit_modal(
            frfs if len(frfs) > 1 else frfs[0],
            n_modes=n_modes,
            band_hz=band,
            dead_time_s=_dead_time(args.dead_time, cfg.dt),
            known_lag_hz=args.known_lag_hz,
            zoh=None if args.zoh == "auto" else args.zoh == "yes",
            inertia_kgm2=cfg.plant.inertia_kgm2,
            refine=not args.no_refine,
            n_pairs=args.pairs,
            n_iter=args.n_iter,
            weights=args.weights,
            min_contribution=args.min_contribution,
            max_damping=args.max_damping,
            residues=args.residues,
            force=args.force,
        )
    sources = ", ".join(args.frf)
    header = (
        f"identified by ddff identify from {sources} ({res.frf.freq_hz.size} lines, "
        f"{res.band_hz[0]:g}-{res.band_hz[1]:g} Hz)\n"
        f"dead time: {res.dead_time_source}; weighted RMS misfit {res.rms_error:.3g}\n"
        + (f"mirror_coefficient: from {args.frf[1]} (poles shared with {args.frf[0]})\n" if len(frfs) > 1 else "")
        + f"everything but [plant] is copied from {args.config}"
    )
    text = config_to_toml(cfg.with_plant(res.plant), header=header)
    with all_or_none():  # the config and its plot, or neither
        written(lambda: write_atomic(out, text), out)
        written(lambda: plot_identification(res, plot, full=frfs[0]), plot, flag="--plot")
    print(res.summary())
    if len(frfs) > 2:
        print(f"note: the config holds one mirror: the coefficients of {', '.join(args.frf[2:])} are only printed")
    print(f"wrote {out} and {plot}")
    return 0


# ----------------------------------------------------------------------------- measure
def _measure(args: argparse.Namespace) -> int:
    from .config import load_config, paper_config
    from .frf import measure_frf, multisine, write_frf

    if args.config is not None:  # an empty --config "" is an error, not the default axis
        input_file(args.config, flag="--config")
    out = output_dir(args.out, create=False)  # created once measured: a refused run leaves nothing
    names = {"motor": out / "frf_mot.csv", "mirror": out / "frf_mir.csv"}
    if out.is_dir():
        for path in names.values():
            output_file(path)
    distinct_files([("--out", path) for path in names.values()], [("--config", args.config)])
    if args.config is not None:  # an empty --config "" is an error, not the default axis
        cfg = from_flag("--config", load_config, args.config)
    else:
        cfg = paper_config()
    dt, controller, twin = cfg.dt, cfg.controller(), cfg.twin()
    seed = args.seed if args.seed is not None else cfg.twin_seed
    flags = {
        "resolution_hz": "--resolution-hz",
        "f_min_hz": "--f-min-hz",
        "f_max_hz": "--f-max-hz",
        "rms_v": "--rms-v",
        "n_periods": "--periods",
    }
    with flag_names(flags):
        ms = multisine(
            dt, resolution_hz=args.resolution_hz, f_min_hz=args.f_min_hz, f_max_hz=args.f_max_hz, rms_v=args.rms_v
        )
        try:
            m = measure_frf(twin, controller, excitation=ms, n_periods=args.periods, rng=seed)
        except UnstableLoopError as exc:
            raise unstable_feedback(exc, args.config) from exc
    output_dir(args.out)
    pairs = [(frf, path) for frf, path in ((m.motor, names["motor"]), (m.mirror, names["mirror"])) if frf is not None]
    with all_or_none():  # both FRF files, or neither
        files = [written(lambda frf=frf, path=path: write_frf(path, frf), path) for frf, path in pairs]
    for frf, _ in pairs:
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


# ----------------------------------------------------------------------------- parsers
def add_parser(sub: Any) -> None:
    """Register ``identify`` and ``measure-frf`` (``reproduce --identified`` is :mod:`ddff.cli`'s)."""
    p = sub.add_parser("identify", help="fit the modal model eq. (1) to a measured FRF; write an axis config")
    p.add_argument("--config", required=True, help="axis config (TOML) whose [plant] is replaced")
    p.add_argument(
        "--frf",
        required=True,
        action="append",
        help="FRF file (CSV: freq_hz,re,im[,coherence]; docs/identify.md); repeat it for further outputs of the "
        "same input on the same lines (motor first, then e.g. the mirror): fitted with shared poles, the "
        "second's coefficients written as mirror_coefficient",
    )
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
    p.add_argument("--pairs", type=int, help="pole pairs of the vector fit (default: modes + 2)")
    p.add_argument("--n-iter", type=int, default=30, help="pole-relocation iterations of the vector fit (default 30)")
    p.add_argument(
        "--weights",
        choices=("relative", "unit"),
        default="relative",
        help="relative: coherence-aware relative error (default); unit: absolute error, every line alike",
    )
    p.add_argument(
        "--min-contribution",
        type=float,
        default=0.05,
        help="smallest peak contribution of a mode, relative to |H| there (default 0.05)",
    )
    p.add_argument("--max-damping", type=float, default=0.2, help="largest damping ratio of a mode (default 0.2)")
    p.add_argument(
        "--residues",
        choices=("complex", "real"),
        default="complex",
        help="modal form fitted: complex (each mode (k + c s)/D, default; exact for non-proportional damping) "
        "or real (eq. (1) itself)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="accept a model-structure finding (no rigid body, modal misfit far above the vector fit's, a mode "
        "outside the band) with a warning",
    )
    p.set_defaults(func=_identify)

    p = sub.add_parser("measure-frf", help="measure u->y_mot and u->y_mir on the twin in closed loop")
    p.add_argument("--out", required=True, help="directory for frf_mot.csv and frf_mir.csv")
    p.add_argument("--config", help="axis config: dt, feedback and [twin] (default: the paper's axis)")
    p.add_argument("--seed", type=seed_flag, help="noise seed (default: the config's [twin] seed, or 0)")
    p.add_argument("--periods", type=int, default=8, help="averaged periods (default 8)")
    p.add_argument("--rms-v", type=float, default=2.0, help="excitation RMS in V (default 2.0)")
    p.add_argument("--resolution-hz", type=float, default=10.0, help="line spacing (default 10 Hz)")
    p.add_argument("--f-min-hz", type=float, default=50.0, help="lowest line (default 50 Hz)")
    p.add_argument("--f-max-hz", type=float, default=12e3, help="highest line (default 12 kHz)")
    p.set_defaults(func=_measure)
