"""The DOP853 tableau the kernel integrates with (cpod.sim._dop853_tableau)."""

import numpy as np
import pytest

from cpod.sim import _dop853_tableau as tableau
from cpod.sim import dop853


def test_the_tableau_is_scipys_bit_for_bit():
    scipys = pytest.importorskip("scipy.integrate._ivp.dop853_coefficients")
    for name in ("A", "B", "C", "D", "E3", "E5"):
        ours, theirs = getattr(tableau, name), np.ascontiguousarray(getattr(scipys, name))
        assert ours.shape == theirs.shape and ours.dtype == theirs.dtype, name
        assert np.array_equal(ours.view(np.uint64), theirs.view(np.uint64)), name
    assert (tableau.N_STAGES, tableau.N_STAGES_EXTENDED, tableau.INTERPOLATOR_POWER) == (
        scipys.N_STAGES,
        scipys.N_STAGES_EXTENDED,
        scipys.INTERPOLATOR_POWER,
    )


def test_the_tableau_is_an_explicit_8th_order_method():
    """Each stage sits where its weights say (c_i = sum_j a_ij, a strictly lower
    triangular A), the weights integrate polynomials of degree < 8 exactly
    (sum_i b_i c_i^(k-1) = 1/k, k = 1..8) and not degree 8, and both error
    estimates vanish on constants."""
    a, b, c = tableau.A, tableau.B, tableau.C
    n = tableau.N_STAGES
    assert np.all(np.triu(a) == 0.0)
    assert np.allclose(a.sum(axis=1), c, rtol=0, atol=4e-15)
    for k in range(1, 9):
        assert abs(np.sum(b * c[:n] ** (k - 1)) - 1 / k) < 1e-15, k
    assert abs(np.sum(b * c[:n] ** 8) - 1 / 9) > 1e-6
    assert abs(tableau.E3.sum()) < 1e-15 and abs(tableau.E5.sum()) < 1e-15


def test_the_kernel_uses_this_tableau():
    assert dop853.A is tableau.A and dop853.D is tableau.D
    assert (dop853.N_STAGES, dop853.N_DENSE) == (tableau.N_STAGES, tableau.INTERPOLATOR_POWER)
