"""``ddff.runs``: several runs grouped by move, averaged, matched to a condition, checked.

Independent checks on constructed runs: the mean is numpy's, the groups are those the
runs were built from, a condition's own deadbeat reference finds it, and every
mismatch is refused naming the runs as labelled.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import math

import numpy as np
import pytest

from ddff.config import TEMPLATE, parse_config
from ddff.data import MeasuredRun, save_run
from ddff.errors import DataFileError, DDFFInputError
from ddff.runs import (
    CONDITION_RTOL,
    NOISE_FACTOR,
    SAME_MOVE_RTOL,
    check_run_structure,
    condition_of,
    design_provenance,
    group_moves,
    mean_run,
    same_move,
)

try:
    import tomllib
except ImportError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

TS = 20e-6
N = 400


def _move(stroke: float, n: int = N) -> np.ndarray:
    """A smooth point-to-point reference (raised cosine) of ``stroke`` over ``n`` samples."""
    k = np.arange(n)
    return stroke * 0.5 * (1.0 - np.cos(np.pi * np.minimum(k / (n // 2), 1.0)))


def _run(r: np.ndarray, noise: float = 0.0, seed: int = 0, offset: float = 0.0, **extra: np.ndarray) -> MeasuredRun:
    y = r + offset + noise * np.random.default_rng(seed).standard_normal(r.size)
    return MeasuredRun({"r": r.copy(), "y_mot": y, **extra}, TS, source=f"run{seed}")


@pytest.fixture(scope="module")
def cfg():
    return parse_config(tomllib.loads(TEMPLATE), "the paper's axis")


# ----------------------------------------------------------------------------- same_move, group_moves
def test_same_move_is_same_length_and_same_r_to_the_tolerance():
    r = _move(1e-3)
    a = _run(r)
    assert same_move(a, _run(r * (1.0 + 0.1 * SAME_MOVE_RTOL), seed=1))  # 1e-10 relative: the same move
    assert not same_move(a, _run(r * (1.0 + 10 * SAME_MOVE_RTOL), seed=1))  # 1e-8 relative: another
    assert not same_move(a, _run(_move(1e-3, N + 1)))  # another length
    assert same_move(a, _run(r * (1.0 + 1e-6)), rtol=1e-5)
    zero = _run(np.zeros(N))  # a reference zero throughout: absolute tolerance rtol
    assert same_move(zero, _run(np.full(N, 0.5 * SAME_MOVE_RTOL)))
    assert not same_move(zero, _run(np.full(N, 2.0 * SAME_MOVE_RTOL)))


def test_group_moves_groups_constructed_runs_in_order():
    a, b, c = _move(1e-3), _move(2e-3), _move(1e-3, N // 2)
    runs = [_run(a, seed=0), _run(b, seed=1), _run(a, 1e-7, seed=2), _run(c, seed=3), _run(b, seed=4)]
    assert group_moves(runs) == [[0, 2], [1, 4], [3]]
    assert group_moves(runs[:1]) == [[0]]
    assert group_moves([]) == []
    groups = group_moves(runs)
    assert sorted(k for g in groups for k in g) == list(range(len(runs)))  # each run once


def test_group_moves_and_same_move_refuse_what_is_not_a_run():
    with pytest.raises(DDFFInputError, match=r"runs\[1\] must be a MeasuredRun, got dict"):
        group_moves([_run(_move(1e-3)), {"r": _move(1e-3)}])
    with pytest.raises(DDFFInputError, match="runs must be a list of MeasuredRun"):
        group_moves(_run(_move(1e-3)))
    with pytest.raises(DDFFInputError, match="b must be a MeasuredRun"):
        same_move(_run(_move(1e-3)), _move(1e-3))
    with pytest.raises(DDFFInputError, match="rtol must be"):
        same_move(_run(_move(1e-3)), _run(_move(1e-3)), rtol=0.0)


# ----------------------------------------------------------------------------- mean_run
def test_mean_run_is_numpys_mean_of_the_common_columns():
    r = _move(1e-3)
    u = [np.sin(np.arange(N) * 0.01 * (k + 1)) for k in range(3)]
    runs = [
        _run(r, 1e-7, seed=0, u=u[0], y_mir=r * 0.9),
        _run(r, 1e-7, seed=1, u=u[1]),
        _run(r, 1e-7, seed=2, u=u[2], y_mir=r * 1.1),
    ]
    m = mean_run(runs)
    assert set(m.signals) == {"r", "y_mot", "u"}  # y_mir is not in every run
    expected = np.mean(np.stack([x["y_mot"] for x in runs]), axis=0)
    np.testing.assert_allclose(m["y_mot"], expected, rtol=0.0, atol=1e-18)
    np.testing.assert_allclose(m["u"], (u[0] + u[1] + u[2]) / 3.0, rtol=0.0, atol=1e-15)
    np.testing.assert_allclose(m["r"], r, rtol=0.0, atol=1e-18)
    # averaging lowers the noise: the mean's deviation from r is about 1e-7 / sqrt(3). The RMS
    # of 400 samples has a relative sigma of 1/sqrt(2 * 400) = 3.5 %: 0.15 is 4.2 sigma
    # (measured -2.8 %, seeds 0-2)
    rms = float(np.sqrt(np.mean((m["y_mot"] - r) ** 2)))
    assert rms == pytest.approx(1e-7 / math.sqrt(3.0), rel=0.15)
    assert m.dt == TS and m.source == "mean of 3 runs" and m.ignored == ()


def test_mean_run_of_one_run_is_that_run():
    run = _run(_move(1e-3), 1e-7)
    assert mean_run([run]) is run
    assert mean_run((run,), labels=["--data a.csv"]) is run


def test_mean_run_keeps_the_first_runs_meta():
    r = _move(1e-3)
    a = MeasuredRun({"r": r, "y_mot": r.copy()}, TS, meta={"fa": "none"})
    b = MeasuredRun({"r": r, "y_mot": r.copy()}, TS, meta={"fa": "other"})
    m = mean_run([a, b])
    assert m.meta == {"fa": "none"} and m.meta is not a.meta


def test_mean_run_accepts_noise_and_refuses_another_fa():
    r, s = _move(1e-3), 1e-7
    a, b = _run(r, s, seed=0), _run(r, s, seed=1)
    mean_run([a, b])  # two noise seeds: their difference is sqrt(2) s RMS
    # another F_a: the motion differs by 10 s (twice the 5 s the check allows)
    c = _run(r, s, seed=2, offset=2.0 * NOISE_FACTOR * s)
    with pytest.raises(DDFFInputError) as info:
        mean_run([a, c], labels=["--data a.csv", "--data c.csv"])
    text = str(info.value)
    assert text.startswith("--data c.csv: its y_mot differs from --data a.csv's by ")
    assert "runs averaged must be made with the same F_a" in text
    diff = float(text.split(" by ")[1].split(" RMS")[0])
    # measured 4.9e-5 relative (seeds 0, 2). Over 400 samples the RMS of 10 s + noise of
    # sqrt(2) s has a relative sigma of 0.7 %, and the message rounds to 3 digits (<= 0.5 %):
    # 0.04 is 5 sigma plus the rounding
    assert diff == pytest.approx(math.sqrt((2.0 * NOISE_FACTOR * s) ** 2 + 2.0 * s**2), rel=0.04)


def test_mean_run_refuses_mismatched_runs():
    r = _move(1e-3)
    a = _run(r)
    with pytest.raises(DDFFInputError, match=r"^b\.csv: not the move of a\.csv \(another r or length\)"):
        mean_run([a, _run(2 * r)], labels=["a.csv", "b.csv"])
    with pytest.raises(DDFFInputError, match=r"^run1: not the move of run0"):  # default labels: the sources
        mean_run([a, _run(_move(1e-3, N - 1), seed=1)])
    other_dt = MeasuredRun({"r": r.copy(), "y_mot": r.copy()}, 2 * TS, source="slow")
    with pytest.raises(DDFFInputError, match=r"^slow: sample time 4e-05 s differs from run0's 2e-05 s"):
        mean_run([a, other_dt])
    with pytest.raises(DDFFInputError, match="at least one MeasuredRun"):
        mean_run([])
    with pytest.raises(DDFFInputError, match="labels must name each of the 2 runs, got 1"):
        mean_run([a, _run(r)], labels=["a.csv"])
    with pytest.raises(DDFFInputError, match="labels must be a list of str"):
        mean_run([a, _run(r)], labels="a.csv")
    with pytest.raises(DDFFInputError, match=r"runs\[0\] must be a MeasuredRun"):
        mean_run([r])


# ----------------------------------------------------------------------------- condition_of
def test_condition_of_finds_the_condition_whose_reference_is_r(cfg):
    model = cfg.model()
    for name, cond in cfg.conditions.items():
        ff = cond.design_ff(model, horizon=cond.n_samples + 200)
        run = MeasuredRun({"r": ff.r, "y_mot": ff.r.copy()}, cfg.dt)
        assert condition_of(run, cfg, model=model).name == name
        assert condition_of(run, cfg).name == name  # the model from the config
        # r through a file: 1e-9 relative is still this condition (CONDITION_RTOL is 1e-6)
        noisy = MeasuredRun({"r": ff.r * (1.0 + 1e-3 * CONDITION_RTOL), "y_mot": ff.r.copy()}, cfg.dt)
        assert condition_of(noisy, cfg, model=model).name == name


def test_condition_of_refuses_a_move_of_no_condition(cfg):
    model = cfg.model()
    cond = cfg.condition("C2")
    r = cond.design_ff(model, horizon=cond.n_samples + 200).r
    odd = MeasuredRun({"r": 1.3 * r, "y_mot": 1.3 * r}, cfg.dt, source="odd.csv")
    with pytest.raises(DDFFInputError, match=r"^odd\.csv: its r is the move of none of the config's conditions "):
        condition_of(odd, cfg, model=model)
    with pytest.raises(DDFFInputError, match=r"^--data x: its r is the move of none .* \(C1, C2, C3\)"):
        condition_of(odd, cfg, model=model, label="--data x")
    slightly = MeasuredRun({"r": r * (1.0 + 100 * CONDITION_RTOL), "y_mot": r.copy()}, cfg.dt)
    with pytest.raises(DDFFInputError, match="none of the config's conditions"):
        condition_of(slightly, cfg, model=model)
    assert condition_of(slightly, cfg, model=model, rtol=1e-3).name == "C2"
    with pytest.raises(DDFFInputError, match="run must be a MeasuredRun"):
        condition_of(r, cfg)


# ----------------------------------------------------------------------------- check_run_structure
def test_check_run_structure_returns_fas_input(cfg):
    model = cfg.model()
    cond = cfg.condition("C1")
    ff = cond.design_ff(model, horizon=cond.n_samples + 200)
    y = ff.r.copy()
    logged = MeasuredRun({"r": ff.r, "y_mot": y, "u_mff": ff.u_mff, "r_prime": ff.r_prime}, cfg.dt)
    assert check_run_structure(logged, cfg, model=model) is logged["r_prime"]
    # only u_mff logged: F_a's input is P~' u_mff, the deadbeat design's own r'
    only_u = MeasuredRun({"r": ff.r, "y_mot": y, "u_mff": ff.u_mff}, cfg.dt)
    got = check_run_structure(only_u, cfg)
    # (to filtering round-off: the recursion over ~300 samples of a lightly damped model, 3e-10 seen)
    np.testing.assert_allclose(got, ff.r_prime, rtol=0.0, atol=1e-8 * float(np.max(np.abs(ff.r_prime))))
    # nothing logged: nothing to check, no F_a input
    assert check_run_structure(MeasuredRun({"r": ff.r, "y_mot": y}, cfg.dt), cfg, model=model) is None


def test_check_run_structure_refuses_a_signal_of_another_structure(cfg):
    model = cfg.model()
    cond = cfg.condition("C1")
    ff = cond.design_ff(model, horizon=cond.n_samples + 200)
    wrong = MeasuredRun({"r": ff.r, "y_mot": ff.r.copy(), "r_prime": ff.r.copy()}, cfg.dt, source="w.csv")
    with pytest.raises(DDFFInputError) as info:
        check_run_structure(wrong, cfg, model=model)
    text = str(info.value)
    assert text.startswith("w.csv: r_prime does not follow the declared structure")  # the paper's column name
    assert "the design assumes r = P~ u_mff" in text
    bad_u = MeasuredRun({"r": ff.r, "y_mot": ff.r.copy(), "u_mff": 2.0 * ff.u_mff}, cfg.dt)
    with pytest.raises(DDFFInputError, match=r"^--data b\.csv: u_mff does not follow"):
        check_run_structure(bad_u, cfg, model=model, label="--data b.csv")


# ----------------------------------------------------------------------------- design_provenance
def test_design_provenance_hashes_the_files(tmp_path):
    r = _move(1e-3, 20)
    paths = [save_run(tmp_path / f"{k}.csv", {"r": r, "y_mot": r + k * 1e-6}, dt=TS) for k in range(2)]
    when = dt.datetime(2024, 5, 6, 7, 8, 9, tzinfo=dt.timezone.utc)
    names = [str(x) for x in paths]
    p = design_provenance("0.csv + 1.csv", names, config="axis.toml", command="ddff design", created=when)
    assert list(p) == ["data", "data_sha256", "config", "created_utc", "command"]
    assert p["data_sha256"].split() == [hashlib.sha256(x.read_bytes()).hexdigest() for x in paths]
    assert p["data"] == "0.csv + 1.csv" and p["config"] == "axis.toml" and p["command"] == "ddff design"
    assert p["created_utc"] == "2024-05-06T07:08:09Z"
    later = dt.datetime(2024, 5, 6, 9, 8, 9, tzinfo=dt.timezone(dt.timedelta(hours=2)))  # the same instant
    assert design_provenance("d", paths, config="c", command="x", created=later)["created_utc"] == p["created_utc"]
    now = design_provenance("d", paths, config="c", command="x")["created_utc"]
    assert now.endswith("Z") and len(now) == len("2024-05-06T07:08:09Z")
    with pytest.raises(DataFileError, match="missing.csv: not found"):
        design_provenance("d", [tmp_path / "missing.csv"], config="c", command="x")


@pytest.mark.parametrize("rel", [-1e-15, 1e-15])
def test_same_move_at_its_tolerance_to_round_off(rel):
    """A reference differing by exactly SAME_MOVE_RTOL of its peak is the same move on both
    sides of it to round-off (the difference of 1 mrad positions is good to their last
    bits, 1e-18 rad); 1e-15 rad beyond it is another. The same for condition_of's limit."""
    r = _move(1e-3)
    a = _run(r)
    step = SAME_MOVE_RTOL * 1e-3
    assert same_move(a, _run(r + step * (1.0 + rel) * (np.arange(N) == 200)))
    assert not same_move(a, _run(r + step * (1.0 + 1e-3) * (np.arange(N) == 200)))
    assert group_moves([a, _run(r + step * (1.0 + rel) * (np.arange(N) == 200))]) == [[0, 1]]


@pytest.mark.parametrize("rel", [-1e-15, 1e-15])
def test_mean_run_at_the_noise_limit_to_round_off(rel):
    """Runs whose y_mot differ by exactly the accepted limit (NOISE_FACTOR sqrt(2) times the
    noise estimate, here the move's own second differences, plus SAME_MOVE_RTOL of the
    stroke) are averaged, on both sides of it to round-off; 1e-3 of it beyond, refused."""
    from ddff.constrained import estimate_noise_rms

    r = _move(1e-3)
    limit = NOISE_FACTOR * math.sqrt(2.0) * estimate_noise_rms(r, 0) + SAME_MOVE_RTOL * 1e-3
    mean_run([_run(r), _run(r, offset=limit * (1.0 + rel))])
    with pytest.raises(DDFFInputError, match="far more than their noise"):
        mean_run([_run(r), _run(r, offset=limit * (1.0 + 1e-3))])
