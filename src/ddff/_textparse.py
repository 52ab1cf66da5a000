"""Parsing the text of ddff's input files, with each reader's own error type and messages.

* :func:`parse_document` -- a whole document (TOML, JSON): a syntax error, nesting too
  deep for the parser, or an integer of more digits than Python converts become one
  error of the reader's type, naming the file.
* :func:`number_cell` -- one number of a table (the run CSV, the FRF file), read by
  :func:`ddff._checks.text_number`: not a number, or not finite, becomes an error of the
  reader's type in the reader's wording (:data:`RUN_CELL`, :data:`FRF_CELL`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

from ._checks import text_number

T = TypeVar("T")

#: :func:`number_cell`'s messages for a run CSV (:func:`ddff.data.load_run`).
RUN_CELL = (
    "{label}: line {no}, column {column!r}: not a number ({cell!r})",
    "{label}: line {no}, column {column!r}: value not finite ({shown!r}{beyond}); every value must be a finite number",
    " is beyond the double range",
)

#: :func:`number_cell`'s messages for an FRF file (:func:`ddff.frf.parse_frf`).
FRF_CELL = (
    "{label}, line {no}: expected numbers, got {cell!r} in column {column!r}",
    "{label}, line {no}: column {column!r}: expected a finite number, got {shown!r}{beyond}",
    " (beyond the double range)",
)


def fold(exc: Exception) -> str:
    """An error's message on one line (its white space folded): :func:`parse_document`'s default."""
    return " ".join(str(exc).split())


def json_position(exc: Any) -> str:
    """A :class:`json.JSONDecodeError` as ``"line L, column C: message"``."""
    return f"line {exc.lineno}, column {exc.colno}: {exc.msg}"


def parse_document(
    parse: Callable[[str], T],
    text: str,
    label: str,
    error: type[Exception],
    syntax: type[ValueError],
    fmt: str,
    what: str,
    detail: Callable[[Any], str] = fold,
) -> T:
    """``parse(text)``, its failures as ``error`` naming ``label``.

    Parameters
    ----------
    parse : callable
        The parser (``tomllib.loads``, ``json.loads``).
    text : str
        The document.
    label : str
        What the messages call the file (``"config file x.toml"``).
    error : exception type
        What to raise.
    syntax : ValueError subclass
        The parser's syntax error: ``"<label>: not valid <fmt> (<detail(exc)>)"``.
    fmt : str
        The format's name (``"TOML"``).
    what : str
        What the document should be (``"a config file"``), for a document nested too
        deeply: ``"<label>: not <what> (<fmt> nested too deeply)"``.
    detail : callable
        The syntax error's description (default :func:`fold`; :func:`json_position`).

    Returns
    -------
    object
        What ``parse`` returns.
    """
    try:
        return parse(text)
    except syntax as exc:
        raise error(f"{label}: not valid {fmt} ({detail(exc)})") from exc
    except RecursionError as exc:
        raise error(f"{label}: not {what} ({fmt} nested too deeply)") from exc
    except ValueError as exc:  # an integer of more digits than Python converts
        raise error(f"{label}: not valid {fmt} ({exc})") from exc


def number_cell(
    cell: str,
    error: type[Exception],
    messages: tuple[str, str, str],
    label: str,
    no: int,
    column: str,
    shown: str | None = None,
) -> float:
    """The finite number ``cell`` holds, or ``error`` in the reader's wording.

    Parameters
    ----------
    cell : str
        The text read as a number.
    error : exception type
        What to raise.
    messages : (str, str, str)
        :meth:`str.format` templates of the fields ``label``, ``no``, ``column``,
        ``cell`` and ``shown``: for not a number; for not finite, with ``{beyond}``
        replaced by the third for a value beyond the double range (else by nothing).
        :data:`RUN_CELL`, :data:`FRF_CELL`.
    label : str
        The file, as the messages name it.
    no : int
        The line number.
    column : str
        The column's name.
    shown : str, optional
        The cell as written, when ``cell`` is an edited copy (shown stripped in the
        not-finite message); default ``cell``.

    Returns
    -------
    float
    """
    v, why = text_number(cell)
    if v is not None:
        return v
    fields = {"label": label, "no": no, "column": column, "cell": cell}
    fields["shown"] = cell if shown is None else shown.strip()
    if why == "not a number":
        raise error(messages[0].format(**fields))
    fields["beyond"] = messages[2] if why == "beyond the double range" else ""
    raise error(messages[1].format(**fields))
