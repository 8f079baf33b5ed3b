"""Bad input from a host to the native FMUs' FMI 2.0 wrapper (fmus/csrc/fmi2_wrapper.c).

Every case gets fmi2Error (NULL from fmi2Instantiate) and one log line naming the
instance, the call and the cause, never a crash; fmi2FreeInstance after it is safe. The
cases fmi2_host can express run there too (its exit status and its standard error), the
rest through tests/native_driver.py (ctypes on the linux64 binary). Where the pythonfmu
edition reports the same fault, its line in fmpy is the expected one.
"""
import ctypes
import math
import re
import shutil
import subprocess

import pytest

from fmus.host import run_host, unpack_fmu
from fmi_helpers import Slave
from native_driver import CO_SIMULATION, ERROR, MODEL_EXCHANGE, OK, Callbacks, Fmi2Library

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def folders(native_fmus, tmp_path_factory):
    base = tmp_path_factory.mktemp("native_bad")
    return {name: unpack_fmu(native_fmus[name], base / name)
            for name in ("riser_plant", "actuator", "afftc")}


@pytest.fixture(scope="module")
def libraries(folders):
    return {name: Fmi2Library(folder) for name, folder in folders.items()}


@pytest.fixture
def plant(libraries):
    lib = libraries["riser_plant"]
    lib.raw.clear()
    return lib


# -- calls out of order -------------------------------------------------------------------

def _instantiated(lib):
    return lib.instantiate()


def _initialising(lib):
    c = lib.instantiate()
    assert lib.fmi2EnterInitializationMode(c) == OK
    return c


def _terminated(lib):
    c = lib.initialised()
    assert lib.fmi2Terminate(c) == OK
    return c


def _failed(lib):
    c = lib.initialised()
    assert lib.fmi2DoStep(c, 0.0, -1.0, 1) == ERROR
    return c


_SETUP = ("fmi2SetupExperiment", (0, 0.0, 0.0, 0, 0.0))
_STEP = ("fmi2DoStep", (0.0, 0.1, 1))


@pytest.mark.parametrize("state, call, phase", [
    (_instantiated, _STEP, "instantiated"),
    (_instantiated, ("fmi2ExitInitializationMode", ()), "instantiated"),
    (_instantiated, ("fmi2Terminate", ()), "instantiated"),
    (_initialising, ("fmi2EnterInitializationMode", ()), "in initialisation mode"),
    (_initialising, _SETUP, "in initialisation mode"),
    (_initialising, _STEP, "in initialisation mode"),
    (lambda lib: lib.initialised(), ("fmi2ExitInitializationMode", ()), "in step mode"),
    (lambda lib: lib.initialised(), ("fmi2EnterInitializationMode", ()), "in step mode"),
    (lambda lib: lib.initialised(), _SETUP, "in step mode"),
    (_terminated, _STEP, "terminated"),
    (_terminated, ("fmi2Terminate", ()), "terminated"),
    (_failed, _STEP, "failed"),
    (_failed, ("fmi2ExitInitializationMode", ()), "failed"),
], ids=lambda x: x if isinstance(x, str) else getattr(x, "__name__", None))
def test_a_call_out_of_order_is_refused_by_name(plant, state, call, phase):
    c = state(plant)
    assert c
    name, args = call
    assert getattr(plant, name)(c, *args) == ERROR
    assert plant.last_error() == f"instance1: {name}: not allowed when the instance is {phase}"
    plant.fmi2FreeInstance(c)


def test_after_an_error_only_getters_reset_and_free_work(plant):
    c = plant.initialised()
    assert plant.set_real(c, ["tip_d"], [1.0]) == ERROR          # an output: refused
    assert plant.fmi2DoStep(c, 0.0, 0.1, 1) == ERROR
    assert plant.last_error().endswith("not allowed when the instance is failed")
    status, values = plant.get_real(c, ["tip_d"])
    assert status == OK and math.isfinite(values[0])
    assert plant.fmi2Reset(c) == OK
    assert plant.fmi2EnterInitializationMode(c) == OK           # usable again after reset
    assert plant.fmi2ExitInitializationMode(c) == OK
    assert plant.fmi2DoStep(c, 0.0, 0.1, 1) == OK
    plant.fmi2FreeInstance(c)


def test_an_unsupported_call_fails_alone(plant):
    c = plant.initialised()
    state = ctypes.c_void_p()
    assert plant.fmi2GetFMUstate(c, ctypes.byref(state)) == ERROR
    assert plant.last_error() == ("instance1: fmi2GetFMUstate: not supported by this FMU "
                                  "(see its model description)")
    assert plant.fmi2DoStep(c, 0.0, 0.1, 1) == OK
    plant.fmi2FreeInstance(c)


# -- NULL pointers ------------------------------------------------------------------------

def test_null_callbacks_or_logger_give_null(plant):
    assert plant.instantiate(callbacks=None) is None
    silent = Callbacks()                                  # every member NULL
    assert plant.instantiate(callbacks=silent) is None
    assert plant.raw == []                                # nobody to tell


@pytest.mark.parametrize("call", ["fmi2SetReal", "fmi2GetReal", "fmi2SetInteger",
                                  "fmi2GetInteger", "fmi2SetBoolean", "fmi2GetBoolean",
                                  "fmi2SetString", "fmi2GetString"])
@pytest.mark.parametrize("null", ["value references", "values"])
def test_null_arrays_with_values_to_move_are_refused(plant, call, null):
    c = plant.initialised()
    vr = (ctypes.c_uint * 1)(plant.vr["force_d"])
    values = (ctypes.c_double * 1)(1.0)
    args = (None, values) if null == "value references" else (vr, None)
    assert getattr(plant, call)(c, args[0], 1, args[1]) == ERROR
    assert plant.last_error() == f"instance1: {call}: NULL {null} with 1 value references"
    plant.fmi2FreeInstance(c)


def test_null_arrays_with_nothing_to_move_are_fine(plant):
    c = plant.initialised()
    for call in ("fmi2SetReal", "fmi2GetReal", "fmi2SetInteger", "fmi2GetInteger"):
        assert getattr(plant, call)(c, None, 0, None) == OK, call
    plant.fmi2FreeInstance(c)


def test_a_null_component_is_an_error_everywhere(plant):
    for name in ("fmi2SetupExperiment", "fmi2EnterInitializationMode",
                 "fmi2ExitInitializationMode", "fmi2DoStep", "fmi2Terminate", "fmi2Reset",
                 "fmi2SetReal", "fmi2GetReal", "fmi2SetInteger", "fmi2GetInteger",
                 "fmi2SetDebugLogging", "fmi2CancelStep", "fmi2GetRealStatus",
                 "fmi2GetFMUstate"):
        function = getattr(plant, name)
        args = [None] + [0] * (len(function.argtypes) - 1)
        args = [None if t in (ctypes.c_void_p,) else a
                for t, a in zip(function.argtypes, args)]
        assert function(*args) == ERROR, name
    plant.fmi2FreeInstance(None)


def test_null_categories_and_null_status_value_are_refused(plant):
    c = plant.initialised()
    assert plant.fmi2SetDebugLogging(c, 1, 2, None) == ERROR
    assert plant.last_error() == "instance1: fmi2SetDebugLogging: NULL categories with 2 " \
                                 "categories"
    plant.fmi2FreeInstance(c)
    c = plant.initialised()
    assert plant.fmi2GetRealStatus(c, 2, None) == ERROR    # fmi2LastSuccessfulTime
    assert plant.last_error() == "instance1: fmi2GetRealStatus: NULL value"
    plant.fmi2FreeInstance(c)


# -- instantiation ------------------------------------------------------------------------

def test_a_wrong_or_null_guid_gives_null_naming_both(plant):
    assert plant.instantiate(guid=b"{not-this-one}") is None
    assert plant.last_error() == (f"instance1: fmi2Instantiate: GUID '{{not-this-one}}' is "
                                  f"not this FMU's, {plant.guid}")
    assert plant.instantiate(guid=b"") is None
    assert plant.lib.fmi2Instantiate(b"instance1", CO_SIMULATION, None,
                                     plant.resource_uri(), ctypes.byref(plant.callbacks),
                                     0, 1) is None
    assert plant.last_error() == (f"instance1: fmi2Instantiate: GUID NULL is not this FMU's, "
                                  f"{plant.guid}")


def test_a_missing_or_null_resource_folder_gives_null(plant, tmp_path):
    missing = (tmp_path / "no such folder" / "resources").as_uri()
    assert "%20" in missing                        # a '%' in the message: escaped for printf
    assert plant.instantiate(resources=missing.encode()) is None
    assert plant.last_error() == (f"instance1: fmi2Instantiate: the resource folder "
                                  f"{missing} does not exist")
    for nothing in (b"", None):
        assert plant.lib.fmi2Instantiate(b"instance1", CO_SIMULATION, plant.guid.encode(),
                                         nothing, ctypes.byref(plant.callbacks), 0, 1) is None
        assert plant.last_error() == ("instance1: fmi2Instantiate: no resource location "
                                      "(NULL or empty)")


def test_model_exchange_and_an_empty_name_give_null(plant):
    assert plant.instantiate(kind=MODEL_EXCHANGE) is None
    assert plant.last_error() == ("instance1: fmi2Instantiate: riser_plant supports "
                                  "co-simulation only (fmuType = 0)")
    assert plant.instantiate(name=b"") is None
    assert plant.last_error() == ("riser_plant: fmi2Instantiate: the instance name is NULL "
                                  "or empty")


def test_a_percent_in_the_instance_name_is_not_a_format(plant):
    c = plant.instantiate(name=b"riser%s%n")
    assert c
    assert plant.fmi2DoStep(c, 0.0, 0.1, 1) == ERROR
    assert plant.last_error() == ("riser%s%n: fmi2DoStep: not allowed when the instance is "
                                  "instantiated")
    plant.fmi2FreeInstance(c)


# -- values -------------------------------------------------------------------------------

def test_an_unknown_value_reference_is_refused(plant):
    c = plant.instantiate()
    unknown = max(plant.vr.values()) + 1000
    assert plant.set_real(c, [unknown], [1.0]) == ERROR
    assert plant.last_error() == (f"instance1: fmi2SetReal: no variable has value reference "
                                  f"{unknown}")
    plant.fmi2FreeInstance(c)


def test_a_wrong_type_is_refused_naming_the_variable(plant):
    c = plant.instantiate()
    assert plant.set_integer(c, ["L"], [1]) == ERROR
    assert plant.last_error() == (f"instance1: fmi2SetInteger: variable 'L' (value reference "
                                  f"{plant.vr['L']}) is Real")
    plant.fmi2FreeInstance(c)
    c = plant.instantiate()
    assert plant.set_real(c, ["n_segments"], [10.0]) == ERROR
    assert plant.last_error().endswith(f"variable 'n_segments' (value reference "
                                       f"{plant.vr['n_segments']}) is Integer")
    vr = (ctypes.c_uint * 1)(plant.vr["L"])
    flag = (ctypes.c_int * 1)(1)
    plant.fmi2FreeInstance(c)
    c = plant.instantiate()
    assert plant.fmi2SetBoolean(c, vr, 1, flag) == ERROR
    assert plant.last_error() == (f"instance1: fmi2SetBoolean: no Boolean variable has value "
                                  f"reference {plant.vr['L']}")
    plant.fmi2FreeInstance(c)


def test_setting_an_output_is_refused_and_changes_nothing(plant):
    c = plant.initialised()
    _, before = plant.get_real(c, ["tip_d", "force_d"])
    assert plant.set_real(c, ["force_d", "tip_d"], [5.0, 1.0]) == ERROR
    assert plant.last_error() == "instance1: fmi2SetReal: variable 'tip_d' is an output: it " \
                                 "cannot be set"
    assert plant.get_real(c, ["tip_d", "force_d"]) == (OK, before)   # all or nothing
    plant.fmi2FreeInstance(c)


def test_a_fixed_parameter_after_initialisation_is_refused(plant):
    c = plant.initialised()
    assert plant.set_real(c, ["L"], [100.0]) == ERROR
    assert plant.last_error() == ("instance1: fmi2SetReal: parameter 'L' is fixed: it can only "
                                  "be set before initialisation ends")
    plant.fmi2FreeInstance(c)


def test_a_tunable_parameter_after_initialisation_is_taken(libraries):
    actuator = libraries["actuator"]
    actuator.raw.clear()
    c = actuator.initialised()
    assert actuator.set_real(c, ["slope_d"], [2.0]) == OK
    assert actuator.fmi2DoStep(c, 0.0, 0.1, 1) == OK, actuator.raw
    assert actuator.set_real(c, ["slope_d"], [math.inf]) == OK      # checked at the step
    assert actuator.fmi2DoStep(c, 0.1, 0.1, 1) == ERROR
    assert actuator.last_error() == ("instance1: doStep at t = 0.1 s: parameter 'slope_d' = "
                                     "inf: must be finite")
    actuator.fmi2FreeInstance(c)


def _pythonfmu_error(fmu, unzip_dir, parameters, inputs, step):
    """The error lines of the pythonfmu edition ``fmu`` in fmpy for the same fault."""
    slave = Slave(fmu, unzip_dir, name="instance1")
    try:
        slave.fmu.setupExperiment(startTime=0.0)
        slave.set(**parameters)
        slave.fmu.enterInitializationMode()
        slave.fmu.exitInitializationMode()
        slave.set(**inputs)
        slave.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=step)
    except Exception:
        pass
    # not freed: after fmi2FreeInstance of a pythonfmu 0.7.0 slave whose call failed, this
    # process crashes later in the garbage collector (seen with L = -1 and a zero step)
    return slave.errors()


@pytest.mark.parametrize("parameters, inputs, step, expected", [
    ({"L": -1.0}, {}, 0.1, "exitInitializationMode at t = 0 s: parameter 'L' = -1.0: must be"),
    ({"L": math.nan}, {}, 0.1, "exitInitializationMode at t = 0 s: parameter 'L' = nan: must "
                               "be finite"),
    ({}, {"force_d": math.nan}, 0.1, "doStep at t = 0 s: input 'force_d' = nan"),
    ({}, {"force_e": -math.inf}, 0.1, "doStep at t = 0 s: input 'force_e' = -inf"),
    ({}, {}, 0.0, "doStep at t = 0 s: communication step = 0.0: must be positive"),
    ({}, {}, -0.1, "doStep at t = 0 s: communication step = -0.1: must be positive"),
    ({}, {}, math.nan, "doStep at t = 0 s: communication step = nan: must be positive"),
], ids=["negative-L", "nan-L", "nan-input", "inf-input", "zero-step", "negative-step",
        "nan-step"])
def test_a_bad_value_fails_with_the_python_slaves_line(plant, built_fmus, tmp_path,
                                                       parameters, inputs, step, expected):
    c = plant.instantiate()
    assert plant.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
    if parameters:
        assert plant.set_real(c, list(parameters), list(parameters.values())) == OK
    assert plant.fmi2EnterInitializationMode(c) == OK
    status = plant.fmi2ExitInitializationMode(c)
    if status == OK:
        if inputs:
            assert plant.set_real(c, list(inputs), list(inputs.values())) == OK
        status = plant.fmi2DoStep(c, 0.0, step, 1)
    assert status == ERROR
    line = plant.last_error()
    assert line.startswith(f"instance1: {expected}"), line
    assert plant.fmi2DoStep(c, 0.0, 0.1, 1) == ERROR                 # the instance failed
    plant.fmi2FreeInstance(c)
    assert line in _pythonfmu_error(built_fmus["riser_plant"], tmp_path / "unzipped",
                                    parameters, inputs, step)


# -- the same faults through fmi2_host ----------------------------------------------------

def test_the_c_host_reports_a_bad_parameter_and_exits_1(host, folders, tmp_path):
    run = run_host(host, folders["riser_plant"], stop=1.0, step=0.1, parameters=["L=-1"],
                   env={}, csv=tmp_path / "out.csv")
    assert run.returncode == 1, run.stderr
    assert ("[Error] instance1 logStatusError: instance1: exitInitializationMode at t = 0 s: "
            "parameter 'L' = -1.0: must be") in run.stderr
    assert "fmi2ExitInitializationMode returned fmi2Error (instance 1)" in run.stderr


def test_the_c_host_reports_a_wrong_guid_and_a_missing_resource_folder(host, native_fmus,
                                                                        tmp_path):
    folder = unpack_fmu(native_fmus["riser_plant"], tmp_path / "edited fmu")
    description = folder / "modelDescription.xml"
    text = description.read_text()
    real = re.search(r'guid="([^"]+)"', text).group(1)
    description.write_text(text.replace(real, "{00000000-0000-0000-0000-000000000000}"))
    run = run_host(host, folder, stop=1.0, step=0.1, env={}, csv=tmp_path / "out.csv")
    assert run.returncode == 1, run.stderr
    assert ("instance1: fmi2Instantiate: GUID '{00000000-0000-0000-0000-000000000000}' is "
            f"not this FMU's, {real}") in run.stderr
    assert "fmi2Instantiate returned NULL (instance 1)" in run.stderr
    description.write_text(text)
    shutil.rmtree(folder / "resources")
    run = run_host(host, folder, stop=1.0, step=0.1, env={}, csv=tmp_path / "out.csv")
    assert run.returncode == 1, run.stderr
    uri = (folder / "resources").as_uri()
    assert f"fmi2Instantiate: the resource folder {uri} does not exist" in run.stderr


def _valgrind(host, folder, tmp_path, *options):
    exe = shutil.which("valgrind")
    if exe is None:
        pytest.skip("valgrind is not installed")
    # memory errors give 99; leaks are listed, and those from the FMU's binary counted
    # (the host itself leaves its few arrays to the exit)
    return subprocess.run([exe, "-q", "--error-exitcode=99", "--leak-check=full",
                           "--errors-for-leak-kinds=none", str(host), "-t", "0.5",
                           "-h", "0.1", "-c", str(tmp_path / "v.csv"), *options, str(folder)],
                          capture_output=True, text=True, env={}, timeout=120)


def test_valgrind_finds_nothing_in_a_good_and_a_bad_run(host, folders, tmp_path):
    good = _valgrind(host, folders["riser_plant"], tmp_path, "-n", "2")
    assert good.returncode == 0, good.stderr
    bad = _valgrind(host, folders["riser_plant"], tmp_path, "-p", "L=-1")
    assert bad.returncode == 1, bad.stderr       # the FMI error, not a memory error (99)
    assert "parameter 'L' = -1.0: must be" in bad.stderr
    for run in (good, bad):
        assert "are definitely lost" in run.stderr     # the host's own: the listing works
        assert "riser_plant.so" not in run.stderr      # no leak or error from the FMU
