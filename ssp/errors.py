"""The exceptions of the engine and the one helper for one-line messages.

The engine speaks in its own terms: a message names files, components, variables,
values and the :class:`ssp.Settings` fields, never a command-line flag or a program.
Which exit status each kind of failure has is the command line's business
(``ssp.cli.exit_status``), not the exceptions'.
"""
from __future__ import annotations

import signal


def one_line(text: object) -> str:
    """``text`` with every run of white space (newlines too) folded to one space."""
    return " ".join(str(text).split())


class UserError(Exception):
    """A bad system, file, name or value: the message names it, on one line."""

    def __init__(self, message: object):
        super().__init__(one_line(message))


class _Names(dict):
    """A field name that a front end does not rename stands for itself."""

    def __missing__(self, key: str) -> str:
        return key


class SettingsError(UserError):
    """A :class:`ssp.Settings` field holds a value the engine cannot use.

    ``field`` is the field at fault, as ``Settings`` spells it (``"record"``).
    ``template`` is the message with each field it mentions written as a ``str.format``
    placeholder (``"{timeout} needs {isolate}"``), and ``values`` fill its other
    placeholders, so text from the user (a pattern with braces) is never read as one.
    ``str()`` names the fields as ``Settings`` does; :meth:`phrased` names them as a
    front end does (the command line: its flags)::

        SettingsError("record", "{record} {pattern!r} matches nothing", pattern="x*")
    """

    def __init__(self, field: str, template: str, **values: object):
        self.field = field
        self.template = template
        self.values = values
        super().__init__(self.phrased({}))

    def phrased(self, names: dict[str, str]) -> str:
        """The message with each field called by its name in ``names`` (others as is)."""
        return one_line(self.template.format_map(_Names(names, **self.values)))

    def __reduce__(self):
        return _settings_error, (self.field, self.template, self.values)


def _settings_error(field: str, template: str, values: dict) -> SettingsError:
    return SettingsError(field, template, **values)


class SimulationError(UserError):
    """An FMU failed during the run; results up to ``last_good_time`` were kept (None:
    before the first row)."""

    def __init__(self, message: object, component: str, time: float,
                 last_good_time: float | None):
        super().__init__(message)
        self.component = component
        self.time = time
        self.last_good_time = last_good_time

    def __reduce__(self):
        return type(self), (str(self), self.component, self.time, self.last_good_time)


class MissingExtraError(UserError):
    """An optional dependency (an extra of the package) is not installed."""


class InitializationError(SimulationError):
    """An FMU could not be instantiated, refused its parameters or failed in
    initialisation: bad input, found before the first step."""


class Interrupted(KeyboardInterrupt):
    """The run was stopped by a signal: SIGINT (Ctrl-C), SIGTERM or SIGHUP.

    ``message`` (optional) says what was kept, e.g. the rows written up to the time
    reached."""

    def __init__(self, signum: int, message: str | None = None):
        super().__init__(signum)
        self.signum = int(signum)
        self.message = message

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name

    def __str__(self) -> str:
        return self.message or f"interrupted by {self.name}"

    def __reduce__(self):
        return type(self), (self.signum, self.message)
