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
              "predicted_peak_u_v", "predicted_rms_mirror_rad"},  (the safe design only)
     "schedule": {"functions": [str], "stroke_ref_rad": f,
                  "coefficients": [[N+1 floats] per function]}}   (a scheduled F_a only)

``unit`` and ``command_unit`` (optional, default ``"rad"`` and ``"V"``) name the
position unit and the command unit of the axis (``[axis] unit`` / ``command_unit``):
the fields ending in ``_rad`` and ``_v`` are in these units (the names are the paper
axis'), ``fir_taps`` in command unit per position unit.

``predicted_error_rad`` is ``Y_r - y_hat(rho*)`` over t = 0..M_ed (``Y_r`` =
``stroke_rad``), what the next run with F_a active should measure.

``rho`` is in the design's basis; ``fir_taps`` are the equivalent FIR taps
``u_aff(t) = sum_k fir_taps[k] r'(t - k)`` in V/rad (command unit per position unit)
that a DSP implements.

``schedule`` (optional) is an F_a scheduled on the stroke ``s`` of a move
(:class:`~ddff.schedule.StrokeSchedule`, its :meth:`~ddff.schedule.StrokeSchedule.to_dict`):
``rho(s) = sum_j x^p_j coefficients[j]`` with ``x = ln(s / stroke_ref_rad)`` and
``p_j`` = 0, 1, 2 for the functions ``"1"``, ``"log"``, ``"log2"``; each row is in the
design's basis. ``rho`` and ``fir_taps`` then hold ``rho(stroke_rad)`` and its taps, so
a reader that ignores the schedule uses F_a at the file's stroke;
:meth:`FAFile.rho_at` and :meth:`FAFile.fir_taps_at` evaluate it at any stroke.

Validation (:func:`load_fa`, and :class:`FAFile` for a document built by hand): every
field above is checked for its type and range, and every failure is one
:class:`~ddff.errors.FAFileError` line naming the file and the field. ``dt_s`` is a
sample time of 1e-9 to 10 s (the range of a config's ``axis.dt_s``); ``order`` an
integer >= 0; ``rho``, ``fir_taps`` and ``rho0`` lists
of ``order + 1`` finite numbers (not strings, booleans, null or lists), ``fir_taps``
the FIR taps of ``rho`` in its basis (to 1e-9); ``window`` two integers
``0 <= M_st <= M_ed``; ``predicted_error_rad`` ``M_ed + 1`` numbers; the scalar fields
finite numbers (the RMS values, costs, condition numbers, peaks and settling time
>= 0), null only for ``predicted_settling_s``, ``peak_u_aff_v`` and
``r_prime_peak_rad``; ``provenance`` an object of strings. ``schedule``: an object
with ``functions`` (distinct names among ``"1"``, ``"log"``, ``"log2"``, ``"1"``
included), ``stroke_ref_rad`` (a finite number > 0) and ``coefficients`` (one list of
``order + 1`` finite numbers per function, ``order >= 1``); it needs ``stroke_rad``
> 0, and ``rho`` must be the schedule at ``stroke_rad`` (to 1e-9 of
``sum_j |x^p_j| |coefficients[j]|``, entry by entry). JSON's ``NaN`` and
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

from ._checks import (
    EPS,
    ROUNDOFF,
    as_array,
    as_path,
    checked_api,
    checked_call,
    finite_float,
    integer,
    positive_float,
    side,
)
from ._compat import renamed_keyword
from ._io import write_atomic
from ._textparse import json_position, parse_document
from ._version import __version__
from .basis import Basis, difference_basis, fir_basis
from .data import read_input_file
from .errors import DDFFInputError, FAFileError
from .metrics import SETTLING_BAND_RAD, settling_time
from .plant import DT_RANGE_S
from .schedule import SCHEDULE_FUNCTIONS, StrokeSchedule

if TYPE_CHECKING:
    from .additive import AdditiveFFDesign
    from .systems import DiscreteTF

__all__ = ["FAFile", "fa_document", "save_fa", "load_fa", "fa_to_json", "fa_to_csv", "fa_to_c_header", "FORMAT"]

#: Largest |coefficient| an FA.json may hold (designed taps are ~1e8 at most; 1e200 overflowed a run).
MAX_COEFFICIENT = 1e100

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

    @property
    def has_prediction(self) -> bool:
        """Whether the file holds the design's prediction (``predicted_error_rad``, ``window``,
        ``stroke_rad``): what :func:`ddff.validation.validate_run` compares a run with."""
        d = self.doc
        return (
            isinstance(d.get("predicted_error_rad"), list)
            and isinstance(d.get("window"), list)
            and isinstance(d.get("stroke_rad"), (int, float))
        )

    def iteration_order(self, *, basis: str, order: int, dt: float, max_order: int | None = None) -> int:
        """The order N of a design that iterates from this F_a (``rho0``), checked against it.

        A design iterating from this file must use its basis, order and sample time. One
        exception: a safe design may have raised N (up to ``max_order``) to meet its
        limits; the next design then uses that N.

        Parameters
        ----------
        basis : str
            The new design's basis name ("fir" or "difference").
        order : int
            The new design's order N.
        dt : float
            The new design's sample time, s.
        max_order : int, optional
            The largest N the new design may use (the safe design's ``max_order``);
            default ``order``.

        Returns
        -------
        int
            The order to design with: ``order``, or this file's larger N within ``max_order``.

        Raises
        ------
        DDFFInputError
            Another basis, another N, or another sample time (relative 1e-9).
        """
        if not isinstance(basis, str):
            raise DDFFInputError(f"basis must be a basis name ('fir' or 'difference'), got {_show(basis)}")
        order = integer("order", order, minimum=0)
        dt = positive_float("dt", dt)
        own_basis, own_order = self.doc["basis"], int(self.doc["order"])
        top = order if max_order is None else integer("max_order", max_order, minimum=0)
        if own_basis == basis and order < own_order <= top:
            order = own_order
        if own_basis != basis or own_order != order:
            raise DDFFInputError(
                f"{self.source}: designed with basis {own_basis!r}, N = {own_order}; "
                f"this design uses basis {basis!r}, N = {order}"
            )
        self.check_dt(dt)
        return order

    @property
    def schedule(self) -> StrokeSchedule | None:
        """F_a's schedule on the stroke (the ``"schedule"`` field), or None for a fixed F_a."""
        entry = self.doc.get("schedule")
        return None if entry is None else StrokeSchedule.from_dict(entry, f"FA file {self.source}: field 'schedule'")

    def rho_at(self, stroke_rad: float) -> np.ndarray:
        """The parameters of F_a for a move of stroke ``s``, in the design's basis.

        Parameters
        ----------
        stroke_rad : float
            The stroke ``s`` of the move (a finite number > 0), in the axis' position unit.

        Returns
        -------
        ndarray, shape (N + 1,)
            ``schedule.rho(s)`` when the file has a schedule (at the file's
            ``stroke_rad`` it equals :attr:`rho` to 1e-9), else :attr:`rho` (a copy).

        Raises
        ------
        DDFFInputError
            ``stroke_rad`` not a finite number > 0, or so far from ``stroke_ref_rad``
            that the schedule leaves the double range.
        """
        s = positive_float("stroke_rad", stroke_rad)
        sched = self.schedule
        if sched is None:
            return self.rho.copy()
        with np.errstate(all="ignore"):
            rho = sched.rho(s)
        if not np.all(np.isfinite(rho)):
            raise DDFFInputError(
                f"stroke_rad = {s!r}: the schedule of FA file {self.source} gives non-finite parameters there "
                f"(stroke_ref_rad = {sched.stroke_ref_rad!r})"
            )
        return rho

    def fir_taps_at(self, stroke_rad: float) -> np.ndarray:
        """The FIR taps of F_a for a move of stroke ``s``, in V/rad.

        Parameters
        ----------
        stroke_rad : float
            The stroke ``s`` of the move (a finite number > 0), in the axis' position unit.

        Returns
        -------
        ndarray, shape (N + 1,)
            The taps of :meth:`rho_at` (the basis' FIR map applied to it) with a
            schedule; :attr:`fir_taps` (a copy) without one.

        Raises
        ------
        DDFFInputError
            As :meth:`rho_at`, or the taps leave the double range.
        """
        rho = self.rho_at(stroke_rad)
        if self.schedule is None:
            return self.fir_taps.copy()
        with np.errstate(all="ignore"):
            taps = _fir_map(self, "schedule") @ rho
        if not np.all(np.isfinite(taps)):
            raise DDFFInputError(
                f"stroke_rad = {float(stroke_rad)!r}: the FIR taps of FA file {self.source} "
                "leave the double range there"
            )
        return taps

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

        m_st, m_ed = _window_pair(window)
        pe = self.doc.get("predicted_error_rad")
        if not isinstance(pe, list) or len(pe) != m_ed + 1 or list(self.doc.get("window", [])) != [m_st, m_ed]:
            return None
        y = as_array("y_mot", y_mot)
        stroke = self.doc.get("stroke_rad")
        if y.ndim != 1 or y.size < m_ed + 1 or not isinstance(stroke, (int, float)) or isinstance(stroke, bool):
            return None
        return validate_run(self, y).miss_rms_rad

    def tf(self, stroke_rad: float | None = None) -> DiscreteTF:
        """``F_a(z, rho)`` as a transfer function at the file's sample time.

        Parameters
        ----------
        stroke_rad : float, optional
            The stroke of the move F_a is for: a scheduled F_a (the ``"schedule"`` field)
            takes its parameters at that stroke (:meth:`rho_at`); a fixed one is the same
            for every stroke. Default: the file's own ``rho`` (the design's stroke).

        Returns
        -------
        DiscreteTF
        """
        rho = self.rho if stroke_rad is None or self.schedule is None else self.rho_at(stroke_rad)
        return self.basis.tf(rho, self.dt)

    def check_dt(self, dt: float) -> None:
        """Refuse to use this F_a at another sample time than it was designed for.

        Parameters
        ----------
        dt : float
            The sample time it is to run at, s (relative tolerance 1e-9).

        Raises
        ------
        DDFFInputError
            ``dt`` differs: the taps mean another filter at another rate.
        """
        dt = positive_float("dt", dt)
        if not math.isclose(self.dt, dt, rel_tol=1e-9):
            raise DDFFInputError(f"{self.source}: designed for sample time {self.dt} s, not {dt} s")


def _window_pair(window: object) -> tuple[int, int]:
    """``(M_st, M_ed)`` as two integers >= 0, or a DDFFInputError naming ``window``."""
    try:
        m_st, m_ed = window  # type: ignore[misc]
    except (TypeError, ValueError) as exc:
        raise DDFFInputError(f"window must be a pair (M_st, M_ed) of sample indices, got {_show(window)}") from exc
    return integer("window[0] (M_st)", m_st, minimum=0), integer("window[1] (M_ed)", m_ed, minimum=0)


def _check_design(design: object) -> None:
    from .additive import AdditiveFFDesign

    if not isinstance(design, AdditiveFFDesign):
        raise DDFFInputError(
            f"design must be an AdditiveFFDesign (from ddff.design_additive_ff), got {type(design).__name__}"
        )


def fa_document(
    design: AdditiveFFDesign,
    *,
    stroke_rad: float | None = None,
    r_prime: object = None,
    band_rad: float = SETTLING_BAND_RAD,
    provenance: dict[str, Any] | None = None,
    unit: str = "rad",
    command_unit: str = "V",
    schedule: StrokeSchedule | None = None,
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
    schedule : StrokeSchedule, optional
        F_a scheduled on the stroke, written as the ``"schedule"`` field; ``design``
        is then F_a at the stroke (its ``rho`` must be ``schedule.rho(stroke)``, to
        1e-9, with ``schedule.n_params == N + 1`` and the same basis).

    Returns
    -------
    dict
        JSON-able; ``load_fa`` of the written file gives it back.

    Raises
    ------
    DDFFInputError
        A basis outside the FIR span, bad ``provenance``, ``schedule`` not a
        StrokeSchedule or not matching the design (size, or ``rho`` at the stroke).
    """
    _check_design(design)
    if design.basis.kind not in ("fir", "difference"):
        raise DDFFInputError(
            f"FA.json stores FIR-span designs ('fir' or 'difference' basis), got a {design.basis.kind!r} basis"
        )
    if schedule is not None:
        if not isinstance(schedule, StrokeSchedule):
            raise DDFFInputError(f"schedule must be a StrokeSchedule or None, got {type(schedule).__name__}")
        if schedule.n_params != design.basis.size:
            raise DDFFInputError(
                f"schedule has {schedule.n_params} parameters per function, the design N+1 = {design.basis.size}"
            )
    m_ed = design.window[1]
    stroke = float(design.r[m_ed]) if stroke_rad is None else finite_float("stroke_rad", stroke_rad)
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
    if schedule is not None:
        doc["schedule"] = schedule.to_dict()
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
    schedule: StrokeSchedule | None = None,
) -> Path:
    """Write ``design`` as FA.json at ``path`` (atomically); :func:`load_fa` reads it back.

    Parameters
    ----------
    design : AdditiveFFDesign
        The design to store.
    path : str or Path
        The FA.json file to write.
    stroke_rad, r_prime, band_rad, provenance, unit, command_unit, schedule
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
    _check_design(design)
    path = as_path("path", path)
    doc = fa_document(
        design,
        stroke_rad=stroke_rad,
        r_prime=r_prime,
        band_rad=band_rad,
        provenance=provenance,
        unit=unit,
        command_unit=command_unit,
        schedule=schedule,
    )
    return write_atomic(path, json.dumps(doc, indent=2) + "\n")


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


def _beyond(diff: np.ndarray, scale: np.ndarray, n: int) -> np.ndarray:
    """``diff > 1e-9 scale`` beyond round-off: ``scale`` is the sum of ``|terms|`` of a sum of
    ``n`` terms that the value compared was computed as, so that value is good to its sum's
    round-off (:func:`ddff._checks.sum_roundoff`: ``(ROUNDOFF + (n - 1) eps / 2) scale``); a
    difference within that of the 1e-9 limit is at it, and matches."""
    return side(diff, 1e-9 * scale + 1e-300, (ROUNDOFF + 0.5 * max(n - 1, 0) * EPS) * scale) > 0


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
        miss = _beyond(np.abs(taps - expect), scale, rho.size)
    if miss.any():
        k = int(np.flatnonzero(miss)[0])
        raise error(
            f"{label}: field 'fir_taps[{k}]' = {float(taps[k])!r} does not match 'rho' in the {d['basis']} basis "
            f"(which gives {float(expect[k])!r}); was one of them edited?"
        )


def _check_schedule(d: dict[str, Any], n: int, label: str, error: type[DDFFInputError]) -> dict[str, Any]:
    """The ``schedule`` field checked (``rho`` must be the schedule at ``stroke_rad``), as a new dict."""
    sch = d["schedule"]
    keys = ("functions", "stroke_ref_rad", "coefficients")
    if not isinstance(sch, dict):
        raise error(f"{label}: field 'schedule': expected an object with {', '.join(keys)}, got {_show(sch)}")
    for key in keys:
        if key not in sch:
            raise error(f"{label}: required field 'schedule.{key}' is missing")
    out = dict(sch)
    fns = sch["functions"]
    known = list(SCHEDULE_FUNCTIONS)
    if not isinstance(fns, list) or not fns:
        raise error(f"{label}: field 'schedule.functions': expected a list of names from {known}, got {_show(fns)}")
    for j, f in enumerate(fns):
        if not isinstance(f, str) or f not in SCHEDULE_FUNCTIONS:
            raise error(f"{label}: field 'schedule.functions[{j}]': expected one of {known}, got {_show(f)}")
        if f in fns[:j]:
            raise error(f"{label}: field 'schedule.functions[{j}]': {_show(f)} is named twice")
    if "1" not in fns:
        raise error(f"{label}: field 'schedule.functions': must contain \"1\" (the constant part of F_a)")
    out["stroke_ref_rad"] = _number(sch["stroke_ref_rad"], "schedule.stroke_ref_rad", label, error, positive=True)
    rows = sch["coefficients"]
    if not isinstance(rows, list) or len(rows) != len(fns):
        raise error(
            f"{label}: field 'schedule.coefficients': expected one list of {n} numbers per function "
            f"({len(fns)} in 'schedule.functions'), got {_show(rows)}"
        )
    out["coefficients"] = [_numbers(r, f"schedule.coefficients[{j}]", n, label, error) for j, r in enumerate(rows)]
    if n < 2:
        raise error(f"{label}: field 'schedule': a schedule needs order >= 1, got order {n - 1}")
    if "stroke_rad" not in d:
        raise error(f"{label}: required field 'stroke_rad' is missing ('rho' is the schedule at 'stroke_rad')")
    stroke = _number(d["stroke_rad"], "stroke_rad", label, error, positive=True)
    try:
        sched = StrokeSchedule(tuple(fns), out["stroke_ref_rad"], out["coefficients"])
    except DDFFInputError as exc:  # not expected: every rule was checked above
        raise error(f"{label}: field 'schedule': {exc}") from exc
    with np.errstate(all="ignore"):
        phi = sched.values(stroke)
        expect = phi @ sched.coefficients
        scale = np.abs(phi) @ np.abs(sched.coefficients)
        rho = np.asarray(d["rho"])
        miss = ~np.isfinite(expect) | _beyond(np.abs(rho - expect), scale, len(sched.functions))
    if miss.any():
        k = int(np.flatnonzero(miss)[0])
        raise error(
            f"{label}: field 'rho[{k}]' = {float(rho[k])!r} does not match 'schedule' at 'stroke_rad' = {stroke!r} "
            f"(which gives {float(expect[k])!r}); was one of them edited?"
        )
    return out


def _fir_map(fa: FAFile, where: str) -> np.ndarray:
    """The FIR map of ``fa``'s basis (an FAFileError naming ``where`` if its entries leave the double range)."""
    try:
        t = fa.basis.fir_map
    except OverflowError as exc:  # binomial coefficients of a difference basis of order > 1000
        raise FAFileError(
            f"FA file {fa.source}: field {where!r}: the FIR map of a {fa.doc['basis']} basis of order "
            f"{fa.doc['order']} leaves the double range"
        ) from exc
    assert t is not None  # FA.json holds FIR-span bases only
    return t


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
    lo, hi = DT_RANGE_S
    if not lo <= d["dt_s"] <= hi:  # the range a config's axis.dt_s may have: a DSP's Ts
        raise error(
            f"{label}: field 'dt_s': expected a sample time in {lo:g}..{hi:g} s (as a config's axis.dt_s), "
            f"got {_show(d['dt_s'])}"
        )
    if d["basis"] not in ("fir", "difference"):
        raise error(f'{label}: field \'basis\': expected "fir" or "difference", got {_show(d["basis"])}')
    n = _count(d["order"], "order", label, error) + 1
    for key in ("rho", "fir_taps"):
        d[key] = _numbers(d[key], key, n, label, error)
    if "rho0" in d:
        d["rho0"] = _numbers(d["rho0"], "rho0", n, label, error)
    for key in ("rho", "fir_taps", "rho0"):
        big = [k for k, v in enumerate(d.get(key, ())) if abs(v) > MAX_COEFFICIENT]
        if big:  # finite, but a simulation with it overflows: no design has such taps
            raise error(
                f"{label}: field '{key}[{big[0]}]' = {d[key][big[0]]!r}: beyond any designed F_a "
                f"(|{key}| <= {MAX_COEFFICIENT:g}); a corrupted or hand-edited file?"
            )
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
    if "schedule" in d:
        d["schedule"] = _check_schedule(d, n, label, error)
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
    doc = parse_document(
        json.loads, text, label, FAFileError, json.JSONDecodeError, "JSON", "an FA.json file", json_position
    )
    if not isinstance(doc, dict):
        raise FAFileError(f"{label}: expected a JSON object (the FA.json document), got {_show(doc)}")
    if doc.get("format") != FORMAT:
        raise FAFileError(f"{label}: field 'format': expected {FORMAT!r}, got {_show(doc.get('format'))}")
    return FAFile(doc, str(p))


@renamed_keyword("fa", "fa_file")
@checked_call  # inside: the deprecation warning points at the caller
def fa_to_json(fa_file: FAFile) -> str:
    """The coefficients and their provenance as JSON.

    Parameters
    ----------
    fa_file : FAFile
        The additive FF to export.

    Returns
    -------
    str
        The whole FA.json document, indented by 2, ending with a newline.
    """
    fa = _valid(fa_file)
    return json.dumps(fa.doc, indent=2, allow_nan=False) + "\n"


def _valid(fa: Any) -> FAFile:
    """``fa`` re-validated (its ``doc`` is a mutable dict): what the exports print is checked."""
    if not isinstance(fa, FAFile):
        raise DDFFInputError(f"fa_file must be an FAFile (see load_fa), got {type(fa).__name__}")
    return FAFile(fa.doc, fa.source)


@renamed_keyword("fa", "fa_file")
@checked_call  # inside: the deprecation warning points at the caller
def fa_to_csv(fa_file: FAFile) -> str:
    """One row per tap: index k, FIR tap (V/rad), parameter in the design basis.

    Parameters
    ----------
    fa_file : FAFile
        The additive FF to export.

    Returns
    -------
    str
        CSV text: a ``#`` comment line (``dt_s``, basis, N), the header
        ``k,fir_tap_v_per_rad,rho``, then N+1 rows of plain decimals (``repr`` of the
        floats: ``float()`` of each gives the value back bit-exactly).

        With a schedule, these three columns are unchanged (F_a at the file's
        ``stroke_rad``) and two columns per function ``f`` follow, in the order of
        ``schedule.functions``: first every ``fir_tap_sched_<f>`` (the FIR taps of
        that function's coefficients, V/rad), then every ``rho_sched_<f>`` (the
        coefficients, in the design basis); the comment line ends with
        ``stroke_ref_rad``, ``stroke_rad`` and the formula
        ``tap(s) = sum_f ln(s / stroke_ref_rad)^p_f * fir_tap_sched_<f>``.

    Raises
    ------
    DDFFInputError
        ``fa`` not an FAFile.
    FAFileError
        A field of ``fa`` invalid, or a schedule whose FIR taps leave the double range.
    """
    fa = _valid(fa_file)
    comment = f"# ddff additive FF, dt_s = {fa.dt!r}, basis = {fa.doc['basis']}, N = {fa.doc['order']}"
    head = ["k", "fir_tap_v_per_rad", "rho"]
    columns = [fa.doc["fir_taps"], fa.doc["rho"]]
    sched = fa.schedule
    if sched is not None:
        powers = ", ".join(f"p_{f} = {SCHEDULE_FUNCTIONS[f]}" for f in sched.functions)
        comment += (
            f", scheduled on the stroke s: stroke_ref_rad = {sched.stroke_ref_rad!r}, "
            f"stroke_rad = {fa.doc['stroke_rad']!r} (the fir_tap_v_per_rad and rho columns), "
            f"tap(s) = sum_f ln(s / stroke_ref_rad)^p_f * fir_tap_sched_<f> with {powers}"
        )
        head += [f"fir_tap_sched_{f}" for f in sched.functions] + [f"rho_sched_{f}" for f in sched.functions]
        columns += list(_schedule_taps(fa, sched)) + list(sched.coefficients)
    lines = [comment, ",".join(head)]
    lines += [",".join([str(k)] + [repr(float(c[k])) for c in columns]) for k in range(len(fa.doc["rho"]))]
    return "\n".join(lines) + "\n"


def _schedule_taps(fa: FAFile, sched: StrokeSchedule) -> np.ndarray:
    """The FIR taps of each function's coefficients, shape (J, N + 1), all finite (else an FAFileError)."""
    with np.errstate(all="ignore"):
        taps = sched.coefficients @ _fir_map(fa, "schedule.coefficients").T
    bad = ~np.all(np.isfinite(taps), axis=1)
    if bad.any():
        j = int(np.flatnonzero(bad)[0])
        raise FAFileError(
            f"FA file {fa.source}: field 'schedule.coefficients[{j}]': its FIR taps in the {fa.doc['basis']} basis "
            "leave the double range"
        )
    return taps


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


@renamed_keyword("fa", "fa_file")
@checked_call  # inside: the deprecation warning points at the caller
def fa_to_c_header(fa_file: FAFile, *, prefix: str = "DDFF_FA") -> str:
    """A C header with the taps as double and float arrays, N, Ts and provenance.

    Parameters
    ----------
    fa_file : FAFile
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

        With a schedule, the arrays above hold the taps at the file's ``stroke_rad``
        and the header adds (``DDFF_FA`` / ``ddff_fa`` standing for the prefix):

        * ``DDFF_FA_NSCHED`` (J, the functions) and ``DDFF_FA_STROKE_REF``
          (``stroke_ref_rad``, ``repr``: bit-exact);
        * ``static const int ddff_fa_sched_pow[DDFF_FA_NSCHED]``: the power of
          ``x = ln(s / DDFF_FA_STROKE_REF)`` of each function (0, 1 or 2);
        * ``static const double ddff_fa_sched_taps[DDFF_FA_NSCHED][DDFF_FA_NTAPS]``:
          the FIR taps of each function's coefficients (``repr``: bit-exact);
        * ``static inline int ddff_fa_taps_for_stroke(double stroke, double
          taps[DDFF_FA_NTAPS])`` (``inline`` from C99 on, plain ``static`` in C89,
          marked unused): ``taps[k] = sum_j x^p_j sched_taps[j][k]``, returns
          0; for a stroke that is not a finite number > 0 (or so far from the
          reference that ``x`` is not finite) it writes the taps at the reference
          stroke (``x = 0``) and returns -1, so a caller that ignores the code still
          gets a bounded filter. It includes ``<math.h>`` and ``<float.h>``; link with
          ``-lm``.

    Raises
    ------
    DDFFInputError
        ``fa`` not an FAFile or ``prefix`` not a C identifier.
    FAFileError
        A field of ``fa`` invalid, a tap beyond the range of a C ``float``, or a
        schedule whose FIR taps leave the double range.
    """
    if not isinstance(prefix, str) or not _C_IDENTIFIER.fullmatch(prefix):
        raise DDFFInputError(
            f"prefix must be a C identifier (ASCII letters, digits and _, not starting with a digit), got {prefix!r}"
        )
    fa = _valid(fa_file)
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
        *_c_schedule_comment(fa, prefix),
        " */",
        f"#ifndef {prefix}_H",
        f"#define {prefix}_H",
        "",
        *(["#include <float.h>", "#include <math.h>", ""] if fa.schedule is not None else []),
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
        *_c_schedule(fa, prefix),
        f"#endif /* {prefix}_H */",
    ]
    return "\n".join(lines) + "\n"


def _c_schedule_comment(fa: FAFile, prefix: str) -> list[str]:
    """The header comment's lines on the schedule (none without one)."""
    sched = fa.schedule
    if sched is None:
        return []
    low, unit = prefix.lower(), fa.doc.get("unit", "rad")
    names = ", ".join(f'"{f}"' for f in sched.functions)
    return [
        f" * Scheduled on the stroke of the move (a finite number > 0, in {unit}), functions {names}:",
        f" *   taps(stroke)[k] = sum_j x^{low}_sched_pow[j] * {low}_sched_taps[j][k],",
        f" *   x = ln(stroke / {prefix}_STROKE_REF); {low}_taps_f64 / _f32 are taps(stroke) at the file's",
        f" *   stroke {fa.doc['stroke_rad']!r} {unit}. {low}_taps_for_stroke(stroke, taps) writes taps(stroke)",
        " *   and returns 0; for a stroke that is not a finite number > 0 (or so far from the reference",
        f" *   that x is not finite) it writes the taps at {prefix}_STROKE_REF (x = 0) and returns -1.",
        " *   It calls log() of <math.h>: link with -lm.",
    ]


def _c_schedule(fa: FAFile, prefix: str) -> list[str]:
    """The header's schedule: NSCHED, STROKE_REF, the power and tap tables, the function (none without one)."""
    sched = fa.schedule
    if sched is None:
        return []
    low = prefix.lower()
    taps = _schedule_taps(fa, sched)
    pows = ", ".join(str(SCHEDULE_FUNCTIONS[f]) for f in sched.functions)
    rows = [
        f"    {{{', '.join(repr(float(v)) for v in row)}}}{',' if j + 1 < len(taps) else ''}  /* {f} */"
        for j, (f, row) in enumerate(zip(sched.functions, taps, strict=True))
    ]
    unused = f"{prefix}_UNUSED"
    return [
        f"#define {prefix}_NSCHED {len(sched.functions)}",
        f"#define {prefix}_STROKE_REF {sched.stroke_ref_rad!r}",
        f"static const int {low}_sched_pow[{prefix}_NSCHED] {unused} = {{{pows}}};",
        f"static const double {low}_sched_taps[{prefix}_NSCHED][{prefix}_NTAPS] {unused} = {{",
        *rows,
        "};",
        "",
        f"/* taps(stroke), see above: returns 0, or -1 (and the taps at {prefix}_STROKE_REF) for a stroke",
        "   that is not a finite number > 0. */",
        "#if defined(__cplusplus) || (defined(__STDC_VERSION__) && __STDC_VERSION__ >= 199901L)",
        f"#define {prefix}_INLINE inline",
        "#else",
        f"#define {prefix}_INLINE /* C89/C90: no inline */",
        "#endif",
        f"static {prefix}_INLINE {unused} int {low}_taps_for_stroke(double stroke, double taps[{prefix}_NTAPS])",
        "{",
        "    double x = 0.0, xp;",
        "    int j, k, p, status = -1;",
        "    if (stroke > 0.0 && stroke <= DBL_MAX) {",
        f"        x = log(stroke / {prefix}_STROKE_REF);",
        "        if (x >= -DBL_MAX && x <= DBL_MAX)",
        "            status = 0;",
        "        else",
        "            x = 0.0;",
        "    }",
        f"    for (k = 0; k < {prefix}_NTAPS; k++) taps[k] = 0.0;",
        f"    for (j = 0; j < {prefix}_NSCHED; j++) {{",
        "        xp = 1.0;",
        f"        for (p = 0; p < {low}_sched_pow[j]; p++) xp *= x;",
        f"        for (k = 0; k < {prefix}_NTAPS; k++) taps[k] += xp * {low}_sched_taps[j][k];",
        "    }",
        "    return status;",
        "}",
        "",
    ]


def _si(v: Any, unit: str) -> str:
    from .units import format_si

    text = format_si(v, unit) if isinstance(v, (int, float)) and not isinstance(v, bool) else "?"
    return text.replace("µ", "u")  # the header stays ASCII


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
