"""Writing files without ever leaving a partial one (private).

The one writer of every file ddff produces (results, reports, runs, FA.json, headers,
configs): the data go to a temporary file in the target's directory, which is renamed
over the target only once it is complete.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["write_atomic"]


def write_atomic(path: Path, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` via a temporary file and a rename (no partial files).

    Parameters
    ----------
    path : str or os.PathLike
        Target file; its directory must exist. An existing file is replaced.
    data : str or bytes
        File content: text is written UTF-8 encoded, bytes as they are.

    Returns
    -------
    Path
        ``path`` as a :class:`pathlib.Path`.
    """
    path = Path(path)
    mode = "wb" if isinstance(data, bytes) else "w"
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode, **({} if isinstance(data, bytes) else {"encoding": "utf-8"})) as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path
