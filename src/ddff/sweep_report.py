"""``report.html`` of a sweep: one self-contained page (figures embedded as PNG).

The success table (ddff's safe design beside the paper's), histograms of the window RMS
and of the settling time before and after, the worst draws with their parameters and
their error against the band (the draw re-run here, deterministic), and which drawn
parameters the failures share (failure rate per tercile of each parameter).
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import warnings
from typing import Any

import numpy as np

from ._checks import checked_api
from .sweep import RUNS, record_stage

__all__ = ["report_html"]

_LABELS = {"ff_only": "model FF alone", "one_run": "one learning run", "two_runs": "two runs"}


def _png(fig: Any) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


#: The report's figures' style (a context, not a change of the user's matplotlib settings).
_STYLE = {"font.size": 9, "axes.grid": True, "grid.alpha": 0.3}


def _figure(ncols: int, figsize: tuple[float, float], **adjust: float) -> tuple[Any, Any]:
    """A figure without pyplot (no backend, no global state) and its row of axes.

    Its margins are fixed (``adjust``): ``tight_layout`` was a visible part of a sweep's time.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    ax = fig.subplots(1, ncols, squeeze=False)[0]
    fig.subplots_adjust(**adjust)
    return fig, ax


def _pct(x: float | None) -> str:
    return "—" if x is None else f"{100 * x:.1f} %"


def _table(summary: dict[str, Any]) -> str:
    conds = list(summary["by_condition"])
    rows = ["<table><tr><th>design</th><th>stage</th><th>all</th>" + "".join(f"<th>{c}</th>" for c in conds) + "</tr>"]
    for label, block in (("safe (ddff)", summary["success"]), ("paper", summary["paper"])):
        per = summary["by_condition"] if label.startswith("safe") else summary["paper"]["by_condition"]
        for st in RUNS:
            cells = "".join(f"<td>{_pct(per[c][st])}</td>" for c in conds)
            rows.append(f"<tr><td>{label}</td><td>{_LABELS[st]}</td><td><b>{_pct(block[st])}</b></td>{cells}</tr>")
    rows.append("</table>")
    return "\n".join(rows)


def _values(records: list[dict[str, Any]], design: str, stage: str, key: str) -> np.ndarray:
    v = [(record_stage(r, design, stage) or {}).get(key) for r in records]
    return np.array([x for x in v if x is not None], dtype=float)


def _histograms(records: list[dict[str, Any]], band: float, target: dict[str, float]) -> str:
    import matplotlib

    with matplotlib.rc_context(_STYLE):
        fig, ax = _figure(2, (10, 3.6), left=0.07, right=0.98, bottom=0.15, top=0.88, wspace=0.2)
        _fill_histograms(ax, records, target)
        fig.suptitle(f"Before (model FF alone) and after one learning run; band ±{band * 1e6:.3g} µrad")
        return f"<img alt='histograms' src='{_png(fig)}'>"


def _fill_histograms(ax: Any, records: list[dict[str, Any]], target: dict[str, float]) -> None:
    for design, stage, color in (
        ("safe", "ff_only", "grey"),
        ("paper", "one_run", "tab:orange"),
        ("safe", "one_run", "tab:blue"),
    ):
        rms = _values(records, design, stage, "rms_motor_rad") * 1e6
        if rms.size:
            ax[0].hist(
                rms, bins=40, alpha=0.55, color=color, label=f"{design if stage != 'ff_only' else ''} {_LABELS[stage]}"
            )
        late = []
        for r in records:
            m = record_stage(r, design, stage)
            if m is None:
                continue
            st = m.get("settling_motor_s")
            late.append(((st if st is not None else math.inf) - target[r["condition"]]) * 1e3)
        late_a = np.clip(np.array(late), -0.5, 1.0)
        if late_a.size:
            ax[1].hist(late_a, bins=40, alpha=0.55, color=color)
    ax[0].set_xlabel("window RMS, motor [µrad]")
    ax[0].set_ylabel("draw-conditions")
    if ax[0].get_legend_handles_labels()[0]:  # nothing to label when every draw was unstable
        ax[0].legend(fontsize=7)
    ax[1].axvline(0.0, color="red", ls=":")
    ax[1].set_xlabel("settling − target, motor [ms] (clipped to −0.5..1; 1: not settled)")


def _worst(records: list[dict[str, Any]], k: int = 6) -> list[dict[str, Any]]:
    def badness(r: dict[str, Any]) -> float:
        m = record_stage(r, "safe", "one_run")
        if m is None:
            return -math.inf
        return max(m["peak_after_motor_rad"], m["peak_after_mirror_rad"])

    stable = [r for r in records if r.get("stable") and record_stage(r, "safe", "one_run") is not None]
    return sorted(stable, key=badness, reverse=True)[:k]


def _worst_plots(worst: list[dict[str, Any]], cfg: Any, seed: int, noise: float | None) -> str:
    """Re-run the worst draws (learning run and the safe design's run) and plot their errors."""
    if not worst:
        return ""
    from .config import config_to_dict
    from .sweep import study_setup

    doc_json = json.dumps(config_to_dict(cfg), sort_keys=True)
    s = study_setup(doc_json, cfg.source)
    import matplotlib

    n = min(len(worst), 3)
    with matplotlib.rc_context(_STYLE):
        fig, ax = _figure(n, (4 * n, 3.2), left=0.08, right=0.98, bottom=0.15, top=0.9, wspace=0.25)
        _fill_worst(ax, worst[:n], s, cfg, seed, noise)
        return f"<img alt='worst draws' src='{_png(fig)}'>"


def _fill_worst(
    ax: Any, worst: list[dict[str, Any]], s: dict[str, Any], cfg: Any, seed: int, noise: float | None
) -> None:
    from .sweep import draw_design, drawn_params, simulator, validation_twin
    from .twin import GalvoTwin

    names = list(s["conds"])
    for j, rec in enumerate(worst):
        cond, ff = s["conds"][rec["condition"]]
        params = drawn_params(s, seed, rec["draw"], noise)
        twin = GalvoTwin(params, dt=cfg.dt)
        sim = simulator(s, ff, seed, rec["draw"], names.index(rec["condition"]))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            run0 = sim(twin, 0)
            d1 = draw_design("safe", s, ff, cond, run0, None, None)
            run1 = sim(validation_twin(cfg, params, "safe")[1], 1, d1.tf())
        t = np.arange(run0.y_mot.size) * cfg.dt * 1e3
        a = ax[j]
        a.plot(t, (cond.stroke_rad - run0.y_mot) * 1e6, color="grey", lw=0.8, label="model FF alone")
        a.plot(t, (cond.stroke_rad - run1.y_mot) * 1e6, color="tab:blue", label="motor, safe design")
        a.plot(t, (cond.stroke_rad - run1.y_mir) * 1e6, color="tab:purple", ls="--", label="mirror")
        b = cfg.band * 1e6
        a.axhspan(-b, b, color="tab:green", alpha=0.12)
        a.axvline(cond.target_settling_s * 1e3, color="red", ls=":")
        a.set_ylim(-4 * b, 4 * b)
        a.set_title(f"draw {rec['draw']} {rec['condition']}")
        a.set_xlabel("time [ms]")
        if j == 0:
            a.set_ylabel("Y_r − y [µrad]")
            if a.get_legend_handles_labels()[0]:
                a.legend(fontsize=6)


def _attribution(records: list[dict[str, Any]]) -> str:
    """Failure rate of the safe design's one-run result per tercile of every drawn parameter."""
    stable = [r for r in records if r.get("stable") and record_stage(r, "safe", "one_run") is not None]
    if not stable:
        return "<p>no stable draws</p>"
    fails = np.array([not record_stage(r, "safe", "one_run")["meets"] for r in stable])
    keys = [k for k, v in stable[0]["params"].items() if isinstance(v, (int, float))]
    rows = ["<table><tr><th>parameter</th><th>low third</th><th>middle third</th><th>high third</th></tr>"]
    for key in keys:
        v = np.array([r["params"][key] for r in stable], dtype=float)
        if np.ptp(v) == 0:
            continue
        q1, q2 = np.quantile(v, [1 / 3, 2 / 3])
        parts = []
        for mask in (v <= q1, (v > q1) & (v <= q2), v > q2):
            parts.append(f"<td>{_pct(float(np.mean(fails[mask])) if mask.any() else None)}</td>")
        rows.append(f"<tr><td>{html.escape(key)}</td>{''.join(parts)}</tr>")
    rows.append("</table>")
    return "\n".join(rows)


def report_html(records: list[dict[str, Any]], summary: dict[str, Any], cfg: Any) -> str:
    """The sweep's self-contained HTML page.

    Parameters
    ----------
    records : list of dict
        The sweep's records.
    summary : dict
        Its ``summary.json`` document.
    cfg : AxisConfig
        The axis swept (band, conditions, spread).

    Returns
    -------
    str
    """
    target = {name: c.target_settling_s for name, c in cfg.conditions.items()}
    worst = _worst(records)
    w_rows = [
        "<table><tr><th>draw</th><th>condition</th><th>peak after target motor / mirror [µrad]</th>"
        "<th>peak |u| [V]</th><th>parameters</th></tr>"
    ]
    for r in worst:
        m = record_stage(r, "safe", "one_run")
        params = ", ".join(f"{k} {v:.4g}" for k, v in r["params"].items() if isinstance(v, (int, float)))
        w_rows.append(
            f"<tr><td>{r['draw']}</td><td>{r['condition']}</td><td>{m['peak_after_motor_rad'] * 1e6:.2f} / "
            f"{m['peak_after_mirror_rad'] * 1e6:.2f}</td><td>{m['peak_u_v']:.2f}</td>"
            f"<td style='font-size:0.8em'>{html.escape(params)}</td></tr>"
        )
    w_rows.append("</table>")
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>ddff sweep</title>",
        "<style>body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}"
        "table{border-collapse:collapse;font-size:0.9em;margin:0.5em 0}td,th{border:1px solid #bbb;padding:3px 8px}"
        "img{max-width:100%}</style></head><body>",
        f"<h1>ddff sweep: {summary['draws']} draws of {html.escape(cfg.name)}, seed {summary['seed']}</h1>",
        f"<p>{summary['stable']} stable, {summary['unstable']} unstable (left out). Meets spec: motor and mirror "
        f"inside ±{cfg.band * 1e6:.3g} µrad from the target time to the window end; fractions over the stable "
        "draws and their conditions.</p>",
        _table(summary),
        "<h2>Window RMS and settling, before and after</h2>",
        _histograms(records, cfg.band, target),
        "<h2>The worst draws (safe design, one learning run)</h2>",
        "\n".join(w_rows),
        _worst_plots(worst, cfg, summary["seed"], summary.get("noise_rad")),
        "<h2>What the failures share</h2><p>Failure rate of the safe design after one run, by tercile of "
        "each drawn parameter.</p>",
        _attribution(records),
        "<h2>Summary</h2><pre>" + html.escape(json.dumps(summary, indent=2)) + "</pre>",
        "</body></html>",
    ]
    return "\n".join(parts)


# Arguments that do not bind (unknown keyword, missing or extra argument) are a DDFFInputError.
checked_api(globals())
