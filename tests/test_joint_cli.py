"""``ddff design`` with runs of several moves (one joint F_a, fixed or scheduled) end to end.

The twin's runs made with the scheduled FA.json (``ddff simulate --fa`` at each condition's
stroke) are checked against what the design predicted, and the FA.json against the design.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from ddff.cli import main
from ddff.data import load_run
from ddff.fafile import load_fa


@pytest.fixture(scope="module")
def moves(tmp_path_factory):
    d = tmp_path_factory.mktemp("joint")
    assert main(["init", str(d / "axis.toml")]) == 0
    for c in ("C1", "C2", "C3"):
        assert main(["simulate", "--config", str(d / "axis.toml"), "--condition", c, "--out", str(d / f"{c}.csv")]) == 0
    return d


def _design(d, *extra):
    argv = ["design", "--config", str(d / "axis.toml")]
    for c in ("C1", "C2", "C3"):
        argv += ["--data", str(d / f"{c}.csv")]
    return main(argv + list(extra))


def test_joint_scheduled_design_serves_every_learned_move(moves, capsys):
    d = moves
    assert _design(d, "--schedule", "1,log", "--out", str(d / "FA_s.json")) == 0
    text = capsys.readouterr().out
    assert "jointly from 3 moves" in text and "scheduled on the stroke" in text
    fa = load_fa(d / "FA_s.json")
    sch = fa.schedule
    assert sch is not None and sch.functions == ("1", "log") and fa.doc["window"] == [24, 124]
    np.testing.assert_allclose(fa.rho, fa.rho_at(0.5e-3), rtol=0, atol=1e-9 * np.max(np.abs(fa.rho)))
    for c, stroke in (("C1", 0.5e-3), ("C2", 1e-3), ("C3", 2e-3)):
        assert abs(fa.rho_at(stroke).sum()) <= 1e-12 * np.max(np.abs(fa.rho_at(stroke)))
        out = d / f"v_{c}.csv"
        argv = ["simulate", "--config", str(d / "axis.toml"), "--condition", c, "--fa", str(d / "FA_s.json")]
        assert main(argv + ["--out", str(out)]) == 0
        printed = capsys.readouterr().out
        assert "(scheduled)" in printed
        before = load_run(d / f"{c}.csv")["y_mot"]
        after = load_run(out)["y_mot"]
        window = {"C1": (24, 124), "C2": (32, 132), "C3": (36, 136)}[c]
        rms = [float(np.sqrt(np.mean((stroke - y[window[0] : window[1] + 1]) ** 2))) for y in (before, after)]
        assert rms[1] <= 0.5 * rms[0], (c, rms)  # the noisy nonlinear twin: the joint F_a halves the error


def test_joint_fixed_design_and_c_export(moves, capsys):
    d = moves
    assert _design(d, "--out", str(d / "FA_f.json")) == 0
    fa = load_fa(d / "FA_f.json")
    assert fa.schedule is None and "fixed" in capsys.readouterr().out
    assert (
        main(
            [
                "export",
                str(d / "FA_s.json") if (d / "FA_s.json").exists() else str(d / "FA_f.json"),
                "--format",
                "c",
                "--out",
                str(d / "fa.h"),
            ]
        )
        == 0
    )
    assert json.loads((d / "FA_f.json").read_text())["provenance"]["data"].count(";") == 2


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--window", "24:124"], "--window/--condition: with runs of several moves"),
        (["--condition", "C1"], "--window/--condition: with runs of several moves"),
        (["--schedule", "1,sqrt"], "--schedule: unknown function"),
        (["--schedule", "log"], "--schedule must contain '1'"),
        (["--schedule", ""], "--schedule must be a list of function names"),
        (["--schedule", "1,,log"], "--schedule: unknown function(s) ['']"),
    ],
)
def test_joint_cli_errors_name_the_flag(moves, capsys, extra, match):
    d = moves
    out = d / "never.json"
    assert _design(d, *extra, "--out", str(out)) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_a_schedule_needs_moves_of_several_strokes(moves, capsys):
    d = moves
    argv = ["design", "--config", str(d / "axis.toml"), "--data", str(d / "C1.csv"), "--schedule", "1,log"]
    assert main(argv + ["--out", str(d / "never.json")]) == 2
    assert "needs runs of at least 2 distinct strokes, got 1" in capsys.readouterr().err


def test_a_run_of_no_condition_is_refused(moves, tmp_path, capsys):
    """A consistent move (r, u_mff, r_prime, y_mot all scaled: a 1.3 mrad move) that no
    condition of the config makes: its window is unknown, refused with one line."""
    d = moves
    text = (d / "C2.csv").read_text().splitlines()
    header = next(i for i, line in enumerate(text) if not line.startswith("#"))
    cols = text[header].split(",")
    scaled = [cols.index(c) for c in ("r", "r_prime", "u_mff", "y_mot", "y_mir", "u") if c in cols]
    rows = [line.split(",") for line in text[header + 1 :]]
    for row in rows:
        for k in scaled:
            row[k] = repr(1.3 * float(row[k]))
    odd = tmp_path / "odd.csv"
    odd.write_text("\n".join(text[: header + 1] + [",".join(r) for r in rows]) + "\n")
    argv = ["design", "--config", str(d / "axis.toml"), "--data", str(d / "C1.csv"), "--data", str(odd)]
    assert main(argv + ["--out", str(tmp_path / "never.json")]) == 2
    err = capsys.readouterr().err
    assert f"--data {odd}: its r is the move of none of the config's conditions (C1, C2, C3)" in err
    assert len(err.strip().splitlines()) == 1
