"""The engine on the tiny loop: a scenario changing a tunable parameter mid-run (and
check_scenario), the CSV round trip, the FMU log's messages, warnings and the Ctrl-C
flag; and the description's .ssp archives (unsafe members, messages)."""
import logging
import math
import signal
import zipfile

import numpy as np
import pytest

from ssp.cosim import Settings, Simulation, simulate
from ssp.cosim.fmilog import FmiLog, _without_place
from ssp.cosim import observers
from ssp.cosim.interrupts import Interrupts
from ssp.cosim.master import check_scenario, run_to_csv
from ssp.cosim.observers import progress_bar
from ssp.cosim.observers import read_csv
from ssp.cosim.scenario import parse_scenario
from ssp.description import Override, ssd
from ssp.description.interface import read_interfaces
from ssp.description.ssd import extract_ssp, load_system
from ssp.errors import SimulationError, UserError
from ssp.cli import exit_status
from systems import recorded_bar, write_loop_ssd, write_ssd

K, X0 = -0.5, 1.0


@pytest.fixture
def loop(tmp_path, test_fmus):
    return load_system(write_loop_ssd(tmp_path, test_fmus))


def _gain_scenario(end=1.5):
    return parse_scenario({"defaults": {"model": "gain", "action": "override"},
                           "events": [{"time": 1.0, "variable": "k", "value": -2.0}],
                           "end": end}, "s.json")


def test_a_scenario_changes_the_gain_from_its_point_and_reverts_at_the_end(loop):
    """Jacobi: y_{k+1} = k_k x_k with k = -2 for the steps from t = 1.0 s to 1.5 s."""
    rec = simulate(loop, Settings(algorithm="jacobi", scenario=_gain_scenario()))
    h = np.diff(rec.time)
    gains = [K] * 10 + [-2.0] * 5 + [K] * 5
    x, y = [X0], [0.0]
    for k in range(20):
        x, y = x + [x[-1] + h[k] * y[-1]], y + [gains[k] * x[-1]]
    assert np.array_equal(rec.column("integrator.y"), x)
    assert np.array_equal(rec.column("gain.y"), y)


def test_check_scenario_gives_the_schedule_without_running(loop):
    events = check_scenario(_gain_scenario(), loop, Settings())
    assert list(events) == [10, 15]
    assert [(c, v.name, value) for c, v, value in events[10]] == [("gain", "k", -2.0)]
    assert [(c, v.name, value) for c, v, value in events[15]] == [("gain", "k", K)]
    assert list(check_scenario(_gain_scenario(end=None), loop, Settings(stop=1.2))) == [10]


def test_the_csv_reads_back_exactly(loop, tmp_path):
    with Simulation(loop, Settings(step=0.3)) as sim:
        rec = sim.run()
    out = rec.write_csv(tmp_path / "out.csv")
    names, data = read_csv(out)
    assert names == rec.names and "gain.y" in rec and "gain.nothing" not in rec
    assert np.array_equal(data[:, 0], rec.time)
    assert np.array_equal(data[:, 1:], rec.table())


def test_read_csv_of_one_row_is_two_dimensional(tmp_path):
    path = tmp_path / "one.csv"
    path.write_text("time,a.y,b.X\n0.0,1.5,-2.0\n")
    names, data = read_csv(path)
    assert names == ["a.y", "b.X"] and data.tolist() == [[0.0, 1.5, -2.0]]


@pytest.mark.parametrize("message, expected", [
    ("plant: doStep at t = 1.2 s: tip force not finite", "tip force not finite"),
    ("plant: exitInitializationMode (parameters) at t = 0 s: bad EA", "bad EA"),
    ("plant: bad EA", "plant: bad EA"),                   # says no place: kept whole
    ("other: doStep at t = 1.2 s: x", "other: doStep at t = 1.2 s: x"),  # not this one
    ("plant: doStep at t = 1.2 s: ", "plant: doStep at t = 1.2 s: "),   # nothing left
])
def test_the_fmus_place_prefix_is_dropped(message, expected):
    assert _without_place("plant", message) == expected


def test_a_ctrl_c_is_noted_and_raised_and_the_handler_restored():
    outer = signal.signal(signal.SIGINT, signal.default_int_handler)  # Python's default
    try:
        # a signal is noted (``seen``) as it raises: the run tells by it an FMU that
        # reports a failure because its Python took the signal
        with Interrupts() as interrupts:
            assert signal.getsignal(signal.SIGINT) == interrupts._handle
            with pytest.raises(KeyboardInterrupt):
                interrupts._handle(signal.SIGINT, None)
            assert interrupts.seen
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # another handler: left alone
        with Interrupts() as interrupts:
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, outer)


def test_the_log_keeps_the_last_error_and_warning_per_instance():
    log = FmiLog()
    for status, text in [(0, b"fine"), (1, b"plant: doStep at t = 1 s: slow"), (3, b"bad"),
                         (2, b"discarded"), (0, b"after")]:
        log._log(None, b"plant", status, b"", text)
    log._log(None, b"other", 1, b"", b"other  warning\n text")
    assert log.last_warning("plant") == "slow"
    assert log.last_error("plant") == "bad"
    assert log.last_warning("other") == "other warning text"
    assert log.last_error("other") is None and log.last_warning("nobody") is None


def test_the_log_keeps_the_last_20_messages_and_falls_back_to_pythonfmus_text():
    log = FmiLog()
    for k in range(25):
        log._log(None, b"p", 0, b"", f"m{k}".encode())
    assert [text for _, text in log.messages["p"]] == [f"m{k}" for k in range(5, 25)]
    log._log(None, b"p", 5, b"", b"pending")  # fmi2Pending: not an error
    assert log.last_error("p") is None
    log._log(None, b"p", 4, b"", b"Fatal py exception encountered: [Error] "
                                 b"PyObject_CallMethod RuntimeError('bad')")
    assert log.last_error("p") == "RuntimeError('bad')"
    log._log(None, b"p", 3, b"", b"p: doStep at t = 2 s: the FMU's own words")
    assert log.last_error("p") == "the FMU's own words"


def test_a_warning_names_the_fmus_own_message_once(loop, caplog, capsys):
    caplog.set_level(logging.INFO, logger="ssp")
    sim = Simulation(loop, Settings())
    sim.instances.log = FmiLog()
    sim.instances.log._log(None, b"integrator", 1, b"", b"integrator: doStep at t = 0.3 s: slow")
    sim._warned(sim.units["integrator"], "fmi2DoStep", 0.3)
    sim._warned(sim.units["integrator"], "fmi2DoStep", 0.4)
    sim._warned(sim.units["gain"], "fmi2SetReal", 0.5)
    assert [(r.name, r.levelname, r.getMessage()) for r in caplog.records] == [
        ("ssp.cosim.execution", "WARNING", "component 'integrator' (integrator.fmu) returned "
         "fmi2Warning from fmi2DoStep at t = 0.3 s: slow; further warnings of it are not "
         "reported"),
        ("ssp.cosim.execution", "WARNING", "component 'gain' (gain.fmu) returned fmi2Warning "
         "from fmi2SetReal at t = 0.5 s; further warnings of it are not reported")]
    assert capsys.readouterr().err == ""  # the engine writes nothing itself


def _ssp(path, members):
    with zipfile.ZipFile(path, "w") as archive:
        for name, mode in members:
            info = zipfile.ZipInfo(name)
            info.external_attr = mode << 16
            archive.writestr(info, "x")
    return path


@pytest.mark.parametrize("member, mode", [("/etc/passwd", 0o100644), ("../up", 0o100644),
                                          ("..\\up", 0o100644), ("C:evil", 0o100644),
                                          ("resources/link", 0o120777)])
def test_an_archive_member_that_escapes_is_refused(tmp_path, member, mode):
    path = _ssp(tmp_path / "s.ssp", [("SystemStructure.ssd", 0o100644), (member, mode)])
    with pytest.raises(UserError) as error:
        extract_ssp(path)
    assert str(error.value) == (f"{path}: archive member '{member}' escapes the extraction "
                                "folder; refusing to extract")


def test_a_plain_archive_extracts_into_a_private_folder(tmp_path):
    path = _ssp(tmp_path / "s.ssp", [("SystemStructure.ssd", 0o100644),
                                     ("resources/a.fmu", 0o100644), ("dir\\b.txt", 0o100644),
                                     ("resources/", 0o040755)])
    found = extract_ssp(path)
    assert found.name == "SystemStructure.ssd" and found.read_text() == "x"
    assert found.parent.name.startswith("riser_ssp_") and str(found.parent) in ssd._EXTRACTED


@pytest.mark.parametrize("make, message", [
    (lambda p: None, "system archive not found"),
    (lambda p: p.write_text("not a zip"), "not a zip archive (an .ssp is a zip file)"),
    (lambda p: _ssp(p, [("other.ssd", 0o100644)]),
     "the archive has no SystemStructure.ssd at its root"),
])
def test_a_bad_archive_is_named(tmp_path, make, message):
    path = tmp_path / "s.ssp"
    make(path)
    with pytest.raises(UserError) as error:
        extract_ssp(path)
    assert str(error.value) == f"{path}: {message}"


def _settle_pair(tmp_path, test_fmus):
    """s1 -> s2 of settle FMUs (c = 1, 2; T = 0.5): s2 rests at n u + c = 3."""
    components = [("s1", "settle", {"c": 1.0, "T": 0.5}), ("s2", "settle", {"c": 2.0, "T": 0.5})]
    return load_system(write_ssd(tmp_path, test_fmus, components, [("s1", "y", "s2", "u")]))


def test_scenario_changes_of_an_integer_and_a_boolean_reach_the_fmu(tmp_path, test_fmus):
    """n = 3 from 0.5 s (target 5), hold from 1.0 s: the exact lag towards 5, then held."""
    scenario = parse_scenario({"defaults": {"model": "s2", "action": "override"}, "events": [
        {"time": 0.5, "variable": "n", "value": 3},
        {"time": 1.0, "variable": "hold", "value": True}]}, "s.json")
    rec = simulate(_settle_pair(tmp_path, test_fmus),
                   Settings(algorithm="jacobi", scenario=scenario))
    h = np.diff(rec.time)
    x = [3.0] * 6
    for k in range(5, 20):
        x.append(5.0 + (x[-1] - 5.0) * math.exp(-h[k] / 0.5) if k < 10 else x[-1])
    assert np.array_equal(rec.column("s2.y"), x)


def test_a_scenario_change_the_fmu_refuses_ends_the_run_at_its_time(tmp_path, test_fmus):
    scenario = parse_scenario({"events": [{"time": 0.5, "model": "s2", "variable": "n",
                                           "action": "override", "value": -1}]}, "s.json")
    with Simulation(_settle_pair(tmp_path, test_fmus), Settings(scenario=scenario)) as sim:
        with pytest.raises(SimulationError) as error:
            sim.run()
    assert str(error.value).startswith("component 's2' (settle.fmu) failed in scenario change "
                                       "'n' = -1 at t = 0.5 s: ")
    assert "must be >= 0" in str(error.value)
    assert (error.value.component, error.value.time, error.value.last_good_time) == \
        ("s2", 0.5, 0.5)
    assert sim.result.rows == 6  # t = 0 .. 0.5


def test_reading_an_unknown_variable_names_it(loop):
    with Simulation(loop, Settings()) as sim:
        sim.initialize()
        assert sim.read("gain", "k") == K and sim.read("gain", "n") == 3
        with pytest.raises(UserError) as error:
            sim.read("gain", "nope")
    assert str(error.value) == "component 'gain' has no variable 'nope'"


def test_with_bindings_keeps_the_bindings_of_the_components_not_named(loop):
    gain = loop.component("gain").bindings
    system = loop.with_bindings({"integrator": ()})
    assert system.component("gain").bindings == gain and gain
    assert system.component("integrator").bindings == ()


def test_an_interface_lists_its_parameters_and_outputs(loop):
    gain = read_interfaces(loop)["gain"]
    assert [v.name for v in gain.parameters()] == ["k", "n", "on"]
    assert [v.name for v in gain.outputs()] == ["y"]


def test_the_progress_bar_is_wanted_on_a_terminal_for_long_runs(monkeypatch):
    monkeypatch.setattr(observers.os, "isatty", lambda fd: fd != 2)
    assert progress_bar(5000, None) is None and progress_bar(5000, False) is None
    monkeypatch.setattr(observers.os, "isatty", lambda fd: fd == 2)
    assert progress_bar(1000, None) is None
    bar = progress_bar(1001, None)
    assert (bar.total, bar.unit, bar.desc, bar.leave) == (1001, "step", "co-simulation", False)
    bar.close()




def test_the_progress_bar_counts_the_steps_in_hundredths(loop, monkeypatch):
    """301 steps: the bar moves by 3 every third step, to 300 of 301, and is closed."""
    calls = recorded_bar(monkeypatch)
    simulate(loop, Settings(stop=30.1, step=0.1, progress=True))
    assert calls == [(301, True)] + [3] * 100 + ["closed"]


def test_run_to_csv_keeps_the_good_rows_of_a_failed_run(loop, test_fmus, tmp_path):
    system = loop.with_source("integrator", test_fmus["failing"])
    out = tmp_path / "out.csv"
    with pytest.raises(SimulationError) as error:
        run_to_csv(Simulation(system, Settings()), out)
    e = error.value
    assert str(e).endswith(f"; results up to t = 1 s written to {out}")
    assert (e.component, e.time, e.last_good_time) == ("integrator", 1.0, 1.0)
    names, data = read_csv(out)
    assert data[:, 0].tolist() == [k / 10 for k in range(11)]
    with pytest.raises(SimulationError) as error:
        run_to_csv(Simulation(system, Settings()), None)
    assert "written" not in str(error.value)


@pytest.mark.parametrize("text, status", [("fmi2DoStep failed with status 4 (fatal)", 4),
                                          ("setReal failed with status 2", 2),
                                          ("the FMU broke", 3)])
def test_the_status_of_a_failed_typed_call(text, status):
    from ssp.cosim.exchange import status_of
    assert status_of(RuntimeError(text)) == status


def test_the_log_decodes_what_an_fmu_sends_and_hands_it_to_its_sink():
    sink = []
    log = FmiLog(sink=sink)
    log._log(None, b"plant", 3, b"logError", b"tension \xff negative")
    log._log(None, None, 1, b"", None)  # no instance name, no text
    log._log(None, b"pl\xffnt", 2, b"logError", b"bad name")
    assert sink == [("plant", 3, "tension \ufffd negative"), ("?", 1, ""),
                    ("pl\ufffdnt", 2, "bad name")]
    assert log.last_error("plant") == "tension \ufffd negative"
    assert log.last_warning("?") == ""


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_nan_output_mid_run_stops_it_at_the_step_that_made_it(loop, test_fmus, algorithm):
    """crashy's mode 5: y is NaN after the step from 1.0 s, so the last good point is 1.0."""
    system = loop.with_source("integrator", test_fmus["crashy"])
    settings = Settings(algorithm=algorithm, params=[Override.parse("integrator.mode=5")])
    with Simulation(system, settings) as sim:
        with pytest.raises(SimulationError) as info:
            sim.run()
        rows = sim.result.rows
    error = info.value
    assert str(error) == ("component 'integrator' (crashy.fmu) returned the non-finite output "
                          "'y' = nan at t = 1.1 s")
    assert (error.component, error.time, error.last_good_time, exit_status(error), rows) == \
        ("integrator", 1.1, 1.0, 1, 11)


def test_the_progress_bar_of_a_short_run_moves_every_step(loop, monkeypatch):
    calls = recorded_bar(monkeypatch)
    simulate(loop, Settings(stop=1.5, step=0.1, progress=True))
    assert calls == [(15, True)] + [1] * 15 + ["closed"]
