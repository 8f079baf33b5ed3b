"""The pythonfmu 0.7.0 workarounds act only when the version check says they are needed.

Their effect inside FMUs is checked where it shows: reference counts in
tests/test_fmus_slavekit.py and test_fmus_build.py, the exit abort in test_host_tiny.py.
"""
import sys
from importlib import metadata

import pytest

from fmus import pythonfmu_compat as compat
from fmus.slavekit import SlaveError, TableSlave, Variable


@pytest.fixture
def fresh(monkeypatch):
    """The compat module with empty reference lists and nothing armed."""
    monkeypatch.setattr(compat, "_NAMESPACE_REFERENCES", [])
    monkeypatch.setattr(compat, "_RELEASED_ON_ERROR", [])
    monkeypatch.setattr(compat, "_armed", set())
    return compat


class _FakeSlave:
    log_queue = object()


def test_needed_for_the_measured_version_and_an_unknown_one():
    assert compat.needed_for("0.7.0")
    assert compat.needed_for(None)
    assert not compat.needed_for("0.8.0")
    assert compat.NEEDED == compat.needed_for(metadata.version("pythonfmu"))


def test_version_falls_back_to_the_imported_module(monkeypatch):
    def missing(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(metadata, "version", missing)
    monkeypatch.setitem(sys.modules, "pythonfmu", type(sys)("pythonfmu"))
    assert compat.pythonfmu_version() is None
    sys.modules["pythonfmu"].__version__ = "9.9"
    assert compat.pythonfmu_version() == "9.9"


def test_the_imported_module_is_asked_before_the_metadata(monkeypatch):
    def slow(name):
        raise AssertionError("the package metadata was read")

    monkeypatch.setattr(metadata, "version", slow)
    module = type(sys)("pythonfmu")
    module.__version__ = "0.7.0"
    monkeypatch.setitem(sys.modules, "pythonfmu", module)
    assert compat.pythonfmu_version() == "0.7.0"


def test_not_needed_does_nothing(fresh, monkeypatch):
    monkeypatch.setattr(compat, "NEEDED", False)

    def unexpected(*args):
        raise AssertionError("the exit fix looked for libraries")

    monkeypatch.setattr(compat, "_candidate_libraries", unexpected)
    namespace = {}
    compat.keep_namespace(namespace)
    compat.keep_class_namespace(_FakeSlave)
    compat.keep_on_error(_FakeSlave())
    assert compat.arm_exit_fix() == []
    assert compat._NAMESPACE_REFERENCES == [] and compat._RELEASED_ON_ERROR == []
    assert compat.armed() == frozenset()


def test_needed_keeps_the_references(fresh, monkeypatch):
    monkeypatch.setattr(compat, "NEEDED", True)
    namespace = {}
    before = sys.getrefcount(namespace)
    compat.keep_namespace(namespace)
    assert sys.getrefcount(namespace) == before + 1
    compat.keep_class_namespace(_FakeSlave)
    assert compat._NAMESPACE_REFERENCES[-1] is vars(sys.modules[__name__])
    slave = _FakeSlave()
    compat.keep_on_error(slave)
    assert compat._RELEASED_ON_ERROR == [slave, _FakeSlave, _FakeSlave.log_queue]


def test_needed_arms_every_pythonfmu_library_once(fresh, monkeypatch):
    monkeypatch.setattr(compat, "NEEDED", True)
    monkeypatch.setattr(sys, "platform", "linux")
    libraries = ["/a/binaries/linux64/one.so", "/b/binaries/linux64/two.so"]
    registered = []
    monkeypatch.setattr(compat, "_candidate_libraries", lambda: libraries)
    monkeypatch.setattr(compat, "_exports_finalize", lambda path: path.endswith("one.so"))
    monkeypatch.setattr(compat, "_register_at_exit", lambda path: registered.append(path) or True)
    assert compat.arm_exit_fix() == [libraries[0]]
    assert compat.arm_exit_fix() == []  # idempotent
    assert registered == [libraries[0]] and compat.armed() == {libraries[0]}


@pytest.mark.parametrize("needed", [False, True])
def test_slavekit_goes_through_the_version_check(fresh, monkeypatch, needed):
    # the copy slavekit bound: a top-level pythonfmu_compat (an FMU's packed one) where an
    # FMU loaded in this process put its resources on sys.path first, else fmus'
    import fmus.slavekit as slavekit
    used = sys.modules[slavekit.keep_on_error.__module__]
    for name, value in (("NEEDED", needed), ("_NAMESPACE_REFERENCES", []),
                        ("_RELEASED_ON_ERROR", [])):
        monkeypatch.setattr(used, name, value)

    class toy(TableSlave):  # noqa: N801
        VARIABLES = (Variable("y", "output"),)

    assert len(used._NAMESPACE_REFERENCES) == int(needed)
    slave = toy(instance_name="toy")
    slave.start_core = lambda: 1 / 0
    with pytest.raises(SlaveError):
        slave.exit_initialization_mode()
    assert len(used._RELEASED_ON_ERROR) == 3 * int(needed)


def test_a_library_whose_file_is_gone_is_still_a_candidate(tmp_path):
    # a master removes the unzipped FMU when it closes it; the library stays loaded and
    # /proc/self/maps lists it with " (deleted)"
    maps = tmp_path / "maps"
    maps.write_bytes(
        b"7f00-7f01 r-xp 00000000 08:01 42   /tmp/riser_cosim_x/binaries/linux64/gain.so"
        b" (deleted)\n"
        b"7f02-7f03 r-xp 00000000 08:01 43   /usr/lib/libm.so.6\n")
    assert compat._candidate_libraries(str(maps)) == [
        "/tmp/riser_cosim_x/binaries/linux64/gain.so"]


@pytest.mark.integration
def test_the_exit_fix_reaches_an_fmu_closed_before_it_is_armed(test_fmus, tmp_path):
    from ssp import Settings, load_system, simulate
    from systems import write_loop_ssd

    simulate(load_system(write_loop_ssd(tmp_path, test_fmus)), Settings(stop=0.2))
    # the FMUs' folders are gone now; their libraries must still be armed
    compat.arm_exit_fix()
    armed = {p for p in compat.armed() if "/linux64/" in p}
    assert any(p.endswith("/gain.so") for p in armed), armed
    assert any(p.endswith("/integrator.so") for p in armed), armed


_SCRIPT = '''
from fmus.slavekit import TableSlave, Variable


class reused_toy(TableSlave):
    VARIABLES = (Variable("y", "output", 0.0, "1", "an output"),)
'''


@pytest.mark.parametrize("needed", [True, False])
def test_a_slave_script_run_again_as_pythonfmu_runs_it_gives_the_modules_class(
        fresh, monkeypatch, needed):
    """pythonfmu's findClass runs the script's source with the module's namespace as
    globals and a new dict as locals: the class statement then gives the module's class
    (and keeps one more namespace reference, as a definition does). A plain run of the
    source (a reload: locals are the globals) makes a new class."""
    import types

    import fmus.slavekit as slavekit
    # the copy slavekit bound (see test_slavekit_goes_through_the_version_check)
    used = sys.modules[slavekit.reused_class.__module__]
    monkeypatch.setattr(used, "NEEDED", needed)
    monkeypatch.setattr(used, "_NAMESPACE_REFERENCES", [])
    module = types.ModuleType("reused_toy_slave")
    monkeypatch.setitem(sys.modules, module.__name__, module)
    code = compile(_SCRIPT, "reused_toy_slave.py", "exec")
    exec(code, vars(module))  # the import
    first = module.reused_toy
    kept = len(used._NAMESPACE_REFERENCES)
    found = {}
    exec(code, vars(module), found)  # findClass
    assert (found["reused_toy"] is first) is needed
    assert len(used._NAMESPACE_REFERENCES) == kept + int(needed)
    exec(code, vars(module))  # a reload
    assert module.reused_toy is not first
