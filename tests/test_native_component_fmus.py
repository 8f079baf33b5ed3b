"""The native actuator.fmu and every native controller FMU in fmpy, against their
pythonfmu editions: every output at every step of the paper's closed-loop inputs, a
mid-run retune of the actuator, and the error lines each edition logs.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from controller import COMMAND_NAMES, MEASUREMENT_NAMES, MONITOR_NAMES
from controller.variants import VARIANTS
from native_harness import paper_run

pytestmark = pytest.mark.integration

H = 0.06
RTOL = 1e-12
ACTUATOR_OUTPUTS = [f"force_{j}" for j in "def"] + [f"backlash_{j}" for j in "def"]
CONTROLLER_OUTPUTS = COMMAND_NAMES + MONITOR_NAMES


@pytest.fixture(scope="module")
def editions(tmp_path_factory):
    """name -> (pythonfmu edition, native edition), built into one folder."""
    from fmus import nativebuild
    from fmus.build import build_one

    folder = tmp_path_factory.mktemp("component_editions")
    return {name: (build_one(name, folder), nativebuild.build_one(name, folder))
            for name in ("actuator", *VARIANTS)}


@pytest.fixture(scope="module")
def closed_loop():
    run = paper_run()
    return {"actuator": np.stack([run[f"actuator.command_{j}"] for j in "def"], axis=1),
            "controller": np.stack([run[f"controller.{n}"] for n in MEASUREMENT_NAMES],
                                   axis=1)}


def fmu_run(fmu, unzip, inputs, input_names, outputs, parameters=None, retunes=None,
            start_time=0.0):
    """(outputs at the start and after each step, (steps + 1, n); error lines; warning
    lines) of one run in fmpy; the run stops at the first call that fails."""
    from fmi_helpers import Slave

    slave = Slave(fmu, unzip, name="component")
    rows = []
    try:
        slave.fmu.setupExperiment(startTime=start_time)
        slave.fmu.enterInitializationMode()
        slave.set(**(parameters or {}), **dict(zip(input_names, inputs[0])))
        slave.fmu.exitInitializationMode()
        rows.append(slave.get(*outputs))
        for k, row in enumerate(inputs[1:]):
            if retunes and k in retunes:
                slave.set(**retunes[k])
            slave.set(**dict(zip(input_names, row)))
            slave.fmu.doStep(currentCommunicationPoint=start_time + k * H,
                             communicationStepSize=H)
            rows.append(slave.get(*outputs))
    except Exception:                                     # fmpy raises on fmi2Error
        pass
    else:
        slave.close()
    warnings = [text for status, text in slave.messages if status == 1]
    return np.array(rows), slave.errors(), warnings


def both(editions, tmp_path, name, *args, **kwargs):
    reference, native = editions[name]
    py = fmu_run(reference, tmp_path / "py", *args, **kwargs)
    nat = fmu_run(native, tmp_path / "native", *args, **kwargs)
    return py, nat


def assert_agree(py: np.ndarray, nat: np.ndarray, identical: bool) -> None:
    assert py.shape == nat.shape and len(py) > 1
    np.testing.assert_allclose(nat, py, rtol=RTOL, atol=0.0)
    if identical:
        np.testing.assert_array_equal(nat, py)


ACTUATOR_CASES = {
    "paper": ({}, None),
    "faults": ({"stuck_d": 1, "stuck_start_d": 20.0, "lag_time_constant_e": 0.5,
                "force_limit_f": 2e5, "effectiveness_start_e": 30.0, "fault_start_f": 40.0},
               None),
    "retuned": ({"lag_time_constant_f": 0.2, "force_limit_d": 2e5},
                {300: {"stuck_d": 1.0, "stuck_start_d": 0.0, "lag_time_constant_e": 0.4},
                 800: {"effectiveness_f": 0.2, "fault_amplitude_e": 3e4, "stuck_d": 0.0},
                 1200: {"lag_time_constant_f": 0.0, "stuck_e": 1.0,
                        "stuck_start_e": 90.0}}),
}


@pytest.mark.parametrize("case", ACTUATOR_CASES)
def test_the_native_actuator_runs_as_the_pythonfmu_one(editions, closed_loop, tmp_path,
                                                       case):
    parameters, retunes = ACTUATOR_CASES[case]
    (py, errors_py, _), (nat, errors_nat, warnings) = both(
        editions, tmp_path, "actuator", closed_loop["actuator"],
        [f"command_{j}" for j in "def"], ACTUATOR_OUTPUTS, parameters, retunes)
    assert errors_py == errors_nat == [] and warnings == []
    assert len(py) == len(closed_loop["actuator"])
    assert_agree(py, nat, identical=True)


@pytest.mark.parametrize("parameters", [{}, {"differentiate": 1.0},
                                        {"adaptive_integration": 1.0}],
                         ids=["paper", "differentiate", "exact adaptation"])
@pytest.mark.parametrize("variant", VARIANTS)
def test_every_native_controller_runs_as_its_pythonfmu_edition(editions, closed_loop,
                                                               tmp_path, variant, parameters):
    (py, errors_py, _), (nat, errors_nat, warnings) = both(
        editions, tmp_path, variant, closed_loop["controller"], MEASUREMENT_NAMES,
        CONTROLLER_OUTPUTS, parameters, start_time=3.0)
    assert errors_py == errors_nat == [] and warnings == []
    assert len(py) == len(closed_loop["controller"])
    # the numpy path of adaptive_integration = 1 rounds np.tanh and np.hypot its own way
    exact_smooth = parameters.get("adaptive_integration") and VARIANTS[variant] is not None
    assert_agree(py, nat, identical=not exact_smooth)


@pytest.mark.parametrize("name, parameters, inputs", [
    ("actuator", {"slope_e": -1.0}, None),
    ("actuator", {"stuck_f": 0.5, "effectiveness_d": 2.0}, None),
    ("actuator", {"slope_d": 1e300, "gap_right_d": 1e10}, None),
    ("actuator", {}, [0.0, math.nan, 0.0]),
    ("afftc", {"iota_e": 0.0}, None),
    ("afftc", {"gap_left_max_d": -2.5e5}, None),
    ("afftc_nonsmooth", {"slope_init_e": 1.5}, None),
    ("afftc", {"P_f": 1e-308}, None),
    ("pd", {"differentiate": 0.5}, None),
    ("none", {"kernel": 2.0}, None),
])
def test_a_bad_start_logs_the_pythonfmu_error(editions, tmp_path, name, parameters, inputs):
    input_names = [f"command_{j}" for j in "def"] if name == "actuator" else MEASUREMENT_NAMES
    outputs = ACTUATOR_OUTPUTS if name == "actuator" else CONTROLLER_OUTPUTS
    first = np.zeros((1, len(input_names)))
    if inputs is not None:
        first[0, :3] = inputs
    (_, errors_py, _), (_, errors_nat, _) = both(editions, tmp_path, name, first, input_names,
                                                 outputs, parameters)
    # pythonfmu's binary adds a line of its own after the slave's
    assert errors_py[0].startswith("component: exitInitializationMode at t = 0 s: ")
    assert errors_nat == errors_py[:1]


@pytest.mark.parametrize("name", ["actuator", "afftc", "afftc_no_inverse", "pd"])
def test_a_non_finite_input_in_a_step_logs_the_pythonfmu_error(editions, closed_loop,
                                                                tmp_path, name):
    key = "actuator" if name == "actuator" else "controller"
    input_names = [f"command_{j}" for j in "def"] if name == "actuator" else MEASUREMENT_NAMES
    outputs = ACTUATOR_OUTPUTS if name == "actuator" else CONTROLLER_OUTPUTS
    inputs = closed_loop[key][:40].copy()
    inputs[30, 1] = math.inf
    (py, errors_py, _), (nat, errors_nat, _) = both(editions, tmp_path, name, inputs,
                                                    input_names, outputs)
    assert errors_py[0].startswith("component: doStep at t = 1.74 s: ")
    assert errors_nat == errors_py[:1]
    assert_agree(py, nat, identical=True)


@pytest.mark.parametrize("name", ["actuator", "afftc"])
def test_kernel_0_is_a_warning_in_the_native_edition(editions, closed_loop, tmp_path, name):
    """The pythonfmu edition runs its numpy reference without a word; the native edition
    has the C path only and says so."""
    key = "actuator" if name == "actuator" else "controller"
    input_names = [f"command_{j}" for j in "def"] if name == "actuator" else MEASUREMENT_NAMES
    outputs = ACTUATOR_OUTPUTS if name == "actuator" else CONTROLLER_OUTPUTS
    (py, _, warnings_py), (nat, errors, warnings) = both(
        editions, tmp_path, name, closed_loop[key][:300], input_names, outputs, {"kernel": 0})
    assert errors == [] and warnings_py == []
    assert len(warnings) == 1 and warnings[0].endswith(
        "kernel = 0: the native FMU has the compiled C path only; running it")
    assert_agree(py, nat, identical=name == "actuator")
