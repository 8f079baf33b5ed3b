"""The integer time arithmetic where doubles are not exact: 3 x 0.1, t0 != 0, large k."""
import math

import numpy as np
import pytest

from ssp.cosim import timeline
from ssp.cosim.timeline import communication_points, step_index
from ssp.errors import UserError


def test_points_are_rounded_once_where_a_float_product_is_not():
    assert 3 * 0.1 == 0.30000000000000004 and 0.1 + 0.1 + 0.1 == 3 * 0.1
    assert communication_points(0.0, 0.1, 3).tolist() == [0.0, 0.1, 0.2, 0.3]


def test_a_nonzero_start_is_added_exactly():
    assert 0.1 + 0.2 == 0.30000000000000004
    assert communication_points(0.1, 0.2, 2).tolist() == [0.1, 0.3, 0.5]
    assert communication_points(-0.3, 0.1, 3).tolist() == [-0.3, -0.2, -0.1, 0.0]


@pytest.mark.parametrize("t0, h, a, b, d", [(0.0, 0.1, 0, 1, 10), (1000.1, 0.01, 100010, 1, 100),
                                          (0.0, 0.06, 0, 3, 50)])
def test_every_point_of_a_long_run_is_the_double_nearest_to_t0_plus_k_h(t0, h, a, b, d):
    """t0 = a / d, h = b / d: t_k for k up to 10^5 is the correctly rounded (a + b k) / d
    (integers exact in doubles, one division); a float t0 + k h misses thousands."""
    n = 100_000
    t = communication_points(t0, h, n)
    k = np.arange(n + 1)
    assert np.array_equal(t, (a + b * k) / d)
    assert np.count_nonzero(t != t0 + k * h) > 1000
    assert np.all(np.diff(t) > 0)


@pytest.mark.parametrize("time, h, k", [
    (0.54, 0.06, 9),      # 0.54 / 0.06 = 9.000000000000002 in doubles: ceil would say 10
    (2.1, 0.3, 7),        # 7.000000000000001
    (0.3, 0.1, 3),        # 2.9999999999999996
    (2.3, 0.1, 23),       # 22.999999999999996
    (0.55, 0.06, 10),     # between t_9 and t_10: the next point
    (0.0, 0.06, 0),
    (123456.7, 0.1, 1234567),
    (123456.71, 0.1, 1234568),
])
def test_step_index_is_the_first_point_not_before_the_time(time, h, k):
    assert step_index(time, h, 2_000_000, "w") == k


def test_float_division_would_get_these_wrong():
    assert math.ceil(0.54 / 0.06) == 10 and math.ceil(2.1 / 0.3) == 8
    assert math.floor(0.3 / 0.1) == 2


def test_a_time_at_or_past_the_end_is_an_error_naming_the_place():
    assert step_index(0.2, 0.1, 3, "w") == 2
    with pytest.raises(UserError) as error:
        step_index(0.21, 0.1, 3, "s.json: event 2")
    assert str(error.value) == ("s.json: event 2: t = 0.21 s lies outside the run (the last "
                                "step starts at 0.2 s, the run ends at 0.3 s)")
    with pytest.raises(UserError, match="the last step starts at 0.3 s, the run ends at 0.4 s"):
        step_index(0.4, 0.1, 4, "w")


def test_the_module_docstring_claims_hold():
    doc = " ".join(timeline.__doc__.split())
    for claim, value in [("3 * 0.1 = 0.30000000000000004", 3 * 0.1),
                         ("0.3 / 0.1 = 2.9999999999999996", 0.3 / 0.1)]:
        assert claim in doc
        assert repr(value) == claim.split(" = ")[1]
    assert "t_3 = 0.3" in doc and communication_points(0.0, 0.1, 3)[3] == 0.3
    assert "0.1 + 0.1 + 0.1 is the same" in doc and 0.1 + 0.1 + 0.1 == 3 * 0.1
    assert "0.3 s at h = 0.1 s is step 3" in doc and step_index(0.3, 0.1, 9, "w") == 3
    # libcosim's integer nanoseconds: t = k * 100 000 000 ns, to seconds by one division
    k = np.arange(100_001)
    assert np.array_equal((k * 100_000_000) / 1e9, communication_points(0.0, 0.1, 100_000))
