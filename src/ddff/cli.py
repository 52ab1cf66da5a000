"""Command line: ``ddff reproduce`` (the paper end to end on the twin) and the parser.

The CLI modules only parse arguments, call the library and print; every computation and
every file format lives in the library (:func:`ddff.report.reproduce` here).
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import time
import warnings
from collections.abc import Sequence
from typing import NoReturn

from ._cliutil import CLIError, flag_names, output_dir, seed_flag, written
from ._version import __version__
from .errors import DDFFInputError
from .paper import FIR_ORDER

__all__ = ["main"]


#: Modules that add a sub-command: each has ``add_parser(subparsers)`` which registers
#: its parser and sets ``func`` (returning the exit code) as the default.
_COMMAND_MODULES: tuple[str, ...] = ("cli_axis", "cli_identify", "cli_sweep")


def _reproduce(args: argparse.Namespace) -> int:
    from .experiment import ExperimentSettings
    from .report import reproduce

    if args.order < 1:
        raise CLIError(
            f"--order must be an integer >= 1 (N + 1 FIR taps, the paper's N = {FIR_ORDER}), got {args.order}"
        )
    with flag_names({"seed": "--seed", "order": "--order", "basis": "--basis"}):
        settings = ExperimentSettings(seed=args.seed, order=args.order, basis=args.basis)
    out = output_dir(args.out)  # once every flag is checked: a refused run creates no directory
    t0 = time.perf_counter()

    def say(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:5.1f} s] {msg}", file=sys.stderr, flush=True)

    done = written(
        lambda: reproduce(out, settings, identified=args.identified, joint=args.joint, progress=say), out
    )
    print(done.table)
    if "joint" in done.files:
        print(done.files["joint"].read_text(encoding="utf-8"))
    say(f"done: {done.files['report']}")
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with its errors as one line (``ddff CMD: error: ...``), exit code 2."""

    def error(self, message: str) -> NoReturn:  # noqa: D102 - argparse's hook
        self.exit(2, f"{self.prog}: error: {_one_line(message)} (see {self.prog} --help)\n")


@functools.lru_cache(maxsize=1)
def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="ddff", description="Data-driven additive feedforward tuning.")
    p.add_argument("--version", action="version", version=f"ddff {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="run the paper's experiment on the digital twin")
    rep.add_argument("--out", default="out", help="output directory (default: out)")
    rep.add_argument("--seed", type=seed_flag, default=0, help="noise seed of the twin (default: 0)")
    rep.add_argument(
        "--order", type=int, default=FIR_ORDER, help=f"FIR order N of F_a (default: {FIR_ORDER}, the paper's)"
    )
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
    rep.add_argument(
        "--joint",
        action="store_true",
        help="also one fixed and one stroke-scheduled F_a for every move, validated on moves not learned "
        "from (docs/joint.md)",
    )
    rep.set_defaults(func=_reproduce)
    import importlib

    for name in _COMMAND_MODULES:
        importlib.import_module(f"ddff.{name}").add_parser(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ddff`` console script.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after ``ddff`` (default: the command line).

    Returns
    -------
    int
        0 on success, 2 for bad input (one line on stderr naming the flag, file or key),
        3 for an internal error (a bug: one line; ``DDFF_DEBUG=1`` shows the traceback),
        130 when interrupted.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    args = _parser().parse_args(argv)
    args.argv = argv

    def one_line(message, category, filename, lineno, file=None, line=None):  # noqa: ANN001
        print(f"ddff {args.command}: warning: {_one_line(message)}", file=sys.stderr)

    with warnings.catch_warnings():
        warnings.simplefilter("default")
        warnings.showwarning = one_line
        try:
            return int(args.func(args))
        except (CLIError, DDFFInputError) as exc:
            print(f"ddff {args.command}: error: {_one_line(exc)}", file=sys.stderr)
            return 2
        except OSError as exc:  # disk full, permissions changed under us ...
            where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
            print(f"ddff {args.command}: error:{where} {exc.strerror or exc}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            print(f"ddff {args.command}: interrupted (no output file was left half-written)", file=sys.stderr)
            return 130
        except Exception as exc:  # a bug in ddff: still one line, the traceback on request
            if os.environ.get("DDFF_DEBUG"):
                raise
            print(
                f"ddff {args.command}: internal error (a bug, please report it with DDFF_DEBUG=1 output): "
                f"{type(exc).__name__}: {_one_line(exc)}",
                file=sys.stderr,
            )
            return 3


def _one_line(exc: object) -> str:
    """The message of ``exc`` on one printable line.

    A path or value typed by the user may hold a newline or another line-breaking or
    control character (``\\x1e``, ``\\u2028``): newlines become spaces, the others their
    escape, so the message stays one line whatever came in.
    """
    text = " ".join(str(exc).splitlines())
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
