"""The plant spread (ddff.spread): determinism, ranges, distributions, input checks, reports."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ddff import DDFFInputError, Mode, TwinParams
from ddff.spread import PlantSpread

BASE = TwinParams()
SPREAD = PlantSpread()
N_DRAWS = 2000


@pytest.fixture(scope="module")
def many() -> list[TwinParams]:
    return list(SPREAD.draws(BASE, 7, N_DRAWS))


def _ratios(draws, get) -> np.ndarray:
    return np.array([get(p) for p in draws])


# ------------------------------------------------------------------ determinism
def test_draw_depends_only_on_seed_and_index():
    alone = SPREAD.draw(BASE, 3, 17)
    listed = list(SPREAD.draws(BASE, 3, 20))
    backwards = [SPREAD.draw(BASE, 3, i) for i in reversed(range(30))]
    assert listed[17] == alone
    assert backwards[30 - 1 - 17] == alone
    assert PlantSpread().draw(BASE, 3, 17) == alone  # a fresh spread object, same draw
    assert SPREAD.draw(BASE, 3, 18) != alone
    assert SPREAD.draw(BASE, 4, 17) != alone


def test_draws_is_lazy_iterator_of_draw():
    it = SPREAD.draws(BASE, 0, 3)
    assert iter(it) is it
    assert list(it) == [SPREAD.draw(BASE, 0, i) for i in range(3)]
    assert list(SPREAD.draws(BASE, 0, 0)) == []


def test_zero_spread_reproduces_the_base_where_fixed():
    fixed = PlantSpread(
        freq_rel=0.0,
        damping_rel=0.0,
        coefficient_rel=0.0,
        gain_rel=0.0,
        amp_bandwidth_hz=(BASE.amp_bandwidth_hz, BASE.amp_bandwidth_hz),
        dead_time_s=(BASE.dead_time_s, BASE.dead_time_s),
        friction_scale=(1.0, 1.0),
    )
    assert fixed.draw(BASE, 0, 5) == BASE


def test_other_fields_are_kept():
    base = TwinParams(inertia_kgm2=2e-6, encoder_noise_rms_rad=1e-6, u_limit_v=12.0, friction_substeps=4)
    p = SPREAD.draw(base, 0, 0)
    for name in ("inertia_kgm2", "encoder_resolution_rad", "encoder_noise_rms_rad", "mirror_noise_rms_rad"):
        assert getattr(p, name) == getattr(base, name)
    assert (p.u_limit_v, p.friction_substeps) == (12.0, 4)


# ------------------------------------------------------------------ ranges and distributions
def test_relative_fields_stay_in_range_and_reach_both_ends(many):
    checks = {
        "freq_rel": [lambda p, k=k: p.modes[k].freq_hz / BASE.modes[k].freq_hz for k in range(2)],
        "damping_rel": [lambda p, k=k: p.modes[k].damping / BASE.modes[k].damping for k in range(2)],
        "coefficient_rel": [lambda p, k=k: p.modes[k].coefficient / BASE.modes[k].coefficient for k in range(2)],
        "gain_rel": [lambda p: p.ksa_nm_per_v / BASE.ksa_nm_per_v],
    }
    for name, getters in checks.items():
        rel = getattr(SPREAD, name)
        for get in getters:
            x = _ratios(many, get)
            assert x.min() >= 1 - rel - 1e-12 and x.max() <= 1 + rel + 1e-12, name
            # 2000 uniform draws on a width of 2 rel: an extreme misses its end by 0.02 rel (1 %
            # of the width) with probability 0.99^2000 = 2e-9; expected gap 2 rel / 2001 =
            # 1e-3 rel, measured <= 2.3e-3 rel (seed 7)
            assert x.min() < 1 - rel + 0.02 * rel and x.max() > 1 + rel - 0.02 * rel, name
            # the median's sigma is rel / sqrt(2000) = 0.022 rel: 0.1 rel is 4.5 sigma (measured
            # <= 0.028 rel)
            assert abs(np.median(x) - 1.0) < 0.1 * rel, name


def test_mirror_coefficient_scales_with_its_mode(many):
    for p in many[:200]:
        for k in range(2):
            f_mot = p.modes[k].coefficient / BASE.modes[k].coefficient
            f_mir = p.mirror_coefficients[k] / BASE.mirror_coefficients[k]
            assert f_mir == pytest.approx(f_mot, rel=1e-14)
    # the two modes draw independent factors: the sample correlation of 2000 independent
    # pairs has sigma 1/sqrt(2000) = 0.022, 0.1 is 4.5 sigma (measured -6.9e-4)
    f1 = _ratios(many, lambda p: p.modes[0].coefficient / BASE.modes[0].coefficient)
    f2 = _ratios(many, lambda p: p.modes[1].coefficient / BASE.modes[1].coefficient)
    assert abs(np.corrcoef(f1, f2)[0, 1]) < 0.1


@pytest.mark.parametrize(
    ("name", "get"),
    [
        ("amp_bandwidth_hz", lambda p: p.amp_bandwidth_hz),
        ("dead_time_s", lambda p: p.dead_time_s),
        ("friction_scale", lambda p: p.coulomb_friction_nm / BASE.coulomb_friction_nm),
    ],
)
def test_range_fields_stay_in_range_and_reach_both_ends(many, name, get):
    lo, hi = getattr(SPREAD, name)
    x = _ratios(many, get)
    assert x.min() >= lo * (1 - 1e-12) and x.max() <= hi * (1 + 1e-12)
    span = math.log(hi / lo) if name != "dead_time_s" else hi - lo
    # uniform (in the log for the log-uniform fields): an extreme misses its end by 1 % of
    # the span with probability 0.99^2000 = 2e-9 (measured <= 4.7e-4 of the span, seed 7)
    if name == "dead_time_s":
        assert x.min() < lo + 0.01 * span and x.max() > hi - 0.01 * span
    else:
        assert math.log(x.min() / lo) < 0.01 * span and math.log(hi / x.max()) < 0.01 * span


@pytest.mark.parametrize(
    ("name", "get"),
    [
        ("amp_bandwidth_hz", lambda p: p.amp_bandwidth_hz),
        ("friction_scale", lambda p: p.coulomb_friction_nm / BASE.coulomb_friction_nm),
    ],
)
def test_log_uniform_median_is_the_geometric_mean(many, name, get):
    lo, hi = getattr(SPREAD, name)
    x = _ratios(many, get)
    geo, arith = math.sqrt(lo * hi), (lo + hi) / 2
    # standard error of the median of 2000 draws: span / (2 sqrt(2000)) = 1.1 % of the
    # log-span, so 0.05 is 4.5 sigma (measured 3.9e-3 and 2.8e-5 of the log-span, seed 7)
    assert abs(math.log(np.median(x) / geo)) < 0.05 * math.log(hi / lo)
    assert abs(np.median(x) - geo) < abs(np.median(x) - arith)
    # uniform in the logarithm: each half of the log range holds half of the draws; the
    # binomial sigma is 0.5 / sqrt(2000) = 0.011, 0.04 is 3.6 sigma (two-sided 3e-4 for a
    # fresh seed; measured -0.002 and 0.000 with seed 7)
    assert abs(np.mean(x < geo) - 0.5) < 0.04


def test_dead_time_is_uniform(many):
    x = _ratios(many, lambda p: p.dead_time_s)
    lo, hi = SPREAD.dead_time_s
    # the median's sigma is (hi - lo) / (2 sqrt(2000)) = 0.011 (hi - lo): 0.05 is 4.5 sigma
    # (measured 0.013 (hi - lo), seed 7)
    assert abs(np.median(x) - (lo + hi) / 2) < 0.05 * (hi - lo)


def test_viscous_friction_uses_the_coulomb_factor(many):
    for p in many[:200]:
        assert p.viscous_friction_nms_per_rad / BASE.viscous_friction_nms_per_rad == pytest.approx(
            p.coulomb_friction_nm / BASE.coulomb_friction_nm, rel=1e-14
        )


def test_any_number_of_modes():
    base = TwinParams(modes=(Mode(3000.0, 0.01, 0.4),), mirror_coefficients=(-0.5,))
    p = SPREAD.draw(base, 1, 2)
    assert len(p.modes) == 1
    assert set(PlantSpread.describe(p, base)) >= {"f1_hz", "zeta1", "k1", "k1_mir"}
    assert "f2_hz" not in PlantSpread.describe(p, base)


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"freq_rel": -0.1}, "freq_rel"),
        ({"freq_rel": 1.0}, "freq_rel"),
        ({"freq_rel": math.nan}, "freq_rel"),
        ({"freq_rel": "5%"}, "freq_rel"),
        ({"freq_rel": True}, "freq_rel"),
        ({"damping_rel": 1.5}, "damping_rel"),
        ({"damping_rel": -0.01}, "damping_rel"),
        ({"coefficient_rel": -1.0}, "coefficient_rel"),
        ({"coefficient_rel": 1.0}, "coefficient_rel"),
        ({"gain_rel": math.inf}, "gain_rel"),
        ({"gain_rel": None}, "gain_rel"),
        ({"amp_bandwidth_hz": (20e3, 8e3)}, "amp_bandwidth_hz"),
        ({"amp_bandwidth_hz": (0.0, 8e3)}, "amp_bandwidth_hz"),
        ({"amp_bandwidth_hz": 14e3}, "amp_bandwidth_hz"),
        ({"amp_bandwidth_hz": (1.0, 2.0, 3.0)}, "amp_bandwidth_hz"),
        ({"amp_bandwidth_hz": "8e3,20e3"}, "amp_bandwidth_hz"),
        ({"dead_time_s": (21e-6, 17e-6)}, "dead_time_s"),
        ({"dead_time_s": (-1e-6, 17e-6)}, "dead_time_s"),
        ({"dead_time_s": (17e-6, math.nan)}, "dead_time_s"),
        ({"friction_scale": (2.0, 0.5)}, "friction_scale"),
        ({"friction_scale": (-0.5, 2.0)}, "friction_scale"),
        ({"friction_scale": ("a", 2.0)}, "friction_scale"),
    ],
)
def test_bad_fields_raise_naming_the_field(kwargs, field):
    with pytest.raises(DDFFInputError, match=field):
        PlantSpread(**kwargs)


def test_degenerate_ranges_and_zero_rel_are_allowed():
    s = PlantSpread(freq_rel=0.0, damping_rel=1.0, dead_time_s=(0.0, 0.0), friction_scale=[1.0, 1.0])
    assert s.friction_scale == (1.0, 1.0)  # a list becomes a tuple
    p = s.draw(BASE, 0, 0)
    assert p.dead_time_s == 0.0 and p.coulomb_friction_nm == BASE.coulomb_friction_nm
    assert [m.freq_hz for m in p.modes] == [m.freq_hz for m in BASE.modes]


@pytest.mark.parametrize(
    ("args", "name"),
    [
        (("not a twin", 0, 0), "base"),
        ((BASE, -1, 0), "seed"),
        ((BASE, 1.5, 0), "seed"),
        ((BASE, 0, -2), "i"),
        ((BASE, 0, "3"), "i"),
    ],
)
def test_bad_draw_arguments(args, name):
    with pytest.raises(DDFFInputError, match=rf"\b{name}\b"):
        SPREAD.draw(*args)


def test_bad_draws_arguments_raise_at_the_call():
    with pytest.raises(DDFFInputError, match=r"\bn\b"):
        SPREAD.draws(BASE, 0, -1)
    with pytest.raises(DDFFInputError, match="base"):
        SPREAD.draws(None, 0, 3)


# ------------------------------------------------------------------ describe / rebuild
def test_describe_values(many):
    p = many[11]
    d = PlantSpread.describe(p, BASE)
    assert d["f1_hz"] == p.modes[0].freq_hz and d["zeta2"] == p.modes[1].damping and d["k2"] == p.modes[1].coefficient
    assert d["gain_rel"] == pytest.approx(p.ksa_nm_per_v / BASE.ksa_nm_per_v - 1, rel=1e-12)
    assert d["amp_bandwidth_hz"] == p.amp_bandwidth_hz and d["dead_time_s"] == p.dead_time_s
    assert d["friction_scale"] == pytest.approx(p.coulomb_friction_nm / BASE.coulomb_friction_nm, rel=1e-12)
    assert all(type(v) is float for v in d.values())
    assert PlantSpread.describe(BASE, BASE)["gain_rel"] == 0.0
    assert SPREAD.describe(BASE, BASE)["friction_scale"] == 1.0  # also callable on an instance


def test_describe_round_trip_through_json(many):
    for p in many[:300]:
        d = json.loads(json.dumps(PlantSpread.describe(p, BASE)))
        assert PlantSpread.rebuild(d, BASE) == p


def test_describe_without_amplifier_lag_or_friction():
    base = TwinParams(amp_bandwidth_hz=None, coulomb_friction_nm=0.0, viscous_friction_nms_per_rad=0.0)
    d = PlantSpread.describe(base, base)
    assert math.isnan(d["amp_bandwidth_hz"]) and d["friction_scale"] == 1.0
    assert PlantSpread.rebuild(d, base) == base
    # a base without lag gets a drawn bandwidth
    assert SPREAD.draw(base, 0, 0).amp_bandwidth_hz is not None


def test_describe_and_rebuild_reject_bad_input():
    with pytest.raises(DDFFInputError, match="params"):
        PlantSpread.describe("x", BASE)
    one_mode = TwinParams(modes=(Mode(3000.0, 0.01, 0.4),), mirror_coefficients=(-0.5,))
    with pytest.raises(DDFFInputError, match="modes"):
        PlantSpread.describe(one_mode, BASE)
    d = PlantSpread.describe(BASE, BASE)
    del d["dead_time_s"]
    with pytest.raises(DDFFInputError, match="dead_time_s"):
        PlantSpread.rebuild(d, BASE)
    with pytest.raises(DDFFInputError, match="values"):
        PlantSpread.rebuild([1, 2], BASE)


def test_to_dict_round_trip():
    s = PlantSpread(freq_rel=0.02, friction_scale=(0.25, 4.0))
    d = json.loads(json.dumps(s.to_dict()))
    assert PlantSpread(**d) == s
