"""The compiled actuator step (actuator/kernel.c) against the numpy reference path: the
same operations per direction (only sin and exp are the C library's), equal to 1e-12
relative with every stage switched on, across a parameter change mid-run."""
import numpy as np
import pytest

import ckernel
from actuator import Actuator, ActuatorParameters
from actuator.hydraulic import KERNEL_SOURCE

pytestmark = pytest.mark.skipif(ckernel.load(KERNEL_SOURCE)[0] is None,
                                reason="no C compiler and no compiled actuator kernel")

CASES = [
    {},
    {"lag_time_constant": 0.2},
    {"lag_time_constant": (0.2, 0.0, 0.5), "force_limit": 3e5, "stuck": (1, 0, 1),
     "stuck_start": 5.0},
    {"effectiveness_start": 3.0, "fault_start": (1.0, 2.0, 50.0)},
]


@pytest.mark.parametrize("extra", CASES)
def test_compiled_step_equals_numpy(extra):
    p = ActuatorParameters(**extra)
    pair = [Actuator(p, kernel=k) for k in (False, True)]
    assert [a.kernel_in_use for a in pair] == ["numpy", "compiled"]
    rng = np.random.default_rng(5)
    for a in pair:
        a.reset(0.0, [1e5, -1e5, 0.0])
    for k in range(400):
        w = rng.normal(size=3) * 5e5
        for a in pair:
            a.step(w, 0.06, t_start=0.06 * k)
        if k == 200:
            for a in pair:
                a.set_parameters(p.updated({"stuck_f": 0.0, "effectiveness_d": 0.3}))
        assert pair[1].t == pair[0].t
        np.testing.assert_allclose(pair[1].force, pair[0].force, rtol=1e-12, atol=0.0)
        np.testing.assert_allclose(pair[1].backlash, pair[0].backlash, rtol=1e-12, atol=0.0)


def test_non_finite_command_is_named():
    a = Actuator(kernel=True)
    with pytest.raises(ValueError, match="command_e"):
        a.step([0.0, np.inf, 0.0], 0.06)


@pytest.mark.parametrize("kernel", [False, True])
def test_write_outputs_is_force_then_backlash(kernel):
    act = Actuator(ActuatorParameters(effectiveness=0.5, fault_amplitude=100.0), kernel=kernel)
    out = np.full(6, np.nan)
    act.reset(0.0, [4e5, -1e5, 0.0])
    act.write_outputs(out)
    np.testing.assert_array_equal(out, np.r_[act.force, act.backlash])
    act.step([6e5, -4e5, 2e5], 0.06, t_start=0.0)
    act.write_outputs(out)
    np.testing.assert_array_equal(out, np.r_[act.force, act.backlash])
    assert not np.array_equal(out[:3], out[3:])           # faults make u differ from b


@pytest.mark.parametrize("j", [0, 1, 2])
def test_the_compiled_step_names_a_force_that_overflows_and_a_bad_command(j):
    from actuator.hydraulic import DIRECTIONS
    params = ActuatorParameters(slope=(10.0, 10.0, 10.0), gap_right=0.0, gap_left=0.0,
                                effectiveness=1.0, fault_amplitude=0.0)
    act = Actuator(params, kernel=True)
    act.reset(0.0)
    command = [1.0, 1.0, 1.0]
    command[j] = 1e308
    with pytest.raises(ValueError) as error:
        act.step(command, 0.1)
    assert str(error.value) == (f"force_{DIRECTIONS[j]}: not finite (command too large for "
                                f"the parameters?)")
    command[j] = float("nan")
    with pytest.raises(ValueError) as error:
        act.step(command, 0.1)
    assert str(error.value) == f"command_{DIRECTIONS[j]} = nan: must be finite"


@pytest.mark.parametrize("kernel", [False, True])
def test_an_available_kernel_leaves_no_note(kernel):
    act = Actuator(kernel=kernel)
    assert act.kernel_note == "" and act.kernel_in_use == ("compiled" if kernel else "numpy")
