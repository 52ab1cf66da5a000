"""The scripts in examples/ run as written, with no deprecated name (the README points to them)."""

import runpy
import sys
import warnings
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize("name", ["design_from_run.py", "twin_ablation.py"])
def test_example_runs(name, capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        runpy.run_path(str(EXAMPLES / name), run_name="__main__")
    assert capsys.readouterr().out.strip()


def test_plot_runs_example(tmp_path, monkeypatch, capsys):
    """examples/plot_runs.py plots logged runs: give it two runs made by ddff simulate."""
    from ddff.cli import main

    cfg = tmp_path / "axis.toml"
    assert main(["init", str(cfg)]) == 0
    for k in (0, 1):
        assert main(["simulate", "--config", str(cfg), "--condition", "C1", "--tail", "20", "--seed", str(k),
                     "--out", str(tmp_path / f"run{k}.csv")]) == 0
    png = tmp_path / "runs.png"
    monkeypatch.setattr(sys, "argv", ["plot_runs.py", str(png), "0.5e-3", "24",
                                      str(tmp_path / "run0.csv"), str(tmp_path / "run1.csv")])
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        runpy.run_path(str(EXAMPLES / "plot_runs.py"), run_name="__main__")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
