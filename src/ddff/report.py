"""results.json, table4.md and a self-contained report.html for an experiment."""

from __future__ import annotations

import base64
import html
import json
import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .experiment import ConditionResult
from .scenarios import PAPER_TABLE4

__all__ = ["results_dict", "table4_markdown", "report_html", "write_atomic"]


def write_atomic(path: Path, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` via a temporary file and a rename (no partial files)."""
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


def _finite(v: Any) -> Any:
    """JSON has no inf: a run that never settles reports settling time null."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_finite(x) for x in v]
    return v


def results_dict(
    results: Sequence[ConditionResult], settings: dict[str, Any], version: str
) -> dict[str, Any]:
    """The results.json document (SI units)."""
    return _finite({"version": version, "settings": settings, "conditions": [r.to_dict() for r in results]})


def _pct(new: float, old: float) -> str:
    if not (math.isfinite(new) and math.isfinite(old)) or old == 0:
        return ""
    return f" ({100 * (new - old) / old:+.1f} %)"


def _ms(v: float) -> str:
    return f"{v * 1e3:.2f}" if math.isfinite(v) else "not settled"


def table4_markdown(results: Sequence[ConditionResult]) -> str:
    """Table IV layout: twin without/with F_a, percentage change, paper beside it."""
    lines = [
        "| Condition | Additive FF | RMS motor [µrad] | RMS mirror [µrad] | settling motor [ms] | "
        "settling mirror [ms] | paper RMS motor / mirror [µrad] | paper settling motor / mirror [ms] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for res in results:
        name = res.condition.name
        rows = (
            ("w/o", res.without_motor, res.without_mirror, None, None, False),
            ("w/", res.with_motor, res.with_mirror, res.without_motor, res.without_mirror, True),
        )
        for label, mot, mir, mot0, mir0, with_fa in rows:
            paper = PAPER_TABLE4.get((name, with_fa))
            p_rms = f"{paper.rms_motor_rad * 1e6:.2f} / {paper.rms_mirror_rad * 1e6:.2f}" if paper else "—"
            p_st = (
                f"{paper.settling_motor_s * 1e3:.2f} / {paper.settling_mirror_s * 1e3:.2f}" if paper else "—"
            )
            cells = [
                f"{mot.rms_rad * 1e6:.2f}" + (_pct(mot.rms_rad, mot0.rms_rad) if mot0 else ""),
                f"{mir.rms_rad * 1e6:.2f}" + (_pct(mir.rms_rad, mir0.rms_rad) if mir0 else ""),
                _ms(mot.settling_s) + (_pct(mot.settling_s, mot0.settling_s) if mot0 else ""),
                _ms(mir.settling_s) + (_pct(mir.settling_s, mir0.settling_s) if mir0 else ""),
            ]
            lines.append(f"| {name} | {label} | " + " | ".join(cells) + f" | {p_rms} | {p_st} |")
    targets = ", ".join(f"{r.condition.name} {r.condition.target_settling_s * 1e3:.2f} ms" for r in results)
    lines.append("")
    lines.append(
        f"Twin (left) vs the paper's real galvano scanner (right). Target settling times: {targets}; "
        "settling band ±13.2 µrad; RMS over the window M_st..M_ed (target + 2.00 ms)."
    )
    return "\n".join(lines) + "\n"


def _md_table_to_html(md: str) -> str:
    rows = [ln for ln in md.splitlines() if ln.startswith("|") and not ln.startswith("| ---")]
    out = ["<table>"]
    for i, row in enumerate(rows):
        cells = [c.strip() for c in row.strip("|").split("|")]
        tag = "th" if i == 0 else "td"
        out.append("<tr>" + "".join(f"<{tag}>{html.escape(c)}</{tag}>" for c in cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def report_html(
    results: Sequence[ConditionResult],
    figures: dict[str, Path],
    settings: dict[str, Any],
    extra_settings: dict[str, Any],
    version: str,
) -> str:
    """One self-contained page: the table, every figure embedded as PNG, all settings."""
    table = table4_markdown(results)
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>ddff {html.escape(version)} — paper reproduction on the digital twin</title>",
        "<style>body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}"
        "table{border-collapse:collapse;font-size:0.9em}td,th{border:1px solid #bbb;padding:3px 8px}"
        "img{max-width:100%;border:1px solid #ddd;margin:0.5em 0}pre{background:#f4f4f4;padding:1em}</style>",
        "</head><body>",
        f"<h1>ddff {html.escape(version)}: data-driven additive FF on the galvano twin</h1>",
        "<h2>Table IV</h2>",
        _md_table_to_html(table),
        "<p>" + html.escape(table.strip().splitlines()[-1]) + "</p>",
    ]
    for number, path in figures.items():
        data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
        parts.append(f"<h2>Fig. {html.escape(number)}</h2>")
        parts.append(f"<img alt='Fig. {html.escape(number)}' src='data:image/png;base64,{data}'>")
    all_settings = {"experiment": settings, **extra_settings}
    parts.append(
        "<h2>Settings</h2><pre>" + html.escape(json.dumps(all_settings, indent=2, default=str)) + "</pre>"
    )
    parts.append("</body></html>")
    return "\n".join(parts)
