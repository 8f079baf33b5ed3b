"""Actuator edges: faults starting exactly on a communication point, tiny limits and time
constants, a step size that changes, any real numbers as commands, and the messages."""
from fractions import Fraction

import numpy as np
import pytest

from actuator import Actuator, ActuatorParameters, ParameterError
from actuator.backlash import play
from actuator.reference import actuator_step

IDEAL = dict(gap_right=0.0, gap_left=0.0, effectiveness=1.0, fault_amplitude=0.0)


def both(p, commands, h):
    """Forces of the fast path and of the reference, step by step, from rest at t = 0."""
    act = Actuator(p)
    act.reset(0.0)
    b, x, frozen, latched = list(act.backlash), list(act.force), [0.0] * 3, [False] * 3
    fast, ref = [], []
    for w in commands:
        t = act.t
        act.step(w, h)
        force, b, x, frozen, latched = actuator_step(p, b, x, frozen, latched, w, t, h)
        fast.append(act.force)
        ref.append(force)
    return np.array(fast), np.array(ref)


def test_faults_act_from_a_start_time_that_is_a_communication_point():
    """h = 0.25 s: t = 1.0 s is hit exactly; each fault acts there already (t >= start)."""
    h, w = 0.25, np.array([4.0, 4.0, 4.0])
    p = ActuatorParameters(gap_right=0.0, gap_left=0.0, effectiveness=(0.5, 1.0, 1.0),
                           effectiveness_start=1.0, fault_amplitude=(0.0, 2.0, 0.0),
                           fault_frequency=np.pi / 2, fault_start=1.0, stuck=(0.0, 0.0, 1.0),
                           stuck_start=1.0)
    commands = np.outer(np.arange(1, 9), w)           # w rises by 4 each step
    fast, ref = both(p, commands, h)
    np.testing.assert_array_equal(fast, ref)
    # rows are t = 0.25, 0.5, ...; row 3 is t = 1.0
    assert fast[2].tolist() == [12.0, 12.0, 12.0]      # t = 0.75: healthy
    assert fast[3].tolist() == [8.0, 18.0, 16.0]       # eta 0.5; 2 sin(pi/2); frozen at 16
    assert fast[4, 2] == 16.0                           # still frozen


def test_a_force_limit_below_one_newton_still_limits():
    p = ActuatorParameters(force_limit=(0.5, 0.0, 0.25), **IDEAL)
    fast, ref = both(p, [(3.0, 3.0, -3.0)], 0.1)
    assert fast[0].tolist() == [0.5, 3.0, -0.25]
    np.testing.assert_array_equal(fast, ref)


def test_the_decay_follows_a_change_of_the_step_size():
    """Steps of 0.06 s, then 0.1 s, with T = 0.5 s: each step decays by its own exp(-h/T)."""
    act = Actuator(ActuatorParameters(lag_time_constant=0.5, **IDEAL))
    act.reset(0.0)
    act.step((1.0, 1.0, 1.0), 0.06)
    first = 1.0 - np.exp(-0.06 / 0.5)
    np.testing.assert_allclose(act.force, first, rtol=1e-15)
    act.step((1.0, 1.0, 1.0), 0.1)
    np.testing.assert_allclose(act.force, 1.0 - (1.0 - first) * np.exp(-0.1 / 0.5),
                               rtol=1e-15)


def test_a_time_constant_far_below_the_step_is_no_lag():
    """h / T overflows (T = 1e-320 s) or exp(-h / T) times a tiny gap underflows: the exact
    limit (the target), without a floating-point error under np.seterr(all='raise')."""
    act = Actuator(ActuatorParameters(lag_time_constant=(1e-320, 1e-3, 0.1 / 700), **IDEAL))
    act.reset(0.0)
    act.step((2.0, 2.0, 1e-10), 0.1)
    assert act.force.tolist() == [2.0, 2.0, 1e-10]


def test_a_command_may_be_any_real_numbers():
    act = Actuator(ActuatorParameters(**IDEAL))
    act.reset(0.0, (Fraction(1, 2), 2, np.float32(1.5)))
    assert act.force.tolist() == [0.5, 2.0, 1.5]
    act.step([Fraction(3, 4), 1, True], 0.1)
    assert act.force.tolist() == [0.75, 1.0, 1.0]


@pytest.mark.parametrize("call, message", [
    (lambda a: a.step((1.0, 2.0), 0.1), "command = (1.0, 2.0): must be 3 numbers (d, e, f)"),
    (lambda a: a.step("abc", 0.1), "command = 'abc': must be 3 numbers (d, e, f)"),
    (lambda a: a.step((0.0, float("nan"), 1.0), 0.1), "command_e = nan: must be finite"),
    (lambda a: a.reset(float("inf")), "reset: t0 = inf: must be finite"),
    (lambda a: a.step((0, 0, 0), 0.1, t_start=float("nan")),
     "step: t_start = nan: must be finite"),
    (lambda a: a.step((0, 0, 0), -0.1),
     "step: communication step h = -0.1: must be positive and finite"),
])
def test_bad_calls_say_what_is_wrong(call, message):
    act = Actuator()
    act.reset(0.0)
    with pytest.raises(ValueError) as error:
        call(act)
    assert str(error.value) == message


def test_set_parameters_names_the_wrong_type():
    with pytest.raises(TypeError) as error:
        Actuator().set_parameters({"slope_d": 1.0})
    assert str(error.value) == "params must be ActuatorParameters, not dict"


def test_a_force_that_overflows_is_named_by_its_direction():
    act = Actuator(ActuatorParameters(slope=(1.0, 10.0, 1.0), **IDEAL))
    act.reset(0.0)
    with np.errstate(over="ignore"), pytest.raises(ValueError) as error:
        act.step((1.0, 1e308, 1.0), 0.1)
    assert str(error.value) == ("force_e = inf: not finite (command too large for the "
                                "parameters?)")
    assert act.force.tolist() == [0.0, 0.0, 0.0]  # the state is that before the step


@pytest.mark.parametrize("values, name, value, reason", [
    ({"slope_x": 1.0}, "slope_x", 1.0, "unknown actuator parameter"),
    ({"gap_right_d": "wide"}, "gap_right_d", "wide", "must be a number"),
])
def test_from_flat_errors_carry_name_value_and_reason(values, name, value, reason):
    with pytest.raises(ParameterError) as error:
        ActuatorParameters.from_flat(values)
    e = error.value
    assert (e.name, e.value, e.reason) == (name, value, reason)
    assert str(e) == f"parameter {name!r} = {value!r}: {reason}"


def test_parameters_are_float_arrays_from_any_real_numbers():
    p = ActuatorParameters(slope=(1, 2, 3), gap_right=(Fraction(1, 2), 1, 2), gap_left=-1)
    for field in ("slope", "gap_right", "gap_left"):
        assert getattr(p, field).dtype == np.float64
    assert p.gap_right.tolist() == [0.5, 1.0, 2.0] and p.gap_left.tolist() == [-1.0] * 3


def test_play_returns_floats_for_any_real_numbers():
    b = play(0.0, [Fraction(5, 2), 1, 3], [Fraction(2), 1, 1], 0.0, -1.0)  # as the actuator
    assert b.dtype == np.float64 and b.tolist() == [5.0, 1.0, 3.0]


@pytest.mark.parametrize("field, value, reason", [
    ("slope", "steep", "must be a number or 3 numbers (d, e, f)"),
    ("gap_right", (1.0, 2.0), "must be a number or 3 numbers (d, e, f)"),
])
def test_a_parameter_of_the_wrong_shape_is_named(field, value, reason):
    with pytest.raises(ParameterError) as error:
        ActuatorParameters(**{field: value})
    e = error.value
    assert (e.name, e.value, e.reason) == (field, value, reason)
    assert str(e) == f"parameter {field!r} = {value!r}: {reason}"


def test_a_non_finite_parameter_is_named_by_its_direction():
    with pytest.raises(ParameterError) as error:
        ActuatorParameters(slope=(1.0, float("nan"), 1.0))
    assert str(error.value) == "parameter 'slope_e' = nan: must be finite"
