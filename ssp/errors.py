"""The one error type the command line turns into a one-line message."""
from __future__ import annotations

import signal


class UserError(Exception):
    """A bad system, file, name or value: the message names it, on one line.

    ``code`` is the process exit status the command line uses (2 for bad input,
    1 for a simulation that failed after it started).
    """

    def __init__(self, message: str, code: int = 2):
        super().__init__(" ".join(str(message).split()))
        self.code = code


class SimulationError(UserError):
    """An FMU failed; results up to ``last_good_time`` were kept (None: before the first
    row). ``code`` is 1 for a failure during the run, 2 for an FMU that refused its
    parameters or could not be initialised (bad input)."""

    def __init__(self, message: str, component: str, time: float, last_good_time: float | None,
                 code: int = 1):
        super().__init__(message, code=code)
        self.component = component
        self.time = time
        self.last_good_time = last_good_time


class Interrupted(KeyboardInterrupt):
    """The run was stopped by a signal: SIGINT (Ctrl-C), SIGTERM or SIGHUP. The exit
    status is 128 + the signal number, as a shell reports a process the signal ended."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = int(signum)

    @property
    def code(self) -> int:
        return 128 + self.signum

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name
