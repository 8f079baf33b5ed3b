"""The console script ``riser-cosim``.

From its first line, SIGINT, SIGTERM and SIGHUP end the command with one line and exit
status 128 + n, also while the command line itself is still being imported, before
:func:`ssp.cli.main` takes the signals over. Nothing has been written by then, so there
is nothing to keep. Handlers a parent set (an ignored SIGHUP under ``nohup``) are left
as they are.

When the command is done it leaves at once (:func:`leave`): what the interpreter's exit
does that anyone can see (the exit handlers, the flushed output) is done, and the rest
of its tear-down (freeing every module and object one by one) is left to the operating
system.
"""
import atexit
import contextlib
import os
import signal
import sys

_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_DEFAULTS = (signal.SIG_DFL, signal.default_int_handler)


def _starting(signum, frame) -> None:
    name = signal.Signals(signum).name
    os.write(2, f"riser-cosim: error: interrupted by {name}\n".encode())
    os._exit(128 + signum)


def main() -> int:
    """Take the signals, import the command line, give them back, run it."""
    taken = {number: signal.signal(number, _starting) for number in _SIGNALS
             if signal.getsignal(number) in _DEFAULTS}
    try:
        from .cli import main as command_line
    finally:
        for number, previous in taken.items():
            signal.signal(number, previous)
    return leave(command_line())


def leave(code: int) -> int:
    """End the process with ``code`` now, as its exit would end it: the exit handlers run
    (temporary folders removed, logs closed), Python's and C's output streams are
    flushed, then ``os._exit``. While another thread that the exit would wait for is
    still running, returns ``code`` for the ordinary exit instead. When the output
    cannot be flushed (its reader has gone: ``riser-cosim run | true``), one line says
    so and the status is 2, as for a write that fails during the command."""
    threading = sys.modules.get("threading")  # not imported: no thread of Python's
    if threading is not None and any(t is not threading.main_thread() and not t.daemon
                                     and t.is_alive() for t in threading.enumerate()):
        return code
    run_handlers = getattr(atexit, "_run_exitfuncs", None)  # CPython's, since 3.0
    if run_handlers is None:
        return code
    run_handlers()
    try:
        for stream in (sys.stdout, sys.stderr):
            if stream is not None:
                stream.flush()
    except ValueError:  # a stream closed by the command: the ordinary exit
        return code
    except OSError as error:
        with contextlib.suppress(OSError):
            os.write(2, f"riser-cosim: error: {error.strerror or error}\n".encode())
        os._exit(code or 2)
    _flush_c_streams()
    os._exit(code)


def _flush_c_streams() -> None:
    """``fflush(NULL)``: what an FMU printed through C's stdio and has not written yet.
    Without ctypes imported no FMU was loaded, and Python's streams do not use stdio."""
    ctypes = sys.modules.get("ctypes")
    if ctypes is None:
        return
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError, TypeError):  # no C library to ask (not POSIX)
        pass
