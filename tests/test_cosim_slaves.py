"""The one interface of ssp.cosim.slaves over fmpy's FMI 1.0, 2.0 and 3.0 slaves: which
fmpy call each method makes in each version, and how values come back.

A recording stand-in for fmpy's class (``make_slave``'s ``raw_class``) shows the calls;
the test FMUs' runs show the same through results elsewhere, but not the calls whose
failures ``Simulation.close`` swallows (freeing an instance) or the types only one
version has (FMI 2.0 enumerations, an FMI 3.0 request to end).
"""
from types import SimpleNamespace

import pytest

from ssp.cosim.slaves import make_slave


class Recorder:
    """fmpy's FMUxSlave as far as Slave uses it: every call is kept as (name, args)."""

    answers = {}  # call name -> what it returns

    def __init__(self, **kwargs):
        self.calls = [("__init__", kwargs)]
        self.component = "component"

    def __getattr__(self, name):
        def call(*args, **kwargs):
            self.calls.append((name, args or kwargs))
            return self.answers.get(name)
        return call


def slave(version, answers=None):
    fmu = SimpleNamespace(fmi_version=version, guid="{guid}", identifier="model")
    raw = type("Raw", (Recorder,), {"answers": answers or {}})
    return make_slave(fmu, "/unzipped", "comp", raw_class=raw)


@pytest.mark.parametrize("version, function", [
    ("1.0", "fmi1FreeSlaveInstance"), ("2.0", "fmi2FreeInstance"),
    ("3.0", "fmi3FreeInstance")])
def test_free_calls_the_versions_own_free_with_the_instance(version, function):
    s = slave(version)
    s.free()
    assert s.raw.calls[-1] == (function, ("component",))


def test_the_raw_slave_is_made_from_the_interface():
    s = slave("2.0")
    assert s.raw.calls == [("__init__", {"guid": "{guid}", "unzipDirectory": "/unzipped",
                                         "modelIdentifier": "model", "instanceName": "comp"})]


@pytest.mark.parametrize("version, answer, expected", [
    ("3.0", (False, True, False, 0.0), 0.6), ("3.0", (False, True, True, 0.55), 0.55),
    ("3.0", (False, False, False, 0.0), None), ("2.0", None, None), ("1.0", None, None)])
def test_do_step_reports_a_request_to_end_with_the_time_reached(version, answer, expected):
    # FMI 3.0: terminateSimulation (the time: the step's end, or lastSuccessfulTime after
    # an early return); None: the step went on
    s = slave(version, {"doStep": answer})
    assert s.do_step(0.5, 0.1) == expected
    assert s.raw.calls[-1] == ("doStep", (0.5, 0.1))


class Discarding(Recorder):
    """fmpy's slave whose doStep fails with fmi2Discard (fmpy's FMICallException text)."""

    def doStep(self, *args):  # noqa: N802 (fmpy's name)
        self.calls.append(("doStep", args))
        raise RuntimeError("fmi2DoStep failed with status 2 (discard).")


def discarding(version, answers):
    fmu = SimpleNamespace(fmi_version=version, guid="{guid}", identifier="model")
    raw = type("Raw", (Discarding,), {"answers": answers})
    return make_slave(fmu, "/unzipped", "comp", raw_class=raw)


def test_an_fmi2_discard_with_terminated_is_a_request_to_end():
    s = discarding("2.0", {"getBooleanStatus": True, "getRealStatus": 0.55})
    assert s.do_step(0.5, 0.1) == 0.55
    assert s.raw.calls[-2:] == [("getBooleanStatus", (3,)), ("getRealStatus", (2,))]


@pytest.mark.parametrize("version, answers", [
    ("2.0", {"getBooleanStatus": False}), ("1.0", {"getBooleanStatus": True})])
def test_any_other_discard_is_a_failure(version, answers):
    # FMI 1.0 has no fmiTerminated status kind: its discard is never asked about
    s = discarding(version, answers)
    with pytest.raises(RuntimeError, match="status 2"):
        s.do_step(0.5, 0.1)
    assert [c[0] for c in s.raw.calls[1:]] == (
        ["doStep", "getBooleanStatus"] if version == "2.0" else ["doStep"])


@pytest.mark.parametrize("version, getter, setter", [
    ("1.0", "getInteger", "setInteger"), ("2.0", "getInteger", "setInteger"),
    ("3.0", "getInt64", "setInt64")])
def test_an_enumeration_is_read_and_set_as_the_versions_integer(version, getter, setter):
    s = slave(version, {getter: [2, 3]})
    assert s.get("Enumeration", [7, 8]) == [2, 3]
    s.set("Enumeration", [7, 8], [1, 0])
    assert s.raw.calls[1:] == [(getter, ([7, 8],)), (setter, ([7, 8], [1, 0]))]


def test_strings_come_back_as_text_with_none_as_empty():
    s = slave("2.0", {"getString": [b"caf\xc3\xa9", None, "plain"]})
    assert s.get("String", [1, 2, 3]) == ["café", "", "plain"]


def test_an_fmi3_array_is_read_with_its_value_count():
    s = slave("3.0", {"getFloat64": [1.0, 2.0, 3.0]})
    assert s.get("Float64", [4], 3) == [1.0, 2.0, 3.0]
    assert s.raw.calls[-1] == ("getFloat64", ([4], 3))
