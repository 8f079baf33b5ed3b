"""What may change mid-run reaches the compiled AFFTC step: the step size, and estimates
set from outside between two steps (the controller's parameters are fixed: see
tests/test_actuator_midrun.py for the list of tunable ones). kernel = 1 beside kernel = 0,
compared at every following step."""
import numpy as np
import pytest

import ckernel
from controller import make_controller
from controller.afftc import KERNEL_SOURCE

pytestmark = pytest.mark.skipif(ckernel.load(KERNEL_SOURCE)[0] is None,
                                reason="no C compiler and no compiled controller kernel")

SCALE = np.array([4.0] * 3 + [0.5] * 3 + [4e-3] * 3 + [1e-3] * 3)
STEPS = [0.06] * 10 + [0.02] * 10 + [0.06, 0.1, 0.03] * 5


def pair(variant, differentiate, params=None):
    made = [make_controller(variant, {**(params or {}), "kernel": k,
                                      "differentiate": differentiate})
            for k in (0.0, 1.0)]
    assert [c.kernel_in_use for c in made] == ["numpy", "compiled"]
    for c in made:
        c.reset(0.0)
    return made


def assert_same(made):
    a, b = (np.r_[c.command, c.monitors()] for c in made)
    np.testing.assert_allclose(b, a, rtol=1e-12, atol=0.0)


@pytest.mark.parametrize("differentiate", [0.0, 1.0])
@pytest.mark.parametrize("variant", ["afftc", "afftc_nonsmooth", "afftc_no_inverse"])
def test_a_new_step_size_mid_run_reaches_the_compiled_step(variant, differentiate):
    made = pair(variant, differentiate)
    rng = np.random.default_rng(23)
    t = 0.0
    for h in STEPS:
        meas = rng.normal(size=12) * SCALE
        for c in made:
            c.step(t, h, meas)
        t += h
        assert_same(made)


@pytest.mark.parametrize("key", ["lambda_hat", "theta_hat", "sigma_hat", "q_hat"])
def test_an_estimate_set_mid_run_reaches_the_compiled_step(key):
    made = pair("afftc", 0.0)
    rng = np.random.default_rng(29)
    new = {"lambda_hat": np.array([0.3, 2.0, 0.7]),
           "theta_hat": np.array([[0.9, 2.5e5, -2.1e5], [1.1, 3.5e5, -2.3e5],
                                  [1.0, 2.2e5, -1.95e5]]),
           "sigma_hat": np.array([0.5, 0.1, 2.0]),
           "q_hat": np.array([2.0, 0.5, 1.5])}[key]
    for k in range(30):
        meas = rng.normal(size=12) * SCALE
        if k == 15:
            before = made[0].state[key].copy()
            for c in made:
                c.state[key] = new.copy()       # a new array, as a user assigns it
        for c in made:
            c.step(0.06 * k, 0.06, meas)
        assert_same(made)
        if k == 15:
            assert not np.allclose(made[0].state[key], before), f"{key} did not move"


@pytest.mark.parametrize("differentiate", [0.0, 1.0])
def test_a_reset_at_a_later_time_mid_run_reaches_the_compiled_step(differentiate):
    """A reset forgets the previous samples: the first step after it, at t0 > 0, has no
    backward difference (zero rates), in both paths."""
    made = pair("afftc", differentiate)
    rng = np.random.default_rng(47)
    for t0 in (0.0, 5.0, 2.5):
        for c in made:
            c.reset(t0)
        for k in range(5):
            meas = rng.normal(size=12) * SCALE
            for c in made:
                c.step(t0 + 0.06 * k, 0.06, meas)
            assert_same(made)


@pytest.mark.parametrize("variant", ["afftc", "afftc_nonsmooth", "afftc_no_inverse"])
def test_a_step_at_an_earlier_time_has_no_rate_in_the_compiled_step(variant):
    """A step at or before the previous one (a host that repeats a step) differentiates
    nothing: pi_rate = 0, in both paths; the nonsmooth inverse then keeps its G_r, the
    smooth one takes 1/2 (elsewhere tanh(P pi_rate) is +-1 to the last bit at the
    default P, so the two inverses agree)."""
    made = pair(variant, 0.0)
    rng = np.random.default_rng(53)
    for t in (0.0, 0.06, 0.12, 0.06, 0.06, 0.18, 0.0, 0.24):
        meas = rng.normal(size=12) * SCALE
        for c in made:
            c.step(t, 0.06, meas)
        assert_same(made)


@pytest.mark.parametrize("j", range(12))
def test_every_non_finite_measurement_is_named_by_the_compiled_step(j):
    from controller import MEASUREMENT_NAMES
    made = pair("afftc", 0.0)
    meas = np.zeros(12)
    for c in made:
        c.step(0.0, 0.06, meas)
    meas[j] = np.inf
    for c in made:
        with pytest.raises(ValueError, match=MEASUREMENT_NAMES[j]):
            c.step(0.06, 0.06, meas)


# a box of its own per direction (the defaults are the same in d, e and f)
BOX = {"slope_min_e": 0.85, "slope_max_e": 1.1, "slope_min_f": 0.9, "slope_max_f": 1.15,
       "gap_right_min_e": 2.3e5, "gap_right_max_e": 3.5e5, "gap_right_max_f": 3.8e5,
       "gap_left_min_e": -2.3e5, "gap_left_max_f": -1.95e5}


@pytest.mark.parametrize("face", ["theta_min", "theta_max"])
def test_estimates_set_on_a_face_of_the_box_mid_run_reach_the_compiled_step(face):
    """theta_hat set on a face of the projection box of eq. (40): a rate pointing out is
    zeroed, one pointing in moves it off the face, in both paths."""
    made = pair("afftc", 0.0, BOX)
    g = made[0].gains
    rng = np.random.default_rng(59)
    for k in range(40):
        meas = rng.normal(size=12) * SCALE * 20.0
        if k % 10 == 5:
            for c in made:
                c.state["theta_hat"] = getattr(g, face).copy()
        for c in made:
            c.step(0.06 * k, 0.06, meas)
        assert_same(made)


@pytest.mark.parametrize("variant", ["afftc", "afftc_nonsmooth", "afftc_no_inverse"])
def test_small_measurements_mid_run_reach_the_compiled_step(variant):
    """Measurements a million millionth of the usual size: pi_rate well below 1 N/s, where
    tanh(P pi_rate) of the smooth inverse is not +-1 and the nonsmooth one still switches
    on its sign."""
    made = pair(variant, 0.0)
    rng = np.random.default_rng(61)
    for k in range(40):
        scale = SCALE * (1e-12 if k >= 10 else 1.0)
        meas = rng.normal(size=12) * scale
        for c in made:
            c.step(0.06 * k, 0.06, meas)
        assert_same(made)
    assert 0.0 < np.abs(made[0].pi_rate).max() < 0.1
