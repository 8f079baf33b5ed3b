"""The FMI 3.0 editions (pythonfmu3): the FMI 2.0 interface with arrays, the same results.

fmpy drives the FMI 3.0 and the FMI 2.0 edition of each FMU by hand, on the same
schedule and inputs as the host tests, in this process (which also checks that the two
editions live side by side in one Python).
"""
import re
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave

from fmus.build import FMI3_FOLDER, RECIPES
from fmus.loader import REAL_SUFFIX, RUNTIME_MEMBER
from host_runs import STEP, STOP, TIMES, _fmpy_run, _inputs, _real_outputs
from ssp import Settings, load_system, simulate
from ssp.description import Override
from ssp.errors import SimulationError
from ssp.riser import builds

pytestmark = pytest.mark.integration


def _grouped_fmi2(md):
    """FMI 2.0 variables as FMI 3.0 has them: name[k] rows folded into name (count)."""
    out = {}
    for v in md.modelVariables:
        match = re.match(r"^(.+)\[(\d+)\]$", v.name)
        name = match.group(1) if match else v.name
        entry = out.setdefault(name, {"causality": v.causality, "unit": v.unit,
                                      "variability": v.variability, "count": 0,
                                      "type": "Int32" if v.type == "Integer" else "Float64",
                                      "start": []})
        entry["count"] += 1
        entry["start"].append(v.start)
    return out


def _fmi3(md):
    out = {}
    for v in md.modelVariables:
        if v.causality == "independent":
            continue
        count = int(v.dimensions[0].start) if v.dimensions else 1
        out[v.name] = {"causality": v.causality, "unit": v.unit, "variability": v.variability,
                       "count": count, "type": v.type}
    return out


def test_every_fmi3_edition_has_the_fmi2_names_units_and_causalities(built_fmus,
                                                                      built_fmus_fmi3):
    assert set(built_fmus_fmi3) == set(RECIPES)
    for name, fmu3 in built_fmus_fmi3.items():
        assert fmu3.parent.name == FMI3_FOLDER and fmu3.name == built_fmus[name].name
        md2, md3 = read_model_description(built_fmus[name]), read_model_description(fmu3)
        assert md3.fmiVersion == "3.0"
        assert md3.coSimulation.modelIdentifier == md2.coSimulation.modelIdentifier
        fmi2 = {k: {f: e[f] for f in ("causality", "unit", "variability", "count", "type")}
                for k, e in _grouped_fmi2(md2).items()}
        assert _fmi3(md3) == fmi2, name
        starts2 = {v.name: v.start for v in md2.modelVariables if v.start is not None}
        starts3 = {v.name: v.start for v in md3.modelVariables if v.start is not None}
        assert {k: float(v) for k, v in starts3.items() if k in starts2} == \
            {k: float(starts2[k]) for k in starts3 if k in starts2}, name


def test_the_plant_stations_are_arrays_of_eleven(built_fmus_fmi3):
    md = read_model_description(built_fmus_fmi3["riser_plant"])
    arrays = {v.name: int(v.dimensions[0].start) for v in md.modelVariables if v.dimensions}
    assert arrays == {"station_d": 11, "station_e": 11, "station_f": 11}


def test_every_fmi3_edition_has_the_loader(built_fmus_fmi3):
    for fmu in built_fmus_fmi3.values():
        identifier = read_model_description(fmu).coSimulation.modelIdentifier
        with zipfile.ZipFile(fmu) as z:
            names = set(z.namelist())
        assert {f"binaries/x86_64-linux/{identifier}.so",
                f"binaries/x86_64-linux/{identifier}{REAL_SUFFIX}", RUNTIME_MEMBER} <= names


def _fmi3_run(fmu, inputs, outputs):
    """One FMU3Slave driven like host_runs._fmpy_run drives an FMU2Slave."""
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    size = {v.name: int(v.dimensions[0].start) if v.dimensions else 1
            for v in md.modelVariables}
    # the FMI 2.0 output names in order, as FMI 3.0 variables (an array once)
    names3 = list(dict.fromkeys(re.sub(r"\[\d+\]$", "", n) for n in outputs))
    out_vrs = [vr[n] for n in names3]
    n_values = sum(size[n] for n in names3)
    slave = FMU3Slave(guid=md.guid, unzipDirectory=extract(fmu), instanceName="fmi3",
                      modelIdentifier=md.coSimulation.modelIdentifier)
    slave.instantiate()
    names_in = list(inputs)

    def set_inputs(k):
        slave.setFloat64([vr[n] for n in names_in], [float(inputs[n][k]) for n in names_in])

    set_inputs(0)
    slave.enterInitializationMode(startTime=0.0, stopTime=STOP)
    slave.exitInitializationMode()
    rows = [slave.getFloat64(out_vrs, nValues=n_values)]
    for k, t in enumerate(TIMES[:-1]):
        set_inputs(k)
        slave.doStep(currentCommunicationPoint=t, communicationStepSize=STEP)
        rows.append(slave.getFloat64(out_vrs, nValues=n_values))
    slave.terminate()
    slave.freeInstance()
    return np.array(rows)


@pytest.mark.parametrize("name", ["riser_plant", "actuator", "afftc"])
def test_fmi3_results_equal_fmi2_results_in_fmpy(built_fmus, built_fmus_fmi3, name):
    outputs = _real_outputs(built_fmus[name])
    (fmi2,) = _fmpy_run(built_fmus[name], _inputs(name), outputs, [{}])
    fmi3 = _fmi3_run(built_fmus_fmi3[name], _inputs(name), outputs)
    assert fmi3.shape == fmi2.shape
    assert np.ptp(fmi2, axis=0).max() > 0
    np.testing.assert_array_equal(fmi3, fmi2)  # the same code: bit for bit


def test_fmpy_simulate_fmu_runs_the_fmi3_plant_like_fmi2(built_fmus, built_fmus_fmi3):
    from fmpy import simulate_fmu

    kwargs = dict(stop_time=2.0, step_size=0.01, output_interval=0.01,
                  output=["tip_d", "energy"])
    r2 = simulate_fmu(str(built_fmus["riser_plant"]), **kwargs)
    r3 = simulate_fmu(str(built_fmus_fmi3["riser_plant"]), **kwargs)
    for column in ("tip_d", "energy"):
        np.testing.assert_array_equal(r3[column], r2[column])


def test_the_riser_system_with_fmi3_fmus_runs_in_our_master_like_fmi2(
        built_fmus, built_fmus_fmi3, tmp_path):
    """The riser system of FMI 3.0 FMUs in our master gives the FMI 2.0 results."""
    settings = Settings(stop=6.0)
    ssd2 = builds.write_folder(tmp_path / "fmi2", built_fmus.values())
    ssd3 = builds.write_folder(tmp_path / "fmi3", built_fmus_fmi3.values())
    reference = simulate(load_system(ssd2), settings)
    result = simulate(load_system(ssd3), settings)
    # the master names FMI 3.0 array elements 1-based (station_d[1] .. station_d[11]); the
    # FMI 2.0 plant names its stations by z / 100 m (station_d[0] .. station_d[10])
    def fmi2_name(name):
        found = re.fullmatch(r"(plant\.station_[def])\[(\d+)\]", name)
        return f"{found.group(1)}[{int(found.group(2)) - 1}]" if found else name
    assert sorted(fmi2_name(n) for n in result.names) == sorted(reference.names)
    for column in result.names:
        np.testing.assert_array_equal(result.column(column),
                                      reference.column(fmi2_name(column)))


@pytest.mark.parametrize("param, message", [
    ("actuator.slope_d=-1", "component 'actuator' (actuator.fmu) rejected its parameters in "
     "exitInitializationMode: parameter 'slope_d' = -1.0: must be positive"),
    ("plant.EA=-5", "component 'plant' (riser_plant.fmu) rejected its parameters in "
     "exitInitializationMode: parameter 'EA' = -5.0: must be positive")])
def test_an_fmi3_fmus_own_error_message_names_the_failure_like_fmi2(
        built_fmus, built_fmus_fmi3, tmp_path, param, message):
    """The FMU's message reaches the master's log through fmi3's logMessage callback,
    under its instance name and status, as through fmi2's logger."""
    settings = Settings(stop=1.0, params=[Override.parse(param)])
    for edition, fmus in (("fmi2", built_fmus), ("fmi3", built_fmus_fmi3)):
        system = load_system(builds.write_folder(tmp_path / edition, fmus.values()))
        with pytest.raises(SimulationError) as info:
            simulate(system, settings)
        assert str(info.value) == message, edition
