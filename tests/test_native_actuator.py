"""The native actuator (fmus/csrc/actuator_model.c) against the Python core with kernel = 1.

Every output at every step within 1e-12 relative on the paper's closed-loop commands,
under every fault, with a mid-run retune; every parameter error with the Python's
message; independence of two cores, a failed start, a non-finite command.
"""
from __future__ import annotations

import math
import random

import numpy as np
import pytest

from actuator import DIRECTIONS, PARAMETER_TABLE, Actuator, ActuatorParameters, ParameterError
from native_harness import Model as NativeModel
from native_harness import Agreement, NativeError, paper_run

from test_actuator_parameters import BAD

OUTPUTS = [f"force_{j}" for j in DIRECTIONS] + [f"backlash_{j}" for j in DIRECTIONS]
COMMANDS = [f"command_{j}" for j in DIRECTIONS]
H = 0.06
RTOL = 1e-12


@pytest.fixture(scope="module")
def commands():
    """The actuator's commands of the paper's closed loop (pythonfmu FMUs), (steps, 3)."""
    run = paper_run()
    return np.stack([run[f"actuator.{c}"] for c in COMMANDS], axis=1)


def python_outputs(act: Actuator) -> np.ndarray:
    out = np.empty(6)
    act.write_outputs(out)
    return out


def start_both(params: dict, command, t0: float = 0.0):
    act = Actuator(ActuatorParameters.from_flat(params), kernel=True)
    assert act.kernel_in_use == "compiled"
    act.reset(t0, command)
    native = NativeModel("actuator")
    native.set(params)
    native.set(dict(zip(COMMANDS, command)))
    assert native.start(t0) == ""
    return act, native


def run_both(params: dict, commands: np.ndarray, t0: float = 0.0, retunes=None,
             agreement: Agreement | None = None) -> Agreement:
    """Step both over ``commands``; ``retunes`` maps a step index to new parameters set
    before that step."""
    agreement = agreement or Agreement(RTOL)
    act, native = start_both(params, commands[0], t0)
    agreement.check(native.get(OUTPUTS), python_outputs(act), "start")
    current = dict(params)
    for k, w in enumerate(commands[1:]):
        if retunes and k in retunes:
            current = {**current, **retunes[k]}
            act.set_parameters(ActuatorParameters.from_flat(current))
            native.set(current)
            assert native.retune() == ""
            agreement.check(native.get(OUTPUTS), python_outputs(act), f"retune {k}")
        t = t0 + k * H
        act.step(w, H, t_start=t)
        native.set(dict(zip(COMMANDS, w)))
        native.step(t, H)
        agreement.check(native.get(OUTPUTS), python_outputs(act), f"step {k} t = {t}")
    native.free()
    return agreement


SCENARIOS = {
    "paper": {},
    "healthy": {f"{f}_{j}": v for j in DIRECTIONS
                for f, v in (("effectiveness", 1.0), ("fault_amplitude", 0.0))},
    "zero gaps": {f"{f}_{j}": 0.0 for j in DIRECTIONS for f in ("gap_right", "gap_left")},
    "onsets mid-run": {"effectiveness_start_d": 60.0, "effectiveness_start_e": 80.0,
                       "fault_start_d": 50.0, "fault_start_f": 100.0,
                       "fault_frequency_e": 3.7, "effectiveness_f": 0.2},
    "stuck": {"stuck_d": 1.0, "stuck_start_d": 120.0, "stuck_f": 1.0, "stuck_start_f": 0.0},
    "lag": {"lag_time_constant_d": 0.5, "lag_time_constant_e": 0.01,
            "lag_time_constant_f": 3.0},
    "saturation": {"force_limit_d": 2e5, "force_limit_e": 5e4, "force_limit_f": 1e6},
    "everything": {"lag_time_constant_d": 0.3, "force_limit_d": 3e5, "stuck_e": 1.0,
                   "stuck_start_e": 30.0, "slope_f": 1.7, "gap_right_f": 1e5,
                   "gap_left_f": -5e4, "effectiveness_start_f": 10.0,
                   "fault_amplitude_e": 5e4, "fault_start_e": 15.0},
}


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_every_output_agrees_on_the_closed_loop_commands(scenario, commands):
    agreement = run_both(SCENARIOS[scenario], commands)
    assert agreement.checked == 6 * len(commands)


def test_a_late_start_time_and_a_rich_command(commands):
    rng = np.random.default_rng(7)
    rich = np.cumsum(rng.normal(0.0, 2e5, (1500, 3)), axis=0) \
        + 1e6 * np.sin(np.arange(1500)[:, None] * np.array([0.05, 0.3, 1.1]))
    params = {**SCENARIOS["everything"], "stuck_start_e": 130.0}
    run_both(params, rich, t0=100.0)


def test_the_paper_run_is_bit_identical(commands):
    """Steps are the same kernel on the same context; the start is numpy in the Python
    (np.sin) and libm here: on this platform they round alike."""
    agreement = run_both({}, commands)
    assert agreement.identical == agreement.checked


RETUNES = {
    # a stuck fault switched on at once (it holds the output of that time), a lag and an
    # effectiveness drop mid-run, then everything healthy again
    "stuck now": {400: {"stuck_d": 1.0, "stuck_start_d": 0.0, "lag_time_constant_e": 0.4},
                  900: {"stuck_d": 0.0}, 1300: {"stuck_d": 1.0, "stuck_start_d": 90.0}},
    "lag and faults": {200: {"lag_time_constant_d": 1.0, "lag_time_constant_f": 0.05},
                       700: {"effectiveness_d": 0.3, "effectiveness_start_d": 0.0,
                             "fault_amplitude_f": 2e4, "fault_start_f": 45.0},
                       1000: {"lag_time_constant_d": 0.0, "force_limit_e": 1e5}},
    "stuck everywhere": {100: {f"stuck_{j}": 1.0 for j in DIRECTIONS},
                         101: {"stuck_start_e": 1e9}, 500: {"stuck_f": 0.0}},
}


@pytest.mark.parametrize("case", RETUNES)
def test_a_mid_run_retune_agrees(case, commands):
    # saturation on d and a lag on f: the output a stuck fault holds is not the lag state
    run_both({"lag_time_constant_f": 0.2, "force_limit_d": 2e5, "force_limit_f": 3e5},
             commands, retunes=RETUNES[case])


# -- parameter errors -------------------------------------------------------------


def python_message(params: dict) -> str:
    with pytest.raises(ParameterError) as info:
        ActuatorParameters.from_flat(params)
    return str(info.value)


def native_start_message(params: dict) -> str:
    native = NativeModel("actuator")
    native.set(params)
    with pytest.raises(NativeError) as info:
        native.start(0.0)
    native.free()          # after a failed start
    return info.value.message


@pytest.mark.parametrize("field,value,reason", BAD)
@pytest.mark.parametrize("j", DIRECTIONS)
def test_every_bad_value_has_the_python_message(field, value, reason, j):
    params = {f"{field}_{j}": value}
    assert native_start_message(params) == python_message(params)


def _bad_values():
    """For each parameter with a rule, values that break it (and some that do not)."""
    bad = {"slope": (0.0, -0.0, -2.5, 1e-300), "gap_right": (-1e-9, 0.0, 7.0),
           "gap_left": (1e-9, 0.0, -7.0), "effectiveness": (0.0, 1.0000000000000002, 1.0, 0.1),
           "lag_time_constant": (-5e-324, 0.0), "force_limit": (-1.0, 0.0),
           "stuck": (0.5, 2.0, -1.0, 1.0, 0.0)}
    return [(f"{field}_{j}", v) for field, values in bad.items() for j in DIRECTIONS
            for v in values + (math.nan, math.inf, -math.inf)]


def test_the_first_bad_parameter_is_named_as_the_python_names_it():
    rng = random.Random(11)
    candidates = _bad_values() + [(name, math.nan) for name, *_ in PARAMETER_TABLE]
    refused = 0
    for _ in range(400):
        params = dict(rng.sample(candidates, rng.randint(1, 5)))
        try:
            ActuatorParameters.from_flat(params)
        except ParameterError as error:
            refused += 1
            assert native_start_message(params) == str(error), params
        else:
            native = NativeModel("actuator")
            native.set(params)
            assert native.start(0.0) == ""
    assert refused > 300


def test_a_bad_retune_is_refused_and_changes_nothing(commands):
    act, native = start_both({"lag_time_constant_d": 0.3}, commands[0])
    for k, w in enumerate(commands[1:200]):
        if k == 100:
            bad = {"lag_time_constant_d": 0.3, "effectiveness_e": 1.5, "stuck_f": 0.5}
            native.set(bad)
            with pytest.raises(NativeError) as info:
                native.retune()
            assert info.value.message == python_message(bad)
            native.set({"lag_time_constant_d": 0.3, "effectiveness_e": 0.5, "stuck_f": 0.0})
        act.step(w, H, t_start=k * H)
        native.set(dict(zip(COMMANDS, w)))
        native.step(k * H, H)
        np.testing.assert_array_equal(native.get(OUTPUTS), python_outputs(act))


# -- inputs, kernel, life cycle ----------------------------------------------------------


def python_error(action) -> str:
    with pytest.raises(ValueError) as info:
        action()
    return str(info.value)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("j", range(3))
def test_a_non_finite_command_is_refused_and_leaves_the_state(bad, j, commands):
    act, native = start_both({"lag_time_constant_d": 0.7}, commands[0])
    reference = Actuator(ActuatorParameters.from_flat({"lag_time_constant_d": 0.7}),
                         kernel=True)
    reference.reset(0.0, commands[0])
    for k, w in enumerate(commands[1:120]):
        if k == 60:
            wrong = w.copy()
            wrong[j] = bad
            wrong[(j + 1) % 3] = math.nan          # a later one is not named
            with pytest.raises(ValueError) as refused:
                act.step(wrong, H, t_start=k * H)
            expected = str(refused.value)
            native.set(dict(zip(COMMANDS, wrong)))
            with pytest.raises(NativeError) as info:
                native.step(k * H, H)
            assert info.value.message == expected
            np.testing.assert_array_equal(native.get(OUTPUTS), python_outputs(reference))
        for core in (act, reference):
            core.step(w, H, t_start=k * H)
        native.set(dict(zip(COMMANDS, w)))
        native.step(k * H, H)
        np.testing.assert_array_equal(native.get(OUTPUTS), python_outputs(reference))


def slave_start_error(params: dict, command, t0: float = 0.0) -> str:
    """The error of the slave's start (fmus/actuator_slave.py start_core, under the
    errstate of exitInitializationMode) on these parameters and inputs."""
    with pytest.raises((ValueError, FloatingPointError)) as info:
        with np.errstate(over="raise", divide="raise", invalid="raise", under="ignore"):
            act = Actuator(ActuatorParameters.from_flat(params), kernel=True)
            act.reset(t0, command)
    return str(info.value)


def native_start_error(params: dict, command, t0: float = 0.0) -> str:
    native = NativeModel("actuator")
    native.set({**params, **dict(zip(COMMANDS, command))})
    with pytest.raises(NativeError) as info:
        native.start(t0)
    native.free()
    return info.value.message


@pytest.mark.parametrize("command", [[1.0, math.inf, math.nan], [math.nan, 0.0, 0.0],
                                     [0.0, 0.0, -math.inf]])
def test_a_non_finite_command_at_the_start_has_the_python_message(command):
    assert native_start_error({}, command) == slave_start_error({}, command)


@pytest.mark.parametrize("params, command, t0", [
    ({"slope_e": 1e300, "gap_right_e": 1e10}, [0.0, 0.0, 0.0], 0.0),  # in the core's build
    ({"slope_e": 1e300, "gap_right_e": 0.0, "gap_left_e": 0.0}, [0.0, 1e300, 0.0], 0.0),
    ({"gap_left_f": -1.7e308}, [0.0, 0.0, 1.7e308], 0.0),  # the subtraction
    ({"gap_right_d": 1.7e308}, [-1.7e308, 0.0, 0.0], 0.0),
    ({"fault_frequency_d": 1e300}, [0.0, 0.0, 0.0], 1e10),  # omega t0, not yet started
    ({"fault_frequency_d": 1e300, "fault_start_d": 1e11}, [0.0, 0.0, 0.0], 1e10),
    ({"fault_amplitude_e": 1.7e308, "fault_start_e": 0.0, "effectiveness_e": 1.0,
      "gap_right_e": 0.0}, [0.0, 1.7e308, 0.0], 1.0),     # eta b + u_fault
])
def test_overflow_at_the_start_has_the_python_message(params, command, t0):
    assert native_start_error(params, command, t0) == slave_start_error(params, command, t0)


def test_a_force_out_of_range_in_a_step_has_the_python_message():
    params = {"slope_e": 1e300}
    act, native = start_both(params, [0.0, 0.0, 0.0])
    expected = python_error(lambda: act.step([0.0, 1e300, 0.0], H, t_start=0.0))
    native["command_e"] = 1e300
    with pytest.raises(NativeError) as info:
        native.step(0.0, H)
    assert info.value.message == expected
    np.testing.assert_array_equal(native.get(OUTPUTS), python_outputs(act))


@pytest.mark.parametrize("t, h", [(0.0, 0.0), (0.0, -0.06), (0.0, math.inf), (0.0, math.nan),
                                  (math.nan, 0.06), (-math.inf, 0.06)])
def test_a_bad_step_has_the_python_message(t, h):
    act, native = start_both({}, [0.0, 0.0, 0.0])
    expected = python_error(lambda: act.step([0.0, 0.0, 0.0], h, t_start=t))
    with pytest.raises(NativeError) as info:
        native.step(t, h)
    assert info.value.message == expected


def test_kernel_0_runs_the_compiled_path_with_a_warning(commands):
    native = NativeModel("actuator")
    native["kernel"] = 0
    assert native.start(0.0) == "kernel = 0: the native FMU has the compiled C path only; " \
                                "running it"
    act = Actuator(ActuatorParameters(), kernel=True)
    act.reset(0.0, [0.0, 0.0, 0.0])
    for k, w in enumerate(commands[:50]):
        act.step(w, H, t_start=k * H)
        native.set(dict(zip(COMMANDS, w)))
        native.step(k * H, H)
        np.testing.assert_array_equal(native.get(OUTPUTS), python_outputs(act))


def test_two_cores_in_one_process_are_independent(commands):
    one = {"lag_time_constant_d": 0.5, "stuck_e": 1.0, "stuck_start_e": 20.0}
    two = {"force_limit_d": 1e5, "effectiveness_f": 0.9}
    act1, native1 = start_both(one, commands[0])
    act2, native2 = start_both(two, -commands[0])
    for k, w in enumerate(commands[1:800]):
        for act, native, sign in ((act1, native1, 1.0), (act2, native2, -1.0)):
            act.step(sign * w, H, t_start=k * H)
            native.set(dict(zip(COMMANDS, sign * w)))
            native.step(k * H, H)
        for act, native in ((act1, native1), (act2, native2)):
            np.testing.assert_array_equal(native.get(OUTPUTS), python_outputs(act))


def test_free_after_a_failed_start_and_of_nothing():
    native = NativeModel("actuator")
    native["slope_d"] = -1.0
    with pytest.raises(NativeError):
        native.start(0.0)
    with pytest.raises(NativeError, match="before the actuator started"):
        native.step(0.0, H)
    native.free()
    native.free()
    native.lib.model_free(None)


# -- what the binary needs ------------------------------------------------------------

MODELS = ["actuator", "afftc", "afftc_nonsmooth", "afftc_no_inverse", "pd", "none"]


@pytest.mark.parametrize("name", MODELS)
def test_the_model_needs_only_libc_and_libm(name):
    import ctypes.util
    import shutil
    import subprocess

    from native_harness import library

    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("no nm")
    listing = subprocess.run([nm, "-D", "--undefined-only", str(library(name).path)],
                             capture_output=True, text=True, check=True).stdout
    needed = [line.split()[1].split("@")[0] for line in listing.splitlines()
              if line.split()[0] == "U"]
    libraries = [ctypes.CDLL(ctypes.util.find_library(n)) for n in ("c", "m")]
    missing = [s for s in needed if not any(hasattr(lib, s) for lib in libraries)]
    assert needed and not missing, missing


@pytest.mark.parametrize("name", MODELS)
def test_the_model_has_no_global_mutable_state(name, tmp_path):
    """No symbol of the model's object file lives in writable data (.data, .bss; the
    constant tables that hold pointers are in .data.rel.ro, read-only after loading)."""
    import shutil
    import subprocess

    import ckernel
    from fmus import nativebuild
    from native_harness import library

    objdump = shutil.which("objdump")
    if objdump is None:
        pytest.skip("no objdump")
    model_file, kernel = nativebuild.MODELS[name]
    model = nativebuild.CSRC / model_file
    obj = tmp_path / "model.o"
    # the model includes its kernel (one translation unit): both are in the object
    subprocess.run([*ckernel.compiler().split(), *nativebuild.FLAGS, "-fPIC", "-c", "-I",
                    str(library(name).path.parent), "-I", str(nativebuild.CSRC), "-I",
                    str(kernel.parent), str(model), "-o", str(obj)], check=True)
    table = subprocess.run([objdump, "-t", str(obj)], capture_output=True, text=True,
                           check=True).stdout.splitlines()
    sections = {line.split()[-3] for line in table if len(line.split()) >= 5}
    assert ".text" in sections
    assert not sections & {".data", ".bss", "COMMON"}, sections
