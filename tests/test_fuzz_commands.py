"""Fuzz campaign, part 2: ``sweep``, ``measure-frf`` and ``reproduce``.

``tests/test_fuzz.py`` drives design, export, simulate, identify and random flags; this
module extends it to the three commands that write a directory. Property, for every
generated case: ``ddff.cli.main(argv)`` returns 0 with valid outputs, or 2 with exactly
one line on stderr matching ``^ddff( [a-z-]+)?: error: .+$`` (warnings and progress
lines aside) and nothing created or removed in the case's directory; it never raises,
never changes an input file (digest before/after), never leaves a temporary file
(``*.tmp``, the write probe) and never hangs (a 60 s watchdog per case,
``DDFF_FUZZ_WATCHDOG_S``); measure-frf prints no numerical warning either ("overflow
encountered in ..."): an overflow is one clear error line.

* ``sweep`` (local executor only, ``--workers 1``, one-condition axis, 1-3 draws):
  damaged config TOML; hostile ``[sweep]`` spread values and ``--draws`` / ``--seed`` /
  ``--noise-rad`` / ``--workers`` values; ``--out`` an input, a file, a FIFO, a path under a
  file, a deep new path, a directory holding a previous run with damaged or hostile
  ``draws.jsonl`` / ``sweep.json`` / outputs (the resume logic); random flags.
  The report's figures are built, but their PNG encoding (~0.5 s a case) is stubbed out,
  except in :func:`test_sweep_resumed_report_with_real_figures` (a handful of cases).
* ``measure-frf`` (2-4 periods at >= 100 Hz lines: ~0.02 s a case): hostile
  ``--periods`` / ``--resolution-hz`` / ``--rms-v`` / ``--f-min-hz`` / ``--f-max-hz`` /
  ``--seed``; configs with damaged or unstable feedback and hostile twins; ``--out``
  colliding with the config, a file, a FIFO, links to the config.
* ``reproduce`` (~3 s a run): only its refusals are fuzzed. Every case holds at least one
  invalid flag or value and must be refused before any work: :func:`ddff.report.reproduce`
  is replaced by a sentinel that fails the case if reached. Accepted cases are not
  generated; :func:`test_reproduce_valid_flags_reach_the_work` checks, with the sentinel,
  that valid flags do reach the work (so that the refusals are not vacuous).

Not generated, on purpose: ``--workers`` > 1 and real ``--scheduler`` addresses (process
pools and Dask, tested in tests/test_sweep.py), and accepted values that only ask for
a long computation (``--draws`` in the thousands, ``--resolution-hz`` below ~0.05 Hz,
thousands of ``--periods``).

As in tests/test_fuzz.py, the campaign is the long profile (its tests marked ``long``:
``pytest -m long``) and the plain run has :func:`test_a_share_of_the_campaign` (every
property on a twentieth of its cases, at least one: 51 cases, about 2 s). Cases at the
default ``DDFF_FUZZ_EXAMPLES`` (400), per test: sweep damaged config 25, spread and values
80, resumed damaged directory 25, resumed hostile records 20, real figures 2, ``--out``
80, random flags 50; measure-frf values 100, config 100, ``--out`` 53 (every case there
is); reproduce refusals 400, valid flags 40: 975 cases in all, about 15 s.
``DDFF_FUZZ_EXAMPLES=2000 DDFF_FUZZ_RANDOM=1 pytest -m long`` is the long random profile
(4,587 cases: the two ``--out`` tests run out of distinct cases at 324 and 53; ~2.5 min).
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import math
import os
import re
import shutil
import signal
import stat
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ddff.cli import main
from ddff.config import TEMPLATE
from test_fuzz import ONE_ERROR_LINE, _digest, campaign, damaged_text, properties, run_share

#: A case that takes longer than this hangs (a FIFO read, an unbounded request).
WATCHDOG_S = int(os.environ.get("DDFF_FUZZ_WATCHDOG_S", "60"))
#: A refusal of ``reproduce`` must come at once (no work done).
QUICK_S = 1.0


# --------------------------------------------------------------------------- property
class _Hang(BaseException):
    """Raised by the watchdog: not an Exception, so that ddff's handlers do not catch it."""


class _WorkStarted(BaseException):
    """Raised by the stand-in of :func:`ddff.report.reproduce`: the arguments were accepted."""


def _on_alarm(signum, frame):  # noqa: ANN001
    import traceback

    where = "".join(traceback.format_stack(frame)[-6:])
    raise _Hang(f"a case ran longer than {WATCHDOG_S} s, in:\n{where}")


def _tree(root: Path) -> dict[str, str]:
    """Every path under ``root`` and what it is (a file by its digest); links not followed."""
    out: dict[str, str] = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath, name)
            mode = os.lstat(p).st_mode
            if stat.S_ISLNK(mode):
                kind = "link " + os.readlink(p)
            elif stat.S_ISDIR(mode):
                kind = "dir"
            elif stat.S_ISREG(mode):
                kind = hashlib.sha256(p.read_bytes()).hexdigest()
            else:
                kind = "special"
            out[str(p.relative_to(root))] = kind
    return out


def _check(argv: list[str], root: Path, inputs: list[Path], quiet: bool = False) -> int:
    """Run ``ddff argv`` in-process in ``root`` and check the property; the exit code.

    ``quiet``: no numerical warning either (an overflow must be one clear error, not "overflow encountered in ...").
    """
    before, digests = _tree(root), _digest(inputs)
    err = io.StringIO()
    cwd = os.getcwd()
    old = signal.signal(signal.SIGALRM, _on_alarm)
    signal.alarm(WATCHDOG_S)
    try:
        os.chdir(root)  # relative values ("out", "nan", "C1") land in the case's directory
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            try:
                code = main(argv)
            except SystemExit as exc:  # argparse: one error line, exit 2
                code = exc.code
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
        os.chdir(cwd)
    after = _tree(root)
    assert _digest(inputs) == digests, f"an input changed: {argv}"
    if quiet:
        noisy = [ln for ln in err.getvalue().splitlines() if ": warning: " in ln and "encountered in" in ln]
        assert not noisy, (argv, noisy)
    left = [p for p in after if p.endswith(".tmp") or ".ddff-write-test." in p]
    assert not left, f"temporary file left: {left}: {argv}"
    if code == 0:
        return 0
    assert code == 2, (argv, code, err.getvalue())
    lines = [
        ln for ln in err.getvalue().splitlines() if ln.strip() and ": warning: " not in ln and not ln.startswith("[")
    ]
    assert len(lines) == 1 and ONE_ERROR_LINE.match(lines[0]), (argv, err.getvalue())
    made = sorted(set(after) - set(before))
    gone = sorted(set(before) - set(after))
    assert not made and not gone, f"the failed command created {made} / removed {gone}: {argv}: {lines[0]}"
    changed = sorted(p for p in before if after[p] != before[p])
    assert not changed, f"the failed command changed {changed}: {argv}: {lines[0]}"
    return 2


#: --out values every directory-writing command must refuse or take alike (:func:`_colliding_out`).
_COMMON_OUT = ("config", "file", "fifo", "under-file", "deep", "new", "nul", "dangling", "link-dir")


def _colliding_out(kind: str, root: Path, cfg: Path, afile: Path, leaf: str) -> str:
    """An --out of ``kind`` for a command writing the directory ``root / leaf``: the config,
    another file, a FIFO, a path under a file, a deep or a relative new path, a NUL in the
    name, a dangling symlink, a symlink to a directory."""
    if kind == "config":
        return str(cfg)
    if kind == "file":
        return str(afile)
    if kind == "fifo":
        return str(_fifo(root / "pipe"))
    if kind == "under-file":
        return str(afile / leaf)
    if kind == "deep":
        return str(root / "a" / "b" / leaf)
    if kind == "new":
        return leaf  # relative to the case's directory
    if kind == "nul":
        return str(root / (leaf[:2] + "\x00" + leaf[2:]))
    if kind == "dangling":
        (root / leaf).symlink_to(root / "missing")
    else:  # link-dir
        (root / "real").mkdir()
        (root / leaf).symlink_to(root / "real")
    return str(root / leaf)


#: What an output directory's entry may be before a run (:func:`_colliding_entry`).
_ENTRY_KINDS = ("dir", "fifo", "link-config", "hardlink-config", "dangling")


def _colliding_entry(what: str, entry: Path, cfg: Path) -> None:
    """Make ``entry`` (a file the command will write) a directory, a FIFO, a link to the
    config, a hard link of it, a dangling link, or an old file of an earlier run."""
    if what == "dir":
        entry.mkdir()
    elif what == "fifo":
        _fifo(entry)
    elif what == "link-config":
        entry.symlink_to(cfg)
    elif what == "hardlink-config":
        os.link(cfg, entry)
    elif what == "dangling":
        entry.symlink_to(entry.parent / "nowhere" / "x")
    else:
        entry.write_bytes(b"an old measurement\n")  # replaced: an output of an earlier run


def _fresh(tmp_path: Path) -> Path:
    """An empty directory for one case (hypothesis runs every example in the same ``tmp_path``)."""
    root = tmp_path / "case"
    if root.exists():
        shutil.rmtree(root)
    root.mkdir()
    return root


def _fifo(path: Path) -> Path:
    os.mkfifo(path)
    return path


# --------------------------------------------------------------------------- inputs
def _one_condition(text: str) -> str:
    return re.sub(r"\[conditions\.C[23]\][^\[]*", "", text)


def _stub_png(fig) -> str:  # noqa: ANN001
    return "data:image/png;base64,"


@pytest.fixture
def cheap_png(monkeypatch):
    """The sweep report without the PNG encoding of its figures (built, not rendered)."""
    import ddff.sweep_report

    monkeypatch.setattr(ddff.sweep_report, "_png", _stub_png)


@pytest.fixture(scope="module")
def valid(tmp_path_factory):
    """A one-condition axis (C1: a draw ~0.02 s) and a finished 2-draw sweep of it (seed 0)."""
    import ddff.sweep_report

    d = tmp_path_factory.mktemp("fuzz_cmd_valid")
    one = _one_condition(TEMPLATE).encode()
    (d / "axis.toml").write_bytes(one)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(ddff.sweep_report, "_png", _stub_png)
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            assert main(_sweep_argv(d / "axis.toml", d / "run", "2")) == 0
    run = {p.name: p.read_bytes() for p in (d / "run").iterdir()}
    assert set(run) == {"sweep.json", "draws.jsonl", "summary.json", "report.html"}
    records = [json.loads(line) for line in run["draws.jsonl"].splitlines()]
    assert all(_is_record(r, set(records[0]["params"])) for r in records)
    return _Inputs(one=one, full=TEMPLATE.encode(), run=run, param_keys=set(records[0]["params"]))


class _Inputs(dict):
    """The valid inputs, with a short repr (hypothesis prints the fixtures of a failing case)."""

    def __repr__(self) -> str:
        return "<valid inputs>"


def _toml_set(text: bytes, section: str, key: str, value: str) -> bytes:
    """``key = value`` in ``[section]`` (replacing the key's line, or added after the header)."""
    lines = text.decode().split("\n")
    head = next(i for i, ln in enumerate(lines) if ln.split("#")[0].strip() == f"[{section}]")
    for i in range(head + 1, len(lines)):
        if lines[i].startswith("["):
            break
        if re.match(rf"#?\s*{re.escape(key)}\s*=", lines[i]):
            lines[i] = f"{key} = {value}"
            return "\n".join(lines).encode()
    lines.insert(head + 1, f"{key} = {value}")
    return "\n".join(lines).encode()


# --------------------------------------------------------------------------- values
TOML_HOSTILE = [
    "nan", "inf", "-inf", "-0.1", "0", "0.0", "-0.0", "1", "1.0", "0.999999", "2", "1e300", "-1e300", "1e-320",
    "5e-324", "99999999999999999999", '"0.1"', '""', "true", "[]", "{}", "[0.1]", "[1, 2]", "[2, 1]", "[0, 1]",
    "[1e-300, 1e300]", "[nan, 1]", "[1, inf]", "[[1, 2]]", "[1, 2, 3]", '["1", "2"]', "[1e3, 1e3]", "[-1, 1]",
    "1979-05-27", "0x10",
]
SPREAD_KEYS = ["freq_rel", "damping_rel", "coefficient_rel", "gain_rel", "amp_bandwidth_hz", "dead_time_delta_s",
               "friction_scale"]
#: A few draws (accepted) or a value argparse or ddff must refuse; no long studies.
DRAWS = st.sampled_from(["1", "1", "1", "2", "3", "0", "-1", "abc", "1.5", "", "nan", "1e3", "-99999999999999999999",
                         "99999999999999999999", "1000000000000", " 2", "٣"])
SEEDS = st.sampled_from(["0", "1", "7", str(2**63), str(2**64 + 1), str(10**40), "-1", "x", "1.0", "", "-0", "３"])
NOISE = st.sampled_from([None, None, "0", "-0", "1e-320", "1e-6", "1e-3", "1", "1e300", "1e308", "nan", "inf",
                         "-inf", "-1", "-1e-9", "x", ""])
WORKERS = st.sampled_from(["1", "1", "1", "0", "-1", "x", "1.5", ""])
#: Scheduler values refused at once (a real address would try to connect for 10 s).
SCHEDULERS = st.sampled_from(["", " ", "\t"])


def _long_study(cfg: Path) -> bool:
    """A valid config whose damage asks for a long study (``window_length = 1000100``: minutes,
    gigabytes; ddff sets no bound, reported): not run here."""
    from ddff.config import load_config
    from ddff.errors import DDFFInputError

    try:
        c = load_config(cfg)
    except DDFFInputError:
        return False
    ends = [cond.window[1] for cond in c.conditions.values()]
    delay = float(getattr(c.plant, "dead_time_s", 0.0) or 0.0) / c.dt  # samples of the model's delay line
    return max(ends, default=0) > 2000 or max(c.order, c.safe_design.get("max_order") or 0) > 40 or delay > 200


def _sweep_ok(out: Path, draws: int) -> None:
    """The outputs of a sweep that returned 0."""
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["draws"] == draws and summary["stable"] + summary["unstable"] == draws
    for line in (out / "draws.jsonl").read_text(encoding="utf-8").splitlines():
        assert isinstance(json.loads(line), dict)
    assert isinstance(json.loads((out / "sweep.json").read_text(encoding="utf-8")), dict)
    assert (out / "report.html").read_text(encoding="utf-8").startswith("<!DOCTYPE html>")


def _sweep_argv(cfg: Path, out: Path | str, draws: str = "1", seed: str = "0") -> list[str]:
    return ["sweep", "--config", str(cfg), "--draws", draws, "--seed", seed, "--out", str(out), "--workers", "1"]


# --------------------------------------------------------------------------- sweep
@campaign(16)
@given(data=st.data())
def test_sweep_damaged_config(valid, cheap_png, tmp_path, data):
    tmp_path = _fresh(tmp_path)
    cfg = tmp_path / "axis.toml"
    cfg.write_bytes(data.draw(damaged_text(valid["one"])))
    if _long_study(cfg):
        return
    out = tmp_path / "study"
    if _check(_sweep_argv(cfg, out), tmp_path, [cfg]) == 0:
        _sweep_ok(out, 1)


@campaign(5)
@given(data=st.data())
def test_sweep_hostile_spread_and_values(valid, cheap_png, tmp_path, data):
    tmp_path = _fresh(tmp_path)
    text = valid["one"]
    mode = data.draw(st.sampled_from(["toml", "flags", "both"]))  # what is hostile
    for _ in range(data.draw(st.integers(1, 3)) if mode != "flags" else 0):
        section, key = data.draw(
            st.one_of(
                st.tuples(st.just("sweep"), st.sampled_from([*SPREAD_KEYS, "draws", "seed", "freq"])),
                st.tuples(st.just("twin"), st.sampled_from(["seed", "model", "encoder_noise_rms_rad", "u_limit_v",
                                                            "friction_substeps", "dead_time_s"])),
            )
        )
        text = _toml_set(text, section, key, data.draw(st.sampled_from(TOML_HOSTILE)))
    cfg = tmp_path / "axis.toml"
    cfg.write_bytes(text)
    if mode == "toml":
        draws, seed, noise, workers = "1", data.draw(st.sampled_from(["0", "3"])), None, "1"
    else:
        draws, seed, noise, workers = data.draw(DRAWS), data.draw(SEEDS), data.draw(NOISE), data.draw(WORKERS)
    argv = _sweep_argv(cfg, tmp_path / "study", draws, seed)
    if noise is not None:
        argv += ["--noise-rad", noise]
    argv[argv.index("--workers") + 1] = workers
    if _check(argv, tmp_path, [cfg]) == 0:
        _sweep_ok(tmp_path / "study", int(draws))


JSON_HOSTILE = st.sampled_from([None, True, "x", "", float("nan"), float("inf"), -1, 0, 1e308, -1e308, 10**30, [],
                                {}, [1.0], "C9", "C1", 1.5])


def _hostile_records(data, raw: bytes) -> bytes:  # noqa: ANN001
    """draws.jsonl whose lines are valid JSON with one to three hostile fields."""
    recs = [json.loads(line) for line in raw.decode().splitlines()]
    for _ in range(data.draw(st.integers(1, 3))):
        node = recs[data.draw(st.integers(0, len(recs) - 1))]
        while node and data.draw(st.integers(0, 2)):  # descend at random
            key = data.draw(st.sampled_from(sorted(node)))
            if not isinstance(node[key], dict) or not node[key]:
                break
            node = node[key]
        key = data.draw(st.sampled_from([*sorted(node), "extra"]))
        if data.draw(st.integers(0, 5)):
            node[key] = data.draw(JSON_HOSTILE)
        else:
            node.pop(key, None)
    if data.draw(st.booleans()):
        recs.append(data.draw(st.sampled_from([{"draw": 5, "condition": "C1"}, {"draw": 0, "condition": "C9"},
                                               {"draw": 1, "condition": "C1", "stable": True}])))
    return "".join(json.dumps(r) + "\n" for r in recs).encode()


# What a record of draws.jsonl is (the JSON form of ddff.sweep.run_block's records), as far as
# summarize() and the report read it: the specification of the fix proposed for the bug below.
_FLAGS = ("meets", "meets_motor", "meets_mirror")
_NUMBERS = ("rms_motor_rad", "rms_mirror_rad", "peak_after_motor_rad", "peak_after_mirror_rad", "peak_u_v",
            "peak_u_aff_v")


def _number(x: object, none: bool = False) -> bool:
    if x is None:
        return none
    if isinstance(x, int) and not isinstance(x, bool):
        return abs(x) < 2**53  # JSON has ints of any size: 10**400 has no float
    return isinstance(x, float) and math.isfinite(x)


def _metrics(m: object) -> bool:
    return (
        isinstance(m, dict)
        and all(isinstance(m.get(k), bool) for k in _FLAGS)
        and all(_number(m.get(k)) for k in _NUMBERS)
        and all(_number(m.get(k), none=True) for k in ("settling_motor_s", "settling_mirror_s"))
        and isinstance(m.get("n_clipped"), int)
        and not isinstance(m.get("n_clipped"), bool)
    )


def _is_record(rec: object, param_keys: set[str]) -> bool:
    if not (isinstance(rec, dict) and isinstance(rec.get("draw"), int) and not isinstance(rec["draw"], bool)
            and rec["draw"] >= 0 and rec.get("condition") == "C1" and isinstance(rec.get("stable"), bool)):
        return False
    params = rec.get("params")
    if not (isinstance(params, dict) and set(params) == param_keys and all(_number(v, True) for v in params.values())):
        return False
    if not rec["stable"]:
        return True
    designs = rec.get("designs")
    return _metrics(rec.get("ff_only")) and isinstance(designs, dict) and all(
        isinstance(designs.get(d), dict) and all(designs[d].get(s) is None or _metrics(designs[d][s])
                                                 for s in ("one_run", "two_runs"))
        for d in ("safe", "paper")
    )


def _previous_run(valid, tmp_path: Path) -> tuple[Path, Path]:  # noqa: ANN001
    cfg = tmp_path / "axis.toml"
    cfg.write_bytes(valid["one"])
    out = tmp_path / "study"
    out.mkdir()
    for name, content in valid["run"].items():
        (out / name).write_bytes(content)
    return cfg, out


@campaign(16)
@given(data=st.data())
def test_sweep_resumes_a_damaged_directory(valid, cheap_png, tmp_path, data):
    tmp_path = _fresh(tmp_path)
    cfg, out = _previous_run(valid, tmp_path)
    for _ in range(data.draw(st.integers(1, 2))):
        name = data.draw(st.sampled_from(["draws.jsonl", "draws.jsonl", "sweep.json", "summary.json", "report.html"]))
        path = out / name
        if path.is_symlink() or not path.is_file():
            continue
        how = data.draw(st.sampled_from(["damage", "damage", "damage", "remove", "dir", "fifo", "link", "empty"]))
        if how == "damage":
            path.write_bytes(data.draw(damaged_text(path.read_bytes())))
        elif how == "remove":
            path.unlink()
        elif how == "dir":
            path.unlink()
            path.mkdir()
        elif how == "fifo":
            path.unlink()
            _fifo(path)
        elif how == "link":
            path.unlink()
            path.symlink_to(cfg)
        elif how == "empty":
            path.write_bytes(b"")
    draws = data.draw(st.sampled_from(["1", "2", "2", "3"]))
    if _check(_sweep_argv(cfg, out, draws), tmp_path, [cfg]) == 0:
        _sweep_ok(out, int(draws))


@campaign(20)
@given(data=st.data())
def test_sweep_resumes_hostile_records(valid, cheap_png, tmp_path, data):
    """draws.jsonl and sweep.json of a previous run, valid JSON with hostile fields."""
    tmp_path = _fresh(tmp_path)
    cfg, out = _previous_run(valid, tmp_path)
    if data.draw(st.integers(0, 3)):
        (out / "draws.jsonl").write_bytes(_hostile_records(data, valid["run"]["draws.jsonl"]))
    else:
        doc = json.loads(valid["run"]["sweep.json"])
        doc[data.draw(st.sampled_from([*sorted(doc), "extra"]))] = data.draw(JSON_HOSTILE)
        (out / "sweep.json").write_text(json.dumps(doc))
    draws = data.draw(st.sampled_from(["1", "2", "3"]))
    if _check(_sweep_argv(cfg, out, draws), tmp_path, [cfg]) == 0:
        _sweep_ok(out, int(draws))


@campaign(200)
@given(data=st.data())
def test_sweep_resumed_report_with_real_figures(valid, tmp_path, data):
    """The report's PNGs really rendered from damaged resumed records (a handful: ~1 s a case)."""
    tmp_path = _fresh(tmp_path)
    cfg, out = _previous_run(valid, tmp_path)
    (out / "draws.jsonl").write_bytes(data.draw(damaged_text(valid["run"]["draws.jsonl"])))
    if _check(_sweep_argv(cfg, out, "2"), tmp_path, [cfg]) == 0:
        _sweep_ok(out, 2)


@campaign(5)
@given(data=st.data())
def test_sweep_hostile_out(valid, cheap_png, tmp_path, data):
    tmp_path = _fresh(tmp_path)
    cfg = tmp_path / "axis.toml"
    cfg.write_bytes(valid["one"])
    afile = tmp_path / "notes.txt"
    afile.write_bytes(b"keep me\n")
    kind = data.draw(st.sampled_from(["config", "file", "fifo", "under-file", "deep", "new", "nul", "dangling",
                                      "link-dir", "prev-dir-entry", "prev-dir-entry", "cfg-in-dir", "bad-config"]))
    inputs = [cfg, afile]
    if kind == "bad-config":  # --config not a regular file: refused before anything is made
        out = str(tmp_path / "study")
        cfg = data.draw(st.sampled_from([tmp_path, _fifo(tmp_path / "cfg.fifo"), tmp_path / "none.toml",
                                         Path("ax\x00is.toml")]))
    elif kind in _COMMON_OUT:
        out = _colliding_out(kind, tmp_path, cfg, afile, "study")
    else:  # a directory whose entries collide with the config or are not files
        d = tmp_path / "study"
        d.mkdir()
        if kind == "cfg-in-dir":
            shutil.move(cfg, d / "sweep.json")
            cfg = d / "sweep.json"
            inputs = [cfg, afile]
        else:
            name = data.draw(st.sampled_from(["sweep.json", "draws.jsonl", "summary.json", "report.html"]))
            _colliding_entry(data.draw(st.sampled_from(_ENTRY_KINDS)), d / name, cfg)
        out = str(d)
    argv = _sweep_argv(cfg, out)
    if data.draw(st.integers(0, 3)) == 0:  # refused by the executor, after the directory is made
        argv += ["--scheduler", data.draw(SCHEDULERS)]
    code = _check(argv, tmp_path, inputs)
    if code == 0:
        _sweep_ok(tmp_path / out, 1)


SWEEP_FLAGS = ["--config", "--draws", "--seed", "--out", "--noise-rad", "--workers", "--scheduler", "--help-me", "-x"]


@campaign(8)
@given(data=st.data())
def test_sweep_random_flags(valid, cheap_png, tmp_path, data):
    tmp_path = _fresh(tmp_path)
    cfg = tmp_path / "axis.toml"
    cfg.write_bytes(valid["one"])
    full = tmp_path / "full.toml"
    full.write_bytes(valid["full"])
    inputs = [cfg, full]
    common = st.one_of(
        st.sampled_from([str(cfg), str(full), "axis.toml", "study", str(tmp_path), "/nonexistent/x", "C1", "nan", "",
                         "-1", "0", "x" * 300, "7", "1e9"]),
        st.text(max_size=8),
    )
    per_flag = {"--draws": DRAWS, "--seed": SEEDS, "--workers": WORKERS, "--scheduler": SCHEDULERS,
                "--noise-rad": NOISE.filter(lambda v: v is not None)}
    argv = _sweep_argv(cfg, "study") if data.draw(st.booleans()) else ["sweep"]  # then flags added or overridden
    for flag in data.draw(st.lists(st.sampled_from(SWEEP_FLAGS), max_size=8)):
        argv += [flag, data.draw(per_flag.get(flag, common))]
    if "--workers" not in argv:  # the default, 2, starts a process pool: not here
        argv += ["--workers", "1"]
    _check(argv, tmp_path, inputs)


# --------------------------------------------------------------------------- measure-frf
#: measure-frf's flags: (values, mostly accepted; values refused or out of range). No long
#: measurements: 2-4 periods at >= 100 Hz lines are accepted, none at a fine resolution.
FRF_FLAGS = {
    "--periods": (["2", "3", "4"], ["1", "0", "-1", "-2", "x", "2.5", "", "1e3", "1000000000", str(10**30)]),
    "--resolution-hz": (
        ["100", "250", "1000", "2000", "5000"],
        ["nan", "inf", "-inf", "-1", "0", "-0", "1e-300", "5e-324", "1e-6", "x", "", "1e300", "24999", "25000",
         "1e5", "12001"],
    ),
    "--rms-v": ([None, "2", "0.5", "1e-3", "1e6", "1e-320", "5e-324"],
                ["nan", "inf", "-1", "0", "-0", "1e300", "1e6000", "1000001", "x", ""]),
    "--f-min-hz": ([None, "50", "200", "1000", "1e-300"],
                   ["24999", "25000", "12000", "1e300", "nan", "inf", "0", "-1", "x"]),
    "--f-max-hz": ([None, "12000", "24999", "3000"], ["25000", "1e300", "nan", "inf", "0", "-1", "x", "10"]),
    "--seed": ([None, "0", "1", str(2**64 + 1), str(10**40)], ["-1", "x", "1.5", ""]),
}


def _frf_ok(out: Path) -> None:
    from ddff.frf import read_frf

    for name in ("frf_mot.csv", "frf_mir.csv"):
        frf = read_frf(out / name)
        assert np.all(np.isfinite(frf.response)) and frf.freq_hz.size >= 1


@campaign(4)
@given(data=st.data())
def test_measure_frf_hostile_values(tmp_path, data):
    tmp_path = _fresh(tmp_path)
    argv = ["measure-frf", "--out", str(tmp_path / "frf")]
    hostile = data.draw(st.sets(st.sampled_from(sorted(FRF_FLAGS)), max_size=3))
    for flag in data.draw(st.permutations(sorted(FRF_FLAGS))):
        value = data.draw(st.sampled_from(FRF_FLAGS[flag][flag in hostile]))
        if value is not None or flag in ("--periods", "--resolution-hz"):  # their defaults take ~1 s
            argv += [flag, FRF_FLAGS[flag][0][0] if value is None else value]
    if _check(argv, tmp_path, [], quiet=True) == 0:
        _frf_ok(tmp_path / "frf")


FEEDBACK_KEYS = [("feedback.pid", k) for k in ("kp", "integral_hz", "derivative_hz", "derivative_filter_hz")] + [
    ("feedback", "prewarp_hz"), ("axis", "dt_s"), ("twin", "seed"), ("twin", "model")]
AXIS_TWIN = ["gain_error", "mode_freq_error", "mode_damping_error", "lag_hz", "dead_time_s", "noise_rms",
             "quantization", "u_limit", "coulomb_friction"]
GALVO_TWIN = ["ksa_nm_per_v", "inertia_kgm2", "dead_time_s", "amp_bandwidth_hz", "coulomb_friction_nm",
              "viscous_friction_nms_per_rad", "encoder_resolution_rad", "encoder_noise_rms_rad",
              "mirror_noise_rms_rad", "u_limit_v", "friction_substeps"]
FEEDBACK_HOSTILE = [*TOML_HOSTILE, "1e200", "1e305", "1e308",
                    "5e9", "5e5", "-5000.0", "24999.0", "25000.0", "1e-9", '"none"', '"off"',
                    '"axis"', '"galvo"', "0.03", "-0.99", "-1.5", "1e-12", "12.0"]


@campaign(4)
@given(data=st.data())
def test_measure_frf_damaged_config(valid, tmp_path, data):
    """Damaged bytes, or feedback / twin values that break the loop: unstable, overflowing, unsampled."""
    tmp_path = _fresh(tmp_path)
    text = valid["full"]
    how = data.draw(st.sampled_from(["bytes", "keys", "keys", "axis-twin", "galvo-twin"]))
    if how == "bytes":
        text = data.draw(damaged_text(text))
    else:
        if how == "axis-twin":
            text = _toml_set(text, "twin", "model", '"axis"')
        for _ in range(data.draw(st.integers(1, 3))):
            if how == "keys":
                section, key = data.draw(st.sampled_from(FEEDBACK_KEYS))
            else:
                section, key = "twin", data.draw(st.sampled_from(AXIS_TWIN if how == "axis-twin" else GALVO_TWIN))
            value = data.draw(st.sampled_from(FEEDBACK_HOSTILE))
            text = _toml_set(text, section, key, value)
    cfg = tmp_path / "axis.toml"
    cfg.write_bytes(text)
    argv = ["measure-frf", "--config", str(cfg), "--out", str(tmp_path / "frf"), "--periods", "2",
            "--resolution-hz", "200"]
    if _check(argv, tmp_path, [cfg], quiet=True) == 0:
        _frf_ok(tmp_path / "frf")


@campaign(4)
@given(data=st.data())
def test_measure_frf_output_collisions(valid, tmp_path, data):
    tmp_path = _fresh(tmp_path)
    cfg = tmp_path / "axis.toml"
    cfg.write_bytes(valid["full"])
    afile = tmp_path / "notes.txt"
    afile.write_bytes(b"keep me\n")
    inputs = [cfg, afile]
    kind = data.draw(st.sampled_from(["config", "file", "fifo", "under-file", "nul", "dangling", "deep", "new",
                                      "link-dir", "entry", "entry", "entry", "cfg-in-dir", "config-flag"]))
    d = tmp_path / "frf"
    cfg_flag = str(cfg)
    if kind in _COMMON_OUT:
        out = _colliding_out(kind, tmp_path, cfg, afile, "frf")
    elif kind == "config-flag":  # the config itself is not a regular file
        out = str(d)
        cfg_flag = data.draw(st.sampled_from([str(tmp_path), str(_fifo(tmp_path / "cfg.fifo")), "/nonexistent.toml",
                                              "ax\x00is.toml", str(afile), ""]))
    else:
        d.mkdir()
        out = str(d)
        name = data.draw(st.sampled_from(["frf_mot.csv", "frf_mir.csv"]))
        if kind == "cfg-in-dir":
            shutil.move(cfg, d / name)
            cfg = cfg_flag = d / name
            inputs = [cfg, afile]
        else:
            _colliding_entry(data.draw(st.sampled_from([*_ENTRY_KINDS, "file"])), d / name, cfg)
    argv = ["measure-frf", "--out", out, "--periods", "2", "--resolution-hz", "200", "--config", str(cfg_flag)]
    if _check(argv, tmp_path, inputs, quiet=True) == 0:
        _frf_ok(tmp_path / out)


# --------------------------------------------------------------------------- reproduce
@pytest.fixture
def no_work(monkeypatch):
    """:func:`ddff.report.reproduce` replaced by a sentinel: reaching it means the flags were accepted."""
    import ddff.report

    def sentinel(out_dir, settings=None, **kwargs):  # noqa: ANN001, ANN003
        raise _WorkStarted(f"reproduce started with {settings!r}, {kwargs}")

    monkeypatch.setattr(ddff.report, "reproduce", sentinel)


REPRODUCE_OK = {
    "--seed": ["0", "1", "-0", str(2**40)],
    "--order": ["1", "7", "15"],
    "--basis": ["fir", "difference"],
}
REPRODUCE_BAD = {
    "--seed": ["-1", "1.5", "x", "", "nan", "1e3", "0x10", str(-(10**30))],
    "--order": ["0", "-1", "x", "1.5", "", "nan", str(-(2**70))],
    "--basis": ["x", "FIR", "", "difference ", "paper"],
    "--identified": ["x", "", "LATENCY", "estimated"],
}


@campaign(1)
@given(data=st.data())
def test_reproduce_refusals_before_any_work(no_work, tmp_path, data):
    tmp_path = _fresh(tmp_path)
    afile = tmp_path / "notes.txt"
    afile.write_bytes(b"keep me\n")
    cfg = tmp_path / "axis.toml"
    cfg.write_bytes(TEMPLATE.encode())
    inputs = [afile, cfg]
    outs_ok = ["out", str(tmp_path / "new"), str(tmp_path / "a" / "b" / "c")]
    outs_bad = [str(afile), str(cfg), str(afile / "sub"), str(_fifo(tmp_path / "pipe")), "ou\x00t"]
    if data.draw(st.booleans()):
        (tmp_path / "dangling").symlink_to(tmp_path / "missing" / "x")
        outs_bad.append(str(tmp_path / "dangling"))
    # the flags of the case, each valid or invalid; at least one invalid (or a stray word / unknown flag)
    flags = data.draw(st.lists(st.sampled_from(["--out", "--seed", "--order", "--basis", "--identified", "--joint"]),
                               max_size=5, unique=True))  # once each: a later valid value would win
    bad_at = data.draw(st.integers(0, len(flags)))  # == len(flags): the poison is an extra token
    argv = ["reproduce"]
    for i, flag in enumerate(flags):
        if flag == "--joint":
            argv.append("--joint")
            if i == bad_at:
                argv.append(data.draw(st.sampled_from(["yes", "1", "x"])))  # --joint takes no value
            continue
        if flag == "--identified" and i != bad_at:
            argv += ["--identified"] + ([data.draw(st.sampled_from(["latency", "estimate"]))] if data.draw(
                st.booleans()) else [])
            continue
        if flag == "--out":
            value = data.draw(st.sampled_from(outs_bad if i == bad_at else outs_ok))
        else:
            value = data.draw(st.sampled_from(REPRODUCE_BAD[flag] if i == bad_at else REPRODUCE_OK[flag]))
        if data.draw(st.booleans()):
            argv += [flag, value]
        else:
            argv.append(f"{flag}={value}")
    if bad_at == len(flags):
        poison = data.draw(st.sampled_from(["--config", "--draws", "--frobnicate", "-x", "--jobs", "--workers",
                                            "--condition", "stray", "C1", "--", "-1", "--out", "--seed", "--order"]))
        if poison in ("--out", "--seed", "--order"):  # last, without its value (else a later flag would win)
            argv.append(poison)
        else:
            argv.insert(data.draw(st.integers(1, len(argv))), poison)
        if poison in ("--config", "--jobs", "--workers", "--condition", "--draws"):
            argv.append(data.draw(st.sampled_from(["2", "C1", str(cfg)])))
    t0 = time.perf_counter()
    try:
        code = _check(argv, tmp_path, inputs)
    except _WorkStarted as exc:
        pytest.fail(f"accepted, the work started: {argv}: {exc}")
    assert code == 2, f"accepted: {argv}"
    assert time.perf_counter() - t0 < QUICK_S, f"a refusal took {time.perf_counter() - t0:.2f} s: {argv}"


@campaign(10)
@given(data=st.data())
def test_reproduce_valid_flags_reach_the_work(no_work, tmp_path, data):
    """The other side of the refusals: valid flags are accepted (the sentinel stops the work)."""
    tmp_path = _fresh(tmp_path)
    argv = ["reproduce", "--out", data.draw(st.sampled_from(["out", str(tmp_path / "new"), str(tmp_path / "a" / "b")]))]
    for flag, values in REPRODUCE_OK.items():
        if data.draw(st.booleans()):
            argv += [flag, data.draw(st.sampled_from(values))]
    if data.draw(st.booleans()):
        argv.append("--joint")
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        with contextlib.redirect_stderr(io.StringIO()), pytest.raises(_WorkStarted):
            main(argv)
    finally:
        os.chdir(cwd)


@pytest.mark.parametrize("prop", properties(globals()), ids=lambda prop: prop.__name__)
def test_a_share_of_the_campaign(prop, request):
    """Each property above on a twentieth of its cases (the plain run; the campaign: ``-m long``)."""
    run_share(prop, request)
