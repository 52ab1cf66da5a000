"""Shared pieces of the command-line tools (private).

File safety of the CLI (no command ever loses a user's file): every command checks its
paths before doing any work --

* :func:`input_file`: an input exists and is a regular file (or a symlink to one);
* :func:`output_file` / :func:`output_dir`: an output can be written (its directory
  exists and is writable; what is at the path is nothing, a regular file or a symlink
  to one -- see :mod:`ddff._io`);
* :func:`distinct_files`: no output is one of the command's inputs or another output
  (the same file after symlinks, also a hard link).

Each failure is one :class:`CLIError` line naming the flag(s).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import stat
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, TypeVar

from ._io import OutputPathError, file_kind, writable_target
from .errors import CLIError, DDFFInputError, UnstableLoopError

T = TypeVar("T")

__all__ = [
    "CLIError",
    "distinct_files",
    "flag_names",
    "from_flag",
    "seed_flag",
    "input_file",
    "output_dir",
    "output_file",
    "unstable_feedback",
    "written",
]


#: Largest --seed: numpy's generators take any integer; a seed is written into files and
#: read back as a JSON number, exact up to 2**53.
MAX_SEED = 2**53


def seed_flag(text: str) -> int:
    """argparse ``type=`` of every ``--seed``: an integer 0 .. :data:`MAX_SEED`.

    Parameters
    ----------
    text : str
        What the user typed.

    Returns
    -------
    int
    """
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be an integer 0..2**53, got {text!r}")
    return value


def from_flag(flag: str, read: Callable[..., T], *args: Any, **kwargs: Any) -> T:
    """``read(*args, **kwargs)``; an input error becomes one line that starts with ``flag``.

    ``from_flag("--data", load_run, path, dt=dt)``: "--data: data file run.csv: missing
    required column 'y_mot' ..." -- the user sees which of their arguments to fix.

    Parameters
    ----------
    flag : str
        The flag the user typed (``"--data"``).
    read : callable
        The library reader.
    *args, **kwargs
        Passed to ``read``.

    Returns
    -------
    object
        What ``read`` returns.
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

    Parameters
    ----------
    mapping : dict of str to str
        Library parameter name to the flag.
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


def _no_nul(path: object, flag: str) -> None:
    """No operating system accepts an empty path or a NUL character in one: say so, naming the flag."""
    if str(path) == "":
        raise CLIError(f"{flag}: an empty path")
    if "\x00" in str(path):
        raise CLIError(f"{flag} {str(path)!r}: a path cannot contain a NUL character")


def input_file(path: str, *, flag: str) -> str:
    """Check that the input ``path`` is an existing regular file (or a symlink to one).

    A directory says "is a directory, expected a file"; a FIFO or device is refused
    (reading it could block or never end).

    Parameters
    ----------
    path : str
        The path typed.
    flag : str
        Its flag, for the message (``"--data"``).

    Returns
    -------
    str
        ``path``.
    """
    _no_nul(path, flag)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        if os.path.islink(path):
            target = os.readlink(path)
            raise CLIError(f"{flag} {path}: not found (a symlink to {target}, which does not exist)") from None
        raise CLIError(f"{flag} {path}: not found") from None
    except OSError as exc:
        raise CLIError(f"{flag} {path}: cannot read ({exc.strerror})") from exc
    if stat.S_ISDIR(st.st_mode):
        raise CLIError(f"{flag} {path}: is a directory, expected a file")
    if not stat.S_ISREG(st.st_mode):
        raise CLIError(f"{flag} {path}: is {file_kind(st.st_mode)}, expected a regular file")
    return path


def output_file(path: str | Path, *, flag: str = "--out") -> Path:
    """Check that the file ``path`` can be written, before any work is done.

    Its directory (for a symlink: its target's) exists and is writable; what is at
    ``path`` is nothing, a regular writable file, or a symlink to one (written
    through). Nothing is written.

    Parameters
    ----------
    path : str or Path
        The path typed.
    flag : str
        Its flag, for the message (``"--out"``, ``"--plot"``, ``"PATH"``).

    Returns
    -------
    Path
        ``path``.
    """
    _no_nul(path, flag)
    out = Path(path)
    try:
        target, _ = writable_target(out)
    except OutputPathError as exc:
        raise CLIError(f"{flag} {path}: {exc.reason}") from exc
    _check_writable(target.parent, f"{flag} {path}: cannot write in {target.parent}")
    return out


def output_dir(path: str, *, flag: str = "--out", create: bool = True) -> Path:
    """Check that ``path`` is (or can be made) a writable directory; create it if asked.

    Parameters
    ----------
    path : str
        The path typed.
    flag : str
        Its flag, for the message.
    create : bool
        Create the directory (with its parents). False: only check that it could be
        (the nearest existing ancestor is a writable directory), so that a command
        refused later leaves nothing behind.

    Returns
    -------
    Path
        ``path``.
    """
    _no_nul(path, flag)
    out = Path(path)
    if os.path.exists(out) and not out.is_dir():
        raise CLIError(f"{flag} {path}: is {_kind(out)}, expected a directory")
    if not create:
        if out.is_dir():
            _check_writable(out, f"{flag} {path}: directory is not writable")
            return out
        ancestor = Path(os.path.abspath(out)).parent
        while not os.path.exists(ancestor) and ancestor != ancestor.parent:
            ancestor = ancestor.parent
        if not ancestor.is_dir():
            raise CLIError(f"{flag} {path}: cannot create directory ({ancestor} is {_kind(ancestor)})")
        _check_writable(ancestor, f"{flag} {path}: cannot create directory in {ancestor}")
        return out
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CLIError(f"{flag} {path}: cannot create directory ({exc.strerror})") from exc
    _check_writable(out, f"{flag} {path}: directory is not writable")
    return out


def distinct_files(outputs: Sequence[tuple[str, str | Path]], inputs: Sequence[tuple[str, str | Path | None]]) -> None:
    """Refuse an output that is one of the inputs or an earlier output, before any work.

    Two paths are the same file when :func:`os.path.samefile` says so (symlinks
    followed, hard links included) or when they resolve to the same path (an output
    that does not exist yet).

    Parameters
    ----------
    outputs : sequence of (flag, path)
        The files the command writes, each with the flag that names it.
    inputs : sequence of (flag, path or None)
        The files it reads (None: not given).

    Raises
    ------
    CLIError
        One line naming both flags.
    """
    seen: list[tuple[str, str | Path, str]] = [(f, p, "an input") for f, p in inputs if p is not None]
    for flag, out in outputs:
        for other_flag, other, what in seen:
            if _same_file(out, other):
                raise CLIError(
                    f"{flag} {out}: is the same file as {other_flag} {other}; refusing to overwrite {what}"
                )
        seen.append((flag, out, "another output"))


def written(write: Callable[[], T], path: str | Path, *, flag: str = "--out") -> T:
    """Run a library writer; a refused path or an OS error becomes one line naming ``flag``.

    Parameters
    ----------
    write : callable
        Writes the file (``lambda: save_run(out, ...)``).
    path : str or Path
        The path typed, for the message.
    flag : str
        Its flag.

    Returns
    -------
    object
        What ``write`` returns.
    """
    try:
        return write()
    except OutputPathError as exc:
        raise CLIError(f"{flag} {exc.path}: {exc.reason}") from exc
    except OSError as exc:
        # a directory (reproduce): name the file in it; a file: not the temporary file's name
        where = f" {exc.filename}" if exc.filename and Path(path).is_dir() else ""
        raise CLIError(f"{flag} {path}: cannot write{where} ({exc.strerror or exc})") from exc


def unstable_feedback(exc: UnstableLoopError, config: str | None) -> CLIError:
    """The one line for a controller that destabilizes the twin, naming what to fix.

    Parameters
    ----------
    exc : UnstableLoopError
        The library's error (it gives the largest closed-loop pole radius).
    config : str or None
        The ``--config`` typed (None: the built-in paper axis).

    Returns
    -------
    CLIError
        "--config axis.toml: fix [feedback]: its controller does not stabilize the twin: ..."
    """
    where = f"--config {config}" if config else "the default axis (no --config)"
    return CLIError(f"{where}: fix [feedback]: its controller does not stabilize the twin: {exc}")


def _same_file(a: str | Path, b: str | Path) -> bool:
    try:
        if os.path.samefile(a, b):
            return True
    except OSError:
        pass
    try:
        return Path(a).resolve() == Path(b).resolve()
    except (OSError, RuntimeError):  # a symlink loop
        return False


def _kind(path: Path) -> str:
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return "not a directory"
    return "a file" if stat.S_ISREG(mode) else file_kind(mode)


def _check_writable(directory: Path, message: str) -> None:
    """Create and remove a uniquely named empty file in ``directory``; an OS error becomes ``message (reason)``.

    The probe is created exclusively (``mkstemp``), so it can never replace a file of
    the user's.
    """
    try:
        fd, probe = tempfile.mkstemp(dir=directory, prefix=".ddff-write-test.")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise CLIError(f"{message} ({exc.strerror})") from exc
