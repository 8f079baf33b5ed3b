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
    owns; slavekit makes up for it (fmus/pythonfmu_compat.py), so failing instances can
    be freed safely. Each instantiation runs the slave script again and leaks a list of
    its class's ``__mro__``; the script's class statement gives the module's class
    (``reused_class``), so that list holds one more reference to the one class, and no
    copy of the class is made: one reference more per instantiation, and one more per
    error, never fewer."""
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

    def copies():
        return sum(1 for o in gc.get_objects()
                   if isinstance(o, type) and o.__qualname__ == "toy_gain")

    cycle(0, 1.0)  # load the module and the class once
    cls = sys.modules["toy_gain"].toy_gain
    healthy = sys.getrefcount(cls)
    cycle(1, 1.0)
    assert sys.getrefcount(cls) == healthy + 1  # pythonfmu's list of its __mro__
    for k in range(2, 8):
        cycle(k, -1.0)  # every instance fails at initialisation
        gc.collect()
    # per failing instance: the leaked list, and what is kept for the error
    assert sys.getrefcount(cls) == healthy + 1 + 6 * 2
    assert copies() == 1


def test_vectorised_get_and_set_real_match_pythonfmu(monkeypatch):
    """get_real/set_real take one take/put for Real inputs and outputs and fall back to
    pythonfmu's loops (and its errors) for anything else."""
    import sys

    from pythonfmu import Fmi2Slave

    monkeypatch.syspath_prepend(str(HERE.parent / "fmus"))
    monkeypatch.syspath_prepend(str(HERE / "data"))
    if "toy_gain" not in sys.modules:   # leave no module behind for the FMU's loader
        monkeypatch.delitem(sys.modules, "toy_gain", raising=False)
    from toy_gain import toy_gain

    slave = toy_gain(instance_name="toy")
    vr = {var.name: var.value_reference for var in slave.vars.values()}
    slave.set_real([vr["u"]], [1.5])
    slave.outputs[0] = 7.0
    for vrs in ([vr["u"]], [vr["y"], vr["u"]], [vr["gain"], vr["y"]], [vr["y"]] * 3):
        assert slave.get_real(vrs) == Fmi2Slave.get_real(slave, vrs)
        assert slave.get_real(vrs) == Fmi2Slave.get_real(slave, vrs)   # cached index
    assert slave.get_real([vr["y"], vr["u"]]) == [7.0, 1.5]
    assert all(type(x) is float for x in slave.get_real([vr["u"], vr["y"]]))
    slave.set_real([vr["gain"], vr["u"]], [3.0, -2.0])                 # mixed: pythonfmu
    assert slave.parameters["gain"] == 3.0 and slave.inputs[0] == -2.0
    assert slave.parameters_changed
    with pytest.raises(TypeError):
        slave.get_real([vr["cells"]])                                  # an Integer
    with pytest.raises(TypeError):
        slave.set_real([vr["y"]], [1.0])                               # an output
    with pytest.raises(KeyError):
        slave.get_real([99])


def test_numerical_failure_in_a_step_is_an_fmi_error(toy_fmu, tmp_path):
    """An overflow in a core fails the step naming the output, whatever the host's numpy
    error settings: the infinite value never reaches the importer."""
    import numpy as np

    slave = Slave(toy_fmu, tmp_path)
    slave.initialize(gain=1e300)
    slave.set(u=1e300)
    old = np.seterr(all="ignore")  # a host that does not even warn
    try:
        with pytest.raises(FMICallException):
            slave.fmu.doStep(0.0, 1.0)
    finally:
        np.seterr(**old)
    assert "output 'y'" in slave.errors()[0] and "t = 0 s" in slave.errors()[0]


def test_numerical_failure_at_initialisation_is_an_fmi_error_not_a_warning(tmp_path):
    """Initialisation runs with floating-point errors raising: no console warning."""
    import warnings

    import numpy as np

    script = tmp_path / "toy_overflow.py"
    script.write_text(
        "import numpy as np\n"
        "from slavekit import TableSlave, Variable\n\n\n"
        "class toy_overflow(TableSlave):  # noqa: N801\n"
        "    VARIABLES = (Variable('a', 'parameter', 1e300, '1', 'a'),\n"
        "                 Variable('y', 'output', 0.0, '1', 'y'))\n\n"
        "    def start_core(self):\n"
        "        self.outputs[0] = np.float64(self.parameters['a']) ** 2\n\n"
        "    def step_core(self, current_time, step_size):\n"
        "        pass\n")
    slave = Slave(build_slave(script, tmp_path / "toy_overflow.fmu"), tmp_path / "x")
    old = np.seterr(all="warn")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with pytest.raises(FMICallException):
                slave.initialize()
    finally:
        np.seterr(**old)
    assert caught == []
    assert "overflow" in slave.errors()[0]
