"""Measured runs in and out: CSV (with a header), NPZ and MAT files.

Columns (1-D, one value per sample, SI units): ``r`` and ``y_mot`` are required;
``r_prime``, ``u_mff``, ``u``, ``y_mir`` and ``t`` (s) are optional. The sample time
comes from the axis config or from ``t``; when both are given they must agree.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._checks import as_path
from ._io import write_atomic
from .errors import DataFileError

__all__ = ["MeasuredRun", "load_run", "save_run", "REQUIRED_COLUMNS", "OPTIONAL_COLUMNS"]

REQUIRED_COLUMNS = ("r", "y_mot")
OPTIONAL_COLUMNS = ("r_prime", "u_mff", "u", "y_mir", "t")
_ALL = REQUIRED_COLUMNS + OPTIONAL_COLUMNS


@dataclass(frozen=True, eq=False)
class MeasuredRun:
    """One positioning run: signals as 1-D float arrays of equal length.

    Attributes
    ----------
    signals : dict of str to ndarray
        ``r`` and ``y_mot`` always; any of ``r_prime, u_mff, u, y_mir, t``.
    dt : float
        Sample time in s.
    source : str, default "<memory>"
        Where the run came from (a file name); used in error messages.
    meta : dict of str to str, default {}
        Header metadata: the ``# key: value`` comment lines of a CSV file.
    ignored : tuple of str, default ()
        Names of the file's columns that are not ddff signals (kept out of
        ``signals``).

    Raises
    ------
    DataFileError
        A required column missing, an unknown column, a column that is not a finite
        1-D float array, unequal lengths, or ``dt`` not finite and > 0.
    """

    signals: dict[str, np.ndarray]
    dt: float
    source: str = "<memory>"
    meta: dict[str, str] = field(default_factory=dict)
    ignored: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for name in REQUIRED_COLUMNS:
            if name not in self.signals:
                raise DataFileError(f"{self.source}: missing required column {name!r}")
        n = None
        for name, v in self.signals.items():
            if name not in _ALL:
                raise DataFileError(f"{self.source}: unknown column {name!r} (known: {', '.join(_ALL)})")
            if not isinstance(v, np.ndarray) or v.dtype != float:
                raise DataFileError(f"{self.source}: column {name!r} must be a float array")
            if v.ndim != 1:
                raise DataFileError(f"{self.source}: column {name!r} must be 1-D, got shape {v.shape}")
            bad = ~np.isfinite(v)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise DataFileError(f"{self.source}: column {name!r} is not finite at sample {i} ({v[i]!r})")
            if n is None:
                n = v.size
            elif v.size != n:
                raise DataFileError(
                    f"{self.source}: column {name!r} has {v.size} samples but 'r' has {self.signals['r'].size}"
                )
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise DataFileError(f"{self.source}: sample time must be > 0, got {self.dt!r}")

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]

    def get(self, name: str) -> np.ndarray | None:
        """A column or None.

        Parameters
        ----------
        name : str
            Column name, e.g. ``"y_mir"``.

        Returns
        -------
        ndarray or None
            The column, or None when the run does not have it.
        """
        return self.signals.get(name)

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return self.signals["r"].size

    def require_length(self, n: int, why: str) -> None:
        """Raise unless the run has at least ``n`` samples.

        Parameters
        ----------
        n : int
            Minimum number of samples needed.
        why : str
            What needs them (e.g. ``"the window (0, 499)"``), for the error message.

        Raises
        ------
        DataFileError
            If ``n_samples < n``.
        """
        if self.n_samples < n:
            raise DataFileError(f"{self.source}: has {self.n_samples} samples, {why} needs at least {n}")


def _dt_from(t: np.ndarray | None, dt: float | None, source: str) -> float:
    if t is None:
        if dt is None:
            raise DataFileError(f"{source}: no sample time: give a 't' column or the config's axis.dt_s")
        return dt
    if t.size < 2:
        raise DataFileError(f"{source}: column 't' needs at least 2 samples")
    steps = np.diff(t)
    dt_t = float(np.median(steps))
    if dt_t <= 0 or np.max(np.abs(steps - dt_t)) > 1e-6 * dt_t + 1e-12:
        raise DataFileError(
            f"{source}: column 't' is not uniformly sampled (steps {steps.min():.6g}..{steps.max():.6g} s)"
        )
    if dt is not None and not math.isclose(dt_t, dt, rel_tol=1e-6):
        raise DataFileError(
            f"{source}: column 't' has sample time {dt_t:.9g} s but the config says {dt:.9g} s"
        )
    return dt if dt is not None else dt_t


def _read_csv(path: Path) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    text = path.read_text(encoding="utf-8")
    meta = {}
    body = []
    for line in text.splitlines():
        if line.startswith("#"):
            if ":" in line:
                k, v = line[1:].split(":", 1)
                meta[k.strip()] = v.strip()
            continue
        if line.strip():
            body.append(line)
    if not body:
        raise DataFileError(f"{path}: empty CSV file")
    rows = list(csv.reader(io.StringIO("\n".join(body))))
    header = [h.strip() for h in rows[0]]
    if len(set(header)) != len(header):
        raise DataFileError(f"{path}: duplicate column names in the header {header}")
    cols: dict[str, list[float]] = {h: [] for h in header}
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise DataFileError(f"{path}: line {i} has {len(row)} fields, the header has {len(header)}")
        for h, v in zip(header, row, strict=True):
            try:
                cols[h].append(float(v))
            except ValueError as exc:
                raise DataFileError(f"{path}: line {i}, column {h!r}: not a number ({v.strip()!r})") from exc
    return {h: np.asarray(v, dtype=float) for h, v in cols.items()}, meta


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        return {
            k: np.asarray(z[k], dtype=float).ravel()
            if z[k].ndim == 2 and 1 in z[k].shape
            else np.asarray(z[k], dtype=float)
            for k in z.files
        }


def _read_mat(path: Path) -> dict[str, np.ndarray]:
    from scipy.io import loadmat

    raw = loadmat(path)
    out = {}
    for k, v in raw.items():
        if k.startswith("__"):
            continue
        a = np.asarray(v, dtype=float)
        out[k] = a.ravel() if a.ndim == 2 and 1 in a.shape else a
    return out


def load_run(path: str | Path, *, dt: float | None = None) -> MeasuredRun:
    """Read a run from CSV, NPZ or MAT (by extension) and validate it.

    Parameters
    ----------
    path : str or Path
        ``.csv`` (header row of column names; ``#`` lines are comments),
        ``.npz`` (one array per column) or ``.mat`` (one variable per column).
    dt : float, optional
        Sample time in s (from the axis config); checked against a ``t`` column.

    Raises
    ------
    DataFileError
        Missing file, unknown format, missing column, non-finite value, unequal
        lengths, sample time missing or inconsistent. Columns with other names (a
        drive's current, velocity ...) are kept out and listed in ``.ignored``.
    """
    p = as_path("path", path)
    if not p.is_file():
        raise DataFileError(f"data file {path}: not found")
    ext = p.suffix.lower()
    meta: dict[str, str] = {}
    try:
        if ext == ".csv":
            cols, meta = _read_csv(p)
        elif ext == ".npz":
            cols = _read_npz(p)
        elif ext == ".mat":
            cols = _read_mat(p)
        else:
            raise DataFileError(f"data file {path}: unknown format {ext!r}; use .csv, .npz or .mat")
    except (OSError, ValueError) as exc:
        if isinstance(exc, DataFileError):
            raise
        raise DataFileError(f"data file {path}: cannot read ({exc})") from exc
    known = {k: v for k, v in cols.items() if k in _ALL}
    ignored = tuple(k for k in cols if k not in _ALL)
    for name in REQUIRED_COLUMNS:
        if name not in known:
            raise DataFileError(
                f"data file {path}: missing required column {name!r} (columns found: {', '.join(cols) or 'none'})"
            )
    run_dt = _dt_from(known.get("t"), dt, str(p))
    return MeasuredRun(known, run_dt, str(p), meta, ignored)


def save_run(path: str | Path, signals: dict[str, np.ndarray], *, dt: float, comment: str = "") -> Path:
    """Write a run as CSV with a ``t`` column (atomically: no partial file on error).

    The file reads back with :func:`load_run`; values are written at full double
    precision.

    Parameters
    ----------
    path : str or os.PathLike
        Target CSV file; its directory must exist. An existing file is replaced.
    signals : dict of str to ndarray
        The columns, 1-D float arrays of equal length: ``r`` and ``y_mot`` required,
        any of ``r_prime, u_mff, u, y_mir`` optional (SI units). A ``t`` entry
        replaces the generated time column.
    dt : float
        Sample time in s, > 0: the ``t`` column is ``k * dt``.
    comment : str, default ""
        Text written as leading ``#`` comment lines (one per line); ``key: value``
        lines come back as :attr:`MeasuredRun.meta`.

    Returns
    -------
    Path
        ``path`` as a :class:`pathlib.Path`.

    Raises
    ------
    DataFileError
        If the signals do not form a valid :class:`MeasuredRun` (nothing is written).
    """
    cols = {"t": np.arange(len(signals["r"])) * dt, **signals}
    run = MeasuredRun(dict(cols), dt, str(path))  # validates before anything is written
    names = list(run.signals)
    buf = io.StringIO()
    for line in comment.splitlines():
        buf.write(f"# {line}\n")
    buf.write(",".join(names) + "\n")
    data = np.column_stack([run.signals[n] for n in names])
    for row in data:
        buf.write(",".join(repr(float(v)) for v in row) + "\n")
    return write_atomic(Path(path), buf.getvalue())
