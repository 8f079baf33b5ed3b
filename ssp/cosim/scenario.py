"""Scenarios: time-stamped changes of tunable parameters during a run (STYLE practice 8).

The file format is libcosim's JSON scenario format, so the same file runs in libcosim
(``CosimExecution.load_scenario`` with a scenario manager) and here::

    {
      "description": "floating fault in direction d from 50 s",
      "defaults": {"model": "actuator", "action": "override"},
      "events": [
        {"time": 0.0, "variable": "fault_amplitude_d", "value": 0.0},
        {"time": 50.0, "variable": "fault_amplitude_d", "value": 1e5}
      ],
      "end": 200.0
    }

Each event names a component (``model``), a variable, an ``action`` and a ``value``;
``model``, ``variable`` and ``action`` may come from ``defaults``. Times are seconds from
the start of the run (libcosim's convention; the run starts at 0 unless --start says
otherwise). Only what both masters do the same way is accepted:

- ``action`` must be ``override`` (libcosim's ``bias`` and ``reset`` act on the value
  libcosim caches, which for a parameter is its model-description start value, not the
  value the .ssv binds: they would mean something else in each master);
- the variable must be a *tunable* parameter of the component's FMU (a fixed parameter
  or an input the master drives from a connection cannot change during a run);
- the value is a JSON number (an integral one for an Integer variable) or a JSON
  boolean for a Boolean variable, never a string;
- a change takes effect at the first communication point t0 + k h at or after its time
  (exact decimal arithmetic, as the master counts its points), as in libcosim: with
  h = 0.06 s a change at 50 s is applied at 50.04 s (step 834), one at 51 s at 51 s;
  a time whose point is not before the stop time is refused;
- ``end`` (optional) must come after every event. libcosim reverts every changed
  variable when the scenario ends, and without ``end`` already one step after the last
  event; here too, if ``end`` falls inside the run, every changed variable returns at
  that communication point to the value it had before the scenario (the .ssv/--param
  value, else the FMU's start value). The shipped scenarios give ``end`` = 200 s.

A change at t_k is applied before the step that starts at t_k (libcosim's
``step_commencing``): the outputs recorded at t_k still belong to the step before it, and
the first step that runs with the new value is [t_k, t_k + h].

Every check runs before an FMU is instantiated; a bad entry ends with one line naming the
file, the event and what is wrong.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from ..description.interface import lookup
from ..description.plans import coerce
from ..errors import UserError
from .timeline import step_index, steps_before

ACTIONS = ("override",)
_EVENT_KEYS = ("time", "model", "variable", "action", "value")
_TOP_KEYS = ("description", "defaults", "events", "end")


@dataclass(frozen=True)
class Change:
    """One event of a scenario: at ``time`` (s from the start), set component.variable."""

    time: float
    component: str
    variable: str
    value: float | int | bool
    number: int  # 1-based position in the file, for messages


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario file: plain data, picklable (a sweep ships it to its workers)."""

    changes: tuple[Change, ...]
    end: float | None = None
    origin: str = "scenario"
    description: str = ""

    @property
    def name(self) -> str:
        return Path(self.origin).stem


# -- reading ----------------------------------------------------------------------------

def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _as_float(value) -> float:
    """float(value), with an integer too large for a double (JSON allows any) as inf."""
    try:
        return float(value)
    except OverflowError:
        return math.inf if value > 0 else -math.inf


def _time(value, where: str) -> float:
    if not _is_number(value):
        raise UserError(f"{where}: time {value!r} is not a number (seconds)")
    value = _as_float(value)
    if not math.isfinite(value) or value < 0:
        raise UserError(f"{where}: time {value!r} must be a finite number >= 0 "
                        f"(seconds from the start of the run)")
    return value


def parse_scenario(data, origin: str = "scenario") -> Scenario:
    """A :class:`Scenario` from the decoded JSON of a scenario file."""
    if not isinstance(data, dict):
        raise UserError(f"{origin}: a scenario is a JSON object with 'events', not "
                        f"{type(data).__name__}")
    for key in data:
        if key not in _TOP_KEYS:
            raise UserError(f"{origin}: unknown key {key!r} (a scenario has "
                            f"{', '.join(_TOP_KEYS)})")
    defaults = data.get("defaults", {})
    if not isinstance(defaults, dict):
        raise UserError(f"{origin}: 'defaults' must be an object")
    for key in defaults:
        if key not in ("model", "variable", "action"):
            raise UserError(f"{origin}: unknown key {key!r} in 'defaults' "
                            f"(model, variable, action)")
    events = data.get("events")
    if not isinstance(events, list):
        raise UserError(f"{origin}: 'events' must be a list of events")
    changes = [_change(event, number, defaults, origin)
               for number, event in enumerate(events, start=1)]
    end = data.get("end")
    if end is not None:
        end = _time(end, f"{origin}: 'end'")
        late = [c for c in changes if c.time >= end]
        if late:
            raise UserError(f"{origin}: 'end' = {end:g} s is not after event {late[0].number} "
                            f"(t = {late[0].time:g} s)")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise UserError(f"{origin}: 'description' must be a string")
    return Scenario(tuple(changes), end, origin, description)


def _change(event, number: int, defaults: dict, origin: str) -> Change:
    """Event ``number`` of a scenario file, checked; ``defaults`` fill in model,
    variable and action."""
    where = f"{origin}: event {number}"
    if not isinstance(event, dict):
        raise UserError(f"{where}: an event is an object with time, model, variable, "
                        f"action and value")
    for key in event:
        if key not in _EVENT_KEYS:
            raise UserError(f"{where}: unknown key {key!r} (an event has "
                            f"{', '.join(_EVENT_KEYS)})")
    if "time" not in event:
        raise UserError(f"{where}: no 'time'")
    time = _time(event["time"], where)
    fields = {}
    for key in ("model", "variable", "action"):
        value = event.get(key, defaults.get(key))
        if value is None:
            raise UserError(f"{where}: no '{key}' (give it in the event or in 'defaults')")
        if not isinstance(value, str) or not value:
            raise UserError(f"{where}: '{key}' must be a non-empty string, not {value!r}")
        fields[key] = value
    where = f"{where} (t = {time:g} s, {fields['model']}.{fields['variable']})"
    if fields["action"] not in ACTIONS:
        raise UserError(f"{where}: action {fields['action']!r} is not supported "
                        f"(only 'override')")
    if "value" not in event:
        raise UserError(f"{where}: no 'value'")
    value = event["value"]
    if not (_is_number(value) or isinstance(value, bool)):
        raise UserError(f"{where}: value {value!r} is not a number")
    if _is_number(value) and not math.isfinite(_as_float(value)):
        raise UserError(f"{where}: value {_as_float(value)!r} is not a finite number")
    return Change(time, fields["model"], fields["variable"], value, number)


def read_scenario(path: Path | str) -> Scenario:
    """Read and check the form of a scenario file (the FMUs are checked in :func:`schedule`)."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"scenario {path}: file not found")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise UserError(f"scenario {path}: unreadable: {error}") from None
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as error:
        raise UserError(f"scenario {path}: not valid JSON: {error.msg} at line "
                        f"{error.lineno} column {error.colno}") from None
    except ValueError as error:
        raise UserError(f"scenario {path}: {error}") from None
    return parse_scenario(data, str(path))


def _reject_constant(name):
    raise ValueError(f"{name} is not a finite number")


# -- scheduling against a system --------------------------------------------------------

def schedule(scenario: Scenario, interfaces: dict, plan: dict, t0: float, h: float,
             n_steps: int) -> dict[int, tuple]:
    """{step index k: ((component, Variable, value), ...)} to apply before step k.

    ``interfaces`` and ``plan`` are the master's (``read_interfaces`` and
    ``resolve_parameters`` of :mod:`ssp.description`): the plan gives the value a
    variable returns to at ``end``.
    """
    events: dict[int, list] = {}
    seen: dict[tuple[int, str, str], int] = {}
    changed: dict[tuple[str, str], object] = {}
    for c in scenario.changes:
        where = (f"{scenario.origin}: event {c.number} (t = {c.time:g} s, "
                 f"{c.component}.{c.variable})")
        fmu, var = lookup(interfaces, c.component, c.variable, where)
        if var.causality != "parameter" or var.variability != "tunable":
            kind = (f"a {var.variability} parameter" if var.causality == "parameter"
                    else f"an {var.causality}")
            raise UserError(f"{where}: '{c.variable}' is {kind} of {fmu.path.name}; only "
                            f"tunable parameters can change during a run")
        value = _checked_value(c.value, var, where)
        k = step_index(c.time, t0, h, n_steps, where)
        key = (k, c.component, c.variable)
        if key in seen:
            raise UserError(f"{where}: event {seen[key]} already sets this variable at "
                            f"this time")
        seen[key] = c.number
        events.setdefault(k, []).append((c.component, var, value))
        changed.setdefault((c.component, c.variable), var)
    if scenario.end is not None and changed:
        # the revert is due at the first point at or after 'end'; at the last point
        # (the end of the run) or later no step follows it
        if math.ceil(steps_before(scenario.end, h)) < n_steps:
            k = step_index(scenario.end, t0, h, n_steps, f"{scenario.origin}: 'end'")
            for (comp, _), var in changed.items():
                events.setdefault(k, []).append((comp, var, _value_before(plan, comp, var)))
    return {k: tuple(v) for k, v in sorted(events.items())}


def _checked_value(value, var, where: str):
    if var.kind == "Boolean":
        if not isinstance(value, bool):
            raise UserError(f"{where}: value {value!r} is not a boolean (true or false)")
        return value
    if isinstance(value, bool):
        raise UserError(f"{where}: value {value!r} is not a number ('{var.name}' is "
                        f"{var.kind})")
    if var.kind in ("Integer", "Enumeration") and float(value) != int(value):
        raise UserError(f"{where}: value {value!r} is not an integer")
    return coerce(value, var, where)


def _value_before(plan: dict, component: str, var):
    """The value ``var`` has before the scenario touches it: the last one the parameter
    plan sets (bindings, then --param), else the FMU's start value."""
    value = var.start
    for planned, v in plan.get(component, ()):
        if planned.name == var.name:
            value = v
    return coerce(value, var, f"start value of {component}.{var.name}")
