"""Every FMU: built self-contained, valid, and swappable where it should be."""
import math
import os
import subprocess
import sys
import time
import zipfile

import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from fmi_helpers import Slave

import ckernel
from fmus import build as builder
from fmus import recipes
from fmus.build import RECIPES, ROOT, build_one, is_stale, sources
from ssp.errors import UserError
from ssp.riser import builds

pytestmark = pytest.mark.integration

CONTROLLERS = ["afftc", "afftc_nonsmooth", "afftc_no_inverse", "pd", "none"]
#: the FMUs whose core has a C kernel (the name of its Boolean parameter is ``kernel``)
WITH_KERNEL = [n for n, r in RECIPES.items() if (ROOT / r.package / "kernel.c").is_file()]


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
    # the only caches: this Python's hash-checked bytecode of each packed module
    sources = {m for m in members if m.startswith("resources/") and m.endswith(".py")}
    cached = {m for m in members if "__pycache__" in m}
    tag = sys.implementation.cache_tag
    assert cached == {f"{folder}/__pycache__/{file[:-3]}.{tag}.pyc"
                      for folder, _, file in (s.rpartition("/") for s in sources)}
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


def test_a_kernel_is_compiled_into_the_cache_never_beside_its_source(tmp_path, monkeypatch):
    if ckernel.compiler() is None:
        pytest.skip("no C compiler")
    monkeypatch.setenv(ckernel.CACHE_VARIABLE, str(tmp_path / "cache"))
    source = tmp_path / "core" / "kernel.c"
    source.parent.mkdir()
    source.write_text("double twice(double x) { return 2.0 * x; }\n")
    library = ckernel.build_library(source)
    assert library.parent == ckernel.library_folder()
    assert library.parent.is_relative_to(tmp_path / "cache")
    assert library.name == ckernel.library_name(source)
    assert sorted(p.name for p in source.parent.iterdir()) == ["kernel.c"]
    assert ckernel.find_library(source) == library
    assert ckernel.load(source)[0].twice  # noqa: B018 (the symbol resolves)


@pytest.mark.parametrize("name", WITH_KERNEL)
def test_packs_its_compiled_kernel_flat_in_resources(built_fmus, name):
    """The library lies beside the core package, where the FMU's ckernel looks first."""
    if ckernel.compiler() is None:
        pytest.skip("no C compiler: the FMUs pack no kernel")
    package = RECIPES[name].package
    library = ckernel.library_name(ROOT / package / "kernel.c")
    with zipfile.ZipFile(built_fmus[name]) as fmu:
        members = fmu.namelist()
    assert f"resources/{library}" in members
    assert [m for m in members if m.endswith(ckernel.SUFFIX)
            and not m.startswith("binaries/")] == [f"resources/{library}"]


LOGGED_RUN = """
import sys
from fmpy import simulate_fmu
def logger(env, instance, status, category, message):
    print(message.decode())
simulate_fmu(sys.argv[1], stop_time=0.12, step_size=0.06, logger=logger, debug_logging=True)
"""


@pytest.mark.processes
@pytest.mark.parametrize("name", WITH_KERNEL)
def test_runs_its_packed_kernel_in_another_process_without_a_compiler(built_fmus, name,
                                                                     tmp_path):
    """An FMU in a process of its own, with an empty cache and no compiler, finds the
    library in its resources folder: its log has no 'kernel unavailable' warning."""
    import subprocess
    import sys

    if ckernel.compiler() is None:
        pytest.skip("no C compiler: the FMUs pack no kernel")
    env = {**os.environ, ckernel.CACHE_VARIABLE: str(tmp_path / "empty"),
           "CC": str(tmp_path / "no-such-cc")}
    done = subprocess.run([sys.executable, "-c", LOGGED_RUN, str(built_fmus[name])],
                          capture_output=True, text=True, timeout=120, env=env,
                          cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "kernel unavailable" not in done.stdout + done.stderr
    assert not (tmp_path / "empty").exists()


def _project(folder, pyproject):
    """A folder laid out as the project (``fmus/`` in it), with this pyproject.toml."""
    (folder / "fmus").mkdir(parents=True)
    if pyproject is not None:
        (folder / "pyproject.toml").write_text(pyproject)
    return folder


@pytest.mark.parametrize("pyproject, checkout", [
    ('[project]\nname = "riser-cosim"\nversion = "0.1.0"\n', True),
    ("[project]\nname = 'riser-cosim'\n", True),
    ('[project]\nname = "riser-cosim-extras"\n', False),
    ('[project]\nname = "other"\ndescription = "uses riser-cosim"\n', False),
    (None, False),                                  # site-packages, a --target folder
])
def test_built_fmus_go_to_fmus_of_a_checkout_else_to_the_user_cache(
        tmp_path, monkeypatch, pyproject, checkout):
    root = _project(tmp_path / "root", pyproject)
    monkeypatch.setattr(recipes, "ROOT", root)
    monkeypatch.setattr(recipes, "HERE", root / "fmus")
    monkeypatch.setenv(ckernel.CACHE_VARIABLE, str(tmp_path / "cache"))
    folder = builder.default_folder()
    if checkout:
        assert builder.source_checkout() == root and folder == root / "fmus"
    else:
        assert builder.source_checkout() is None
        assert folder.parent == tmp_path / "cache" / "fmus"
    assert builds.fmus_folder() == folder


def test_each_installation_has_its_own_cache_folder(tmp_path, monkeypatch):
    monkeypatch.setenv(ckernel.CACHE_VARIABLE, str(tmp_path / "cache"))
    folders = set()
    for name in ("one", "two"):
        root = _project(tmp_path / name, None)
        monkeypatch.setattr(recipes, "ROOT", root)
        monkeypatch.setattr(recipes, "HERE", root / "fmus")
        folders.add(builder.default_folder())
    assert len(folders) == 2


def test_this_tree_is_a_source_checkout():
    assert builder.source_checkout() == ROOT
    assert builds.fmus_folder() == ROOT / "fmus"


def test_a_chosen_folder_holds_the_fmus_of_ours_for_the_block(tmp_path):
    """Inside ``fmus_in``, a missing FMU of ours is built into the chosen folder;
    outside, the default folder comes back."""
    with builds.fmus_in(tmp_path / "chosen"):
        assert builds.fmus_folder() == tmp_path / "chosen"
        path = builds.ensure_fmu(tmp_path / "elsewhere" / "none.fmu", say=lambda _: None)
        assert path == tmp_path / "chosen" / "none.fmu" and path.is_file()
    assert builds.fmus_folder() == builder.default_folder()
    (tmp_path / "file").write_text("")
    with pytest.raises(UserError, match="file: not a folder"):
        with builds.fmus_in(tmp_path / "file"):
            pass


def test_each_compiler_has_its_own_kernel_folder(tmp_path, monkeypatch):
    """A library compiled by one compiler is never taken for another's."""
    if ckernel.compiler() is None:
        pytest.skip("no C compiler")
    monkeypatch.setenv(ckernel.CACHE_VARIABLE, str(tmp_path))
    folders = set()
    for cc in ("cc", "cc -g0"):
        monkeypatch.setenv("CC", cc)
        folders.add(ckernel.library_folder())
    assert len(folders) == 2 and all(f.parent == tmp_path / "kernels" for f in folders)
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    assert ckernel.library_folder() is None


def test_a_kernel_left_beside_its_source_is_not_packed(tmp_path, monkeypatch):
    """Older builds compiled kernels beside their source: a checkout may still hold one.
    The FMU packs only its library flat in resources/."""
    import shutil

    root = tmp_path / "root"
    for package in ("plant", "ckernel"):
        shutil.copytree(ROOT / package, root / package,
                        ignore=shutil.ignore_patterns("__pycache__", f"*{ckernel.SUFFIX}"))
    left = root / "plant" / ckernel.library_name(root / "plant" / "kernel.c")
    left.write_bytes(b"an old build's library")
    monkeypatch.setattr(builder, "ROOT", root)
    with zipfile.ZipFile(build_one("riser_plant", tmp_path / "out")) as fmu:
        members = fmu.namelist()
    assert f"resources/plant/{left.name}" not in members
    assert "resources/plant/kernel.c" in members
    if ckernel.compiler() is not None:
        assert f"resources/{left.name}" in members


@pytest.mark.parametrize("command", ["run", "compare", "sweep", "tune", "validate", "paper"])
def test_fmu_dir_that_is_a_file_is_one_error_line(tmp_path, capsys, command):
    from ssp.cli import main

    (tmp_path / "file").write_text("")
    assert main([command, "--fmu-dir", str(tmp_path / "file")]) == 2
    err = capsys.readouterr().err
    assert err == f"riser-cosim: error: {tmp_path / 'file'}: not a folder (for the built FMUs)\n"


_SPY = """
import importlib.machinery, io, contextlib, sys
compiled = []
source_to_code = importlib.machinery.SourceFileLoader.source_to_code
def spy(self, data, path, *args, **kwargs):
    compiled.append(path)
    return source_to_code(self, data, path, *args, **kwargs)
importlib.machinery.SourceFileLoader.source_to_code = spy
import ssp
system = ssp.load_system(sys.argv[1])
with ssp.Simulation(system, ssp.Settings(stop=0.12, workdir=sys.argv[2])) as sim:
    sim.run()
    loaded = [m.__file__ for m in list(sys.modules.values())
              if (getattr(m, "__file__", None) or "").startswith(sys.argv[2])]
print(len(loaded), len([p for p in compiled if p.startswith(sys.argv[2])]))
"""


@pytest.mark.processes
def test_the_fmus_modules_load_from_their_packed_bytecode(built_fmus, tmp_path):
    """An FMU is unzipped afresh for every run: its modules come from the hash-checked
    bytecode packed with them, not compiled again (in a fresh process)."""
    ssd = builds.write_folder(tmp_path / "system", built_fmus.values())
    work = tmp_path / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    done = subprocess.run([sys.executable, "-c", _SPY, str(ssd), str(work)], env=env,
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    loaded, compiled = map(int, done.stdout.split())
    assert loaded > 10 and compiled == 0, done.stdout


def test_a_library_packed_beside_its_core_is_found_without_asking_the_compiler(
        tmp_path, monkeypatch):
    """In an FMU the kernel's library lies flat in resources/: it is taken without
    working out the cache (which runs the compiler for its version)."""
    package = tmp_path / "resources" / "plant"
    package.mkdir(parents=True)
    source = package / "kernel.c"
    source.write_text("int f(void) { return 1; }\n")
    packed = tmp_path / "resources" / ckernel.library_name(source)
    packed.write_bytes(b"a library")

    def no_cache():
        raise AssertionError("the cache was worked out")

    monkeypatch.setattr(ckernel, "library_folder", no_cache)
    assert ckernel.find_library(source) == packed
    packed.unlink()
    with pytest.raises(AssertionError, match="the cache was worked out"):
        ckernel.find_library(source)
