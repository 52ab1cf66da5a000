"""Writing files without ever leaving a partial one (private).

The one writer of every file ddff produces (results, reports, runs, FA.json, headers,
configs, FRF files, figures): the data go to a temporary file in the target's
directory, which is flushed to disk and renamed over the target only once it is
complete. Whatever interrupts the write (an exception, Ctrl-C, a full disk), the target
holds its old content or the new one, never a part, and the temporary file is removed.

What is at the path decides what happens:

* nothing: a new regular file with the usual permissions (``0o666`` less the umask;
  the kernel applies the umask and any default ACL of the directory);
* a regular file: it is replaced; the new file keeps its permission bits (and, where
  allowed, its owner and group). A read-only file is refused, not replaced;
* a symlink: written through -- the link stays a link and the file it points to gets
  the new content (the temporary file lives in the target's directory). A dangling
  symlink creates its target when the target's directory exists;
* anything else (a directory, FIFO, socket, device node): refused.

Refusals are :class:`~ddff.errors.DDFFInputError` naming the path and the reason,
raised before anything is written.

A command that writes several files (an identified config and its plot, the two FRF
files of a measurement) writes them inside :func:`all_or_none`: each file is staged as
above, and the renames happen only once every file is complete, so a failure while
writing any of them (a full disk, an error, Ctrl-C) leaves every target as it was.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import secrets
import stat
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

from ._checks import checked_api
from .errors import OutputPathError

__all__ = ["OutputPathError", "all_or_none", "file_kind", "writable_target", "write_atomic", "write_atomic_with"]

#: The staged writes of the innermost :func:`all_or_none` (None outside one): (temp, target).
_STAGED: contextvars.ContextVar[list[tuple[str, Path]] | None] = contextvars.ContextVar("ddff_staged", default=None)

_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
)


def file_kind(mode: int) -> str:
    """What a non-regular ``st_mode`` is, in words ("a directory", "a FIFO (named pipe)"...).

    Parameters
    ----------
    mode : int
        ``st_mode`` of :func:`os.stat`.

    Returns
    -------
    str
    """
    for test, name in _KINDS:
        if test(mode):
            return name
    return "a special file"


def writable_target(path: str | os.PathLike[str]) -> tuple[Path, os.stat_result | None]:
    """The file a write to ``path`` replaces or creates, symlinks followed, and its stat.

    Parameters
    ----------
    path : str or os.PathLike
        The path the caller was given.

    Returns
    -------
    target : Path
        ``path`` with every symlink resolved (for a dangling symlink: the file it
        points to).
    st : os.stat_result or None
        The target's stat; None when it does not exist yet.

    Raises
    ------
    OutputPathError
        The target exists and is not a regular file, is read-only, or its directory
        does not exist (naming the symlink's target when ``path`` is one); its
        ``reason`` says which, in words that follow the path.
    """
    given = Path(path)
    target = Path(os.path.realpath(given))
    is_ = f"is a symlink to {target}, which is" if os.path.islink(given) else "is"
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    except NotADirectoryError as exc:
        raise OutputPathError(given, f"{_not_a_directory(target)} is not a directory") from exc
    except OSError as exc:
        raise OutputPathError(given, f"cannot be written ({exc.strerror})") from exc
    if st is None:
        if os.path.islink(target):
            raise OutputPathError(given, "is a symlink loop")
        if not target.parent.is_dir():
            if os.path.islink(given):
                raise OutputPathError(given, f"is a symlink to {target}, whose directory does not exist")
            raise OutputPathError(given, f"directory {given.parent} does not exist")
        return target, None
    if stat.S_ISDIR(st.st_mode):
        raise OutputPathError(given, f"{is_} a directory, expected a file name")
    if not stat.S_ISREG(st.st_mode):
        raise OutputPathError(given, f"{is_} {file_kind(st.st_mode)}, not a regular file")
    if not os.access(target, os.W_OK) or not st.st_mode & 0o222:  # (root may write any file: the bits say)
        raise OutputPathError(given, f"{is_} a read-only file (not replaced)")
    return target, st


def _not_a_directory(path: Path) -> Path:
    """The first ancestor of ``path`` that exists (and so, for ENOTDIR, is not a directory)."""
    parent = path.parent
    while not os.path.lexists(parent) and parent != parent.parent:
        parent = parent.parent
    return parent


def write_atomic(path: str | os.PathLike[str], data: str | bytes) -> Path:
    """Write ``data`` to ``path`` via a temporary file and a rename (no partial files).

    The temporary file is created in the target's directory, fsynced, and renamed over
    the target; then the directory is fsynced (best effort). A symlink is written
    through; see the module docstring for what happens with what is at ``path``.

    Parameters
    ----------
    path : str or os.PathLike
        Target file; its directory must exist. An existing regular file is replaced
        and keeps its permission bits; a new one gets ``0o666`` less the umask.
    data : str or bytes
        File content: text is written UTF-8 encoded, bytes as they are.

    Returns
    -------
    Path
        ``path`` as a :class:`pathlib.Path`.

    Raises
    ------
    OutputPathError
        A :class:`~ddff.errors.DDFFInputError`: ``path`` is a directory, FIFO, socket
        or device, a read-only file, or its directory does not exist; nothing is
        written.
    OSError
        The operating system refused the write (permissions, disk full...); the target
        is unchanged.
    """
    if isinstance(data, bytes):
        return write_atomic_with(path, lambda fh: fh.write(data))
    return write_atomic_with(path, lambda fh: fh.write(data), text=True)


def write_atomic_with(
    path: str | os.PathLike[str], write: Callable[[IO[Any]], object], *, text: bool = False
) -> Path:
    """Like :func:`write_atomic`, the content written by ``write(file_object)``.

    For writers that want a file object (``fig.savefig(fh, format="png")``).

    Parameters
    ----------
    path : str or os.PathLike
        Target file, as for :func:`write_atomic`.
    write : callable
        Called once with the temporary file opened for writing; whatever it raises
        leaves the target unchanged.
    text : bool
        Open the file in text mode (UTF-8) instead of binary.

    Returns
    -------
    Path
        ``path`` as a :class:`pathlib.Path`.
    """
    path = Path(path)
    target, st = writable_target(path)
    fd, tmp = _create_temp(target, st)
    try:
        with os.fdopen(fd, "w" if text else "wb", **({"encoding": "utf-8"} if text else {})) as fh:
            fd = -1  # the file object owns it now
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        staged = _STAGED.get()
        if staged is not None:  # renamed when the group is complete
            staged.append((tmp, target))
            return path
        os.replace(tmp, target)
    except BaseException:
        if fd >= 0:
            os.close(fd)
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    _fsync_dir(target.parent)
    return path


@contextlib.contextmanager
def all_or_none() -> Iterator[None]:
    """Every :func:`write_atomic` / :func:`write_atomic_with` inside: all renamed at the end, or none.

    The files are written and flushed to their temporary names as the calls come; the
    renames over the targets happen once the block has completed without an exception.
    An exception in the block (a write that fails, any error) removes every staged
    temporary file: no target is changed. Blocks nest (the innermost collects).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from ddff._io import all_or_none, write_atomic
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> try:
    ...     with all_or_none():
    ...         _ = write_atomic(d / "a.txt", "a")
    ...         raise OSError("disk full")
    ... except OSError:
    ...     pass
    >>> sorted(p.name for p in d.iterdir())
    []
    """
    staged: list[tuple[str, Path]] = []
    token = _STAGED.set(staged)
    try:
        yield
    except BaseException:
        _STAGED.reset(token)
        for tmp, _ in staged:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        raise
    _STAGED.reset(token)
    for k, (tmp, target) in enumerate(staged):
        try:
            os.replace(tmp, target)
        except BaseException:
            for rest, _ in staged[k:]:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(rest)
            raise
    for directory in {target.parent for _, target in staged}:
        _fsync_dir(directory)


def _create_temp(target: Path, st: os.stat_result | None) -> tuple[int, str]:
    """Create ``.NAME.RANDOM.tmp`` next to ``target`` (exclusively); (fd, its path).

    A new file is created with mode 0o666 and the kernel applies the umask (and a
    default ACL), so no process-wide umask has to be read. A replacement is created
    0o600 and then given the old file's permission bits and, where allowed, owner.
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
    flags |= getattr(os, "O_NOFOLLOW", 0)
    for _ in range(100):
        tmp = str(target.parent / f".{target.name}.{secrets.token_hex(4)}.tmp")
        try:
            fd = os.open(tmp, flags, 0o666 if st is None else 0o600)
        except FileExistsError:
            continue
        break
    else:  # pragma: no cover - 100 collisions of 32 random bits
        raise FileExistsError(f"cannot create a temporary file next to {target}")
    if st is not None:
        try:
            if hasattr(os, "fchown") and (st.st_uid, st.st_gid) != _owner(fd):
                try:
                    os.fchown(fd, st.st_uid, st.st_gid)
                except OSError:
                    pass  # not allowed to give it the old owner: keep ours
            if hasattr(os, "fchmod"):
                os.fchmod(fd, stat.S_IMODE(st.st_mode))
            else:  # pragma: no cover - Windows before Python 3.13
                os.chmod(tmp, stat.S_IMODE(st.st_mode))
        except BaseException:
            os.close(fd)
            os.unlink(tmp)
            raise
    return fd, tmp


def _owner(fd: int) -> tuple[int, int]:
    s = os.fstat(fd)
    return s.st_uid, s.st_gid


def _fsync_dir(directory: Path) -> None:
    """Flush the directory entry of the rename to disk (best effort: not everywhere possible)."""
    try:
        dfd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(dfd)
    except OSError:
        pass
    finally:
        os.close(dfd)


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
