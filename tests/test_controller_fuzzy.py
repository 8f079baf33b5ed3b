"""Fuzzy basis, eqs. (55)-(56), against hand computations."""
import math

import numpy as np
import pytest

from controller import fuzzy_basis, fuzzy_inputs

CENTRES = [-1.0, 0.0, 1.0, 2.0, 3.0]


def hand_basis(a):
    """eq. (56) written out: product of the five memberships exp(-(a_i - c_l)^2), eq. (55),
    for each rule l, divided by the sum over the rules."""
    strengths = []
    for c in CENTRES:
        product = 1.0
        for ai in a:
            product *= math.exp(-(ai - c) ** 2)
        strengths.append(product)
    total = sum(strengths)
    return [x / total for x in strengths]


def test_basis_at_zero_matches_hand_values():
    # a = 0: rule l fires exp(-5 c_l^2): e^-5, 1, e^-5, e^-20, e^-45
    strengths = [math.exp(-5.0), 1.0, math.exp(-5.0), math.exp(-20.0), math.exp(-45.0)]
    total = sum(strengths)
    expected = [x / total for x in strengths]
    eps = fuzzy_basis(np.zeros(5))
    np.testing.assert_allclose(eps, expected, rtol=1e-13)
    assert eps[1] == eps.max() and eps[1] > 0.98      # rule centred at 0 dominates
    np.testing.assert_allclose(eps, hand_basis([0.0] * 5), rtol=1e-13)


def test_basis_at_a_general_point_matches_hand_values():
    a = [0.5, -0.3, 0.2, 1.0, 0.1]
    # by hand: rule c: sum_i (a_i - c)^2 = sum a_i^2 - 2 c S + 5 c^2 with sum a^2 = 1.39, S = 1.5
    exponents = [-(1.39 - 2 * c * 1.5 + 5 * c * c) for c in CENTRES]
    strengths = [math.exp(x) for x in exponents]
    expected = [x / sum(strengths) for x in strengths]
    np.testing.assert_allclose(fuzzy_basis(np.array(a)), expected, rtol=1e-12)
    np.testing.assert_allclose(fuzzy_basis(np.array(a)), hand_basis(a), rtol=1e-12)


def test_vectorised_over_directions_and_sums_to_one():
    rng = np.random.default_rng(1)
    a = rng.normal(scale=3.0, size=(3, 5))
    eps = fuzzy_basis(a)
    assert eps.shape == (3, 5)
    np.testing.assert_allclose(eps.sum(axis=1), 1.0, rtol=1e-14)
    for j in range(3):
        np.testing.assert_allclose(eps[j], hand_basis(list(a[j])), rtol=1e-10)


@pytest.mark.parametrize("scale", [40.0, 1e3, 1e150, -1e150, 1e300])
def test_large_inputs_neither_underflow_nor_divide_zero_by_zero(scale):
    # at |a| = 40 every product exp(-(a - c)^2) is below 1e-3000: a direct evaluation is 0/0
    eps = fuzzy_basis(np.full((3, 5), scale))
    assert np.all(np.isfinite(eps))
    np.testing.assert_allclose(eps.sum(axis=1), 1.0)
    winner = 4 if scale > 0 else 0                    # the outermost rule on that side
    assert np.all(eps[:, winner] > 1.0 - 1e-12)


def test_inputs_layout():
    a = fuzzy_inputs(slope=[1.0, 2.0, 3.0], vel=[4.0, 5.0, 6.0], slope_rate=[7.0, 8.0, 9.0])
    np.testing.assert_array_equal(a, [[1, 2, 3, 4, 7], [1, 2, 3, 5, 8], [1, 2, 3, 6, 9]])


def test_non_finite_input_is_refused():
    with pytest.raises(ValueError, match="finite"):
        fuzzy_basis(np.array([0.0, np.nan, 0.0, 0.0, 0.0]))
