"""Isolated FMUs: each instance in a worker process of its own (``Settings.isolate``).

An FMU that kills its process (``abort()``, ``_exit()``, a segmentation fault in its
native code) or hangs in an FMI call takes the master down with it when it runs in the
master's process. Here it runs in a worker process, as libcosim's fmuproxy and fmpy's
remoting do it: the master talks to an :class:`IsolatedSlave`, a proxy with the methods of
fmpy's ``FMU2Slave`` that the master calls, and the worker makes the real calls.

The link is one socket pair per worker, with ``multiprocessing.connection`` framing:

- the calls of initialisation and clean-up (``setupExperiment``, ``setReal``,
  ``exitInitializationMode``, ``terminate``, ...) go one by one as pickled requests, and
  their errors come back as exceptions with fmpy's text (``... failed with status 3``);
- a communication step is one round trip: the proxy's ``dll.fmi2SetReal`` only keeps the
  input values, ``dll.fmi2DoStep`` sends them with the step (raw doubles), and the worker
  calls fmi2SetReal, fmi2DoStep and fmi2GetReal of the registered outputs and sends the
  three statuses and the output values back; ``dll.fmi2GetReal`` then copies them out.
  A failed fmi2SetReal is reported by the step (the worker does not step then).

The FMU's log messages are collected in the worker and handed to the master's
:class:`ssp.cosim.fmilog.FmiLog` with each answer, so error reports read as in-process.

When the worker dies, the call in progress returns fmi2Fatal and the log holds "the FMU's
process died in fmi2DoStep (killed by SIGSEGV)"; when a call does not answer within
``timeout`` seconds, the worker is killed and the log names the FMI call that hung. The
timeout bounds the loading of the FMU's binary and every FMI call; within a step the
worker writes which of fmi2SetReal, fmi2DoStep and fmi2GetReal it is in to one shared
byte (a memfd on Linux), so a hang in fmi2GetReal is reported as such. Only the worker's own
start-up (its Python and imports, before it says hello) has the fixed
``STARTUP_TIMEOUT``. The master then ends the run as for any fatal error: rows up to the
last good step, an error naming the component and the time.

The worker runs in a process group of its own and ignores SIGINT, SIGTERM and SIGHUP (a
Ctrl-C at the terminal reaches the master only, which closes the worker); a master that
goes away while the worker loads or answers ends the worker without a word, and the
kernel kills the worker when the master dies. Its standard output and error are
unbuffered (``python -u``), so whatever an FMU's Python writes there is out before the
worker ends with ``os._exit``.
"""
from __future__ import annotations

import contextlib
import ctypes
import mmap
import os
import pickle
import signal
import socket
import struct
import subprocess
import sys
import tempfile
from multiprocessing.connection import Connection
from pathlib import Path

import numpy as np
from fmpy.fmi2 import FMU2Slave, fmi2Real, fmi2ValueReference

from ..errors import one_line
from .fmilog import FmiLog

COMPONENT = "isolated-instance"  # the proxy's stand-in for the fmi2Component handle
STARTUP_TIMEOUT = 120.0  # seconds for a worker's Python to start (before it loads the FMU)
_ROOT = str(Path(__file__).resolve().parents[2])  # the folder that holds the ssp package
_STEP = struct.Struct("<dd")  # t, h
_REPLY = struct.Struct("<BBB?")  # statuses of set, step, get; messages follow
_HELLO = b"H"  # the worker's first message: started, ready to load the FMU
# what the worker is doing in a step, as the shared byte says
_IN_STEP = {0: "fmi2DoStep", 1: "fmi2SetReal", 2: "fmi2DoStep", 3: "fmi2GetReal"}
_CALLS = {"open": "loading the FMU's binary", "raw_get": "fmi2GetReal",
          "raw_set": "fmi2SetReal"}  # the worker's own requests, by what they call


def call_name(request: str) -> str:
    """The FMI function behind the proxy's request ``request`` (fmpy's method name:
    ``exitInitializationMode`` is fmi2ExitInitializationMode)."""
    if request in _CALLS:
        return _CALLS[request]
    if callable(getattr(FMU2Slave, request, None)):
        return "fmi2" + request[:1].upper() + request[1:]
    return request


class IsolatedSlave:
    """A proxy of fmpy's ``FMU2Slave`` whose FMU runs in a worker process.

    ``log``: the master's :class:`FmiLog` (it gets the worker's messages); ``timeout``:
    seconds any one FMI call may take (None: no limit).
    """

    def __init__(self, guid: str, unzipDirectory: str, modelIdentifier: str,  # noqa: N803
                 instanceName: str, log: FmiLog, timeout: float | None = None):  # noqa: N803
        self.instance = instanceName
        self.component = COMPONENT
        self.timeout = timeout
        self.dead: str | None = None  # why the worker is gone
        self._log = log
        self._unread = False  # a request whose answer was not read (an interrupt)
        self._ready = False  # the worker has started (said hello)
        self._in_vr = self._out_vr = None  # the master's arrays the worker knows
        self._pending = None  # input values kept by dll.fmi2SetReal for the step
        self._outputs = None  # output values of the last step, and their status
        self._get_status = 0
        self._n_out = 0
        phase = _shared_byte_file()
        ours, theirs = socket.socketpair()
        code = (f"import sys; sys.path.insert(0, {_ROOT!r}); "
                f"from ssp.cosim.isolation import serve; serve({theirs.fileno()}, {phase})")
        try:
            os.ftruncate(phase, 1)
            self._phase = mmap.mmap(phase, 1)
            self._process = subprocess.Popen([sys.executable, "-u", "-c", code],
                                             pass_fds=[theirs.fileno(), phase],
                                             stdin=subprocess.DEVNULL, process_group=0)
        finally:
            theirs.close()
            os.close(phase)
        self._conn = Connection(ours.detach())
        self.dll = _StepCalls(self)
        try:  # an interrupt here (a signal while the worker starts) ends the worker too
            self._hello()
            self._request("open", guid, unzipDirectory, modelIdentifier, instanceName)
        except BaseException:
            self.close_process()
            raise

    def _hello(self) -> None:
        """Wait for the worker's start-up (its Python and imports, not the FMU)."""
        if not self._conn.poll(STARTUP_TIMEOUT):
            self._kill()
            raise RuntimeError(f"the FMU's worker process did not start within "
                               f"{STARTUP_TIMEOUT:g} s")
        try:
            hello = self._conn.recv_bytes()
        except (EOFError, OSError):
            hello = b""
        if hello != _HELLO:
            self._gone("its start-up")
            raise RuntimeError(self.dead)
        self._ready = True

    # -- the generic calls ------------------------------------------------------------

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)

        def call(*args, **kwargs):
            return self._request(name, *args, **kwargs)
        call.__name__ = name
        return call

    def instantiate(self, visible: bool = False, callbacks=None, loggingOn: bool = False):  # noqa: N803
        """fmi2Instantiate in the worker, with the worker's logger (``callbacks`` of
        the master's process cannot be called from there)."""
        return self._request("instantiate", visible=visible, loggingOn=loggingOn)

    def fmi2GetReal(self, component, vr, nvr, value):  # noqa: N802 (fmpy's name)
        """fmpy's checked fmi2GetReal: values into the ctypes buffer ``value``."""
        status, data = self._request("raw_get", list(vr[:nvr]))
        ctypes.memmove(value, data, len(data))
        _check("fmi2GetReal", status)
        return status

    def fmi2SetReal(self, component, vr, nvr, value):  # noqa: N802 (fmpy's name)
        status = self._request("raw_set", list(vr[:nvr]), ctypes.string_at(value, nvr * 8))
        _check("fmi2SetReal", status)
        return status

    def _request(self, name: str, *args, timeout: float | None = None, **kwargs):
        """One pickled request; its result, or its error raised as an Exception."""
        call = call_name(name)
        if self.dead:
            raise RuntimeError(f"{call} failed with status 4 (fatal): {self.dead}")
        answer = self._exchange(b"C" + pickle.dumps((name, args, kwargs)), call,
                                timeout or self.timeout)
        if answer is None:
            raise RuntimeError(self.dead if name == "open" else
                               f"{call} failed with status 4 (fatal): {self.dead}")
        ok, result, messages = pickle.loads(answer[1:])
        self._deliver(messages)
        if not ok:
            raise RuntimeError(result)
        return result

    # -- the step -----------------------------------------------------------------------

    def _register(self, inputs=None, outputs=None) -> None:
        if inputs is not None:
            self._request("register", inputs=list(inputs))
            self._in_vr = inputs
        if outputs is not None:
            self._request("register", outputs=list(outputs))
            self._out_vr = outputs
            self._n_out = len(outputs)

    def _step(self, t: float, h: float) -> int:
        if self.dead:
            return 4
        payload = b"S" + _STEP.pack(t, h) + (self._pending or b"")
        self._pending = None
        self._outputs = None
        self._phase[0] = 0
        answer = self._exchange(payload, "fmi2DoStep", self.timeout)
        if answer is None:
            return 4
        s_set, s_step, s_get, has_messages = _REPLY.unpack_from(answer, 1)
        end = 1 + _REPLY.size + (8 * self._n_out if self._out_vr is not None else 0)
        if has_messages:
            self._deliver(pickle.loads(answer[end:]))
        if s_set <= 1 and s_step <= 1 and self._out_vr is not None:
            self._outputs = answer[1 + _REPLY.size:end]
            self._get_status = s_get
        return max(s_set, s_step)

    # -- the link -----------------------------------------------------------------------

    def _exchange(self, payload: bytes, call: str, timeout: float | None) -> bytes | None:
        """Send ``payload`` and wait for the answer; None when the worker died or did
        not answer within ``timeout`` (it is killed, and ``dead`` says why)."""
        if self._unread:  # an interrupt came between a request and its answer
            self._unread = False
            if not self._wait(call, timeout or 10.0):
                return None
            with contextlib.suppress(EOFError, OSError):
                self._conn.recv_bytes()
        try:
            self._conn.send_bytes(payload)
        except OSError:
            self._gone(call)
            return None
        self._unread = True
        if not self._wait(call, timeout):
            return None
        try:
            answer = self._conn.recv_bytes()
        except (EOFError, OSError):
            self._gone(call)
            return None
        self._unread = False
        return answer

    def _wait(self, call: str, timeout: float | None) -> bool:
        if self._conn.poll(timeout):
            return True
        self._kill()
        if call == "fmi2DoStep":  # the step's round trip: the worker says which call
            call = _IN_STEP.get(self._phase[0], call)
        self._unread = False
        self._fail(f"{call} did not return within {timeout:g} s; its process was stopped")
        return False

    def _gone(self, call: str) -> None:
        self._unread = False
        try:
            code = self._process.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            self._kill()
            code = self._process.returncode
        if code is not None and code < 0:
            how = f"killed by {_signal_name(-code)}"
        else:
            how = f"exit status {code}"
        self._fail(f"the FMU's process died in {call} ({how})")

    def _fail(self, reason: str) -> None:
        self.dead = reason
        self._log.add(self.instance, 4, reason)

    def _deliver(self, messages) -> None:
        for status, text in messages:
            self._log.add(self.instance, status, text)

    def _kill(self) -> None:
        if self._process.poll() is None:
            self._process.kill()
        with contextlib.suppress(subprocess.TimeoutExpired):
            self._process.wait(timeout=10.0)

    def close_process(self) -> None:
        """End the worker (asked to quit; killed if it does not); idempotent."""
        if self._process.poll() is None:
            if self._ready and not self.dead and not self._unread:
                with contextlib.suppress(OSError):
                    self._conn.send_bytes(b"Q")
                with contextlib.suppress(subprocess.TimeoutExpired):
                    self._process.wait(timeout=5.0)
            self._kill()
        self._conn.close()
        self._phase.close()


class _StepCalls:
    """The proxy's ``dll``: the raw calls of the master's step loop, returning statuses."""

    def __init__(self, slave: IsolatedSlave):
        self._slave = slave

    def fmi2SetReal(self, component, vr, nvr, value) -> int:  # noqa: N802
        slave = self._slave
        if slave._in_vr is not vr:
            slave._register(inputs=vr)
        slave._pending = ctypes.string_at(value, nvr * 8)
        return 0

    def fmi2DoStep(self, component, t, h, no_set_prior_state) -> int:  # noqa: N802
        return self._slave._step(t, h)

    def fmi2GetReal(self, component, vr, nvr, value) -> int:  # noqa: N802
        slave = self._slave
        if slave._outputs is not None and slave._out_vr is vr:
            ctypes.memmove(value, slave._outputs, nvr * 8)
            slave._outputs = None
            return slave._get_status
        if slave.dead:
            return 4
        if slave._out_vr is not vr:
            slave._register(outputs=vr)
        try:  # outputs the step did not bring (recorded only, or before the first step)
            status, data = slave._request("raw_get", list(vr[:nvr]))
        except RuntimeError:
            return 4 if slave.dead else 3
        ctypes.memmove(value, data, nvr * 8)
        return status

    def __getattr__(self, name: str):
        raise AttributeError(f"an isolated FMU offers no {name} in the step loop")


def _shared_byte_file() -> int:
    """A file descriptor of an anonymous file for the byte the worker and the master
    share: a memfd (Linux), else an unlinked temporary file."""
    if hasattr(os, "memfd_create"):
        return os.memfd_create("ssp-isolated-call")
    with tempfile.TemporaryFile() as file:  # already unlinked: nothing stays behind
        return os.dup(file.fileno())


def _check(function: str, status: int) -> None:
    if status > 1:
        raise RuntimeError(f"{function} failed with status {status}")


def _signal_name(number: int) -> str:
    try:
        return signal.Signals(number).name
    except ValueError:
        return f"signal {number}"


# -- the worker ---------------------------------------------------------------------------

class _Worker:
    """The worker's side: one FMU2Slave, its logger, and the registered value buffers."""

    def __init__(self, phase=None):
        self.phase = bytearray(1) if phase is None else phase  # the call in a step
        self.messages: list[tuple[int, str]] = []
        self.log = FmiLog(sink=self.messages)
        self.slave = None
        self.n_in = self.n_out = 0
        self.out = np.zeros(0)

    def call(self, data: bytes) -> bytes:
        name, args, kwargs = pickle.loads(data[1:])
        try:
            own = getattr(self, f"do_{name}", None)
            if own is not None:
                result = own(*args, **kwargs)
            else:
                args = [self.slave.component if a == COMPONENT else a for a in args]
                result = getattr(self.slave, name)(*args, **kwargs)
            answer = (True, result)
        except Exception as error:  # sent back as the proxy's exception
            answer = (False, one_line(error) or type(error).__name__)
        return b"R" + pickle.dumps((*answer, self._take_messages()))

    def _take_messages(self) -> list:
        taken = [(status, text) for _, status, text in self.messages]
        self.messages.clear()
        return taken

    def do_open(self, guid, unzipdir, identifier, name):
        self.slave = FMU2Slave(guid=guid, unzipDirectory=unzipdir,
                               modelIdentifier=identifier, instanceName=name)

    def do_instantiate(self, **kwargs):
        self.slave.instantiate(callbacks=self.log.callbacks, **kwargs)

    def do_register(self, inputs=None, outputs=None):
        if inputs is not None:
            self.n_in = len(inputs)
            self.in_vr = (fmi2ValueReference * self.n_in)(*inputs)
            self.inp = np.zeros(self.n_in)
            self.in_ptr = self.inp.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        if outputs is not None:
            self.n_out = len(outputs)
            self.out_vr = (fmi2ValueReference * self.n_out)(*outputs)
            self.out = np.zeros(self.n_out)
            self.out_ptr = self.out.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def do_raw_get(self, vrs):
        values = (fmi2Real * len(vrs))()
        status = self.slave.dll.fmi2GetReal(
            self.slave.component, (fmi2ValueReference * len(vrs))(*vrs), len(vrs), values)
        return int(status), bytes(values)

    def do_raw_set(self, vrs, data):
        values = (fmi2Real * len(vrs)).from_buffer_copy(data)
        return int(self.slave.dll.fmi2SetReal(
            self.slave.component, (fmi2ValueReference * len(vrs))(*vrs), len(vrs), values))

    def step(self, data: bytes) -> bytes:
        slave = self.slave
        dll, component = slave.dll, slave.component
        t, h = _STEP.unpack_from(data, 1)
        phase = self.phase
        s_set = s_step = s_get = 0
        if len(data) > 1 + _STEP.size:
            ctypes.memmove(self.in_ptr, data[1 + _STEP.size:], 8 * self.n_in)
            phase[0] = 1
            s_set = dll.fmi2SetReal(component, self.in_vr, self.n_in, self.in_ptr)
        if s_set <= 1:
            phase[0] = 2
            s_step = dll.fmi2DoStep(component, t, h, 1)
            if s_step <= 1 and self.n_out:
                phase[0] = 3
                s_get = dll.fmi2GetReal(component, self.out_vr, self.n_out, self.out_ptr)
        head = _REPLY.pack(s_set, s_step, s_get, bool(self.messages))
        tail = pickle.dumps(self._take_messages()) if self.messages else b""
        return b"T" + head + self.out.tobytes() + tail


def _die_with_parent() -> None:
    """Ask Linux to kill this process when the master dies (prctl PR_SET_PDEATHSIG)."""
    with contextlib.suppress(Exception):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)


def serve(fd: int, phase_fd: int | None = None) -> None:
    """The worker's loop on the socket ``fd`` (run with ``python -u``), telling the
    call in a step through the one-byte memfd ``phase_fd``; ends with os._exit (a
    pythonfmu FMU may not survive the interpreter's own clean-up at exit)."""
    for number in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(number, signal.SIG_IGN)
    _die_with_parent()
    phase = None if phase_fd is None else mmap.mmap(phase_fd, 1)
    answer(Connection(fd), phase)
    os._exit(0)  # standard output and error are unbuffered: nothing is left to flush


def answer(conn: Connection, phase=None) -> None:
    """Say hello on ``conn``, then answer the proxy's requests with one
    :class:`_Worker` (``phase``: the shared byte for the call in a step) until the proxy
    says quit ("Q") or closes the link, also in the middle of an answer."""
    worker = _Worker(phase)
    try:
        conn.send_bytes(_HELLO)
        while True:
            data = conn.recv_bytes()
            if data[:1] == b"Q":
                return
            conn.send_bytes(worker.step(data) if data[:1] == b"S" else worker.call(data))
    except (EOFError, OSError):  # the master is gone: nobody to answer
        return
