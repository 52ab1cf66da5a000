"""``ddff sweep`` / :func:`ddff.sweep.sweep`: deterministic, resumable, the contract's files.

A one-condition axis (C1 of the template) keeps each draw ~0.3 s; three draws suffice
to check the contracts. The success figures themselves are measured in
``benchmarks/robustness.py`` and ``docs/robustness.md``.
"""

import json
import re
import shutil

import pytest
import tomllib

from _browser import chromium, images_loaded
from _cluster import local_cluster
from ddff.cli import main
from ddff.config import TEMPLATE, parse_config
from ddff.errors import DDFFInputError
from ddff.sweep import sweep

pytestmark = pytest.mark.filterwarnings("ignore::ddff.errors.DDFFWarning")


def _one_condition(text: str) -> str:
    return re.sub(r"\[conditions\.C[23]\][^\[]*", "", text)


@pytest.fixture(scope="module")
def cfg_path(tmp_path_factory):
    p = tmp_path_factory.mktemp("sweep") / "axis.toml"
    p.write_text(_one_condition(TEMPLATE))
    return p


@pytest.fixture(scope="module")
def reference(cfg_path, tmp_path_factory):
    out = tmp_path_factory.mktemp("ref")
    return sweep(str(cfg_path), draws=3, seed=7, out=out, workers=1), out


def test_contract_files_and_summary(reference):
    res, out = reference
    assert {p.name for p in out.iterdir()} >= {"draws.jsonl", "summary.json", "report.html"}
    s = json.loads((out / "summary.json").read_text())
    assert s["draws"] == 3 and s["stable"] + s["unstable"] == 3 and s["seed"] == 7
    assert set(s["success"]) == {"ff_only", "one_run", "two_runs"} and set(s["by_condition"]) == {"C1"}
    assert set(s["paper"]) >= {"ff_only", "one_run", "two_runs"}
    assert set(s["rms_motor_rad"]) == {"ff_only", "one_run", "two_runs"}
    lines = [json.loads(x) for x in (out / "draws.jsonl").read_text().splitlines()]
    assert sorted((r["draw"], r["condition"]) for r in lines) == [(0, "C1"), (1, "C1"), (2, "C1")]
    for r in lines:
        assert {"draw", "condition", "stable", "params"} <= set(r)
        if r["stable"]:
            assert {"ff_only", "designs"} <= set(r) and set(r["designs"]) == {"safe", "paper"}
            assert "peak_u_v" in r["designs"]["safe"]["one_run"] and "prediction_miss_rad" in r["designs"]["safe"]
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 1 and "What the failures share" in html


def test_same_seed_same_summary_whatever_the_workers(cfg_path, reference, tmp_path):
    res, _ = reference
    two = sweep(str(cfg_path), draws=3, seed=7, out=tmp_path / "w2", workers=2)
    assert two.summary == res.summary

    def strip(recs):  # the wall time of each draw is the only thing allowed to differ
        return [{k: v for k, v in r.items() if k != "time_s"} for r in recs]

    assert strip(two.records) == strip(res.records)


def test_interrupted_sweep_resumes_without_loss_or_duplicates(cfg_path, reference, tmp_path):
    res, done = reference
    out = tmp_path / "resume"
    shutil.copytree(done, out)  # the finished study, as the same sweep into `out` would have left it
    draws = out / "draws.jsonl"
    lines = draws.read_text().splitlines()
    # a kill mid-write: the last record half written, and one draw missing
    kept = [ln for ln in lines if json.loads(ln)["draw"] != 1]
    draws.write_text("\n".join(kept) + "\n" + lines[0][: len(lines[0]) // 2])
    again = sweep(str(cfg_path), draws=3, seed=7, out=out, workers=1)
    assert again.summary == res.summary
    keys = [(json.loads(x)["draw"], json.loads(x)["condition"]) for x in draws.read_text().splitlines()]
    assert sorted(keys) == [(0, "C1"), (1, "C1"), (2, "C1")]  # every draw exactly once


def test_another_study_in_the_same_directory_is_refused(cfg_path, reference):
    _, out = reference
    with pytest.raises(DDFFInputError, match="another config, seed or noise"):
        sweep(str(cfg_path), draws=3, seed=8, out=out, workers=1)


def test_cli_and_its_errors(cfg_path, tmp_path, capsys):
    out = tmp_path / "cli"
    argv = ["sweep", "--config", str(cfg_path), "--draws", "2", "--seed", "7", "--out", str(out), "--workers", "1"]
    assert main(argv) == 0
    said = capsys.readouterr()
    assert "safe (ddff)" in said.out and "[ddff sweep] 2/2 draws" in said.err
    assert main(["sweep", "--config", str(cfg_path), "--draws", "0", "--out", str(tmp_path / "x")]) == 2
    assert "--draws must be an integer >= 1" in capsys.readouterr().err
    tf = tmp_path / "tf.toml"
    tf.write_text(
        '[axis]\ndt_s = 50e-6\n[plant]\nform = "tf"\nnum = [2.0]\nden = [1.0, 0.0, 0.0]\ndead_time_s = 75e-6\n'
        '[feedback]\nform = "tf"\nnum = [60000.0, -59000.0]\nden = [1.0, -0.5]\n'
        "[conditions.M1]\nstroke = 1e-3\nsettling_samples = 200\n"
    )
    assert main(["sweep", "--config", str(tf), "--draws", "1", "--out", str(tmp_path / "y")]) == 2
    assert "modal twin" in capsys.readouterr().err


def test_sweep_spread_is_the_configs(cfg_path):
    cfg = parse_config(tomllib.loads(_one_condition(TEMPLATE).replace("freq_rel = 0.05", "freq_rel = 0.01")))
    assert cfg.spread().freq_rel == 0.01
    assert cfg.spread().dead_time_s == pytest.approx((17e-6, 21e-6), rel=1e-12)  # the twin's 19 us +- 2 us


def test_a_dask_cluster_gives_the_local_result(cfg_path, reference, tmp_path, dask_cluster):
    """--scheduler: the same draws on a real local Dask cluster (two worker processes bound
    to 127.0.0.1) give the summary of the local run, number for number."""
    res, _ = reference
    on = sweep(str(cfg_path), draws=3, seed=7, out=tmp_path / "dask", scheduler=dask_cluster.scheduler_address)
    assert on.summary == res.summary


def test_a_sweep_that_fails_at_once_leaves_nothing(cfg_path, tmp_path, capsys):
    """An unreachable scheduler: one line naming the flag, and no directory left behind."""
    out = tmp_path / "never"
    argv = ["sweep", "--config", str(cfg_path), "--draws", "1", "--out", str(out), "--scheduler", "tcp://127.0.0.1:1"]
    pytest.importorskip("distributed")
    import ddff._executors as ex

    old, ex.CONNECT_TIMEOUT_S = ex.CONNECT_TIMEOUT_S, 0.25  # nobody listens on port 1: the whole wait is this
    try:
        assert main(argv) == 2
    finally:
        ex.CONNECT_TIMEOUT_S = old
    err = capsys.readouterr().err.strip()
    assert err.startswith("ddff sweep: error: --scheduler") and "\n" not in err
    assert not out.exists()


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_a_worker_killed_mid_sweep_loses_no_draw_and_repeats_none(cfg_path, reference, tmp_path):
    """A Dask worker SIGKILLed after the first draw: the sweep completes, every draw in
    draws.jsonl exactly once, and the summary is the local run's. On a cluster of its own:
    the session's cluster must keep its two workers for the other tests."""
    import os

    distributed = pytest.importorskip("distributed")
    psutil = pytest.importorskip("psutil")
    local, _ = reference  # 3 draws, seed 7, in this process
    with (
        local_cluster() as cluster,
        distributed.Client(cluster, set_as_default=False) as client,
    ):
        pids = list(client.run(os.getpid).values())
        assert len(pids) == 2 and os.getpid() not in pids
        killed = []

        def progress(done, total):
            if not killed:
                psutil.Process(pids[0]).kill()
                killed.append(done)

        out = tmp_path / "killed"
        res = sweep(str(cfg_path), draws=3, seed=7, out=out, scheduler=cluster.scheduler_address, progress=progress)
    assert killed == [1]
    keys = [(json.loads(x)["draw"], json.loads(x)["condition"]) for x in (out / "draws.jsonl").read_text().splitlines()]
    assert sorted(keys) == [(i, "C1") for i in range(3)]
    assert res.summary == local.summary


@pytest.mark.skipif(chromium() is None, reason="headless Chromium not installed")
def test_the_report_renders_in_headless_chromium(reference, tmp_path):
    """report.html is self-contained: every embedded figure decodes in a real browser."""
    _, out = reference
    ok, total = images_loaded((out / "report.html").read_text(), tmp_path)
    assert total >= 2 and ok == total


def test_sweep_never_replaces_its_config_nor_hangs_on_a_fifo(tmp_path, capsys):
    """An output of the sweep that is the config (a draws.jsonl
    linked to it, or the config given as DIR/summary.json) was overwritten with exit 0; a
    FIFO draws.jsonl hung; a garbled sweep.json was an internal error. Each is now one
    line, exit 2, before any draw, the config unchanged."""
    import os

    from ddff.cli import main

    cfg = tmp_path / "axis.toml"
    assert main(["init", str(cfg)]) == 0
    before = cfg.read_bytes()
    a = tmp_path / "a"
    a.mkdir()
    (a / "draws.jsonl").symlink_to(cfg)
    b = tmp_path / "b"
    b.mkdir()
    (b / "summary.json").write_bytes(before)
    c = tmp_path / "c"
    c.mkdir()
    os.mkfifo(c / "draws.jsonl")
    d = tmp_path / "d"
    d.mkdir()
    (d / "sweep.json").write_text("{garbled")
    cases = [
        (["--config", str(cfg), "--out", str(a)], "is the same file as the config"),
        (["--config", str(b / "summary.json"), "--out", str(b)], "is the same file as the config"),
        (["--config", str(cfg), "--out", str(c)], "FIFO"),
        (["--config", str(cfg), "--out", str(d)], "not a sweep.json that ddff wrote"),
    ]
    for argv, expect in cases:
        capsys.readouterr()
        assert main(["sweep", "--draws", "1", *argv]) == 2
        err = capsys.readouterr().err
        assert expect in err and err.count("\n") == 1, err
    assert cfg.read_bytes() == before and (b / "summary.json").read_bytes() == before
    assert (a / "draws.jsonl").is_symlink()


def test_damaged_draws_file_lines_are_dropped_not_fatal(tmp_path):
    """A draws.jsonl with bad UTF-8, a record whose draw is a list or a bool, or a JSON
    value that is not an object: those lines are dropped as an interrupted line is (they
    were internal errors), the valid ones kept."""
    from ddff.sweep import _read_done

    good = json.dumps({"draw": 0, "condition": "C1", "stable": False, "params": {"f1_hz": 2954.0}})
    lines = [
        good.encode(),
        b"\xff\xfe{not utf-8",
        json.dumps({"draw": [1], "condition": "C1"}).encode(),
        json.dumps({"draw": True, "condition": "C1"}).encode(),
        b"[1, 2]",
        b"{garbled",
        # records of another shape (the fuzz campaign's finding: they crashed the summary)
        json.dumps({"draw": 2, "condition": "C9", "stable": False, "params": {"f1_hz": 1.0}}).encode(),
        json.dumps({"draw": 3, "condition": "C1", "stable": False, "params": None}).encode(),
        json.dumps({"draw": 4, "condition": "C1", "stable": True, "params": {"f1_hz": 1.0}}).encode(),
        json.dumps({"draw": 5, "condition": "C1", "params": {"f1_hz": 1.0}}).encode(),
    ]
    path = tmp_path / "draws.jsonl"
    path.write_bytes(b"\n".join(lines) + b"\n")
    keep, dropped = _read_done(path, ("C1",), {"f1_hz"})
    assert keep == [json.loads(good)] and dropped == 9


def test_a_command_at_the_limit_to_round_off_is_clipped():
    """n_clipped counts |u| >= u_limit: a command at the limit to round-off (1e-15 either
    side: the twin's clip gives the limit itself, a computed command its last bits) counts."""
    import numpy as np

    from ddff.sweep import _n_clipped

    u = np.array([0.0, 10.0 * (1 - 1e-15), -10.0 * (1 + 1e-15), 10.0, 9.9999])
    assert _n_clipped(u, 10.0) == 3 and _n_clipped(u, None) == 0
