"""The shared pieces behind several callers: each caller still behaves as it did alone.

* ``BatchSampledPlant``: the protocol :func:`ddff.loop.simulate_loops` batches by (any
  plant with its members, not only the twin).
* ``ddff._textparse``: the config/FA document errors and the run-CSV/FRF number-cell
  errors, in each reader's own words.
* ``ddff.plant._cached``: the discretization cache of ModalPlant and TFPlant.
"""

from __future__ import annotations

import numpy as np
import pytest

from ddff import ConfigError, DataFileError, DDFFInputError, FAFileError, FRFFileError, ModalPlant, TFPlant
from ddff._textparse import FRF_CELL, RUN_CELL, number_cell
from ddff.closedloop import BatchSampledPlant, PlantStepper, SampledPlant
from ddff.config import load_config
from ddff.data import _read_csv
from ddff.fafile import load_fa
from ddff.frf import parse_frf
from ddff.loop import _MIN_BATCH, simulate_loop, simulate_loops
from ddff.systems import DiscreteTF
from ddff.twin import GalvoTwin
from test_closedloop import FirstOrderPlant

DT = 20e-6


# ----------------------------------------------------------------------------- BatchSampledPlant
class _Quantized(FirstOrderPlant):
    """A nonlinear SampledPlant that is not the twin: x+ = a x + b u, encoder of step q
    (the linear part, ``linear_ss`` and ``freqresp``, is test_closedloop's plant's)."""

    def __init__(self, a: float, b: float, q: float) -> None:
        super().__init__(a, b, DT)
        self.q = q

    is_linear = False

    def measurement_noise(self, n, rng):
        return rng.normal(0.0, 1e-4, n), np.zeros(n)

    def stepper(self):
        return _Stepper(np.float64(self.a), np.float64(self.b), self.q, 0.0)


class _Stepper:
    """One plant (floats) or a batch of them (arrays): the same operations."""

    def __init__(self, a, b, q, zero):
        self.a, self.b, self.q = a, b, q
        self.y_mot = self.y_mir = zero
        self.events = zero * 0

    def advance(self, u):
        self.y_mot = self.y_mir = self.a * self.y_mot + self.b * u
        return u

    def measure(self, y):
        return np.round(y / self.q) * self.q


class _Batchable(_Quantized):
    made = 0

    def __init__(self, a: float, b: float, q: float, key: object = "first-order") -> None:
        super().__init__(a, b, q)
        self._key = key

    @property
    def batch_key(self):
        return self._key

    @staticmethod
    def batch_stepper(plants):
        _Batchable.made += 1
        n = len(plants)
        a, b = np.array([p.a for p in plants]), np.array([p.b for p in plants])
        return _Stepper(a, b, np.array([p.q for p in plants]), np.zeros(n))


def _runs(plants):
    c = DiscreteTF([0.5, -0.2], [1.0, -0.3], DT)
    r = np.sin(np.arange(400) * 0.05)
    seeds = list(range(len(plants)))
    got = simulate_loops(plants, c, u_mff=np.zeros(400), r=r, rng=seeds)
    ref = [simulate_loop(p, c, u_mff=np.zeros(400), r=r, rng=s) for p, s in zip(plants, seeds, strict=True)]
    for g, w in zip(got, ref, strict=True):
        for f in ("u", "y_mot", "y_mot_true", "y_mir_true", "e_mot"):
            assert np.array_equal(getattr(g, f), getattr(w, f)), f
        assert g.engine == w.engine == "sample"


def test_the_twin_is_a_batch_sampled_plant_and_a_plain_sampled_plant_is_not():
    twin = GalvoTwin()
    assert isinstance(twin, BatchSampledPlant) and isinstance(twin, SampledPlant)
    plain = _Quantized(0.9, 0.2, 1e-3)
    assert isinstance(plain, SampledPlant) and not isinstance(plain, BatchSampledPlant)
    assert isinstance(plain.stepper(), PlantStepper)
    assert isinstance(_Batchable(0.9, 0.2, 1e-3), BatchSampledPlant)


def test_any_batch_sampled_plant_is_batched_each_run_as_alone():
    plants = [_Batchable(0.9 - 0.01 * k, 0.2 + 0.01 * k, 1e-3 * (1 + k % 3)) for k in range(_MIN_BATCH + 2)]
    before = _Batchable.made
    _runs(plants)
    assert _Batchable.made == before + 1  # one batch of all the runs


def test_a_batch_key_of_none_and_a_plain_sampled_plant_run_alone():
    plants = [_Batchable(0.9, 0.2, 1e-3, key=None) for _ in range(_MIN_BATCH)] + [_Quantized(0.8, 0.1, 1e-3)]
    before = _Batchable.made
    _runs(plants)
    assert _Batchable.made == before


# ----------------------------------------------------------------------------- documents
@pytest.mark.parametrize(
    "name, text, message",
    [
        ("a.toml", "x = = 1\n", "not valid TOML (Invalid value (at line 1, column 5))"),
        ("b.toml", "x = " + "[" * 100_000 + "\n", "not a config file (TOML nested too deeply)"),
        ("a.json", '{"a": ,}', "not valid JSON (line 1, column 7: Expecting value)"),
        ("b.json", "[" * 100_000, "not an FA.json file (JSON nested too deeply)"),
        ("c.json", "1" * 5000, "not valid JSON (Exceeds the limit (4300 digits) for integer string conversion"),
    ],
)
def test_document_errors_keep_each_readers_words(tmp_path, name, text, message):
    p = tmp_path / name
    p.write_text(text)
    toml = name.endswith("toml")
    load, error, label = (load_config, ConfigError, "config file") if toml else (load_fa, FAFileError, "FA file")
    with pytest.raises(error) as info:
        load(p)
    assert str(info.value).startswith(f"{label} {p}: {message}"), str(info.value)
    assert "\n" not in str(info.value) and info.value.__cause__ is not None


# ----------------------------------------------------------------------------- number cells
@pytest.mark.parametrize(
    "cell, shown, message",
    [
        ("x", None, "f.csv: line 3, column 'r': not a number ('x')"),
        ("nan", None, "f.csv: line 3, column 'r': value not finite ('nan'); every value must be a finite number"),
        (
            "1.5e400",
            " 1,5e400 ",
            "f.csv: line 3, column 'r': value not finite ('1,5e400' is beyond the double range); "
            "every value must be a finite number",
        ),
    ],
)
def test_run_cell_messages(cell, shown, message):
    with pytest.raises(DataFileError) as info:
        number_cell(cell, DataFileError, RUN_CELL, "f.csv", 3, "r", shown)
    assert str(info.value) == message


@pytest.mark.parametrize(
    "edit, shown",
    [("x", "x"), ("nan", "nan"), ("-inf", "-inf"), ("1,5e400", "1,5e400"), ("1e999", "1e999")],
)
def test_run_cell_messages_are_the_csv_readers(edit, shown):
    """What the run-CSV reader says of a bad number is number_cell's RUN_CELL message."""
    text = f"t;r\n0;1,5\n2e-05;{edit}\n"
    with pytest.raises(DataFileError) as info:
        _read_csv(text, "run.csv")
    cell = shown.replace(",", ".")
    with pytest.raises(DataFileError) as want:
        number_cell(cell, DataFileError, RUN_CELL, "run.csv", 3, "r", shown)
    assert str(info.value) == str(want.value)
    assert number_cell("1.25", DataFileError, RUN_CELL, "run.csv", 3, "r") == 1.25


@pytest.mark.parametrize(
    "cell, message",
    [
        ("x", "s, line 4: expected numbers, got 'x' in column 're'"),
        ("nan", "s, line 4: column 're': expected a finite number, got 'nan'"),
        ("1e400", "s, line 4: column 're': expected a finite number, got '1e400' (beyond the double range)"),
    ],
)
def test_frf_cell_messages(cell, message):
    with pytest.raises(FRFFileError) as info:
        number_cell(cell, FRFFileError, FRF_CELL, "s", 4, "re")
    assert str(info.value) == message
    with pytest.raises(FRFFileError) as info:
        parse_frf(f"freq_hz,re,im\n100,1,2\n200,1,2\n300,{cell},2\n", source="s")
    assert str(info.value) == message


# ----------------------------------------------------------------------------- discretization cache
def test_discretize_is_cached_and_an_unhashable_argument_is_named():
    plant, tf = ModalPlant(), TFPlant((1000.0,), (1.0, 1000.0))
    assert plant.discretize(DT) is plant.discretize(DT)
    assert tf.discretize(DT, method="zoh") is tf.discretize(DT, method="zoh")
    with pytest.raises(DDFFInputError, match="prewarp"):
        plant.discretize(DT, prewarp=[1000.0])
    with pytest.raises(DDFFInputError, match="prewarp"):
        tf.discretize(DT, prewarp=[1000.0])
