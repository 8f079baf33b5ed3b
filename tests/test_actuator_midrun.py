"""Every tunable parameter, changed mid-run, reaches the compiled actuator step.

The tunable parameters are read from the FMU slaves' variable tables (the rows marked
``tunable``), so a parameter made tunable later is covered here or fails the last test.
Each is changed in one direction between two steps with every stage of the chain on (lag,
saturation, both faults, the stuck switch), with kernel = 1 beside kernel = 0: the two
paths must agree at every following step, and the change must move the force (a value the
step ignores would pass the comparison in both paths alike).
"""
import sys
from pathlib import Path

import numpy as np
import pytest

import ckernel
from actuator import DIRECTIONS, Actuator, ActuatorParameters
from actuator.hydraulic import KERNEL_SOURCE

pytestmark = pytest.mark.skipif(ckernel.load(KERNEL_SOURCE)[0] is None,
                                reason="no C compiler and no compiled actuator kernel")

FMUS = Path(__file__).resolve().parents[1] / "fmus"
H = 0.06
CHANGE_AT = 40              # the parameter changes after this many steps (t = 2.4 s)
STEPS = 80

# every stage on; the stuck fault armed for later, so that a new start time triggers it
BASE = ActuatorParameters(lag_time_constant=0.2, force_limit=4e5, stuck=1.0, stuck_start=100.0)
# the stuck fault active from the start, so that stuck = 0 releases it
STUCK = BASE.replace(stuck_start=0.0)

# the new value of each field: one that changes the force from the next steps on; a new
# start time is a communication point exactly (t_start + h as the step forms it), where
# t >= start and t > start differ (a later start of a fault: healthy again for two steps)
START = H * (CHANGE_AT + 2) + H
NEW = {
    "slope": 1.4,
    "gap_right": 1e5,
    "gap_left": -5e4,
    "effectiveness": 0.8,
    "effectiveness_start": START,
    "fault_amplitude": 4e4,
    "fault_frequency": 3.0,
    "fault_start": START,
    "lag_time_constant": 0.5,
    "force_limit": 5e4,
    "stuck": 0.0,
    "stuck_start": START,
}
# further values: a lag and a limit below 0.1, which a wrong threshold takes for off
MORE = {
    "lag_time_constant": 0.05,
    "force_limit": 0.05,
}


def tunable_rows():
    """(slave module, name) of every tunable parameter of the three slaves."""
    sys.path.insert(0, str(FMUS))          # the slaves import slavekit as packed in an FMU
    try:
        import actuator_slave
        import controller_slave
        import plant_slave
    finally:
        sys.path.remove(str(FMUS))
    return [(module.__name__, row.name)
            for module in (actuator_slave, controller_slave, plant_slave)
            for row in module.VARIABLES if row.causality == "parameter" and row.tunable]


TUNABLE = tunable_rows()
ACTUATOR_TUNABLE = [name for module, name in TUNABLE if module == "actuator_slave"]
CHANGES = [(name, value) for name in ACTUATOR_TUNABLE
           for value in (NEW, MORE) if name.rsplit("_", 1)[0] in value]


def run(kernel, base, change):
    act = Actuator(base, kernel=kernel)
    assert act.kernel_in_use == ("compiled" if kernel else "numpy")
    rng = np.random.default_rng(17)
    act.reset(0.0, [1e5, -1e5, 0.0])
    forces = []
    for k in range(STEPS):
        if k == CHANGE_AT:
            act.set_parameters(act.params.updated(change))
        act.step(rng.normal(size=3) * 5e5, H, t_start=H * k)
        forces.append(np.r_[act.force, act.backlash])
    return np.array(forces)


def test_the_tunable_parameters_are_the_actuator_table():
    """Only the actuator's parameters are tunable; a tunable plant or controller parameter
    needs its own mid-run comparison of the two paths here."""
    others = [(module, name) for module, name in TUNABLE if module != "actuator_slave"]
    assert others == []
    assert sorted(f"{field}_{j}" for field in NEW for j in DIRECTIONS) == \
        sorted(ACTUATOR_TUNABLE)


@pytest.mark.parametrize("name, new", CHANGES, ids=[
    f"{name}={values[name.rsplit('_', 1)[0]]}" for name, values in CHANGES])
def test_a_parameter_changed_mid_run_reaches_the_compiled_step(name, new):
    field, j = name.rsplit("_", 1)
    value = new[field]
    base = STUCK if field == "stuck" else BASE
    numpy_path, compiled = (run(kernel, base, {name: value}) for kernel in (False, True))
    np.testing.assert_allclose(compiled, numpy_path, rtol=1e-12, atol=0.0)
    unchanged = run(False, base, {name: base.to_flat()[name]})
    np.testing.assert_array_equal(numpy_path[:CHANGE_AT], unchanged[:CHANGE_AT])
    k = DIRECTIONS.index(j)
    assert np.any(numpy_path[CHANGE_AT:, k] != unchanged[CHANGE_AT:, k]), \
        f"{name} = {value} does not change the force"


def test_a_new_step_size_mid_run_reaches_the_compiled_step():
    pair = [Actuator(BASE, kernel=k) for k in (False, True)]
    rng = np.random.default_rng(3)
    t = 0.0
    for a in pair:
        a.reset(0.0, [1e5, -1e5, 0.0])
    for h in [0.06] * 10 + [0.02] * 10 + [0.06, 0.1, 0.06] * 5:
        w = rng.normal(size=3) * 5e5
        for a in pair:
            a.step(w, h, t_start=t)
        t += h
        np.testing.assert_allclose(pair[1].force, pair[0].force, rtol=1e-12, atol=0.0)


def test_a_failed_step_with_a_new_step_size_leaves_the_compiled_state():
    """A compiled step whose force overflows fails and leaves time and outputs as they
    were, also when its new step size makes it recompute its lag decay first: it goes on
    as the numpy path that never tried the step."""
    p = BASE.replace(force_limit=0.0, slope=10.0, gap_right=0.0, gap_left=0.0)
    numpy_path, compiled = (Actuator(p, kernel=k) for k in (False, True))
    for a in (numpy_path, compiled):
        a.reset(0.0, [1e5, -1e5, 0.0])
        a.step([2e5, 1e5, 0.0], 0.06, t_start=0.0)
    with pytest.raises(ValueError, match="force_d"):
        compiled.step([1e308, 0.0, 0.0], 0.1, t_start=0.06)
    assert compiled.t == numpy_path.t == 0.06
    np.testing.assert_array_equal(compiled.force, numpy_path.force)
    for a in (numpy_path, compiled):
        a.step([3e5, 0.0, -1e5], 0.1)
    assert compiled.t == numpy_path.t
    np.testing.assert_allclose(compiled.force, numpy_path.force, rtol=1e-12, atol=0.0)
