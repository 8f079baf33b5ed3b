"""Signals that stop a run: SIGINT (Ctrl-C), SIGTERM and SIGHUP as an exception."""
from __future__ import annotations

import signal
import threading

from ..errors import Interrupted


class Interrupts:
    """Notes SIGINT (Ctrl-C), SIGTERM and SIGHUP during the run and turns each into
    :class:`ssp.errors.Interrupted` (a KeyboardInterrupt). It is raised wherever Python
    code runs, also inside the Python of an FMU, which then merely reports a failed
    call; ``seen`` (the signal number, 0 for none) tells the two apart. Only in the main
    thread, and only in place of Python's default handlers (or of another Interrupts,
    such as a front end's)."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

    def __init__(self):
        self.seen = 0
        self._previous: dict = {}

    def __enter__(self):
        if threading.current_thread() is not threading.main_thread():
            return self
        for number in self.SIGNALS:
            current = signal.getsignal(number)
            if (current in (signal.default_int_handler, signal.SIG_DFL)
                    or isinstance(getattr(current, "__self__", None), Interrupts)):
                self._previous[number] = signal.signal(number, self._handle)
        return self

    def _handle(self, signum, frame):
        self.seen = signum
        raise Interrupted(signum)

    def __exit__(self, *exc) -> None:
        """Put the previous handlers back."""
        for number, previous in self._previous.items():
            signal.signal(number, previous)
        self._previous = {}


def pending() -> int:
    """The signal that the :class:`Interrupts` now catching signals has seen (0: none,
    or no Interrupts is active): a failure reported after it, by an FMU whose Python the
    signal interrupted, is the signal's doing."""
    for number in Interrupts.SIGNALS:
        owner = getattr(signal.getsignal(number), "__self__", None)
        if isinstance(owner, Interrupts) and owner.seen:
            return owner.seen
    return 0


def catch_signals() -> Interrupts:
    """A context in which SIGINT, SIGTERM and SIGHUP raise :class:`Interrupted`, so
    every ``finally`` runs (temporary folders go, partial results are kept)."""
    return Interrupts()
