"""The additive-FF file (FA.json): :func:`save_fa` writes it, :func:`load_fa` reads it;
export to JSON, CSV and a C header.

FA.json (SI units)::

    {"format": "ddff-fa/1", "version": str, "dt_s": f, "basis": "fir"|"difference",
     "order": N, "rho": [N+1 floats], "fir_taps": [N+1 floats], "window": [M_st, M_ed],
     "stroke_rad": f, "measured_rms_rad": f, "predicted_rms_rad": f,
     "predicted_settling_s": f|null, "condition_number": f, "condition_number_normal": f,
     "peak_u_aff_v": f|null, "r_prime_peak_rad": f|null, "rho0": [...],
     "cost_rad2": f, "cost0_rad2": f, "predicted_error_rad": [M_ed+1 floats],
     "provenance": {"data": str, "data_sha256": str, "config": str, "created_utc": str,
                    "command": str},
     "unit": str, "command_unit": str,
     "safe": {"weights", "effort", "feasible", "active", "step", "limits",
              "predicted_peak_u_v", "predicted_rms_mirror_rad"}}   (the safe design only)

``unit`` and ``command_unit`` (optional, default ``"rad"`` and ``"V"``) name the
position unit and the command unit of the axis (``[axis] unit`` / ``command_unit``):
the fields ending in ``_rad`` and ``_v`` are in these units (the names are the paper
axis'), ``fir_taps`` in command unit per position unit.

``predicted_error_rad`` is ``Y_r - y_hat(rho*)`` over t = 0..M_ed (``Y_r`` =
``stroke_rad``), what the next run with F_a active should measure.

``rho`` is in the design's basis; ``fir_taps`` are the equivalent FIR taps
``u_aff(t) = sum_k fir_taps[k] r'(t - k)`` in V/rad (command unit per position unit)
that a DSP implements.

Validation (:func:`load_fa`, and :class:`FAFile` for a document built by hand): every
field above is checked for its type and range, and every failure is one
:class:`~ddff.errors.FAFileError` line naming the file and the field. ``dt_s`` is a
finite number > 0; ``order`` an integer >= 0; ``rho``, ``fir_taps`` and ``rho0`` lists
of ``order + 1`` finite numbers (not strings, booleans, null or lists), ``fir_taps``
the FIR taps of ``rho`` in its basis (to 1e-9); ``window`` two integers
``0 <= M_st <= M_ed``; ``predicted_error_rad`` ``M_ed + 1`` numbers; the scalar fields
finite numbers (the RMS values, costs, condition numbers, peaks and settling time
>= 0), null only for ``predicted_settling_s``, ``peak_u_aff_v`` and
``r_prime_peak_rad``; ``provenance`` an object of strings. JSON's ``NaN`` and
``Infinity`` and numbers beyond the double range (``1e999``) are refused wherever
they are; other fields are kept as they are. Numbers are stored as Python floats, so
the exports write plain decimals that read back bit-exactly.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ._checks import as_path
from ._io import write_atomic
from ._version import __version__
from .basis import Basis, difference_basis, fir_basis
from .data import read_input_file
from .errors import DDFFInputError, FAFileError
from .metrics import SETTLING_BAND_RAD, settling_time

if TYPE_CHECKING:
    from .additive import AdditiveFFDesign
    from .systems import DiscreteTF

__all__ = ["FAFile", "fa_document", "save_fa", "load_fa", "fa_to_json", "fa_to_csv", "fa_to_c_header", "FORMAT"]

FORMAT = "ddff-fa/1"


@dataclass(frozen=True, eq=False)
class FAFile:
    """A designed additive FF as stored in FA.json (``doc`` holds every field).

    Built by :func:`load_fa`; the document is validated here too (as the module
    docstring describes), so a hand-built FAFile is checked as a file is. ``doc`` is
    stored as a validated copy of plain Python data (numpy scalars and arrays become
    floats and lists).

    Parameters
    ----------
    doc : dict
        The FA.json document (the schema of the module docstring): at least
        ``rho`` and ``fir_taps`` (N+1 floats each, ``fir_taps`` in V/rad), ``dt_s``
        (s), ``order`` (N) and ``basis`` ("fir" or "difference"); ``format``, when
        given, must be :data:`FORMAT`.
    source : str, default "<memory>"
        The file the document was read from, for messages.

    Raises
    ------
    FAFileError
        A field missing, of the wrong type or out of range (naming the field).
    """

    doc: dict[str, Any]
    source: str = "<memory>"

    def __post_init__(self) -> None:
        object.__setattr__(self, "source", str(self.source))
        object.__setattr__(self, "doc", _check_doc(self.doc, f"FA file {self.source}"))

    @property
    def rho(self) -> np.ndarray:
        """Parameters in the design's basis."""
        return np.asarray(self.doc["rho"], dtype=float)

    @property
    def fir_taps(self) -> np.ndarray:
        """Equivalent FIR taps in V/rad."""
        return np.asarray(self.doc["fir_taps"], dtype=float)

    @property
    def dt(self) -> float:
        """Sample time in s."""
        return float(self.doc["dt_s"])

    @property
    def basis(self) -> Basis:
        """The basis the parameters refer to."""
        make = {"fir": fir_basis, "difference": difference_basis}[self.doc["basis"]]
        return make(int(self.doc["order"]))

    def prediction_miss_rms(self, y_mot: object, window: tuple[int, int]) -> float | None:
        """How far a run measured with this F_a active lies from what its design predicted.

        The RMS over ``window`` of ``(Y_r - y_mot) - predicted_error_rad``: zero for a
        linear, noise-free plant (the prediction is exact); on a real machine it measures
        nonlinearity and noise -- the yardstick for whether a new design's predicted gain
        can be trusted when iterating with ``rho0``.

        Parameters
        ----------
        y_mot : array_like, shape (>= M_ed+1,)
            Measured motor position of the run made with this F_a, rad.
        window : (int, int)
            ``(M_st, M_ed)`` of the new design; must equal the file's window.

        Returns
        -------
        float or None
            In rad; None when the file has no prediction for this window.
        """
        from .validation import validate_run

        m_st, m_ed = window
        pe = self.doc.get("predicted_error_rad")
        if not isinstance(pe, list) or len(pe) != m_ed + 1 or list(self.doc.get("window", [])) != [m_st, m_ed]:
            return None
        y = np.asarray(y_mot, dtype=float)
        stroke = self.doc.get("stroke_rad")
        if y.ndim != 1 or y.size < m_ed + 1 or not isinstance(stroke, (int, float)) or isinstance(stroke, bool):
            return None
        return validate_run(self, y).miss_rms_rad

    def tf(self) -> DiscreteTF:
        """``F_a(z, rho)`` as a transfer function at the file's sample time.

        Returns
        -------
        DiscreteTF
        """
        return self.basis.tf(self.rho, self.dt)


def fa_document(
    design: AdditiveFFDesign,
    *,
    stroke_rad: float | None = None,
    r_prime: object = None,
    band_rad: float = SETTLING_BAND_RAD,
    provenance: dict[str, Any] | None = None,
    unit: str = "rad",
    command_unit: str = "V",
) -> dict[str, Any]:
    """The FA.json document of a design (see the module docstring for the schema).

    Parameters
    ----------
    design : AdditiveFFDesign
        The design (FIR or difference basis: FA.json stores FIR-span filters).
    stroke_rad : float, optional
        ``Y_r``: the target position, for the predicted error and settling time;
        default ``r(M_ed)`` of the learning run.
    r_prime : array_like, optional
        The delay-free reference ``r'`` of the run, for the peak of ``u_aff``
        (``peak_u_aff_v`` and ``r_prime_peak_rad`` are null without it).
    band_rad : float
        Settling band for ``predicted_settling_s`` (default +-13.2 urad).
    provenance : dict of str to str, optional
        Where the design came from (data file and its hash, config, command...).
    unit, command_unit : str
        The position and command units of the axis (default ``"rad"`` and ``"V"``).

    Returns
    -------
    dict
        JSON-able; ``load_fa`` of the written file gives it back.
    """
    if design.basis.kind not in ("fir", "difference"):
        raise DDFFInputError(
            f"FA.json stores FIR-span designs ('fir' or 'difference' basis), got a {design.basis.kind!r} basis"
        )
    m_ed = design.window[1]
    stroke = float(design.r[m_ed]) if stroke_rad is None else float(stroke_rad)
    pred_err = stroke - design.predict()
    st = settling_time(pred_err, dt=design.dt, band_rad=band_rad)
    if provenance is not None and not (
        isinstance(provenance, dict) and all(isinstance(k, str) and isinstance(v, str) for k, v in provenance.items())
    ):
        raise DDFFInputError(f"provenance must be a dict of str to str, got {_show(provenance)}")
    prov = dict(provenance or {})
    u_aff = None if r_prime is None else design.u_aff(r_prime)
    doc = {"format": FORMAT, "version": __version__, **design.to_dict()}
    doc.update(
        {
            "stroke_rad": stroke,
            "predicted_settling_s": st if math.isfinite(st) else None,
            "peak_u_aff_v": None if u_aff is None else float(np.max(np.abs(u_aff))),
            "r_prime_peak_rad": None if r_prime is None else float(np.max(np.abs(np.asarray(r_prime, dtype=float)))),
            "predicted_error_rad": pred_err.tolist(),
            "provenance": prov,
            "unit": unit,
            "command_unit": command_unit,
        }
    )
    safe = _safe_record(design)
    if safe is not None:
        doc["safe"] = safe
    return _check_doc(doc, "the FA.json document of the design", DDFFInputError)  # save_fa writes what load_fa reads


def _safe_record(design: AdditiveFFDesign) -> dict[str, Any] | None:
    """FA.json's ``"safe"`` object: what the safe design did (None for the paper's design)."""
    from .additive import ConstrainedDesign

    if not isinstance(design, ConstrainedDesign):
        return None
    lim = design.limits
    out: dict[str, Any] = {
        "weights": dict(design.weights),
        "effort": float(design.effort),
        "feasible": bool(design.feasible),
        "active": {k: int(v) for k, v in design.active.items()},
        "step": float(design.step),
        "limits": {}
        if lim is None
        else {
            k: getattr(lim, k)
            for k in ("u_limit", "u_aff_limit", "slew_limit", "band", "margin", "u_margin")
            if getattr(lim, k) is not None
        },
    }
    if design.predicted_peak_u is not None:
        out["predicted_peak_u_v"] = design.predicted_peak_u
    if design.predicted_rms_mirror is not None:
        out["predicted_rms_mirror_rad"] = design.predicted_rms_mirror
    return out


def save_fa(
    design: AdditiveFFDesign,
    path: str | Path,
    *,
    stroke_rad: float | None = None,
    r_prime: object = None,
    band_rad: float = SETTLING_BAND_RAD,
    provenance: dict[str, Any] | None = None,
    unit: str = "rad",
    command_unit: str = "V",
) -> Path:
    """Write ``design`` as FA.json at ``path`` (atomically); :func:`load_fa` reads it back.

    Parameters
    ----------
    design : AdditiveFFDesign
        The design to store.
    path : str or Path
        The FA.json file to write.
    stroke_rad, r_prime, band_rad, provenance, unit, command_unit
        See :func:`fa_document`.

    Returns
    -------
    Path
        The file written.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> import ddff
    >>> model = ddff.ModalPlant().discretize(20e-6)
    >>> r = ddff.CONDITIONS["C1"].design_ff(model).r      # the deadbeat reference of C1
    >>> d = ddff.design_additive_ff(r, 0.98 * r, model=model, controller=ddff.default_feedback(),
    ...                             window=(24, 124))
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "fa.json"
    >>> fa = ddff.load_fa(ddff.save_fa(d, path))
    >>> bool(np.array_equal(fa.rho, d.rho)), fa.dt
    (True, 2e-05)
    """
    doc = fa_document(
        design,
        stroke_rad=stroke_rad,
        r_prime=r_prime,
        band_rad=band_rad,
        provenance=provenance,
        unit=unit,
        command_unit=command_unit,
    )
    return write_atomic(Path(path), json.dumps(doc, indent=2) + "\n")


# ----------------------------------------------------------------------------- validation
#: Optional number fields: (null allowed, smallest value allowed or None).
_NUMBER_FIELDS: dict[str, tuple[bool, float | None]] = {
    "stroke_rad": (False, None),
    "measured_rms_rad": (False, 0.0),
    "predicted_rms_rad": (False, 0.0),
    "condition_number": (False, 0.0),
    "condition_number_normal": (False, 0.0),
    "cost_rad2": (False, 0.0),
    "cost0_rad2": (False, 0.0),
    "predicted_settling_s": (True, 0.0),
    "peak_u_aff_v": (True, 0.0),
    "r_prime_peak_rad": (True, 0.0),
}
_MAX_DEPTH = 64
_BIG_INT = 2**53


def _show(v: Any) -> str:
    """A value as the message shows it: JSON spelling, short."""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        text = json.dumps(v, ensure_ascii=False)
        return text if len(text) <= 40 else text[:36] + '..."'
    if isinstance(v, (list, tuple)):
        return f"a list of {len(v)} item{'s' if len(v) != 1 else ''}"
    if isinstance(v, dict):
        return f"an object ({len(v)} key{'s' if len(v) != 1 else ''})"
    if isinstance(v, int):
        return str(v) if abs(v) < 10**30 else f"an integer of about {int(v.bit_length() * 0.30103) + 1} digits"
    if isinstance(v, float):
        return repr(v)
    return f"a {type(v).__name__}"


def _plain(x: Any, where: str, error: type[DDFFInputError], label: str, depth: int = 0) -> Any:
    """``x`` as plain JSON data (numpy scalars and arrays converted), every float finite."""
    if depth > _MAX_DEPTH:
        raise error(f"{label}: field {where!r} is nested more than {_MAX_DEPTH} levels deep")
    if isinstance(x, np.ndarray):
        x = x.tolist()
    elif isinstance(x, np.generic):
        x = x.item()
    if x is None or isinstance(x, (bool, int)):
        return x
    if isinstance(x, float):
        if not math.isfinite(x):
            raise error(
                f"{label}: field {where!r}: expected a finite number, got {x!r} "
                "(NaN, Infinity or a number beyond the double range)"
            )
        return x
    if isinstance(x, str):
        try:
            x.encode("utf-8")
        except UnicodeEncodeError as exc:
            shown = json.dumps(x)[:40]
            raise error(f"{label}: field {where!r}: text with a lone surrogate ({shown}), not valid Unicode") from exc
        return x
    if isinstance(x, (list, tuple)):
        if all(type(v) is float and math.isfinite(v) for v in x):  # the common case, fast
            return list(x)
        return [_plain(v, f"{where}[{i}]", error, label, depth + 1) for i, v in enumerate(x)]
    if isinstance(x, dict):
        out = {}
        for k, v in x.items():
            if not isinstance(k, str):
                raise error(f"{label}: field {where!r} has a key {k!r} that is not a string")
            out[_plain(k, where, error, label, depth + 1)] = _plain(
                v, f"{where}.{k}" if where else k, error, label, depth + 1
            )
        return out
    raise error(f"{label}: field {where!r}: {_show(x)} is not JSON data")


def _number(
    v: Any,
    where: str,
    label: str,
    error: type[DDFFInputError],
    *,
    nullable: bool = False,
    minimum: float | None = None,
    positive: bool = False,
) -> float | None:
    """``v`` (at field ``where``) as a finite float, or the error naming the field."""
    if v is None and nullable:
        return None
    want = "a finite number" + (" > 0" if positive else f" >= {minimum:g}" if minimum is not None else "")
    want += " or null" if nullable else ""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise error(f"{label}: field {where!r}: expected {want}, got {_show(v)}")
    try:
        f = float(v)
    except OverflowError as exc:
        raise error(f"{label}: field {where!r}: expected {want}, got {_show(v)} (beyond the double range)") from exc
    if (positive and not f > 0) or (minimum is not None and f < minimum):
        raise error(f"{label}: field {where!r}: expected {want}, got {_show(v)}")
    return f


def _count(v: Any, where: str, label: str, error: type[DDFFInputError]) -> int:
    """``v`` as an integer >= 0 (not a bool, not a float), or the error naming the field."""
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= _BIG_INT:
        raise error(f"{label}: field {where!r}: expected an integer >= 0, got {_show(v)}")
    return v


def _numbers(v: Any, where: str, n: int | None, label: str, error: type[DDFFInputError]) -> list[float]:
    if not isinstance(v, list):
        raise error(f"{label}: field {where!r}: expected a list of numbers, got {_show(v)}")
    if n is not None and len(v) != n:
        raise error(f"{label}: field {where!r}: expected {n} numbers, got {len(v)}")
    return [_number(x, f"{where}[{i}]", label, error) for i, x in enumerate(v)]  # type: ignore[misc]


def _check_taps(d: dict[str, Any], label: str, error: type[DDFFInputError]) -> None:
    """``fir_taps`` must be the FIR taps of ``rho`` (the C header exports one, F_a(z) uses the other)."""
    rho, taps = np.asarray(d["rho"]), np.asarray(d["fir_taps"])
    if d["basis"] == "fir":
        expect, scale = rho, np.abs(rho)
    elif rho.size <= 200:  # beyond, the binomial coefficients of the map leave the double range
        t = difference_basis(rho.size - 1).fir_map
        with np.errstate(all="ignore"):
            expect, scale = t @ rho, np.abs(t) @ np.abs(rho)
    else:
        return
    with np.errstate(all="ignore"):
        miss = np.abs(taps - expect) > 1e-9 * scale + 1e-300
    if miss.any():
        k = int(np.flatnonzero(miss)[0])
        raise error(
            f"{label}: field 'fir_taps[{k}]' = {float(taps[k])!r} does not match 'rho' in the {d['basis']} basis "
            f"(which gives {float(expect[k])!r}); was one of them edited?"
        )


def _check_doc(doc: Any, label: str, error: type[DDFFInputError] = FAFileError) -> dict[str, Any]:
    """The validated FA.json document as plain Python data (a new dict); ``error`` names the field."""
    if not isinstance(doc, dict):
        raise error(f"{label}: expected a JSON object (the FA.json document), got {_show(doc)}")
    d = _plain(doc, "", error, label)
    if "format" in d and d["format"] != FORMAT:
        raise error(f"{label}: field 'format': expected {FORMAT!r}, got {_show(d['format'])}")
    for key in ("dt_s", "basis", "order", "rho", "fir_taps"):
        if key not in d:
            raise error(f"{label}: required field {key!r} is missing")
    d["dt_s"] = _number(d["dt_s"], "dt_s", label, error, positive=True)
    if d["basis"] not in ("fir", "difference"):
        raise error(f'{label}: field \'basis\': expected "fir" or "difference", got {_show(d["basis"])}')
    n = _count(d["order"], "order", label, error) + 1
    for key in ("rho", "fir_taps"):
        d[key] = _numbers(d[key], key, n, label, error)
    if "rho0" in d:
        d["rho0"] = _numbers(d["rho0"], "rho0", n, label, error)
    _check_taps(d, label, error)
    for key, (nullable, minimum) in _NUMBER_FIELDS.items():
        if key in d:
            d[key] = _number(d[key], key, label, error, nullable=nullable, minimum=minimum)
    if "window" in d:
        w = d["window"]
        if not isinstance(w, list) or len(w) != 2:
            raise error(f"{label}: field 'window': expected [M_st, M_ed], two integers, got {_show(w)}")
        m_st, m_ed = (_count(v, f"window[{i}]", label, error) for i, v in enumerate(w))
        if m_st > m_ed:
            raise error(f"{label}: field 'window': expected M_st <= M_ed, got [{m_st}, {m_ed}]")
    if "predicted_error_rad" in d:
        m = d["window"][1] + 1 if "window" in d else None
        d["predicted_error_rad"] = _numbers(d["predicted_error_rad"], "predicted_error_rad", m, label, error)
    for key in ("version", "format"):
        if key in d and not isinstance(d[key], str):
            raise error(f"{label}: field {key!r}: expected a string, got {_show(d[key])}")
    for key in ("unit", "command_unit"):
        if key in d:
            v = d[key]
            if not (isinstance(v, str) and v.strip() and len(v) <= 16 and v.isprintable() and "*/" not in v):
                raise error(f'{label}: field {key!r}: expected a short unit name such as "m", got {_show(v)}')
    if "provenance" in d:
        prov = d["provenance"]
        if not isinstance(prov, dict):
            raise error(f"{label}: field 'provenance': expected an object of strings, got {_show(prov)}")
        for k, v in prov.items():
            if not isinstance(v, str):
                raise error(f"{label}: field 'provenance.{k}': expected a string, got {_show(v)}")
    return d


def load_fa(path: str | Path) -> FAFile:
    """Read and validate FA.json.

    Parameters
    ----------
    path : str or os.PathLike
        The FA.json file (UTF-8 JSON, as :func:`save_fa` writes it).

    Returns
    -------
    FAFile
        The document, with ``source`` set to ``path``.

    Raises
    ------
    FAFileError
        Missing or unreadable file (a directory, not UTF-8), invalid JSON or not a JSON
        object, a ``format`` other than :data:`FORMAT`, or a field missing, of the
        wrong type or out of range (see the module docstring), naming the field.
    """
    p = as_path("path", path)
    label = f"FA file {path}"
    text = read_input_file(p, label, FAFileError)
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FAFileError(f"{label}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from exc
    except RecursionError as exc:
        raise FAFileError(f"{label}: not an FA.json file (JSON nested too deeply)") from exc
    except ValueError as exc:  # an integer of more digits than Python converts
        raise FAFileError(f"{label}: not valid JSON ({exc})") from exc
    if not isinstance(doc, dict):
        raise FAFileError(f"{label}: expected a JSON object (the FA.json document), got {_show(doc)}")
    if doc.get("format") != FORMAT:
        raise FAFileError(f"{label}: field 'format': expected {FORMAT!r}, got {_show(doc.get('format'))}")
    return FAFile(doc, str(p))


def fa_to_json(fa: FAFile) -> str:
    """The coefficients and their provenance as JSON.

    Parameters
    ----------
    fa : FAFile
        The additive FF to export.

    Returns
    -------
    str
        The whole FA.json document, indented by 2, ending with a newline.
    """
    fa = _valid(fa)
    return json.dumps(fa.doc, indent=2, allow_nan=False) + "\n"


def _valid(fa: Any) -> FAFile:
    """``fa`` re-validated (its ``doc`` is a mutable dict): what the exports print is checked."""
    if not isinstance(fa, FAFile):
        raise DDFFInputError(f"fa must be an FAFile (see load_fa), got {type(fa).__name__}")
    return FAFile(fa.doc, fa.source)


def fa_to_csv(fa: FAFile) -> str:
    """One row per tap: index k, FIR tap (V/rad), parameter in the design basis.

    Parameters
    ----------
    fa : FAFile
        The additive FF to export.

    Returns
    -------
    str
        CSV text: a ``#`` comment line (``dt_s``, basis, N), the header
        ``k,fir_tap_v_per_rad,rho``, then N+1 rows of plain decimals (``repr`` of the
        floats: ``float()`` of each gives the value back bit-exactly).
    """
    fa = _valid(fa)
    lines = [
        f"# ddff additive FF, dt_s = {fa.dt!r}, basis = {fa.doc['basis']}, N = {fa.doc['order']}",
        "k,fir_tap_v_per_rad,rho",
    ]
    lines += [
        f"{k},{float(t)!r},{float(r)!r}" for k, (t, r) in enumerate(zip(fa.doc["fir_taps"], fa.doc["rho"], strict=True))
    ]
    return "\n".join(lines) + "\n"


_C_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_FLOAT32_MAX = float(np.finfo(np.float32).max)


def _c_array(ctype: str, name: str, values: np.ndarray, prefix: str) -> str:
    if ctype == "float":
        items = ", ".join(np.format_float_scientific(np.float32(v), unique=True) + "f" for v in values)
    else:
        items = ", ".join(repr(float(v)) for v in values)
    return f"static const {ctype} {name}[{prefix}_NTAPS] {prefix}_UNUSED = {{{items}}};"


def _c_comment(value: Any) -> str:
    """``value`` as text that cannot end or nest the C comment it is printed in."""
    text = "".join(c if c.isprintable() else " " for c in str(value))
    return text.replace("*/", "* /").replace("/*", "/ *").replace("??", "? ?")


def _fmt(v: Any, spec: str) -> str:
    return format(v, spec) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else "?"


def fa_to_c_header(fa: FAFile, *, prefix: str = "DDFF_FA") -> str:
    """A C header with the taps as double and float arrays, N, Ts and provenance.

    Parameters
    ----------
    fa : FAFile
        The additive FF to export.
    prefix : str, default "DDFF_FA"
        Prefix of the macros (``<prefix>_N``, ``<prefix>_NTAPS``, ``<prefix>_TS_S``,
        the include guard ``<prefix>_H``); its lower-case form names the arrays
        (``ddff_fa_taps_f64`` and ``ddff_fa_taps_f32`` by default). Must be a C
        identifier (ASCII letters, digits and ``_``, not starting with a digit).

    Returns
    -------
    str
        The header text: ``N + 1`` taps in V/rad as ``double`` arrays (``repr`` of
        each float: bit-exact) and ``float`` arrays (shortest round-trip float32),
        ``Ts`` in s, and a comment with provenance and worst-case rounding bounds
        (``?`` for a field the file does not have).

    Raises
    ------
    DDFFInputError
        ``fa`` not an FAFile or ``prefix`` not a C identifier.
    FAFileError
        A field of ``fa`` invalid, or a tap beyond the range of a C ``float``.
    """
    if not isinstance(prefix, str) or not _C_IDENTIFIER.fullmatch(prefix):
        raise DDFFInputError(
            f"prefix must be a C identifier (ASCII letters, digits and _, not starting with a digit), got {prefix!r}"
        )
    fa = _valid(fa)
    d = fa.doc
    taps = fa.fir_taps
    big = np.abs(taps) > _FLOAT32_MAX
    if big.any():
        k = int(np.flatnonzero(big)[0])
        raise FAFileError(
            f"FA file {fa.source}: field 'fir_taps[{k}]' = {float(taps[k])!r} V/rad is beyond the range of a C "
            f"float ({_FLOAT32_MAX:.4g}); the header's float array cannot hold it"
        )
    prov = d.get("provenance", {})
    low = prefix.lower()
    window = d.get("window", ["?", "?"])
    unit, cu = d.get("unit", "rad"), d.get("command_unit", "V")
    rp = d.get("r_prime_peak_rad")
    if isinstance(rp, (int, float)) and math.isfinite(rp):
        with np.errstate(over="ignore"):
            bound32 = 2.0**-24 * rp * float(np.sum(np.abs(taps)))
            bound64 = 2.0**-53 * rp * float(np.sum(np.abs(taps)))
        rounding = (
            f" * Worst-case rounding of u_aff from the taps alone (sum|tap| * max|input| * eps):\n"
            f" *   double {_fmt(bound64, '.2e')} {cu}, float {_fmt(bound32, '.2e')} {cu}. The taps alternate in sign\n"
            f" *   (sum|tap| = {np.sum(np.abs(taps)):.3e} {cu}/{unit}); prefer double accumulation.\n"
        )
    else:
        rounding = ""
    lines = [
        f"/* ddff additive feedforward F_a(z) = sum_k taps[k] z^-k  (FIR, N = {d['order']})",
        f" * u_aff[t] = sum_{{k=0}}^{{N}} taps[k] * s[t-k];  s = F_a's input (r' in the paper) in {unit}, "
        f"u_aff in {cu}.",
        f" * Ts = {fa.dt!r} s.  Designed by ddff {_c_comment(d.get('version', '?'))} ({d['basis']} basis, "
        f"window {window[0]}..{window[1]}).",
        f" * Data: {_c_comment(prov.get('data', '?'))} (sha256 {_c_comment(prov.get('data_sha256', '?'))[:16]}...)",
        f" * Config: {_c_comment(prov.get('config', '?'))}; created {_c_comment(prov.get('created_utc', '?'))}",
        f" * Predicted window RMS {_si(d.get('predicted_rms_rad'), unit)} "
        f"(measured {_si(d.get('measured_rms_rad'), unit)}); "
        f"condition number {_fmt(d.get('condition_number'), '.3g')}",
        rounding.rstrip("\n") if rounding else " *",
        " */",
        f"#ifndef {prefix}_H",
        f"#define {prefix}_H",
        "",
        f"#define {prefix}_N {d['order']}",
        f"#define {prefix}_NTAPS {d['order'] + 1}",
        f"#define {prefix}_TS_S {fa.dt!r}",
        "#if defined(__GNUC__) || defined(__clang__)",
        f"#define {prefix}_UNUSED __attribute__((unused))",
        "#else",
        f"#define {prefix}_UNUSED",
        "#endif",
        "",
        _c_array("double", f"{low}_taps_f64", taps, prefix),
        _c_array("float", f"{low}_taps_f32", taps, prefix),
        "",
        f"#endif /* {prefix}_H */",
    ]
    return "\n".join(lines) + "\n"


def _si(v: Any, unit: str) -> str:
    from .units import format_si

    text = format_si(v, unit) if isinstance(v, (int, float)) and not isinstance(v, bool) else "?"
    return text.replace("µ", "u")  # the header stays ASCII
