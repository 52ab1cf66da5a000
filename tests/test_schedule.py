"""F_a scheduled on the stroke: StrokeSchedule, the FA.json "schedule" field and its exports.

``rho(s) = sum_j x^p_j theta_j`` with ``x = ln(s / s_ref)``: the schedule against a direct
evaluation, ``F_a(1) = 0`` at every stroke, its input checks; FA.json round trips with a
schedule and refuses a damaged one with one line naming the field; the C header's
``<prefix>_taps_for_stroke`` compiled with gcc gives the taps of ``FAFile.fir_taps_at``.
"""

from __future__ import annotations

import csv
import json
import math
import re
import shutil
import subprocess

import numpy as np
import pytest

import ddff
from ddff.basis import difference_basis, fir_basis
from ddff.errors import DDFFInputError, FAFileError
from ddff.fafile import FAFile, fa_document, fa_to_c_header, fa_to_csv, fa_to_json, load_fa, save_fa
from ddff.schedule import SCHEDULE_FUNCTIONS, StrokeSchedule

DT = 20e-6
WINDOW = (24, 124)
GCC_FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2"]
#: Strokes the C header is evaluated at (rad): 0.3, 0.75, 1.5 and 3 mrad.
C_STROKES = [0.3e-3, 0.75e-3, 1.5e-3, 3e-3]


def _one_line(exc_info, *parts):
    text = str(exc_info.value)
    assert "\n" not in text, text
    for part in parts:
        assert part in text, (part, text)
    return text


# ============================================================================ StrokeSchedule
def _direct_rho(functions, ref, coefficients, s):
    x = math.log(s / ref)
    return sum(
        x ** SCHEDULE_FUNCTIONS[f] * np.asarray(row, float) for f, row in zip(functions, coefficients, strict=True)
    )


@pytest.mark.parametrize("functions", [("1",), ("1", "log"), ("1", "log", "log2"), ("log2", "1")])
def test_rho_matches_a_direct_evaluation(functions):
    rng = np.random.default_rng(len(functions))
    coef = rng.standard_normal((len(functions), 8)) * 1e7
    sch = StrokeSchedule(functions, 1e-3, coef)
    strokes = [1e-5, 3e-4, 1e-3, 2.5e-3, 1e-1]
    for s in strokes:
        expect = _direct_rho(functions, 1e-3, coef, s)
        np.testing.assert_allclose(sch.rho(s), expect, rtol=1e-14, atol=1e-14 * np.abs(coef).max())
    phi = sch.values(np.array(strokes))
    assert phi.shape == (len(functions), len(strokes))
    for k, s in enumerate(strokes):
        np.testing.assert_allclose(phi[:, k], sch.values(s), rtol=1e-15)
    np.testing.assert_array_equal(sch.rho(1e-3), coef[list(functions).index("1")])  # x = 0: theta_"1" exactly


def test_rho_sums_to_zero_at_every_stroke_when_every_row_does():
    rng = np.random.default_rng(7)
    rows = rng.integers(-(2**20), 2**20, size=(3, 8)).astype(float)
    rows[:, -1] = -rows[:, :-1].sum(axis=1)  # integers: every row sums to 0 exactly
    coef = rows * 2.0**6  # a design's size (1e7 V/rad), still exact
    assert np.all(coef.sum(axis=1) == 0.0)
    sch = StrokeSchedule(("1", "log", "log2"), 1.2e-3, coef)
    for s in np.geomspace(1e-5, 1e-1, 200):
        rho = sch.rho(s)
        size = float(np.abs(sch.values(s)) @ np.abs(coef).sum(axis=1))
        assert abs(float(np.sum(rho))) <= 1e-15 * size, (s, float(np.sum(rho)), size)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"functions": "log"}, "functions"),
        ({"functions": ["1", "cubic"]}, "functions"),
        ({"functions": ["log"]}, "functions"),
        ({"functions": ["1", "1"]}, "functions"),
        ({"functions": []}, "functions"),
        ({"functions": 3}, "functions"),
        ({"stroke_ref_rad": 0.0}, "stroke_ref_rad"),
        ({"stroke_ref_rad": -1e-3}, "stroke_ref_rad"),
        ({"stroke_ref_rad": math.nan}, "stroke_ref_rad"),
        ({"stroke_ref_rad": math.inf}, "stroke_ref_rad"),
        ({"stroke_ref_rad": "ref"}, "stroke_ref_rad"),
        ({"coefficients": [[1.0, -1.0]]}, "coefficients"),
        ({"coefficients": [[1.0], [0.5]]}, "coefficients"),
        ({"coefficients": [1.0, -1.0]}, "coefficients"),
        ({"coefficients": [[1.0, math.nan], [0.5, -0.5]]}, "coefficients"),
        ({"coefficients": [[1.0, "a"], [0.5, -0.5]]}, "coefficients"),
        ({"coefficients": [[1.0, -1.0], [0.5]]}, "coefficients"),
    ],
)
def test_schedule_bad_input(kwargs, name):
    args = {"functions": ("1", "log"), "stroke_ref_rad": 1e-3, "coefficients": [[1.0, -1.0], [0.5, -0.5]]}
    args.update(kwargs)
    with pytest.raises(DDFFInputError) as info:
        StrokeSchedule(**args)
    _one_line(info, name)


@pytest.mark.parametrize("stroke", [0.0, -1e-3, math.nan, math.inf, "far", None])
def test_schedule_bad_stroke(stroke):
    sch = StrokeSchedule(("1", "log"), 1e-3, [[1.0, -1.0], [0.5, -0.5]])
    with pytest.raises(DDFFInputError) as info:
        sch.rho(stroke)
    _one_line(info, "stroke_rad")


@pytest.mark.parametrize(
    "doc",
    [
        None,
        "schedule",
        {"functions": ["1"], "stroke_ref_rad": 1e-3},
        {"functions": ["1"], "coefficients": [[1.0, -1.0]], "extra": 1},  # missing stroke_ref_rad, an extra key
        {"functions": "1", "stroke_ref_rad": 1e-3, "coefficients": [[1.0, -1.0]]},  # a string, not a list
        {"functions": 5, "stroke_ref_rad": 1e-3, "coefficients": [[1.0, -1.0]]},
    ],
)
def test_schedule_from_dict_refuses(doc):
    with pytest.raises(DDFFInputError) as info:
        StrokeSchedule.from_dict(doc, "my.schedule")
    _one_line(info, "my.schedule")


def test_schedule_to_dict_round_trip():
    sch = StrokeSchedule(["1", "log2"], 7e-4, [[0.1, 0.2, -0.3], [1e-17, 2.0, -2.0]])
    doc = json.loads(json.dumps(sch.to_dict()))
    again = StrokeSchedule.from_dict(doc)
    assert again.functions == ("1", "log2") and again.stroke_ref_rad == 7e-4
    np.testing.assert_array_equal(again.coefficients, sch.coefficients)
    assert again.to_dict() == sch.to_dict()


# ============================================================================ FA.json
@pytest.fixture(scope="module")
def run():
    model = ddff.ModalPlant().discretize(DT)
    r = ddff.CONDITIONS["C1"].design_ff(model).r
    return model, r


def _design(run, basis="fir"):
    model, r = run
    return ddff.design_additive_ff(
        r, 0.98 * r, model=model, controller=ddff.default_feedback(), window=WINDOW, basis=basis
    )


def _schedule_for(design, functions=("1", "log"), ref=1.2e-3, stroke=None):
    """A schedule whose rho at the design's stroke is the design's rho (to rounding), F_a(1) = 0 in every row."""
    stroke = float(design.r[WINDOW[1]]) if stroke is None else stroke
    x = math.log(stroke / ref)
    rho = design.rho
    rows = {}
    for f in functions:
        if f == "1":
            continue
        p = SCHEDULE_FUNCTIONS[f]
        row = np.zeros_like(rho)
        row[1:4] = np.array([0.1, -0.03, 0.02]) * rho[1] / p  # a change of the first taps per octave
        if design.basis.kind == "fir":
            row[0] = -row[1:].sum()  # F_a(1) = 0: the taps sum to 0
        else:
            row[0] = 0.0  # F_a(1) = 0: no constant term
        rows[f] = row
    rows["1"] = rho - sum(x ** SCHEDULE_FUNCTIONS[f] * row for f, row in rows.items())
    return StrokeSchedule(functions, ref, [rows[f] for f in functions])


@pytest.fixture(scope="module")
def fir_design(run):
    return _design(run, "fir")


@pytest.fixture(scope="module")
def sched_doc(run, fir_design):
    _, r = run
    return fa_document(fir_design, r_prime=r, provenance={"data": "runs.csv"}, schedule=_schedule_for(fir_design))


def _write(tmp_path, doc, name="fa.json"):
    p = tmp_path / name
    p.write_text(json.dumps(doc))
    return p


def test_fa_file_without_a_schedule_is_unchanged(run, fir_design, tmp_path):
    _, r = run
    doc = fa_document(fir_design, r_prime=r)
    assert "schedule" not in doc
    fa = load_fa(save_fa(fir_design, tmp_path / "fa.json", r_prime=r))
    assert fa.schedule is None and "schedule" not in fa.doc
    np.testing.assert_array_equal(fa.rho_at(0.3e-3), fa.rho)
    np.testing.assert_array_equal(fa.fir_taps_at(3e-3), fa.fir_taps)
    header = fa_to_c_header(fa)
    assert "NSCHED" not in header and "math.h" not in header and "taps_for_stroke" not in header
    assert fa_to_csv(fa).splitlines()[1] == "k,fir_tap_v_per_rad,rho"
    with pytest.raises(DDFFInputError, match="stroke_rad"):
        fa.rho_at(-1e-3)


@pytest.mark.parametrize("basis", ["fir", "difference"])
@pytest.mark.parametrize("functions", [("1", "log"), ("1", "log", "log2")])
def test_fa_round_trip_with_a_schedule(run, tmp_path, basis, functions):
    _, r = run
    d = _design(run, basis)
    sch = _schedule_for(d, functions)
    path = save_fa(d, tmp_path / "fa.json", r_prime=r, schedule=sch)
    fa = load_fa(path)
    assert fa.doc["schedule"] == sch.to_dict()  # bit-exact through JSON
    again = fa.schedule
    assert again.functions == functions and again.stroke_ref_rad == sch.stroke_ref_rad
    np.testing.assert_array_equal(again.coefficients, sch.coefficients)
    # rho and fir_taps are F_a at the file's stroke: readers that ignore the schedule keep working
    stroke = fa.doc["stroke_rad"]
    assert fa.rho.tolist() == d.rho.tolist() and fa.fir_taps.tolist() == d.fir_coefficients.tolist()
    np.testing.assert_allclose(fa.rho_at(stroke), fa.rho, rtol=0, atol=1e-12 * np.abs(fa.rho).max())
    np.testing.assert_allclose(fa.fir_taps_at(stroke), fa.fir_taps, rtol=0, atol=1e-12 * np.abs(fa.fir_taps).max())
    t = (fir_basis if basis == "fir" else difference_basis)(d.basis.order).fir_map
    for s in C_STROKES:
        np.testing.assert_array_equal(fa.rho_at(s), sch.rho(s))
        np.testing.assert_allclose(fa.fir_taps_at(s), t @ sch.rho(s), rtol=1e-15, atol=0)
        assert abs(float(np.sum(fa.fir_taps_at(s)))) <= 1e-12 * float(np.abs(fa.fir_taps_at(s)).sum())  # F_a(1) = 0
    assert json.loads(fa_to_json(fa)) == json.loads(path.read_text())
    assert FAFile(json.loads(fa_to_json(fa))).doc == fa.doc


def test_fa_csv_with_a_schedule(run, sched_doc):
    fa = FAFile(sched_doc)
    text = fa_to_csv(fa)
    comment, *body = text.splitlines()
    assert comment.startswith("# ddff additive FF, dt_s = 2e-05, basis = fir, N = 7, scheduled on the stroke")
    assert "stroke_ref_rad = 0.0012" in comment and "p_1 = 0, p_log = 1" in comment
    rows = list(csv.reader(body))
    assert rows[0] == [
        "k",
        "fir_tap_v_per_rad",
        "rho",
        "fir_tap_sched_1",
        "fir_tap_sched_log",
        "rho_sched_1",
        "rho_sched_log",
    ]
    cols = list(zip(*rows[1:], strict=True))
    assert [int(k) for k in cols[0]] == list(range(8))
    assert [float(v) for v in cols[1]] == sched_doc["fir_taps"]
    assert [float(v) for v in cols[2]] == sched_doc["rho"]
    coef = sched_doc["schedule"]["coefficients"]
    assert [float(v) for v in cols[3]] == coef[0] and [float(v) for v in cols[4]] == coef[1]  # FIR basis: taps = rho
    assert [float(v) for v in cols[5]] == coef[0] and [float(v) for v in cols[6]] == coef[1]
    # the formula of the comment line, from the CSV alone
    ref = 1.2e-3
    for s in C_STROKES:
        taps = np.array([float(a) + math.log(s / ref) * float(b) for a, b in zip(cols[3], cols[4], strict=True)])
        np.testing.assert_allclose(taps, fa.fir_taps_at(s), rtol=0, atol=1e-13 * np.abs(taps).max())


def test_fa_csv_difference_basis_taps_columns(run):
    d = _design(run, "difference")
    fa = FAFile(fa_document(d, schedule=_schedule_for(d, ("1", "log", "log2"))))
    rows = list(csv.reader(line for line in fa_to_csv(fa).splitlines() if not line.startswith("#")))
    assert rows[0][:3] == ["k", "fir_tap_v_per_rad", "rho"] and len(rows[0]) == 9
    cols = np.array(rows[1:], dtype=float).T
    t = difference_basis(7).fir_map
    for j in range(3):
        np.testing.assert_allclose(cols[3 + j], t @ cols[6 + j], rtol=1e-15, atol=1e-9 * np.abs(cols[3 + j]).max())


def test_fa_document_schedule_argument(run, fir_design):
    _, r = run
    with pytest.raises(DDFFInputError, match="schedule must be a StrokeSchedule"):
        fa_document(fir_design, schedule=_schedule_for(fir_design).to_dict())
    with pytest.raises(DDFFInputError, match="schedule has 2 parameters per function, the design N\\+1 = 8"):
        fa_document(fir_design, schedule=StrokeSchedule(("1",), 1e-3, [[1.0, -1.0]]))
    other = _schedule_for(fir_design, ref=2e-3)
    wrong = StrokeSchedule(other.functions, other.stroke_ref_rad, other.coefficients * 1.001)
    with pytest.raises(DDFFInputError) as info:
        fa_document(fir_design, r_prime=r, schedule=wrong)  # rho is not the schedule at the stroke
    _one_line(info, "the FA.json document of the design", "field 'rho[", "does not match 'schedule'")
    # at another stroke, the design's rho is not the schedule's
    with pytest.raises(DDFFInputError, match="does not match 'schedule' at 'stroke_rad' = 0.001"):
        fa_document(fir_design, stroke_rad=1e-3, schedule=_schedule_for(fir_design))
    assert "schedule" in fa_document(fir_design, stroke_rad=1e-3, schedule=_schedule_for(fir_design, stroke=1e-3))


def _sched_edit(doc, key, value):
    d = json.loads(json.dumps(doc))  # a deep copy
    if key is None:
        d["schedule"] = value
    elif value is _DELETE:
        del d["schedule"][key]
    else:
        d["schedule"][key] = value
    return d


_DELETE = object()


def _coef_edit(doc, j, k, value):
    coef = json.loads(json.dumps(doc["schedule"]["coefficients"]))
    if k is None:
        coef[j] = value
    else:
        coef[j][k] = value
    return coef


@pytest.mark.parametrize(
    "key, value, part",
    [
        (None, "1,log", "field 'schedule': expected an object"),
        (None, None, "field 'schedule': expected an object"),
        (None, [1.0, 2.0], "field 'schedule': expected an object"),
        ("functions", _DELETE, "required field 'schedule.functions' is missing"),
        ("stroke_ref_rad", _DELETE, "required field 'schedule.stroke_ref_rad' is missing"),
        ("coefficients", _DELETE, "required field 'schedule.coefficients' is missing"),
        ("functions", "1,log", "field 'schedule.functions'"),
        ("functions", [], "field 'schedule.functions'"),
        ("functions", ["1", "cubic"], "field 'schedule.functions[1]'"),
        ("functions", ["1", 1], "field 'schedule.functions[1]'"),
        ("functions", ["1", None], "field 'schedule.functions[1]'"),
        ("functions", ["1", "1"], "field 'schedule.functions[1]'"),
        ("functions", ["log", "log2"], "field 'schedule.functions': must contain \"1\""),
        ("functions", ["1"], "field 'schedule.coefficients': expected one list of 8 numbers per function (1 in"),
        ("stroke_ref_rad", 0.0, "field 'schedule.stroke_ref_rad'"),
        ("stroke_ref_rad", -1.2e-3, "field 'schedule.stroke_ref_rad'"),
        ("stroke_ref_rad", "1.2e-3", "field 'schedule.stroke_ref_rad'"),
        ("stroke_ref_rad", True, "field 'schedule.stroke_ref_rad'"),
        ("stroke_ref_rad", None, "field 'schedule.stroke_ref_rad'"),
        ("stroke_ref_rad", [1.2e-3], "field 'schedule.stroke_ref_rad'"),
        ("stroke_ref_rad", math.inf, "field 'schedule.stroke_ref_rad'"),
        ("stroke_ref_rad", 10**400, "field 'schedule.stroke_ref_rad'"),
        ("stroke_ref_rad", 1.3e-3, "does not match 'schedule'"),
        ("coefficients", "x", "field 'schedule.coefficients'"),
        ("coefficients", [], "field 'schedule.coefficients'"),
        ("coefficients", {"1": []}, "field 'schedule.coefficients'"),
    ],
)
def test_fa_hostile_schedule(tmp_path, sched_doc, key, value, part):
    with pytest.raises(FAFileError) as info:
        load_fa(_write(tmp_path, _sched_edit(sched_doc, key, value)))
    _one_line(info, "fa.json", part)


@pytest.mark.parametrize(
    "j, k, value, part",
    [
        (1, None, [0.0] * 7, "field 'schedule.coefficients[1]': expected 8 numbers, got 7"),
        (1, None, [0.0] * 9, "field 'schedule.coefficients[1]': expected 8 numbers, got 9"),
        (1, None, "0,0", "field 'schedule.coefficients[1]'"),
        (0, None, None, "field 'schedule.coefficients[0]'"),
        (1, 3, "1.0", "field 'schedule.coefficients[1][3]'"),
        (1, 3, None, "field 'schedule.coefficients[1][3]'"),
        (1, 3, True, "field 'schedule.coefficients[1][3]'"),
        (1, 3, [1.0], "field 'schedule.coefficients[1][3]'"),
        (1, 3, math.nan, "field 'schedule.coefficients[1][3]'"),
        (1, 3, -math.inf, "field 'schedule.coefficients[1][3]'"),
        (1, 3, 10**400, "field 'schedule.coefficients[1][3]'"),
        (1, 3, 1e300, "field 'rho[3]'"),  # finite, but rho is no longer the schedule at the stroke
        (0, 0, 1.0, "field 'rho[0]'"),
    ],
)
def test_fa_hostile_schedule_coefficients(tmp_path, sched_doc, j, k, value, part):
    doc = _sched_edit(sched_doc, "coefficients", _coef_edit(sched_doc, j, k, value))
    with pytest.raises(FAFileError) as info:
        load_fa(_write(tmp_path, doc))
    _one_line(info, "fa.json", part)


def test_fa_schedule_needs_its_stroke(tmp_path, sched_doc):
    for value, part in [
        (_DELETE, "required field 'stroke_rad' is missing"),
        (-5e-4, "field 'stroke_rad': expected a finite number > 0"),
        (0.0, "field 'stroke_rad': expected a finite number > 0"),
        (5.5e-4, "field 'rho[0]'"),  # another stroke: rho does not match
    ]:
        d = json.loads(json.dumps(sched_doc))
        if value is _DELETE:
            del d["stroke_rad"]
        else:
            d["stroke_rad"] = value
        with pytest.raises(FAFileError) as info:
            load_fa(_write(tmp_path, d))
        _one_line(info, "fa.json", part)
    d = json.loads(json.dumps(sched_doc))
    d["rho"][5] *= 1 + 1e-6
    d["fir_taps"][5] = d["rho"][5]  # consistent with each other, not with the schedule
    with pytest.raises(FAFileError) as info:
        load_fa(_write(tmp_path, d))
    _one_line(info, "field 'rho[5]'", "does not match 'schedule' at 'stroke_rad'")


def test_fa_schedule_of_order_zero(tmp_path):
    doc = {
        "dt_s": DT,
        "basis": "fir",
        "order": 0,
        "rho": [0.0],
        "fir_taps": [0.0],
        "stroke_rad": 1e-3,
        "schedule": {"functions": ["1"], "stroke_ref_rad": 1e-3, "coefficients": [[0.0]]},
    }
    with pytest.raises(FAFileError) as info:
        load_fa(_write(tmp_path, {"format": "ddff-fa/1", **doc}))
    _one_line(info, "fa.json", "field 'schedule'", "order >= 1")


def test_hand_built_fafile_schedule_is_validated(sched_doc):
    with pytest.raises(FAFileError) as info:
        FAFile(_sched_edit(sched_doc, "stroke_ref_rad", -1.0))
    _one_line(info, "FA file <memory>", "field 'schedule.stroke_ref_rad'")
    fa = FAFile(sched_doc)
    fa.doc["schedule"]["functions"] = ["1", "cubic"]  # doc is a plain dict: the exports check it again
    for export in (fa_to_c_header, fa_to_csv, fa_to_json):
        with pytest.raises(FAFileError, match=r"field 'schedule.functions\[1\]'"):
            export(fa)


def test_fa_schedule_far_from_the_reference(sched_doc):
    d = json.loads(json.dumps(sched_doc))
    fa = FAFile(d)
    with pytest.raises(DDFFInputError, match="stroke_rad"):
        fa.rho_at(0.0)
    with pytest.raises(DDFFInputError, match="stroke_rad"):
        fa.fir_taps_at(math.nan)
    assert np.all(np.isfinite(fa.fir_taps_at(5e-324)))  # x = -747: large, finite


_ODD = [
    "x",
    "",
    True,
    None,
    [],
    [1.0, "a"],
    [[1.0]],
    {},
    {"a": 1},
    -1,
    0,
    1e308,
    -1e308,
    10**400,
    0.5,
    ["1"],
    ["1", "log"],
    ["1", "log", "log2"],
    [[0.0] * 8] * 2,
    [[1e308] * 8] * 2,
]


def test_fa_any_schedule_value_raises_only_fa_file_errors(tmp_path, sched_doc):
    for key in (None, "functions", "stroke_ref_rad", "coefficients"):
        for value in _ODD:
            p = _write(tmp_path, _sched_edit(sched_doc, key, value))
            try:
                fa = load_fa(p)
                fa_to_c_header(fa), fa_to_csv(fa), fa_to_json(fa), fa.schedule, fa.fir_taps_at(1e-3)
            except FAFileError as exc:
                assert "\n" not in str(exc) and "fa.json" in str(exc)
            except Exception as exc:  # noqa: BLE001 - what this test exists to catch
                pytest.fail(f"schedule.{key} = {value!r}: {type(exc).__name__} escaped: {exc}")


# ============================================================================ C header
needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not on PATH")


def _gcc(tmp_path, sources, out="prog", extra=()):
    exe = tmp_path / out
    proc = subprocess.run(
        ["gcc", *GCC_FLAGS, *extra, "-o", str(exe), *map(str, sources), "-lm"], capture_output=True, text=True
    )
    assert proc.returncode == 0 and not proc.stderr, proc.stderr
    return exe


_MAIN = """\
#include <stdio.h>
#include <stdlib.h>
#include "fa.h"

int main(int argc, char **argv)
{
    double taps[DDFF_FA_NTAPS];
    int i, k;
    for (i = 1; i < argc; i++) {
        int status = ddff_fa_taps_for_stroke(strtod(argv[i], NULL), taps);
        printf("%d", status);
        for (k = 0; k < DDFF_FA_NTAPS; k++) printf(" %.17g", taps[k]);
        printf("\\n");
    }
    return 0;
}
"""


def _run(exe, strokes):
    out = subprocess.run([str(exe), *strokes], capture_output=True, text=True, check=True).stdout.splitlines()
    assert len(out) == len(strokes)
    return [(int(line.split()[0]), np.array(line.split()[1:], dtype=float)) for line in out]


@needs_gcc
@pytest.mark.parametrize("basis", ["fir", "difference"])
@pytest.mark.parametrize("functions", [("1", "log"), ("1", "log", "log2"), ("log2", "1")])
def test_c_header_taps_for_stroke_match_python(run, tmp_path, basis, functions):
    d = _design(run, basis)
    fa = FAFile(fa_document(d, schedule=_schedule_for(d, functions)))
    (tmp_path / "fa.h").write_text(fa_to_c_header(fa))
    (tmp_path / "main.c").write_text(_MAIN)
    exe = _gcc(tmp_path, [tmp_path / "main.c"])
    ref = fa.schedule.stroke_ref_rad
    strokes = [*C_STROKES, ref, fa.doc["stroke_rad"], 1e-5, 1e-1]
    for s, (status, taps) in zip(strokes, _run(exe, [repr(s) for s in strokes]), strict=True):
        expect = fa.fir_taps_at(s)
        assert status == 0
        np.testing.assert_allclose(taps, expect, rtol=0, atol=1e-12 * np.abs(expect).max(), err_msg=f"stroke {s}")
    # refused strokes: the taps at the reference stroke, and -1
    for status, taps in _run(exe, ["0", "-1e-3", "nan", "inf", "-inf", "1e-320"]):
        if status == 0:  # 1e-320 is a (subnormal) number > 0: x = ln(1e-320 / ref) is finite
            np.testing.assert_allclose(taps, fa.fir_taps_at(1e-320), rtol=0, atol=1e-12 * np.abs(taps).max())
            continue
        assert status == -1
        expect = fa.fir_taps_at(ref)  # x = 0: the taps of the "1" row (exactly so in the FIR basis)
        if basis == "fir":
            np.testing.assert_array_equal(taps, expect)
        np.testing.assert_allclose(taps, expect, rtol=0, atol=1e-14 * np.abs(expect).max())


@needs_gcc
def test_c_header_schedule_tables_are_bit_exact(tmp_path, sched_doc):
    fa = FAFile(sched_doc)
    header = fa_to_c_header(fa)
    assert "#define DDFF_FA_NSCHED 2" in header
    assert float(re.search(r"#define DDFF_FA_STROKE_REF (\S+)", header).group(1)) == 1.2e-3
    assert "static const int ddff_fa_sched_pow[DDFF_FA_NSCHED] DDFF_FA_UNUSED = {0, 1};" in header
    assert "link with -lm" in header and "#include <math.h>" in header
    body = re.search(
        r"ddff_fa_sched_taps\[DDFF_FA_NSCHED\]\[DDFF_FA_NTAPS\] DDFF_FA_UNUSED = \{\n(.*?)\n\};", header, re.S
    ).group(1)
    rows = [[float(v) for v in re.search(r"\{(.*)\}", line).group(1).split(", ")] for line in body.splitlines()]
    assert rows == sched_doc["schedule"]["coefficients"]  # FIR basis: the taps are the coefficients
    # the existing arrays still hold the taps at the file's stroke
    f64 = re.search(r"ddff_fa_taps_f64\[DDFF_FA_NTAPS\] DDFF_FA_UNUSED = \{(.*)\};", header).group(1)
    assert [float(v) for v in f64.split(", ")] == sched_doc["fir_taps"]
    (tmp_path / "fa.h").write_text(header)
    (tmp_path / "dump.c").write_text(
        '#include <stdio.h>\n#include "fa.h"\nint main(void)\n{\n    int j, k;\n'
        "    for (j = 0; j < DDFF_FA_NSCHED; j++)\n        for (k = 0; k < DDFF_FA_NTAPS; k++)\n"
        '            printf("%.17g\\n", ddff_fa_sched_taps[j][k]);\n    printf("%.17g\\n", DDFF_FA_STROKE_REF);\n'
        "    return 0;\n}\n"
    )
    out = subprocess.run([str(_gcc(tmp_path, [tmp_path / "dump.c"]))], capture_output=True, text=True, check=True)
    values = [float(v) for v in out.stdout.split()]
    assert values[:-1] == [v for row in sched_doc["schedule"]["coefficients"] for v in row]
    assert values[-1] == 1.2e-3


_UNIT_A = """\
#include "fa.h"
#include "axis_x.h"
int taps_a(double stroke, double *out)
{
    return ddff_fa_taps_for_stroke(stroke, out);
}
"""

_UNIT_B = """\
#include <stdio.h>
#include "fa.h"
#include "axis_x.h"
int taps_a(double stroke, double *out);
int main(void)
{
    double a[DDFF_FA_NTAPS], b[DDFF_FA_NTAPS], c[AXIS_X_NTAPS];
    int k, sa = taps_a(1.5e-3, a), sb = ddff_fa_taps_for_stroke(1.5e-3, b), sc = axis_x_taps_for_stroke(1.5e-3, c);
    for (k = 0; k < DDFF_FA_NTAPS; k++) printf("%.17g %.17g %.17g\\n", a[k], b[k], c[k]);
    return sa + sb + sc;
}
"""


@needs_gcc
def test_c_header_in_two_translation_units(tmp_path, sched_doc):
    fa = FAFile(sched_doc)
    (tmp_path / "fa.h").write_text(fa_to_c_header(fa))
    (tmp_path / "axis_x.h").write_text(fa_to_c_header(fa, prefix="AXIS_X"))  # two headers side by side
    (tmp_path / "a.c").write_text(_UNIT_A)
    (tmp_path / "b.c").write_text(_UNIT_B)
    exe = _gcc(tmp_path, [tmp_path / "a.c", tmp_path / "b.c"])
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    a, b, c = (np.array(out[i::3], dtype=float) for i in range(3))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    expect = fa.fir_taps_at(1.5e-3)
    np.testing.assert_allclose(a, expect, rtol=0, atol=1e-12 * np.abs(expect).max())


@needs_gcc
@pytest.mark.parametrize("scheduled", [False, True])
def test_c_header_compiles_cleanly(run, tmp_path, sched_doc, scheduled):
    _, r = run
    fa = FAFile(sched_doc) if scheduled else FAFile(fa_document(_design(run), r_prime=r))
    (tmp_path / "fa.h").write_text(fa_to_c_header(fa))
    # the header alone (C99, and C89 where the function is plain static), and included (unused)
    # in two units linked together: no warning at all
    for std in ("-std=c99", "-std=c89"):
        flags = [std if f == "-std=c99" else f for f in GCC_FLAGS]
        proc = subprocess.run(
            ["gcc", *flags, "-c", "-x", "c", str(tmp_path / "fa.h"), "-o", str(tmp_path / "h.o")],
            capture_output=True,
            text=True,
        )
        assert proc.returncode == 0 and not proc.stderr, (std, proc.stderr)
    (tmp_path / "u1.c").write_text('#include "fa.h"\n#include "fa.h"\nint one(void) { return DDFF_FA_NTAPS; }\n')
    (tmp_path / "u2.c").write_text(
        '#include "fa.h"\nint one(void);\nint main(void) { return one() == DDFF_FA_N + 1 ? 0 : 1; }\n'
    )
    exe = _gcc(tmp_path, [tmp_path / "u1.c", tmp_path / "u2.c"])
    assert subprocess.run([str(exe)]).returncode == 0
