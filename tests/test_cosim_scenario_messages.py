"""Scenario files: the exact message of every bad form, huge JSON integers, the origin
and defaults of a scenario, and an 'end' between the last step's start and the run's end."""
import json
import re
from pathlib import Path

import pytest

from ssp.cosim.scenario import (MAX_JSON_DEPTH, late_warning, parse_scenario, read_scenario,
                                schedule)
from ssp.description.interface import FmuInterface, Variable
from ssp.errors import UserError

EV = {"time": 1, "model": "g", "variable": "k", "action": "override", "value": 1}


def ev(**changes):
    event = {**EV, **changes}
    return {k: v for k, v in event.items() if v is not None}


@pytest.mark.parametrize("data, message", [
    ([1], "a scenario is a JSON object with 'events', not list"),
    ({"events": [], "foo": 1}, "unknown key 'foo' (a scenario has description, defaults, "
                               "events, end)"),
    ({"events": [], "defaults": []}, "'defaults' must be an object"),
    ({"events": [], "defaults": {"value": 1}},
     "unknown key 'value' in 'defaults' (model, variable, action)"),
    ({"events": [], "defaults": {"time": 1}},
     "unknown key 'time' in 'defaults' (model, variable, action)"),
    ({"events": {}}, "'events' must be a list of events"),
    ({"events": [ev(time=2.0)], "end": 2.0}, "'end' = 2 s is not after event 1 (t = 2 s)"),
    ({"events": [], "end": "x"}, "'end': time 'x' is not a number (seconds)"),
    ({"events": [], "description": 5}, "'description' must be a string"),
    ({"events": [3]},
     "event 1: an event is an object with time, model, variable, action and value"),
    ({"events": [ev(when=2)]},
     "event 1: unknown key 'when' (an event has time, model, variable, action, value)"),
    ({"events": [ev(time=None)]}, "event 1: no 'time'"),
    ({"events": [ev(model=None)]},
     "event 1: no 'model' (give it in the event or in 'defaults')"),
    ({"events": [ev(model="")]}, "event 1: 'model' must be a non-empty string, not ''"),
    ({"events": [ev(variable=3)]}, "event 1: 'variable' must be a non-empty string, not 3"),
    ({"events": [ev(action="bias")]},
     "event 1 (t = 1 s, g.k): action 'bias' is not supported (only 'override')"),
    ({"events": [ev(value=None)]}, "event 1 (t = 1 s, g.k): no 'value'"),
    ({"events": [ev(value="1")]}, "event 1 (t = 1 s, g.k): value '1' is not a number"),
    ({"events": [ev(value=float("inf"))]},
     "event 1 (t = 1 s, g.k): value inf is not a finite number"),
    ({"events": [ev(value=10**400)]},
     "event 1 (t = 1 s, g.k): value inf is not a finite number"),
    ({"events": [ev(value=-10**400)]},
     "event 1 (t = 1 s, g.k): value -inf is not a finite number"),
    ({"events": [ev(time=-1)]}, "event 1: time -1.0 must be a finite number >= 0 (seconds "
                                "from the start of the run)"),
    ({"events": [ev(time=10**400)]}, "event 1: time inf must be a finite number >= 0 "
                                     "(seconds from the start of the run)"),
])
def test_every_bad_form_is_named(data, message):
    with pytest.raises(UserError) as error:
        parse_scenario(data, "s.json")
    assert str(error.value) == f"s.json: {message}"


def test_a_scenario_keeps_its_origin_and_description():
    s = parse_scenario({"events": [ev()]})
    assert s.origin == "scenario" and s.description == ""
    with pytest.raises(UserError, match=r"^scenario: 'events'"):
        parse_scenario({})
    s = parse_scenario({"events": [], "description": "d"}, "x.json")
    assert s.origin == "x.json" and s.description == "d"


def test_read_scenario_names_the_file(tmp_path):
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"events": [ev()], "description": "Δ t"}), encoding="utf-8")
    s = read_scenario(path)
    assert s.origin == str(path) and s.description == "Δ t"
    with pytest.raises(UserError, match=rf"^{path}: 'events' must be a list of events$"):
        path.write_text("{}")
        read_scenario(path)
    path.write_bytes(b'{"events": [], "description": "\xff"}')
    with pytest.raises(UserError) as error:
        read_scenario(path)
    assert str(error.value) == (f"{path}: scenario is not UTF-8 text (byte 0xff at offset "
                                f"31, line 1)")


def _interfaces():
    act = {"eta": Variable("eta", 1, "Real", "parameter", "tunable", "0.5"),
           "mode": Variable("mode", 2, "Enumeration", "parameter", "tunable", "1"),
           "bad": Variable("bad", 3, "Real", "parameter", "tunable", "x")}
    return {"a": FmuInterface(Path("a.fmu"), "a", "g", act, None)}


def _schedule(events, end=None, n_steps=10, h=0.1):
    data = {"defaults": {"model": "a", "action": "override"}, "events": events}
    if end is not None:
        data["end"] = end
    return schedule(parse_scenario(data, "s.json"), _interfaces(), {}, h, n_steps)


@pytest.mark.parametrize("end, reverts_at", [(0.85, 9), (0.9, 9), (0.95, None), (1.0, None),
                                             (1.5, None)])
def test_an_end_with_no_step_after_its_point_reverts_nothing(end, reverts_at):
    """10 steps of 0.1 s: 'end' at 0.95 s reverts at t = 1.0 s, the end of the run, after
    which no step runs: like an end after the run, nothing to do (and no error)."""
    events = _schedule([{"time": 0.5, "variable": "eta", "value": 0.2}], end=end)
    assert list(events) == [5] + ([reverts_at] if reverts_at else [])
    if reverts_at:
        assert [(c, v.name, x) for c, v, x in events[reverts_at]] == [("a", "eta", 0.5)]


def test_an_enumeration_takes_integers_only():
    events = _schedule([{"time": 0.5, "variable": "mode", "value": 2.0}])
    assert [(v.name, x) for _, v, x in events[5]] == [("mode", 2)]
    with pytest.raises(UserError) as error:
        _schedule([{"time": 0.5, "variable": "mode", "value": 2.5}])
    assert str(error.value) == ("s.json: event 1 (t = 0.5 s, a.mode): value 2.5 is not an "
                                "integer")


def test_errors_of_values_and_times_name_the_event():
    # an event whose point is not before the stop is skipped (with one warning line of
    # late_warning), not an error
    assert _schedule([{"time": 1.0, "variable": "eta", "value": 0.2}]) == {}
    data = {"defaults": {"model": "a", "action": "override"},
            "events": [{"time": 1.0, "variable": "eta", "value": 0.2}]}
    assert late_warning(parse_scenario(data, "s.json"), 0.1, 10) == (
        "s.json: 1 event at t = 1 s lies after the last step of the run (it starts at "
        "0.9 s); skipped")
    with pytest.raises(UserError) as error:
        _schedule([{"time": 0.5, "variable": "bad", "value": 0.2}], end=0.7)
    assert str(error.value) == "start value of a.bad: 'x' is not a number"


def test_defaults_may_name_the_variable_too():
    s = parse_scenario({"defaults": {"model": "g", "variable": "k", "action": "override"},
                        "events": [{"time": 1, "value": 2}]}, "s.json")
    assert [(c.component, c.variable, c.value) for c in s.changes] == [("g", "k", 2)]


def _depth_error(tmp_path, text):
    path = tmp_path / "s.json"
    path.write_text(text)
    with pytest.raises(UserError) as info:
        read_scenario(path)
    return "nests deeper than 32 levels" in str(info.value)


def test_the_nesting_limit_is_exact_and_counts_brackets_outside_strings_only(tmp_path):
    assert MAX_JSON_DEPTH == 32
    assert not _depth_error(tmp_path, "[" * 32 + "]" * 32)  # refused later: not an object
    assert _depth_error(tmp_path, "[" * 33 + "]" * 33)
    assert not _depth_error(tmp_path, "[" + "[[]]," * 100 + "[]]")  # closing counts down
    assert _depth_error(tmp_path, "[[[]" + "[" * 31 + "]" * 31 + "]]")  # by one: 2 + 31
    # brackets in strings do not count, an escaped quote does not end the string, and
    # an escaped backslash does not escape the quote after it
    assert not _depth_error(tmp_path, '{"description": "' + "[" * 40 + '\\"' + "{" * 40
                            + '", "events": 1}')
    assert _depth_error(tmp_path, '{"description": "\\\\", "events": ' + "[" * 32
                        + "]" * 32 + "}")
    with pytest.raises(UserError, match=r"s\.json: JSON nests deeper than 32 levels \(the "
                                        r"limit for scenario files\)$"):
        read_scenario(tmp_path / "s.json")


def test_the_size_limit_is_exact(tmp_path, monkeypatch):
    import ssp.cosim.scenario as scenario
    text = '{"events": []}'
    path = tmp_path / "s.json"
    path.write_text(text)
    monkeypatch.setattr(scenario, "MAX_JSON_BYTES", len(text))
    assert read_scenario(path).changes == ()
    monkeypatch.setattr(scenario, "MAX_JSON_BYTES", len(text) - 1)
    with pytest.raises(UserError, match=rf"{path}: scenario of {len(text)} bytes is larger "
                                        rf"than the limit of {len(text) - 1} bytes$"):
        read_scenario(path)


def test_a_scenario_is_utf8_text(tmp_path):
    path = tmp_path / "s.json"
    path.write_bytes('{"description": "Seegang \u00fcber 3 m", "events": []}'.encode("utf-8"))
    assert read_scenario(path).description == "Seegang \u00fcber 3 m"
    path.write_bytes(b'{"description": "\xff", "events": []}')
    with pytest.raises(UserError, match=r"s\.json: scenario is not UTF-8 text \(byte 0xff"):
        read_scenario(path)


def test_the_largest_double_as_an_integer_is_a_number_and_one_more_is_not(tmp_path):
    import sys
    path = tmp_path / "s.json"
    biggest = int(sys.float_info.max)
    event = '{"time": 0, "model": "gain", "variable": "k", "action": "override", "value": %d}'
    path.write_text('{"events": [%s]}' % (event % biggest))
    assert read_scenario(path).changes[0].value == biggest
    path.write_text('{"events": [%s]}' % (event % (biggest + 1)))
    with pytest.raises(UserError, match=re.escape(str(biggest + 1)[:40])
                       + r"\.\.\. is too large for a double$"):
        read_scenario(path)
    path.write_text('{"events": [%s]}' % (event % 10 ** 400))
    with pytest.raises(UserError, match=r"the number 1000000000000000000000000000000000000000"
                                        r"\.\.\. is too large"):
        read_scenario(path)


def test_an_event_after_the_run_does_not_hide_the_events_after_it_in_the_file():
    events = _schedule([{"time": 5.0, "variable": "eta", "value": 0.1},   # after the run
                        {"time": 0.5, "variable": "eta", "value": 0.2}])
    assert list(events) == [5]
    assert [(c, v.name, x) for c, v, x in events[5]] == [("a", "eta", 0.2)]
