"""Bases Psi(z) of eq. (2): data matrices against filtering, FIR maps, DC rows."""

import control
import numpy as np
import pytest
from scipy import signal

from ddff import DDFFInputError, DiscreteTF
from ddff.basis import as_basis, custom_basis, difference_basis, fir_basis

DT = 20e-6
X = np.random.default_rng(3).standard_normal(64)


def _by_filtering(basis, x):
    # independent reference: filter x through each basis function with lfilter
    cols = []
    for i in range(basis.size):
        e = np.zeros(basis.size)
        e[i] = 1.0
        f = basis.tf(e, DT)
        cols.append(signal.lfilter(f.num, f.den, x))
    return np.column_stack(cols)


@pytest.mark.parametrize("make", [fir_basis, difference_basis])
def test_apply_equals_filtering(make):
    b = make(5)
    np.testing.assert_allclose(b.apply(X), _by_filtering(b, X), atol=1e-12)


def test_difference_basis_has_fir_span_and_dc_row():
    b = difference_basis(4)
    t = b.fir_map
    # (1 - z^-1)^i taps are signed binomial coefficients; the map is unit lower... invertible
    np.testing.assert_array_equal(t[:, 2], [1, -2, 1, 0, 0])
    assert abs(np.linalg.det(t)) == 1.0
    np.testing.assert_array_equal(b.dc_gains(), [1, 0, 0, 0, 0])
    np.testing.assert_array_equal(fir_basis(4).dc_gains(), np.ones(5))


def test_custom_basis_from_control_and_errors():
    filters = [
        control.tf([1.0], [1.0], DT),
        control.tf([1.0, -0.5], [1.0, 0.0], DT),
        DiscreteTF([0, 1.0], [1.0, -0.2], DT),
    ]
    b = custom_basis(filters, dt=DT)
    assert b.size == 3
    np.testing.assert_allclose(b.apply(X), _by_filtering(b, X), atol=1e-12)
    np.testing.assert_allclose(b.dc_gains(), [1.0, 0.5, 1.25])
    with pytest.raises(DDFFInputError, match="basis\\[0\\]"):
        custom_basis([control.tf([1.0], [1.0], 1e-3)], dt=DT)
    with pytest.raises(DDFFInputError, match="basis"):
        as_basis("chebyshev", 3, DT)


@pytest.mark.parametrize("rel", [-1e-15, 1e-15])
def test_custom_dc_gains_zero_to_round_off_are_zero(rel):
    """A custom basis filter whose numerator sums to 0 to round-off (``0.3 - 0.1 - 0.2``
    is 5.6e-17) has DC gain 0, so ``Psi(1)`` holds an exact 0 for it: the constraint
    ``F_a(1) = 0`` is then exactly the one the filters define (a rounding residue made
    it a constraint in a random direction) and a single such filter leaves its parameter
    free, as a difference filter does."""
    diff = DiscreteTF([0.3 * (1 + rel), -0.1, -0.2], [1.0], DT)
    b = custom_basis([diff, DiscreteTF([0.0, 1.0], [1.0], DT)], dt=DT)
    assert b.dc_gains().tolist() == [0.0, 1.0]
    from ddff.additive import _resolve_basis

    assert _resolve_basis([diff], None, DT).dc_gains().tolist() == [0.0]  # not "no free parameter"
