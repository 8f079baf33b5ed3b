"""The native FMI 3.0 editions (fmus/csrc/fmi3_wrapper.c): the FMI 3.0 co-simulation API
over the same C models as the native FMI 2.0 editions, bit for bit the same results.

The wrapper's life cycle, value access and refusals are tested on the actuator's
interface with a small stub model (STUB below: outputs from the inputs, an error and a
warning on cue), so they run before and apart from the real models; the comparisons of
the real models need fmus/csrc/<component>_model.c and skip until those exist.
"""
import ctypes
import math
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback
from fmpy.validation import validate_fmu

from fmus import nativebuild
from fmus.build import RECIPES
from host_runs import STEP, TIMES, _inputs

pytestmark = pytest.mark.integration

def has_model(name: str) -> bool:
    """True when the C model of ``name`` (fmus/csrc/<component>_model.c) is in the tree."""
    return (nativebuild.CSRC / nativebuild.MODELS[name][0]).is_file()


HAVE_MODELS = all(has_model(name) for name in nativebuild.MODELS)
needs_models = pytest.mark.skipif(
    not HAVE_MODELS, reason="the C models (fmus/csrc/plant_model.c, actuator_model.c, "
                            "controller_model.c) are not all in this tree yet")


def _with_model(names):
    """``names`` as parameters, each skipped while its C model is missing."""
    return [pytest.param(n, marks=pytest.mark.skipif(
        not has_model(n), reason=f"fmus/csrc/{nativebuild.MODELS[n][0]} is not in this "
                                 "tree yet")) for n in sorted(names)]

#: a model on any component's table: output value n (in table order) = n + (sum of the
#: inputs) * t / 3 + GAIN; GAIN < 0 fails initialisation and retuning, TRIGGER > 1e9 fails
#: a step, WARN < -1e9 makes it warn (the three are slots of the table, named in ROLES)
STUB = r"""
#include <stdio.h>
#include <stdlib.h>
#include "model_table.h"

struct native_core { double t, gain; };

native_core *model_new(void) { return calloc(1, sizeof(native_core)); }
void model_free(native_core *core) { free(core); }

static void outputs(native_core *core, double *values)
{
    double sum = 0.0;
    size_t n = 0;
    for (size_t i = 0; i < NATIVE_N_VARIABLES; i++)
        if (NATIVE_VARIABLES[i].causality == 'i')
            for (size_t k = 0; k < NATIVE_VARIABLES[i].count; k++)
                sum += values[NATIVE_VARIABLES[i].slot + k];
    for (size_t i = 0; i < NATIVE_N_VARIABLES; i++)
        if (NATIVE_VARIABLES[i].causality == 'o')
            for (size_t k = 0; k < NATIVE_VARIABLES[i].count; k++, n++)
                values[NATIVE_VARIABLES[i].slot + k] = (double)n + sum * core->t / 3.0
                                                       + core->gain;
}

static int bad_slope(double *values, char *message)
{
    char text[32];
    if (values[GAIN] >= 0)
        return 0;
    native_repr(values[GAIN], text);
    snprintf(message, NATIVE_MESSAGE_SIZE, "parameter '" GAIN_NAME "' = %s: must be >= 0", text);
    return 1;
}

int model_start(native_core *core, double *values, double start_time, char *message)
{
    if (bad_slope(values, message))
        return 1;
    core->t = start_time;
    core->gain = values[GAIN];
    outputs(core, values);
    return 0;
}

int model_retune(native_core *core, double *values, char *message)
{
    if (bad_slope(values, message))
        return 1;
    core->gain = values[GAIN];
    return 0;
}

int model_step(native_core *core, double *values, double t, double h, char *message)
{
    if (values[TRIGGER] > 1e9) {
        snprintf(message, NATIVE_MESSAGE_SIZE, TRIGGER_NAME " is beyond the stub's range");
        return 1;
    }
    core->t = t + h;
    outputs(core, values);
    if (values[WARN] < -1e9) {
        snprintf(message, NATIVE_MESSAGE_SIZE, WARN_NAME " is very negative");
        return -1;
    }
    return 0;
}
"""


#: the stub's GAIN, TRIGGER and WARN on the tables of the actuator (tunable parameters)
#: and the plant (the station arrays)
ROLES = {"actuator": ("slope_d", "command_d", "command_e"),
         "riser_plant": ("L", "force_d", "force_e")}


# -- building -------------------------------------------------------------------------

@pytest.fixture(scope="module")
def stub(tmp_path_factory):
    """The native FMI 2.0 and FMI 3.0 editions of the actuator and the plant with the
    stub model: {(name, fmi): path}."""
    csrc = tmp_path_factory.mktemp("csrc")
    for source in nativebuild.CSRC.iterdir():
        if source.is_file():
            shutil.copy2(source, csrc / source.name)
    for name, roles in ROLES.items():
        defines = "".join(f"#define {role} V_{var}\n#define {role}_NAME \"{var}\"\n"
                          for role, var in zip(("GAIN", "TRIGGER", "WARN"), roles))
        if name == "riser_plant":   # its kernel needs M_PI: one unit, as plant_model.c
            defines = '#define _USE_MATH_DEFINES\n#include "kernel.c"\n' + defines
        (csrc / nativebuild.MODELS[name][0]).write_text(defines + STUB)
    dest = tmp_path_factory.mktemp("stub_fmus")
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(nativebuild, "CSRC", csrc)
        return {(name, fmi): nativebuild.build_one(name, dest, fmi)
                for name in ROLES for fmi in (2, 3)}


@pytest.fixture(scope="module")
def act(stub):
    return stub["actuator", 3]


@pytest.fixture(scope="module")
def plant(stub):
    return stub["riser_plant", 3]


class _Native(dict):
    """The native editions with the real models, built when first asked for:
    ``native[name, fmi]`` -> path."""

    def __init__(self, dest: Path):
        super().__init__()
        self.dest = dest

    def __missing__(self, key):
        self[key] = nativebuild.build_one(*key[:1], self.dest, key[1])
        return self[key]


@pytest.fixture(scope="module")
def native(tmp_path_factory):
    return _Native(tmp_path_factory.mktemp("native_fmus"))


# -- driving ----------------------------------------------------------------------------

class Instance:
    """One FMU3Slave of a native FMI 3.0 edition with its log lines kept."""

    def __init__(self, fmu: Path, name: str = "inst", folder: str | None = None):
        self.md = read_model_description(fmu)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.size = {v.name: int(v.dimensions[0].start) if v.dimensions else 1
                     for v in self.md.modelVariables}
        self.folder = folder or extract(fmu)
        self.log: list[tuple[int, str]] = []
        self.slave = FMU3Slave(guid=self.md.guid, unzipDirectory=self.folder,
                               instanceName=name,
                               modelIdentifier=self.md.coSimulation.modelIdentifier)
        self.callback = fmi3LogMessageCallback(self._logged)

    def _logged(self, environment, status, category, message):
        self.log.append((status, message.decode()))

    def instantiate(self):
        self.slave.instantiate(logMessage=lambda *a: self._logged(*a))
        return self

    @property
    def messages(self) -> list[str]:
        return [m for _, m in self.log]

    def raw(self, function: str, *args):
        """Call an FMI function as fmpy declares it, without raising on its status."""
        return self.slave._functions[function](*args)

    def get(self, *names) -> list[float]:
        return self.slave.getFloat64([self.vr[n] for n in names],
                                     nValues=sum(self.size[n] for n in names))

    def set(self, **values):
        self.slave.setFloat64([self.vr[n] for n in values], [float(x) for x in values.values()])

    def start(self, **values):
        self.set(**values)
        self.slave.enterInitializationMode(startTime=0.0)
        self.slave.exitInitializationMode()
        return self

    def close(self):
        self.slave.freeInstance()


def _fails(instance: Instance, call, *args) -> str:
    """Run ``call`` (a bound method of the slave), expect fmi3Error; the last log line."""
    before = len(instance.log)
    with pytest.raises(FMICallException) as error:
        call(*args)
    assert "status 3" in str(error.value)
    assert len(instance.log) > before, "no log line"
    status, line = instance.log[-1]
    assert status == 3
    return line


def _outputs3(md):
    return [v.name for v in md.modelVariables if v.causality == "output"]


def _run_pair(fmu2: Path, fmu3: Path, inputs: dict[str, np.ndarray], steps: int):
    """The FMI 2.0 and the FMI 3.0 edition on the same schedule and inputs: two arrays of
    every output (FMI 2.0 order: the arrays' elements in place), one row a step."""
    md2 = read_model_description(fmu2)
    vr2 = {v.name: v.valueReference for v in md2.modelVariables}
    out2 = [v.name for v in md2.modelVariables if v.causality == "output"]
    s2 = FMU2Slave(guid=md2.guid, unzipDirectory=extract(fmu2), instanceName="fmi2",
                   modelIdentifier=md2.coSimulation.modelIdentifier)
    s2.instantiate()
    s2.setupExperiment(startTime=0.0)
    s3 = Instance(fmu3, "fmi3").instantiate()
    names3 = _outputs3(s3.md)
    assert sum(s3.size[n] for n in names3) == len(out2)
    names = list(inputs)

    def put(k):
        s2.setReal([vr2[n] for n in names], [float(inputs[n][k]) for n in names])
        s3.set(**{n: inputs[n][k] for n in names})

    put(0)
    s2.enterInitializationMode()
    s2.exitInitializationMode()
    s3.slave.enterInitializationMode(startTime=0.0)
    s3.slave.exitInitializationMode()
    rows2, rows3 = [s2.getReal([vr2[n] for n in out2])], [s3.get(*names3)]
    for k, t in enumerate(TIMES[:steps]):
        put(k)
        s2.doStep(currentCommunicationPoint=t, communicationStepSize=STEP)
        flags = s3.slave.doStep(currentCommunicationPoint=t, communicationStepSize=STEP)
        assert flags == (False, False, False, t + STEP)
        rows2.append(s2.getReal([vr2[n] for n in out2]))
        rows3.append(s3.get(*names3))
    s2.terminate()
    s2.freeInstance()
    s3.slave.terminate()
    s3.close()
    return np.array(rows2), np.array(rows3)


# -- the package: description, sources, binaries ----------------------------------------

def _cosim(fmu: Path) -> dict[str, str]:
    """The attributes of the model description's CoSimulation element."""
    from xml.etree import ElementTree

    with zipfile.ZipFile(fmu) as z:
        return dict(ElementTree.fromstring(z.read("modelDescription.xml"))
                    .find("CoSimulation").attrib)


@pytest.mark.parametrize("name", sorted(ROLES))
def test_the_stub_editions_validate_and_hold_both_binaries(stub, name):
    fmu = stub[name, 3]
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(fmu)
    assert md.fmiVersion == "3.0"
    assert _cosim(fmu) == {**_cosim(fmu), "needsExecutionTool": "false",
                           "canGetAndSetFMUState": "false", "hasEventMode": "false",
                           "canSerializeFMUState": "false",
                           "providesIntermediateUpdate": "false"}
    with zipfile.ZipFile(fmu) as z:
        names = set(z.namelist())
    identifier = md.coSimulation.modelIdentifier
    assert f"binaries/x86_64-linux/{identifier}.so" in names
    if shutil.which(nativebuild.WIN64_COMPILER):
        assert f"binaries/x86_64-windows/{identifier}.dll" in names
    assert not any(n.startswith("resources/") and n.endswith(".py") for n in names)
    assert not any("fmi3Functions.h" in n for n in names)    # the host brings the headers


def test_the_token_is_the_native_editions_own(stub, act):
    md3, md2 = read_model_description(act), read_model_description(stub["actuator", 2])
    python3 = read_model_description(
        nativebuild._pythonfmu_edition("actuator", act.parents[2], 3))
    assert md3.guid == nativebuild.native_guid(python3.guid, 3)
    assert len({md3.guid, md2.guid, python3.guid}) == 3


def test_the_build_description_lists_what_a_host_compiles(act):
    """fmpy reads (and validates against the FMI 3.0 schema) sources/buildDescription.xml;
    its files are the compiled names, and each is in sources/."""
    (config,) = read_model_description(act).buildConfigurations
    assert config.modelIdentifier == RECIPES["actuator"].identifier
    (files,) = config.sourceFileSets
    assert files.language == "C99"
    assert files.sourceFiles[0] == "fmi3_wrapper.c"
    with zipfile.ZipFile(act) as z:
        names = set(z.namelist())
    # the stub does not #include its kernel: every C file in sources/ is compiled
    assert {f"sources/{f}" for f in files.sourceFiles} == \
        {n for n in names if n.startswith("sources/") and n.endswith(".c")}
    assert len(files.sourceFiles) == len(set(files.sourceFiles)) == 4


def test_a_binary_compiled_from_the_build_description_runs_like_the_shipped_one(
        plant, tmp_path):
    """What buildDescription.xml says (files, definitions, options) suffices to compile
    the FMU on a host's side, and gives the shipped binary's results bit for bit."""
    import ckernel

    cc = ckernel.compiler()
    if cc is None:
        pytest.skip("no C compiler")
    folder = Path(extract(plant, tmp_path / "fmu"))
    md = read_model_description(plant)
    (config,) = md.buildConfigurations
    (files,) = config.sourceFileSets
    from xml.etree import ElementTree
    element = ElementTree.parse(folder / "sources" / "buildDescription.xml").find(
        "BuildConfiguration/SourceFileSet")
    defines = [f"-D{d.name}" for d in files.preprocessorDefinitions]
    library = folder / "binaries" / "x86_64-linux" / f"{config.modelIdentifier}.so"
    library.unlink()
    done = subprocess.run(
        [*cc.split(), "-std=c99", *element.get("compilerOptions").split(), *defines,
         "-shared", "-fPIC", "-I", str(folder / "sources"), "-I",
         str(nativebuild.fmi_headers()), "-o", str(library),
         *(str(folder / "sources" / f) for f in files.sourceFiles), "-lm"],
        capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert library.is_file()

    def run(where):
        inst = Instance(plant, folder=str(where)).instantiate()
        inst.start(force_d=1.5, force_e=-0.25)
        for k in range(5):
            inst.slave.doStep(currentCommunicationPoint=k * 0.1, communicationStepSize=0.1)
        out = inst.get("tip_d", "station_d", "energy")
        inst.close()
        return out

    assert run(folder) == run(extract(plant))


def test_the_windows_binary_exports_the_fmi3_api(act, tmp_path):
    objdump = shutil.which("x86_64-w64-mingw32-objdump")
    if not shutil.which(nativebuild.WIN64_COMPILER) or objdump is None:
        pytest.skip("mingw-w64 is not installed")
    folder = Path(extract(act, tmp_path / "fmu"))
    identifier = RECIPES["actuator"].identifier
    dump = subprocess.run([objdump, "-p",
                           str(folder / "binaries" / "x86_64-windows" / f"{identifier}.dll")],
                          capture_output=True, text=True, check=True).stdout
    exported = {line.split()[-1] for line in dump.splitlines() if "fmi3" in line}
    assert {"fmi3InstantiateCoSimulation", "fmi3DoStep", "fmi3GetFloat64",
            "fmi3SetInt32", "fmi3FreeInstance"} <= exported
    assert not any("model_" in line or "native_repr" in line for line in dump.splitlines())


@pytest.mark.parametrize("name", sorted(ROLES))
def test_fmutool_finds_nothing_to_complain_about_in_the_stub_editions(stub, name):
    fmutool = shutil.which("fmutool")
    if fmutool is None:
        pytest.skip("fmutool is not on PATH: pip install fmu-manipulation-toolbox")
    run = subprocess.run([fmutool, "-input", str(stub[name, 3]), "-check"], capture_output=True,
                         text=True, timeout=120)
    out = run.stdout + run.stderr
    assert run.returncode == 0, out
    assert "This FMU seems to be compliant with FMI-3.0." in out, out
    assert "No semantic error against the FMI-3 standard." in out, out
    assert not [line for line in out.splitlines()
                if line.split("|")[0].strip() in ("WARNING", "ERROR", "CRITICAL")], out


# -- stepping and values ------------------------------------------------------------------

@pytest.mark.parametrize("name", sorted(ROLES))
def test_the_fmi3_editions_step_like_the_fmi2_editions_bit_for_bit(stub, name):
    fmi2, fmi3 = _run_pair(stub[name, 2], stub[name, 3], _inputs(name), 200)
    assert np.ptp(fmi2, axis=0).max() > 0
    np.testing.assert_array_equal(fmi3, fmi2)


def test_arrays_come_whole_and_in_order_with_scalars_around_them(plant):
    inst = Instance(plant).instantiate().start(force_d=2.0)
    names = _outputs3(inst.md)
    every = inst.get(*names)
    assert len(every) == sum(inst.size[n] for n in names)
    assert inst.size["station_d"] == 11
    # the stub numbers the outputs' values in table order: station_d is 11 in a row
    mixed = inst.get("tip_d", "station_d", "energy")
    position = {n: sum(inst.size[m] for m in names[:names.index(n)]) for n in names}
    assert mixed == [every[position["tip_d"]],
                     *every[position["station_d"]:position["station_d"] + 11],
                     every[position["energy"]]]
    assert np.diff(inst.get("station_d")).tolist() == [1.0] * 10
    inst.close()


def test_int32_values_and_time(act):
    inst = Instance(act).instantiate()
    kernel = inst.vr["kernel"]
    assert inst.slave.getInt32([kernel]) == [1]
    inst.slave.setInt32([kernel], [0])
    assert inst.slave.getInt32([kernel]) == [0]
    inst.start()
    assert inst.get("time") == [0.0]
    for k in range(3):
        inst.slave.doStep(currentCommunicationPoint=k * 0.25, communicationStepSize=0.25)
    assert inst.get("time") == [0.75]
    inst.close()


def test_a_tunable_parameter_set_between_steps_takes_effect_at_the_next_step(act):
    inst = Instance(act).instantiate().start()
    first = inst.get("force_d")[0]
    inst.set(slope_d=10.0)
    assert inst.get("force_d")[0] == first                      # not before the step
    inst.slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
    assert inst.get("force_d")[0] == first + 10.0 - 1.0         # slope_d was 1
    inst.close()


def test_two_instances_are_independent(plant):
    a = Instance(plant, "a").instantiate().start(force_d=1.0, L=2.0)
    b = Instance(plant, "b").instantiate().start(force_d=-3.0)
    solo = Instance(plant, "solo").instantiate().start(force_d=1.0, L=2.0)
    for k in range(10):
        for inst in (a, b, solo):
            inst.slave.doStep(currentCommunicationPoint=k * 0.1, communicationStepSize=0.1)
    assert a.get("tip_d", "station_e") == solo.get("tip_d", "station_e")
    assert a.get("tip_d") != b.get("tip_d")
    b.set(force_d=2e9)                                        # b fails, a goes on
    _fails(b, b.slave.doStep, 1.0, 0.1)
    a.slave.doStep(currentCommunicationPoint=1.0, communicationStepSize=0.1)
    assert a.log == [] and b.messages[-1].startswith("b: ")
    for inst in (a, b, solo):
        inst.close()


def test_reset_starts_over_with_the_start_values(plant):
    inst = Instance(plant).instantiate()
    fresh = inst.start(force_d=1.0).get("tip_d", "station_f")
    inst.set(force_d=2e9)
    _fails(inst, inst.slave.doStep, 0.0, 0.1)
    inst.slave.reset()
    assert inst.get("force_d") == [0.0]
    assert inst.start(force_d=1.0).get("tip_d", "station_f") == fresh
    inst.close()


def test_a_warning_of_the_model_is_logged_and_the_step_succeeds(act):
    inst = Instance(act).instantiate().start(command_e=-2e9)
    flags = inst.slave.doStep(currentCommunicationPoint=0.5, communicationStepSize=0.5)
    assert flags[3] == 1.0
    assert inst.log == [(1, "inst: doStep at t = 0.5 s: command_e is very negative")]
    inst.close()


# -- refusals --------------------------------------------------------------------------------

def test_the_models_errors_are_named_as_the_python_slaves_name_them(act):
    inst = Instance(act, "act").instantiate()
    inst.set(slope_d=-1.0)
    inst.slave.enterInitializationMode(startTime=0.0)
    assert _fails(inst, inst.slave.exitInitializationMode) == \
        "act: exitInitializationMode at t = 0 s: parameter 'slope_d' = -1.0: must be >= 0"
    inst.slave.reset()
    inst.start(command_d=2e9)
    assert _fails(inst, inst.slave.doStep, 0.25, 0.25) == \
        "act: doStep at t = 0.25 s: command_d is beyond the stub's range"
    assert _fails(inst, inst.slave.doStep, 0.25, 0.25) == \
        "act: fmi3DoStep: not allowed when the instance is failed"
    inst.slave.reset()
    inst.start()
    inst.set(command_d=math.nan)
    assert _fails(inst, inst.slave.doStep, 0.0, 0.1) == \
        "act: doStep at t = 0 s: input 'command_d' = nan is not finite"
    inst.slave.reset()
    inst.slave.enterInitializationMode(startTime=0.0)
    inst.set(command_d=math.inf)               # the stub's outputs follow the inputs
    assert _fails(inst, inst.slave.exitInitializationMode) == \
        "act: exitInitializationMode at t = 0 s: output 'force_d' became non-finite"
    inst.slave.reset()
    inst.start()
    assert _fails(inst, inst.slave.doStep, 0.0, 0.0) == \
        "act: doStep at t = 0 s: communication step = 0.0: must be positive"
    inst.slave.reset()
    inst.start()
    inst.set(slope_d=-0.5)
    assert _fails(inst, inst.slave.doStep, 0.0, 0.1) == \
        "act: doStep at t = 0 s: parameter 'slope_d' = -0.5: must be >= 0"
    inst.close()


def test_calls_out_of_order_are_refused_and_fail_the_instance(act):
    inst = Instance(act).instantiate()
    assert _fails(inst, inst.slave.doStep, 0.0, 0.1) == \
        "inst: fmi3DoStep: not allowed when the instance is instantiated"
    assert _fails(inst, inst.slave.enterInitializationMode) == \
        "inst: fmi3EnterInitializationMode: not allowed when the instance is failed"
    inst.slave.reset()
    assert _fails(inst, inst.slave.terminate) == \
        "inst: fmi3Terminate: not allowed when the instance is instantiated"
    inst.slave.reset()
    inst.slave.enterInitializationMode()
    assert _fails(inst, inst.slave.doStep, 0.0, 0.1) == \
        "inst: fmi3DoStep: not allowed when the instance is in initialisation mode"
    inst.close()


def test_enter_step_mode_is_refused_there_is_no_event_mode(act):
    inst = Instance(act).instantiate().start()
    assert _fails(inst, inst.slave.enterStepMode) == \
        "inst: fmi3EnterStepMode: not allowed when the instance is in step mode"
    inst.close()


def test_what_cannot_be_set_is_refused_and_nothing_is_set(plant):
    inst = Instance(plant).instantiate()
    vr = inst.vr
    assert _fails(inst, inst.slave.setFloat64, [vr["force_d"], vr["tip_d"]], [5.0, 1.0]) \
        == "inst: fmi3SetFloat64: variable 'tip_d' is an output: it cannot be set"
    inst.slave.reset()
    assert inst.get("force_d") == [0.0]                        # all or none
    assert _fails(inst, inst.slave.setFloat64, [vr["station_d"]], [0.0] * 11) == \
        "inst: fmi3SetFloat64: variable 'station_d' is an output: it cannot be set"
    inst.slave.reset()
    assert _fails(inst, inst.slave.setFloat64, [vr["time"]], [1.0]) == \
        "inst: fmi3SetFloat64: variable 'time' is the independent variable: it cannot be set"
    inst.slave.reset()
    inst.start()
    assert _fails(inst, inst.slave.setInt32, [vr["kernel"]], [0]) == \
        "inst: fmi3SetInt32: parameter 'kernel' is fixed: it can only be set before " \
        "initialisation ends"
    inst.slave.reset()
    inst.start()
    inst.slave.terminate()
    assert _fails(inst, inst.slave.setFloat64, [vr["force_d"]], [1.0]) == \
        "inst: fmi3SetFloat64: not allowed when the instance is terminated"
    inst.close()


def test_wrong_types_unknown_references_and_counts_are_refused(plant):
    inst = Instance(plant).instantiate()
    vr = inst.vr
    assert _fails(inst, inst.slave.getInt32, [vr["L"]]) == \
        f"inst: fmi3GetInt32: variable 'L' (value reference {vr['L']}) is Float64"
    assert _fails(inst, inst.slave.getFloat64, [vr["kernel"]]) == \
        f"inst: fmi3GetFloat64: variable 'kernel' (value reference {vr['kernel']}) is Int32"
    assert _fails(inst, inst.slave.getFloat64, [9999]) == \
        "inst: fmi3GetFloat64: no variable has value reference 9999"
    assert _fails(inst, inst.slave.getFloat64, [vr["station_d"]], 10) == \
        "inst: fmi3GetFloat64: nValues = 10, but the 1 value references hold 11 values"
    assert _fails(inst, inst.slave.getFloat64, [vr["tip_d"], vr["station_d"]], 2) == \
        "inst: fmi3GetFloat64: nValues = 2, but the 2 value references hold 12 values"
    inst.close()


@pytest.mark.parametrize("kind", ["Float32", "Int8", "UInt8", "Int16", "UInt16", "UInt32",
                                  "Int64", "UInt64", "Boolean", "String"])
def test_every_other_type_is_refused(act, kind):
    inst = Instance(act).instantiate()
    vr = inst.vr["slope_d"]
    assert _fails(inst, getattr(inst.slave, f"get{kind}"), [vr]) == \
        f"inst: fmi3Get{kind}: no {kind} variable has value reference {vr}"
    value = "x" if kind == "String" else False if kind == "Boolean" else 0
    if kind == "String":
        assert _fails(inst, inst.slave.setString, [vr], [value]) == \
            f"inst: fmi3SetString: no String variable has value reference {vr}"
    else:
        assert _fails(inst, getattr(inst.slave, f"set{kind}"), [vr], [value]) == \
            f"inst: fmi3Set{kind}: no {kind} variable has value reference {vr}"
    inst.slave.getBoolean([])                                   # nothing asked: fine
    inst.close()


def _library(inst: Instance) -> ctypes.CDLL:
    return ctypes.CDLL(str(Path(inst.folder) / "binaries" / "x86_64-linux"
                           / f"{inst.md.coSimulation.modelIdentifier}.so"))


def test_null_pointers_are_refused_with_their_name(act):
    inst = Instance(act).instantiate()
    lib = _library(inst)
    handle = ctypes.c_void_p(inst.slave.component)
    get = lib.fmi3GetFloat64
    get.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p,
                    ctypes.c_size_t]
    vr = (ctypes.c_uint32 * 1)(inst.vr["force_d"])
    values = (ctypes.c_double * 1)()
    assert get(handle, None, 1, values, 1) == 3
    assert inst.messages[-1] == \
        "inst: fmi3GetFloat64: NULL value references with 1 value references"
    assert get(handle, vr, 1, None, 1) == 3
    assert inst.messages[-1] == "inst: fmi3GetFloat64: NULL values with nValues = 1"
    logging = lib.fmi3SetDebugLogging
    logging.argtypes = [ctypes.c_void_p, ctypes.c_bool, ctypes.c_size_t, ctypes.c_void_p]
    assert logging(handle, True, 2, None) == 3
    assert inst.messages[-1] == "inst: fmi3SetDebugLogging: NULL categories with 2 categories"
    inst.start()
    step = lib.fmi3DoStep
    step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_bool,
                     *[ctypes.c_void_p] * 4]
    flag, time = ctypes.c_bool(), ctypes.c_double()
    flags = [ctypes.byref(flag)] * 3
    assert step(handle, 0.0, 0.1, False, *flags, None) == 3
    assert inst.messages[-1] == "inst: fmi3DoStep: NULL lastSuccessfulTime"
    assert step(handle, 0.0, 0.1, False, None, *flags[:2], ctypes.byref(time)) == 3
    assert inst.messages[-1] == "inst: fmi3DoStep: NULL eventHandlingNeeded"
    before = len(inst.log)
    assert get(None, vr, 1, values, 1) == 3                     # no instance: no logger
    assert len(inst.log) == before
    inst.close()


#: the functions of what the FMU does not have (FMU state, derivatives, dependencies,
#: configuration, clocks, events, model exchange) and their number of arguments after the
#: instance; a double argument is marked "d"
UNSUPPORTED = {
    "fmi3GetNumberOfVariableDependencies": "ip", "fmi3GetVariableDependencies": "ippppi",
    "fmi3GetFMUState": "p", "fmi3SetFMUState": "p", "fmi3FreeFMUState": "p",
    "fmi3SerializedFMUStateSize": "pp", "fmi3SerializeFMUState": "ppi",
    "fmi3DeserializeFMUState": "pip", "fmi3GetDirectionalDerivative": "pipipipi",
    "fmi3GetAdjointDerivative": "pipipipi", "fmi3GetOutputDerivatives": "pippi",
    "fmi3EnterConfigurationMode": "", "fmi3ExitConfigurationMode": "",
    "fmi3GetIntervalDecimal": "pipp", "fmi3GetIntervalFraction": "pippp",
    "fmi3GetShiftDecimal": "pip", "fmi3GetShiftFraction": "pipp",
    "fmi3SetIntervalDecimal": "pip", "fmi3SetIntervalFraction": "pipp",
    "fmi3SetShiftDecimal": "pip", "fmi3SetShiftFraction": "pipp",
    "fmi3EnterEventMode": "", "fmi3EvaluateDiscreteStates": "",
    "fmi3UpdateDiscreteStates": "pppppp", "fmi3EnterContinuousTimeMode": "",
    "fmi3CompletedIntegratorStep": "ipp", "fmi3SetTime": "d", "fmi3SetContinuousStates": "pi",
    "fmi3GetContinuousStateDerivatives": "pi", "fmi3GetEventIndicators": "pi",
    "fmi3GetContinuousStates": "pi", "fmi3GetNominalsOfContinuousStates": "pi",
    "fmi3GetNumberOfEventIndicators": "p", "fmi3GetNumberOfContinuousStates": "p",
    "fmi3ActivateModelPartition": "id",
}
_CTYPES = {"p": (ctypes.c_void_p, None), "i": (ctypes.c_size_t, 1), "d": (ctypes.c_double, 0.0)}


@pytest.mark.parametrize("function", sorted(UNSUPPORTED))
def test_what_the_fmu_does_not_have_is_refused(act, function):
    inst = Instance(act).instantiate()
    f = getattr(_library(inst), function)
    kinds = UNSUPPORTED[function]
    f.argtypes = [ctypes.c_void_p, *(_CTYPES[k][0] for k in kinds)]
    f.restype = ctypes.c_int
    assert f(ctypes.c_void_p(inst.slave.component), *(_CTYPES[k][1] for k in kinds)) == 3
    assert inst.log[-1] == \
        (3, f"inst: {function}: not supported by this FMU (see its model description)")
    inst.close()


def test_getting_fmu_state_through_fmpy_is_refused(act):
    inst = Instance(act).instantiate()
    assert _cosim(act)["canGetAndSetFMUState"] == "false"
    assert _fails(inst, inst.slave.getFMUState) == \
        "inst: fmi3GetFMUState: not supported by this FMU (see its model description)"
    inst.close()


def _instantiate_raw(inst: Instance, name=b"inst", token=None, resources="default",
                     event_mode=False, function="fmi3InstantiateCoSimulation"):
    folder = (str(Path(inst.folder) / "resources") + "/").encode()
    token = inst.md.guid.encode() if token is None else token
    resources = folder if resources == "default" else resources
    f = inst.slave._functions[function]
    if function == "fmi3InstantiateCoSimulation":
        return f(name, token, resources, False, False, event_mode, False, None, 0, None,
                 inst.callback, ctypes.cast(None, f.argtypes[-1]))
    if function == "fmi3InstantiateModelExchange":
        return f(name, token, resources, False, False, None, inst.callback)
    return f(name, token, resources, False, False, None, inst.callback,
             *(ctypes.cast(None, t) for t in f.argtypes[-3:]))


@pytest.mark.parametrize("arguments, line", [
    ({"token": b"{not-it}"}, "inst: fmi3InstantiateCoSimulation: instantiation token "
                             "'{not-it}' is not this FMU's, TOKEN"),
    ({"resources": None}, "inst: fmi3InstantiateCoSimulation: no resource path (NULL or "
                          "empty)"),
    ({"resources": b""}, "inst: fmi3InstantiateCoSimulation: no resource path (NULL or "
                         "empty)"),
    ({"resources": b"/no/such/folder/"}, "inst: fmi3InstantiateCoSimulation: the resource "
                                         "folder /no/such/folder/ does not exist"),
    ({"name": b""}, "hydraulic_actuator: fmi3InstantiateCoSimulation: the instance name is "
                    "NULL or empty"),
    ({"event_mode": True}, "inst: fmi3InstantiateCoSimulation: hydraulic_actuator has no "
                           "event mode (hasEventMode = false): eventModeUsed must be false"),
    ({"function": "fmi3InstantiateModelExchange"},
     "inst: fmi3InstantiateModelExchange: hydraulic_actuator supports co-simulation only, "
     "not model exchange"),
    ({"function": "fmi3InstantiateScheduledExecution"},
     "inst: fmi3InstantiateScheduledExecution: hydraulic_actuator supports co-simulation "
     "only, not scheduled execution"),
])
def test_instantiation_is_refused_with_its_cause(act, arguments, line):
    inst = Instance(act)
    assert not _instantiate_raw(inst, **arguments)
    assert inst.log == [(3, line.replace("TOKEN", inst.md.guid))]


@pytest.mark.parametrize("separator", ["/", ""])
def test_the_right_token_and_a_plain_resource_path_instantiate(act, separator):
    inst = Instance(act)
    assert inst.slave.getVersion() == "3.0"
    path = str(Path(inst.folder) / "resources") + separator
    handle = _instantiate_raw(inst, resources=path.encode())
    assert handle and inst.log == []
    inst.slave._functions["fmi3FreeInstance"](handle)


# -- the real models ------------------------------------------------------------------------

def _component_inputs(name: str) -> dict[str, np.ndarray]:
    return _inputs(name if name in ("riser_plant", "actuator") else "afftc")


@pytest.mark.parametrize("name", _with_model(nativebuild.MODELS))
def test_every_native_fmi3_edition_validates(native, name):
    assert validate_fmu(str(native[name, 3])) == []
    (config,) = read_model_description(native[name, 3]).buildConfigurations
    assert config.sourceFileSets[0].sourceFiles == nativebuild.compiled_names(name, 3)


@pytest.mark.parametrize("name", _with_model(nativebuild.MODELS))
def test_every_native_fmi3_edition_steps_like_its_fmi2_edition_bit_for_bit(native, name):
    md = read_model_description(native[name, 3])
    inputs = {n: x for n, x in _component_inputs(name).items()
              if n in {v.name for v in md.modelVariables if v.causality == "input"}}
    fmi2, fmi3 = _run_pair(native[name, 2], native[name, 3], inputs, len(TIMES) - 1)
    assert np.ptp(fmi2, axis=0).max() > 0
    np.testing.assert_array_equal(fmi3, fmi2)


@pytest.mark.parametrize("name", _with_model(nativebuild.MODELS))
def test_fmutool_finds_nothing_to_complain_about_in_the_native_fmi3_editions(native, name):
    fmutool = shutil.which("fmutool")
    if fmutool is None:
        pytest.skip("fmutool is not on PATH: pip install fmu-manipulation-toolbox")
    run = subprocess.run([fmutool, "-input", str(native[name, 3]), "-check"],
                         capture_output=True, text=True, timeout=120)
    out = run.stdout + run.stderr
    assert run.returncode == 0, out
    assert "No semantic error against the FMI-3 standard." in out, out
    assert not [line for line in out.splitlines()
                if line.split("|")[0].strip() in ("WARNING", "ERROR", "CRITICAL")], out


@needs_models
def test_build_native_fmi3_writes_every_edition_and_the_ssp(tmp_path):
    run = subprocess.run(["riser-cosim", "build", "--native", "--fmi", "3", str(tmp_path)],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    folder = tmp_path / "native" / "fmi3"
    assert {p.name for p in folder.glob("*.fmu")} == {r.file for r in RECIPES.values()
                                                      if r.file[:-4] in nativebuild.MODELS}
    assert (folder / "riser.ssp").is_file()
    for fmu in folder.glob("*.fmu"):
        assert read_model_description(fmu).fmiVersion == "3.0"
