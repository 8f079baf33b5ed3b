"""The actuator fast path equals the readable reference of actuator/reference.py."""
import numpy as np
import pytest

from actuator import Actuator, ActuatorParameters
from actuator.reference import actuator_step

CASES = {
    "paper": ActuatorParameters(),
    "every stage": ActuatorParameters(
        effectiveness=(0.5, 0.3, 0.9), effectiveness_start=(1.0, 0.0, 2.5),
        fault_amplitude=(100.0, 3e4, -50.0), fault_frequency=(1.0, 2.0, 0.5),
        fault_start=(0.0, 1.2, 3.0), lag_time_constant=(0.4, 0.0, 2.0),
        force_limit=(6e5, 0.0, 2e5), stuck=(0.0, 1.0, 1.0), stuck_start=(0.0, 2.0, 4.0)),
}


@pytest.mark.parametrize("name", CASES)
def test_actuator_steps_equal_the_reference(name):
    p, h = CASES[name], 0.06
    act = Actuator(p)
    act.reset(0.0)
    b, x = list(act.backlash), list(act.backlash * 0.0 + act.force)
    frozen, latched = [0.0] * 3, [False] * 3
    rng = np.random.default_rng(1)
    for _ in range(120):
        w, t = rng.normal(0.0, 8e5, 3), act.t
        act.step(w, h)
        force, b, x, frozen, latched = actuator_step(p, b, x, frozen, latched, w, t, h)
        np.testing.assert_array_equal(act.force, force)
        np.testing.assert_array_equal(act.backlash, b)
