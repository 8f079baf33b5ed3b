"""Parameters that share a default, given distinct values, act each in its own place.

Code that reads one parameter where another is meant passes every test run at the
defaults when the two defaults are equal (epsilon and Delta of the adaptive laws are both
1e-3 in every direction; a direction's value read for another's is the same). The pairs
are found here from the parameter tables, so a new pair is covered as soon as it exists:
each parameter of a group of equal defaults gets its own value, and a run of the numpy and
the compiled path is compared with the readable per-direction reference, fed from the
values by name. Switches (0/1 flags) are left at their defaults: they have no third value.
"""
from collections import defaultdict

import numpy as np
import pytest

from actuator import Actuator, ActuatorParameters
from actuator import PARAMETER_TABLE as ACTUATOR_TABLE
from actuator.reference import actuator_step
from controller import PARAMETER_TABLE as CONTROLLER_TABLE
from controller import make_controller
from controller.afftc import AfftcGains
from controller.parameters import _RULES as CONTROLLER_RULES
from controller.parameters import resolve
from controller.reference import afftc_step

# a zero default's spread, by unit: values a run at h = 0.06 s over 7 s tells apart
ZERO_SPREAD = {"s": 0.55, "N": 1.1e5}
ACTUATOR_FLAGS = {f"stuck_{j}" for j in "def"}


def equal_default_groups(table, skip=()):
    """{default: [names...]} of the parameters that share their default with another."""
    groups = defaultdict(list)
    for name, default, *_ in table:
        if name not in skip:
            groups[float(default)].append(name)
    return {d: names for d, names in groups.items() if len(names) > 1}


def distinct_values(table, skip=()):
    """A value of its own for each parameter of a group of equal defaults: the default
    scaled by 1 + 0.004 k (k = 1, 2, ... within the group), or for a zero default k times
    the spread of its unit (k counted within the unit)."""
    units = {name: unit for name, _, unit, _ in table}
    values = {}
    for default, names in equal_default_groups(table, skip).items():
        count = defaultdict(int)
        for k, name in enumerate(names, start=1):
            count[units[name]] += 1
            values[name] = default * (1.0 + 0.004 * k) if default else \
                count[units[name]] * ZERO_SPREAD[units[name]]
    return values


CONTROLLER_FLAGS = {name for name, rule in CONTROLLER_RULES.items() if rule == "flag"}
CONTROLLER_VALUES = distinct_values(CONTROLLER_TABLE, CONTROLLER_FLAGS)
ACTUATOR_VALUES = distinct_values(ACTUATOR_TABLE, ACTUATOR_FLAGS)


@pytest.mark.parametrize("table, skip, values", [
    (CONTROLLER_TABLE, CONTROLLER_FLAGS, CONTROLLER_VALUES),
    (ACTUATOR_TABLE, ACTUATOR_FLAGS, ACTUATOR_VALUES)], ids=["controller", "actuator"])
def test_every_pair_of_equal_defaults_gets_two_values(table, skip, values):
    groups = equal_default_groups(table, skip)
    pairs = [(a, b) for names in groups.values() for i, a in enumerate(names)
             for b in names[i + 1:]]
    assert ("epsilon_d", "Delta_d") in pairs or ("Delta_d", "epsilon_d") in pairs \
        or table is ACTUATOR_TABLE
    assert all(values[a] != values[b] for a, b in pairs)
    defaults = {name: default for name, default, *_ in table}
    assert all(values[a] != defaults[b] for a, b in pairs)  # nor another one's default


def gains_by_name(v):
    """AfftcGains from the values by name, written out here (not AfftcGains.from_values),
    so that a name read in place of another in the controller shows."""
    def per(base):
        return np.array([v[f"{base}_{j}"] for j in "def"])
    box = {end: np.array([[v[f"{c}_{end}_{j}"] for c in ("slope", "gap_right", "gap_left")]
                          for j in "def"]) for end in ("min", "max", "init")}
    return AfftcGains(k=per("k"), z=per("z"), epsilon=per("epsilon"), delta=per("Delta"),
                      gamma=per("gamma"), gamma_sigma=per("gamma_sigma"), iota=per("iota"),
                      p=per("P"), theta_min=box["min"], theta_max=box["max"],
                      theta_init=box["init"], q_init=per("q_hat_init"), c_pi=v["c_pi"],
                      r_decay=v["r_decay"], length=v["riser_length"], mass=v["vessel_mass"],
                      differentiate=False)


@pytest.mark.parametrize("kernel", [0.0, 1.0])
def test_controller_parameters_of_equal_defaults_act_each_in_its_place(kernel):
    values = resolve(CONTROLLER_VALUES)
    ctl = make_controller("afftc", {**CONTROLLER_VALUES, "kernel": kernel})
    assert ctl.kernel_in_use == ("compiled" if kernel else "numpy")
    g = gains_by_name(values)
    # a grown state, so that the leakage epsilon lambda_hat and the gain Delta s nu are
    # far above rounding in every estimate (tests/test_controller_reference.py)
    ctl.state["lambda_hat"] = np.array([1e12, 3e11, 5e11])
    ctl.state["sigma_hat"] = np.array([2e6, 1e6, 5e5])
    state = {key: value.copy() for key, value in ctl.state.items()}
    rng = np.random.default_rng(41)
    pi_prev = t_prev = None
    h = 0.06
    for k in range(40):
        t = k * h
        meas = np.concatenate([rng.normal(0, 2, 3), rng.normal(0, 3.0, 3),
                               rng.normal(0, 0.01, 3), rng.normal(0, 0.002, 3)])
        ctl.step(t, h, meas)
        with np.errstate(under="ignore"):   # exp(-(a - c)^2) of a fast tip: 0 is exact
            w, pi, state = afftc_step(g, state, t, h, meas[3:6], meas[6:9], meas[9:12],
                                      pi_prev, t_prev)
        pi_prev, t_prev = pi, t
        np.testing.assert_allclose(ctl.command, w, rtol=1e-12, atol=0)
        for key, value in state.items():
            np.testing.assert_allclose(ctl.state[key], value, rtol=1e-12, atol=1e-300)


@pytest.mark.parametrize("kernel", [False, True])
def test_actuator_parameters_of_equal_defaults_act_each_in_its_place(kernel):
    p = ActuatorParameters.from_flat({**ACTUATOR_VALUES, "stuck_e": 1.0})
    act = Actuator(p, kernel=kernel)
    assert act.kernel_in_use == ("compiled" if kernel else "numpy")
    act.reset(0.0)
    b, x = list(act.backlash), list(act.force)
    frozen, latched = [0.0] * 3, [False] * 3
    rng = np.random.default_rng(43)
    h = 0.06
    for k in range(200):                    # past the last start time (11 s)
        w, t = rng.normal(0.0, 8e5, 3), k * h
        act.step(w, h, t_start=t)
        force, b, x, frozen, latched = actuator_step(p, b, x, frozen, latched, w, t, h)
        np.testing.assert_allclose(act.force, force, rtol=1e-12, atol=0)
        np.testing.assert_allclose(act.backlash, b, rtol=1e-12, atol=0)
