"""The additive-FF file (FA.json) and its export to JSON, CSV and a C header.

FA.json (SI units)::

    {"format": "ddff-fa/1", "version": str, "dt_s": f, "basis": "fir"|"difference",
     "order": N, "rho": [N+1 floats], "fir_taps": [N+1 floats], "window": [M_st, M_ed],
     "stroke_rad": f, "measured_rms_rad": f, "predicted_rms_rad": f,
     "predicted_settling_s": f|null, "condition_number": f, "condition_number_normal": f,
     "peak_u_aff_v": f|null, "r_prime_peak_rad": f|null, "rho0": [...],
     "provenance": {"data": str, "data_sha256": str, "config": str, "created_utc": str,
                    "command": str}}

``rho`` is in the design's basis; ``fir_taps`` are the equivalent FIR taps
``u_aff(t) = sum_k fir_taps[k] r'(t - k)`` in V/rad that a DSP implements.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .basis import Basis, difference_basis, fir_basis
from .errors import FAFileError

__all__ = ["FAFile", "load_fa", "fa_to_json", "fa_to_csv", "fa_to_c_header", "FORMAT"]

FORMAT = "ddff-fa/1"


@dataclass(frozen=True, eq=False)
class FAFile:
    """A designed additive FF as stored in FA.json (``doc`` holds every field)."""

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


def load_fa(path: str | Path) -> FAFile:
    """Read and validate FA.json."""
    p = Path(path)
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
    """The coefficients and their provenance as JSON."""
    return json.dumps(fa.doc, indent=2) + "\n"


def fa_to_csv(fa: FAFile) -> str:
    """One row per tap: index k, FIR tap (V/rad), parameter in the design basis."""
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
    """A C header with the taps as double and float arrays, N, Ts and provenance."""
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
