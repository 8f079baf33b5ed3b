"""The slave base class: a complete model description and errors that name the culprit."""
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from fmi_helpers import Slave
from fmus.build import build_slave

HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def toy_fmu(tmp_path_factory):
    dest = tmp_path_factory.mktemp("toy")
    return build_slave(HERE / "data" / "toy_gain.py", dest / "toy_gain.fmu")


def test_description_is_complete_and_valid(toy_fmu):
    assert validate_fmu(str(toy_fmu)) == []
    md = read_model_description(toy_fmu)
    units = {v.name: v.unit for v in md.modelVariables}
    assert units["u"] == "N" and units["y"] == "N.s" and units["gain"] == "1"
    assert [u.variable.name for u in md.initialUnknowns] == ["y"]
    assert md.outputs[0].dependencies == []
    kinds = {v.name: (v.type, v.variability) for v in md.modelVariables}
    assert kinds["cells"] == ("Integer", "fixed") and kinds["gain"] == ("Real", "tunable")


def test_steps_and_tunes(toy_fmu, tmp_path):
    slave = Slave(toy_fmu, tmp_path)
    slave.initialize()
    slave.set(u=1.5)
    slave.fmu.doStep(0.0, 0.5)
    assert slave.get("y") == [1.5 * 2.0 * 0.5]
    slave.set(gain=4.0)
    slave.fmu.doStep(0.5, 0.5)
    assert slave.get("y") == [1.5 + 1.5 * 4.0 * 0.5]
    assert slave.errors() == []
    slave.close()


@pytest.mark.parametrize("value", [-1.0, float("nan"), float("inf")])
def test_bad_parameter_is_an_fmi_error_naming_it(toy_fmu, tmp_path, value):
    slave = Slave(toy_fmu, tmp_path)
    with pytest.raises(FMICallException):
        slave.initialize(gain=value)
    assert len(slave.errors()) >= 1
    assert "parameter 'gain'" in slave.errors()[0]
    assert "exitInitializationMode" in slave.errors()[0]


def test_non_finite_input_fails_the_step_naming_it(toy_fmu, tmp_path):
    slave = Slave(toy_fmu, tmp_path)
    slave.initialize()
    slave.set(u=float("nan"))
    with pytest.raises(FMICallException):
        slave.fmu.doStep(0.0, 0.1)
    assert "input 'u'" in slave.errors()[0] and "t = 0 s" in slave.errors()[0]


def test_errors_leave_reference_counts_balanced(toy_fmu, tmp_path):
    """pythonfmu releases the instance, class and log queue once more per error than it
    owns; slavekit makes up for it, so failing instances can be freed safely and the
    class keeps its reference count however often a slave fails."""
    import gc
    import sys

    def cycle(k, gain):
        slave = Slave(toy_fmu, tmp_path / f"x{k}", name=f"toy{k}")
        try:
            slave.initialize(gain=gain)
        except FMICallException:
            pass
        slave.fmu.fmi2FreeInstance(slave.fmu.component)
        gc.collect()

    cycle(0, 1.0)  # load the module and the class once
    cls = sys.modules["toy_gain"].toy_gain
    healthy = sys.getrefcount(cls)
    cycle(1, 1.0)
    assert sys.getrefcount(cls) == healthy
    for k in range(2, 8):
        cycle(k, -1.0)  # every instance fails at initialisation
        gc.collect()
    # one reference is kept per error (the instance, its class, its queue), never fewer
    assert sys.getrefcount(cls) == healthy + 6
