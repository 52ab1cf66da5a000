"""Identification beyond the paper's galvo: shared poles (motor + mirror), complex residues
(non-proportional damping), model-structure verdicts.

The non-proportional structure is ``tests/_chain.py``'s lumped-mass chain (rotor, shaft,
mirror; dampers not proportional to the springs), an independent reference: its FRF is a
dense solve per frequency, its modal truth the state-space eigendecomposition.
"""

import math
import warnings

import numpy as np
import pytest

from _chain import Chain, frf, modal_truth, proportional
from ddff import ModalPlant
from ddff.errors import DDFFInputError
from ddff.frf import FRFData
from ddff.identify import MIN_RIGID_SHARE, IdentificationWarning, _structure_findings, fit_modal
from ddff.twin import GalvoTwin, TwinParams

F = np.arange(200.0, 12000.0, 10.0)


def _chain_fit(chain, **kw):
    h0, h2 = frf(chain, F), frf(chain, F, out=-1)
    data = [FRFData(F, h0), FRFData(F, h2, output_name="y_mir")]
    return fit_modal(data, dead_time_s=0.0, inertia_kgm2=1.0, **kw)


@pytest.mark.parametrize("refine", [True, False])
def test_non_proportional_chain_modal_parameters(refine):
    """Complex residues (Im/Re of the modal constants up to 5 % at the motor, 9 % at the
    mirror): f and zeta within 0.1 %, k within 1 % asked; noise-free data of the exact
    complex-residue form, so measured <= 5.3e-15 (f, zeta, k, mirror k; refine on and off),
    checked to 1e-9 as the rigid-body gain. The s-parts are the truth's c_i w_i / k_i."""
    chain = Chain()
    truth, mirror = modal_truth(chain), modal_truth(chain, out=-1)
    assert np.max(np.abs(truth.im_re)) > 0.02  # the residues really are complex
    res = _chain_fit(chain, refine=refine)
    modes = res.plant.modes
    assert len(modes) == 2
    for i, m in enumerate(modes):
        assert m.freq_hz == pytest.approx(truth.f_hz[i], rel=1e-9)
        assert m.damping == pytest.approx(truth.zeta[i], rel=1e-9)
        assert m.coefficient == pytest.approx(truth.k[i], rel=1e-9)
        assert m.mirror_coefficient == pytest.approx(mirror.k[i], rel=1e-9)
        assert res.outputs[0].coefficients[i] == m.mirror_coefficient
        assert res.s_parts[i] == pytest.approx(truth.c[i] * truth.w[i] / truth.k[i], rel=1e-6)
    assert res.plant.gain == pytest.approx(truth.rigid, rel=1e-9)
    assert res.outputs[0].gain_ratio == pytest.approx(1.0, rel=1e-9)  # one rigid body, seen twice
    assert res.rms_error_modal < 1e-9 and not res.notes


def test_real_residues_on_the_chain_are_refused_and_biased():
    """eq. (1) with real k_i cannot fit complex residues: the misfit finding names the
    way out; forced, the fit is biased (why "complex" is the default)."""
    with pytest.raises(DDFFInputError, match="residues='complex'") as err:
        _chain_fit(Chain(), residues="real")
    assert "\n" not in str(err.value)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = _chain_fit(Chain(), residues="real", force=True)
    assert [w.category for w in caught] == [IdentificationWarning] and res.notes
    truth = modal_truth(Chain())
    zeta_err = max(abs(m.damping / z - 1) for m, z in zip(res.plant.modes, truth.zeta, strict=True))
    assert zeta_err > 1e-3  # measured ~1e-2: beyond the acceptance's 0.1 %


def test_proportional_chain_has_no_s_part():
    """Classical normal modes: real modal constants, so the s-parts vanish (to the fit's
    rounding, 1e-9 asked) and "real" and "complex" agree."""
    chain = proportional(Chain())
    a, b = _chain_fit(chain), _chain_fit(chain, residues="real")
    assert max(abs(x) for x in a.s_parts) < 1e-9
    for ma, mb in zip(a.plant.modes, b.plant.modes, strict=True):
        assert ma.freq_hz == pytest.approx(mb.freq_hz, rel=1e-9)
        assert ma.damping == pytest.approx(mb.damping, rel=1e-8)
        assert ma.coefficient == pytest.approx(mb.coefficient, rel=1e-8)


def _twin_frfs(params):
    twin = GalvoTwin(params)
    f = np.arange(100.0, 10001.0, 10.0)
    mot = FRFData(f, twin.freqresp(f, output="y_mot"), dt_s=twin.dt)
    mir = FRFData(f, twin.freqresp(f, output="y_mir"), dt_s=twin.dt, output_name="y_mir")
    return twin, mot, mir


def test_twin_motor_and_mirror_with_shared_poles():
    """The linear twin's two FRFs, its amplifier lag known: one fit gives the motor's
    eq. (1) and the mirror's coefficients (the twin's mirror_coefficients, 1e-6 asked: the
    data are exact, the twin's lag and ZOH divided out), and the same modes as the motor
    alone (to 1e-6)."""
    params = TwinParams().linear()
    twin, mot, mir = _twin_frfs(params)
    both = fit_modal([mot, mir], known_lag_hz=params.amp_bandwidth_hz)
    alone = fit_modal(mot, known_lag_hz=params.amp_bandwidth_hz)
    # the sampled twin is eq. (1) only up to its discretisation, a model floor (noise-free,
    # deterministic): measured 3.4e-7 and 8.9e-6 (f), 2.4e-4 (zeta), 2.7e-5 (k), 1.5e-4
    # (mirror k); the shared fit against the motor alone: 9.1e-6 (f), 5.5e-5 (k); the
    # mirror's gain ratio 5.4e-5
    for m, true, mc in zip(both.plant.modes, params.modes, params.mirror_coefficients, strict=True):
        assert m.freq_hz == pytest.approx(true.freq_hz, rel=5e-5)  # 8.9e-6 measured: 5x
        assert m.damping == pytest.approx(true.damping, rel=1e-3)
        assert m.coefficient == pytest.approx(true.coefficient, rel=2e-4)
        assert m.mirror_coefficient == pytest.approx(mc, rel=1e-3)
    for a, b in zip(both.plant.modes, alone.plant.modes, strict=True):
        assert a.freq_hz == pytest.approx(b.freq_hz, rel=5e-5)  # 9.1e-6 measured: 5x
        assert a.coefficient == pytest.approx(b.coefficient, rel=3e-4)
    assert both.outputs[0].name == "y_mir" and both.outputs[0].gain_ratio == pytest.approx(1.0, rel=3e-4)
    # the mirror model as the measurement sees it (eq. (1) drops the tiny s-parts): a model
    # floor, measured 4.5e-3
    np.testing.assert_allclose(both.freqresp(mir.freq_hz, output=1), mir.response, rtol=5e-3)
    with pytest.raises(DDFFInputError, match="output must be 0..1"):
        both.freqresp(mir.freq_hz, output=2)


def test_responses_on_different_lines_are_refused():
    params = TwinParams().linear()
    _, mot, mir = _twin_frfs(params)
    other = FRFData(mir.freq_hz[::2], mir.response[::2], output_name="y_mir")
    with pytest.raises(DDFFInputError, match=r"frf\[1\] \(y_mir\).*frequency lines differ"):
        fit_modal([mot, other])
    with pytest.raises(DDFFInputError, match="non-empty list"):
        fit_modal([])


def _grounded(f, noise=0.0, seed=0):
    """A grounded two-mode structure (no rigid body): static compliance at 0 Hz."""
    s = 2j * np.pi * f
    h = np.zeros(f.size, complex)
    for fn, z, k in ((900.0, 0.02, 1.0), (4200.0, 0.01, 0.3)):
        w = 2 * np.pi * fn
        h += k / (s**2 + 2 * z * w * s + w**2)
    rng = np.random.default_rng(seed)
    return h * (1 + noise * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) / math.sqrt(2))


def _weak_rigid(f, share=0.1):
    """The grounded structure plus a rigid body whose ``1/s^2`` term is ``share`` of ``|H|``
    at ``f[0]``: below MIN_RIGID_SHARE (a finding), but a rigid body eq. (1) can carry."""
    s = 2j * np.pi * f
    h = _grounded(f)
    return h + share * abs(h[0]) * (2 * np.pi * f[0]) ** 2 / s**2


@pytest.mark.parametrize("noise", [0.0, 0.01])
def test_grounded_structure_no_rigid_body(noise):
    """No rigid body where eq. (1) requires one: one line naming the figure, not "wrong
    sign or unit". Forced, the finding is warned, but eq. (1) cannot carry the fitted gain:
    noise-free it is 0 to round-off (+-1e-16, its sign the BLAS kernel's), with noise
    negative (-2.1e-6, measured): refused in one line that says why not even force helps."""
    f = np.arange(100.0, 8000.0, 10.0)
    data = FRFData(f, _grounded(f, noise))
    with pytest.raises(DDFFInputError, match="no rigid body found") as err:
        fit_modal(data, dead_time_s=0.0)
    assert "\n" not in str(err.value) and "--force" in str(err.value)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(DDFFInputError, match="no rigid body found") as err:
            fit_modal(data, dead_time_s=0.0, force=True)
    text = str(err.value)
    assert "\n" not in text and "not even force=True (ddff identify: --force)" in text
    if noise == 0.0:
        assert text.startswith("no rigid body found: the fitted rigid-body gain K_sa/J is ")
        assert "zero to round-off" in text and "plant.form = 'tf'" in text
    else:
        assert text.startswith("the fitted rigid-body gain K_sa/J is -") and "(expected > 0)" in text
    assert [w.category for w in caught] == [IdentificationWarning]
    assert "no rigid body found" in str(caught[0].message)


@pytest.mark.parametrize("rel", [-1e-15, 0.0, 1e-15])
def test_grounded_gain_zero_to_round_off_on_both_sides(rel):
    """The grounded structure's fitted gain is 0 to round-off: -1.1e-16 with
    OPENBLAS_CORETYPE=Haswell, +1.2e-17 with the default kernel here (measured; its
    round-off bound from the least squares, 1.9e-12). The data perturbed by 1e-15 on
    either side get the boundary's verdict: the share shown as 0, and forced, the gain
    refused as zero (never "wrong sign", never a plant with k_i = K k_i / 1e-16)."""
    f = np.arange(100.0, 8000.0, 10.0)
    data = FRFData(f, _grounded(f) * (1.0 + rel))
    with pytest.raises(DDFFInputError) as err:
        fit_modal(data, dead_time_s=0.0)
    assert str(err.value).startswith("no rigid body found: at 100 Hz the fitted 1/s^2 term is 0 (to round-off) of |H|")
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        with pytest.raises(DDFFInputError) as err:
            fit_modal(data, dead_time_s=0.0, force=True)
    assert str(err.value).startswith("no rigid body found: the fitted rigid-body gain K_sa/J is ")
    assert "zero to round-off" in str(err.value)


def test_weak_rigid_body_is_forced_into_eq1():
    """A rigid body below MIN_RIGID_SHARE is a finding, but not zero: forced, eq. (1)
    carries it (the gain and k_i = 1 / K of the grounded modes, to 1e-9) with the note."""
    f = np.arange(100.0, 8000.0, 10.0)
    h = _weak_rigid(f)
    with pytest.raises(DDFFInputError, match="no rigid body found: at 100 Hz the fitted 1/s\\^2 term is 0.111"):
        fit_modal(FRFData(f, h), dead_time_s=0.0)
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        res = fit_modal(FRFData(f, h), dead_time_s=0.0, force=True)
    gain = 0.1 * abs(_grounded(f)[0]) * (2 * np.pi * 100.0) ** 2
    assert res.plant.gain == pytest.approx(gain, rel=1e-9)
    assert [m.coefficient for m in res.plant.modes] == pytest.approx([1.0 / gain, 0.3 / gain], rel=1e-9)
    assert len(res.notes) == 1 and res.notes[0].startswith("no rigid body found")


@pytest.mark.parametrize("rel", [-1e-15, 1e-15])
def test_mirror_without_rigid_body_on_both_sides(rel):
    """A further response with no rigid body (the motor's modes, no 1/s^2 term): its gain
    is 0 to round-off and its coefficients k_i = K k_i / K undefined, refused naming it on
    both sides of 0."""
    f = np.arange(100.0, 8000.0, 10.0)
    motor = ModalPlant(dead_time_s=0.0)
    s = 2j * np.pi * f
    grounded = sum(
        1.0 / (s**2 + 2 * m.damping * (2 * np.pi * m.freq_hz) * s + (2 * np.pi * m.freq_hz) ** 2) for m in motor.modes
    )
    data = [FRFData(f, motor.freqresp(f)), FRFData(f, grounded * (1.0 + rel), output_name="y_mir")]
    with pytest.raises(DDFFInputError, match=r"frf\[1\] \(y_mir\): no rigid-body gain fitted: .*zero to round-off"):
        fit_modal(data, dead_time_s=0.0)


def test_non_galvo_response_misfit_verdict():
    """A rigid body behind a third-order real-pole low-pass is not of eq. (1)'s form: the
    vector fit (real poles allowed) fits it, the modal model cannot: an error naming both
    misfits."""
    f = np.arange(100.0, 10000.0, 10.0)
    s = 2j * np.pi * f
    h = ModalPlant(dead_time_s=0.0).freqresp(f) / (1 + s / (2 * np.pi * 1500.0)) ** 3
    with pytest.raises(DDFFInputError, match="times more than the rational") as err:
        fit_modal(FRFData(f, h), dead_time_s=0.0)
    assert "\n" not in str(err.value)


def test_mode_outside_the_band_is_a_finding():
    """The verdict on a mode the polish moved out of the measured band (the function the
    fit calls, on a constructed case: such a fit is hard to provoke on purpose)."""
    f = np.arange(100.0, 1000.0, 10.0)
    s = 2j * np.pi * f
    h = 1e3 / s**2
    modes = np.array([[2 * np.pi * 500.0, 0.01], [2 * np.pi * 95.85e9, 0.01]])
    out = _structure_findings(f, (100.0, 990.0), h, 1e3, modes, (1.0, 1.0, 0.0), "complex")
    assert len(out) == 1 and "9.585e+10 Hz is outside the measured band 100-990 Hz" in out[0]
    # and the rigid-body share at the band's start: 1 for a pure rigid body
    assert not _structure_findings(f, (100.0, 990.0), h, 1e3, modes[:1], (1.0, 1.0, 0.0), "complex")
    assert MIN_RIGID_SHARE < 1.0


@pytest.mark.parametrize("rel", [-1e-15, 1e-15])
def test_structure_verdicts_at_their_thresholds(rel):
    """Each figure within round-off of its threshold gets the boundary's verdict, on both
    sides: a rigid-body share of exactly MIN_RIGID_SHARE is a rigid body, one of exactly
    -MIN_RIGID_SHARE is upside down, a mode at the band's edge is inside it, a misfit of
    exactly 100 times the vector fit's (or of exactly 1 % relative) is no finding. Beyond
    round-off (1e-9) each verdict turns."""
    f = np.arange(100.0, 1000.0, 10.0)
    h = 1e3 / (2j * np.pi * f) ** 2
    band, fit, one = (100.0, 990.0), (1.0, 1.0, 0.0), np.array([[2 * np.pi * 500.0, 0.01]])
    edge = MIN_RIGID_SHARE * (2 * np.pi * 100.0) ** 2 * abs(h[0])  # the gain of share 0.3
    assert not _structure_findings(f, band, h, edge * (1 + rel), one, fit, "complex")
    assert _structure_findings(f, band, h, edge * (1 - 1e-9), one, fit, "complex")[0].startswith("no rigid body")
    with pytest.raises(DDFFInputError, match=r"is -\S+ rad/s\^2/V \(expected > 0\)"):
        _structure_findings(f, band, h, -edge * (1 + rel), one, fit, "complex")
    assert _structure_findings(f, band, h, -edge * (1 - 1e-9), one, fit, "complex")[0].startswith("no rigid body")
    at_edges = np.array([[2 * np.pi * 100.0 * (1 + rel), 0.01], [2 * np.pi * 990.0 * (1 - rel), 0.01]])
    assert not _structure_findings(f, band, h, 1e3, at_edges, fit, "complex")
    assert len(_structure_findings(f, band, h, 1e3, at_edges * [[1 - 1e-9], [1 + 1e-9]], fit, "complex")) == 2
    assert not _structure_findings(f, band, h, 1e3, one, (100.0 * (1 + rel), 1.0, 0.5), "complex")
    assert not _structure_findings(f, band, h, 1e3, one, (1e3, 1.0, 0.01 * (1 + rel)), "complex")
    assert (
        "times more than the rational"
        in _structure_findings(f, band, h, 1e3, one, (100.0 * (1 + 1e-9), 1.0, 0.01 * (1 + 1e-9)), "complex")[0]
    )


@pytest.mark.parametrize("rel", [-1e-15, 0.0, 1e-15])
def test_mode_subsets_judge_a_zero_gain_as_not_positive(rel):
    """Of the candidate subsets, one with a motor gain positive beyond its round-off wins
    (``_keep_modes``). On the negated grounded structure the exact pair (900, 4200 Hz)
    fits with a gain 0 to round-off, whose sign the rounding picks; the pairs with the
    2 kHz candidate fit worse, with positive gains (measured 4.5e-4, 3.3e-2). The zero
    gain is not positive on either side: the better of those wins, every time."""
    from ddff.identify import _keep_modes
    from ddff.vectfit import PoleVerdict

    f = np.arange(100.0, 8000.0, 10.0)
    s = 2j * np.pi * f

    def mode(fn, z):
        w = 2 * np.pi * fn
        return PoleVerdict(complex(-z * w, w * math.sqrt(1 - z * z)), fn, z, 1.0, True, "")

    h = np.atleast_2d(-_grounded(f) * (1.0 + rel))
    mask, out = _keep_modes(
        (mode(900.0, 0.02), mode(2000.0, 0.05), mode(4200.0, 0.01)), 2, s, h, np.ones(h.shape), True
    )
    assert mask.tolist() == [True, True, False] and out[2].reason == "not among the best n_modes=2"


def test_unit_weights_and_settings_reach_the_fit():
    """weights="unit" fits absolute error (the misfit is then in the response's unit);
    n_iter, max_damping, min_contribution reach the vector fit and the pole tests."""
    true = ModalPlant()
    f = np.arange(100.0, 10e3, 10.0)
    data = FRFData(f, true.freqresp(f))
    res = fit_modal(data, weights="unit", n_iter=5)
    assert [round(m.freq_hz, 6) for m in res.plant.modes] == [2925.0, 6053.0]
    assert res.vf.iterations <= 5
    strict = fit_modal(data, min_contribution=0.9, n_modes=None, force=True)
    assert all(v.contribution >= 0.9 for v in strict.verdicts if v.is_mode)
    with pytest.raises(DDFFInputError, match="weights must be one of relative, unit"):
        fit_modal(data, weights="equal")
    with pytest.raises(DDFFInputError, match="residues must be one of complex, real"):
        fit_modal(data, residues="imaginary")


def _cli(argv):
    from ddff.cli import main

    return main(argv)


def test_cli_identify_motor_and_mirror(tmp_path, capsys):
    """``ddff identify --frf motor --frf mirror``: shared poles, the mirror's coefficients
    written as mirror_coefficient (read back by the config, used by the axis twin), the new
    flags reaching the fit; a grounded structure refused in one line, accepted with --force."""
    from ddff.config import load_config
    from ddff.frf import write_frf

    cfg_path = tmp_path / "axis.toml"
    assert _cli(["init", str(cfg_path)]) == 0
    params = TwinParams().linear()
    _, mot, mir = _twin_frfs(params)
    write_frf(tmp_path / "mot.csv", mot)
    write_frf(tmp_path / "mir.csv", mir)
    out = tmp_path / "identified.toml"
    argv = ["identify", "--config", str(cfg_path), "--frf", str(tmp_path / "mot.csv")]
    argv += ["--frf", str(tmp_path / "mir.csv"), "--out", str(out), "--known-lag-hz", str(params.amp_bandwidth_hz)]
    flags = ["--pairs", "5", "--n-iter", "40", "--weights", "relative", "--min-contribution", "0.04"]
    assert _cli(argv + flags + ["--max-damping", "0.15"]) == 0
    printed = capsys.readouterr().out
    assert "2 responses with shared poles" in printed and "y_mir: gain" in printed
    cfg = load_config(out)
    got = [m.mirror_coefficient for m in cfg.plant.modes]
    assert got == pytest.approx(list(params.mirror_coefficients), rel=1e-3)  # measured 1.5e-4, as above
    assert "mirror_coefficient: from" in out.read_text()
    from ddff.axis_twin import axis_twin

    twin = axis_twin(cfg.plant, cfg.dt)  # the axis twin's mirror follows the identified coefficients
    assert twin.params.mirror_coefficients == pytest.approx(tuple(got), rel=1e-12)
    capsys.readouterr()
    assert _cli(argv + ["--pairs", "0"]) == 2
    err = capsys.readouterr().err
    assert "--pairs must be" in err and err.count("\n") == 1
    with pytest.raises(SystemExit):
        _cli(argv + ["--weights", "equal"])
    # a grounded structure: refused in one line, nothing written; with --force too, as its
    # gain is 0 to round-off (whatever sign the BLAS kernel gives it) and eq. (1) divides by it
    f = np.arange(100.0, 8000.0, 10.0)
    write_frf(tmp_path / "grounded.csv", FRFData(f, _grounded(f)))
    out2 = tmp_path / "grounded.toml"
    bad = ["identify", "--config", str(cfg_path), "--frf", str(tmp_path / "grounded.csv"), "--out", str(out2)]
    bad += ["--dead-time", "0"]
    capsys.readouterr()
    assert _cli(bad) == 2
    err = capsys.readouterr().err
    assert "no rigid body found" in err and "--force" in err and err.count("\n") == 1
    assert not out2.exists()
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        assert _cli(bad + ["--force"]) == 2
    err = capsys.readouterr().err.splitlines()[-1]
    assert "no rigid body found: the fitted rigid-body gain" in err and "zero to round-off" in err
    assert "not even force=True (ddff identify: --force)" in err and not out2.exists()
    # a weak rigid body (1/s^2 at 0.11 of |H|): a finding, written with --force and a note
    write_frf(tmp_path / "weak.csv", FRFData(f, _weak_rigid(f)))
    weak = ["identify", "--config", str(cfg_path), "--frf", str(tmp_path / "weak.csv"), "--out", str(out2)]
    weak += ["--dead-time", "0"]
    assert _cli(weak) == 2 and not out2.exists()
    capsys.readouterr()
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        code = _cli(weak + ["--force"])
    assert code == 0 and out2.exists() and "note: no rigid body found" in capsys.readouterr().out


def test_cli_identify_frf_to_100_ghz_is_refused_not_a_crash(tmp_path, capsys):
    """ddff 0.1 asked numpy for 16 GiB here (the dead-time grid over a band reaching
    ~100 GHz): now one line naming the band and the ways out, exit 2, no output."""
    from ddff.frf import write_frf

    cfg_path = tmp_path / "axis.toml"
    assert _cli(["init", str(cfg_path)]) == 0
    f = np.geomspace(100.0, 1e11, 5000)
    write_frf(tmp_path / "wide.csv", FRFData(f, ModalPlant().freqresp(f)))
    out = tmp_path / "o.toml"
    capsys.readouterr()
    code = _cli(["identify", "--config", str(cfg_path), "--frf", str(tmp_path / "wide.csv"), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "--dead-time" in err and "--band-hz" in err
    assert not out.exists()
