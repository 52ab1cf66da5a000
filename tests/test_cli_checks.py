"""What is wrong with a run or a config is what the one error line says.

* ``ddff design`` checks the run itself (moves, at rest, y_mot follows r) before what
  follows from it (its logged commands against the structure), and says "swapped" when
  the logged commands fit the column y_mot instead of r;
* ``ddff validate`` holds the run to the design's move (its stroke) and y_mot to r;
* a mode above Nyquist names ``plant.modes[i].freq_hz`` under Tustin whatever the
  prewarp, and is sampled as it aliases under ZOH;
* an unknown ``--condition`` names the flag; a ``settling_samples`` the model cannot meet
  names ``conditions.NAME``.
"""

from __future__ import annotations

import csv
import io
import re
import shutil

import numpy as np
import pytest

from ddff.cli import main

ONE_LINE = re.compile(r"^ddff [a-z-]+: error: .+$")


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    d = tmp_path_factory.mktemp("checks")
    assert main(["init", str(d / "axis.toml")]) == 0
    for c in ("C1", "C3"):
        argv = ["simulate", "--config", str(d / "axis.toml"), "--condition", c, "--tail", "20"]
        assert main([*argv, "--out", str(d / f"{c}.csv")]) == 0
    argv = ["design", "--config", str(d / "axis.toml"), "--data", str(d / "C3.csv"), "--condition", "C3"]
    assert main([*argv, "--out", str(d / "fa3.json")]) == 0
    return d


@pytest.fixture
def w(base, tmp_path):
    for p in base.iterdir():
        shutil.copy2(p, tmp_path / p.name)
    return tmp_path


def _edit_csv(src, dst, edit):
    """Rewrite a run CSV with ``edit(columns dict) -> columns dict`` (comment lines kept)."""
    lines = src.read_text().splitlines()
    comments = [ln for ln in lines if ln.startswith("#")]
    rows = list(csv.reader([ln for ln in lines if not ln.startswith("#")]))
    header, data = rows[0], np.array(rows[1:], dtype=float)
    cols = edit({h: data[:, i].copy() for i, h in enumerate(header)})
    out = io.StringIO()
    out.write("\n".join(comments) + "\n")
    out.write(",".join(cols) + "\n")
    n = len(next(iter(cols.values())))
    for k in range(n):
        out.write(",".join(repr(float(cols[h][k])) for h in cols) + "\n")
    dst.write_text(out.getvalue())


def _error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and ONE_LINE.match(err[0]), err
    return err[0]


def _swap(c):
    c["r"], c["y_mot"] = c["y_mot"], c["r"]
    return c


def _zero_r(c):
    c["r"] = np.zeros_like(c["r"])
    return c


def _mid_move(c):
    return {k: v[15:] for k, v in c.items() if k != "t"}


@pytest.mark.parametrize(
    ("edit", "says"),
    [
        (_swap, "the columns r and y_mot look swapped"),
        (_zero_r, "r does not move"),
        (_mid_move, "does not start at rest at 0"),
    ],
)
def test_design_says_what_is_wrong_with_the_run(w, capsys, edit, says):
    _edit_csv(w / "C3.csv", w / "bad.csv", edit)
    argv = ["design", "--config", str(w / "axis.toml"), "--data", str(w / "bad.csv"), "--condition", "C3"]
    assert main([*argv, "--out", str(w / "o.json")]) == 2
    line = _error(capsys)
    assert "--data" in line and "bad.csv" in line and says in line, line
    assert not (w / "o.json").exists()


def test_validate_holds_the_run_to_the_designs_move(w, capsys):
    """A C1 run against a C3 design, and a wrong-sign y_mot, were validated with exit 0 (the
    verdict blamed the plant)."""
    argv = ["validate", "--config", str(w / "axis.toml"), "--fa", str(w / "fa3.json")]
    assert main([*argv, "--data", str(w / "C1.csv")]) == 2
    line = _error(capsys)
    assert "--data" in line and "times the condition's stroke" in line, line

    def flip(c):
        c["y_mot"] = -c["y_mot"]
        return c

    _edit_csv(w / "C3.csv", w / "flip.csv", flip)
    assert main([*argv, "--data", str(w / "flip.csv")]) == 2
    line = _error(capsys)
    assert "--data" in line and "y_mot" in line, line
    assert main([*argv, "--data", str(w / "C3.csv")]) == 0  # the learning run itself validates


def _mode_above_nyquist(text: str) -> str:
    i = text.index("[[plant.modes]]", text.index("[[plant.modes]]") + 1)
    j = text.index("freq_hz", i)
    return text[:j] + "freq_hz = 30000.0" + text[text.index("\n", j) :]


@pytest.mark.parametrize("prewarp", ['"modes"', '"none"', "1000.0"])
def test_a_mode_above_nyquist_names_its_key_under_tustin(w, capsys, prewarp):
    text = _mode_above_nyquist((w / "axis.toml").read_text())
    text = re.sub(r'(?m)^prewarp = "modes"', f"prewarp = {prewarp}", text)
    (w / "ny.toml").write_text(text)
    argv = ["simulate", "--config", str(w / "ny.toml"), "--condition", "C1", "--out", str(w / "o.csv")]
    assert main(argv) == 2
    line = _error(capsys)
    assert "plant.modes[1].freq_hz: 30000.0 Hz is not below the Nyquist frequency 25000 Hz" in line, line
    assert not (w / "o.csv").exists()


def test_a_mode_above_nyquist_is_sampled_under_zoh(w, capsys):
    text = _mode_above_nyquist((w / "axis.toml").read_text())
    text = re.sub(r'(?m)^prewarp = "modes".*$', 'method = "zoh"', text)
    (w / "zoh.toml").write_text(text)
    argv = ["simulate", "--config", str(w / "zoh.toml"), "--condition", "C1", "--out", str(w / "o.csv")]
    assert main(argv) == 0


def test_conditions_are_named_as_typed(w, capsys):
    argv = ["simulate", "--config", str(w / "axis.toml"), "--condition", "C9", "--out", str(w / "o.csv")]
    assert main(argv) == 2
    assert "--condition: condition 'C9' is not defined" in _error(capsys)
    text = (w / "axis.toml").read_text().replace("settling_samples = 24", "settling_samples = 2", 1)
    (w / "short.toml").write_text(text)
    argv = ["simulate", "--config", str(w / "short.toml"), "--condition", "C1", "--out", str(w / "o.csv")]
    assert main(argv) == 2
    line = _error(capsys)
    assert "--config" in line and "conditions.C1: settling_samples=2" in line, line
    text = (w / "axis.toml").read_text().replace("window_length = 100", "window_length = 5", 1)
    (w / "win.toml").write_text(text)
    argv = ["design", "--config", str(w / "win.toml"), "--data", str(w / "C1.csv"), "--condition", "C1"]
    assert main([*argv, "--out", str(w / "o.json")]) == 2
    line = _error(capsys)
    assert "conditions.C1.window_length" in line and "design.order" in line and "--window" not in line, line


def test_identify_holds_an_frf_to_the_axis_rate_and_names_it(w, capsys):
    """An FRF measured through a DSP at another dt_s, or with a line above its Nyquist,
    was fitted with the wrong ZOH; errors about the data did not name --frf."""
    frf_dir = w / "frf"
    argv = ["measure-frf", "--config", str(w / "axis.toml"), "--out", str(frf_dir), "--periods", "2",
            "--resolution-hz", "100"]
    assert main(argv) == 0
    good = (frf_dir / "frf_mot.csv").read_text()
    assert "# dt_s: 2e-05" in good
    header = [ln for ln in good.splitlines() if ln.startswith("#") or ln.startswith("freq_hz")]
    rows = [ln for ln in good.splitlines() if ln and ln[0].isdigit()]
    cases = {
        "dt.csv": (good.replace("# dt_s: 2e-05", "# dt_s: 5e-05"), "measured at dt_s = 5e-05 s; the config's"),
        "three.csv": ("\n".join([*header, *rows[:3]]) + "\n", "at least 4 frequencies"),
    }
    nyq = rows[-1].split(",")
    nyq[0] = "30000.0"
    cases["nyq.csv"] = ("\n".join([*header, *rows, ",".join(nyq)]) + "\n", "at or above the Nyquist frequency")
    for name, (text, says) in cases.items():
        (w / name).write_text(text)
        out = w / f"id_{name}.toml"
        assert main(["identify", "--config", str(w / "axis.toml"), "--frf", str(w / name), "--out", str(out)]) == 2
        line = _error(capsys)
        assert "--frf" in line and str(w / name) in line and says in line, line
        assert not out.exists()


@pytest.mark.parametrize("command", ["simulate", "measure-frf", "reproduce", "sweep"])
@pytest.mark.parametrize("seed", ["-1", "x", "1e3", str(2**53 + 1)])
def test_every_seed_flag_is_checked_alike(w, capsys, command, seed):
    """One argparse type for every --seed: 0..2**53 (a seed is written into files as a JSON
    number); before, simulate and measure-frf said "rng must be ..." without the flag."""
    extra = {"simulate": ["--config", str(w / "axis.toml"), "--condition", "C1"],
             "sweep": ["--config", str(w / "axis.toml")]}.get(command, [])
    with pytest.raises(SystemExit) as info:  # argparse's own refusal: exit 2, one line
        main([command, *extra, "--seed", seed, "--out", str(w / "out")])
    assert info.value.code == 2
    line = _error(capsys)
    assert "argument --seed: must be an integer 0..2**53" in line, line
    assert not (w / "out").exists()


def test_an_empty_path_names_its_flag(w, capsys):
    assert main(["measure-frf", "--config", "", "--out", str(w / "frf")]) == 2
    assert _error(capsys).endswith("--config: an empty path")
    assert main(["design", "--config", str(w / "axis.toml"), "--data", str(w / "C1.csv"), "--out", ""]) == 2
    assert _error(capsys).endswith("--out: an empty path")
