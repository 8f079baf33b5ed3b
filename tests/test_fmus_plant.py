"""The plant FMU: valid, stable on the paper scenario, the same in fmpy and libcosim."""
import math

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from fmi_helpers import Slave

pytestmark = pytest.mark.integration

STEP = 0.06


def test_passes_fmpy_validate(built_fmus):
    assert validate_fmu(str(built_fmus["riser_plant"])) == []


def test_paper_scenario_without_control_200_s_in_fmpy(built_fmus):
    """Paper Fig. 2: no control, the tip keeps swinging at about 4 m, nothing NaN."""
    result = simulate_fmu(built_fmus["riser_plant"], stop_time=200.0, step_size=STEP,
                          output_interval=STEP, output=["tip_d", "tip_e", "tip_f", "energy"])
    assert result["time"][-1] >= 200.0 - 1e-9
    for name in result.dtype.names:
        assert np.all(np.isfinite(result[name])), name
    late = result["time"] >= 160.0
    for j in "def":
        swing = np.max(np.abs(result[f"tip_{j}"][late]))
        assert 3.0 < swing < 6.0, (j, swing)


def _run_libcosim(fmu, stop, step, start_values, names):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    from fmpy import read_model_description

    vr = {v.name: v.valueReference for v in read_model_description(fmu).modelVariables}
    execution = CosimExecution.from_step_size(step_size=round(step * 1e9))
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name="plant"))
    for name, value in start_values.items():
        execution.real_initial_value(index, vr[name], value)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    rows = []
    for _ in range(round(stop / step)):
        execution.step()
        rows.append(observer.last_real_values(index, [vr[n] for n in names]))
    return np.array(rows)


def test_libcosim_and_fmpy_give_the_same_outputs(built_fmus):
    fmu = built_fmus["riser_plant"]
    start = {"force_d": 2e5, "force_e": -1e5, "force_f": 5e4, "current_load": 0.5}
    names = ["tip_d", "tip_vel_e", "tip_slope_f", "tip_slope_rate_d", "max_offset_e",
             "energy", "station_d[5]", "station_f[10]"]
    ours = simulate_fmu(fmu, stop_time=12.0, step_size=STEP, output_interval=STEP,
                        start_values=start, output=names)
    theirs = _run_libcosim(fmu, 12.0, STEP, start, names)
    fmpy_rows = np.array([[row[n] for n in names] for row in ours[1:]])
    assert theirs.shape == fmpy_rows.shape
    np.testing.assert_allclose(theirs, fmpy_rows, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name, value", [
    ("L", 0.0), ("rho", -108.0), ("T", 0.0), ("EA", -1.0), ("EI", 0.0), ("m", -9.6e6),
    ("n_segments", 1), ("EA", math.nan), ("current_load", math.inf),
])
def test_bad_parameter_stops_initialisation_naming_it(built_fmus, tmp_path, name, value):
    slave = Slave(built_fmus["riser_plant"], tmp_path)
    with pytest.raises(FMICallException):
        slave.initialize(**{name: value})
    assert slave.errors(), "no error was logged"
    assert f"'{name}'" in slave.errors()[0]


def test_non_finite_force_fails_the_step_naming_it(built_fmus, tmp_path):
    slave = Slave(built_fmus["riser_plant"], tmp_path)
    slave.initialize()
    slave.fmu.doStep(0.0, STEP)
    slave.set(force_e=math.nan)
    with pytest.raises(FMICallException):
        slave.fmu.doStep(STEP, STEP)
    assert "force_e" in slave.errors()[0] and "t = 0.06 s" in slave.errors()[0]


def test_units_and_interface_names(built_fmus):
    from fmpy import read_model_description

    md = read_model_description(built_fmus["riser_plant"])
    variables = {v.name: v for v in md.modelVariables}
    for j in "def":
        assert variables[f"force_{j}"].causality == "input" and variables[f"force_{j}"].unit == "N"
        for name, unit in [("tip", "m"), ("tip_vel", "m/s"), ("tip_slope", "rad"),
                           ("tip_slope_rate", "rad/s"), ("max_offset", "m")]:
            assert variables[f"{name}_{j}"].causality == "output"
            assert variables[f"{name}_{j}"].unit == unit
        for k in range(11):
            assert variables[f"station_{j}[{k}]"].unit == "m"
    assert variables["energy"].unit == "J"
    assert variables["n_segments"].type == "Integer" and variables["n_segments"].start == "20"
