"""``ddff init | simulate | design | export``: the path for a user with a real machine."""

from __future__ import annotations

import argparse
import shlex
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from ._cliutil import (
    CLIError,
    distinct_files,
    flag_names,
    from_flag,
    input_file,
    output_file,
    seed_flag,
    unstable_feedback,
    written,
)
from ._io import write_atomic
from ._version import __version__
from .config import TEMPLATE, AxisConfig, load_config
from .data import RUN_FORMATS
from .errors import DDFFInputError, DDFFWarning, RunDataError, UnstableLoopError
from .units import format_si

__all__ = ["add_parser", "twin_from_config"]

#: Most samples ``ddff simulate --tail`` adds (a record of ~1e8 samples is 4 GB of signals).
_MAX_TAIL = 1_000_000

T = TypeVar("T")


def twin_from_config(cfg: AxisConfig) -> tuple[Any, int]:
    """Deprecated: ``(cfg.twin(), cfg.twin_seed)``; use :meth:`ddff.AxisConfig.twin`."""
    from ._compat import warn_renamed

    warn_renamed("ddff.cli_axis.twin_from_config(cfg)", "cfg.twin() and cfg.twin_seed")
    return cfg.twin(), cfg.twin_seed


# ----------------------------------------------------------------------------- init
def _init(args: argparse.Namespace) -> int:
    out = output_file(args.path, flag="PATH")
    if out.exists() and not args.force:
        raise CLIError(f"PATH {out}: exists; use --force to overwrite")
    written(lambda: write_atomic(out, TEMPLATE), out, flag="PATH")
    print(f"wrote {out}: the paper's galvano axis (Table II), conditions C1-C3; edit and use with --config")
    return 0


# ----------------------------------------------------------------------------- simulate
def _simulate(args: argparse.Namespace) -> int:
    from .data import save_run
    from .fafile import load_fa
    from .loop import simulate_loop

    input_file(args.config, flag="--config")
    if args.fa:
        input_file(args.fa, flag="--fa")
    out = output_file(args.out)
    distinct_files([("--out", out)], [("--config", args.config), ("--fa", args.fa)])
    if out.suffix.lower() not in RUN_FORMATS:  # before the simulation: the suffix chooses the format
        raise CLIError(
            f"--out {out}: unknown format {out.suffix or '(no extension)'!r}; use .csv, .npz or .mat (the suffix "
            "chooses)"
        )
    if not 0 <= args.tail <= _MAX_TAIL:
        raise CLIError(
            f"--tail must be an integer in 0..{_MAX_TAIL} (samples simulated after M_ed), got {args.tail}"
        )
    cfg = from_flag("--config", load_config, args.config)
    cond = from_flag("--condition", cfg.condition, args.condition)
    n_samples = cond.window[1] + 1 + args.tail
    fa = None
    label = "model-based FF only"
    if args.fa:
        fa_file = from_flag("--fa", load_fa, args.fa)
        from_flag("--fa", fa_file.check_dt, cfg.dt)
        fa = from_flag("--fa", fa_file.tf, cond.stroke_rad)  # a scheduled F_a: this move's taps
        label = f"with F_a from {args.fa}" + (
            "" if fa_file.schedule is None else f" at stroke {cond.stroke_rad:g} {cfg.unit} (scheduled)"
        )
    signals, how = from_flag("--config", cfg.move_commands, cond, n_samples)
    ff_name, fa_name = ("u_mff", "r_prime") if cfg.paper_structure else ("u_ff", "fa_input")
    commands = {"u_mff": signals[ff_name], "r": signals["r"], "r_prime": signals[fa_name]}
    twin = cfg.twin()
    seed = args.seed if args.seed is not None else cfg.twin_seed
    try:
        run = simulate_loop(twin, cfg.controller(), fa=fa, rng=seed, **commands)
    except UnstableLoopError as exc:
        raise unstable_feedback(exc, args.config) from exc
    signals.update(u=run.u, y_mot=run.y_mot, y_mir=run.y_mir)
    comment = (
        f"ddff {__version__} simulate: {cfg.twin_description()}, condition {cond.name} "
        f"(stroke {cond.stroke_rad} {cfg.unit}, target {cond.settling_samples} samples), {how}, {label}, "
        f"seed {seed}\nconfig: {args.config}"
    )
    written(lambda: save_run(out, signals, dt=cfg.dt, comment=comment), out)
    print(f"wrote {out}: {run.y_mot.size} samples, {label}")
    print(f"  twin: {cfg.twin_description()}")
    print(f"  motor: {cond.evaluate(run.y_mot, band_rad=cfg.band).summary(cfg.unit)}")
    if cfg.twin_model == "galvo":
        print(f"  mirror: {cond.evaluate(run.y_mir, band_rad=cfg.band).summary(cfg.unit)}")
    return 0


# ----------------------------------------------------------------------------- design
def _parse_window(text: str | None, cfg: AxisConfig, cond_name: str | None) -> tuple[tuple[int, int], Any]:
    cond = from_flag("--condition", cfg.condition, cond_name) if cond_name else None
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


def _design(args: argparse.Namespace) -> int:
    from .additive import design_additive_ff
    from .data import load_run
    from .fafile import load_fa, save_fa
    from .runs import check_run_data, check_run_structure, check_stroke, group_moves, mean_run

    input_file(args.config, flag="--config")
    datas = list(args.data)
    for path in datas:
        input_file(path, flag="--data")
    if args.rho0:
        input_file(args.rho0, flag="--rho0")
    out = output_file(args.out)
    distinct_files(
        [("--out", out)], [("--config", args.config), *[("--data", p) for p in datas], ("--rho0", args.rho0)]
    )
    cfg = from_flag("--config", load_config, args.config)
    order = args.order if args.order is not None else cfg.order
    if order < 1:
        raise CLIError(f"--order must be an integer >= 1 (N + 1 taps; F_a(1) = 0 needs two), got {order}")
    basis = args.basis or cfg.basis
    rho0, fa0 = None, None
    if args.rho0:
        fa0 = from_flag("--rho0", load_fa, args.rho0)
        top = cfg.safe_design.get("max_order") or order
        order = from_flag("--rho0", fa0.iteration_order, basis=basis, order=order, dt=cfg.dt, max_order=top)
        rho0 = fa0.rho
    loaded = [from_flag("--data", load_run, p, dt=cfg.dt) for p in datas]
    moves = [([datas[k] for k in g], [loaded[k] for k in g]) for g in group_moves(loaded)]
    model = cfg.model()
    paper_structure = cfg.paper_structure
    if len(moves) > 1 or args.schedule is not None:
        return _design_joint(args, cfg, moves, out, order, basis, fa0)
    window, cond = _parse_window(args.window, cfg, args.condition)
    run = _library(mean_run, loaded, labels=[f"--data {p}" for p in datas])
    data = datas[0] if len(datas) == 1 else " + ".join(datas)
    names = {  # the library's parameter names in the user's words: the flag, or the config key
        "window": "--window" if args.window else f"conditions.{cond.name}.window_length" if cond else "window",
        "order": "--order" if args.order is not None else "design.order",
        "rho0": "--rho0",
    }
    with flag_names(names):  # what is wrong with the run first, then what follows from it
        _library(check_run_data, run, window, label=f"--data {data}")
    r_prime = _library(check_run_structure, run, cfg, model=model, label=f"--data {data}")
    if cond is not None:  # the file's unit: r must settle at the condition's stroke
        _library(check_stroke, run, cond.stroke_rad, window[1], unit=cfg.unit, label=f"--data {data}")
    miss = fa0.prediction_miss_rms(run["y_mot"], window) if fa0 is not None else None
    safe, notes = _library(cfg.design_options, run.signals, fa_input=r_prime, rho0_miss_rms=miss)
    with flag_names(names):
        models = {"model": model} if paper_structure else {"structure": cfg.structure()}
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", DDFFWarning)
            try:
                d = design_additive_ff(
                    run["r"],
                    run["y_mot"],
                    controller=cfg.controller(),
                    window=window,
                    order=order,
                    basis=basis,
                    rho0=rho0,
                    **models,
                    **safe,
                )
            except RunDataError as exc:  # the run's data: name the file(s) it came from
                raise CLIError(f"--data {', '.join(datas)}: {exc}") from exc
        for w in caught:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    stroke = cond.stroke_rad if cond is not None else float(run["r"][window[1]])
    provenance = _provenance(args, data, datas)
    units = {"unit": cfg.unit, "command_unit": cfg.command_unit}
    written(
        lambda: save_fa(d, out, stroke_rad=stroke, r_prime=r_prime, band_rad=cfg.band, provenance=provenance, **units),
        out,
    )
    doc = load_fa(out).doc
    st = doc["predicted_settling_s"]
    missing = "r_prime or u_mff" if paper_structure else "fa_input"
    peak = f"{doc['peak_u_aff_v']:.3f} {cfg.command_unit}" if r_prime is not None else f"n/a (no {missing} column)"
    print(
        f"F_a designed from {data} ({run.n_samples} samples, window {window[0]}..{window[1]}, "
        f"N = {order}, {basis} basis)"
    )
    u = cfg.unit
    print(f"  window RMS   measured {format_si(d.measured_rms, u)} -> predicted {format_si(d.predicted_rms, u)}")
    print(
        f"  settling     predicted {st * 1e3:.3f} ms into +-{format_si(cfg.band, u)}"
        if st is not None
        else "  settling     predicted: not settled by M_ed"
    )
    print(f"  conditioning {d.condition_number:.3g} (paper's normal matrix {d.condition_number_normal:.3g})")
    print(f"  peak u_aff   {peak}")
    _print_safe(d, cfg, notes)
    if run.ignored:
        print(f"  note: ignored columns {', '.join(run.ignored)}")
    if fa0 is not None and not safe:
        if miss is not None:
            gain = d.measured_rms - d.predicted_rms
            print(
                f"  iteration    the design this run was made with predicted it to {format_si(miss, u)} RMS "
                f"(nonlinearity + noise); predicted gain now {format_si(gain, u)}"
            )
            if gain < miss:
                print(
                    "  note: the predicted gain is smaller than that miss: validate rho1 with a run and keep "
                    "rho0 if it is not better"
                )
    print(f"wrote {out}")
    return 0


def _library(call: Callable[..., T], *args: Any, **kwargs: Any) -> T:
    """``call(*args, **kwargs)``; a library input error (its message names the flag) becomes a CLIError."""
    try:
        return call(*args, **kwargs)
    except CLIError:
        raise
    except DDFFInputError as exc:
        raise CLIError(str(exc)) from exc


def _provenance(args: argparse.Namespace, data: str, paths: list[str]) -> dict[str, str]:
    """FA.json's provenance of a ``ddff design``: :func:`ddff.runs.design_provenance` of this command line."""
    from .runs import design_provenance

    command = "ddff " + " ".join(shlex.quote(a) for a in getattr(args, "argv", ["design"]))
    return from_flag("--data", design_provenance, data, paths, config=args.config, command=command)


def _design_joint(
    args: argparse.Namespace,
    cfg: AxisConfig,
    moves: list[tuple[list[str], list[Any]]],
    out: Path,
    order: int,
    basis: str,
    fa0: Any,
) -> int:
    """``ddff design`` with runs of several moves: one joint F_a, fixed or scheduled on the stroke."""
    from .additive import LearningRun, design_joint
    from .fafile import load_fa, save_fa
    from .runs import check_run_structure, condition_of, mean_run

    if not cfg.paper_structure:
        raise CLIError("--data: a joint design of several moves needs the paper's structure ([feedforward] structure)")
    if args.window or args.condition:
        raise CLIError(
            "--window/--condition: with runs of several moves each run's window is its own condition's; "
            "give neither"
        )
    schedule = None
    if args.schedule is not None:
        from .schedule import check_functions

        names = [f.strip() for f in args.schedule.split(",")] if args.schedule.strip() else []
        try:
            schedule = check_functions(names, "--schedule")
        except DDFFInputError as exc:
            raise CLIError(str(exc)) from exc
    model = cfg.model()
    runs, labels, conds, rprimes = [], [], [], []
    safe_kw: dict[str, Any] = {}
    notes: list[str] = []
    for paths, group in moves:
        label = paths[0] if len(paths) == 1 else " + ".join(paths)
        run = _library(mean_run, group, labels=[f"--data {p}" for p in paths])
        r_prime = _library(check_run_structure, run, cfg, model=model, label=f"--data {label}")
        cond = _library(condition_of, run, cfg, model=model, label=f"--data {label}")
        opts, notes = _library(cfg.design_options, run.signals, fa_input=r_prime)
        rho0 = None if fa0 is None else fa0.rho_at(cond.stroke_rad)
        runs.append(
            LearningRun(
                run["r"],
                run["y_mot"],
                cond.window,
                stroke_rad=cond.stroke_rad,
                y_mir=(opts.get("outputs") or {}).get("y_mir"),
                u=opts.get("u"),
                fa_input=opts.get("fa_input"),
                rho0=rho0,
            )
        )
        safe_kw = {k: opts[k] for k in ("weights", "effort", "limits") if k in opts}
        labels.append(label)
        conds.append(cond)
        rprimes.append(r_prime)
    if safe_kw.get("weights") is not None:
        safe_kw["weights"] = {k: v for k, v in safe_kw["weights"].items() if k in ("motor", "mirror")}
    with flag_names({"order": "--order", "rho0": "--rho0"}):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", DDFFWarning)
            try:
                d = design_joint(
                    runs,
                    model=model,
                    controller=cfg.controller(),
                    order=order,
                    basis=basis,
                    schedule=schedule,
                    **safe_kw,
                )
            except DDFFInputError as exc:
                raise CLIError(f"--data: {exc}") from exc
        for w in caught:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    provenance = _provenance(args, " ; ".join(labels), [p for paths, _ in moves for p in paths])
    units = {"unit": cfg.unit, "command_unit": cfg.command_unit}
    ref = 0  # FA.json's own move (window, prediction, stroke): the first --data's
    written(
        lambda: save_fa(
            d.design(ref),
            out,
            stroke_rad=conds[ref].stroke_rad,
            r_prime=rprimes[ref],
            band_rad=cfg.band,
            provenance=provenance,
            schedule=d.schedule,
            **units,
        ),
        out,
    )
    load_fa(out)  # what was written reads back
    u = cfg.unit
    kind = "fixed" if schedule is None else f"scheduled on the stroke ({', '.join(schedule)} in ln(s/s_ref))"
    print(f"F_a designed jointly from {len(runs)} moves (N = {order}, {basis} basis), {kind}")
    for k, (label, cond) in enumerate(zip(labels, conds, strict=True)):
        print(
            f"  {cond.name:<6} {format_si(cond.stroke_rad, u):>10}  window {cond.window[0]}..{cond.window[1]}  "
            f"RMS measured {format_si(d.measured_rms(k), u)} -> predicted {format_si(d.predicted_rms(k), u)}  ({label})"
        )
    print(f"  conditioning {d.condition_number:.3g}")
    if not d.feasible:
        print(f"  limits       NOT all met: {', '.join(d.violations)}")
    elif d.active:
        print(f"  limits       active: {', '.join(f'{k} ({n})' for k, n in d.active.items())}")
    for note in notes:
        print(f"  note: {note}")
    print(f"  FA.json      rho, window and prediction of {conds[ref].name} (the first --data)")
    print(f"wrote {out}")
    return 0


def _print_safe(d: Any, cfg: AxisConfig, notes: list[str]) -> None:
    """What the safe design did: its outputs, limits, what is active, the iteration step."""
    from .additive import ConstrainedDesign

    if not isinstance(d, ConstrainedDesign):
        print("  design       the paper's (motor error only, unconstrained): design.method = 'paper'")
        return
    u, cu = cfg.unit, cfg.command_unit
    lim = d.limits
    parts = [" + ".join(d.weights)]
    parts.append(f"effort {d.effort:.3g}" + (" (auto)" if d.effort_curve is not None else ""))
    if lim is not None:
        if lim.u_limit is not None:
            parts.append(f"|u| <= {lim.u_limit:g} {cu}")
        if lim.u_aff_limit is not None:
            parts.append(f"|u_aff| <= {lim.u_aff_limit:g} {cu}")
        if lim.slew_limit is not None:
            parts.append(f"slew <= {lim.slew_limit:g} {cu}/s")
        if lim.band is not None:
            parts.append(f"settled inside +-{format_si(lim.band, u)} from M_st")
    print(f"  design       safe: {', '.join(parts)}")
    if d.basis.order > cfg.order:
        print(f"  order        N raised to {d.basis.order}: the limits could not be met with N = {cfg.order}")
    active = ", ".join(f"{k} ({n})" for k, n in d.active.items()) or "none"
    print(f"  limits       {'active: ' + active if d.feasible else 'NOT all met: ' + ', '.join(d.violations)}")
    if d.predicted_peak_u is not None:
        print(f"  predicted    peak |u| {d.predicted_peak_u:.3f} {cu}")
    if d.predicted_rms_mirror is not None:
        print(f"  predicted    mirror window RMS {format_si(d.predicted_rms_mirror, u)}")
    if np.any(d.rho0):
        if d.step == 0.0:
            print(
                "  iteration    no step: the predicted gain is within the miss of the last prediction; F_a is "
                "rho0 unchanged (a run cannot show it better)"
            )
        else:
            print(f"  iteration    step {d.step:.2f} of the way from rho0 (shrunk by the last prediction's miss)")
    for n in notes:
        print(f"  note: {n}")


# ----------------------------------------------------------------------------- export
def _export(args: argparse.Namespace) -> int:
    from .fafile import fa_to_c_header, fa_to_csv, fa_to_json, load_fa

    input_file(args.fa, flag="FA")
    out = output_file(args.out)
    distinct_files([("--out", out)], [("FA", args.fa)])
    fa_file = from_flag("FA", load_fa, args.fa)
    text = {"json": fa_to_json, "csv": fa_to_csv, "c": fa_to_c_header}[args.format](fa_file)
    written(lambda: write_atomic(out, text), out)
    print(f"wrote {out} ({args.format}, {len(fa_file.fir_taps)} taps, Ts = {fa_file.dt} s)")
    return 0


# ----------------------------------------------------------------------------- validate
def _validate(args: argparse.Namespace) -> int:
    from .data import load_run
    from .fafile import load_fa
    from .plots import plot_validation
    from .runs import check_stroke
    from .sanity import check_follows
    from .validation import validate_run

    for flag, path in (("--config", args.config), ("--fa", args.fa), ("--data", args.data)):
        input_file(path, flag=flag)
    png = output_file(args.png, flag="--png") if args.png else None
    if png is not None:
        distinct_files([("--png", png)], [("--config", args.config), ("--fa", args.fa), ("--data", args.data)])
    cfg = from_flag("--config", load_config, args.config)
    fa_file = from_flag("--fa", load_fa, args.fa)
    from_flag("--fa", fa_file.check_dt, cfg.dt)
    run = from_flag("--data", load_run, args.data, dt=cfg.dt)
    if not fa_file.has_prediction:
        raise CLIError(f"--fa {args.fa}: holds no prediction (predicted_error_rad, window, stroke_rad) to validate")
    window = (int(fa_file.doc["window"][0]), int(fa_file.doc["window"][1]))
    label = f"--data {args.data}"
    # the run must be of the design's move and follow r (another move, unit or column)
    _library(check_stroke, run, float(fa_file.doc["stroke_rad"]), window[1], unit=cfg.unit, label=label)
    try:
        check_follows(run["r"][None, :], run["y_mot"][None, :], window)
        v = validate_run(fa_file, run["y_mot"], band_rad=cfg.band)
    except DDFFInputError as exc:
        raise CLIError(f"{label}: {exc}") from exc
    print(f"validation run {args.data} against the prediction of {args.fa}")
    print(v.summary(unit=cfg.unit))
    if png is not None:
        written(lambda: plot_validation(v, png, unit=cfg.unit), png, flag="--png")
        print(f"wrote {png}")
    return 0


def add_parser(sub: Any) -> None:
    """Register init, simulate, design, validate and export."""
    p = sub.add_parser("init", help="write the paper's galvano axis as a commented config template")
    p.add_argument("path", help="TOML file to write")
    p.add_argument("--force", action="store_true", help="overwrite an existing file")
    p.set_defaults(func=_init)

    p = sub.add_parser("simulate", help="run a condition on the digital twin and write the run as CSV")
    p.add_argument("--config", required=True)
    p.add_argument("--condition", required=True, help="condition name from the config, e.g. C1")
    p.add_argument("--fa", help="FA.json: run with this additive FF active")
    p.add_argument("--out", required=True, help="run file to write (.csv, .npz or .mat: the suffix chooses)")
    p.add_argument("--seed", type=seed_flag, help="noise seed (default: the config's [twin] seed)")
    p.add_argument(
        "--tail", type=int, default=2000, help="samples simulated after M_ed (default 2000: 40 ms at 50 kHz)"
    )
    p.set_defaults(func=_simulate)

    p = sub.add_parser("design", help="design F_a from a measured run")
    p.add_argument("--config", required=True)
    p.add_argument(
        "--data",
        required=True,
        action="append",
        help="run file: .csv, .npz or .mat with columns r, y_mot, ...; repeat for runs of the same move (averaged)",
    )
    p.add_argument("--window", help="M_st:M_ed, inclusive sample indices (default: the condition's)")
    p.add_argument("--condition", help="condition whose window (and stroke) to use")
    p.add_argument("--order", type=int, help="N (default: the config's design.order)")
    p.add_argument("--basis", choices=("fir", "difference"), help="default: the config's design.basis")
    p.add_argument("--rho0", help="FA.json that was active during the measured run")
    p.add_argument(
        "--schedule",
        help="schedule F_a on the stroke: functions of ln(stroke), e.g. 1,log (several --data of different "
        "moves; docs/joint.md)",
    )
    p.add_argument("--out", required=True, help="FA.json to write")
    p.set_defaults(func=_design)

    p = sub.add_parser("validate", help="compare a design's prediction with a run measured with F_a active")
    p.add_argument("--config", required=True)
    p.add_argument("--fa", required=True, help="FA.json of the design")
    p.add_argument("--data", required=True, help="the validation run (made with this F_a active)")
    p.add_argument("--png", help="figure of predicted vs measured error")
    p.set_defaults(func=_validate)

    p = sub.add_parser("export", help="export FA.json as json, csv or a C header")
    p.add_argument("fa", help="FA.json")
    p.add_argument("--format", choices=("json", "csv", "c"), required=True)
    p.add_argument("--out", required=True)
    p.set_defaults(func=_export)
