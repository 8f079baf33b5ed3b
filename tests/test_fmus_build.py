"""Every FMU: built self-contained, valid, and swappable where it should be."""
import math
import os
import time
import zipfile

import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from fmi_helpers import Slave

from fmus.build import RECIPES, build_one, is_stale, sources

pytestmark = pytest.mark.integration

CONTROLLERS = ["afftc", "afftc_nonsmooth", "afftc_no_inverse", "pd", "none"]


def test_every_recipe_is_built(built_fmus):
    assert set(built_fmus) == set(RECIPES)
    for name, path in built_fmus.items():
        assert path.name == RECIPES[name].file


@pytest.mark.parametrize("name", list(RECIPES))
def test_passes_fmpy_validate(built_fmus, name):
    assert validate_fmu(str(built_fmus[name])) == []


@pytest.mark.parametrize("name", list(RECIPES))
def test_is_self_contained(built_fmus, name):
    recipe = RECIPES[name]
    with zipfile.ZipFile(built_fmus[name]) as fmu:
        members = set(fmu.namelist())
        requirements = fmu.read("resources/requirements.txt").decode()
    assert f"resources/{recipe.package}/__init__.py" in members
    assert "resources/slavekit.py" in members
    assert "resources/pythonfmu_compat.py" in members
    assert "resources/hostfix.py" not in members
    assert "binaries/linux64/" + recipe.identifier + ".so" in members
    assert "documentation/README.md" in members
    assert not any("__pycache__" in m for m in members)
    assert "numpy" in requirements


@pytest.mark.parametrize("name", list(RECIPES))
def test_model_identifier_is_the_class_not_the_module(built_fmus, name):
    """Slave modules are named <component>_slave; the identifier is the class name."""
    recipe = RECIPES[name]
    script = recipe.module if recipe.variant is None else recipe.identifier
    with zipfile.ZipFile(built_fmus[name]) as fmu:
        assert fmu.read("resources/slavemodule.txt").decode() == script
        assert f"resources/{script}.py" in fmu.namelist()
    assert recipe.module.endswith("_slave")
    md = read_model_description(built_fmus[name])
    assert md.coSimulation.modelIdentifier == md.modelName == recipe.identifier


@pytest.mark.parametrize("name", list(RECIPES))
def test_runs_in_simulate_fmu(built_fmus, name):
    result = simulate_fmu(built_fmus[name], stop_time=1.2, step_size=0.06, output_interval=0.06)
    assert len(result) == 21
    assert all(math.isfinite(v) for row in result for v in row)


def test_controller_variants_share_one_interface(built_fmus):
    def interface(name):
        md = read_model_description(built_fmus[name])
        return [(v.name, v.causality, v.unit) for v in md.modelVariables]

    reference = interface("afftc")
    for name in CONTROLLERS[1:]:
        assert interface(name) == reference, name
    identifiers = {read_model_description(built_fmus[n]).coSimulation.modelIdentifier
                   for n in CONTROLLERS}
    assert len(identifiers) == len(CONTROLLERS)


@pytest.mark.parametrize("fmu, name, value", [
    ("actuator", "slope_d", 0.0), ("actuator", "gap_right_e", -1.0),
    ("actuator", "gap_left_f", 1.0), ("actuator", "effectiveness_d", 0.0),
    ("actuator", "effectiveness_e", 1.5), ("actuator", "lag_time_constant_f", -0.1),
    ("actuator", "fault_amplitude_d", math.nan),
    ("afftc", "iota_d", 0.0), ("afftc", "P_e", -20.0), ("afftc", "k_f", 0.0),
    ("afftc", "gamma_d", math.inf), ("pd", "Kp_d", -1.0),
])
def test_bad_parameter_is_an_fmi_error_naming_it(built_fmus, tmp_path, fmu, name, value):
    slave = Slave(built_fmus[fmu], tmp_path)
    with pytest.raises(FMICallException):
        slave.initialize(**{name: value})
    assert slave.errors() and f"'{name}'" in slave.errors()[0]


def test_projection_box_with_min_not_below_max_is_an_fmi_error(built_fmus, tmp_path):
    slave = Slave(built_fmus["afftc"], tmp_path)
    with pytest.raises(FMICallException):
        slave.initialize(slope_min_d=1.3)
    assert slave.errors() and "slope_m" in slave.errors()[0]


def test_staleness_follows_the_sources(tmp_path):
    fmu = build_one("none", tmp_path)
    assert not is_stale(fmu, "none")
    oldest_source = min(f.stat().st_mtime for f in sources(RECIPES["none"]))
    os.utime(fmu, (time.time(), oldest_source - 1.0))  # built before any source changed
    assert is_stale(fmu, "none")
    assert is_stale(tmp_path / "missing.fmu", "none")


@pytest.mark.parametrize("name", ["none", "afftc", "riser_plant"])
def test_many_instances_in_one_process(built_fmus, tmp_path, name):
    """pythonfmu's loader drops a reference to the slave module per instantiation;
    slavekit gives it back (fmus/pythonfmu_compat.py), so the tenth instance loads as
    well as the first."""
    import gc

    for k in range(10):
        slave = Slave(built_fmus[name], tmp_path / str(k), name=f"{name}{k}")
        slave.initialize()
        slave.fmu.doStep(0.0, 0.06)
        if k % 2:
            slave.close()
        gc.collect()


def test_guid_names_the_interface(built_fmus, tmp_path):
    """Rebuilding gives the same GUID; another interface gets another one."""
    again = build_one("pd", tmp_path)
    guids = {name: read_model_description(path).guid for name, path in built_fmus.items()}
    assert read_model_description(again).guid == guids["pd"]
    assert len(set(guids.values())) == len(guids)


def test_building_after_an_fmu_has_run_still_packs_the_binaries(built_fmus, tmp_path):
    """In a fresh process whose first pythonfmu import is the copy inside a running FMU,
    a build still packs pythonfmu's binaries (the master builds stale FMUs mid-session)."""
    import subprocess
    import sys
    from pathlib import Path

    tests = Path(__file__).resolve().parent
    script = f"""
import sys, zipfile, pathlib
sys.path.insert(0, {str(tests)!r})
from fmi_helpers import Slave
slave = Slave(pathlib.Path({str(built_fmus['none'])!r}), pathlib.Path({str(tmp_path / 'x')!r}))
slave.initialize()
import pythonfmu
assert {str(tmp_path)!r} in pythonfmu.__file__, pythonfmu.__file__
from fmus.build import build_one
fmu = build_one("pd", pathlib.Path({str(tmp_path / 'out')!r}))
print(sorted(n for n in zipfile.ZipFile(fmu).namelist() if n.startswith("binaries/")))
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert "binaries/linux64/pd_controller.so" in done.stdout
