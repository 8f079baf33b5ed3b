"""The console script ``riser-cosim``.

From its first line, SIGINT, SIGTERM and SIGHUP end the command with one line and exit
status 128 + n, also while the command line itself is still being imported, before
:func:`ssp.cli.main` takes the signals over. Nothing has been written by then, so there
is nothing to keep. Handlers a parent set (an ignored SIGHUP under ``nohup``) are left
as they are.
"""
import os
import signal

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
    return command_line()
