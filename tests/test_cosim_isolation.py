"""Isolated FMUs (--isolate): a crashing, hanging or NaN FMU in its own process ends
the run with one error line naming the component and the time, keeps the rows up to
the last good step (exit status 1) and leaves nothing in the temporary folder."""

import contextlib
import ctypes
import mmap
import os
import pickle
import signal
import socket
import subprocess
import sys
import threading
import types
from multiprocessing.connection import Connection

import numpy as np
import pytest

from ssp.cli import main
from ssp.cosim import Settings, Simulation, isolation, read_csv
from ssp.description import Override, load_system
from ssp.errors import SimulationError, UserError
from systems import build_test_fmus, one_error, write_loop_ssd

pytestmark = pytest.mark.integration


@pytest.fixture
def loop(tmp_path, test_fmus, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return write_loop_ssd(tmp_path / "sys", test_fmus)


class ThreadWorker:
    """subprocess.Popen's stand-in for the proxy: the worker's side (isolation.answer)
    in a thread of the test's process, so that both ends of the link run where the test
    and in-process tools (coverage, mutation testing) see them. ``at_step`` "die" ends
    the worker as a SIGSEGV would when the first step arrives, "exit" as exit status 0
    would, "raise" with an exception (exit status 1); "hang" never answers it."""
    at_step = None

    def __init__(self, args, pass_fds, stdin, process_group):
        self.args, self.pass_fds, self.stdin = args, pass_fds, stdin
        self.process_group = process_group
        self._conn = Connection(os.dup(pass_fds[0]))  # the proxy closes its copy
        self._phase = mmap.mmap(pass_fds[1], 1)  # the call in a step, as a worker says
        self._cut = threading.Event()
        self.returncode = None
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def recv_bytes(self):  # the worker's end of the link, as isolation.answer reads it
        data = self._conn.recv_bytes()
        if data[:1] == b"S" and self.at_step in ("die", "exit"):
            raise EOFError
        if data[:1] == b"S" and self.at_step == "raise":
            raise RuntimeError("the worker's code failed")
        if data[:1] == b"S" and self.at_step == "hang":
            self._cut.wait()
            raise EOFError
        return data

    def send_bytes(self, data):
        self._conn.send_bytes(data)

    def _serve(self):
        code = 1  # an exception in the worker's code ends the worker, as it does a process
        try:
            isolation.answer(self, self._phase)
            code = -11 if self.at_step == "die" else 0
        finally:
            self._conn.close()
            if self.returncode is None:
                self.returncode = code

    def poll(self):
        return self.returncode

    def wait(self, timeout=None):
        self._thread.join(timeout)
        if self._thread.is_alive():
            raise subprocess.TimeoutExpired(self.args, timeout)
        return self.returncode

    def kill(self):  # after a timeout: the worker ends as SIGKILL would end it
        self.returncode = -9
        self._cut.set()
        with contextlib.suppress(OSError):  # wakes a worker that waits for a request
            socket.fromfd(self._conn.fileno(), socket.AF_UNIX,
                          socket.SOCK_STREAM).shutdown(socket.SHUT_RDWR)


@pytest.fixture
def in_thread(monkeypatch):
    """Isolated FMUs get ThreadWorker workers; yields the list of them."""
    started = []

    def popen(*args, **kwargs):
        started.append(ThreadWorker(*args, **kwargs))
        return started[-1]
    monkeypatch.setattr(isolation, "subprocess", types.SimpleNamespace(
        Popen=popen, DEVNULL=subprocess.DEVNULL, TimeoutExpired=subprocess.TimeoutExpired))
    yield started
    if ThreadWorker.at_step is None:
        assert all(w.returncode == 0 for w in started)  # each was asked to quit, and did


def error_messages(system, flaky: str, isolation) -> list[str]:
    """The error of a run whose ``flaky`` component raises at t = 1 s (mode 3), for each
    of ``isolation`` (isolated or not)."""
    messages = []
    for isolate in isolation:
        settings = Settings(isolate=isolate, timeout=10.0 if isolate else None,
                            params=[Override.parse(f"{flaky}.mode=3")])
        with pytest.raises(SimulationError) as info:
            with Simulation(system, settings) as sim:
                sim.run()
        messages.append(str(info.value))
    return messages



@pytest.mark.processes
def test_isolated_run_gives_the_same_rows_as_in_process(loop):
    system = load_system(loop)
    results = []
    for isolate in (False, True):
        for algorithm in ("gauss-seidel", "jacobi"):
            with Simulation(system, Settings(isolate=isolate, algorithm=algorithm)) as sim:
                results.append(sim.run().table())
    np.testing.assert_array_equal(results[0], results[2])
    np.testing.assert_array_equal(results[1], results[3])
    assert results[0].shape == (21, 4)


def test_a_worker_in_a_thread_gives_the_same_rows_as_in_process(loop, in_thread):
    system = load_system(loop)
    for algorithm in ("gauss-seidel", "jacobi"):
        rows = []
        for isolate in (False, True):
            settings = Settings(isolate=isolate, algorithm=algorithm,
                                timeout=10.0 if isolate else None)
            with Simulation(system, settings) as sim:
                rows.append(sim.run().table())
        np.testing.assert_array_equal(rows[0], rows[1])
    assert len(in_thread) == 4
    for worker in in_thread:  # as a worker process would be started
        assert worker.args[:3] == [sys.executable, "-u", "-c"] and len(worker.args) == 4
        assert f"serve({worker.pass_fds[0]}, {worker.pass_fds[1]})" in worker.args[3]
        assert worker.stdin == subprocess.DEVNULL and len(worker.pass_fds) == 2
        assert worker.process_group == 0  # a Ctrl-C at the terminal reaches the master only


@pytest.fixture(scope="module")
def typed_fmu(tmp_path_factory):
    return build_test_fmus(tmp_path_factory.mktemp("typed"), names=("typed",))["typed"]


def typed_pair(folder, fmu):
    """a -> b -> a through every FMI 2.0 type but String (not in the proxy's step loop)."""
    from typed_systems import write_system
    conns = [("a", "ro", "b", "ri"), ("a", "io", "b", "ii"), ("a", "bo", "b", "bi"),
             ("b", "ro", "a", "ri"), ("b", "io", "a", "ii"), ("b", "bo", "a", "bi")]
    return write_system(folder, {"typed": fmu}, {"a": "typed", "b": "typed"}, conns,
                        stop=0.5)


@pytest.mark.parametrize("worker", ["thread", pytest.param("process", marks=pytest.mark.processes)])
def test_isolated_integers_and_booleans_are_exchanged_as_in_process(
        request, tmp_path, typed_fmu, worker):
    if worker == "thread":
        request.getfixturevalue("in_thread")
    system = load_system(typed_pair(tmp_path / "typed", typed_fmu))
    tables = []
    for isolate in (False, True):
        with Simulation(system, Settings(isolate=isolate,
                                         timeout=10.0 if isolate else None)) as sim:
            result = sim.run()
            tables.append((result.names, result.table(),
                           [sim.read("a", "io"), sim.read("b", "bo")]))
    assert tables[0][0] == tables[1][0]
    np.testing.assert_array_equal(tables[0][1], tables[1][1])
    assert tables[0][2] == tables[1][2]
    # io = ii + n each step on both sides: the integers count up, the booleans alternate
    assert tables[1][2][0] > 2 and isinstance(tables[1][2][1], bool)


@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")
@pytest.mark.parametrize("at_step, how, code", [
    ("die", "the FMU's process died in fmi2DoStep (killed by SIGSEGV)", -11),
    ("exit", "the FMU's process died in fmi2DoStep (exit status 0)", 0),
    ("raise", "the FMU's process died in fmi2DoStep (exit status 1)", 1),
    ("hang", "fmi2DoStep did not return within 0.5 s; its process was stopped", -9)])
def test_a_worker_that_dies_or_hangs_in_a_step_ends_the_run(loop, in_thread, monkeypatch,
                                                            at_step, how, code):
    monkeypatch.setattr(ThreadWorker, "at_step", at_step)
    with pytest.raises(SimulationError) as info:
        with Simulation(load_system(loop), Settings(isolate=True, timeout=0.5)) as sim:
            sim.run()
    assert "component 'integrator' (integrator.fmu)" in str(info.value)
    assert how in str(info.value) and "t = 0 s" in str(info.value)
    assert sim.result.rows == 1  # the initial row
    assert in_thread[0].returncode == code


def test_a_worker_in_a_thread_reports_errors_as_in_process(tmp_path, test_fmus, in_thread):
    # fmpy's logger proxy is one per process: the FMU that fails is the one whose worker
    # was started last, which the proxy then serves (a worker process has one FMU)
    loop = write_loop_ssd(tmp_path / "sys", test_fmus, k=None)
    system = load_system(loop).with_source("gain", test_fmus["flaky"])
    isolated, in_process = error_messages(system, "gain", (True, False))
    assert isolated == in_process
    assert "component 'gain' (flaky.fmu)" in isolated
    assert "state overflowed at t = 1" in isolated


@pytest.mark.parametrize("call, function", [("do_raw_get", "fmi2GetReal"),
                                            ("do_raw_set", "fmi2SetReal")])
@pytest.mark.parametrize("status", [1, 2, 3])
def test_an_isolated_initialisation_call_fails_above_warning_with_fmpys_text(
        loop, in_thread, monkeypatch, call, function, status):
    real = getattr(isolation._Worker, call)

    def reporting(self, *args):
        result = real(self, *args)
        return (status, result[1]) if call == "do_raw_get" else status
    monkeypatch.setattr(isolation._Worker, call, reporting)
    settings = Settings(isolate=True, timeout=10.0)
    if status == 1:  # a warning: fmpy's checked calls go on
        with Simulation(load_system(loop), settings) as sim:
            assert sim.run().rows == 21
        return
    with pytest.raises(UserError) as info:
        with Simulation(load_system(loop), settings) as sim:
            sim.run()
    assert str(info.value).endswith(f"{function} failed with status {status}"), info.value


def test_the_worker_answers_a_call_it_does_not_know_with_its_error(test_fmus, in_thread,
                                                                    tmp_path):
    from fmpy import extract, read_model_description

    from ssp.cosim.fmilog import FmiLog
    md = read_model_description(str(test_fmus["gain"]))
    proxy = isolation.IsolatedSlave(md.guid, extract(str(test_fmus["gain"]), tmp_path / "g"),
                                    md.coSimulation.modelIdentifier, "g", FmiLog(),
                                    timeout=10.0)
    try:
        with pytest.raises(RuntimeError, match="has no attribute 'noSuchCall'"):
            proxy.noSuchCall(1, 2)
        with pytest.raises(AttributeError, match="offers no fmi2GetString"):
            _ = proxy.dll.fmi2GetString
        proxy.instantiate()
        proxy.setupExperiment(startTime=0.0)
        proxy.enterInitializationMode()
        vr = {v.name: v.valueReference for v in md.modelVariables}
        assert proxy.getReal([vr["k"]]) == [2.0] and proxy.getInteger([vr["n"]]) == [3]
        # an interrupt between a request and its answer: the next call reads past the
        # stale answer to its own
        wait = proxy._wait

        def interrupted(call, timeout):
            proxy._wait = wait
            raise KeyboardInterrupt
        proxy._wait = interrupted
        with pytest.raises(KeyboardInterrupt):
            proxy.getReal([vr["k"]])
        assert proxy.getInteger([vr["n"]]) == [3] and proxy.getBoolean([vr["on"]]) == [True]
        proxy.exitInitializationMode()
        assert proxy.dll.fmi2DoStep(proxy.component, 0.0, 0.1, 1) == 0
    finally:
        proxy.close_process()
    assert in_thread[0].returncode == 0


@pytest.mark.processes
@pytest.mark.parametrize("mode, how", [(1, "killed by SIGABRT"), (2, "exit status 3"),
                                       (3, "killed by SIGSEGV")])
def test_an_fmu_that_kills_its_process(capsys, loop, test_fmus, private_tmp, mode, how):
    out = loop.parent / "r.csv"
    _, line = one_error(capsys, ["run", str(loop), "--isolate", "--out", str(out),
                              "--swap", f"integrator={test_fmus['crashy']}",
                              "--param", f"integrator.mode={mode}"], code=1)
    assert "component 'integrator' (crashy.fmu)" in line
    assert "from t = 1 s" in line and how in line
    assert "results up to t = 1 s" in line
    names, data = read_csv(out)
    assert len(data) == 11 and data[-1, 0] == 1.0  # rows up to the last good step
    assert not list(loop.parent.glob("r.csv*.partial"))
    assert list(private_tmp.iterdir()) == []


@pytest.mark.processes
def test_a_hung_fmu_is_stopped_by_the_timeout(capsys, loop, test_fmus, private_tmp):
    out = loop.parent / "r.csv"
    _, line = one_error(capsys, ["run", str(loop), "--isolate", "--timeout", "1.5",
                              "--out", str(out), "--swap", f"integrator={test_fmus['crashy']}",
                              "--param", "integrator.mode=4"], code=1)
    assert "component 'integrator' (crashy.fmu)" in line
    assert "fmi2DoStep did not return within 1.5 s" in line and "t = 1 s" in line
    assert len(read_csv(out)[1]) == 11
    assert list(private_tmp.iterdir()) == []


@pytest.mark.processes
def test_a_hang_in_initialisation_names_the_call(capsys, loop, test_fmus, private_tmp):
    _, line = one_error(capsys, ["run", str(loop), "--isolate", "--timeout", "1",
                              "--out", str(loop.parent / "r.csv"),
                              "--swap", f"integrator={test_fmus['crashy']}",
                              "--param", "integrator.hang_in_init=1"], code=2)
    assert "component 'integrator'" in line
    assert "fmi2ExitInitializationMode did not return within 1 s" in line
    assert not (loop.parent / "r.csv").exists()
    assert list(private_tmp.iterdir()) == []


@pytest.mark.processes
def test_an_isolated_nan_output_is_reported(loop, test_fmus):
    system = load_system(loop).with_source("integrator", test_fmus["crashy"])
    settings = Settings(isolate=True, params=[Override.parse("integrator.mode=5")])
    with pytest.raises(SimulationError, match="non-finite output 'y' = nan at t = 1.1 s"):
        with Simulation(system, settings) as sim:
            sim.run()
    assert sim.result.rows == 11


@pytest.mark.processes
def test_isolated_fmu_errors_read_as_in_process(loop, test_fmus):
    system = load_system(loop).with_source("integrator", test_fmus["flaky"])
    in_process, isolated = error_messages(system, "integrator", (False, True))
    assert isolated == in_process
    assert "state overflowed at t = 1" in isolated


def test_timeout_needs_isolate(capsys, loop):
    _, line = one_error(capsys, ["run", str(loop), "--timeout", "2"], code=2)
    assert "--timeout needs --isolate" in line
    _, line = one_error(capsys, ["run", str(loop), "--isolate", "--timeout", "0"], code=2)
    assert "--timeout 0.0 must be a positive number" in line


@pytest.mark.processes
def test_compare_and_sweep_take_isolate(capsys, loop, test_fmus, tmp_path):
    assert main(["compare", str(loop), "--isolate", "--no-plots", "--out",
                 str(tmp_path / "cmp"), "--swap", f"gain={test_fmus['gain']}"]) == 0
    capsys.readouterr()
    status = main(["sweep", str(loop), "--isolate", "--workers", "0", "--no-plots",
                   "--out", str(tmp_path / "sw"), "--grid", "gain.k=-0.5,-1"])
    assert status == 0, capsys.readouterr().err
    rows = (tmp_path / "sw" / "sweep.csv").read_text().splitlines()
    assert len(rows) == 3 and all(",ok," in r for r in rows[1:])


@pytest.mark.processes
def test_a_dead_dask_worker_leaves_no_unzipped_fmus(loop, test_fmus, private_tmp,
                                                    monkeypatch):
    pytest.importorskip("dask.distributed")
    monkeypatch.setenv("TMPDIR", str(private_tmp))  # the workers' temporary folder too
    from ssp.riser.sweep import grid_cases, parse_grid, run_sweep

    # case 2 kills its Dask worker (crashy mode 2: os._exit in the FMU, not isolated)
    system = load_system(loop).with_source("integrator", test_fmus["crashy"])
    cases = grid_cases([parse_grid("integrator.mode=0,2")])
    rows = run_sweep(system, Settings(), cases, workers=1)
    assert [r["status"] for r in rows] == ["ok", "error"]
    assert "task failed" in rows[1]["error"]
    assert [p.name for p in private_tmp.iterdir() if p.name.startswith("riser_")] == []


def test_signal_names_of_a_dead_worker():
    assert isolation._signal_name(11) == "SIGSEGV"
    assert isolation._signal_name(99) == "signal 99"


def test_the_worker_process_ignores_signals_answers_and_quits(monkeypatch):
    """isolation.serve in this process: its exit and its signal handlers are put back."""
    ours, theirs = socket.socketpair()
    exits, answers, kept = [], [], {}
    monkeypatch.setattr(isolation, "os", types.SimpleNamespace(_exit=exits.append))
    libc = ctypes.CDLL(None, use_errno=True)
    handled = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
    before = {number: signal.getsignal(number) for number in handled}

    def proxy():
        conn = Connection(ours.detach())
        assert conn.recv_bytes() == b"H"  # the worker has started
        conn.send_bytes(b"C" + pickle.dumps(("noSuchCall", (), {})))
        answers.append(pickle.loads(conn.recv_bytes()[1:]))
        kept.update({number: signal.getsignal(number) for number in handled})
        death = ctypes.c_int(0)
        libc.prctl(2, ctypes.byref(death))  # PR_GET_PDEATHSIG, of the serving thread
        conn.send_bytes(b"Q")
        conn.close()

    try:
        link = threading.Thread(target=proxy)
        link.start()
        isolation.serve(theirs.detach())
        death = ctypes.c_int(0)
        libc.prctl(2, ctypes.byref(death))
    finally:
        libc.prctl(1, 0)  # no parent-death signal for the test process
        for number, handler in before.items():
            signal.signal(number, handler)
    link.join()
    assert exits == [0]
    assert kept == {number: signal.SIG_IGN for number in handled}
    assert death.value == signal.SIGKILL
    ok, error, messages = answers[0]
    assert not ok and "'noSuchCall'" in error and messages == []
