"""Command line: ``ddff reproduce`` (the paper end to end on the twin) and the parser.

The CLI modules only parse arguments, call the library and print; every computation and
every file format lives in the library (:func:`ddff.report.reproduce` here).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from collections.abc import Sequence

from ._cliutil import CLIError, output_dir
from ._version import __version__
from .errors import DDFFInputError

__all__ = ["main"]


#: Modules that add a sub-command: each has ``add_parser(subparsers)`` which registers
#: its parser and sets ``func`` (returning the exit code) as the default.
_COMMAND_MODULES: tuple[str, ...] = ("cli_axis", "cli_identify")


def _reproduce(args: argparse.Namespace) -> int:
    from .experiment import ExperimentSettings
    from .report import reproduce

    out = output_dir(args.out)
    t0 = time.perf_counter()

    def say(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:5.1f} s] {msg}", file=sys.stderr, flush=True)

    if args.order < 1:
        raise CLIError(f"--order must be an integer >= 1 (N + 1 FIR taps, the paper's N = 7), got {args.order}")
    settings = ExperimentSettings(seed=args.seed, order=args.order, basis=args.basis)
    done = reproduce(out, settings, identified=args.identified, progress=say)
    print(done.table)
    say(f"done: {done.files['report']}")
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
    rep.add_argument(
        "--identified",
        nargs="?",
        const="latency",
        choices=("latency", "estimate"),
        help="design with the model identified from the twin's measured FRF; the dead time "
        "is the DSP latency (default) or estimated",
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
