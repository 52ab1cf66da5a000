"""`ddff reproduce`: schema, files, determinism, the paper's result on the twin."""

import json
import math
import os

import pytest

from _browser import chromium, images_loaded
from ddff.cli import main

FIGS = [
    "2_frf",
    "4_fm",
    "5_trajectories",
    "6_without_fa",
    "7_fa",
    "8_uaff",
    "9_with_fa",
    "10_emot",
    "11_prediction",
    "_safe",
    "_effort",
    "_joint",  # the session's run is made with --joint (tests/conftest.py)
]
METRIC_KEYS = {"rms_motor_rad", "rms_mirror_rad", "settling_motor_s", "settling_mirror_s"}


@pytest.fixture
def out(reproduced):
    return reproduced


def test_results_schema(out):
    doc = json.loads((out / "results.json").read_text())
    assert isinstance(doc["version"], str) and isinstance(doc["settings"], dict)
    names = [c["name"] for c in doc["conditions"]]
    assert names == ["C1", "C2", "C3"]
    for c in doc["conditions"]:
        assert isinstance(c["stroke_rad"], float) and isinstance(c["target_settling_s"], float)
        m_st, m_ed = c["window"]
        assert m_ed - m_st == 100 and len(c["rho"]) == 8
        assert METRIC_KEYS <= set(c["without"]) and METRIC_KEYS <= set(c["with"])
        assert isinstance(c["predicted_rms_motor_rad"], float)


def test_the_result_settles_by_target_and_halves_rms(out):
    """With F_a both outputs settle by the target in every condition
    and the window RMS drops by >= 50 %; without F_a every condition misses it."""
    _check_result(out)


def _check_result(out):
    doc = json.loads((out / "results.json").read_text())
    for c in doc["conditions"]:
        w, wo, target = c["with"], c["without"], c["target_settling_s"]
        for out_name in ("motor", "mirror"):
            assert w[f"settling_{out_name}_s"] is not None and w[f"settling_{out_name}_s"] <= target + 1e-12
            assert w[f"rms_{out_name}_rad"] <= 0.5 * wo[f"rms_{out_name}_rad"], (c["name"], out_name)
            st = wo[f"settling_{out_name}_s"]
            assert st is None or st > target, (c["name"], out_name)
            assert 3e-6 <= wo[f"rms_{out_name}_rad"] <= 15e-6, (c["name"], out_name)
        # Sect. IV-C: without F_a the tracking error sits at 0.5-1.2 kHz
        assert 500.0 <= c["error_peak_hz_without"] <= 1200.0, c["name"]
        # the prediction of eq. (11) is close to what the validation run measured
        # on the nonlinear twin (friction, quantization, noise) the prediction misses the
        # validation RMS by 3.6-11 % (seed 0); 20 % leaves room for other seeds
        assert math.isclose(c["predicted_rms_motor_rad"], w["rms_motor_rad"], rel_tol=0.2)


def test_files_table_and_figures(out):
    table = (out / "table4.md").read_text()
    doc = json.loads((out / "results.json").read_text())
    # every twin cell is what results.json holds (the paper's columns are constants)
    for c in doc["conditions"]:
        for label, key in (("w/o", "without"), ("w/", "with"), ("safe", "safe")):
            row = next(ln for ln in table.splitlines() if ln.startswith(f"| {c['name']} | {label} |"))
            cells = [x.strip() for x in row.strip("|").split("|")]
            assert cells[2].split(" ")[0] == f"{c[key]['rms_motor_rad'] * 1e6:.2f}"
            assert cells[3].split(" ")[0] == f"{c[key]['rms_mirror_rad'] * 1e6:.2f}"
            assert cells[4].split(" ")[0] == f"{c[key]['settling_motor_s'] * 1e3:.2f}"
    for f in FIGS:
        png = out / f"fig{f}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len(FIGS) and "Settings" in html
    assert not list(out.glob(".*.tmp"))


def test_same_seed_same_numbers(out):
    """The CLI's results.json is the library's experiment, number for number (and so
    deterministic: the library run here is a second run with the same seed)."""
    from ddff.experiment import ExperimentSettings, run_experiment
    from ddff.report import results_dict

    a = json.loads((out / "results.json").read_text())["conditions"]
    b = results_dict(run_experiment(ExperimentSettings(seed=0)), {}, "")["conditions"]
    assert a == json.loads(json.dumps(b))


def test_unwritable_out_is_one_line_error(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["reproduce", "--out", str(blocker / "sub")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out" in err[0]


@pytest.mark.skipif(chromium() is None, reason="headless Chromium not installed")
def test_report_renders_in_headless_chromium(out, tmp_path):
    """Render report.html and count images that decoded (naturalWidth > 0)."""
    assert images_loaded((out / "report.html").read_text(), tmp_path) == (len(FIGS), len(FIGS))


def test_safe_design_beside_the_paper(out):
    """results.json per condition has "safe" beside "with"; on the default twin the
    safe design meets spec (motor and mirror) with peak |u| <= 12 V and |u_aff| <= 3 V, cuts
    the window RMS >= 50 % against the model FF alone, and the run on the twin saturating at
    12 V gives the same metrics (the limit is never reached)."""
    doc = json.loads((out / "results.json").read_text())
    for c in doc["conditions"]:
        s, w, wo = c["safe"], c["with"], c["without"]
        assert "peak_u_v" in w and w["peak_u_v"] > 12.0  # the paper's design asks more than the amplifier has
        assert s["meets_spec_motor"] and s["meets_spec_mirror"], c["name"]
        assert s["peak_u_v"] <= 12.0 and s["peak_u_aff_v"] <= 3.0 * (1 + 1e-9)
        assert s["rms_motor_rad"] <= 0.5 * wo["rms_motor_rad"] and s["rms_mirror_rad"] <= 0.5 * wo["rms_mirror_rad"]
        assert s["saturated"]["max_abs_diff_y_mot_rad"] == 0.0
        assert s["saturated"]["rms_motor_rad"] == s["rms_motor_rad"]


JOINT_KEYS = {
    "stroke_rad",
    "seen",
    "target_settling_s",
    "rms_motor_rad",
    "rms_mirror_rad",
    "rms_motor_without_rad",
    "rms_mirror_without_rad",
    "settling_motor_s",
    "settling_mirror_s",
    "meets_spec_motor",
    "meets_spec_mirror",
    "peak_u_v",
}


def test_reproduce_joint_one_scheduled_fa_serves_every_move(out):
    """On the twin (seed 0): the F_a scheduled on the stroke, learned from
    C1-C3, settles every move -- learned and not (0.75, 1.5, 3 mrad) -- by its target,
    motor and mirror, with the window RMS at most half of the model FF alone's."""
    doc = json.loads((out / "results.json").read_text())["joint"]
    assert {"fixed", "scheduled"} <= set(doc)
    assert len(doc["fixed"]["rho"]) == 8 and len(doc["scheduled"]["rho"]) == 2  # ("1", "log") x 8 taps
    for design in ("fixed", "scheduled", "per_move"):
        val = doc[design]["validation"]
        assert [v["seen"] for v in val] == [True] * 3 + [False] * 3
        assert [v["stroke_rad"] for v in val][3:] == [0.75e-3, 1.5e-3, 3e-3]
        for v in val:
            assert JOINT_KEYS <= set(v) and len(v["rho"]) == 8  # the parameters this move ran with
    for v in doc["scheduled"]["validation"]:
        for o in ("motor", "mirror"):
            assert v[f"meets_spec_{o}"], (v["stroke_rad"], o)
            assert v[f"settling_{o}_s"] is not None and v[f"settling_{o}_s"] <= v["target_settling_s"] + 1e-12
            assert v[f"rms_{o}_rad"] <= 0.5 * v[f"rms_{o}_without_rad"], (v["stroke_rad"], o)
    assert (out / "fig_joint.png").stat().st_size > 10_000
    table = (out / "joint.md").read_text()
    assert "| S3 | 3 mrad |" in table and "scheduled F_a" in table
    assert "One feedforward for every move" in (out / "report.html").read_text()


def test_figures_are_the_same_drawn_in_one_process_or_two(tmp_path, monkeypatch):
    """The forked child draws every other figure; drawn serially (DDFF_FIGURES_SERIAL=1, and
    whenever another Python thread runs) the PNG files are the same bytes."""
    import multiprocessing as mp
    import os
    import threading

    from ddff.plots import render_parallel

    def job(k):
        return (str(k), _draw_one, (k, tmp_path / f"{k}.png"))

    # earlier tests of the session may have left threads (a Dask client's): then no fork
    forks = "fork" in mp.get_all_start_methods() and (os.cpu_count() or 1) > 1 and threading.active_count() == 1
    par = render_parallel([job(k) for k in range(4)])
    first = {k: p.read_bytes() for k, p in par.items()}
    pids = [int((tmp_path / f"{k}.pid").read_text()) for k in range(4)]
    if forks:
        assert pids[0] == pids[2] == os.getpid() and pids[1] == pids[3] != os.getpid()  # every other one forked
    else:
        assert set(pids) == {os.getpid()}
    monkeypatch.setenv("DDFF_FIGURES_SERIAL", "1")
    ser = render_parallel([job(k) for k in range(4)])
    assert list(ser) == ["0", "1", "2", "3"] and {k: p.read_bytes() for k, p in ser.items()} == first
    monkeypatch.delenv("DDFF_FIGURES_SERIAL")
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:
        again = render_parallel([job(k) for k in range(4)])  # another thread runs: drawn here
    finally:
        stop.set()
        t.join()
    assert {k: p.read_bytes() for k, p in again.items()} == first


def _draw_one(k, path):
    from ddff.plots import _plt, _save

    fig, ax = _plt().subplots(figsize=(3, 2))
    ax.plot([0, 1, 2], [0, k, 2 * k])
    ax.set_title(f"figure {k}")
    import os

    path.with_suffix(".pid").write_text(str(os.getpid()))
    return _save(fig, path)


_WORKER_SCRIPT = r"""
import os, sys, threading
from pathlib import Path
from ddff import plots

out = Path(sys.argv[1])

def draw(k, path):
    fig, ax = plots._plt().subplots(figsize=(3, 2))
    ax.plot([0, 1, 2], [0, k, 2 * k])
    ax.set_title(f"figure {k}")
    path.with_suffix(".pid").write_text(str(os.getpid()))
    return plots._save(fig, path)

def jobs(tag):
    return [(str(k), draw, (k, out / f"{tag}{k}.png")) for k in range(4)]

assert threading.active_count() == 1
os.environ["DDFF_FIGURES_SERIAL"] = "1"
assert plots.FigureWorker.start() is None          # serial asked: no second process
ser = plots.render_parallel(jobs("s"))
del os.environ["DDFF_FIGURES_SERIAL"]
idle = plots.FigureWorker.start()                  # never used: exits when closed (twice is fine)
idle.close()
idle.close()
worker = plots.FigureWorker.start()
par = plots.render_parallel(jobs("p"), worker)
same = all(ser[k].read_bytes() == par[k].read_bytes() for k in ser)
pids = {int((out / f"p{k}.pid").read_text()) for k in range(4)}

fall = [(str(k), lambda k, path: draw(k, path), (k, out / f"f{k}.png")) for k in range(3)]  # unpicklable: here
fallback = plots.render_parallel(fall, plots.FigureWorker.start())
fpids = {int((out / f"f{k}.pid").read_text()) for k in range(3)}
pair = plots.start_figure_workers(2)               # two workers draw everything, this process waits
two = plots.render_parallel(jobs("q"), pair)
same2 = all(ser[k].read_bytes() == two[k].read_bytes() for k in ser)
qpids = {int((out / f"q{k}.pid").read_text()) for k in range(4)}
print(same, len(pids), os.getpid() in pids, list(fallback) == ["0", "1", "2"], fpids == {os.getpid()},
      same2, len(pair), len(qpids), os.getpid() in qpids)
"""


def test_figure_worker_draws_its_share_with_the_same_bytes(tmp_path):
    """A FigureWorker forked before the work (matplotlib imported there meanwhile) draws
    the share render_parallel hands it: the same PNG bytes as drawn serially, two
    processes drawing; one never used just exits; unpicklable jobs are drawn here; two
    workers (ddff reproduce's) draw everything between them. Run in a fresh interpreter:
    this session's other threads (a Dask client) forbid a fork."""
    import subprocess
    import sys

    if (os.cpu_count() or 1) < 2:
        pytest.skip("one CPU: no second process")
    run = subprocess.run(
        [sys.executable, "-c", _WORKER_SCRIPT, str(tmp_path)], capture_output=True, text=True, timeout=120
    )
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["True", "2", "True", "True", "True", "True", "2", "2", "False"]


def test_reproduce_refuses_bad_arguments_before_any_work(tmp_path):
    """ddff.reproduce with a non-path, a directory that does not exist, settings of the wrong
    type or an unknown identification mode: one DDFFInputError naming the argument (it was
    a TypeError, or a failure after the simulations inside a figure worker)."""
    import ddff
    from ddff.errors import DDFFInputError

    with pytest.raises(DDFFInputError, match="out_dir must be a file path"):
        ddff.reproduce(3)
    with pytest.raises(DDFFInputError, match="not an existing directory"):
        ddff.reproduce(tmp_path / "missing")
    with pytest.raises(DDFFInputError, match="settings must be an ExperimentSettings"):
        ddff.reproduce(tmp_path, settings=5)
    with pytest.raises(DDFFInputError, match="identified must be None, 'latency' or 'estimate'"):
        ddff.reproduce(tmp_path, identified="x")
    assert not any(tmp_path.iterdir())
