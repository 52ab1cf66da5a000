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
                    "command": str}}

``predicted_error_rad`` is ``Y_r - y_hat(rho*)`` over t = 0..M_ed (``Y_r`` =
``stroke_rad``), what the next run with F_a active should measure.

``rho`` is in the design's basis; ``fir_taps`` are the equivalent FIR taps
``u_aff(t) = sum_k fir_taps[k] r'(t - k)`` in V/rad that a DSP implements.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ._checks import as_path
from ._io import write_atomic
from ._version import __version__
from .basis import Basis, difference_basis, fir_basis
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

    Built by :func:`load_fa`, which validates the document; the properties read it.

    Parameters
    ----------
    doc : dict
        The FA.json document (the schema of the module docstring): at least
        ``rho`` and ``fir_taps`` (N+1 floats each, ``fir_taps`` in V/rad), ``dt_s``
        (s), ``order`` (N) and ``basis`` ("fir" or "difference").
    source : str, default "<memory>"
        The file the document was read from, for messages.
    """

    doc: dict[str, Any]
    source: str = "<memory>"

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
        pe = self.doc.get("predicted_error_rad")
        m_st, m_ed = window
        if not isinstance(pe, list) or len(pe) != m_ed + 1 or list(self.doc.get("window", [])) != [m_st, m_ed]:
            return None
        y = np.asarray(y_mot, dtype=float)
        if y.ndim != 1 or y.size < m_ed + 1:
            return None
        measured = float(self.doc.get("stroke_rad", 0.0)) - y[: m_ed + 1]
        return float(np.sqrt(np.mean((measured[m_st:] - np.asarray(pe, dtype=float)[m_st:]) ** 2)))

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
    provenance : dict, optional
        Where the design came from (data file and its hash, config, command...).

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
    u_aff = None if r_prime is None else design.u_aff(r_prime)
    doc = {"format": FORMAT, "version": __version__, **design.to_dict()}
    doc.update(
        {
            "stroke_rad": stroke,
            "predicted_settling_s": st if math.isfinite(st) else None,
            "peak_u_aff_v": None if u_aff is None else float(np.max(np.abs(u_aff))),
            "r_prime_peak_rad": None if r_prime is None else float(np.max(np.abs(np.asarray(r_prime, dtype=float)))),
            "predicted_error_rad": pred_err.tolist(),
            "provenance": dict(provenance or {}),
        }
    )
    return doc


def save_fa(
    design: AdditiveFFDesign,
    path: str | Path,
    *,
    stroke_rad: float | None = None,
    r_prime: object = None,
    band_rad: float = SETTLING_BAND_RAD,
    provenance: dict[str, Any] | None = None,
) -> Path:
    """Write ``design`` as FA.json at ``path`` (atomically); :func:`load_fa` reads it back.

    Parameters
    ----------
    design : AdditiveFFDesign
        The design to store.
    path : str or Path
        The FA.json file to write.
    stroke_rad, r_prime, band_rad, provenance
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
    >>> u = np.zeros(200); u[:12] = 5e-3; u[12:24] = -5e-3
    >>> r = model.filter(u)
    >>> d = ddff.design_additive_ff(r, 0.98 * r, model=model, controller=ddff.default_feedback(),
    ...                             window=(24, 124))
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "fa.json"
    >>> fa = ddff.load_fa(ddff.save_fa(d, path))
    >>> bool(np.array_equal(fa.rho, d.rho)), fa.dt
    (True, 2e-05)
    """
    doc = fa_document(design, stroke_rad=stroke_rad, r_prime=r_prime, band_rad=band_rad, provenance=provenance)
    return write_atomic(Path(path), json.dumps(doc, indent=2) + "\n")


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
        Missing or unreadable file, invalid JSON, a ``format`` other than
        :data:`FORMAT`, a required key missing or of the wrong type, a basis other than
        "fir"/"difference", ``rho``/``fir_taps`` not of length ``order + 1`` or not
        finite.
    """
    p = as_path("path", path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise FAFileError(f"FA file {path}: not found") from exc
    except (OSError, ValueError) as exc:
        raise FAFileError(f"FA file {path}: not a readable JSON file ({exc})") from exc
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise FAFileError(
            f"FA file {path}: 'format' must be {FORMAT!r}, got {doc.get('format') if isinstance(doc, dict) else doc!r}"
        )
    for key, kind in (
        ("rho", list),
        ("fir_taps", list),
        ("dt_s", (int, float)),
        ("order", int),
        ("basis", str),
    ):
        if not isinstance(doc.get(key), kind):
            raise FAFileError(f"FA file {path}: key {key!r} missing or of the wrong type")
    if doc["basis"] not in ("fir", "difference"):
        raise FAFileError(f"FA file {path}: basis must be 'fir' or 'difference', got {doc['basis']!r}")
    if len(doc["rho"]) != doc["order"] + 1 or len(doc["fir_taps"]) != doc["order"] + 1:
        raise FAFileError(
            f"FA file {path}: 'rho' and 'fir_taps' must have order + 1 = {doc['order'] + 1} values"
        )
    vals = np.asarray(doc["rho"] + doc["fir_taps"], dtype=float)
    if not np.all(np.isfinite(vals)):
        raise FAFileError(f"FA file {path}: coefficients must be finite")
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
    return json.dumps(fa.doc, indent=2) + "\n"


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
        ``k,fir_tap_v_per_rad,rho``, then N+1 rows at full double precision.
    """
    lines = [
        f"# ddff additive FF, dt_s = {fa.dt!r}, basis = {fa.doc['basis']}, N = {fa.doc['order']}",
        "k,fir_tap_v_per_rad,rho",
    ]
    lines += [f"{k},{t!r},{r!r}" for k, (t, r) in enumerate(zip(fa.fir_taps, fa.rho, strict=True))]
    return "\n".join(lines) + "\n"


def _c_array(ctype: str, name: str, values: np.ndarray) -> str:
    if ctype == "float":
        items = ", ".join(np.format_float_scientific(np.float32(v), unique=True) + "f" for v in values)
    else:
        items = ", ".join(repr(float(v)) for v in values)
    return f"static const {ctype} {name}[DDFF_FA_NTAPS] DDFF_FA_UNUSED = {{{items}}};"


def fa_to_c_header(fa: FAFile, *, prefix: str = "DDFF_FA") -> str:
    """A C header with the taps as double and float arrays, N, Ts and provenance.

    Parameters
    ----------
    fa : FAFile
        The additive FF to export.
    prefix : str, default "DDFF_FA"
        Prefix of the macros (``<prefix>_N``, ``<prefix>_NTAPS``, ``<prefix>_TS_S``,
        the include guard ``<prefix>_H``); its lower-case form names the arrays
        (``ddff_fa_taps_f64`` and ``ddff_fa_taps_f32`` by default). Must be a valid C
        identifier (not checked).

    Returns
    -------
    str
        The header text: ``N + 1`` taps in V/rad as ``double`` and ``float`` arrays,
        ``Ts`` in s, and a comment with provenance and worst-case rounding bounds.
    """
    d = fa.doc
    taps = fa.fir_taps
    prov = d.get("provenance", {})
    low = prefix.lower()
    rp = d.get("r_prime_peak_rad")
    if isinstance(rp, (int, float)) and math.isfinite(rp):
        bound32 = 2.0**-24 * rp * float(np.sum(np.abs(taps)))
        bound64 = 2.0**-53 * rp * float(np.sum(np.abs(taps)))
        rounding = (
            f" * Worst-case rounding of u_aff from the taps alone (sum|tap| * max|r'| * eps):\n"
            f" *   double {bound64:.2e} V, float {bound32:.2e} V. The taps alternate in sign\n"
            f" *   (sum|tap| = {np.sum(np.abs(taps)):.3e} V/rad); prefer double accumulation.\n"
        )
    else:
        rounding = ""
    lines = [
        f"/* ddff additive feedforward F_a(z) = sum_k taps[k] z^-k  (FIR, N = {d['order']})",
        " * u_aff[t] = sum_{k=0}^{N} taps[k] * r_prime[t-k];  r' in rad, u_aff in V.",
        f" * Ts = {fa.dt!r} s.  Designed by ddff {d.get('version', '?')} ({d['basis']} basis, window "
        f"{d.get('window', ['?', '?'])[0]}..{d.get('window', ['?', '?'])[1]}).",
        f" * Data: {prov.get('data', '?')} (sha256 {str(prov.get('data_sha256', '?'))[:16]}...)",
        f" * Config: {prov.get('config', '?')}; created {prov.get('created_utc', '?')}",
        f" * Predicted window RMS {_urad(d.get('predicted_rms_rad'))} urad "
        f"(measured {_urad(d.get('measured_rms_rad'))} urad); "
        f"condition number {d.get('condition_number', float('nan')):.3g}",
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
        _c_array("double", f"{low}_taps_f64", taps).replace("DDFF_FA_", f"{prefix}_"),
        _c_array("float", f"{low}_taps_f32", taps).replace("DDFF_FA_", f"{prefix}_"),
        "",
        f"#endif /* {prefix}_H */",
    ]
    return "\n".join(lines) + "\n"


def _urad(v: Any) -> str:
    return f"{v * 1e6:.3f}" if isinstance(v, (int, float)) and math.isfinite(v) else "?"
