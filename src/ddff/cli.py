"""Command line: ``ddff reproduce`` (the paper end to end on the twin)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
import warnings
from collections.abc import Sequence

from . import __version__
from ._cliutil import CLIError, output_dir
from .errors import DDFFInputError

__all__ = ["main"]


#: Modules that add a sub-command: each has ``add_parser(subparsers)`` which registers
#: its parser and sets ``func`` (returning the exit code) as the default.
_COMMAND_MODULES: tuple[str, ...] = ("cli_axis", "cli_identify")


def _reproduce(args: argparse.Namespace) -> int:
    from .experiment import ExperimentSettings, run_experiment
    from .feedback import default_feedback, loop_margins
    from .plant import ModalPlant
    from .plots import write_figures
    from .report import report_html, results_dict, table4_markdown, write_atomic
    from .twin import GalvoTwin, TwinParams

    out = output_dir(args.out)
    t0 = time.perf_counter()
    settings = ExperimentSettings(seed=args.seed, order=args.order, basis=args.basis)

    def say(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:5.1f} s] {msg}", file=sys.stderr, flush=True)

    controller = default_feedback(settings.dt)
    twin_params = TwinParams(**settings.twin_overrides)
    twin = GalvoTwin(twin_params, dt=settings.dt)
    identification: dict = {}
    if getattr(args, "identified", None):
        from .cli_identify import identified_design_plant

        plant, identification = identified_design_plant(
            args.identified, settings=settings, controller=controller, twin=twin, out=out, progress=say
        )
    else:
        plant = ModalPlant()
    model = plant.discretize(settings.dt, dead_time=settings.model_dead_time)  # type: ignore[arg-type]
    margins = loop_margins(controller, model)
    say(f"feedback: {margins}")
    results = run_experiment(settings, model=model, controller=controller, twin=twin, progress=say)
    say("figures")
    figures = write_figures(results, out, model=model, twin=twin)
    identified_png = out / "fig_identified_frf.png"
    if identification and identified_png.is_file():
        figures = {"2 (identified model vs measured FRF)": identified_png, **figures}
    extra = {
        "design_model": dataclasses.asdict(plant),
        "feedback_margins": dataclasses.asdict(margins),
        "twin": dataclasses.asdict(twin_params),
        **identification,
    }
    doc = results_dict(results, {**settings.to_dict(), **extra}, __version__)
    table = table4_markdown(results)
    say("results.json, table4.md, report.html")
    write_atomic(out / "results.json", json.dumps(doc, indent=2, default=str) + "\n")
    write_atomic(out / "table4.md", table)
    write_atomic(out / "report.html", report_html(results, figures, settings.to_dict(), extra, __version__))
    print(table)
    say(f"done: {out}/report.html")
    return 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ddff", description="Data-driven additive feedforward tuning.")
    p.add_argument("--version", action="version", version=f"ddff {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="run the paper's experiment on the digital twin")
    rep.add_argument("--out", default="out", help="output directory (default: out)")
    rep.add_argument("--seed", type=int, default=0, help="noise seed of the twin (default: 0)")
    rep.add_argument("--order", type=int, default=7, help="FIR order N of F_a (default: 7)")
    rep.add_argument(
        "--basis", choices=("fir", "difference"), default="fir", help="basis of F_a (default: fir)"
    )
    rep.set_defaults(func=_reproduce)
    import importlib

    for name in _COMMAND_MODULES:
        importlib.import_module(f"ddff.{name}").add_parser(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ddff`` console script."""
    args = _parser().parse_args(argv)

    def one_line(message, category, filename, lineno, file=None, line=None):  # noqa: ANN001
        print(f"ddff {args.command}: warning: {message}", file=sys.stderr)

    with warnings.catch_warnings():
        warnings.simplefilter("default")
        warnings.showwarning = one_line
        try:
            return int(args.func(args))
        except (CLIError, DDFFInputError) as exc:
            print(f"ddff {args.command}: error: {exc}", file=sys.stderr)
            return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
