"""The file readers refuse damaged input with one line, never a raw exception.

load_run (CSV, NPZ, MAT), load_fa / FAFile and the exports, load_config / parse_config
and read_frf / parse_frf: every failure is a ddff.errors class (a DDFFInputError, a
ValueError) whose one-line message names the file, the line/column/key/field, what was
expected and what came -- whatever bytes the file holds.
"""

from __future__ import annotations

import copy
import csv
import io
import json
import random
import re
import zipfile

import numpy as np
import pytest
import tomllib
from scipy.io import savemat

import ddff
from ddff.config import TEMPLATE, load_config, parse_config
from ddff.data import load_run
from ddff.errors import ConfigError, DataFileError, DDFFInputError, FAFileError, FRFFileError
from ddff.fafile import FAFile, fa_document, fa_to_c_header, fa_to_csv, fa_to_json, load_fa
from ddff.frf import parse_frf, read_frf

DT = 20e-6
N = 50


def _one_line(exc_info, *parts):
    text = str(exc_info.value)
    assert "\n" not in text, text
    for part in parts:
        assert part in text, (part, text)
    return text


def _signals(n=N):
    k = np.arange(n)
    return {"t": k * DT, "r": np.sin(k / 7.0) * 1e-3, "y_mot": np.cos(k / 5.0) * 1e-3}


def _csv(sep=",", decimal=".", n=N, names=("t", "r", "y_mot")):
    sig = _signals(n)
    lines = [sep.join(names)]
    for i in range(n):
        lines.append(sep.join(repr(float(sig[c][i])).replace(".", decimal) for c in names))
    return "\n".join(lines) + "\n"


# ============================================================================ load_run: CSV
def test_good_csv_still_reads_exactly(tmp_path):
    p = tmp_path / "run.csv"
    p.write_text("# rig: 3\n" + _csv())
    run = load_run(p, dt=DT)
    np.testing.assert_array_equal(run["r"], _signals()["r"])
    assert run.dt == DT and run.meta == {"rig": "3"} and run.ignored == ()


def test_csv_not_utf8(tmp_path):
    p = tmp_path / "run.csv"
    p.write_bytes(_csv().encode() + "m\u00b5\n".encode("latin-1"))
    with pytest.raises(DataFileError) as info:
        load_run(p, dt=DT)
    _one_line(info, str(p), "not UTF-8 text", f"line {N + 2}")
    p.write_bytes(_csv().encode("utf-16"))
    with pytest.raises(DataFileError) as info:
        load_run(p, dt=DT)
    _one_line(info, "UTF-16", "expected UTF-8")


def test_csv_bom_is_dropped_so_t_is_read(tmp_path):
    p = tmp_path / "run.csv"
    p.write_bytes(b"\xef\xbb\xbf" + _csv().encode())
    run = load_run(p)
    assert "t" in run.signals and run.ignored == ()
    assert run.dt == pytest.approx(DT, rel=1e-12)
    with pytest.raises(DataFileError, match="sample time"):  # and t is checked against the config
        load_run(p, dt=2 * DT)


@pytest.mark.parametrize("sep", [";", "\t"])
@pytest.mark.parametrize("decimal", [".", ","])
def test_semicolon_and_tab_separated_with_either_decimal_mark(tmp_path, sep, decimal):
    p = tmp_path / "run.csv"
    p.write_text(_csv(sep, decimal))
    run = load_run(p, dt=DT)
    for c in ("t", "r", "y_mot"):
        np.testing.assert_array_equal(run[c], _signals()[c])


def test_decimal_commas_in_a_comma_separated_file_are_refused_with_the_reason(tmp_path):
    p = tmp_path / "run.csv"
    p.write_text("r,y_mot\n0,5,1,5\n0,25,1,0\n")
    with pytest.raises(DataFileError) as info:
        load_run(p, dt=DT)
    _one_line(info, "line 2 has 4 fields, the header has 2", "decimal commas in a comma-separated file")
    p.write_text('r,y_mot\n"0,5","1,5"\n"0,25","1,0"\n')
    with pytest.raises(DataFileError) as info:
        load_run(p, dt=DT)
    _one_line(info, "line 2, column 'r'", "'0,5'", "ambiguous")


def test_mixed_decimal_marks_and_digit_grouping_are_refused(tmp_path):
    p = tmp_path / "run.csv"
    p.write_text("r;y_mot\n0,5;1,5\n1.234;2,0\n")
    with pytest.raises(DataFileError) as info:
        load_run(p, dt=DT)
    _one_line(info, "mixes decimal commas (line 2, column 'r': '0,5')", "decimal points (line 3, column 'r': '1.234')")
    p.write_text("r;y_mot\n1.234,5;1\n0;1\n")
    with pytest.raises(DataFileError) as info:
        load_run(p, dt=DT)
    _one_line(info, "line 2, column 'r'", "digit grouping")


def test_trailing_separators(tmp_path):
    p = tmp_path / "run.csv"
    text = "".join(line + ",\n" for line in _csv().splitlines())
    p.write_text(text)
    run = load_run(p, dt=DT)
    assert run.ignored == () and run.n_samples == N
    p.write_text(_csv().replace("\n", ",\n", 3).replace(",\n", "\n", 1))  # header without, data lines with
    with pytest.raises(DataFileError) as info:
        load_run(p, dt=DT)
    _one_line(info, "line 2 ends with a separator", "the header (line 1) does not")


def test_separator_only_lines_are_blank(tmp_path):
    p = tmp_path / "run.csv"
    p.write_text(_csv(";") + ";;\n;;\n")
    assert load_run(p, dt=DT).n_samples == N


@pytest.mark.parametrize(
    "header, parts",
    [
        ("t,r,,y_mot", ["line 1", "header column 3 has no name", "after 'r'"]),
        (",t,r,y_mot", ["header column 1 has no name", "index=False"]),
        ("t,r,y_mot,r", ["line 1", "column 'r' twice (columns 2 and 4)"]),
        ("t;r,y_mot", ["mixes separators ',' and ';'"]),
    ],
)
def test_bad_headers(tmp_path, header, parts):
    p = tmp_path / "run.csv"
    n = len(header.replace(";", ",").split(","))
    p.write_text(header + "\n" + ",".join(["0"] * n) + "\n" + ",".join(["1"] * n) + "\n")
    with pytest.raises(DataFileError) as info:
        load_run(p, dt=DT)
    _one_line(info, str(p), *parts)


def test_numbers_instead_of_a_header(tmp_path):
    p = tmp_path / "run.csv"
    p.write_text("0.1,0.2\n0.3,0.4\n")
    with pytest.raises(DataFileError) as info:
        load_run(p, dt=DT)
    _one_line(info, "holds numbers", "needs a header")


@pytest.mark.parametrize("value, why", [("1e400", "beyond the double range"), ("-1e999", "beyond"), ("nan", "")])
def test_non_finite_csv_value_names_line_and_column(tmp_path, value, why):
    lines = _csv().splitlines()
    cells = lines[3].split(",")
    cells[2] = value
    lines[3] = ",".join(cells)
    p = tmp_path / "run.csv"
    p.write_text("# comment lines count\n" + "\n".join(lines) + "\n")
    with pytest.raises(DataFileError) as info:
        load_run(p, dt=DT)
    _one_line(info, "line 5, column 'y_mot'", f"{value!r}", "not finite", why)


def test_not_a_number_names_the_real_line(tmp_path):
    p = tmp_path / "run.csv"
    p.write_text("# a\n# b\n\nr,y_mot\n1,2\n1,x\n")
    with pytest.raises(DataFileError) as info:
        load_run(p, dt=DT)
    _one_line(info, "line 6, column 'y_mot': not a number ('x')")


def test_other_columns_are_not_parsed(tmp_path):
    p = tmp_path / "run.csv"
    p.write_text("r,status,y_mot\n1,ok,2\n1,fault 3,2\n")
    run = load_run(p, dt=DT)
    assert run.ignored == ("status",) and run.n_samples == 2


@pytest.mark.parametrize("rows, n", [("", 0), ("1,2\n", 1)])
def test_runs_shorter_than_two_samples(tmp_path, rows, n):
    p = tmp_path / "run.csv"
    p.write_text("r,y_mot\n" + rows)
    with pytest.raises(DataFileError) as info:
        load_run(p, dt=DT)
    _one_line(info, f"has {n} sample", "at least 2")


def test_directory_and_missing_file(tmp_path):
    d = tmp_path / "run.csv"
    d.mkdir()
    with pytest.raises(DataFileError) as info:
        load_run(d, dt=DT)
    _one_line(info, str(d), "is a directory")
    with pytest.raises(DataFileError, match="not found"):
        load_run(tmp_path / "none.csv", dt=DT)
    with pytest.raises(DataFileError, match="cannot access"):
        load_run(tmp_path / ("x" * 5000 + ".csv"), dt=DT)


def test_t_may_start_anywhere_only_steps_matter(tmp_path):
    sig = _signals()
    sig["t"] = sig["t"] + 12.5
    p = tmp_path / "run.npz"
    np.savez(p, **sig)
    assert load_run(p, dt=DT).dt == DT


def test_t_not_uniform_names_the_step(tmp_path):
    sig = _signals()
    sig["t"][30:] += DT / 2
    p = tmp_path / "run.npz"
    np.savez(p, **sig)
    with pytest.raises(DataFileError) as info:
        load_run(p)
    _one_line(info, "not uniformly sampled", "step 29 -> 30")


def test_float32_t_column(tmp_path):
    sig = _signals(5000)  # t up to 0.1 s: float32 spacing there is 7e-9 s, 4e-4 of a step
    sig["t"] = sig["t"].astype(np.float32)
    p = tmp_path / "run.npz"
    np.savez(p, **sig)
    run = load_run(p)
    assert run.dt == pytest.approx(DT, rel=1e-9)  # the mean step: a single float32 step is only good to 4e-4
    assert load_run(p, dt=DT).dt == DT and load_run(p, dt=run.dt).dt == run.dt
    with pytest.raises(DataFileError, match="sample time"):
        load_run(p, dt=1.01 * DT)
    savemat(tmp_path / "run.mat", sig)
    assert load_run(tmp_path / "run.mat", dt=DT).dt == DT
    sig["t"] = (np.arange(5000) * DT + 3000.0).astype(np.float32)  # spacing 2.4e-4 s >> DT: unusable
    np.savez(p, **sig)
    with pytest.raises(DataFileError) as info:
        load_run(p)
    _one_line(info, "column 't' is stored too coarsely")


def test_t_written_with_few_digits(tmp_path):
    sig = _signals(2000)
    dt = 1 / 30e3  # 33.333 us: 6 decimals of t are not exact
    lines = ["t,r,y_mot"] + [f"{k * dt:.6f},{float(sig['r'][k])!r},{float(sig['y_mot'][k])!r}" for k in range(2000)]
    p = tmp_path / "run.csv"
    p.write_text("\n".join(lines) + "\n")
    assert load_run(p, dt=dt).dt == dt
    assert load_run(p).dt == pytest.approx(dt, rel=1e-5)  # the mean step: good to 1e-6 s / 1999
    with pytest.raises(DataFileError, match="sample time"):
        load_run(p, dt=dt * (1 + 1e-4))
    exact = ["t,r,y_mot"] + [f"{k * 2e-5:.5f},0,0" for k in range(50)]  # exact decimals: steps all equal
    p.write_text("\n".join(exact) + "\n")
    assert load_run(p, dt=DT).dt == DT


def _savemat(path, **arrays):
    savemat(path, arrays)


# ============================================================================ load_run: NPZ
def test_empty_npz(tmp_path):
    p = tmp_path / "run.npz"
    p.write_bytes(b"")
    with pytest.raises(DataFileError) as info:
        load_run(p, dt=DT)
    _one_line(info, str(p), "empty file (0 bytes)")


def test_npz_object_arrays_are_refused_without_unpickling(tmp_path):
    p = tmp_path / "run.npz"
    np.savez(p, r=np.array([1.0, "a"], dtype=object), y_mot=np.zeros(2))
    with pytest.raises(DataFileError) as info:
        load_run(p, dt=DT)
    _one_line(info, "column 'r' is an object array", "does not unpickle")
    np.savez(p, r=np.zeros(3), y_mot=np.zeros(3), note=np.array([{"a": 1}], dtype=object))
    run = load_run(p, dt=DT)  # under another name it is just ignored
    assert run.ignored == ("note",)


@pytest.mark.parametrize(
    "raw, part",
    [
        (b"hello, world", "not an NPZ archive"),
        (b"\x93NUMPY\x01\x00", "a single .npy array"),
        (b"PK\x03\x04" + b"\x00" * 40, "not a readable NPZ archive"),
    ],
)
def test_npz_that_is_not_an_archive(tmp_path, raw, part):
    p = tmp_path / "run.npz"
    p.write_bytes(raw)
    with pytest.raises(DataFileError) as info:
        load_run(p, dt=DT)
    _one_line(info, part)


def test_npz_truncated_member(tmp_path):
    buf = io.BytesIO()
    np.save(buf, np.zeros(100))
    with zipfile.ZipFile(tmp_path / "run.npz", "w") as zf:
        zf.writestr("r.npy", buf.getvalue()[:-8])
        zf.writestr("y_mot.npy", buf.getvalue())
    with pytest.raises(DataFileError) as info:
        load_run(tmp_path / "run.npz", dt=DT)
    _one_line(info, "array 'r' is truncated or corrupt")


@pytest.mark.parametrize("fmt", ["npz", "mat"])
def test_complex_columns(tmp_path, fmt):
    sig = _signals()
    p = tmp_path / f"run.{fmt}"
    save = np.savez if fmt == "npz" else _savemat
    save(p, **{**sig, "r": sig["r"] + 0j})
    np.testing.assert_array_equal(load_run(p, dt=DT)["r"], sig["r"])  # imaginary part exactly 0: fine
    bad = sig["r"] + 0j
    bad[7] += 1e-9j
    save(p, **{**sig, "r": bad})
    with pytest.raises(DataFileError) as info:
        load_run(p, dt=DT)
    _one_line(info, "column 'r' is complex", "sample 7")


@pytest.mark.parametrize("fmt", ["npz", "mat"])
def test_matrices_are_refused_naming_column_and_shape(tmp_path, fmt):
    sig = _signals(12)
    p = tmp_path / f"run.{fmt}"
    save = np.savez if fmt == "npz" else _savemat
    save(p, **{**sig, "y_mot": sig["y_mot"].reshape(3, 4)})
    with pytest.raises(DataFileError) as info:
        load_run(p, dt=DT)
    _one_line(info, "column 'y_mot' has shape (3, 4)", "expected a vector")
    save(p, **{**sig, "y_mot": sig["y_mot"].reshape(12, 1)})  # a column vector is a vector
    np.testing.assert_array_equal(load_run(p, dt=DT)["y_mot"], sig["y_mot"])


def test_integer_and_float16_columns_are_converted(tmp_path):
    p = tmp_path / "run.npz"
    np.savez(p, r=np.arange(5, dtype=np.int16), y_mot=np.ones(5, np.float16))
    run = load_run(p, dt=DT)
    assert run["r"].dtype == float and run["r"].tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
    np.savez(p, r=np.zeros(5, bool), y_mot=np.ones(5))
    with pytest.raises(DataFileError, match="column 'r' is a boolean array"):
        load_run(p, dt=DT)


# ============================================================================ load_run: MAT
def test_text_file_named_mat(tmp_path):
    p = tmp_path / "run.mat"
    for text in ("r,y_mot\n1,2\n", "x" * 200, "MATLAB 5.0 MAT-file" + " " * 200):
        p.write_text(text)
        with pytest.raises(DataFileError) as info:
            load_run(p, dt=DT)
        _one_line(info, str(p), "not a readable MAT file")
    p.write_bytes(b"")
    with pytest.raises(DataFileError, match="empty file"):
        load_run(p, dt=DT)


@pytest.mark.parametrize(
    "value, kind",
    [
        ({"a": 1.0, "b": 2.0}, "a struct (fields a, b)"),
        (np.array([1.0, "x"], dtype=object), "a cell array"),
        ("hello", "text"),
    ],
)
def test_mat_struct_cell_and_string(tmp_path, value, kind):
    p = tmp_path / "run.mat"
    savemat(p, {"r": value, "y_mot": np.zeros(5)})
    with pytest.raises(DataFileError) as info:
        load_run(p, dt=DT)
    _one_line(info, f"variable 'r' is {kind}", "expected a numeric vector")
    savemat(p, {"r": np.zeros(5), "y_mot": np.zeros(5), "info": value})
    assert load_run(p, dt=DT).ignored == ("info",)  # other names: kept out, listed
    savemat(p, {"run": {"r": np.zeros(5), "y_mot": np.zeros(5)}})
    with pytest.raises(DataFileError) as info:
        load_run(p, dt=DT)
    _one_line(info, "missing required column 'r'", "'run' (a struct (fields r, y_mot))")


# ============================================================================ load_run: any bytes
def _mutations(raw: bytes, rng: random.Random, n: int):
    yield b""
    for _ in range(n):
        b = bytearray(raw)
        op = rng.randrange(3)
        if op == 0:
            b = b[: rng.randrange(len(b))]
        else:
            for _ in range(rng.randrange(1, 8)):
                b[rng.randrange(len(b))] = rng.randrange(256)
        yield bytes(b)


@pytest.mark.parametrize("fmt", ["csv", "npz", "mat"])
def test_damaged_run_files_raise_only_data_file_errors(tmp_path, fmt):
    src = tmp_path / f"good.{fmt}"
    sig = _signals(20)
    if fmt == "csv":
        src.write_text(_csv(n=20))
    elif fmt == "npz":
        np.savez_compressed(src, **sig)
    else:
        savemat(src, sig, do_compression=True)
    raw = src.read_bytes()
    p = tmp_path / f"bad.{fmt}"
    rng = random.Random(1)
    for bad in _mutations(raw, rng, 150):
        p.write_bytes(bad)
        try:
            load_run(p, dt=DT)
        except DataFileError as exc:
            assert "\n" not in str(exc) and str(exc)
        except Exception as exc:  # noqa: BLE001 - what this test exists to catch
            pytest.fail(f"{type(exc).__name__} escaped for {bad[:40]!r}...: {exc}")


def test_bad_dt_argument():
    with pytest.raises(DDFFInputError, match="dt must be"):
        load_run("x.csv", dt="fast")


# ============================================================================ FA.json
@pytest.fixture(scope="module")
def fa_doc():
    model = ddff.ModalPlant().discretize(DT)
    r = ddff.CONDITIONS["C1"].design_ff(model).r
    d = ddff.design_additive_ff(r, 0.98 * r, model=model, controller=ddff.default_feedback(), window=(24, 124))
    return fa_document(d, r_prime=r, provenance={"data": "run0.csv", "config": "axis.toml"})


def _write(tmp_path, doc, name="fa.json"):
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return p


def _edit(doc, key, value):
    d = dict(doc)  # the readers never change the dict they are given
    if value is _DELETE:
        del d[key]
    else:
        d[key] = value
    return d


_DELETE = object()


def test_iteration_order_from_a_rho0_file(fa_doc):
    """FAFile.iteration_order: the design iterating from a file keeps its basis, N and dt; a
    richer N the safe design chose is taken up to max_order; anything else is refused."""
    fa = FAFile(fa_doc, source="fa0.json")  # fir, N = 7, dt = 20 us
    assert fa.iteration_order(basis="fir", order=7, dt=DT) == 7
    assert fa.iteration_order(basis="fir", order=5, dt=DT, max_order=9) == 7  # the file's richer N
    assert fa.iteration_order(basis="fir", order=7, dt=DT * (1 + 1e-12)) == 7  # same sample time
    with pytest.raises(DDFFInputError, match=r"fa0.json: designed with basis 'fir', N = 7; .* basis 'fir', N = 5"):
        fa.iteration_order(basis="fir", order=5, dt=DT, max_order=6)
    with pytest.raises(DDFFInputError, match="basis 'difference'"):
        fa.iteration_order(basis="difference", order=7, dt=DT)
    with pytest.raises(DDFFInputError, match=r"designed for sample time 2e-05 s, not 1e-05 s"):
        fa.iteration_order(basis="fir", order=7, dt=1e-5)


@pytest.mark.parametrize("value", [-2e-5, 0, 0.0, "2e-5", True, None, [2e-5], 1e999])
def test_fa_dt_s(tmp_path, fa_doc, value):
    with pytest.raises(FAFileError) as info:
        load_fa(_write(tmp_path, _edit(fa_doc, "dt_s", value)))
    _one_line(info, "fa.json", "field 'dt_s'")


def test_fa_nan_and_infinity_literals(tmp_path, fa_doc):
    text = json.dumps(fa_doc).replace('"dt_s": 2e-05', '"dt_s": NaN')
    with pytest.raises(FAFileError) as info:
        load_fa(_write(tmp_path, text))
    _one_line(info, "field 'dt_s'", "finite")
    text = json.dumps(fa_doc).replace('"stroke_rad": ', '"stroke_rad": -Infinity, "x": ', 1)
    with pytest.raises(FAFileError, match="field 'stroke_rad'"):
        load_fa(_write(tmp_path, text))


@pytest.mark.parametrize("key", ["rho", "fir_taps", "rho0"])
@pytest.mark.parametrize("bad", ["1.0", [1.0], True, None, {"a": 1}])
def test_fa_coefficient_entries(tmp_path, fa_doc, key, bad):
    values = list(fa_doc[key])
    values[2] = bad
    with pytest.raises(FAFileError) as info:
        load_fa(_write(tmp_path, _edit(fa_doc, key, values)))
    _one_line(info, f"field '{key}[2]'", "expected a finite number")


def test_fa_taps_must_match_rho(tmp_path, fa_doc):
    taps = list(fa_doc["fir_taps"])
    taps[3] *= 1.001
    with pytest.raises(FAFileError) as info:
        load_fa(_write(tmp_path, _edit(fa_doc, "fir_taps", taps)))
    _one_line(info, "field 'fir_taps[3]'", "does not match 'rho'")


@pytest.mark.parametrize("rel", [-1e-15, 1e-15])
def test_fa_taps_at_the_match_tolerance_to_round_off(tmp_path, fa_doc, rel):
    """fir_taps must be rho's FIR form to 1e-9 of it: a tap exactly 1e-9 off matches, on
    both sides of it to round-off; 1e-12 beyond, it does not."""
    assert fa_doc["basis"] == "fir"
    for size, ok in ((1.0 + rel, True), (1.0 + 1e-3, False)):
        taps = list(fa_doc["fir_taps"])
        taps[3] = fa_doc["rho"][3] * (1.0 + 1e-9 * size)
        path = _write(tmp_path, _edit(fa_doc, "fir_taps", taps))
        if ok:
            load_fa(path)
        else:
            with pytest.raises(FAFileError, match=r"field 'fir_taps\[3\]'"):
                load_fa(path)


@pytest.mark.parametrize(
    "key",
    [
        "condition_number",
        "condition_number_normal",
        "measured_rms_rad",
        "predicted_rms_rad",
        "stroke_rad",
        "peak_u_aff_v",
        "r_prime_peak_rad",
        "predicted_settling_s",
        "cost_rad2",
    ],
)
@pytest.mark.parametrize("bad", ["0.1", [0.1], False, {}])
def test_fa_number_fields(tmp_path, fa_doc, key, bad):
    with pytest.raises(FAFileError) as info:
        load_fa(_write(tmp_path, _edit(fa_doc, key, bad)))
    _one_line(info, f"field {key!r}", "expected a finite number")


def test_fa_nulls_only_where_save_fa_writes_them(tmp_path, fa_doc):
    for key in ("predicted_settling_s", "peak_u_aff_v", "r_prime_peak_rad"):
        assert load_fa(_write(tmp_path, _edit(fa_doc, key, None))).doc[key] is None
    for key in ("condition_number", "measured_rms_rad", "stroke_rad"):
        with pytest.raises(FAFileError, match=f"field '{key}': expected a finite number.*, got null"):
            load_fa(_write(tmp_path, _edit(fa_doc, key, None)))
    with pytest.raises(FAFileError, match="field 'measured_rms_rad': expected a finite number >= 0"):
        load_fa(_write(tmp_path, _edit(fa_doc, "measured_rms_rad", -1.0)))


@pytest.mark.parametrize("value", [-1, True, 7.0, "7", None])
def test_fa_order(tmp_path, fa_doc, value):
    with pytest.raises(FAFileError) as info:
        load_fa(_write(tmp_path, _edit(fa_doc, "order", value)))
    _one_line(info, "field 'order'", "expected an integer >= 0")


@pytest.mark.parametrize(
    "value, part",
    [
        ([24], "field 'window'"),
        ([124, 24], "M_st <= M_ed"),
        ([24.0, 124], "field 'window[0]'"),
        ([24, True], "field 'window[1]'"),
        ([-1, 124], "field 'window[0]'"),
        ("24:124", "field 'window'"),
    ],
)
def test_fa_window(tmp_path, fa_doc, value, part):
    with pytest.raises(FAFileError) as info:
        load_fa(_write(tmp_path, _edit(fa_doc, "window", value)))
    _one_line(info, part)


@pytest.mark.parametrize(
    "value, part",
    [
        (None, "expected a list of numbers"),
        ([0.0] * 3, "expected 125 numbers"),
        ([0.0] * 124 + ["x"], "field 'predicted_error_rad[124]'"),
    ],
)
def test_fa_predicted_error(tmp_path, fa_doc, value, part):
    with pytest.raises(FAFileError) as info:
        load_fa(_write(tmp_path, _edit(fa_doc, "predicted_error_rad", value)))
    _one_line(info, part)


@pytest.mark.parametrize(
    "value, part",
    [
        ("run0.csv", "field 'provenance'"),
        ({"data": 3}, "field 'provenance.data'"),
        ({"data": None}, "expected a string"),
    ],
)
def test_fa_provenance(tmp_path, fa_doc, value, part):
    with pytest.raises(FAFileError) as info:
        load_fa(_write(tmp_path, _edit(fa_doc, "provenance", value)))
    _one_line(info, part)


@pytest.mark.parametrize(
    "raw, part",
    [
        (b"\xff\xfe{}", "UTF-16"),
        (b'{"format": "ddff-fa/1", "x": "\xe9"}', "not UTF-8 text"),
        (b"[1, 2]", "expected a JSON object"),
        (b'"ddff-fa/1"', "expected a JSON object"),
        (b"{", "not valid JSON (line 1, column 2"),
        (b"[" * 100000 + b"]" * 100000, "nested too deeply"),
        (b'{"format": "ddff-fa/1", "dt_s": ' + b"9" * 5000 + b"}", "not valid JSON"),
        (b'{"format": "ddff-fa/2"}', "field 'format': expected 'ddff-fa/1'"),
    ],
)
def test_fa_not_an_fa_file(tmp_path, raw, part):
    p = tmp_path / "fa.json"
    p.write_bytes(raw)
    with pytest.raises(FAFileError) as info:
        load_fa(p)
    _one_line(info, str(p), part)


def test_fa_directory(tmp_path):
    with pytest.raises(FAFileError) as info:
        load_fa(tmp_path)
    _one_line(info, "is a directory")


def test_hand_built_fafile_is_validated(fa_doc):
    with pytest.raises(FAFileError) as info:
        FAFile(_edit(fa_doc, "dt_s", -1.0))
    _one_line(info, "FA file <memory>", "field 'dt_s'")
    with pytest.raises(FAFileError, match="field 'provenance'"):
        FAFile(_edit(fa_doc, "provenance", ["x"]))
    with pytest.raises(FAFileError, match="required field 'rho' is missing"):
        FAFile(_edit(fa_doc, "rho", _DELETE))


def test_no_numpy_scalars_in_the_doc(fa_doc):
    d = copy.deepcopy(fa_doc)
    d.update(order=np.int64(7), dt_s=np.float32(2e-5), stroke_rad=np.float64(1e-3), rho=np.array(d["rho"]))
    fa = FAFile(d)
    for key in ("order", "dt_s", "stroke_rad"):
        assert type(fa.doc[key]) in (int, float), key
    assert all(type(v) is float for v in fa.doc["rho"])
    assert json.loads(fa_to_json(fa))["rho"] == fa_doc["rho"]


def test_fa_exports_round_trip_bit_exactly(tmp_path, fa_doc):
    fa = load_fa(_write(tmp_path, fa_doc))
    rows = list(csv.reader(line for line in fa_to_csv(fa).splitlines() if not line.startswith("#")))
    assert rows[0] == ["k", "fir_tap_v_per_rad", "rho"]
    assert [float(r[1]) for r in rows[1:]] == fa_doc["fir_taps"]
    assert [float(r[2]) for r in rows[1:]] == fa_doc["rho"]
    assert "np." not in fa_to_csv(FAFile(fa_doc)) and "np." not in fa_to_c_header(FAFile(fa_doc))
    again = json.loads(fa_to_json(fa))
    assert again == fa_doc
    header = fa_to_c_header(fa)
    f64 = re.search(r"ddff_fa_taps_f64\[DDFF_FA_NTAPS\] DDFF_FA_UNUSED = \{(.*)\};", header).group(1)
    assert [float(v) for v in f64.split(", ")] == fa_doc["fir_taps"]
    f32 = re.search(r"ddff_fa_taps_f32\[DDFF_FA_NTAPS\] DDFF_FA_UNUSED = \{(.*)\};", header).group(1)
    assert [np.float32(v.rstrip("f")) for v in f32.split(", ")] == list(np.float32(fa_doc["fir_taps"]))
    ts = re.search(r"#define DDFF_FA_TS_S (\S+)", header).group(1)
    assert float(ts) == fa_doc["dt_s"]
    assert "nan" not in header.lower() and "inf" not in header.lower().replace("info", "")


def test_c_header_with_missing_optional_fields(fa_doc):
    required = {k: fa_doc[k] for k in ("dt_s", "basis", "order", "rho", "fir_taps")}
    header = fa_to_c_header(FAFile(required))
    assert (
        "condition number ?" in header and "window ?..?" in header and "Predicted window RMS ? (measured ?)" in header
    )
    assert "nan" not in header


def test_c_header_prefix_and_comment_injection(fa_doc):
    for bad in ("2FA", "my-fa", "FA X", "", "fä", None):
        with pytest.raises(DDFFInputError, match="prefix must be a C identifier"):
            fa_to_c_header(FAFile(fa_doc), prefix=bad)
    header = fa_to_c_header(FAFile(fa_doc), prefix="AXIS_X")
    assert "#define AXIS_X_NTAPS 8" in header and "axis_x_taps_f64[AXIS_X_NTAPS] AXIS_X_UNUSED" in header
    evil = _edit(fa_doc, "provenance", {"data": "x */ int evil; /* y\n#define", "config": "a??/"})
    header = fa_to_c_header(FAFile(evil))
    comment = header[: header.index("*/")]
    assert "int evil" in comment and "\n#define\n" not in header and "??/" not in header


def test_c_header_refuses_taps_beyond_float(fa_doc):
    d = _edit(fa_doc, "rho", [0.0] * 7 + [1e39])
    d["fir_taps"] = d["rho"]
    with pytest.raises(FAFileError, match=r"fir_taps\[7\].*beyond the range of a C float"):
        fa_to_c_header(FAFile(d))


def test_exports_revalidate_an_edited_doc(fa_doc):
    fa = FAFile(fa_doc)
    fa.doc["dt_s"] = -1.0  # doc is a plain dict: the export checks it again
    for export in (fa_to_c_header, fa_to_csv, fa_to_json):
        with pytest.raises(FAFileError, match="field 'dt_s'"):
            export(fa)
    with pytest.raises(DDFFInputError, match="fa_file must be an FAFile"):
        fa_to_csv({"rho": [1.0]})


_ODD_VALUES = [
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
    7,
    [0.0] * 8,
    [24, 124],
    "*/",
]


def test_fa_any_field_any_value_raises_only_fa_file_errors(tmp_path, fa_doc):
    for key in sorted(fa_doc):
        for value in _ODD_VALUES:
            p = _write(tmp_path, _edit(fa_doc, key, value))
            try:
                fa = load_fa(p)
                fa_to_c_header(fa), fa_to_csv(fa), fa_to_json(fa), fa.tf(), fa.basis
            except FAFileError as exc:
                assert "\n" not in str(exc) and "fa.json" in str(exc)
            except Exception as exc:  # noqa: BLE001 - what this test exists to catch
                pytest.fail(f"{key} = {value!r}: {type(exc).__name__} escaped: {exc}")


def test_fa_damaged_bytes_raise_only_fa_file_errors(tmp_path, fa_doc):
    raw = json.dumps(fa_doc, indent=2).encode()
    p = tmp_path / "fa.json"
    rng = random.Random(2)
    for bad in _mutations(raw, rng, 150):
        p.write_bytes(bad)
        try:
            fa = load_fa(p)
            fa_to_c_header(fa), fa_to_csv(fa), fa_to_json(fa)
        except FAFileError as exc:
            assert "\n" not in str(exc)
        except Exception as exc:  # noqa: BLE001 - what this test exists to catch
            pytest.fail(f"{type(exc).__name__} escaped: {exc}")


# ============================================================================ config
def _cfg(tmp_path, text, name="axis.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_config_not_utf8_and_directory(tmp_path):
    p = tmp_path / "axis.toml"
    p.write_bytes(TEMPLATE.replace('name = "galvo"', 'name = "g\u00e4lvo"').encode("latin-1"))
    with pytest.raises(ConfigError) as info:
        load_config(p)
    _one_line(info, str(p), "not UTF-8 text", "line 5")
    with pytest.raises(ConfigError) as info:
        load_config(tmp_path)
    _one_line(info, str(tmp_path), "is a directory")
    p.write_bytes(b"\xef\xbb\xbf" + TEMPLATE.encode())
    assert load_config(p).dt == DT  # a byte-order mark is dropped


@pytest.mark.parametrize(
    "edit, parts",
    [
        (("dt_s = 20e-6", "dt_s = 1" + "0" * 400), ["axis.dt_s", "double range", "integer of about 401 digits"]),
        (("dt_s = 20e-6", "dt_s = 1e400"), ["axis.dt_s", "must be finite"]),
        (("kp = ", "kp = 1" + "0" * 320 + " #"), ["feedback.pid.kp", "double range"]),
        (("thiran_order = 1", "thiran_order = 0"), ["plant.discretization.thiran_order", "1..64", "got 0"]),
        (("pade_order = 2", "pade_order = -3"), ["plant.discretization.pade_order", "got -3"]),
        (("thiran_order = 1", "thiran_order = 5"), ["plant.discretization.thiran_order", "Thiran"]),
        (
            ("settling_samples = 24", "settling_samples = 1" + "0" * 30),
            ["conditions.C1.settling_samples", "reasonable size"],
        ),
        (("seed = 0", "seed = -1"), ["twin.seed", ">= 0"]),
    ],
)
def test_config_values_name_file_and_key(tmp_path, edit, parts):
    p = _cfg(tmp_path, TEMPLATE.replace(*edit, 1))
    with pytest.raises(ConfigError) as info:
        load_config(p)
    _one_line(info, str(p), *parts)


def test_config_frequencies_above_nyquist_are_refused_at_parse_time(tmp_path):
    slow = TEMPLATE.replace("dt_s = 20e-6", "dt_s = 100e-6")  # Nyquist 5 kHz: the 6.05 kHz mode is above
    with pytest.raises(ConfigError) as info:
        load_config(_cfg(tmp_path, slow))
    _one_line(info, "plant.modes[1].freq_hz", "Nyquist frequency 5000 Hz", 'prewarp = "modes"', '"zoh"')
    folded = slow.replace('prewarp = "modes"', 'prewarp = "none"')  # plain Tustin would move it: refused too
    with pytest.raises(ConfigError) as info:
        load_config(_cfg(tmp_path, folded))
    _one_line(info, "plant.modes[1].freq_hz", "Nyquist frequency 5000 Hz")
    ok = slow.replace('prewarp = "modes"', "").replace('# method = "tustin"', 'method = "zoh"')  # aliases: allowed
    assert 'method = "zoh"' in ok
    with pytest.raises(ConfigError) as info:  # but the notches are prewarped at their centres
        load_config(_cfg(tmp_path, ok))
    _one_line(info, "feedback.notches[", ".freq_hz", "a notch is prewarped at its centre")
    text = TEMPLATE.replace('prewarp = "modes"', "prewarp = 30000.0")
    with pytest.raises(ConfigError, match="plant.discretization.prewarp: 30000.0 Hz is not below"):
        load_config(_cfg(tmp_path, text))
    text = TEMPLATE.replace("prewarp_hz = 1000.0", "prewarp_hz = 25000.0")
    with pytest.raises(ConfigError, match="feedback.prewarp_hz: 25000.0 Hz is not below"):
        load_config(_cfg(tmp_path, text))
    with pytest.raises(ConfigError, match="feedback.prewarp_hz: must be > 0"):
        parse_config(tomllib.loads(TEMPLATE.replace("prewarp_hz = 1000.0", "prewarp_hz = -5.0")))


def test_config_parse_errors(tmp_path):
    for text, part in (
        ("a = " + "[" * 5000 + "]" * 5000, "nested too deeply"),
        ("a = " + "9" * 5000, "not valid TOML"),
        ("[axis\n", "not valid TOML"),
        ("x\x00 = 1", "NUL byte"),
    ):
        p = _cfg(tmp_path, text)
        with pytest.raises(ConfigError) as info:
            load_config(p)
        _one_line(info, str(p), part)
    with pytest.raises(ConfigError, match="<string>: axis.speed: unknown key"):
        parse_config(tomllib.loads(TEMPLATE.replace("dt_s = 20e-6", "dt_s = 20e-6\nspeed = 3")))


# ============================================================================ FRF files
_FRF = "# ddff-frf: 1\n# dt_s: 2e-05\nfreq_hz,re,im\n100,1.0,-0.5\n200,0.5,-0.25\n"


def test_frf_not_utf8_directory_and_bom(tmp_path):
    p = tmp_path / "frf.csv"
    p.write_bytes(_FRF.replace("# dt_s", "# method: \u00b5\n# dt_s").encode("latin-1"))
    with pytest.raises(FRFFileError) as info:
        read_frf(p)
    _one_line(info, str(p), "not UTF-8 text", "line 2")
    with pytest.raises(FRFFileError) as info:
        read_frf(tmp_path)
    _one_line(info, "is a directory")
    p.write_bytes(b"\xef\xbb\xbf" + _FRF.replace("# ddff-frf: 1\n# dt_s: 2e-05\n", "").encode())
    assert read_frf(p).freq_hz.tolist() == [100.0, 200.0]
    assert parse_frf("\ufeff" + _FRF).dt_s == DT


@pytest.mark.parametrize(
    "edit, parts",
    [
        (("1.0,-0.5", "x,-0.5"), ["line 4", "expected numbers", "'x' in column 're'"]),
        (("1.0,-0.5", "nan,-0.5"), ["line 4", "column 're'", "finite", "'nan'"]),
        (("-0.25", "1e400"), ["line 5", "column 'im'", "beyond the double range"]),
        (("100,", "inf,"), ["line 4", "column 'freq_hz'"]),
        (("200,", "50,"), ["line 5", "strictly increasing", "after 100.0 (line 4)"]),
        (("# dt_s: 2e-05", "# dt_s: fast"), ["line 2", "metadata 'dt_s'", "'fast'"]),
        (("# dt_s: 2e-05", "# dt_s: 1e400"), ["line 2", "metadata 'dt_s'"]),
        (("# dt_s: 2e-05", "# n_averages: 2.5"), ["line 2", "metadata 'n_averages'", "integer >= 1"]),
    ],
)
def test_frf_bad_values_name_file_and_line(tmp_path, edit, parts):
    p = tmp_path / "frf.csv"
    p.write_text(_FRF.replace(*edit, 1))
    with pytest.raises(FRFFileError) as info:
        read_frf(p)
    _one_line(info, str(p), *parts)


def test_frf_huge_magnitude(tmp_path):
    with pytest.raises(FRFFileError) as info:
        parse_frf("freq_hz,mag_db,phase_deg\n1,7000,0\n2,0,0\n", source="m.csv")
    _one_line(info, "m.csv, line 2", "mag_db 7000.0 dB")


def test_frf_damaged_bytes_raise_only_frf_file_errors(tmp_path):
    raw = _FRF.encode() * 1
    p = tmp_path / "frf.csv"
    rng = random.Random(3)
    for bad in _mutations(raw, rng, 200):
        p.write_bytes(bad)
        try:
            read_frf(p)
        except FRFFileError as exc:
            assert "\n" not in str(exc)
        except Exception as exc:  # noqa: BLE001 - what this test exists to catch
            pytest.fail(f"{type(exc).__name__} escaped for {bad!r}: {exc}")


def test_csv_t_of_float32_values_printed_in_full(tmp_path):
    """A t column of float32 values printed with %.9g (how C printf round-trips a float) is
    judged at float32 resolution, as the same column stored as float32 in an NPZ is (it was
    refused as not uniformly sampled); a float64 column with one wrong step still is."""
    from ddff.data import load_run
    from ddff.errors import DataFileError

    n = 400
    r = np.concatenate([np.zeros(20), np.linspace(0, 1e-3, 50), np.full(n - 70, 1e-3)])
    t32 = (np.arange(n) * np.float32(20e-6)).astype(np.float32)
    lines = ["t,r,y_mot"] + [f"{float(t32[i]):.9g},{float(r[i])!r},{float(0.99 * r[i])!r}" for i in range(n)]
    (tmp_path / "f32.csv").write_text("\n".join(lines) + "\n")
    run = load_run(tmp_path / "f32.csv")
    assert run.dt == pytest.approx(20e-6, rel=1e-6)
    t = np.arange(n) * 20e-6
    t[200] += 1e-7
    lines = ["t,r,y_mot"] + [f"{float(t[i])!r},{float(r[i])!r},{float(0.99 * r[i])!r}" for i in range(n)]
    (tmp_path / "bad.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(DataFileError, match="not uniformly sampled"):
        load_run(tmp_path / "bad.csv")


def test_fa_file_check_dt_and_tf_at_a_stroke(fa_doc):
    """FAFile.check_dt refuses another sample time (1e-9 relative); tf(stroke) of a fixed F_a
    is its one filter whatever the stroke."""
    fa = FAFile(fa_doc, source="fa0.json")
    fa.check_dt(DT * (1 + 1e-12))
    with pytest.raises(DDFFInputError, match=r"fa0.json: designed for sample time 2e-05 s, not 5e-05 s"):
        fa.check_dt(5e-5)
    a, b = fa.tf(), fa.tf(3e-3)
    assert np.array_equal(a.num, b.num) and np.array_equal(a.den, b.den)
    assert np.array_equal(a.num, fa.basis.tf(fa.rho, DT).num)
