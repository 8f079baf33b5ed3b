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
the start of the run (libcosim's convention; the run starts at 0 unless
``Settings.start`` says otherwise). Only what both masters do the same way is accepted:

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
  a change whose point is not before the stop time lies after the run and is skipped
  (:func:`late_changes` lists them, so that a command can warn once: a shipped
  scenario then runs with a shorter stop time);
- ``end`` (optional) must come after every event. libcosim reverts every changed
  variable when the scenario ends, and without ``end`` already one step after the last
  event; here too, if ``end`` falls inside the run, every changed variable returns at
  that communication point to the value it had before the scenario (the .ssv/``Settings.params``
  value, else the FMU's start value). The shipped scenarios give ``end`` = 200 s.

A change at t_k is applied before the step that starts at t_k (libcosim's
``step_commencing``): the outputs recorded at t_k still belong to the step before it, and
the first step that runs with the new value is [t_k, t_k + h].

Every check runs before an FMU is instantiated; a bad entry ends with one line naming the
file, the event and what is wrong.
"""
from __future__ import annotations

import math
from pathlib import Path

from ..description.interface import lookup
from ..description.plans import coerce
from ..description.systems import split_name
from ..errors import UserError, one_line
from ..inputs import read_text
from ..records import record
from .timeline import decimal, step_index, steps_before

ACTIONS = ("override",)
MAX_JSON_DEPTH = 32  # arrays and objects inside each other; a scenario nests three deep
MAX_JSON_BYTES = 16 << 20  # size of a scenario file
_EVENT_KEYS = ("time", "model", "variable", "action", "value")
_TOP_KEYS = ("description", "defaults", "events", "end")
_DEFAULT_KEYS = ("model", "variable", "action")


@record(frozen=True)
class Change:
    """One event of a scenario: at ``time`` (s from the start), set component.variable."""

    time: float
    component: str
    variable: str
    value: float | int | bool
    number: int  # 1-based position in the file, for messages


@record(frozen=True)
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
    key = _unknown_key(data, _TOP_KEYS)
    if key is not None:
        raise UserError(f"{origin}: unknown key {key!r} (a scenario has {', '.join(_TOP_KEYS)})")
    defaults = data.get("defaults", {})
    if not isinstance(defaults, dict):
        raise UserError(f"{origin}: 'defaults' must be an object")
    key = _unknown_key(defaults, _DEFAULT_KEYS)
    if key is not None:
        raise UserError(f"{origin}: unknown key {key!r} in 'defaults' ({', '.join(_DEFAULT_KEYS)})")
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
    key = _unknown_key(event, _EVENT_KEYS)
    if key is not None:
        raise UserError(f"{where}: unknown key {key!r} (an event has {', '.join(_EVENT_KEYS)})")
    if "time" not in event:
        raise UserError(f"{where}: no 'time'")
    time = _time(event["time"], where)
    fields = {}
    for key in _DEFAULT_KEYS:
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


def _unknown_key(mapping: dict, allowed: tuple[str, ...]):
    """The first key of ``mapping`` that is not ``allowed``, or None."""
    return next((key for key in mapping if key not in allowed), None)


def read_scenario(path: Path | str) -> Scenario:
    """Read and check the form of a scenario file (the FMUs are checked in :func:`schedule`).

    Limits: MAX_JSON_BYTES of text, MAX_JSON_DEPTH levels of nesting, and every number
    must fit a double (1e400 is refused, not read as infinity)."""
    path = Path(path)
    if not path.exists():
        raise UserError(f"scenario {path}: file not found")
    text = read_text(path, "scenario", MAX_JSON_BYTES)
    _check_depth(text, f"scenario {path}")
    import json  # only a command with a scenario reads one

    try:
        data = json.loads(text, parse_constant=_reject_constant, parse_float=_float,
                          parse_int=_int)
    except json.JSONDecodeError as error:
        raise UserError(f"scenario {path}: not valid JSON: {error.msg} at line "
                        f"{error.lineno} column {error.colno}") from None
    except (ValueError, RecursionError) as error:
        raise UserError(f"scenario {path}: {one_line(error)}") from None
    return parse_scenario(data, str(path))


def _check_depth(text: str, where: str) -> None:
    """Refuse nesting deeper than MAX_JSON_DEPTH (brackets outside strings), before
    the decoder recurses into it."""
    depth = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            if depth > MAX_JSON_DEPTH:
                raise UserError(f"{where}: JSON nests deeper than {MAX_JSON_DEPTH} levels "
                                f"(the limit for scenario files)")
        elif ch in "]}":
            depth -= 1


def _float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"the number {text} is too large for a double")
    return value


def _int(text: str) -> int:
    value = int(text)
    if abs(value) > 1.7976931348623157e308:
        # more than 308 digits: the first 40 say which number it is
        raise ValueError(f"the number {text[:40]}... is too large for a double")
    return value


def _reject_constant(name):
    raise ValueError(f"{name} is not a finite number")


# -- scheduling against a system --------------------------------------------------------

def schedule(scenario: Scenario, interfaces: dict, plan: dict, h: float,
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
        component, variable = _split(c, interfaces)
        fmu, var = lookup(interfaces, component, variable, where)
        if var.causality != "parameter" or var.variability != "tunable":
            kind = (f"a {var.variability} parameter" if var.causality == "parameter"
                    else f"an {var.causality}")
            raise UserError(f"{where}: '{c.variable}' is {kind} of {fmu.path.name}; only "
                            f"tunable parameters can change during a run")
        value = _checked_value(c.value, var, where)
        if _after_run(c.time, h, n_steps):
            continue  # checked like the others, but the run is over before it applies
        k = step_index(c.time, h, n_steps, where)
        key = (k, component, variable)
        if key in seen:
            raise UserError(f"{where}: event {seen[key]} already sets this variable at "
                            f"this time")
        seen[key] = c.number
        events.setdefault(k, []).append((component, var, value))
        changed.setdefault((component, variable), var)
    if scenario.end is not None and changed:
        # the revert is due at the first point at or after 'end'; at the last point
        # (the end of the run) or later no step follows it
        if math.ceil(steps_before(scenario.end, h)) < n_steps:
            k = step_index(scenario.end, h, n_steps, f"{scenario.origin}: 'end'")
            for (comp, _), var in changed.items():
                events.setdefault(k, []).append((comp, var, _value_before(plan, comp, var)))
    return {k: tuple(v) for k, v in sorted(events.items())}


def _split(change: Change, interfaces: dict) -> tuple[str, str]:
    """(component, variable) of ``change``: its model when that is a component, else
    its model.variable split after the longest component name it starts with (a model
    ``sub`` with the variable ``comp.k`` is the component ``sub.comp``)."""
    if change.component in interfaces:
        return change.component, change.variable
    owner, name = split_name(f"{change.component}.{change.variable}", interfaces, "")
    return (owner, name) if owner else (change.component, change.variable)


def _after_run(time: float, h: float, n_steps: int) -> bool:
    """True when the first communication point at or after ``time`` is not before the
    stop: the change would apply after the last step."""
    return math.ceil(steps_before(time, h)) >= n_steps


def late_changes(scenario: Scenario, h: float, n_steps: int) -> list[Change]:
    """The changes of ``scenario`` that :func:`schedule` skips: they lie after the last
    step of a run of ``n_steps`` steps of ``h``."""
    return [c for c in scenario.changes if _after_run(c.time, h, n_steps)]


def late_warning(scenario: Scenario, h: float, n_steps: int) -> str | None:
    """One line about the skipped changes, or None when every change lies in the run."""
    late = late_changes(scenario, h, n_steps)
    if not late:
        return None
    times = ", ".join(f"{t:g}" for t in dict.fromkeys(c.time for c in late))
    last = float(decimal(h) * (n_steps - 1))
    events, lie = ("event", "lies") if len(late) == 1 else ("events", "lie")
    return (f"{scenario.origin}: {len(late)} {events} at t = {times} s {lie} after the last "
            f"step of the run (it starts at {last:g} s); skipped")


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
    plan sets (bindings, then ``Settings.params``), else the FMU's start value."""
    value = var.start
    for planned, v in plan.get(component, ()):
        if planned.name == var.name:
            value = v
    return coerce(value, var, f"start value of {component}.{var.name}")
