"""Shared pieces of the command-line tools (private)."""

from __future__ import annotations

import contextlib
import re
from collections.abc import Iterator
from pathlib import Path

from .errors import CLIError, DDFFInputError

__all__ = ["CLIError", "flag_names", "output_dir", "output_file"]


@contextlib.contextmanager
def flag_names(mapping: dict[str, str]) -> Iterator[None]:
    """Report a library error in the user's words: parameter names become the flags typed.

    ``with flag_names({"n_periods": "--periods"}): measure_frf(..., n_periods=k)`` turns
    "n_periods must be an integer >= 2, got 1" into "--periods must be ...". Only whole
    words at the start of the message or after a space are replaced.
    """
    try:
        yield
    except DDFFInputError as exc:
        text = str(exc)
        for name, flag in mapping.items():
            text = re.sub(rf"(^|(?<=[\s(]))({re.escape(name)})(?=[\s=\[:,)]|$)", flag, text)
        if text == str(exc):
            raise
        raise CLIError(text) from exc


def output_dir(path: str, *, flag: str = "--out") -> Path:
    """Create ``path`` if needed and check it is writable."""
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CLIError(f"{flag} {path}: cannot create directory ({exc.strerror})") from exc
    probe = out / ".ddff-write-test"
    try:
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise CLIError(f"{flag} {path}: directory is not writable ({exc.strerror})") from exc
    return out


def output_file(path: str, *, flag: str = "--out") -> Path:
    """Check that the file ``path`` can be written (its directory exists and is writable)."""
    out = Path(path)
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise CLIError(f"{flag} {path}: directory {parent} does not exist")
    if out.is_dir():
        raise CLIError(f"{flag} {path}: is a directory, expected a file name")
    probe = parent / f".{out.name}.ddff-write-test"
    try:
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise CLIError(f"{flag} {path}: cannot write in {parent} ({exc.strerror})") from exc
    return out
