"""The config describes any axis, and `ddff simulate` runs that axis.

Plants as eq. (1) modes or a TF in s or z, Tustin or ZOH; PID + notch + low-pass; the
``[twin]`` of the axis itself (linear by default, deviations opt-in) next to the galvano
twin the paper's template selects. References: the library objects built directly
(ddff.TFPlant, ddff.LowPass, ddff.axis_twin) and, end to end, the design's exact
prediction against the simulated validation run (a linear twin: nothing is unpredicted).
"""

import numpy as np
import pytest
import tomllib

from ddff import LowPass, ModalPlant, TFPlant
from ddff.axis_twin import AxisTwin
from ddff.cli import main
from ddff.config import TEMPLATE, config_to_toml, parse_config
from ddff.errors import ConfigError
from ddff.twin import GalvoTwin

STAGE = """
[axis]
name = "stage"
dt_s = 50e-6
unit = "m"
band = 1e-6

[plant]
form = "tf"
num = [2.0]
den = [1.0, 0.0, 0.0]
dead_time_s = 75e-6

[feedback]
prewarp_hz = 100.0
[feedback.pid]
kp = 40000.0
integral_hz = 10.0
derivative_hz = 30.0
derivative_filter_hz = 1000.0
[[feedback.lowpasses]]
freq_hz = 3000.0

[conditions.M1]
stroke = 5e-3
settling_samples = 200
window_length = 200
"""


def _cfg(text):
    return parse_config(tomllib.loads(text), "stage.toml")


def test_tf_plant_in_s_is_the_library_object():
    cfg = _cfg(STAGE)
    assert cfg.plant == TFPlant((2.0,), (1.0, 0.0, 0.0), dead_time_s=75e-6)
    assert cfg.discretization == {
        "method": "tustin",
        "prewarp": None,
        "dead_time": "integer+thiran",
        "thiran_order": 1,
        "pade_order": 2,
    }
    ref = TFPlant((2.0,), (1.0, 0.0, 0.0), dead_time_s=75e-6).discretize(50e-6)
    assert np.array_equal(cfg.model().full.num, ref.full.num)
    assert cfg.feedback.lowpasses == (LowPass(3000.0),)
    # round trip through TOML
    again = parse_config(tomllib.loads(config_to_toml(cfg)), "again")
    assert again.plant == cfg.plant and again.discretization == cfg.discretization
    assert again.feedback == cfg.feedback


def test_zoh_and_z_domain_plants():
    zoh = _cfg(STAGE.replace("dead_time_s = 75e-6", 'dead_time_s = 50e-6\n[plant.discretization]\nmethod = "zoh"'))
    ref = TFPlant((2.0,), (1.0, 0.0, 0.0), dead_time_s=50e-6).discretize(50e-6, method="zoh")
    f = np.linspace(10.0, 9e3, 20)
    assert np.allclose(zoh.model().full.freqresp(f), ref.full.freqresp(f), rtol=1e-14, atol=0)
    # the same plant given in z: P~'(z) coefficients
    pz = ref.delay_free
    coefficients = f"num = {[float(v) for v in pz.num]!r}\nden = {[float(v) for v in pz.den]!r}"
    text = STAGE.replace("num = [2.0]\nden = [1.0, 0.0, 0.0]", 'domain = "z"\n' + coefficients)
    zc = _cfg(text)
    assert np.allclose(zc.model().delay_free.freqresp(f), pz.freqresp(f), rtol=1e-14, atol=0)
    assert isinstance(zc.twin(), AxisTwin)
    assert parse_config(tomllib.loads(config_to_toml(zc)), "x").plant == zc.plant


def test_modal_plant_with_zoh():
    text = TEMPLATE.replace('prewarp = "modes"', 'method = "zoh"')
    cfg = _cfg(text)
    assert cfg.discretization["method"] == "zoh"
    ref = ModalPlant().discretize(20e-6, method="zoh")
    assert np.array_equal(cfg.model().delay_free.num, ref.delay_free.num)


@pytest.mark.parametrize(
    ("old", "new", "words"),
    [
        ('form = "tf"', 'form = "ss"', "plant.form: expected 'modal' or 'tf'"),
        ("num = [2.0]", 'domain = "w"\nnum = [2.0]', "plant.domain"),
        ("den = [1.0, 0.0, 0.0]", "den = [0.0, 1.0]", "plant.den"),
        ("num = [2.0]", "num = [2.0, 1.0, 1.0, 1.0]", "plant: proper"),
        ("num = [2.0]", "num = [2.0]\nksa_nm_per_v = 1.0", "plant.ksa_nm_per_v: only with plant.form = 'modal'"),
        ("dead_time_s = 75e-6", 'dead_time_s = 75e-6\n[plant.discretization]\nprewarp = "modes"', "a TF has no modes"),
        (
            "dead_time_s = 75e-6",
            'dead_time_s = 75e-6\n[plant.discretization]\nmethod = "zoh"\nprewarp = 100.0',
            "applies to method = 'tustin' only",
        ),
        ("dead_time_s = 75e-6", 'dead_time_s = 75e-6\n[plant.discretization]\nmethod = "foh"', "discretization.method"),
        ("freq_hz = 3000.0", "freq_hz = 30000.0", "feedback.lowpasses[0].freq_hz"),
        ("freq_hz = 3000.0", "freq_hz = 3000.0\norder = 3", "feedback.lowpasses[0]"),
        ("stroke = 5e-3", "stroke = 5e-3\nstroke_rad = 5e-3", "not both"),
    ],
)
def test_bad_plant_and_filter_keys_are_named(old, new, words):
    assert old in STAGE
    with pytest.raises(ConfigError) as info:
        _cfg(STAGE.replace(old, new, 1))
    msg = str(info.value)
    assert msg.startswith("stage.toml: ") and "\n" not in msg
    for w in words.split(": ", 1) if words.startswith("plant: ") else [words]:
        assert w in msg, msg


def test_z_domain_refuses_method():
    text = STAGE.replace("num = [2.0]", 'domain = "z"\nnum = [0.0, 2.5e-9, 2.5e-9]').replace(
        "den = [1.0, 0.0, 0.0]", "den = [1.0, -2.0, 1.0]"
    )
    text = text.replace("dead_time_s = 75e-6", 'dead_time_s = 75e-6\n[plant.discretization]\nmethod = "zoh"')
    with pytest.raises(ConfigError, match="not applicable to plant.domain = 'z'"):
        _cfg(text)


def test_twin_selection():
    """The template selects the galvano twin; a config without twin.model runs its own plant."""
    assert isinstance(_cfg(TEMPLATE).twin(), GalvoTwin)
    assert _cfg(TEMPLATE).twin_model == "galvo"
    cfg = _cfg(STAGE)
    assert cfg.twin_model == "axis" and isinstance(cfg.twin(), AxisTwin)
    assert cfg.twin().is_linear and cfg.twin().gain_error == 0.0
    # the default twin of a Tustin model: the hold's half sample comes out of the dead time
    assert cfg.twin().true_dead_time_s == pytest.approx(75e-6 - 25e-6, rel=1e-12)
    dev = _cfg(STAGE + "\n[twin]\ngain_error = 0.03\nlag_hz = 2000.0\nu_limit = 5.0\n").twin()
    assert (dev.gain_error, dev.lag_hz, dev.u_limit, dev.is_linear) == (0.03, 2000.0, 5.0, False)
    modal = _cfg(TEMPLATE.replace('model = "galvo"', 'model = "axis"\ncoulomb_friction = 0.02')).twin()
    assert isinstance(modal, GalvoTwin) and modal.params.mirror_coefficients == (0.40, -1.54)
    assert modal.params.coulomb_friction_nm == pytest.approx(0.02 * 3e-3, rel=1e-12)


@pytest.mark.parametrize(
    ("twin", "words"),
    [
        ('model = "bench"', "twin.model: expected 'axis'"),
        ("coulomb_friction_nm = 1e-5", "a parameter of the galvano twin"),
        ("mode_freq_error = 0.01", "needs a modal plant"),
        ('gain_error = "big"', "twin.gain_error: expected a number"),
        ("lag_hz = -1.0", "lag_hz"),
        ("wobble = 1.0", "twin.wobble: unknown key"),
    ],
)
def test_bad_twin_keys_are_named(twin, words):
    with pytest.raises(ConfigError, match=words.replace("(", r"\(")):
        _cfg(STAGE + f"\n[twin]\n{twin}\n").twin()


def test_galvo_twin_refuses_axis_keys():
    with pytest.raises(ConfigError, match="a parameter of the axis twin"):
        _cfg(TEMPLATE.replace("seed = 0", "seed = 0\ngain_error = 0.01"))


def test_simulate_design_validate_on_the_axis_twin_is_exact(tmp_path, capsys):
    """`ddff simulate` runs the config's own axis, end to end through the CLI: the stage's own
    twin (3 % gain error, an unmodelled 2 kHz lag), learning run -> design -> validation run: the prediction equals the
    validation run to 1e-9 of the stroke (the twin is linear: exactness is the claim)."""
    from ddff.data import load_run
    from ddff.fafile import load_fa

    cfg = tmp_path / "stage.toml"
    cfg.write_text(STAGE + "\n[twin]\ngain_error = 0.03\nlag_hz = 2000.0\n")
    run0, fa, run1 = (tmp_path / n for n in ("run0.csv", "fa.json", "run1.csv"))
    assert main(["simulate", "--config", str(cfg), "--condition", "M1", "--out", str(run0)]) == 0
    assert "the config's plant (TF in s), with gain_error, lag_hz" in capsys.readouterr().out
    assert main(["design", "--config", str(cfg), "--data", str(run0), "--condition", "M1", "--out", str(fa)]) == 0
    assert main(["simulate", "--config", str(cfg), "--condition", "M1", "--fa", str(fa), "--out", str(run1)]) == 0
    doc = load_fa(fa).doc
    y1 = load_run(run1, dt=50e-6)["y_mot"]
    predicted = 5e-3 - np.asarray(doc["predicted_error_rad"])
    assert np.max(np.abs(predicted - y1[: predicted.size])) < 1e-9 * 5e-3
    capsys.readouterr()
    assert main(["validate", "--config", str(cfg), "--fa", str(fa), "--data", str(run1)]) == 0
    assert "the prediction holds" in capsys.readouterr().out


def test_units_reach_fa_json_and_the_c_header(tmp_path, capsys):
    """[axis] unit / command_unit: FA.json records them, the C header and the printout use them."""
    import json

    from ddff.errors import FAFileError
    from ddff.fafile import load_fa

    cfg = tmp_path / "stage.toml"
    cfg.write_text(STAGE.replace('unit = "m"', 'unit = "m"\ncommand_unit = "N"'))
    run0, fa, header = tmp_path / "run0.csv", tmp_path / "fa.json", tmp_path / "fa.h"
    assert main(["simulate", "--config", str(cfg), "--condition", "M1", "--out", str(run0)]) == 0
    assert main(["design", "--config", str(cfg), "--data", str(run0), "--condition", "M1", "--out", str(fa)]) == 0
    doc = load_fa(fa).doc
    assert (doc["unit"], doc["command_unit"]) == ("m", "N")
    assert main(["export", str(fa), "--format", "c", "--out", str(header)]) == 0
    text = header.read_text()
    assert "in m, u_aff in N." in text and " N/m); prefer double" in text
    assert text.isascii()  # µ is written u in the header
    # a hostile unit in a hand-edited FA.json is refused (it would end the C comment)
    bad = json.loads(fa.read_text())
    bad["unit"] = "m */ int x; /*"
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    with pytest.raises(FAFileError, match="field 'unit'"):
        load_fa(tmp_path / "bad.json")


@pytest.mark.parametrize(
    ("old", "new", "words"),
    [
        ('method = "safe"', 'method = "best"', "design.method"),
        ("max_order = 15", "max_order = 0", "design.max_order"),
        ("weights = { motor = 1.0, mirror = 1.0 }", "weights = { motor = 0.0, mirror = 0.0 }", "design.weights"),
        ("weights = { motor = 1.0, mirror = 1.0 }", "weights = { beam = 1.0 }", "design.weights.beam"),
        ('effort = "auto"', 'effort = "max"', "design.effort"),
        ("u_aff_limit_v = 3.0", "u_aff_limit_v = 0.0", "actuator.u_aff_limit_v"),
        ("u_aff_limit_v = 3.0", "u_aff_limit_v = 3.0\nvolts = 1.0", "actuator.volts: unknown key"),
    ],
)
def test_safe_design_keys_are_checked(old, new, words):
    assert old in TEMPLATE, old
    with pytest.raises(ConfigError, match=words):
        _cfg(TEMPLATE.replace(old, new, 1))


def test_safe_design_keys_round_trip():
    cfg = _cfg(TEMPLATE)
    assert cfg.safe_design["max_order"] == 15 and cfg.safe_design["actuator"]["u_limit_v"] == 12.0
    again = parse_config(tomllib.loads(config_to_toml(cfg)), "again")
    assert again.safe_design == cfg.safe_design


def test_paper_config_and_with_plant():
    """paper_config() is the parsed template (what `ddff measure-frf` uses without --config);
    with_plant() swaps [plant] only (what `ddff identify` writes), refusing a non-plant."""
    import dataclasses

    import ddff
    from ddff.config import paper_config

    cfg = paper_config()
    assert cfg.dt == ddff.paper.SAMPLE_TIME_S and list(cfg.conditions) == ["C1", "C2", "C3"]
    plant = ddff.ModalPlant(ksa_nm_per_v=1.5e-3)
    new = cfg.with_plant(plant)
    assert new.plant is plant and cfg.plant is not plant
    assert {f.name: getattr(new, f.name) for f in dataclasses.fields(new) if f.name != "plant"} == {
        f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg) if f.name != "plant"
    }
    with pytest.raises(ddff.DDFFInputError, match="plant must be a ModalPlant or a TFPlant, got str"):
        cfg.with_plant("x")
