"""Scenario files: the form (libcosim's JSON format) and the schedule against FMU
interfaces, without running anything (model descriptions stood in by small tables)."""
import json
from pathlib import Path

import pytest

from ssp.errors import UserError
from ssp.description.interface import FmuInterface, Variable
from ssp.cosim.scenario import (late_changes, late_warning, parse_scenario, read_scenario,
                                schedule)
from ssp.cosim.timeline import step_index
from ssp.riser import shipped_scenarios


def _interfaces():
    act = {
        "effectiveness_d": Variable("effectiveness_d", 1, "Real", "parameter", "tunable", "0.5"),
        "stuck_d": Variable("stuck_d", 2, "Real", "parameter", "tunable", "0"),
        "command_d": Variable("command_d", 3, "Real", "input", "continuous", "0"),
        "force_d": Variable("force_d", 4, "Real", "output", "continuous", None),
        "mode": Variable("mode", 5, "Integer", "parameter", "tunable", "1"),
        "on": Variable("on", 6, "Boolean", "parameter", "tunable", "true"),
    }
    plant = {"EA": Variable("EA", 1, "Real", "parameter", "fixed", "3.92e8")}
    return {"actuator": FmuInterface(Path("actuator.fmu"), "a", "g", act, None),
            "plant": FmuInterface(Path("riser_plant.fmu"), "p", "g", plant, None)}


def _scenario(events, **top):
    data = {"defaults": {"model": "actuator", "action": "override"}, "events": events, **top}
    return parse_scenario(data, "s.json")


def _schedule(events, n_steps=100, h=0.06, plan=None, **top):
    return schedule(_scenario(events, **top), _interfaces(), plan or {}, h, n_steps)


def test_shipped_scenarios_read_and_follow_the_issue():
    found = shipped_scenarios()
    assert set(found) >= {"fault_d_50s", "effectiveness_drop_80s", "stuck_d_120s", "combined"}
    for path in found.values():
        scenario = read_scenario(path)
        assert scenario.end == 200.0 and scenario.description
        # each starts from a healthy actuator at t = 0
        assert {(c.variable, c.value) for c in scenario.changes if c.time == 0} == {
            (f"{v}_{j}", x) for v, x in (("effectiveness", 1.0), ("fault_amplitude", 0.0))
            for j in "def"}
    changes = {(c.time, c.variable, c.value) for c in read_scenario(found["combined"]).changes}
    assert {(50.0, "fault_amplitude_d", 1e5), (80.0, "effectiveness_e", 0.3),
            (120.0, "stuck_d", 1.0)} <= changes


def test_schedule_by_step_index_in_file_order():
    events = _schedule([{"time": 0.0, "variable": "effectiveness_d", "value": 1},
                        {"time": 3.0, "variable": "stuck_d", "value": 1.0},
                        {"time": 3.0, "variable": "effectiveness_d", "value": 0.3},
                        {"time": 0.6, "variable": "mode", "value": 2},
                        {"time": 0.6, "variable": "on", "value": False}])
    assert list(events) == [0, 10, 50]
    assert [(c, v.name, x) for c, v, x in events[50]] == [
        ("actuator", "stuck_d", 1.0), ("actuator", "effectiveness_d", 0.3)]
    assert events[0][0][2] == 1.0 and isinstance(events[0][0][2], float)
    assert [(v.name, x) for _, v, x in events[10]] == [("mode", 2), ("on", False)]


def test_first_communication_point_at_or_after_the_time():
    assert step_index(51.0, 0.06, 3334, "w") == 850            # exactly 51 s
    assert step_index(120.0, 0.06, 3334, "w") == 2000
    assert step_index(0.3, 0.1, 10, "w") == 3  # 0.3 / 0.1 = 2.9999999999999996 in floats
    assert step_index(50.0, 0.06, 3334, "w") == 834            # 50.04 s, not 49.98 s
    assert step_index(49.98, 0.06, 3334, "w") == 833


@pytest.mark.parametrize("time", [6.0, 9.0])
def test_changes_after_the_run_are_skipped_and_named_once(time):
    events = [{"time": 1.2, "variable": "stuck_d", "value": 1},
              {"time": time, "variable": "stuck_d", "value": 0},
              {"time": time, "variable": "effectiveness_d", "value": 0.3}]
    assert list(_schedule(events)) == [20]  # 100 steps of 0.06 s: the last starts at 5.94 s
    scenario = _scenario(events)
    assert [c.number for c in late_changes(scenario, 0.06, 100)] == [2, 3]
    assert late_warning(scenario, 0.06, 100) == (
        f"s.json: 2 events at t = {time:g} s lie after the last step of the run (it starts "
        f"at 5.94 s); skipped")
    assert late_warning(_scenario(events[:1]), 0.06, 100) is None
    assert list(_schedule(events[:1] + [{"time": 5.94, "variable": "stuck_d", "value": 0}])
                ) == [20, 99]


def test_a_change_after_the_run_is_still_checked():
    with pytest.raises(UserError, match="has no variable 'stuk_d'"):
        _schedule([{"time": 9.0, "variable": "stuk_d", "value": 1}])


@pytest.mark.parametrize("event, message", [
    ({"model": "pump"}, r"event 1 \(t = 1.2 s, pump.stuck_d\): unknown component 'pump' "
                        r"\(components: actuator, plant\)"),
    ({"variable": "stuk_d"}, r"component 'actuator' \(actuator.fmu\) has no variable 'stuk_d'"),
    ({"model": "plant", "variable": "EA"}, r"'EA' is a fixed parameter of riser_plant.fmu; "
                                           r"only tunable parameters can change"),
    ({"variable": "force_d"}, "'force_d' is an output of actuator.fmu"),
    ({"variable": "command_d"}, "'command_d' is an input of actuator.fmu"),
    ({"value": True}, r"value True is not a number \('stuck_d' is Real\)"),
    ({"variable": "mode", "value": 1.5}, "value 1.5 is not an integer"),
    ({"variable": "on", "value": 1}, r"value 1 is not a boolean \(true or false\)"),
])
def test_schedule_refuses_bad_entries(event, message):
    entry = {"time": 1.2, "variable": "stuck_d", "value": 1.0, **event}
    with pytest.raises(UserError, match=message):
        _schedule([entry])


@pytest.mark.parametrize("data, message", [
    ([], "a scenario is a JSON object"),
    ({"events": {}}, "'events' must be a list"),
    ({"events": [], "stop": 3}, "unknown key 'stop'"),
    ({"events": [{"time": 1, "model": "a", "variable": "v", "value": 1}]},
     r"event 1: no 'action' \(give it in the event or in 'defaults'\)"),
    ({"defaults": {"action": "override"}, "events": [{"time": 1, "variable": "v", "value": 1}]},
     "event 1: no 'model'"),
    ({"defaults": {"model": "a", "action": "override"},
      "events": [{"time": 1, "variable": "v", "vale": 1}]}, "event 1: unknown key 'vale'"),
    ({"defaults": {"model": "a", "action": "bias"},
      "events": [{"time": 1, "variable": "v", "value": 1}]},
     r"action 'bias' is not supported \(only 'override'\)"),
    ({"defaults": {"model": "a", "action": "override"},
      "events": [{"time": 1, "variable": "v", "value": "0.3"}]},
     r"event 1 \(t = 1 s, a.v\): value '0.3' is not a number"),
    ({"defaults": {"model": "a", "action": "override"},
      "events": [{"time": 1, "variable": "v", "value": None}]}, "value None is not a number"),
    ({"defaults": {"model": "a", "action": "override"},
      "events": [{"time": -1, "variable": "v", "value": 1}]}, "time -1.0 must be a finite"),
    ({"defaults": {"model": "a", "action": "override"},
      "events": [{"time": "50", "variable": "v", "value": 1}]}, "time '50' is not a number"),
    ({"defaults": {"model": "a", "action": "override"}, "end": 1,
      "events": [{"time": 1, "variable": "v", "value": 1}]}, "'end' = 1 s is not after event 1"),
])
def test_form_errors_name_file_and_event(data, message):
    with pytest.raises(UserError, match=message) as caught:
        parse_scenario(data, "s.json")
    assert str(caught.value).startswith("s.json: ") and "\n" not in str(caught.value)


def test_file_errors(tmp_path):
    with pytest.raises(UserError, match="file not found"):
        read_scenario(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"events": [\n  {"time": 1,}\n]}')
    with pytest.raises(UserError, match=r"bad.json: not valid JSON: .* at line 2 column"):
        read_scenario(bad)
    nan = tmp_path / "nan.json"
    nan.write_text(json.dumps({"events": [{"time": 1, "model": "a", "variable": "v",
                                           "action": "override", "value": float("nan")}]}))
    with pytest.raises(UserError, match="NaN is not a finite number"):
        read_scenario(nan)


def test_duplicate_change_at_one_time():
    with pytest.raises(UserError, match="event 2 .*: event 1 already sets this variable"):
        _schedule([{"time": 1.2, "variable": "stuck_d", "value": 1.0},
                   {"time": 1.2, "variable": "stuck_d", "value": 0.0}])


def test_end_inside_the_run_restores_the_values_before():
    plan = {"actuator": [(_interfaces()["actuator"].variables["effectiveness_d"], 0.8)]}
    events = _schedule([{"time": 0.6, "variable": "effectiveness_d", "value": 0.3},
                        {"time": 1.2, "variable": "stuck_d", "value": 1.0}],
                       plan=plan, end=3.0)
    assert [(v.name, x) for _, v, x in events[50]] == [("effectiveness_d", 0.8),
                                                       ("stuck_d", 0.0)]
    # an end at or after the stop time changes nothing; one between points is refused
    assert list(_schedule([{"time": 0.6, "variable": "stuck_d", "value": 1}], end=200.0)) == [10]
    # an end between two points restores at the next one
    assert list(_schedule([{"time": 0.6, "variable": "stuck_d", "value": 1}], end=2.99)) == [10, 50]
