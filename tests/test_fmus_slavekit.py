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
