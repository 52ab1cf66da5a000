"""``ddff sweep``: a robustness study of the config's axis over its plant spread."""

from __future__ import annotations

import argparse
import contextlib
import math
import os
from pathlib import Path
from typing import Any

from ._cliutil import CLIError, from_flag, input_file, output_dir, seed_flag

__all__ = ["add_parser"]

#: Most draws of one study: a sweep keeps every record in memory (a few kB per draw and
#: condition), and a typo such as ``--draws 10000000000`` must be refused, not run out of memory.
MAX_DRAWS = 1_000_000
#: Largest ``--noise-rad``: 1 rad RMS is a thousand strokes; far above it the noise samples
#: overflow and a study stops at its first stable draw, after the draws before it were kept.
MAX_NOISE_RAD = 1.0


def _missing_dirs(path: Path) -> list[Path]:
    """``path`` and those of its ancestors that do not exist yet, deepest first."""
    out = []
    p = Path(os.path.abspath(path))
    while not os.path.lexists(p) and p != p.parent:
        out.append(p)
        p = p.parent
    return out


def _sweep(args: argparse.Namespace) -> int:
    from .config import load_config
    from .errors import DDFFInputError
    from .sweep import sweep

    input_file(args.config, flag="--config")
    if args.draws < 1:
        raise CLIError(f"--draws must be an integer >= 1, got {args.draws}")
    if args.draws > MAX_DRAWS:
        raise CLIError(f"--draws must be at most {MAX_DRAWS} (a study keeps every record in memory), got {args.draws}")
    if args.workers < 1:
        raise CLIError(f"--workers must be an integer >= 1, got {args.workers}")
    if args.noise_rad is not None and not (math.isfinite(args.noise_rad) and 0 <= args.noise_rad <= MAX_NOISE_RAD):
        raise CLIError(f"--noise-rad must be a number from 0 to {MAX_NOISE_RAD:g} (rad RMS), got {args.noise_rad}")
    if args.scheduler is not None and not args.scheduler.strip():
        raise CLIError(f"--scheduler must be the address of a Dask scheduler (tcp://host:port), got {args.scheduler!r}")
    cfg = from_flag("--config", load_config, args.config)
    out = output_dir(args.out, create=False)  # made by the sweep, removed again if it fails at once
    made = _missing_dirs(out)
    try:
        res = sweep(
            cfg,
            draws=args.draws,
            seed=args.seed,
            out=out,
            noise_rad=args.noise_rad,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=True,
        )
    except BaseException as exc:
        for d in made:  # the parents of a new --out made for a study that failed: removed again if empty
            with contextlib.suppress(OSError):
                d.rmdir()
        if isinstance(exc, DDFFInputError):
            text = str(exc).replace("scheduler", "--scheduler", 1) if "scheduler" in str(exc) else str(exc)
            raise CLIError(text) from exc
        raise
    s = res.summary

    def pct(x: Any) -> str:
        return "  —  " if x is None else f"{100 * x:5.1f} %"

    print(f"{s['draws']} draws, {s['stable']} stable, {s['unstable']} unstable (seed {s['seed']})")
    print("                 model FF   one run   two runs")
    for label, block in (("safe (ddff)", s["success"]), ("paper", s["paper"])):
        print(f"  {label:<14} {pct(block['ff_only'])}   {pct(block['one_run'])}  {pct(block['two_runs'])}")
    for name, c in s["by_condition"].items():
        print(f"  safe, {name:<8} {pct(c['ff_only'])}   {pct(c['one_run'])}  {pct(c['two_runs'])}")
    print(f"wrote {res.files['draws']}, {res.files['summary']}, {res.files['report']}")
    return 0


def add_parser(sub: Any) -> None:
    """Register ``sweep``."""
    p = sub.add_parser("sweep", help="robustness study: draw plants around the twin, design and validate on each")
    p.add_argument("--config", required=True, help="axis config ([sweep] spread, [design], [actuator], conditions)")
    p.add_argument("--draws", type=int, required=True, help="number of plants drawn")
    p.add_argument("--seed", type=seed_flag, default=0, help="seed: draw i depends only on (seed, i) (default 0)")
    p.add_argument("--out", required=True, help="directory: draws.jsonl, summary.json, report.html (resumed)")
    p.add_argument("--noise-rad", type=float, help="RMS of the encoder and mirror noise, rad (default: the twin's)")
    p.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    p.add_argument("--scheduler", help="a Dask scheduler's address (tcp://host:8786): run the draws there")
    p.set_defaults(func=_sweep)
