"""``ddff init | simulate | design | export``: the path for a user with a real machine."""

from __future__ import annotations

import argparse
import datetime as _dt
import hashlib
import json
import math
import shlex
import sys
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from ._cliutil import CLIError, output_file
from .config import TEMPLATE, AxisConfig, load_config
from .errors import DDFFInputError

__all__ = ["add_parser", "twin_from_config"]


def _write(path: Path, text: str) -> None:
    from .report import write_atomic

    try:
        write_atomic(path, text)
    except OSError as exc:
        raise CLIError(f"--out {path}: cannot write ({exc.strerror})") from exc


# ----------------------------------------------------------------------------- init
def _init(args: argparse.Namespace) -> int:
    out = Path(args.path)
    if out.exists() and not args.force:
        raise CLIError(f"{out}: exists; use --force to overwrite")
    output_file(str(out), flag="PATH")
    _write(out, TEMPLATE)
    print(f"wrote {out}: the paper's galvano axis (Table II), conditions C1-C3; edit and use with --config")
    return 0


# ----------------------------------------------------------------------------- simulate
def twin_from_config(cfg: AxisConfig) -> tuple[Any, int]:
    """The digital twin of a config's ``[twin]`` table and its noise seed ("off" -> None)."""
    from .twin import GalvoTwin, TwinParams

    over = dict(cfg.twin)
    seed = int(over.pop("seed", 0))
    over = {k: (None if v == "off" else v) for k, v in over.items()}
    try:
        params = TwinParams(**over)
    except (TypeError, DDFFInputError) as exc:
        raise CLIError(f"{cfg.source}: [twin]: {exc}") from exc
    return GalvoTwin(params, dt=cfg.dt), seed


def _simulate(args: argparse.Namespace) -> int:
    from .data import save_run
    from .fafile import load_fa
    from .loop import simulate_loop

    cfg = load_config(args.config)
    out = output_file(args.out)
    cond = cfg.condition(args.condition)
    model = cfg.model()
    ff = cond.design_ff(model, horizon=cond.window[1] + 1 + args.tail)
    fa_filter = None
    label = "model-based FF only"
    if args.fa:
        fa = load_fa(args.fa)
        if not math.isclose(fa.dt, cfg.dt, rel_tol=1e-9):
            raise CLIError(f"--fa {args.fa}: sample time {fa.dt} s differs from the config's {cfg.dt} s")
        fa_filter = fa.basis.filter(fa.rho, cfg.dt)
        label = f"with F_a from {args.fa}"
    twin, seed = twin_from_config(cfg)
    seed = args.seed if args.seed is not None else seed
    run = simulate_loop(
        twin, cfg.controller(), u_mff=ff.u_mff, r=ff.r, r_prime=ff.r_prime, fa=fa_filter, rng=seed
    )
    signals = {
        "r": ff.r,
        "r_prime": ff.r_prime,
        "u_mff": ff.u_mff,
        "u": run.u,
        "y_mot": run.y_mot,
        "y_mir": run.y_mir,
    }
    comment = (
        f"ddff {__version__} simulate: twin, condition {cond.name} (stroke {cond.stroke_rad} rad, "
        f"target {cond.settling_samples} samples), {label}, seed {seed}\nconfig: {args.config}"
    )
    save_run(out, signals, dt=cfg.dt, comment=comment)
    m = cond.evaluate(run.y_mot)
    print(f"wrote {out}: {run.y_mot.size} samples, {label}")
    print(f"  motor: {m.summary()}")
    print(f"  mirror: {cond.evaluate(run.y_mir).summary()}")
    return 0


# ----------------------------------------------------------------------------- design
def _parse_window(text: str | None, cfg: AxisConfig, cond_name: str | None) -> tuple[tuple[int, int], Any]:
    cond = cfg.condition(cond_name) if cond_name else None
    if text is None:
        if cond is None and len(cfg.conditions) == 1:
            cond = next(iter(cfg.conditions.values()))
        if cond is None:
            raise CLIError("--window M_st:M_ed is required (or --condition NAME to use its window)")
        return cond.window, cond
    try:
        a, b = text.split(":")
        return (int(a), int(b)), cond
    except ValueError as exc:
        raise CLIError(f"--window must look like 24:124 (inclusive sample indices), got {text!r}") from exc


def _sha256(path: str) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _design(args: argparse.Namespace) -> int:
    from .additive import design_additive_ff
    from .data import load_run
    from .fafile import FORMAT, load_fa
    from .metrics import SETTLING_BAND_RAD, settling_time

    cfg = load_config(args.config)
    out = output_file(args.out)
    run = load_run(args.data, dt=cfg.dt)
    window, cond = _parse_window(args.window, cfg, args.condition)
    order = args.order if args.order is not None else cfg.order
    basis = args.basis or cfg.basis
    rho0 = None
    if args.rho0:
        fa0 = load_fa(args.rho0)
        if fa0.doc["basis"] != basis or fa0.doc["order"] != order:
            raise CLIError(
                f"--rho0 {args.rho0}: designed with basis {fa0.doc['basis']!r}, N = {fa0.doc['order']}; "
                f"this design uses basis {basis!r}, N = {order}"
            )
        rho0 = fa0.rho
    model = cfg.model()
    controller = cfg.controller()
    d = design_additive_ff(
        run["r"],
        run["y_mot"],
        model=model,
        controller=controller,
        window=window,
        order=order,
        basis=basis,
        rho0=rho0,
    )
    stroke = cond.stroke_rad if cond is not None else float(run["r"][window[1]])
    pred_err = stroke - d.predict()
    st = settling_time(pred_err, dt=cfg.dt, band_rad=SETTLING_BAND_RAD)
    r_prime = run.get("r_prime")
    if r_prime is None and run.get("u_mff") is not None:
        r_prime = model.delay_free.filter(run["u_mff"])
    u_aff = d.u_aff(r_prime) if r_prime is not None else None
    doc = {
        "format": FORMAT,
        "version": __version__,
        "dt_s": cfg.dt,
        "basis": basis,
        "order": order,
        "rho": d.rho.tolist(),
        "fir_taps": (d.fir_coefficients if d.fir_coefficients is not None else d.rho).tolist(),
        "window": list(d.window),
        "stroke_rad": stroke,
        "measured_rms_rad": d.measured_rms,
        "predicted_rms_rad": d.predicted_rms,
        "predicted_settling_s": st if math.isfinite(st) else None,
        "condition_number": d.condition_number,
        "condition_number_normal": d.condition_number_normal,
        "peak_u_aff_v": float(np.max(np.abs(u_aff))) if u_aff is not None else None,
        "r_prime_peak_rad": float(np.max(np.abs(r_prime))) if r_prime is not None else None,
        "rho0": d.rho0.tolist(),
        "predicted_error_rad": pred_err.tolist(),
        "provenance": {
            "data": str(args.data),
            "data_sha256": _sha256(args.data),
            "config": str(args.config),
            "created_utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "command": "ddff " + " ".join(shlex.quote(a) for a in sys.argv[1:])
            if sys.argv[1:]
            else "ddff design",
        },
    }
    _write(out, json.dumps(doc, indent=2) + "\n")
    peak = f"{doc['peak_u_aff_v']:.3f} V" if u_aff is not None else "n/a (no r_prime or u_mff column)"
    print(
        f"F_a designed from {args.data} ({run.n_samples} samples, window {window[0]}..{window[1]}, "
        f"N = {order}, {basis} basis)"
    )
    print(
        f"  window RMS   measured {d.measured_rms * 1e6:.3f} urad -> predicted {d.predicted_rms * 1e6:.3f} urad"
    )
    print(
        f"  settling     predicted {st * 1e3:.3f} ms into +-13.2 urad"
        if math.isfinite(st)
        else "  settling     predicted: not settled by M_ed"
    )
    print(f"  conditioning {d.condition_number:.3g} (paper's normal matrix {d.condition_number_normal:.3g})")
    print(f"  peak u_aff   {peak}")
    if run.ignored:
        print(f"  note: ignored columns {', '.join(run.ignored)}")
    if rho0 is not None:
        _report_iteration(fa0.doc, run["r"], run["y_mot"], d, stroke)
    print(f"wrote {out}")
    return 0


def _report_iteration(prev: dict[str, Any], r: np.ndarray, y: np.ndarray, d: Any, stroke: float) -> None:
    """How well the previous design predicted this run, against the gain now predicted.

    A linear plant makes the previous prediction exact and the new design returns
    rho0 itself; on a real (nonlinear, noisy) machine the miss of the previous
    prediction is the yardstick for whether a predicted gain can be trusted.
    """
    m_st, m_ed = d.window
    pe = prev.get("predicted_error_rad")
    if not isinstance(pe, list) or len(pe) != m_ed + 1 or list(prev.get("window", [])) != [m_st, m_ed]:
        return
    measured = stroke - y[: m_ed + 1]
    miss = float(np.sqrt(np.mean((measured[m_st:] - np.asarray(pe)[m_st:]) ** 2)))
    gain = d.measured_rms - d.predicted_rms
    print(f"  iteration    the design this run was made with predicted it to {miss * 1e6:.3f} urad RMS "
          f"(nonlinearity + noise); predicted gain now {gain * 1e6:.3f} urad")
    if gain < miss:
        print("  note: the predicted gain is smaller than that miss: validate rho1 with a run and keep rho0 "
              "if it is not better")


# ----------------------------------------------------------------------------- export
def _export(args: argparse.Namespace) -> int:
    from .fafile import fa_to_c_header, fa_to_csv, fa_to_json, load_fa

    fa = load_fa(args.fa)
    out = output_file(args.out)
    text = {"json": fa_to_json, "csv": fa_to_csv, "c": fa_to_c_header}[args.format](fa)
    _write(out, text)
    print(f"wrote {out} ({args.format}, {len(fa.fir_taps)} taps, Ts = {fa.dt} s)")
    return 0


def add_parser(sub: Any) -> None:
    """Register init, simulate, design and export."""
    p = sub.add_parser("init", help="write the paper's galvano axis as a commented config template")
    p.add_argument("path", help="TOML file to write")
    p.add_argument("--force", action="store_true", help="overwrite an existing file")
    p.set_defaults(func=_init)

    p = sub.add_parser("simulate", help="run a condition on the digital twin and write the run as CSV")
    p.add_argument("--config", required=True)
    p.add_argument("--condition", required=True, help="condition name from the config, e.g. C1")
    p.add_argument("--fa", help="FA.json: run with this additive FF active")
    p.add_argument("--out", required=True, help="CSV file to write")
    p.add_argument("--seed", type=int, help="noise seed (default: the config's [twin] seed)")
    p.add_argument(
        "--tail", type=int, default=2000, help="samples simulated after M_ed (default 2000: 40 ms at 50 kHz)"
    )
    p.set_defaults(func=_simulate)

    p = sub.add_parser("design", help="design F_a from a measured run")
    p.add_argument("--config", required=True)
    p.add_argument("--data", required=True, help="run file: .csv, .npz or .mat with columns r, y_mot, ...")
    p.add_argument("--window", help="M_st:M_ed, inclusive sample indices (default: the condition's)")
    p.add_argument("--condition", help="condition whose window (and stroke) to use")
    p.add_argument("--order", type=int, help="N (default: the config's design.order)")
    p.add_argument("--basis", choices=("fir", "difference"), help="default: the config's design.basis")
    p.add_argument("--rho0", help="FA.json that was active during the measured run")
    p.add_argument("--out", required=True, help="FA.json to write")
    p.set_defaults(func=_design)

    p = sub.add_parser("export", help="export FA.json as json, csv or a C header")
    p.add_argument("fa", help="FA.json")
    p.add_argument("--format", choices=("json", "csv", "c"), required=True)
    p.add_argument("--out", required=True)
    p.set_defaults(func=_export)
