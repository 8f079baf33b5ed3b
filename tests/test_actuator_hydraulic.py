"""Actuator chain: faults (eq. (16)), lag, saturation, stuck, step rules, directions."""
import io
import pathlib
import tokenize

import numpy as np
import pytest

import actuator
from actuator import Actuator, ActuatorParameters

IDEAL = dict(gap_right=0.0, gap_left=0.0, effectiveness=1.0, fault_amplitude=0.0)


def run(params, commands, h, t0=0.0, changes=None):
    """Times, forces and backlash outputs at every communication point (reset included).

    ``changes`` maps a step index k to parameters set just before step k.
    """
    act = Actuator(params)
    act.reset(t0, commands[0])
    ts, us, bs = [act.t], [act.force], [act.backlash]
    for k, w in enumerate(commands[1:]):
        if changes and k in changes:
            act.set_parameters(changes[k])
        act.step(w, h)
        ts.append(act.t)
        us.append(act.force)
        bs.append(act.backlash)
    return np.array(ts), np.array(us), np.array(bs)


def sine_commands(n, h, amplitude=8e5):
    t = np.arange(n) * h
    return amplitude * np.column_stack([np.sin(0.3 * t), np.cos(0.2 * t), np.sin(0.5 * t + 1)])


# -- faults, eq. (16) ------------------------------------------------------------------
def test_effectiveness_and_floating_fault_start_times():
    h = 0.06
    eta, A, om = np.array([0.5, 0.3, 0.8]), np.array([100.0, 250.0, -40.0]), np.array([1, 2, 0.5])
    eta_start, fault_start = np.array([3.0, 6.0, 0.0]), np.array([9.0, 1.5, 4.0])
    params = ActuatorParameters(effectiveness=eta, effectiveness_start=eta_start,
                                fault_amplitude=A, fault_frequency=om, fault_start=fault_start)
    cmd = sine_commands(250, h)
    t, u, b = run(params, cmd, h)
    healthy_t, healthy_u, healthy_b = run(ActuatorParameters(effectiveness=1.0,
                                                             fault_amplitude=0.0), cmd, h)
    np.testing.assert_array_equal(b, healthy_b)            # faults act after the backlash
    np.testing.assert_array_equal(healthy_u, healthy_b)
    tt = t[:, None]
    before = (tt < eta_start) & (tt < fault_start)
    assert before.any() and (~before).any()
    np.testing.assert_array_equal(u[before], b[before])    # nothing before the start times
    expected = (np.where(tt >= eta_start, eta, 1.0) * b
                + np.where(tt >= fault_start, A * np.sin(om * tt), 0.0))
    np.testing.assert_allclose(u, expected, rtol=0, atol=1e-9)


def test_paper_defaults_are_eq16():
    h = 0.06
    t, u, b = run(ActuatorParameters(), sine_commands(300, h), h)
    np.testing.assert_allclose(u, 0.5 * b + 100 * np.sin(t)[:, None], rtol=0, atol=1e-9)


def test_effectiveness_change_mid_run():
    h = 0.06
    cmd = sine_commands(200, h)
    late = ActuatorParameters(fault_amplitude=0.0, effectiveness=(0.5, 0.2, 1.0))
    t, u, b = run(ActuatorParameters(fault_amplitude=0.0, effectiveness=1.0), cmd, h,
                  changes={100: late})
    np.testing.assert_array_equal(u[:101], b[:101])
    np.testing.assert_allclose(u[101:], b[101:] * [0.5, 0.2, 1.0], rtol=1e-15)


def test_lag_time_constant_change_mid_run():
    """T_lag 0.4 s -> 2.0 s at h = 0.06 s, then a unit step of the command: the response is
    1 - exp(-k h / 2.0) after k steps (0.0296 after one), not that of the old T
    (1 - exp(-0.06 / 0.4) = 0.139): the decay factor follows T, not only h."""
    h, n = 0.06, 100
    cmd = np.zeros((n + 41, 3))
    cmd[n + 1:] = 1e6
    slow = ActuatorParameters(lag_time_constant=(2.0, 0.4, 1.0), **IDEAL)
    t, u, b = run(ActuatorParameters(lag_time_constant=0.4, **IDEAL), cmd, h,
                  changes={n: slow})
    np.testing.assert_array_equal(u[:n + 1], 0.0)
    k = np.arange(1, 41)[:, None]
    expected = 1e6 * (1.0 - np.exp(-k * h / np.array([2.0, 0.4, 1.0])))
    np.testing.assert_allclose(u[n + 1:], expected, rtol=1e-12)
    assert u[n + 1, 0] == pytest.approx(29554.46645, rel=1e-9)


# -- lag ---------------------------------------------------------------------------------
@pytest.mark.parametrize("h", [0.001, 0.06, 0.37, 1.0])
@pytest.mark.parametrize("T", [0.05, 0.8, 2.5])
def test_lag_step_response_is_exact(h, T):
    n = int(round(6 * max(T, h) / h)) + 1
    cmd = np.ones((n, 3))
    cmd[0] = 0.0
    t, u, _ = run(ActuatorParameters(lag_time_constant=T, **IDEAL), cmd, h)
    expected = 1.0 - np.exp(-t / T)
    for j in range(3):
        np.testing.assert_allclose(u[:, j], expected, rtol=0, atol=1e-6)
    assert u[0, 0] == 0.0 and u[1, 0] > 0.0


def test_lag_starts_at_rest_on_reset():
    act = Actuator(ActuatorParameters(lag_time_constant=1.0, **IDEAL))
    act.reset(0.0, (5.0, -2.0, 1.0))
    np.testing.assert_array_equal(act.force, [5.0, -2.0, 1.0])
    act.step((5.0, -2.0, 1.0), 0.5)
    np.testing.assert_allclose(act.force, [5.0, -2.0, 1.0], rtol=1e-15)


def test_tiny_lag_is_the_ideal_limit():
    act = Actuator(ActuatorParameters(lag_time_constant=1e-300, **IDEAL))
    act.step((3.0, 4.0, 5.0), 0.06)
    np.testing.assert_array_equal(act.force, [3.0, 4.0, 5.0])


# -- saturation --------------------------------------------------------------------------
def test_saturation_clips_at_the_limit():
    h = 0.06
    limit = np.array([1e5, 2e5, 5e4])
    cmd = sine_commands(400, h, amplitude=1e6)
    params = ActuatorParameters(force_limit=limit, **IDEAL)
    _, u, b = run(params, cmd, h)
    assert np.all(np.abs(u) <= limit)
    np.testing.assert_array_equal(u, np.clip(b, -limit, limit))
    assert np.any(u == limit) and np.any(u == -limit) and np.any(np.abs(u) < limit)


# -- stuck -------------------------------------------------------------------------------
def test_stuck_holds_the_output_from_its_start():
    h = 0.06
    start = np.array([5.0, 7.3, 0.0])
    cmd = sine_commands(300, h, amplitude=1e6)
    base = ActuatorParameters(lag_time_constant=0.4, force_limit=6e5)
    t, healthy, _ = run(base, cmd, h)
    _, u, _ = run(base.replace(stuck=1.0, stuck_start=start), cmd, h)
    for j in range(3):
        k = np.flatnonzero(t >= start[j])[0]   # first communication point at/after start
        np.testing.assert_array_equal(u[:k, j], healthy[:k, j])
        assert np.all(u[k:, j] == healthy[k, j])
        assert np.ptp(healthy[k:, j]) > 1e5     # the healthy output did move


def test_stuck_switched_on_mid_run_freezes_the_current_output():
    h = 0.06
    cmd = sine_commands(200, h, amplitude=1e6)
    base = ActuatorParameters()
    _, healthy, _ = run(base, cmd, h)
    k = 120
    _, u, _ = run(base, cmd, h, changes={k: base.updated({"stuck_e": 1.0})})
    np.testing.assert_array_equal(u[:, [0, 2]], healthy[:, [0, 2]])
    np.testing.assert_array_equal(u[: k + 1, 1], healthy[: k + 1, 1])
    assert np.all(u[k:, 1] == healthy[k, 1])


def test_stuck_released_follows_the_chain_again():
    h = 0.06
    cmd = sine_commands(200, h, amplitude=1e6)
    base = ActuatorParameters(lag_time_constant=0.3)
    _, healthy, _ = run(base, cmd, h)
    _, u, _ = run(base.replace(stuck=1.0, stuck_start=2.0), cmd, h, changes={150: base})
    np.testing.assert_array_equal(u[151:], healthy[151:])
    assert not np.array_equal(u[100:150], healthy[100:150])


# -- step rules --------------------------------------------------------------------------
@pytest.mark.parametrize("j,name", [(0, "command_d"), (1, "command_e"), (2, "command_f")])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_command_is_named(j, name, bad):
    act = Actuator()
    act.step((1.0, 2.0, 3.0), 0.06)
    before = (act.t, act.force, act.backlash)
    cmd = [1.0, 2.0, 3.0]
    cmd[j] = bad
    with pytest.raises(ValueError, match=name):
        act.step(cmd, 0.06)
    with pytest.raises(ValueError, match=name):
        act.reset(0.0, cmd)
    assert act.t == before[0]
    np.testing.assert_array_equal(act.force, before[1])
    np.testing.assert_array_equal(act.backlash, before[2])


@pytest.mark.parametrize("h", [0.0, -0.06, np.nan, np.inf])
def test_bad_step_size_is_named(h):
    with pytest.raises(ValueError, match="step"):
        Actuator().step((0.0, 0.0, 0.0), h)


def test_wrong_command_shape():
    with pytest.raises(ValueError, match="command"):
        Actuator().step((1.0, 2.0), 0.06)


def test_time_and_host_clock():
    act = Actuator()
    act.reset(10.0)
    assert act.t == 10.0
    act.step((0, 0, 0), 0.06)
    assert act.t == 10.06
    act.step((0, 0, 0), 0.06, t_start=20.0)
    assert act.t == 20.06


def test_outputs_are_copies():
    act = Actuator()
    act.force[:] = 7.0
    act.backlash[:] = 7.0
    assert np.all(act.force == 0.0) and np.all(act.backlash == 0.0)


def test_reset_takes_backlash_from_rest():
    act = Actuator(ActuatorParameters(slope=2.0, effectiveness=1.0, fault_amplitude=0.0))
    act.reset(0.0, (5e5, 1e5, -5e5))
    np.testing.assert_array_equal(act.backlash, [4e5, 0.0, -6e5])
    np.testing.assert_array_equal(act.force, [4e5, 0.0, -6e5])


# -- directions --------------------------------------------------------------------------
@pytest.mark.parametrize("fault", [
    {"effectiveness_d": 0.2}, {"fault_amplitude_d": 5e4, "fault_start_d": 3.0},
    {"lag_time_constant_d": 0.7}, {"force_limit_d": 1e4}, {"stuck_d": 1.0, "stuck_start_d": 4.0},
    {"slope_d": 1.7, "gap_right_d": 0.0, "gap_left_d": -4e5},
])
def test_fault_in_d_leaves_e_and_f_bit_identical(fault):
    h = 0.06
    cmd = sine_commands(300, h, amplitude=1e6)
    base = ActuatorParameters()
    _, u0, b0 = run(base, cmd, h)
    _, u1, b1 = run(base.updated(fault), cmd, h)
    assert not np.array_equal(u1[:, 0], u0[:, 0])
    np.testing.assert_array_equal(u1[:, 1:], u0[:, 1:])
    np.testing.assert_array_equal(b1[:, 1:], b0[:, 1:])


def test_directions_are_treated_alike():
    """Permuting the directions' parameters and commands permutes the outputs exactly."""
    h = 0.06
    params = ActuatorParameters(slope=(1.0, 1.3, 0.7), gap_right=(3e5, 1e5, 0.0),
                                gap_left=(-2e5, 0.0, -1e5), effectiveness=(0.5, 0.9, 1.0),
                                fault_amplitude=(100, 3e3, 0), lag_time_constant=(0, 0.3, 1.1),
                                force_limit=(0, 4e5, 6e5), stuck=(0, 1, 0),
                                stuck_start=(0, 9, 0))
    perm = [2, 0, 1]
    permuted = ActuatorParameters(**{f: getattr(params, f)[perm]
                                     for f in actuator.parameters.fields()})
    cmd = sine_commands(300, h, amplitude=1e6)
    _, u, b = run(params, cmd, h)
    _, up, bp = run(permuted, cmd[:, perm], h)
    np.testing.assert_array_equal(up, u[:, perm])
    np.testing.assert_array_equal(bp, b[:, perm])


def test_no_code_per_direction():
    """No identifier written per direction (``x_d``) and no literal direction index."""
    src_dir = pathlib.Path(actuator.__file__).parent
    offenders = []
    for path in sorted(src_dir.glob("*.py")):
        toks = list(tokenize.generate_tokens(io.StringIO(path.read_text()).readline))
        for prev, tok in zip(toks, toks[1:]):
            if tok.type == tokenize.NAME and tok.string.endswith(("_d", "_e", "_f")):
                offenders.append(f"{path.name}:{tok.start[0]} {tok.string}")
            if (prev.string == "[" and tok.type == tokenize.NUMBER
                    and tok.string in {"0", "1", "2"}):
                offenders.append(f"{path.name}:{tok.start[0]} [{tok.string}")
    assert not offenders, offenders


def test_start_times_are_inclusive():
    """A fault starting at t_s acts at the communication point t = t_s itself."""
    h = 0.5  # exact in binary, so t hits 1.0 exactly
    params = ActuatorParameters(gap_right=0, gap_left=0, effectiveness=0.5,
                                effectiveness_start=(1.0, 1.5, 9.0), fault_amplitude=(0, 0, 10),
                                fault_start=(0, 0, 1.0), stuck=(0, 0, 0), stuck_start=0)
    t, u, b = run(params, np.ones((5, 3)), h)
    np.testing.assert_array_equal(t, [0, 0.5, 1.0, 1.5, 2.0])
    np.testing.assert_array_equal(u[:, 0], [1, 1, 0.5, 0.5, 0.5])
    np.testing.assert_array_equal(u[:, 1], [1, 1, 1, 0.5, 0.5])
    np.testing.assert_allclose(u[:, 2], [1, 1, 1 + 10 * np.sin(1.0), 1 + 10 * np.sin(1.5),
                                         1 + 10 * np.sin(2.0)], rtol=1e-15)
    cmd = np.arange(5.0)[:, None] * np.ones(3)
    _, u, _ = run(ActuatorParameters(stuck=1, stuck_start=(1.0, 0.0, 1.7), **IDEAL), cmd, h)
    np.testing.assert_array_equal(u, [[0, 0, 0], [1, 0, 1], [2, 0, 2], [2, 0, 3], [2, 0, 4]])
