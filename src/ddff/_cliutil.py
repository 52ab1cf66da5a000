"""Shared pieces of the command-line tools (private)."""

from __future__ import annotations

import contextlib
import re
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

from .errors import CLIError, DDFFInputError

T = TypeVar("T")

__all__ = ["CLIError", "flag_names", "from_flag", "output_dir", "output_file"]


def from_flag(flag: str, read: Callable[..., T], *args: Any, **kwargs: Any) -> T:
    """``read(*args, **kwargs)``; an input error becomes one line that starts with ``flag``.

    ``from_flag("--data", load_run, path, dt=dt)``: "--data: data file run.csv: missing
    required column 'y_mot' ..." -- the user sees which of their arguments to fix.
    """
    try:
        return read(*args, **kwargs)
    except DDFFInputError as exc:
        raise CLIError(f"{flag}: {exc}") from exc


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
    _check_writable(out / ".ddff-write-test", f"{flag} {path}: directory is not writable")
    return out


def output_file(path: str, *, flag: str = "--out") -> Path:
    """Check that the file ``path`` can be written (its directory exists and is writable)."""
    out = Path(path)
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise CLIError(f"{flag} {path}: directory {parent} does not exist")
    if out.is_dir():
        raise CLIError(f"{flag} {path}: is a directory, expected a file name")
    _check_writable(parent / f".{out.name}.ddff-write-test", f"{flag} {path}: cannot write in {parent}")
    return out


def _check_writable(probe: Path, message: str) -> None:
    """Create and remove the empty file ``probe``; an OS error becomes ``message (reason)``."""
    try:
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise CLIError(f"{message} ({exc.strerror})") from exc
