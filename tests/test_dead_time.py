"""The phase-slope dead-time search: global minimiser, bounded memory, clear refusals."""

import gc
import tracemalloc

import numpy as np
import pytest

import ddff.identify as identify
from ddff import ModalPlant
from ddff.errors import DDFFInputError
from ddff.identify import estimate_dead_time
from ddff.plant import Mode

MB = 1e6


def _plant_frf(f, lag, modes, rng=None, noise=0.0):
    """Rigid body + modes with the dead time ``lag``, phase noise ``noise`` rad rms."""
    h = ModalPlant(dead_time_s=lag, modes=modes).freqresp(f)
    if noise:
        h = h * np.exp(1j * noise * rng.standard_normal(f.size))
    return h


def _cost(f, h, v, lags):
    """``sum_k v_k sin^2(angle H_k + w_k L)`` at each of ``lags``, by chunks of 256 lags."""
    phi, w = np.angle(h), 2 * np.pi * f
    out = [np.sin(phi + np.multiply.outer(c, w)) ** 2 @ v for c in np.array_split(lags, max(1, lags.size // 256))]
    return np.concatenate(out)


def _brute_force(f, h, v, lmax):
    """Global minimiser on [0, lmax] by dense grids only: 1/(200 f_max), then 1e-10 s steps."""
    coarse = np.linspace(0.0, lmax, int(np.ceil(lmax * 200 * f.max())) + 1)
    c = coarse[int(np.argmin(_cost(f, h, v, coarse)))]
    d = coarse[1] - coarse[0]
    fine = np.arange(max(c - d, 0.0), min(c + d, lmax), 1e-10)
    fine = np.append(fine, min(c + d, lmax))
    return fine[int(np.argmin(_cost(f, h, v, fine)))]


CASES = [  # (lines, lag, mode frequencies in Hz, dampings, coefficients, max_dead_time_s, seed)
    (np.linspace(100.0, 10e3, 400), 29.5e-6, (2925.0, 6053.0), (0.021, 0.013), (0.40, -0.22), 500e-6, 1),
    (np.geomspace(50.0, 20e3, 300), 0.0, (1800.0, 7400.0), (0.05, 0.02), (0.8, 0.3), 200e-6, 2),
    (np.geomspace(20.0, 5e3, 250), 173.2e-6, (900.0, 3100.0), (0.01, 0.04), (-0.3, 0.5), 300e-6, 3),
    (np.sort(np.random.default_rng(4).uniform(200.0, 12e3, 350)), 61.7e-6, (4000.0, 9000.0), (0.03, 0.01),
     (0.6, -0.4), 150e-6, 4),
]  # fmt: skip


@pytest.mark.parametrize(("f", "lag", "freqs", "damps", "coefs", "lmax", "seed"), CASES)
def test_global_minimiser_matches_a_dense_brute_force(f, lag, freqs, damps, coefs, lmax, seed):
    rng = np.random.default_rng(seed)
    modes = tuple(Mode(fr, z, k) for fr, z, k in zip(freqs, damps, coefs, strict=True))
    h = _plant_frf(f, lag, modes, rng, noise=0.05)
    v = rng.uniform(0.2, 1.0, f.size)
    got = estimate_dead_time(f, h, weights=v, max_dead_time_s=lmax)
    # 1e-9 s: the brute force resolves 1e-10 s and the bounded search 1e-12 s
    assert got == pytest.approx(_brute_force(f, h, v, lmax), abs=1e-9)
    # 5 us: the damping and the phase noise bend the phase (measured <= 2.4 us; fit_modal refines it)
    assert got == pytest.approx(lag, abs=5e-6)


def test_zero_weights_leave_the_lines_out():
    f = np.linspace(100.0, 10e3, 300)
    h = _plant_frf(f, 41e-6, (Mode(3000.0, 0.02, 0.4),))
    v = np.where(f > 6e3, 0.0, 1.0)  # the upper lines count for nothing, nor does their f_max
    keep = v > 0
    # 1e-12 s: the same cost and grid (the zero terms add exact zeros), the search's xatol
    assert estimate_dead_time(f, h, weights=v) == pytest.approx(estimate_dead_time(f[keep], h[keep]), abs=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_blocked_grid_search_equals_the_dense_matrix(monkeypatch, seed):
    """Small blocks so that lags and lines both span several blocks, the last ones partial."""
    monkeypatch.setattr(identify, "_LAG_BLOCK", 8)
    monkeypatch.setattr(identify, "_LINE_BLOCK", 64)  # s = 8 lags a side, 8 lines a block
    rng = np.random.default_rng(seed)
    k, n_grid, step = 61, 517, 1.3e-6
    w = 2 * np.pi * np.sort(rng.uniform(0.0, 1e4, k))
    z = rng.uniform(0.1, 1.0, k) * np.exp(1j * rng.uniform(-np.pi, np.pi, k))
    dense = np.real(np.exp(2j * np.outer(np.arange(n_grid) * step, w)) @ z)
    got = identify._grid_argmax(w, z, step, n_grid)
    assert got == int(np.argmax(dense))
    # 1e-12 relative: the same sum in another order, the powers by <= 10 roundings each
    assert dense[got] == pytest.approx(dense.max(), rel=1e-12)


def _traced(fn):
    """``(result or the DDFFInputError, peak traced bytes)`` of ``fn()``."""
    gc.collect()
    tracemalloc.start()
    try:
        try:
            out = fn()
        except DDFFInputError as exc:
            out = exc
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return out, peak


@pytest.fixture(scope="module")
def warm():
    """Import SciPy's optimizer before tracing (its import is not the search's memory)."""
    estimate_dead_time([1.0, 2.0], [1.0, 1.0j])


@pytest.mark.parametrize("fmax", [12e3, 1e6, 100e9])
def test_memory_is_bounded_whatever_the_band(warm, fmax):
    f = np.linspace(fmax / 10_000, fmax, 10_000)
    lag = 37.3e-6
    h = _plant_frf(f, lag, ModalPlant().modes)
    out, peak = _traced(lambda: estimate_dead_time(f, h))
    # 100 MB: the bound the search keeps to; the old dense matrix asked 3.2 GB at 1 MHz and 16 GiB at 100 GHz
    assert peak <= 100 * MB, f"{peak / MB:.1f} MB"
    if fmax <= 1e6:
        assert 0.0 <= out <= 500e-6
        # 1 us: the damping bends the phase (see test_identify.test_phase_slope_estimate)
        assert out == pytest.approx(lag, abs=1e-6)
    else:
        assert isinstance(out, DDFFInputError)
        assert "f_max = 1e+11 Hz" in str(out) and "max_dead_time_s = 0.0005 s" in str(out)


def test_memory_is_bounded_at_the_largest_grid_accepted(warm):
    """Few lines, a million phase wraps: a 4e7-point lag grid (the dense matrix: 1.9 GB)."""
    f = np.array([2.5e8, 6e8, 1e9])
    lmax = identify._MAX_PHASE_WRAPS / f.max()  # exactly the limit: accepted
    step, n_grid = identify._dead_time_grid(f, lmax)
    assert n_grid == pytest.approx(40 * identify._MAX_PHASE_WRAPS, abs=2)
    h = np.exp(-2j * np.pi * f * 123.456e-6)
    out, peak = _traced(lambda: estimate_dead_time(f, h, max_dead_time_s=lmax))
    assert peak <= 100 * MB, f"{peak / MB:.1f} MB"  # 100 MB: the bound the search keeps to
    assert 0.0 <= out <= lmax
    # What the search guarantees: the cost's global minimum (0, the true lag) lies within
    # half a grid step of a grid point, whose cost is at most sum (w_k step / 2)^2; the best
    # grid point is no worse and the bounded search only descends. With a million wraps and
    # 3 lines, lags that are near-ties of the true one (cost 2e-3 against that 8.8e-3 bound)
    # can win the grid, whichever the BLAS kernel's rounding favours.
    w = 2 * np.pi * f
    cost = float(np.sum(np.sin(np.angle(h) + w * out) ** 2))
    assert cost <= float(np.sum((w * step / 2) ** 2)), cost


def test_work_is_bounded_by_construction():
    """Every accepted search evaluates <= _MAX_COST_TERMS lag x line terms, others are refused."""
    lmax = 500e-6
    for k in (10, 1_000, 10_000, 1_000_000):
        for fmax in np.geomspace(1e3, 1e12, 19):
            f = np.linspace(fmax / k, fmax, k)
            try:
                step, n_grid = identify._dead_time_grid(f, lmax)
            except DDFFInputError:
                # refused only past a limit
                assert fmax * lmax > identify._MAX_PHASE_WRAPS or (40 * fmax * lmax + 2) * k > identify._MAX_COST_TERMS
                continue
            assert n_grid * k <= identify._MAX_COST_TERMS
            assert step == pytest.approx(1 / (40 * fmax), rel=1e-12)  # the documented grid step
            assert (n_grid - 1) * step >= lmax and n_grid <= 40 * fmax * lmax + 2  # covers [0, lmax], no more
    f = np.linspace(1e3, 15e6, 10_000)  # 7,500 wraps only, but 3e9 terms: refused
    with pytest.raises(DDFFInputError, match=r"needs 300001 lags x 10000 lines = 3e\+09 cost terms"):
        estimate_dead_time(f, np.ones(f.size, complex))


@pytest.mark.parametrize(
    ("f", "lmax", "figure"),
    [
        (np.linspace(1e7, 1e11, 10_000), 500e-6, "wraps the phase 5e+07 times"),
        (np.linspace(1e3, 15e6, 10_000), 500e-6, "3e+09 cost terms"),
        (np.linspace(1e3, 2e6, 10), 1.0, "wraps the phase 2e+06 times"),
    ],
)
def test_refusal_is_one_line_saying_what_to_do(f, lmax, figure):
    with pytest.raises(DDFFInputError) as info:
        estimate_dead_time(f, np.ones(f.size, complex), max_dead_time_s=lmax)
    msg = str(info.value)
    assert "\n" not in msg and figure in msg
    assert f"f_max = {f.max():.6g} Hz" in msg and f"max_dead_time_s = {lmax:.6g} s" in msg
    for remedy in ("dead_time_s=", "--dead-time SECONDS or latency", "band_hz", "--band-hz", "smaller max_dead_time_s"):
        assert remedy in msg


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"weights": np.ones(3)}, "weights must be 4 finite values >= 0"),
        ({"weights": [1.0, -1.0, 1.0, 1.0]}, "weights must be 4 finite values >= 0"),
        ({"weights": np.zeros(4)}, "not all zero"),
        ({"weights": [1.0, np.nan, 1.0, 1.0]}, "weights must be 4 finite"),
        ({"freq_hz": [0.0, 0.0, 0.0, 0.0]}, "nonzero frequency"),
        ({"freq_hz": [1.0, np.inf, 3.0, 4.0]}, "must be finite"),
        ({"response": [1.0, np.nan, 1.0, 1.0]}, "must be finite"),
        ({"max_dead_time_s": 0.0}, "max_dead_time_s"),
    ],
)
def test_bad_inputs(kwargs, match):
    args = {"freq_hz": [1.0, 2.0, 3.0, 4.0], "response": [1.0, 1j, -1.0, -1j]} | kwargs
    with pytest.raises(DDFFInputError, match=match):
        estimate_dead_time(args.pop("freq_hz"), args.pop("response"), **args)
