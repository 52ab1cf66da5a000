"""Measured runs in and out: CSV (with a header), NPZ and MAT files.

Columns (1-D, one value per sample, SI units): ``r`` and ``y_mot`` are required;
``r_prime``, ``u_mff``, ``u``, ``y_mir``, ``t`` (s) and, for the ``"filters"`` structure,
``x`` (the trajectory), ``u_ff`` and ``fa_input`` are optional. The sample time
comes from the axis config or from ``t``; when both are given they must agree. A run
needs at least 2 samples. Columns with other names (a drive's current, a status text,
a MATLAB struct ...) are not read: they are listed in :attr:`MeasuredRun.ignored`.

Reading is strict: every problem is a :class:`~ddff.errors.DataFileError`, one line
naming the file, the line and column (CSV) or the variable (NPZ, MAT), what was
expected and what came.

CSV files
    UTF-8 text (a leading byte-order mark is dropped; UTF-16 and other encodings are
    refused). ``#`` lines are comments, ``# key: value`` lines become
    :attr:`MeasuredRun.meta`; blank lines are skipped. The first other line is the
    header of column names (none empty, none twice). The separator is the one the
    header uses: ``,``, ``;`` or a tab (a header mixing them is refused).

    *Decimal commas* (``0,5``) are read in ``;``- and tab-separated files, the usual
    European spreadsheet export, when the file's numbers use them consistently: a
    file holding both ``0,5`` and ``1.5`` in its ddff columns is refused (``1.234``
    could be a thousands grouping), as is a number with two commas or with a comma and
    a point. In a comma-separated file a comma inside a number is ambiguous
    (``"1,234"`` is a thousands grouping in US exports) and is refused; a data line
    with more fields than the header gets a hint at unquoted decimal commas.

    A separator at the end of the header and the data lines (``r,y_mot,``) is ignored;
    a data line with an extra empty last field under a header without one is refused.
    A line of separators only (``;;;``) counts as blank. Every value must be a finite
    number: ``nan``, ``inf`` and numbers beyond the double range (``1e400``) are
    refused naming the line and column.

NPZ files
    A zip archive of ``.npy`` arrays, as :func:`numpy.savez` writes it; read without
    unpickling (object arrays are refused).

MAT files
    MATLAB v4 to v7 (``save -v7``), read by :func:`scipy.io.loadmat`; v7.3 (HDF5) is
    not supported. Each column is one numeric variable: a struct, cell array, text or
    sparse matrix under a ddff column name is refused.

In NPZ and MAT files a column is a vector: shape ``(N,)``, ``(N, 1)``, ``(1, N)`` or
any shape with one dimension other than 1. Integer and float16/32 arrays are converted
to float64; a complex array is accepted only when its imaginary part is exactly zero;
boolean, text and other arrays are refused.

The ``t`` column
    Only its steps matter (it may start anywhere). Each value is taken to be good to
    ``e = eps max|t| / 2`` for a float array of machine epsilon ``eps`` (so a float32
    ``t`` is fine), and for CSV text to half a unit in the last significant digit of
    the largest value as written (``t`` written with 6 digits is judged at that
    resolution), or at float32 resolution when every value is exactly a float32 (a
    float32 column printed in full, ``%.9g``). Steps within ``1e-6`` of the median step always pass; larger
    deviations up to ``4 e`` (what the precision explains) pass unless ``4 e`` exceeds
    a quarter step -- a column too coarse to resolve a step is refused -- and beyond
    ``4 e`` the column is refused as not uniformly sampled. The sample time is the
    mean step ``(t[-1] - t[0]) / (n - 1)`` (good to ``2 e / (n - 1)``, far better
    than one step of a float32 column); against the config's ``dt_s`` it must agree
    to ``max(1e-6 dt_s, 2 e / (n - 1))``.

What cannot be detected
    Without a ``t`` column the file holds only numbers per sample: a config with the
    wrong ``axis.dt_s`` (a run logged at 10 kHz read with ``dt_s = 20e-6``) is accepted
    and the design is silently wrong. Record ``t`` to have the sample time checked.
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
import stat
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._checks import as_path, checked_api, integer, positive_float
from ._io import write_atomic
from ._textparse import RUN_CELL, number_cell
from .errors import DataFileError, DDFFInputError

__all__ = ["MeasuredRun", "load_run", "save_run", "REQUIRED_COLUMNS", "OPTIONAL_COLUMNS", "RUN_FORMATS"]

#: File suffixes of run files, each a format (:func:`load_run` reads them, :func:`save_run` writes them).
RUN_FORMATS = (".csv", ".npz", ".mat")

REQUIRED_COLUMNS = ("r", "y_mot")
OPTIONAL_COLUMNS = ("r_prime", "u_mff", "u", "y_mir", "t", "x", "u_ff", "fa_input")
_ALL = REQUIRED_COLUMNS + OPTIONAL_COLUMNS


@dataclass(frozen=True, eq=False)
class MeasuredRun:
    """One positioning run: signals as 1-D float arrays of equal length.

    Attributes
    ----------
    signals : dict of str to ndarray
        ``r`` and ``y_mot`` always; any of ``r_prime, u_mff, u, y_mir, t, x, u_ff, fa_input``.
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
        if not isinstance(self.signals, dict):
            raise DataFileError(
                f"{self.source}: signals must be a dict of column name to 1-D float array, "
                f"got {type(self.signals).__name__}"
            )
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
                raise DataFileError(f"{self.source}: column {name!r} is not finite at sample {i} ({float(v[i])!r})")
            if n is None:
                n = v.size
            elif v.size != n:
                raise DataFileError(
                    f"{self.source}: column {name!r} has {v.size} samples but 'r' has {self.signals['r'].size}"
                )
        dt = self.dt
        if isinstance(dt, (bool, str, bytes)) or not isinstance(dt, (int, float, np.integer, np.floating)):
            raise DataFileError(f"{self.source}: sample time must be a number > 0, got {type(dt).__name__} {dt!r}")
        if not (math.isfinite(dt) and dt > 0):
            raise DataFileError(f"{self.source}: sample time must be > 0, got {dt!r}")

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
        if not isinstance(name, str):
            raise DDFFInputError(f"name must be a column name (str), got {type(name).__name__} {name!r}")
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
        n = integer("n", n, minimum=0)
        if self.n_samples < n:
            raise DataFileError(f"{self.source}: has {self.n_samples} samples, {why} needs at least {n}")


# ----------------------------------------------------------------------------- files
def read_input_file(path: Path, label: str, error: type[DDFFInputError], *, binary: bool = False) -> str | bytes:
    """The content of the input file ``path``, or ``error`` saying in one line why not.

    The one reader of ddff's input files (runs, FA.json, configs, FRF files): a missing
    path, a directory or other non-regular file, an OS error, and for text a content
    that is not UTF-8 (a leading byte-order mark is dropped) or holds NUL bytes, each
    raise ``error`` with a message starting with ``label``.

    Parameters
    ----------
    path : Path
        The file to read.
    label : str
        How messages name the file, e.g. ``"data file run.csv"``.
    error : type
        The :class:`~ddff.errors.DDFFInputError` subclass to raise.
    binary : bool, default False
        Return the raw bytes instead of decoded text.

    Returns
    -------
    str or bytes
        The text (``binary=False``) or the bytes of the file.
    """
    _check_regular_file(path, label, error)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise error(f"{label}: cannot read ({exc.strerror or exc})") from exc
    if binary:
        return raw
    for bom, name in _OTHER_BOMS:
        if raw.startswith(bom):
            mark = bom.hex(" ").upper()
            raise error(f"{label}: {name} text (byte-order mark {mark}), expected UTF-8; save it as UTF-8")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise error(
            f"{label}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start}, line {line}); "
            "save it as UTF-8"
        ) from exc
    if "\x00" in text:
        at = text.index("\x00")
        raise error(f"{label}: holds a NUL byte (line {text.count(chr(10), 0, at) + 1}): a binary file, not text")
    return text


def _check_regular_file(path: Path, label: str, error: type[DDFFInputError]) -> None:
    try:
        st = os.stat(path)
    except FileNotFoundError as exc:
        raise error(f"{label}: not found") from exc
    except (OSError, ValueError) as exc:  # ENAMETOOLONG, EACCES on a parent, NUL in the name
        raise error(f"{label}: cannot access ({getattr(exc, 'strerror', None) or exc})") from exc
    if stat.S_ISDIR(st.st_mode):
        raise error(f"{label}: is a directory, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{label}: not a regular file (a device, FIFO or socket)")


_OTHER_BOMS = (
    (b"\x00\x00\xfe\xff", "UTF-32"),
    (b"\xff\xfe\x00\x00", "UTF-32"),
    (b"\xfe\xff", "UTF-16"),
    (b"\xff\xfe", "UTF-16"),
)


def _one_line(exc: BaseException, limit: int = 160) -> str:
    """``Type: message`` of an exception from a third-party parser, on one short line."""
    text = " ".join(f"{type(exc).__name__}: {exc}".split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


# ----------------------------------------------------------------------------- the t column
def _dt_from(t: np.ndarray | None, err: float, dt: float | None, label: str) -> float:
    """The run's sample time from ``t`` (values each good to ``+-err`` s) and/or the config's ``dt``.

    A step is then good to ``2 err``, its deviation from the median step to ``4 err``;
    the mean step over the record (the sample time) to ``2 err / (n - 1)``.
    """
    if t is None:
        if dt is None:
            raise DataFileError(f"{label}: no sample time: give a 't' column or the config's axis.dt_s")
        return dt
    steps = np.diff(t)
    median = float(np.median(steps))
    mean = float(t[-1] - t[0]) / (t.size - 1)
    coarse = DataFileError(
        f"{label}: column 't' is stored too coarsely to resolve its step of about {mean:.6g} s "
        f"(values up to {float(np.max(np.abs(t))):.6g} s are only good to +-{err:.3g} s); "
        "store t with more digits (float64) or leave it out"
    )
    if not median > 0:
        if 0 < mean < 16.0 * err:
            raise coarse
        k = int(np.flatnonzero(steps <= 0)[0])
        raise DataFileError(
            f"{label}: column 't' must increase, got t[{k}] = {float(t[k])!r} and t[{k + 1}] = "
            f"{float(t[k + 1])!r} (median step {median:.6g} s)"
        )
    dev = float(np.max(np.abs(steps - median)))
    if dev > 1e-6 * median:  # exactly uniform steps pass whatever the precision
        tol = 4.0 * err
        if dev > tol:
            k = int(np.argmax(np.abs(steps - median) > max(tol, 1e-6 * median)))
            raise DataFileError(
                f"{label}: column 't' is not uniformly sampled: step {k} -> {k + 1} is {steps[k]:.9g} s, "
                f"the median step {median:.9g} s (tolerance {max(tol, 1e-6 * median):.3g} s; "
                f"steps {steps.min():.6g}..{steps.max():.6g} s)"
            )
        if tol > 0.25 * median:
            raise coarse
    if dt is not None and abs(mean - dt) > max(1e-6 * dt, 2.0 * err / (t.size - 1)):
        raise DataFileError(f"{label}: column 't' has sample time {mean:.9g} s but the config says {dt:.9g} s")
    return dt if dt is not None else mean


# ----------------------------------------------------------------------------- CSV
_SEPARATORS = {",": "','", ";": "';'", "\t": "tab"}
_SIGNIFICAND = re.compile(r"\s*[+-]?(\d*)(?:\.(\d*))?(?:[eE][+-]?\d+)?\s*")


def _significant_digits(text: str) -> int:
    """How many significant digits the decimal number ``text`` is written with (0 for zero)."""
    m = _SIGNIFICAND.fullmatch(text)
    if m is None:
        return 17
    return len((m.group(1) + (m.group(2) or "")).lstrip("0"))


def _split(line: str, sep: str, label: str, no: int) -> list[str]:
    try:
        return next(csv.reader([line], delimiter=sep))
    except csv.Error as exc:  # e.g. a field longer than csv.field_size_limit()
        raise DataFileError(f"{label}: line {no}: not a CSV line ({exc})") from exc


def _separator(header: str, label: str, no: int) -> str:
    found = [s for s in _SEPARATORS if len(_split(header, s, label, no)) > 1]
    if len(found) > 1:
        raise DataFileError(
            f"{label}: line {no}: the header mixes separators {' and '.join(_SEPARATORS[s] for s in found)}; "
            "use one of ',', ';' or tab"
        )
    return found[0] if found else ","


def _read_csv(text: str, label: str) -> tuple[dict[str, np.ndarray], dict[str, str], float, list[str]]:
    """Columns, metadata, the resolution of ``t`` in s and the names of all columns."""
    meta: dict[str, str] = {}
    header: list[str] | None = None
    sep, trailing, h_no = ",", False, 0
    rows: list[tuple[int, list[str]]] = []
    for no, line in enumerate(text.splitlines(), start=1):
        if line.startswith("#"):
            if ":" in line:
                k, v = line[1:].split(":", 1)
                meta[k.strip()] = v.strip()
            continue
        if not line.strip():
            continue
        if header is None:
            h_no, sep = no, _separator(line, label, no)
            header = [h.strip() for h in _split(line, sep, label, no)]
            trailing = len(header) > 1 and header[-1] == ""
            if trailing:
                header.pop()
            _check_header(header, label, no, sep)
            continue
        cells = _split(line, sep, label, no)
        if all(not c.strip() for c in cells):
            continue  # ';;;': the blank line of a spreadsheet
        if len(cells) == len(header) + 1 and not cells[-1].strip():
            if not trailing:
                raise DataFileError(
                    f"{label}: line {no} ends with a separator (an extra empty field) but the header "
                    f"(line {h_no}) does not; end both or neither with {_SEPARATORS[sep]}"
                )
            cells.pop()
        if len(cells) != len(header):
            hint = ""
            if sep == "," and len(cells) > len(header):
                hint = " (decimal commas in a comma-separated file? use ';' or tab as separator, or decimal points)"
            raise DataFileError(f"{label}: line {no} has {len(cells)} fields, the header has {len(header)}{hint}")
        rows.append((no, cells))
    if header is None:
        raise DataFileError(f"{label}: empty CSV file (no header line)")
    marks: dict[str, tuple[int, str, str]] = {}
    cols: dict[str, np.ndarray] = {}
    t_digits = 0
    for j, h in enumerate(header):
        if h not in _ALL:
            continue  # not read: a column ddff does not use may hold anything
        values = np.empty(len(rows))
        for i, (no, cells) in enumerate(rows):
            s = cells[j].strip()
            if "," in s or ("." in s and "." not in marks):
                _decimal_mark(s, sep, no, h, marks, label)
                s = s.replace(",", ".")
            v = number_cell(s, DataFileError, RUN_CELL, label, no, h, cells[j])
            values[i] = v
            if h == "t":
                t_digits = max(t_digits, _significant_digits(s))
        cols[h] = values
    t_err = 0.0
    if "t" in cols and cols["t"].size:
        big = float(np.max(np.abs(cols["t"])))
        if big > 0:
            digits = min(max(t_digits, 1), 17)
            t_err = max(0.5 * 10.0 ** (math.floor(math.log10(big)) - digits + 1), 0.5 * _EPS64 * big)
            tt = cols["t"]
            # every value, as written, the decimal of a float32 (a float32 column printed in
            # full, %.9g): judge it at float32 resolution (a float64 column is not, by chance)
            if np.all(np.abs(tt.astype(np.float32).astype(float) - tt) <= t_err):
                t_err = max(t_err, 0.5 * float(np.finfo(np.float32).eps) * big)
    return cols, meta, t_err, header


def _decimal_mark(s: str, sep: str, no: int, h: str, marks: dict[str, tuple[int, str, str]], label: str) -> None:
    """Note the decimal mark of ``s`` (line ``no``, column ``h``); refuse ambiguous numbers and files."""
    if "," in s:
        if sep == ",":
            raise DataFileError(
                f"{label}: line {no}, column {h!r}: {s!r} holds a comma, which in a comma-separated file is "
                "ambiguous (decimal comma or thousands grouping); write decimal points, or separate the "
                "columns with ';' or tab to use decimal commas"
            )
        if s.count(",") > 1 or "." in s:
            raise DataFileError(
                f"{label}: line {no}, column {h!r}: {s!r} is not a number (digit grouping is not read: "
                "write plain numbers with one decimal mark)"
            )
        marks.setdefault(",", (no, h, s))
    else:
        marks.setdefault(".", (no, h, s))
    if len(marks) == 2:
        (n1, h1, s1), (n2, h2, s2) = marks[","], marks["."]
        raise DataFileError(
            f"{label}: mixes decimal commas (line {n1}, column {h1!r}: {s1!r}) and decimal points "
            f"(line {n2}, column {h2!r}: {s2!r}); use one decimal mark"
        )


def _check_header(header: list[str], label: str, no: int, sep: str) -> None:
    for j, h in enumerate(header):
        if not h:
            where = f" (after {header[j - 1]!r})" if j else " (a pandas index? write it with index=False)"
            raise DataFileError(f"{label}: line {no}: header column {j + 1} has no name{where}; every column needs one")
    seen: dict[str, int] = {}
    for j, h in enumerate(header):
        if h in seen:
            raise DataFileError(
                f"{label}: line {no}: header names column {h!r} twice (columns {seen[h] + 1} and {j + 1})"
            )
        seen[h] = j
    if all(_is_number(h) for h in header):
        raise DataFileError(
            f"{label}: line {no}: the first line holds numbers ({_SEPARATORS[sep]}-separated), not column "
            "names; the file needs a header such as 't,r,y_mot'"
        )


def _is_number(text: str) -> bool:
    try:
        float(text.replace(",", "."))
    except ValueError:
        return False
    return True


# ----------------------------------------------------------------------------- NPZ and MAT
_EPS64 = float(np.finfo(np.float64).eps)


def _kind(a: object) -> str | None:
    """What a non-numeric variable is, in words; None for a real or complex numeric array."""
    if not isinstance(a, np.ndarray):
        return "a sparse matrix" if hasattr(a, "toarray") else f"a {type(a).__name__}"
    dt = a.dtype
    if dt.names:
        return f"a struct (fields {', '.join(dt.names)})"
    if dt.hasobject:
        return "a cell array or object array"
    if dt.kind in "US":
        return "text (a string or char array)"
    if dt.kind == "b":
        return "a boolean array"
    if dt.kind in "mM":
        return "a date or time-delta array"
    if dt.kind not in "iufc":
        return f"an array of dtype {dt}"
    return None


def _column(name: str, a: np.ndarray, label: str) -> tuple[np.ndarray, float]:
    """A ddff column from an array: a float64 vector and its relative precision."""
    kind = _kind(a)
    if kind is not None:
        raise DataFileError(f"{label}: column {name!r} is {kind}, expected a numeric vector")
    if a.ndim == 0:
        raise DataFileError(f"{label}: column {name!r} is a scalar, expected a vector (one value per sample)")
    if sum(d != 1 for d in a.shape) > 1:
        raise DataFileError(f"{label}: column {name!r} has shape {a.shape}, expected a vector: (N,), (N, 1) or (1, N)")
    v = a.reshape(-1)
    if v.dtype.kind == "c":
        im = v.imag
        if np.any(im != 0):
            k = int(np.flatnonzero(im != 0)[0])
            raise DataFileError(
                f"{label}: column {name!r} is complex with a nonzero imaginary part ({complex(v[k])!r} at sample {k}); "
                "ddff signals are real"
            )
        v = v.real
    eps = float(np.finfo(v.dtype).eps) if v.dtype.kind == "f" else 0.0
    with np.errstate(over="ignore"):
        out = v.astype(np.float64)
    if v.dtype.kind in "iu" and out.size and float(np.max(np.abs(out))) > 2.0**53:
        eps = _EPS64
    return out, max(eps, _EPS64)


def _npy_member(zf: zipfile.ZipFile, info: zipfile.ZipInfo, label: str, name: str) -> np.ndarray | str:
    """The .npy member ``name`` as an array (never unpickled), or what it is in words.

    Only the ddff columns are read; of the others, and of non-numeric arrays, the header
    tells what they are.
    """
    fmt = np.lib.format
    with zf.open(info) as fp:
        version = fmt.read_magic(fp)
        if version == (1, 0):
            shape, fortran, dtype = fmt.read_array_header_1_0(fp)
        elif version == (2, 0):
            shape, fortran, dtype = fmt.read_array_header_2_0(fp)
        else:
            return f"a .npy array of format version {version[0]}.{version[1]} (a structured array)"
        if dtype.hasobject:
            return "an object array (pickled Python objects, which ddff does not unpickle)"
        kind = _kind(np.empty(0, dtype))
        if kind is not None or name not in _ALL:
            return kind or f"an array of shape {shape}"
        count = math.prod(shape)
        size = count * dtype.itemsize
        data = fp.read(size + 1)
    if len(data) != size:
        raise DataFileError(
            f"{label}: array {name!r} is truncated or corrupt: its header says shape {shape} of {dtype} "
            f"({size} bytes), the archive holds {len(data)}"
        )
    return np.frombuffer(data, dtype=dtype, count=count).reshape(shape, order="F" if fortran else "C")


def _read_npz(raw: bytes, label: str) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The ddff columns of an NPZ archive, and the other members with what they are."""
    if not raw:
        raise DataFileError(f"{label}: empty file (0 bytes), expected an NPZ archive (numpy.savez)")
    if raw.startswith(b"\x93NUMPY"):
        raise DataFileError(f"{label}: a single .npy array, expected an NPZ archive of named columns (numpy.savez)")
    if not raw.startswith(b"PK"):
        raise DataFileError(f"{label}: not an NPZ archive (a zip file of .npy arrays); it starts with {raw[:8]!r}")
    cols: dict[str, np.ndarray] = {}
    other: dict[str, str] = {}
    try:
        with zipfile.ZipFile(io.BytesIO(raw)) as zf:
            for info in zf.infolist():
                if info.is_dir():
                    continue
                if not info.filename.endswith(".npy"):
                    other[info.filename] = "not a .npy array"
                    continue
                name = info.filename[:-4]
                if name in cols or name in other:
                    raise DataFileError(f"{label}: holds two arrays named {name!r}")
                a = _npy_member(zf, info, label, name)
                if isinstance(a, np.ndarray):
                    cols[name] = a
                elif name in _ALL:
                    raise DataFileError(f"{label}: column {name!r} is {a}; expected a numeric vector")
                else:
                    other[name] = a
    except DataFileError:
        raise
    except Exception as exc:  # any damage inside the archive: zipfile, zlib, the .npy header parser
        raise DataFileError(f"{label}: not a readable NPZ archive ({_one_line(exc)})") from exc
    return cols, other


def _read_mat(raw: bytes, label: str) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The ddff columns of a MAT file, and the other variables with what they are."""
    from scipy.io import loadmat

    if not raw:
        raise DataFileError(f"{label}: empty file (0 bytes), expected a MAT file")
    try:
        data = loadmat(io.BytesIO(raw))
    except NotImplementedError as exc:
        raise DataFileError(
            f"{label}: a MATLAB v7.3 (HDF5) file, which ddff does not read; save it with save(..., '-v7') "
            "or as .npz/.csv"
        ) from exc
    except Exception as exc:  # scipy's readers raise anything on damaged bytes (IndexError, MatReadError...)
        raise DataFileError(f"{label}: not a readable MAT file ({_one_line(exc)})") from exc
    cols: dict[str, np.ndarray] = {}
    other: dict[str, str] = {}
    for k, v in data.items():
        if k.startswith("__"):
            continue
        kind = _kind(v)
        if k in _ALL:
            if kind is not None:
                raise DataFileError(f"{label}: variable {k!r} is {kind}; expected a numeric vector")
            cols[k] = v
        else:
            other[k] = kind or f"an array of shape {v.shape}"
    return cols, other


# ----------------------------------------------------------------------------- load_run
def load_run(path: str | Path, *, dt: float | None = None) -> MeasuredRun:
    """Read a run from CSV, NPZ or MAT (by extension) and validate it.

    The formats, what is accepted and what is refused are described in the module
    docstring (:mod:`ddff.data`).

    Parameters
    ----------
    path : str or Path
        ``.csv`` (header row of column names; ``#`` lines are comments; ``,``, ``;``
        or tab separated), ``.npz`` (one array per column) or ``.mat`` (one variable
        per column).
    dt : float, optional
        Sample time in s (from the axis config), > 0; checked against a ``t`` column.

    Returns
    -------
    MeasuredRun
        The run, with ``source`` set to ``path``.

    Raises
    ------
    DataFileError
        Missing file, a directory, unknown format, unreadable or damaged content, a
        missing column, a value that is not a finite number, a column that is not a
        real vector, unequal lengths, fewer than 2 samples, sample time missing or
        inconsistent. Columns with other names (a drive's current, velocity ...) are
        kept out and listed in ``.ignored``.
    """
    p = as_path("path", path)
    if dt is not None:
        dt = positive_float("dt", dt)
    label = f"data file {path}"
    ext = p.suffix.lower()
    if ext not in RUN_FORMATS:
        _check_regular_file(p, label, DataFileError)
        raise DataFileError(f"{label}: unknown format {ext or '(no extension)'!r}; use .csv, .npz or .mat")
    raw = read_input_file(p, label, DataFileError, binary=ext != ".csv")
    meta: dict[str, str] = {}
    t_err = 0.0
    if ext == ".csv":
        cols, meta, t_err, names = _read_csv(str(raw), label)
        ignored = tuple(h for h in names if h not in _ALL)
        found = ", ".join(repr(h) for h in names)
        if len(names) == 1 and " " in names[0]:
            found += " (one column: separate the columns with ',', ';' or tab)"
    else:
        cols, other = (_read_npz if ext == ".npz" else _read_mat)(bytes(raw), label)
        ignored = tuple(other)
        found = ", ".join([repr(k) for k in cols] + [f"{k!r} ({what})" for k, what in other.items()])
        eps: dict[str, float] = {}
        for name in list(cols):
            cols[name], eps[name] = _column(name, cols[name], label)
        if "t" in cols and cols["t"].size:
            t_err = 0.5 * eps["t"] * float(np.max(np.abs(cols["t"])))
    for name in REQUIRED_COLUMNS:
        if name not in cols:
            raise DataFileError(f"{label}: missing required column {name!r} (columns found: {found or 'none'})")
    n = {k: v.size for k, v in cols.items()}
    if len(set(n.values())) > 1:
        raise DataFileError(
            f"{label}: columns of unequal length ({', '.join(f'{k}: {m}' for k, m in n.items())} samples)"
        )
    if n["r"] < 2:
        raise DataFileError(f"{label}: has {n['r']} sample{'s' if n['r'] != 1 else ''}; a run needs at least 2")
    for name, v in cols.items():
        bad = ~np.isfinite(v)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise DataFileError(f"{label}: column {name!r} is not finite at sample {i} ({float(v[i])!r})")
    run_dt = _dt_from(cols.get("t"), t_err, dt, label)
    return MeasuredRun(cols, run_dt, str(p), meta, ignored)


def save_run(path: str | Path, signals: dict[str, np.ndarray], *, dt: float, comment: str = "") -> Path:
    """Write a run with a ``t`` column, in the format its suffix names (atomically: no partial file on error).

    ``.csv`` (or any other case of it): CSV text at full double precision, the
    ``comment`` as leading ``#`` lines. ``.npz``: a :func:`numpy.savez` archive, one
    float64 array per column. ``.mat``: a MATLAB v5 file (:func:`scipy.io.savemat`), one
    variable per column. The file reads back with :func:`load_run`, bit for bit; another
    suffix is refused (nothing is written), since :func:`load_run` would refuse it.

    Parameters
    ----------
    path : str or os.PathLike
        Target file, ending ``.csv``, ``.npz`` or ``.mat``; its directory must exist. An
        existing file is replaced.
    signals : dict of str to ndarray
        The columns, 1-D float arrays of equal length: ``r`` and ``y_mot`` required,
        any of the optional columns (``OPTIONAL_COLUMNS``) (SI units). A ``t`` entry
        replaces the generated time column.
    dt : float
        Sample time in s, > 0: the ``t`` column is ``k * dt``.
    comment : str, default ""
        Text written as leading ``#`` comment lines of a CSV file (one per line);
        ``key: value`` lines come back as :attr:`MeasuredRun.meta`. An NPZ or MAT file
        holds the columns only: the comment is not stored.

    Returns
    -------
    Path
        ``path`` as a :class:`pathlib.Path`.

    Raises
    ------
    DataFileError
        If the signals do not form a valid :class:`MeasuredRun`, or ``path`` ends in
        another suffix than ``.csv``, ``.npz`` or ``.mat`` (nothing is written).
    """
    path = as_path("path", path)
    ext = path.suffix.lower()
    if ext not in RUN_FORMATS:
        raise DataFileError(
            f"data file {path}: unknown format {ext or '(no extension)'!r}; save_run writes .csv, .npz or .mat "
            "(the suffix chooses the format, as for load_run)"
        )
    if not isinstance(signals, dict):
        raise DataFileError(f"signals must be a dict of column name to 1-D float array, got {type(signals).__name__}")
    dt = positive_float("dt", dt)
    if not isinstance(comment, str):
        raise DDFFInputError(f"comment must be a str, got {type(comment).__name__}")
    r = signals.get("r")
    n = r.size if isinstance(r, np.ndarray) and r.ndim == 1 else 0  # else MeasuredRun names the column
    cols = {"t": np.arange(n) * dt, **signals}
    run = MeasuredRun(dict(cols), dt, str(path))  # validates before anything is written
    names = list(run.signals)
    if ext == ".npz":
        raw = io.BytesIO()
        np.savez(raw, **{k: run.signals[k] for k in names})
        return write_atomic(path, raw.getvalue())
    if ext == ".mat":
        from scipy.io import savemat

        raw = io.BytesIO()
        savemat(raw, {k: run.signals[k] for k in names}, format="5", oned_as="column")
        return write_atomic(path, raw.getvalue())
    buf = io.StringIO()
    for line in comment.splitlines():
        buf.write(f"# {line}\n")
    buf.write(",".join(names) + "\n")
    data = np.column_stack([run.signals[n] for n in names])
    for row in data:
        buf.write(",".join(repr(float(v)) for v in row) + "\n")
    return write_atomic(path, buf.getvalue())


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
