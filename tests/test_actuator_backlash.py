"""The play operator of eq. (8): loop width, slope, rest inside the gap."""
import numpy as np
import pytest

from actuator import Actuator, ActuatorParameters, play

RHO, B_R, B_L = 1.5, 3e5, -2e5


def _trace(w):
    b = np.empty_like(w)
    prev = 0.0
    for k, wk in enumerate(w):
        prev = play(prev, wk, RHO, B_R, B_L)
        b[k] = prev
    return b


def _triangle(amplitude=1e6, n=4001, periods=2):
    s = np.linspace(0.0, periods, n)
    return amplitude * (2 * np.abs(2 * (s - np.floor(s + 0.5))) - 1)  # starts at -A


def _crossings(w, b, level, rising):
    """Command values where b crosses level, going up (rising) or down (interpolated)."""
    out = []
    for k in range(1, len(b)):
        lo, hi = b[k - 1], b[k]
        if (rising and lo < level <= hi) or (not rising and hi <= level < lo):
            frac = (level - lo) / (hi - lo)
            out.append(w[k - 1] + frac * (w[k] - w[k - 1]))
    return np.array(out)


@pytest.mark.parametrize("level", [-1e5, 0.0, 2.5e5])
def test_loop_width_is_the_gap(level):
    w = _triangle()
    b = _trace(w)
    up = _crossings(w, b, level, rising=True)
    down = _crossings(w, b, level, rising=False)
    assert len(up) >= 2 and len(down) >= 2
    np.testing.assert_allclose(up - down[: len(up)], B_R - B_L, rtol=1e-9)
    np.testing.assert_allclose(up, level / RHO + B_R, rtol=1e-9)


def test_slope_on_moving_branches():
    w = _triangle()
    b = _trace(w)
    moving = np.flatnonzero(np.diff(b) != 0) + 1
    dw = np.diff(w)
    for branch, gap in ((moving[dw[moving - 1] > 0], B_R), (moving[dw[moving - 1] < 0], B_L)):
        slope, intercept = np.polyfit(w[branch], b[branch], 1)
        assert slope == pytest.approx(RHO, rel=1e-9)
        assert intercept == pytest.approx(-RHO * gap, rel=1e-9)


def test_output_rests_while_reversal_stays_inside_gap():
    up = np.linspace(0, 8e5, 50)
    back = np.linspace(8e5, 8e5 - 0.99 * (B_R - B_L), 50)
    again = back[::-1]
    w = np.concatenate([up, back, again])
    b = _trace(w)
    engaged = b[len(up) - 1]
    assert engaged == pytest.approx(RHO * (8e5 - B_R))
    assert np.all(b[len(up) - 1:] == engaged)


def test_leaving_the_gap_downward_follows_left_branch():
    w = np.concatenate([np.linspace(0, 8e5, 50), np.linspace(8e5, -8e5, 200)])
    b = _trace(w)
    np.testing.assert_allclose(b[-1], RHO * (-8e5 - B_L))


def test_play_is_vectorised_and_broadcasts():
    b = play(np.zeros(3), np.array([4e5, 0.0, -4e5]), np.array([1.0, 2.0, 3.0]),
             np.array([3e5, 3e5, 3e5]), np.array([-2e5, -2e5, -2e5]))
    np.testing.assert_array_equal(b, [1e5, 0.0, -6e5])


def test_pass_through_is_exact():
    rng = np.random.default_rng(1)
    params = ActuatorParameters(gap_right=0, gap_left=0, effectiveness=1, fault_amplitude=0)
    commands = rng.normal(scale=1e6, size=(500, 3))
    act = Actuator(params)
    act.reset(0.0, commands[0])
    assert np.array_equal(act.force, commands[0])
    for w in commands[1:]:
        act.step(w, 0.06)
        assert np.array_equal(act.force, w)
        assert np.array_equal(act.backlash, w)
