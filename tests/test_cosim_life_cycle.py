"""The life cycle of a simulation's FMUs: instantiation, initialisation and close.

Each step's errors with their exact messages and exit statuses (a corrupt archive, a
binary that does not load, an instantiate or an initialisation call that fails, a
non-finite output at t0); the work folder the FMUs are unzipped into and removed from;
what close calls after a good run, an error and a fatal error; and the layout of the
recorded signals when only some are recorded."""
import shutil
import signal
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from ssp.cosim import Settings, Simulation, instances, simulate, slaves
from ssp.cosim.interrupts import catch_signals
from ssp.cosim.scenario import parse_scenario
from ssp.description import Override
from ssp.description.ssd import load_system
from ssp.errors import SettingsError, SimulationError, UserError
from ssp.cli import exit_status
from cosim_flags import both_phrasings
from systems import build_test_fmus, damage_binary, write_loop_ssd, write_ssd
from test_cosim_recording import _CountedReads
from test_cosim_isolation import in_thread  # noqa: F401 (a fixture)
from typed_systems import copy_thirdparty, write_system


@pytest.fixture
def loop(tmp_path, test_fmus):
    return load_system(write_loop_ssd(tmp_path, test_fmus))


@pytest.fixture
def work(tmp_path):
    """An empty work folder for the unzipped FMUs (Settings.workdir)."""
    folder = tmp_path / "work"
    folder.mkdir()
    return folder


def _rewrite(fmu: Path, members: dict[str, bytes]) -> None:
    """Replace (or add) the members ``members`` of the archive ``fmu``."""
    data = fmu.read_bytes()
    original = fmu.with_suffix(".original")
    original.write_bytes(data)
    with zipfile.ZipFile(original) as old, zipfile.ZipFile(fmu, "w") as new:
        for info in old.infolist():
            new.writestr(info, members.get(info.filename, old.read(info)))
        for name in members.keys() - set(old.namelist()):
            new.writestr(name, members[name])
    original.unlink()


class _Returns:
    """A stand-in for a unit's library whose ``function`` returns ``status`` (after
    doing its work)."""

    def __init__(self, dll, function, status):
        self._dll, self._function, self._status = dll, function, status

    def __getattr__(self, name):
        real = getattr(self._dll, name)
        if name != self._function:
            return real

        def call(*args):
            real(*args)
            return self._status
        return call


@pytest.fixture
def life(monkeypatch):
    """The terminate and free calls of every slave, in order: (instance, call)."""
    calls = []
    for name in ("terminate", "free"):
        original = getattr(slaves.Slave, name)

        def noted(self, original=original, name=name):
            calls.append((self.name, name))
            return original(self)
        monkeypatch.setattr(slaves.Slave, name, noted)
    return calls


def test_fmus_are_unzipped_into_the_work_folder_and_removed_at_close(loop, work):
    with Simulation(loop, Settings(workdir=str(work))) as sim:
        assert sim.result is None
        sim.instantiate()
        folders = sorted(work.iterdir())
        assert len(folders) == 2
        assert all(f.is_dir() and f.name.startswith("riser_cosim_") for f in folders)
        assert sorted(p.name for p in folders[0].iterdir()) == [
            "binaries", "modelDescription.xml", "resources"]
        sim.run()
    assert list(work.iterdir()) == []


def test_a_work_folder_removed_during_the_run_still_closes(loop, work, life):
    with Simulation(loop, Settings(workdir=str(work))) as sim:
        sim.run()
        for folder in work.iterdir():
            shutil.rmtree(folder)
    assert len(life) == 4


def test_closing_twice_is_harmless(loop, work, life):
    with Simulation(loop, Settings(workdir=str(work))) as sim:
        sim.run()
        sim.close()
        assert list(work.iterdir()) == []
    assert len(life) == 4


def test_a_corrupt_fmu_archive_is_named_and_leaves_nothing(tmp_path, loop, work):
    fmu = tmp_path / "resources" / "gain.fmu"
    damage_binary(fmu)
    with pytest.raises(UserError) as info:
        with Simulation(loop, Settings(workdir=str(work))) as sim:
            sim.instantiate()
    assert str(info.value) == (f"component 'gain' ({sim.interfaces['gain'].path}): corrupt "
                               "FMU archive: Bad CRC-32 for file 'binaries/linux64/gain.so'")
    assert exit_status(info.value) == 2 and type(info.value) is UserError
    assert sim.interfaces["gain"].path == fmu
    assert list(work.iterdir()) == []


def test_a_binary_that_does_not_load_is_named_and_leaves_nothing(tmp_path, loop, work, life,
                                                                 monkeypatch):
    monkeypatch.chdir(tmp_path)
    fmu = tmp_path / "resources" / "gain.fmu"
    _rewrite(fmu, {"binaries/linux64/gain.so": b"not a shared library"})
    with pytest.raises(UserError) as info:
        with Simulation(loop, Settings(workdir=str(work))) as sim:
            sim.instantiate()
    library = "binaries/linux64/gain.so"  # its entry, never the folder it was unzipped to
    assert str(info.value) == (f"component 'gain' ({fmu}): cannot load the FMU's binary: "
                               f"Failed to load shared library {library}. {library}: file "
                               f"too short"), str(info.value)
    assert exit_status(info.value) == 2 and type(info.value) is UserError
    assert list(work.iterdir()) == []
    assert life == [("integrator", "terminate"), ("integrator", "free")]


def test_a_binary_that_does_not_load_leaves_the_working_directory(tmp_path, loop, monkeypatch):
    """fmpy changes into the library's folder to load it and stays there if that fails;
    close then removes that folder."""
    monkeypatch.chdir(tmp_path)
    _rewrite(tmp_path / "resources" / "gain.fmu",
             {"binaries/linux64/gain.so": b"not a shared library"})
    with pytest.raises(UserError, match="cannot load the FMU's binary"):
        with Simulation(loop, Settings()) as sim:
            sim.instantiate()
    assert Path.cwd() == tmp_path


def _broken_script(tmp_path):
    """The loop's gain with a model script that raises as pythonfmu imports it (a
    module name of its own: pythonfmu finds a module imported before by its name). The
    message has a %%, which the FMU's log message, a printf format, gives as %."""
    _rewrite(tmp_path / "resources" / "gain.fmu",
             {"resources/slavemodule.txt": b"broken_gain",
              "resources/broken_gain.py": b"raise RuntimeError('no model here (100%% sure)')\n"})


def test_an_instantiate_that_fails_is_bad_input(tmp_path, loop, work, life):
    _broken_script(tmp_path)
    with pytest.raises(SimulationError) as info:
        with Simulation(loop, Settings(start=0.5, workdir=str(work))) as sim:
            sim.run()
    assert str(info.value) == ("component 'gain' (gain.fmu) failed in instantiate at t = "
                               "0.5 s: Fatal py exception encountered: [ctor] findClass "
                               "RuntimeError('no model here (100% sure)')")
    error = info.value
    assert (exit_status(error), error.component, error.time, error.last_good_time) == (
        2, "gain", 0.5, None)
    assert sim.result.rows == 0
    assert list(work.iterdir()) == []
    assert life == [("integrator", "terminate"), ("integrator", "free")]  # gain never was


def test_an_isolated_fmu_whose_instantiate_fails_ends_its_worker(tmp_path, loop, in_thread):  # noqa: F811
    _broken_script(tmp_path)
    with pytest.raises(SimulationError) as info:
        with Simulation(loop, Settings(isolate=True, timeout=10.0)) as sim:
            sim.instantiate()
    assert str(info.value).startswith("component 'gain' (gain.fmu) failed in instantiate at "
                                      "t = 0 s: ")
    assert "no model here" in str(info.value) and exit_status(info.value) == 2
    assert len(in_thread) == 2  # the integrator's worker, then the gain's
    assert in_thread[1].returncode == 0  # asked to quit as the instantiate failed


def test_isolation_refuses_an_fmu_of_another_fmi_version(tmp_path, work):
    fmu = copy_thirdparty("fmi1/identity.fmu", tmp_path / "identity.fmu")
    system = load_system(write_system(tmp_path / "sys", {"identity": fmu},
                                      {"a": "identity", "b": "identity"},
                                      [("a", "realOut", "b", "realIn")]))
    with pytest.raises(SettingsError) as info:
        with Simulation(system, Settings(isolate=True, workdir=str(work))) as sim:
            sim.instantiate()
    assert both_phrasings(info.value) == (
        "component 'a' (identity.fmu) is FMI 1.0; isolate runs FMI 2.0 FMUs only",
        "component 'a' (identity.fmu) is FMI 1.0; --isolate runs FMI 2.0 FMUs only")
    assert exit_status(info.value) == 2
    assert list(work.iterdir()) == []


def test_an_unknown_algorithm_names_the_choices(loop):
    with pytest.raises(UserError) as info:
        Simulation(loop, Settings(algorithm="newton"))
    assert str(info.value) == "unknown algorithm 'newton' (choose gauss-seidel or jacobi)"


def test_initialising_twice_is_refused(loop):
    with Simulation(loop, Settings()) as sim:
        sim.initialize()
        with pytest.raises(RuntimeError) as info:
            sim.initialize()
    assert str(info.value) == "the simulation is initialised already"


def _fail_from(slave, function: str, call: int) -> None:
    """fmpy's checked ``function`` of ``slave`` fails (fmi2Error) from its ``call``-th
    call on."""
    real = getattr(slave, function)
    count = []

    def failing(*args):
        count.append(1)
        if len(count) >= call:
            raise FMICallException(function, 3)
        return real(*args)
    setattr(slave, function, failing)


@pytest.mark.parametrize("algorithm, function, call, what", [
    ("gauss-seidel", "fmi2SetupExperiment", 1, "setupExperiment"),
    ("gauss-seidel", "fmi2EnterInitializationMode", 1, "enterInitializationMode"),
    ("gauss-seidel", "fmi2GetReal", 1, "getReal (initialisation)"),
    ("gauss-seidel", "fmi2SetReal", 1, "setReal (initialisation)"),
    # the exchange in initialisation mode reads and sets twice (two FMUs); then, leaving
    # initialisation mode one after the other, the inputs, and the outputs at t0
    ("gauss-seidel", "fmi2SetReal", 3, "setReal (initialisation)"),
    ("gauss-seidel", "fmi2GetReal", 3, "getReal"),
    ("jacobi", "fmi2GetReal", 3, "getReal"),
])
def test_a_failed_initialisation_call_is_bad_input_named_by_its_call(loop, life, algorithm,
                                                                     function, call, what):
    with Simulation(loop, Settings(start=0.5, algorithm=algorithm)) as sim:
        sim.instantiate()
        _fail_from(sim.units["integrator"].slave, function, call)
        with pytest.raises(SimulationError) as info:
            sim.run()
    assert str(info.value) == (f"component 'integrator' (integrator.fmu) failed in {what} at "
                               f"t = 0.5 s: {function} failed with status 3 (error).")
    error = info.value
    assert (exit_status(error), error.component, error.time, error.last_good_time) == (
        2, "integrator", 0.5, None)
    assert sim.result.rows == 0
    assert life == [("integrator", "free"), ("gain", "terminate"), ("gain", "free")]


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_non_finite_output_at_t0_is_bad_input(tmp_path, test_fmus, algorithm):
    """s2 starts at u + c = 1e308 + 1e308, which overflows to inf."""
    components = [("s1", "settle", {"c": 1e308}), ("s2", "settle", {"c": 1e308})]
    system = load_system(write_ssd(tmp_path, test_fmus, components, [("s1", "y", "s2", "u")]))
    with pytest.raises(SimulationError) as info:
        simulate(system, Settings(start=0.5, algorithm=algorithm))
    assert str(info.value) == ("component 's2' (settle.fmu) returned the non-finite output "
                               "'y' = inf at t = 0.5 s")
    error = info.value
    assert (exit_status(error), error.component, error.time, error.last_good_time) == (
        2, "s2", 0.5, None)


def test_a_refused_scenario_change_is_a_failed_run(tmp_path, test_fmus):
    components = [("s1", "settle", {}), ("s2", "settle", {})]
    system = load_system(write_ssd(tmp_path, test_fmus, components, [("s1", "y", "s2", "u")]))
    scenario = parse_scenario({"events": [{"time": 0.5, "model": "s2", "variable": "n",
                                           "action": "override", "value": -1}]}, "s.json")
    with pytest.raises(SimulationError) as info:
        simulate(system, Settings(scenario=scenario))
    assert exit_status(info.value) == 1


def test_close_terminates_and_frees_every_instance_after_a_good_run(loop, life):
    abandoned = len(instances.ABANDONED)
    simulate(loop, Settings(stop=0.3))
    assert life == [("integrator", "terminate"), ("integrator", "free"),
                    ("gain", "terminate"), ("gain", "free")]
    assert len(instances.ABANDONED) == abandoned


def test_close_only_frees_an_instance_that_failed(loop, life):
    abandoned = len(instances.ABANDONED)
    with Simulation(loop, Settings()) as sim:
        sim.instantiate()
        slave = sim.units["gain"].slave
        slave.dll = _Returns(slave.dll, "fmi2DoStep", 3)
        with pytest.raises(SimulationError) as info:
            sim.run()
    assert "fmi2DoStep returned fmi2Error" in str(info.value)
    assert life == [("integrator", "terminate"), ("integrator", "free"), ("gain", "free")]
    assert len(instances.ABANDONED) == abandoned


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_close_calls_nothing_after_a_fatal_error_and_keeps_the_log(loop, test_fmus, life):
    """The instances are left to the process exit; their logger must stay alive."""
    abandoned = len(instances.ABANDONED)
    system = loop.with_source("integrator", test_fmus["flaky"])
    with pytest.raises(SimulationError) as info:
        simulate(system, Settings(params=[Override("integrator", "mode", "3")]))
    assert "state overflowed at t = 1" in str(info.value)
    assert life == []
    assert len(instances.ABANDONED) == abandoned + 1
    assert instances.ABANDONED[-1].last_error("integrator").startswith("RuntimeError")


def test_a_signal_context_notes_no_signal_and_can_be_entered_again():
    handlers = {n: signal.getsignal(n) for n in (signal.SIGTERM, signal.SIGHUP)}
    context = catch_signals()
    for _ in range(2):
        with context:
            assert signal.getsignal(signal.SIGTERM) not in (handlers[signal.SIGTERM],)
        assert {n: signal.getsignal(n) for n in handlers} == handlers
    assert context.seen == 0


def _chain(tmp_path, test_fmus):
    """s1.clock -> s2.u, s2.y -> s3.u of settle FMUs (outputs y, clock): s2 lags behind
    the time, s3 behind s2."""
    components = [("s1", "settle", {}), ("s2", "settle", {"T": 0.3}),
                  ("s3", "settle", {"T": 0.2})]
    return load_system(write_ssd(tmp_path, test_fmus, components,
                                 [("s1", "clock", "s2", "u"), ("s2", "y", "s3", "u")]))


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_recording_some_signals_at_an_interval_keeps_their_values(tmp_path, test_fmus,
                                                                  algorithm):
    """Connected outputs are read every step, recorded ones at recorded points: s1's
    recorded y after its connected clock, s3's recorded clock before its y."""
    system = _chain(tmp_path, test_fmus)
    full = simulate(system, Settings(algorithm=algorithm))
    assert full.names == ["s1.y", "s1.clock", "s2.u", "s2.y", "s2.clock", "s3.u", "s3.y",
                          "s3.clock"]
    with Simulation(system, Settings(algorithm=algorithm, interval=0.3,
                                     record=("s1.y", "s2.*", "s3.clock"))) as sim:
        sim.initialize()
        reads = {}
        for name, unit in sim.units.items():
            unit.slave.dll = reads[name] = _CountedReads(unit.slave.dll)
        rec = sim.run()
    assert rec.names == ["s1.y", "s2.u", "s2.y", "s2.clock", "s3.clock"]
    rows = [0, 3, 6, 9, 12, 15, 18, 20]
    # the number of outputs each step reads: connected ones, and at a recorded point
    # the recorded ones too
    at = [k in rows for k in range(1, 21)]
    assert reads["s1"].counts == [2 if r else 1 for r in at]
    assert reads["s2"].counts == [2 if r else 1 for r in at]
    assert reads["s3"].counts == [1 if r else 0 for r in at]
    np.testing.assert_array_equal(rec.time, full.time[rows])
    for name in rec.names:
        np.testing.assert_array_equal(rec.column(name), full.column(name)[rows])
    assert full.column("s3.clock")[-1] == pytest.approx(1.9)


def test_a_transformed_real_connection_passes_its_value_transformed(tmp_path, test_fmus):
    """A loop of Real FMI 2.0 FMUs with a transformation on one connection: the
    integrator integrates 2 y + 0.5 of the gain's y (the typed exchange applies it)."""
    ssd = write_loop_ssd(tmp_path, test_fmus)
    ssd.write_text(ssd.read_text().replace(
        'endElement="integrator" endConnector="u"/>',
        'endElement="integrator" endConnector="u">'
        '<ssc:LinearTransformation factor="2" offset="0.5"/></ssd:Connection>'))
    rec = simulate(load_system(ssd), Settings(algorithm="jacobi"))
    u, x = rec.column("integrator.u"), rec.column("integrator.y")
    np.testing.assert_allclose(u, 2 * rec.column("gain.y") + 0.5, rtol=1e-15)
    np.testing.assert_allclose(x[1:], x[:-1] + np.diff(rec.time) * u[:-1], rtol=1e-14)


def test_a_record_pattern_that_matches_nothing_is_named(loop):
    with pytest.raises(SettingsError) as info:
        Simulation(loop, Settings(record=("gain.*", "plant.*")))
    assert both_phrasings(info.value) == tuple(
        f"{name} 'plant.*': no output or connected input of {loop.origin} matches it"
        for name in ("record", "--record"))
    assert exit_status(info.value) == 2


@pytest.fixture(scope="module")
def typed_fmu(tmp_path_factory):
    return build_test_fmus(tmp_path_factory.mktemp("typed"), names=("typed",))["typed"]


def test_outputs_of_other_types_than_real_are_recorded_exactly(tmp_path, typed_fmu):
    """Two FMUs with Integer, Boolean and String outputs, connected by a Real only (the
    typed exchange runs them): io = ii + n = 1, bo = not bi, ro = k ri + t + h."""
    system = load_system(write_system(tmp_path / "sys", {"typed": typed_fmu},
                                      {"a": "typed", "b": "typed"}, [("a", "ro", "b", "ri")],
                                      stop=0.3))
    rec = simulate(system, Settings(algorithm="jacobi"))
    assert rec.names == ["a.ro", "a.io", "a.bo", "b.ri", "b.ro", "b.io", "b.bo"]
    np.testing.assert_allclose(rec.table(), [[0.0, 1, 1, 0.0, 0.0, 1, 1],
                                             [0.1, 1, 1, 0.1, 0.1, 1, 1],
                                             [0.2, 1, 1, 0.2, 0.3, 1, 1],
                                             [0.3, 1, 1, 0.3, 0.5, 1, 1]], rtol=1e-12)


@pytest.mark.parametrize("name, unzipped", [
    ("modelDescription.xml", True), ("resources/model.py", True),
    ("resources/sources/kept.c", True), ("extra/org.tool/x.txt", True),
    ("binaries/linux64/m.so", True), ("binaries/x86_64-linux/m.so", True),
    ("binaries/win64/m.dll", False), ("binaries/darwin64/m.dylib", False),
    ("sources/m.c", False), ("documentation/index.html", False)])
def test_what_of_an_fmu_is_unzipped_to_run_it(name, unzipped, monkeypatch):
    monkeypatch.setattr(instances, "_PLATFORMS", frozenset({"linux64", "x86_64-linux"}))
    assert instances.unzipped_member(name) is unzipped


def test_an_fmu_is_unzipped_without_its_sources_and_other_platforms(tmp_path):
    """What a run unzips of an FMU: the files it reads, nothing else."""
    import fmpy
    from types import SimpleNamespace

    fmu = tmp_path / "m.fmu"
    names = ["modelDescription.xml", f"binaries/{fmpy.platform}/m.so",
             f"binaries/{fmpy.platform_tuple}/m.so", "binaries/other64/m.so",
             "resources/data.txt", "sources/m.c", "documentation/index.html"]
    with zipfile.ZipFile(fmu, "w") as archive:
        for name in names:
            archive.writestr(name, name)
    folder = tmp_path / "unzipped"
    folder.mkdir()
    instances._unzip(SimpleNamespace(path=fmu), str(folder), "component 'm'")
    found = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())
    assert found == sorted(["modelDescription.xml", f"binaries/{fmpy.platform}/m.so",
                            f"binaries/{fmpy.platform_tuple}/m.so", "resources/data.txt"])
