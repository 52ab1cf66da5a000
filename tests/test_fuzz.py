"""Fuzz campaign: damaged and hostile inputs to the CLI, in-process.

Property, for every generated case: ``ddff.cli.main(argv)`` returns 0 with a valid
output, or 2 with exactly one line on stderr (``ddff CMD: error: ...``) and no output
file; it never raises (no traceback), never changes an input file, and never leaves a
temporary file behind.

Inputs are made from valid files (``ddff init``, ``simulate``, ``design``,
``measure-frf``) and damaged by hypothesis: truncated at any byte, bytes flipped,
inserted or deleted, a numeric token replaced by ``nan``/``inf``/``1e999``/``-0``/a word,
lines dropped or duplicated, re-encoded as UTF-16 or Latin-1, a BOM in front; binary
formats (NPZ, MAT) rebuilt from hostile arrays (empty, complex, 2-D, object, huge) or
their bytes damaged; random flags with random values, including paths of the inputs
themselves as outputs.

The campaign is the long profile: its tests are marked ``long``, which the plain
``pytest`` deselects (pyproject.toml), even when named by their id; ``pytest -m long``
runs them, as CI does once (one of them: ``pytest -m long tests/test_fuzz.py::NAME``). The
number of cases per test is ``DDFF_FUZZ_EXAMPLES`` (default 400, a tenth of it for
identify and for the hostile-number runs of simulate and design: 2,480 cases in all, ~20
s). The plain run has :func:`test_a_share_of_the_campaign`: every property on a twentieth
of its cases, at least one (124 cases, about a second). ``DDFF_FUZZ_EXAMPLES=5000
DDFF_FUZZ_RANDOM=1 pytest -m long tests/test_fuzz.py`` explores further
(``DDFF_FUZZ_RANDOM=1`` draws new cases instead of the derandomized, reproducible ones).
"""

from __future__ import annotations

import contextlib
import hashlib
import inspect
import io
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ddff.cli import main

N_EXAMPLES = int(os.environ.get("DDFF_FUZZ_EXAMPLES", "400"))
_COMMON = dict(
    deadline=None,
    derandomize=os.environ.get("DDFF_FUZZ_RANDOM") is None,  # reproducible in CI unless asked
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow, HealthCheck.data_too_large],
)
#: Cases of a property in the plain run for 400 of the campaign (:func:`test_a_share_of_the_campaign`).
SHARE = 20


def campaign(divisor: int = 1):
    """A property of the campaign: ``max(1, N_EXAMPLES // divisor)`` cases, marked ``long``
    (the long profile), and ``max(1, SHARE // divisor)`` of them in the plain run."""

    def mark(test):
        test = settings(max_examples=max(1, N_EXAMPLES // divisor), **_COMMON)(test)
        test.share = max(1, SHARE // divisor)
        return pytest.mark.long(test)

    return mark


def properties(namespace: dict) -> list:
    """The properties of the campaign that a module defines (``campaign`` tests in its globals)."""
    return [f for name, f in namespace.items() if name.startswith("test_") and hasattr(f, "share")]


def run_share(prop, request) -> None:  # noqa: ANN001
    """The property ``prop`` on its share of cases, with the fixtures it asks for: its own
    function, under :func:`hypothesis.given` again with fewer cases."""
    inner = prop.hypothesis.inner_test
    kwargs = {name: request.getfixturevalue(name) for name in inspect.signature(inner).parameters if name != "data"}
    settings(max_examples=prop.share, **_COMMON)(given(data=st.data())(inner))(**kwargs)


ONE_ERROR_LINE = re.compile(r"^ddff( [a-z-]+)?: error: .+$")


@pytest.fixture(scope="module")
def valid(tmp_path_factory):
    """Valid inputs of every kind, made by ddff itself."""
    d = tmp_path_factory.mktemp("fuzz_valid")
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert main(["init", str(d / "axis.toml")]) == 0
        argv = ["simulate", "--config", str(d / "axis.toml"), "--condition", "C1", "--tail", "40"]
        assert main([*argv, "--out", str(d / "run.csv")]) == 0
        argv = ["design", "--config", str(d / "axis.toml"), "--data", str(d / "run.csv"), "--condition", "C1"]
        assert main([*argv, "--out", str(d / "fa.json")]) == 0
        argv = ["measure-frf", "--out", str(d / "frf"), "--periods", "2", "--resolution-hz", "100"]
        assert main(argv) == 0
    from ddff.data import load_run

    run = load_run(d / "run.csv")
    return {
        "toml": (d / "axis.toml").read_bytes(),
        "csv": (d / "run.csv").read_bytes(),
        "json": (d / "fa.json").read_bytes(),
        "frf": (d / "frf" / "frf_mot.csv").read_bytes(),
        "signals": {k: v.copy() for k, v in run.signals.items()},
        "dir": d,
    }


# --------------------------------------------------------------------------- damage
NUMBER = re.compile(rb"-?\d+\.?\d*(?:[eE][-+]?\d+)?")
HOSTILE_TOKENS = [b"nan", b"inf", b"-inf", b"1e999", b"-1e999", b"1e-320", b"-0", b"0", b"abc", b"", b"1,5", b'"x"',
                  b"true", b"[]", b"{}", b"null", b"99999999999999999999999"]


@st.composite
def damaged_text(draw, data: bytes) -> bytes:
    """``data`` with one to three damages of a text file."""
    out = data
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["truncate", "flip", "insert", "delete", "token", "lines", "encoding", "bom"]))
        n = len(out)
        if kind == "truncate":
            out = out[: draw(st.integers(0, n))]
        elif kind == "flip" and n:
            i = draw(st.integers(0, n - 1))
            out = out[:i] + bytes([draw(st.integers(0, 255))]) + out[i + 1 :]
        elif kind == "insert":
            i = draw(st.integers(0, n))
            out = out[:i] + draw(st.binary(min_size=1, max_size=8)) + out[i:]
        elif kind == "delete" and n:
            i = draw(st.integers(0, n - 1))
            out = out[:i] + out[i + draw(st.integers(1, 16)) :]
        elif kind == "token":
            spans = [m.span() for m in NUMBER.finditer(out)]
            if spans:
                a, b = spans[draw(st.integers(0, len(spans) - 1))]
                out = out[:a] + draw(st.sampled_from(HOSTILE_TOKENS)) + out[b:]
        elif kind == "lines":
            lines = out.split(b"\n")
            if lines:
                i = draw(st.integers(0, len(lines) - 1))
                lines = lines[:i] + lines[i + 1 :] if draw(st.booleans()) else lines[: i + 1] + lines[i:]
                out = b"\n".join(lines)
        elif kind == "encoding":
            with contextlib.suppress(UnicodeDecodeError):
                out = out.decode("utf-8").encode(draw(st.sampled_from(["utf-16", "latin-1", "utf-32"])), "replace")
        elif kind == "bom":
            out = b"\xef\xbb\xbf" + out
    return out


HOSTILE_FLOATS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.sampled_from([0.0, -0.0, 1e-320, 1e300, -1e300, 5e-324]),
)


@st.composite
def hostile_arrays(draw, signals: dict) -> dict:
    """Columns of a run, some replaced by hostile arrays."""
    out = {}
    for name, v in signals.items():
        kind = draw(st.sampled_from(["keep", "keep", "keep", "empty", "short", "complex", "2d", "int", "float32",
                                     "poison", "drop", "huge"]))
        if kind == "keep":
            out[name] = v
        elif kind == "empty":
            out[name] = np.zeros(0)
        elif kind == "short":
            out[name] = v[: draw(st.integers(0, 3))]
        elif kind == "complex":
            out[name] = v + 1j * draw(st.sampled_from([0.0, 1e-9, 1.0])) * np.ones_like(v)
        elif kind == "2d":
            out[name] = np.vstack([v, v])
        elif kind == "int":
            out[name] = np.round(v * 1e6).astype(np.int64)
        elif kind == "float32":
            out[name] = v.astype(np.float32)
        elif kind == "poison":
            w = v.copy()
            w[draw(st.integers(0, v.size - 1))] = draw(HOSTILE_FLOATS)
            out[name] = w
        elif kind == "huge":
            out[name] = v * 1e300
    if draw(st.booleans()):
        out[draw(st.sampled_from(["extra", "r", "y_mot"]))] = np.array(draw(st.sampled_from([[1.0], [], [np.nan]])))
    return out


# --------------------------------------------------------------------------- property
def _digest(paths: list[Path]) -> dict[str, str]:
    return {str(p): hashlib.sha256(p.read_bytes()).hexdigest() for p in paths if p.is_file()}


def _run(argv: list[str], inputs: list[Path], outputs: list[Path]) -> int:
    """Run the CLI in-process and check the property; returns the exit code."""
    before = _digest(inputs)
    for o in outputs:  # each case starts without outputs
        if o.is_file():
            o.unlink()
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse: one error line, exit 2
            code = exc.code
            lines = err.getvalue().splitlines()
            assert code == 2 and len(lines) == 1 and ONE_ERROR_LINE.match(lines[0]), (argv, err.getvalue())
            assert _digest(inputs) == before
            return 2
    lines = [ln for ln in err.getvalue().splitlines() if ": warning: " not in ln and not ln.startswith("[")]
    assert _digest(inputs) == before, f"an input changed: {argv}"
    for o in outputs:
        parent = o.parent
        if parent.is_dir():
            assert not [p for p in parent.iterdir() if p.name.endswith(".tmp")], f"temporary file left: {argv}"
    if code == 0:
        return 0
    assert code == 2, (argv, code, err.getvalue())
    assert len(lines) == 1 and ONE_ERROR_LINE.match(lines[0]), (argv, err.getvalue())
    for o in outputs:
        assert not o.exists() or o in inputs, f"output written although the command failed: {argv}: {lines[0]}"
    return 2


def _design_argv(cfg: Path, run: Path, out: Path) -> list[str]:
    return ["design", "--config", str(cfg), "--data", str(run), "--condition", "C1", "--out", str(out)]


@campaign()
@given(data=st.data())
def test_design_from_damaged_run_csv(valid, tmp_path, data):
    run = tmp_path / "run.csv"
    run.write_bytes(data.draw(damaged_text(valid["csv"])))
    cfg = tmp_path / "axis.toml"
    cfg.write_bytes(valid["toml"])
    out = tmp_path / "fa.json"
    code = _run(_design_argv(cfg, run, out), [run, cfg], [out])
    if code == 0:
        json.loads(out.read_text())


@campaign()
@given(data=st.data())
def test_design_from_hostile_npz_and_mat(valid, tmp_path, data):
    cols = data.draw(hostile_arrays(valid["signals"]))
    fmt = data.draw(st.sampled_from(["npz", "mat", "npz-bytes", "mat-bytes"]))
    run = tmp_path / f"run.{fmt[:3]}"
    if fmt == "npz":
        np.savez(run, **cols)
    elif fmt == "mat":
        from scipy.io import savemat

        with contextlib.suppress(Exception):  # scipy may refuse to write some arrays: then damage bytes
            savemat(run, {k: v for k, v in cols.items() if v.size})
        if not run.exists():
            run.write_bytes(b"MATLAB 5.0")
    else:
        buf = io.BytesIO()
        np.savez(buf, **valid["signals"])
        run.write_bytes(data.draw(damaged_text(buf.getvalue())))
    cfg = tmp_path / "axis.toml"
    cfg.write_bytes(valid["toml"])
    out = tmp_path / "fa.json"
    _run(_design_argv(cfg, run, out), [run, cfg], [out])


@campaign()
@given(data=st.data())
def test_design_with_damaged_config(valid, tmp_path, data):
    cfg = tmp_path / "axis.toml"
    cfg.write_bytes(data.draw(damaged_text(valid["toml"])))
    run = tmp_path / "run.csv"
    run.write_bytes(valid["csv"])
    out = tmp_path / "fa.json"
    _run(_design_argv(cfg, run, out), [run, cfg], [out])


@campaign()
@given(data=st.data())
def test_export_damaged_fa_json(valid, tmp_path, data):
    fa = tmp_path / "fa.json"
    fa.write_bytes(data.draw(damaged_text(valid["json"])))
    fmt = data.draw(st.sampled_from(["json", "csv", "c"]))
    out = tmp_path / f"out.{fmt}"
    code = _run(["export", str(fa), "--format", fmt, "--out", str(out)], [fa], [out])
    if code == 0 and fmt == "csv":
        rows = [ln.split(",") for ln in out.read_text().splitlines() if ln and not ln.startswith(("#", "k,"))]
        assert all(np.isfinite(float(x)) for row in rows for x in row[1:])


@campaign()
@given(data=st.data())
def test_export_fa_json_with_hostile_fields(valid, tmp_path, data):
    doc = json.loads(valid["json"])
    for _ in range(data.draw(st.integers(1, 3))):
        key = data.draw(st.sampled_from(sorted(doc)))
        doc[key] = data.draw(
            st.one_of(
                st.none(), st.booleans(), st.text(max_size=5), st.just([]), st.just({}),
                st.floats(allow_nan=False, allow_infinity=False), st.integers(-10, 10),
                st.lists(st.one_of(st.floats(allow_nan=False, allow_infinity=False), st.text(max_size=2)), max_size=9),
            )
        )
    fa = tmp_path / "fa.json"
    fa.write_text(json.dumps(doc))
    fmt = data.draw(st.sampled_from(["json", "csv", "c"]))
    out = tmp_path / f"out.{fmt}"
    _run(["export", str(fa), "--format", fmt, "--out", str(out)], [fa], [out])


HOSTILE_NUMBERS = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False),
    st.sampled_from([1e-300, -1e-300, 1e-150, 1e200, -1e200, 1e100, 0.0, 5e-324]),
)


@campaign(10)  # identify fits and plots (~0.1 s a case): a tenth of the cases
@given(data=st.data())
def test_fa_json_with_hostile_numbers_through_simulate_and_rho0(valid, tmp_path, data):
    """The audit's crashes sat here (not reached through export): taps or rho of any finite
    size, tiny or huge, in the FA.json that ``simulate --fa`` runs and ``design --rho0``
    starts from."""
    doc = json.loads(valid["json"])
    n = len(doc["rho"])
    doc["rho"] = data.draw(st.lists(HOSTILE_NUMBERS, min_size=n, max_size=n))
    if doc["basis"] == "fir" and data.draw(st.integers(0, 9)):  # mostly consistent: reach the deep paths
        doc["fir_taps"] = list(doc["rho"])
    else:
        doc["fir_taps"] = data.draw(st.lists(HOSTILE_NUMBERS, min_size=n, max_size=n))
    doc.pop("predicted_error_rad", None)  # the prediction of other taps: not checked against them
    fa = tmp_path / "fa.json"
    fa.write_text(json.dumps(doc))
    cfg = tmp_path / "axis.toml"
    cfg.write_bytes(valid["toml"])
    run = tmp_path / "run.csv"
    run.write_bytes(valid["csv"])
    if data.draw(st.booleans()):
        out = tmp_path / "sim.csv"
        argv = ["simulate", "--config", str(cfg), "--condition", "C1", "--tail", "40", "--fa", str(fa)]
        _run([*argv, "--out", str(out)], [fa, cfg], [out])
    else:
        out = tmp_path / "fa2.json"
        argv = ["design", "--config", str(cfg), "--data", str(run), "--condition", "C1", "--rho0", str(fa)]
        _run([*argv, "--out", str(out)], [fa, cfg, run], [out])


@campaign(10)
@given(data=st.data())
def test_identify_from_damaged_frf(valid, tmp_path, data):
    frf = tmp_path / "frf.csv"
    frf.write_bytes(data.draw(damaged_text(valid["frf"])))
    cfg = tmp_path / "axis.toml"
    cfg.write_bytes(valid["toml"])
    out = tmp_path / "ident.toml"
    plot = tmp_path / "ident.png"
    argv = ["identify", "--config", str(cfg), "--frf", str(frf), "--out", str(out), "--plot", str(plot),
            "--dead-time", "latency", "--no-refine"]
    if _run(argv, [frf, cfg], [out, plot]) == 0:
        from ddff.config import load_config

        load_config(out)


FLAGS = {
    "design": ["--config", "--data", "--window", "--condition", "--order", "--basis", "--rho0", "--out"],
    "simulate": ["--config", "--condition", "--fa", "--out", "--seed", "--tail"],
    "export": ["--format", "--out"],
    "validate": ["--config", "--fa", "--data", "--png"],
}


@campaign()
@given(data=st.data())
def test_random_flags_and_values(valid, tmp_path, data):
    d = tmp_path
    files = {"axis.toml": valid["toml"], "run.csv": valid["csv"], "fa.json": valid["json"]}
    for name, content in files.items():
        (d / name).write_bytes(content)
    inputs = [d / n for n in files]
    values = st.one_of(
        st.sampled_from([str(p) for p in inputs] + [str(d / "new.out"), str(d), "/nonexistent/x", "C1", "C9", "fir",
                         "difference", "24:124", "124:24", "0", "-1", "1e9", "nan", "", "x" * 300, "7", "3:4",
                         "json", "csv", "c"]),
        st.text(max_size=12),
    )
    cmd = data.draw(st.sampled_from(sorted(FLAGS)))
    argv = [cmd]
    if cmd == "export":
        argv.append(data.draw(values))
    for flag in data.draw(st.lists(st.sampled_from(FLAGS[cmd]), max_size=6)):
        argv.append(flag)
        argv.append(data.draw(values))
    outs = [Path(a) for a in argv if a.startswith(str(d)) and Path(a) not in inputs and Path(a) != d]
    cwd = os.getcwd()
    os.chdir(d)  # relative paths among the values ("nan", "C1") land in the case's directory
    try:
        _run(argv, inputs, outs)
    finally:
        os.chdir(cwd)


@pytest.mark.parametrize("prop", properties(globals()), ids=lambda prop: prop.__name__)
def test_a_share_of_the_campaign(prop, request):
    """Each property above on a twentieth of its cases (the plain run; the campaign: ``-m long``)."""
    run_share(prop, request)
