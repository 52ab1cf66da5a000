"""Cross-checks of the lumped-mass chain fixture ``tests/_chain.py`` (independent of ddff).

The fixture is the exact reference for identification tests, so each of its two routes
(the dense second-order solve :func:`_chain.frf` and the state-space eigendecomposition
:func:`_chain.modal_truth`) is checked against the other and against third-party
state-space tools (scipy.signal, python-control). Every tolerance states why it is what it is.
"""

from __future__ import annotations

import itertools
import warnings

import control
import numpy as np
import pytest
import scipy.signal as sg

from _chain import Chain, frf, modal_truth, proportional, state_space

DEFAULT = Chain()
PROP = proportional(DEFAULT)
# 1 Hz .. 20 kHz, ~190 points a decade (about 2 per half-power bandwidth at 6 kHz), plus the
# resonances themselves
FREQ = np.union1d(np.logspace(0.0, np.log10(20e3), 801), modal_truth(DEFAULT).f_hz)
PAIRS = list(itertools.product(range(DEFAULT.n), repeat=2))


def _partial_fractions(t, freq_hz):
    """Rigid 1/(M_tot s^2) plus conjugate pole pairs, straight from poles and residues."""
    s = 2j * np.pi * np.asarray(freq_hz)[:, None]
    r, p = t.residues, t.poles
    flex = r / (s - p) + np.conj(r) / (s - np.conj(p))
    return t.rigid / s[:, 0] ** 2 + flex.sum(axis=1)


def _rel(a, b):
    return np.max(np.abs(a - b) / np.abs(b))


# --- 1. partial fractions from the eigendecomposition == dense solve ---------------------------


@pytest.mark.parametrize("chain", [DEFAULT, PROP], ids=["nonprop", "prop"])
@pytest.mark.parametrize("inp,out", PAIRS)
def test_partial_fractions_equal_dense_solve(chain, inp, out):
    # An exact identity, so only rounding is left: the dense solve (relative coordinates) is
    # good to ~1e-13; the pole-pair sum cancels down to the 1/s^(2 n) roll-off of the
    # non-collocated FRFs above the last mode, (20 kHz / 6 kHz)^4 ~ 100 times eps. Seen:
    # <= 3e-12. 1e-10 leaves margin without hiding a wrong residue (that would be >= 1e-6).
    t = modal_truth(chain, inp=inp, out=out)
    h = frf(chain, FREQ, inp=inp, out=out)
    assert _rel(_partial_fractions(t, FREQ), h) < 1e-10
    # the same model in the eq.-(1)-with-s-part form K [1/s^2 + sum (c s + k)/(s^2 + 2 zeta w s + w^2)]
    assert _rel(t.response(FREQ), h) < 1e-10


def test_dense_solve_in_absolute_coordinates():
    # frf() solves in relative coordinates; the plain (-w^2 M + j w C + K) x = e_inp in absolute
    # coordinates must give the same answer up to its own rounding, eps * cond(D) with
    # cond ~ k / (M_tot w^2) ~ 1e7 at 1 Hz (seen 2e-9), far below 1 Hz it would be worse.
    m, c, k = DEFAULT.mass_matrix(), DEFAULT.damping_matrix(), DEFAULT.stiffness_matrix()
    w = 2 * np.pi * FREQ
    x = np.linalg.solve(-(w**2)[:, None, None] * m + 1j * w[:, None, None] * c + k, np.eye(DEFAULT.n)[None])
    for inp, out in PAIRS:
        assert _rel(x[:, out, inp], frf(DEFAULT, FREQ, inp=inp, out=out)) < 1e-8


# --- 2. third-party state-space routes == dense solve ------------------------------------------


@pytest.mark.parametrize("chain", [DEFAULT, PROP], ids=["nonprop", "prop"])
@pytest.mark.parametrize("inp,out", PAIRS)
def test_state_space_tools_equal_dense_solve(chain, inp, out):
    a, b, c, d = state_space(chain, inp=inp, out=out)
    h = frf(chain, FREQ, inp=inp, out=out)
    hi = FREQ >= 100.0
    w = 2 * np.pi * FREQ

    # scipy.signal.ss2tf -> polynomial evaluation. The defective double eigenvalue 0 of A makes
    # the s^1 and s^0 denominator coefficients ~1e-13 instead of 0, a spurious ~1e-9 relative
    # error at 1 Hz that falls as 1/f^2 (seen 1.3e-9); above 100 Hz only the polynomial
    # cancellation of the non-collocated roll-off is left (seen 1.9e-10).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sg.BadCoefficients)
        num, den = sg.ss2tf(a, b, c, d)
        _, h_tf = sg.freqs(num[0], den, worN=w)
    assert _rel(h_tf, h) < 1e-8
    assert _rel(h_tf[hi], h[hi]) < 1e-9

    # python-control: C (sI - A)^-1 B + D in absolute coordinates, eps * cond ~ 1e-10 at 1 Hz
    # (seen 1.1e-10), <= 4e-11 above 100 Hz.
    h_ct = np.asarray(control.ss(a, b, c, d)(1j * w)).ravel()
    assert _rel(h_ct, h) < 1e-9
    assert _rel(h_ct[hi], h[hi]) < 1e-10


# --- 3. the default chain is non-proportional, the proportional variant is not ---------------


def test_default_is_non_proportional():
    t = modal_truth(DEFAULT)
    # complex modes: the modal constants A_i = 2 j Im(p_i) r_i are not real; 1 % .. 10 % is the
    # regime asked for (visible in an identification, but a small perturbation of eq. (1));
    # measured 5.1 %
    assert 0.01 < np.max(np.abs(t.im_re)) < 0.10
    assert np.all(np.abs(t.c * t.w) > 1e-3)  # a real s-part in every flexible term

    m, c, k = DEFAULT.mass_matrix(), DEFAULT.damping_matrix(), DEFAULT.stiffness_matrix()
    # least squares C ~ alpha M + beta K leaves most of C unexplained (seen 0.81); for a
    # proportional C it would be 0 to rounding
    basis = np.column_stack([m.ravel(), k.ravel()])
    coef, *_ = np.linalg.lstsq(basis, c.ravel(), rcond=None)
    assert np.linalg.norm(c.ravel() - basis @ coef) / np.linalg.norm(c) > 0.5
    # Caughey-O'Kelly: classical normal modes iff C M^-1 K = K M^-1 C (seen 0.73 relative)
    mi = np.linalg.inv(m)
    assert np.linalg.norm(c @ mi @ k - k @ mi @ c) / np.linalg.norm(c @ mi @ k) > 0.1


def test_proportional_variant_has_real_modal_constants():
    m, c, k = PROP.mass_matrix(), PROP.damping_matrix(), PROP.stiffness_matrix()
    mi = np.linalg.inv(m)
    assert np.linalg.norm(c @ mi @ k - k @ mi @ c) <= 1e-14 * np.linalg.norm(c @ mi @ k)
    for inp, out in PAIRS:
        t = modal_truth(PROP, inp=inp, out=out)
        # classical normal modes: r_i purely imaginary, A_i = phi_out phi_inp / m_i real, no
        # s-part; rounding of the eigenvectors alone (seen 2e-15)
        assert np.max(np.abs(t.im_re)) < 1e-10
        assert np.max(np.abs(t.c * t.w)) < 1e-10
        # stiffness-proportional damping: zeta_i = beta w_i / 2
        beta = PROP.dampers[0] / PROP.springs[0]
        np.testing.assert_allclose(t.zeta, beta * t.w / 2, rtol=1e-12)
    with pytest.raises(ValueError):
        proportional(DEFAULT, alpha=1.0)


def test_default_is_galvo_like():
    t = modal_truth(DEFAULT)
    assert t.f_hz.size == 2
    # the chain's parameters were chosen for modes near 3 and 6 kHz (docstring of Chain):
    # measured 3004.0 and 6002.7 Hz, 1.3e-3 and 4.5e-4 relative, a property of the rounded
    # parameters, not an error; 2e-3 pins them there
    np.testing.assert_allclose(t.f_hz, [3000.0, 6000.0], rtol=2e-3)
    # the lightly damped regime of a galvo (measured 2.27 % and 1.18 %)
    assert np.all((t.zeta > 0.005) & (t.zeta < 0.05))


# --- 4. rigid-body coefficient and other exact properties -------------------------------------


@pytest.mark.parametrize("inp,out", PAIRS)
def test_rigid_body_coefficient(inp, out):
    t = modal_truth(DEFAULT, inp=inp, out=out)
    # exact: 1/s^2 coefficient of a free-free chain is 1/M_tot for any pair; from T^-1 B of
    # the eigenbasis, so rounding only (seen <= 4e-16)
    assert abs(t.rigid * DEFAULT.total_mass - 1.0) < 1e-12
    # C 1 = 0 means no 1/s term; |K1 / s| against |K / s^2| at the first mode (seen 1e-15)
    assert abs(t.rigid_s1) * t.w[0] < 1e-12 * t.rigid


@pytest.mark.parametrize("inp,out", PAIRS)
def test_high_frequency_limits(inp, out):
    # H = e_out^T (s^2 M + s C + K)^-1 e_inp -> delta_(inp,out) / (m_inp s^2): the residues of
    # all poles sum to 0 and lim s^2 H is the local mass. A check of the residues against the
    # mass matrix alone (relative rounding of the eigenvectors, seen <= 1e-15).
    t = modal_truth(DEFAULT, inp=inp, out=out)
    assert abs(np.sum(t.a) + t.rigid_s1) < 1e-12 * t.rigid / t.w[0]
    lim = t.rigid + np.sum(t.b - 2 * t.zeta * t.w * t.a)
    assert abs(lim - (inp == out) / DEFAULT.masses[inp]) < 1e-12 * t.rigid


def test_reciprocity_and_shapes():
    # M, C, K symmetric -> H_ij = H_ji (rounding of the solve)
    h = frf(DEFAULT, FREQ, inp=0, out=[0, 1, -1])
    assert h.shape == (3, FREQ.size)
    np.testing.assert_allclose(h[2], frf(DEFAULT, FREQ, inp=-1, out=0), rtol=1e-12)
    np.testing.assert_allclose(modal_truth(DEFAULT, out=2).k, modal_truth(DEFAULT, inp=2).k, rtol=1e-12)
    assert frf(DEFAULT, 1000.0).shape == ()
    assert frf(DEFAULT, np.ones((2, 3)), out=np.array([0, 2])).shape == (2, 2, 3)
    with pytest.raises(ValueError):
        frf(DEFAULT, [0.0, 1.0])
    with pytest.raises(IndexError):
        frf(DEFAULT, 1.0, out=3)


def test_chain_validation():
    with pytest.raises(ValueError):
        Chain(masses=(1.0,), springs=(), dampers=())
    with pytest.raises(ValueError):
        Chain(masses=(1.0, 1.0), springs=(1.0, 1.0), dampers=(0.0,))
    with pytest.raises(ValueError):
        Chain(masses=(1.0, -1.0), springs=(1.0,), dampers=(0.0,))
    four = Chain(masses=(1.0, 0.5, 0.5, 0.3), springs=(4e8, 2e8, 1e8), dampers=(10.0, 1.0, 100.0))
    assert modal_truth(four).f_hz.size == 3
    assert _rel(modal_truth(four).response(FREQ), frf(four, FREQ)) < 1e-10
    # non-collocated across 3 springs the FRF rolls off as 1/s^8 while each term is ~1/s^2, so
    # above the last mode (6.4 kHz) the pole-pair sum cancels (seen 2e-9 at 20 kHz): compare
    # up to 10 kHz only (seen 1e-12)
    lo = FREQ <= 10e3
    assert _rel(modal_truth(four, out=-1).response(FREQ[lo]), frf(four, FREQ[lo], out=-1)) < 1e-10
