"""The paper reproduced end to end (:func:`reproduce`): results.json, table4.md, the
figures and a self-contained report.html."""

from __future__ import annotations

import base64
import dataclasses
import html
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._checks import checked_api, sequence_of
from ._io import write_atomic
from .errors import DDFFInputError
from .experiment import ConditionResult, ExperimentSettings
from .metrics import SETTLING_BAND_RAD
from .scenarios import PAPER_TABLE4

__all__ = ["reproduce", "Reproduction", "results_dict", "table4_markdown", "report_html", "write_atomic"]


def _finite(v: Any) -> Any:
    """JSON has no inf: a run that never settles reports settling time null."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_finite(x) for x in v]
    return v


def results_dict(results: Sequence[ConditionResult], settings: dict[str, Any], version: str) -> dict[str, Any]:
    """The results.json document (SI units).

    Non-finite floats (a run that never settles has settling time ``inf``) become
    None, JSON null.

    Parameters
    ----------
    results : sequence of ConditionResult
        One per condition; each becomes its :meth:`ConditionResult.to_dict` entry.
    settings : dict
        Every setting of the run (:meth:`ExperimentSettings.to_dict` plus extra
        entries such as the design model), stored under ``"settings"``.
    version : str
        The ddff version that produced the results.

    Returns
    -------
    dict
        ``{"version": ..., "settings": ..., "conditions": [...]}``, JSON-able.
    """
    return _finite({"version": version, "settings": settings, "conditions": [r.to_dict() for r in results]})


def _pct(new: float, old: float) -> str:
    if not (math.isfinite(new) and math.isfinite(old)) or old == 0:
        return ""
    return f" ({100 * (new - old) / old:+.1f} %)"


def _ms(v: float) -> str:
    return f"{v * 1e3:.2f}" if math.isfinite(v) else "not settled"


def table4_markdown(results: Sequence[ConditionResult]) -> str:
    """Table IV layout: twin without/with F_a, percentage change, paper beside it.

    Parameters
    ----------
    results : sequence of ConditionResult
        One per condition, two rows each (without and with F_a); the paper's values
        are shown for the conditions :data:`~ddff.scenarios.PAPER_TABLE4` has.

    Returns
    -------
    str
        A markdown table (RMS in urad, settling times in ms) and a note line.
    """
    lines = [
        "| Condition | Additive FF | RMS motor [µrad] | RMS mirror [µrad] | settling motor [ms] | "
        "settling mirror [ms] | paper RMS motor / mirror [µrad] | paper settling motor / mirror [ms] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for res in sequence_of("results", results, ConditionResult):
        name = res.condition.name
        rows = [
            ("w/o", res.without_motor, res.without_mirror, None, None, False),
            ("w/", res.with_motor, res.with_mirror, res.without_motor, res.without_mirror, True),
        ]
        if res.safe_motor is not None:
            rows.append(("safe", res.safe_motor, res.safe_mirror, res.without_motor, res.without_mirror, None))
        for label, mot, mir, mot0, mir0, with_fa in rows:
            paper = PAPER_TABLE4.get((name, with_fa)) if with_fa is not None else None
            p_rms = f"{paper.rms_motor_rad * 1e6:.2f} / {paper.rms_mirror_rad * 1e6:.2f}" if paper else "—"
            p_st = f"{paper.settling_motor_s * 1e3:.2f} / {paper.settling_mirror_s * 1e3:.2f}" if paper else "—"
            cells = [
                f"{mot.rms_rad * 1e6:.2f}" + (_pct(mot.rms_rad, mot0.rms_rad) if mot0 else ""),
                f"{mir.rms_rad * 1e6:.2f}" + (_pct(mir.rms_rad, mir0.rms_rad) if mir0 else ""),
                _ms(mot.settling_s) + (_pct(mot.settling_s, mot0.settling_s) if mot0 else ""),
                _ms(mir.settling_s) + (_pct(mir.settling_s, mir0.settling_s) if mir0 else ""),
            ]
            lines.append(f"| {name} | {label} | " + " | ".join(cells) + f" | {p_rms} | {p_st} |")
    targets = ", ".join(f"{r.condition.name} {r.condition.target_settling_s * 1e3:.2f} ms" for r in results)
    lengths = sorted({r.condition.window_length * r.condition.dt * 1e3 for r in results})
    band = results[0].with_motor.band_rad if results else SETTLING_BAND_RAD
    lines.append("")
    safe = [r for r in results if r.safe_design is not None]
    if safe:
        peaks = ", ".join(
            f"{r.condition.name} {np.max(np.abs(r.validation.u)):.1f} / {np.max(np.abs(r.safe_validation.u)):.1f} V"
            for r in safe
        )
        lines.append("")
        lines.append(
            "w/: the paper's design (motor error only, unconstrained); safe: ddff's design (motor and mirror, "
            f"effort, |u| and |u_aff| limits, settling as a constraint). Peak |u| paper / safe: {peaks}."
        )
    lines.append(
        f"Twin (left) vs the paper's real galvano scanner (right). Target settling times: {targets}; "
        f"settling band ±{band * 1e6:.3g} µrad; RMS over the window M_st..M_ed "
        f"(target + {' / '.join(f'{x:.2f}' for x in lengths)} ms)."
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
    *,
    joint: str | None = None,
) -> str:
    """One self-contained page: the table, every figure embedded as PNG, all settings.

    Parameters
    ----------
    results : sequence of ConditionResult
        The conditions, shown as Table IV (:func:`table4_markdown`).
    figures : dict of str to Path
        Figure label (e.g. ``"9"``) to an existing PNG file, embedded base64 in this
        order (as :func:`ddff.plots.write_figures` returns them).
    settings : dict
        Experiment settings (:meth:`ExperimentSettings.to_dict`), shown under
        ``"experiment"``.
    extra_settings : dict
        Further settings shown beside them (design model, margins, twin ...); values
        that are not JSON-able are shown as ``str``.
    version : str
        The ddff version, in the title.
    joint : str, optional
        The joint designs' table (markdown, :meth:`ddff.experiment.JointResult.table_markdown`),
        shown after Table IV.

    Returns
    -------
    str
        The HTML document.
    """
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
    if joint is not None:
        parts += [
            "<h2>One feedforward for every move (--joint)</h2>",
            _md_table_to_html(joint),
            "<p>" + html.escape(joint.strip().splitlines()[-1]) + "</p>",
        ]
    for number, path in figures.items():
        data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
        parts.append(f"<h2>Fig. {html.escape(number)}</h2>")
        parts.append(f"<img alt='Fig. {html.escape(number)}' src='data:image/png;base64,{data}'>")
    all_settings = {"experiment": settings, **extra_settings}
    parts.append("<h2>Settings</h2><pre>" + html.escape(json.dumps(all_settings, indent=2, default=str)) + "</pre>")
    parts.append("</body></html>")
    return "\n".join(parts)


@dataclass(frozen=True, eq=False)
class Reproduction:
    """What :func:`reproduce` produced.

    Attributes
    ----------
    results : list of ConditionResult
        One per condition.
    document : dict
        The results.json document.
    table : str
        Table IV as markdown (table4.md).
    files : dict of str to Path
        Every file written, by role (``"results"``, ``"table"``, ``"report"``, ``"fig 9"``...).
    """

    results: list[ConditionResult]
    document: dict[str, Any]
    table: str
    files: dict[str, Path]


def reproduce(
    out_dir: str | Path,
    settings: ExperimentSettings | None = None,
    *,
    identified: str | None = None,
    joint: bool = False,
    progress: Callable[[str], None] | None = None,
) -> Reproduction:
    """The paper end to end on the digital twin, every result written into ``out_dir``.

    Designs the deadbeat FF on the Table II model (or on a model identified from the
    twin's measured FRF), runs C1-C3 on the twin, designs F_a from each learning run,
    validates it, and writes ``results.json``, ``table4.md``, the figures 2 and 4-11 as
    PNG and a self-contained ``report.html``.

    Parameters
    ----------
    out_dir : str or Path
        Existing, writable directory.
    settings : ExperimentSettings, optional
        Seed, order, basis... (default: the paper's).
    identified : {"latency", "estimate"} or None
        Design with the model identified from the twin's closed-loop FRF, its dead time
        the DSP latency or estimated (:func:`ddff.experiment.identified_design_plant`);
        None: the Table II model.
    joint : bool
        Also design one fixed and one stroke-scheduled F_a from the three learning runs
        and validate them, with the per-move designs, on C1-C3 and on moves not learned
        from (:func:`ddff.experiment.run_joint`): results.json ``"joint"``, ``joint.md``,
        ``fig_joint.png`` and a section of the report.
    progress : callable, optional
        Called with one-line progress messages.

    Returns
    -------
    Reproduction
    """
    from ._checks import as_path
    from .plots import start_figure_workers

    out = as_path("out_dir", out_dir)
    if not out.is_dir():
        raise DDFFInputError(f"out_dir {out}: not an existing directory (create it first)")
    if settings is not None and not isinstance(settings, ExperimentSettings):
        raise DDFFInputError(f"settings must be an ExperimentSettings, got {type(settings).__name__}")
    if identified not in (None, "latency", "estimate"):
        raise DDFFInputError(f"identified must be None, 'latency' or 'estimate', got {identified!r}")
    settings = settings or ExperimentSettings()
    say = progress or (lambda msg: None)
    workers = start_figure_workers(2)  # import matplotlib in two processes while this one computes
    try:
        return _reproduce_with(out, settings, identified, joint, say, workers)
    finally:
        for w in workers:
            w.close()


def _reproduce_with(
    out: Path,
    settings: ExperimentSettings,
    identified: str | None,
    joint: bool,
    say: Callable[[str], None],
    worker: Any,
) -> Reproduction:
    """:func:`reproduce` once its figure worker (or None) is started."""
    from ._version import __version__
    from .experiment import identified_design_plant, run_experiment
    from .feedback import default_feedback
    from .margins import loop_margins
    from .plant import ModalPlant
    from .plots import write_figures
    from .twin import GalvoTwin, TwinParams

    controller = default_feedback(settings.dt)
    twin_params = TwinParams(**settings.twin_overrides)
    twin = GalvoTwin(twin_params, dt=settings.dt)
    identification: dict[str, Any] = {}
    if identified is not None:
        plant, identification = identified_design_plant(
            identified, settings=settings, controller=controller, twin=twin, out=out, progress=say
        )
    else:
        plant = ModalPlant()
    model = plant.discretize(settings.dt, dead_time=settings.model_dead_time)  # type: ignore[arg-type]
    margins = loop_margins(model, controller)
    say(f"feedback: {margins}")
    results = run_experiment(settings, model=model, controller=controller, twin=twin, progress=say)
    joint_result = None
    if joint:
        from .experiment import run_joint

        joint_result = run_joint(
            results, model=model, controller=controller, twin=twin, settings=settings, progress=say
        )
    say("figures")
    figures = write_figures(results, out, model=model, twin=twin, worker=worker)
    if joint_result is not None:
        from .plots import fig_joint

        figures["joint (RMS against stroke)"] = fig_joint(joint_result, out / "fig_joint.png")
    identified_png = out / "fig_identified_frf.png"
    if identification and identified_png.is_file():
        figures = {"2 (identified model vs measured FRF)": identified_png, **figures}
    extra = {
        "design_model": dataclasses.asdict(plant),
        "feedback_margins": dataclasses.asdict(margins),
        "twin": dataclasses.asdict(twin_params),
        **identification,
    }
    doc = results_dict(results, {**settings.to_dict(), **extra}, __version__)
    table = table4_markdown(results)
    joint_md = None
    if joint_result is not None:
        doc["joint"] = _finite(joint_result.to_dict())
        joint_md = joint_result.table_markdown()
    say("results.json, table4.md, report.html")
    files = {f"fig {k}": Path(v) for k, v in figures.items()}
    files["results"] = write_atomic(out / "results.json", json.dumps(doc, indent=2, default=str) + "\n")
    files["table"] = write_atomic(out / "table4.md", table)
    if joint_md is not None:
        files["joint"] = write_atomic(out / "joint.md", joint_md)
    files["report"] = write_atomic(
        out / "report.html", report_html(results, figures, settings.to_dict(), extra, __version__, joint=joint_md)
    )
    return Reproduction(results=results, document=doc, table=table, files=files)


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
