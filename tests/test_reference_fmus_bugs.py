"""The Modelica Reference FMUs (FMI 1.0, 2.0, 3.0) where the master once failed them:
an FMI 3.0 FMU with Binary variables, an FMI 3.0 array input connected element by
element, an FMU that asks to end the simulation, and the FMUs the master cannot drive
(scheduled execution, clocks). Each is checked against fmpy on the same FMU.

The FMUs are read from ``shared/thirdparty/reference-fmus`` beside the repository; the
tests skip when that folder is absent.
"""
import logging
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi3 import FMU3Slave

from ssp.cli import main
from ssp.cosim import Settings, Simulation
from ssp.description import Override, load_system
from ssp.description.interface import read_interface
from ssp.description.model import Component
from ssp.errors import SettingsError, SimulationError, UserError
from systems import write_loop_ssd
from typed_systems import write_system

pytestmark = pytest.mark.integration

_DATA = Path("shared", "thirdparty", "reference-fmus")
REFERENCE = next((up / _DATA for up in Path(__file__).resolve().parents[1:]
                  if (up / _DATA).is_dir()), Path(__file__).parents[1].parent / _DATA)


def reference(relative: str) -> Path:
    """A Reference FMU (``fmi3/Stair.fmu``); the test is skipped, saying so, without it."""
    path = REFERENCE / relative
    if not path.is_file():
        pytest.skip(f"no Reference FMUs at {REFERENCE}")
    return path


def system_of(folder: Path, fmus: dict, components: dict, connections: list, **kwargs):
    """An .ssd of the given components (typed_systems.write_system), without the empty
    ssd:Connectors / ssd:Connections the schema refuses when nothing is connected."""
    ssd = write_system(folder, fmus, components, connections, **kwargs)
    text = ssd.read_text().replace("<ssd:Connectors></ssd:Connectors>", "")
    ssd.write_text(text.replace("<ssd:Connections></ssd:Connections>", ""))
    return ssd


def fmpy_rows(path: Path, stop: float, step: float):
    """fmpy's co-simulation of ``path`` alone, one row per ``step``."""
    return simulate_fmu(str(path), stop_time=stop, output_interval=step,
                        fmi_type="CoSimulation")


def same_times(ours, fmpys) -> None:
    """The same communication points: fmpy counts k * h, the master t0 + k h rounded
    once (0.3 against 0.30000000000000004), so the last bit may differ."""
    np.testing.assert_allclose(ours, fmpys, rtol=0, atol=1e-12)


# -- FMI 3.0 Binary variables -----------------------------------------------------------

def test_an_fmu_with_binary_variables_runs_as_fmpy_runs_it(tmp_path):
    fmu = reference("fmi3/Feedthrough.fmu")
    ssd = system_of(tmp_path / "one", {"f": fmu}, {"m": "f"}, [])
    with Simulation(load_system(ssd)) as sim:
        rec = sim.run()
        assert sim.read("m", "Binary_output") == b"foo"  # its input's start value 666f6f
    expected = fmpy_rows(fmu, 1.0, 0.1)
    assert not any("Binary" in name or "String" in name for name in rec.names)
    same_times(rec.time, expected["time"])
    for name in rec.names:
        np.testing.assert_array_equal(rec.column(name), expected[name.split(".", 1)[1]],
                                      err_msg=name)


def _binary_pair(tmp_path, **kwargs):
    fmu = reference("fmi3/Feedthrough.fmu")
    return load_system(system_of(
        tmp_path / "pair", {"f": fmu}, {"a": "f", "b": "f"},
        [("a", "Binary_output", "b", "Binary_input"),
         ("a", "Float64_continuous_output", "b", "Float64_continuous_input")], **kwargs))


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_binary_value_passes_between_binary_connectors(tmp_path, algorithm):
    system = _binary_pair(tmp_path, stop=0.3)
    with Simulation(system, Settings(algorithm=algorithm)) as sim:
        sim.initialize()
        assert sim.read("b", "Binary_input") == b"foo"
        sim.set_variable("a", "Binary_input", b"\x00bar\xff", 0.0)
        sim.run()
        assert sim.read("a", "Binary_output") == b"\x00bar\xff"
        assert sim.read("b", "Binary_input") == b"\x00bar\xff"
        assert sim.read("b", "Binary_output") == b"\x00bar\xff"
        assert not any("Binary" in name for name in sim.result.names)


def test_recording_a_binary_variable_is_refused_saying_why(tmp_path):
    system = _binary_pair(tmp_path)
    for pattern, variable in (("a.Binary_output", "a.Binary_output"),
                              ("b.Binary_*", "b.Binary_output")):
        with pytest.raises(SettingsError) as info:
            Simulation(system, Settings(record=[pattern]))
        assert str(info.value) == (
            f"record {pattern!r}: {variable} is Binary; Binary values are exchanged between "
            "the FMUs but not recorded (the results are numeric)")


def test_a_binary_output_connects_to_a_binary_input_only(tmp_path):
    fmu = reference("fmi3/Feedthrough.fmu")
    ssd = system_of(tmp_path / "bad", {"f": fmu}, {"a": "f", "b": "f"},
                    [("a", "Binary_output", "b", "String_input")])
    with pytest.raises(UserError) as info:
        Simulation(load_system(ssd))
    assert "the output 'a.Binary_output' is Binary, the input 'b.String_input' is String: " \
           "incompatible types" in str(info.value)


# -- an FMI 3.0 array input connected in part -----------------------------------------

def _state_space_reference(source: Path, state_space: Path, tmp_path, n: int, h: float):
    """Jacobi over fmpy's FMU3Slave: Dahlquist's x into StateSpace's u[1], u[2] and u[3]
    left at StateSpace's start values; y at every communication point."""
    slaves = {}
    for name, path in (("src", source), ("ss", state_space)):
        md = read_model_description(str(path))
        slave = FMU3Slave(guid=md.guid, modelIdentifier=md.coSimulation.modelIdentifier,
                          unzipDirectory=extract(str(path), unzipdir=tmp_path / f"ref_{name}"),
                          instanceName=name)
        slave.instantiate()
        slave.enterInitializationMode(startTime=0.0)
        slaves[name] = slave
    src, ss = slaves["src"], slaves["ss"]
    x_vr, u_vr, y_vr = 1, 9, 10  # Dahlquist.x, StateSpace.u, StateSpace.y
    u = ss.getFloat64([u_vr], 3)  # the start values 1 2 3
    assert u == [1.0, 2.0, 3.0]
    ss.setFloat64([u_vr], [src.getFloat64([x_vr])[0], u[1], u[2]])
    for slave in (src, ss):
        slave.exitInitializationMode()
    ys = [ss.getFloat64([y_vr], 3)]
    for k in range(n):
        ss.setFloat64([u_vr], [src.getFloat64([x_vr])[0], u[1], u[2]])
        for slave in (src, ss):
            slave.doStep(k * h, h)
        ys.append(ss.getFloat64([y_vr], 3))
    for slave in (src, ss):
        slave.terminate()
        slave.freeInstance()
    return np.array(ys)


def test_unconnected_elements_of_an_array_input_keep_their_start_values(tmp_path):
    source, state_space = reference("fmi3/Dahlquist.fmu"), reference("fmi3/StateSpace.fmu")
    ssd = system_of(tmp_path / "sys", {"d": source, "s": state_space},
                    {"src": "d", "ss": "s"}, [("src", "x", "ss", "u[1]")], stop=1.0, step=0.1)
    with Simulation(load_system(ssd), Settings(algorithm="jacobi")) as sim:
        rec = sim.run()
        assert sim.read("ss", "u")[1:] == [2.0, 3.0]
    expected = _state_space_reference(source, state_space, tmp_path, 10, 0.1)
    got = np.column_stack([rec.column(f"ss.y[{i}]") for i in (1, 2, 3)])
    np.testing.assert_array_equal(got, expected)
    assert got[-1, 1] != 0 and got[-1, 2] != 0  # y[2], y[3]: the states from u = 2, 3


# -- an FMU that asks to end the simulation ---------------------------------------------

@pytest.fixture(params=["fmi2", "fmi3"])
def stair(request, tmp_path):
    fmu = reference(f"{request.param}/Stair.fmu")
    return fmu, system_of(tmp_path / request.param, {"s": fmu}, {"st": "s"}, [], stop=10.0,
                          step=0.2)


@pytest.mark.parametrize("settings", [{}, {"algorithm": "jacobi"}, {"isolate": True}],
                         ids=["gauss-seidel", "jacobi", "isolated"])
def test_a_request_to_end_ends_the_run_at_that_time_as_fmpy_does(stair, caplog, settings):
    fmu, ssd = stair
    if settings.get("isolate") and "fmi3" in str(fmu):
        pytest.skip("isolation runs FMI 2.0 FMUs only")
    caplog.set_level(logging.INFO, logger="ssp")
    with Simulation(load_system(ssd), Settings(**settings)) as sim:
        rec = sim.run()
    expected = fmpy_rows(fmu, 10.0, 0.2)
    assert expected["time"][-1] == 9.0  # the Reference FMU asks to end at t = 9 s
    same_times(rec.time, expected["time"])
    np.testing.assert_array_equal(rec.column("st.counter"), expected["counter"])
    assert rec.ended_early == sim.ended_early == ("st", 9.0)
    assert [(r.name, r.levelno, r.getMessage()) for r in caplog.records] == [
        ("ssp.cosim.execution", logging.INFO,
         "component 'st' (Stair.fmu) asked to end the simulation in the step from t = 8.8 s "
         "(reached t = 9 s); the run ends at t = 9 s")]


def test_the_row_of_the_end_is_kept_between_recorded_points(stair):
    _, ssd = stair
    with Simulation(load_system(ssd), Settings(interval=0.8)) as sim:
        rec = sim.run()
    assert rec.time[-3:].tolist() == [8.0, 8.8, 9.0]
    assert rec.column("st.counter")[-3:].tolist() == [9, 9, 10]


def test_a_run_that_reaches_its_stop_time_did_not_end_early(stair):
    _, ssd = stair
    with Simulation(load_system(ssd), Settings(stop=5.0)) as sim:
        rec = sim.run()
    assert rec.time[-1] == 5.0 and rec.ended_early is None and sim.ended_early is None


def test_the_command_line_ends_normally_with_a_note(stair, tmp_path, capsys):
    fmu, ssd = stair
    out = tmp_path / "stair.csv"
    assert main(["run", str(ssd), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert ("riser-cosim: note: component 'st' (Stair.fmu) asked to end the simulation in "
            "the step from t = 8.8 s (reached t = 9 s); the run ends at t = 9 s"
            ) in err.splitlines()
    assert "error" not in err
    lines = out.read_text().splitlines()
    assert lines[-2:] == ["8.8,9.0", "9.0,10.0"] and len(lines) == 1 + 46


def _flaky_loop(tmp_path, test_fmus):
    """The test loop with the integrator whose doStep returns False from t = 1 s (mode
    1): pythonfmu answers fmi2Discard, then fmi2Terminated true and
    fmi2LastSuccessfulTime 1 (the step's start), as an FMU asking to end the run."""
    system = load_system(write_loop_ssd(tmp_path, test_fmus)).with_source(
        "integrator", test_fmus["flaky"])
    return system, [Override("integrator", "mode", "1")]


@pytest.mark.parametrize("isolate", [False, True], ids=["in-process", "isolated"])
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_request_to_end_on_the_real_path_ends_the_run(tmp_path, test_fmus, isolate,
                                                        algorithm, caplog):
    caplog.set_level(logging.INFO, logger="ssp")
    system, params = _flaky_loop(tmp_path, test_fmus)
    settings = Settings(stop=2.0, isolate=isolate, algorithm=algorithm, params=params)
    with Simulation(system, settings) as sim:
        assert type(sim.units["integrator"]).__name__ == "RealUnit"
        rec = sim.run()
    # the FMU reached the start of the step only: the run ends there, its row the last
    assert rec.rows == 11 and rec.time[-1] == 1.0
    assert rec.ended_early == ("integrator", 1.0)
    assert [r.getMessage() for r in caplog.records] == [
        "component 'integrator' (flaky.fmu) asked to end the simulation in the step from "
        "t = 1 s (reached t = 1 s); the run ends at t = 1 s"]


@pytest.mark.parametrize("isolate", [False, True], ids=["in-process", "isolated"])
def test_a_request_to_end_after_the_whole_step_keeps_its_row(tmp_path, test_fmus, isolate):
    system, params = _flaky_loop(tmp_path, test_fmus)
    with Simulation(system, Settings(stop=2.0, isolate=isolate, params=params)) as sim:
        sim.initialize()
        raw = sim.units["integrator"].adapter.raw
        raw.getRealStatus = lambda kind: 1.1  # fmi2LastSuccessfulTime: the whole step
        rec = sim.run()
    assert rec.rows == 12 and rec.time[-1] == pytest.approx(1.1)
    assert rec.ended_early == ("integrator", rec.time[-1])


def test_a_discard_without_a_request_to_end_is_still_a_failure(tmp_path, test_fmus):
    system, params = _flaky_loop(tmp_path, test_fmus)
    with Simulation(system, Settings(stop=2.0, params=params)) as sim:
        sim.initialize()
        sim.units["integrator"].adapter.raw.getBooleanStatus = lambda kind: False
        with pytest.raises(SimulationError) as info:
            sim.run()
        assert sim.result.ended_early is None
    assert "failed in the step from t = 1 s: fmi2DoStep returned fmi2Discard" in str(
        info.value)


def test_fmi1_stair_runs_to_its_stop_time_as_fmpy_runs_it(tmp_path):
    # FMI 1.0 has no fmiTerminated status: this Stair counts on to the stop time
    fmu = reference("fmi1cs/Stair.fmu")
    ssd = system_of(tmp_path / "fmi1", {"s": fmu}, {"st": "s"}, [], stop=10.0, step=0.2)
    with Simulation(load_system(ssd)) as sim:
        rec = sim.run()
    expected = fmpy_rows(fmu, 10.0, 0.2)
    same_times(rec.time, expected["time"])
    np.testing.assert_array_equal(rec.column("st.counter"), expected["counter"])
    assert rec.ended_early is None


# -- FMUs the master cannot drive -------------------------------------------------------

def _interface_error(path: Path) -> str:
    with pytest.raises(UserError) as info:
        read_interface(Component("c", path, path.name))
    return str(info.value)


def test_a_scheduled_execution_fmu_is_refused_saying_so():
    path = reference("fmi3/Clocks.fmu")
    assert _interface_error(path) == (
        f"component 'c': {path} is an FMI 3.0 scheduled-execution FMU (no co-simulation); "
        "scheduled execution is not supported")


def test_a_co_simulation_fmu_with_clocks_is_refused_saying_so(tmp_path):
    source = reference("fmi3/Feedthrough.fmu")
    path = tmp_path / "Clocked.fmu"
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(path, "w") as new:
        for item in old.infolist():
            data = old.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b"<ModelVariables>", b'<ModelVariables><Clock name="tick" '
                                    b'valueReference="99" causality="input" '
                                    b'intervalVariability="constant" intervalDecimal="1.0"/>')
            new.writestr(item, data)
    assert _interface_error(path) == (
        f"component 'c': {path} has clocks (Clock variable 'tick'); FMUs with clocks are not "
        "supported")

