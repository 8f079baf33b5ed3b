"""What the master reads of an FMU and makes of the connections, on model descriptions
written here (FMI 1.0, 2.0 and 3.0; no FMU is built or run): the interface with its
units, enumerations and arrays, connection endpoints and links with their functions,
the transformation functions, the type families and the parameter plans, each error
with its exact one-line message."""
import pickle
import zipfile
from dataclasses import replace
from pathlib import Path

import pytest

from ssp.description import interface
from ssp.description.interface import Endpoint, Link, Variable, connection_links, endpoint, \
    read_interface, read_interfaces
from ssp.description.model import Component, Connection, Connector, LinearTransformation, \
    MappingTransformation, Parameter, ParameterSet, System, Unit
from ssp.description.plans import Override, resolve_parameters
from ssp.description.transforms import UnmappedValueError, function
from ssp.description.types import (BINARY, BOOLEAN, ENUMERATION, FLOAT, INTEGER, STRING,
                                   family)
from ssp.errors import UserError

SPEED = (0, 1, -1, 0, 0, 0, 0, 0)  # m s^-1

FMI2 = '''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="probe" guid="{probe-2}">
  <CoSimulation modelIdentifier="probe2"/>
  <UnitDefinitions>
    <Unit name="km/h"><BaseUnit m="1" s="-1" factor="0.2777777777777778"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="degC"><BaseUnit K="1" offset="273.15"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Speed"><Real unit="km/h"/></SimpleType>
    <SimpleType name="Mode"><Enumeration><Item name="off" value="10"/>
      <Item name="slow" value="20"/></Enumeration></SimpleType>
    <SimpleType name="Gear"><Enumeration><Item name="park" value="0"/>
      <Item name="drive" value="1"/></Enumeration></SimpleType>
    <SimpleType name="Count"><Integer unit="km/h"/></SimpleType>
    <SimpleType name="Tally"><Integer unit="m/s"/></SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="speed" valueReference="1" causality="output">
      <Real declaredType="Speed"/></ScalarVariable>
    <ScalarVariable name="v" valueReference="2" causality="input">
      <Real declaredType="Speed" unit="m/s" start="0"/></ScalarVariable>
    <ScalarVariable name="raw" valueReference="3" causality="input">
      <Real unit="m/s" start="0"/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="4" causality="output" variability="discrete">
      <Enumeration declaredType="Mode"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="5" causality="parameter" variability="fixed">
      <Real start="2.5"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="6" causality="input" variability="discrete">
      <Integer start="3"/></ScalarVariable>
    <ScalarVariable name="mode_in" valueReference="7" causality="input" variability="discrete">
      <Enumeration declaredType="Mode" start="10"/></ScalarVariable>
    <ScalarVariable name="gear" valueReference="8" causality="output" variability="discrete">
      <Enumeration declaredType="Gear"/></ScalarVariable>
    <ScalarVariable name="gear_in" valueReference="9" causality="input" variability="discrete">
      <Enumeration declaredType="Gear" start="0"/></ScalarVariable>
    <ScalarVariable name="count" valueReference="10" causality="output" variability="discrete">
      <Integer declaredType="Count"/></ScalarVariable>
    <ScalarVariable name="count_in" valueReference="11" causality="input"
      variability="discrete"><Integer declaredType="Tally" start="0"/></ScalarVariable>
    <ScalarVariable name="flag" valueReference="12" causality="output" variability="discrete">
      <Boolean/></ScalarVariable>
    <ScalarVariable name="flag_in" valueReference="13" causality="input" variability="discrete">
      <Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="14" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="u" valueReference="15" causality="input"><Real start="0"/>
      </ScalarVariable>
    <ScalarVariable name="temp" valueReference="16" causality="output"><Real unit="degX"/>
      </ScalarVariable>
    <ScalarVariable name="temp_in" valueReference="17" causality="input">
      <Real unit="degY" start="0"/></ScalarVariable>
    <ScalarVariable name="temp_same" valueReference="18" causality="input">
      <Real unit="degX" start="0"/></ScalarVariable>
    <ScalarVariable name="hot" valueReference="19" causality="input">
      <Real unit="degC" start="0"/></ScalarVariable>
    <ScalarVariable name="label" valueReference="20" causality="output" variability="discrete">
      <String/></ScalarVariable>
    <ScalarVariable name="u2" valueReference="21" causality="input"><Real start="0"/>
      </ScalarVariable>
  </ModelVariables>
</fmiModelDescription>
'''  # no ModelStructure: fmpy reads it without validation only, as the master does

FMI3 = '''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="probe3" instantiationToken="{probe-3}">
  <CoSimulation modelIdentifier="probe3"/>
  <ModelVariables>
    <Float64 name="m" valueReference="1" causality="output">
      <Dimension start="2"/><Dimension start="3"/></Float64>
    <Float64 name="m_in" valueReference="2" causality="input" start="0 0 0 0 0 0">
      <Dimension start="2"/><Dimension start="3"/></Float64>
    <Float64 name="w" valueReference="3" causality="input" start="0 0 0">
      <Dimension start="3"/></Float64>
    <Float64 name="x" valueReference="4" causality="output"/>
    <Float64 name="x_in" valueReference="5" causality="input" start="0"/>
    <Float64 name="pair" valueReference="6" causality="input" start="0 0">
      <Dimension start="2"/></Float64>
    <Float64 name="row" valueReference="7" causality="output">
      <Dimension start="1"/><Dimension start="2"/></Float64>
    <Int32 name="c" valueReference="8" causality="output"/>
    <Binary name="blob" valueReference="9" causality="output"/>
    <Binary name="blob_in" valueReference="10" causality="input"/>
    <Float64 name="gain" valueReference="11" causality="parameter" variability="tunable"
      start="1"/>
  </ModelVariables>
</fmiModelDescription>
'''

FMI1 = '''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="1.0" modelName="probe1" modelIdentifier="probe1"
  guid="{probe-1}" numberOfContinuousStates="0" numberOfEventIndicators="0">
  <ModelVariables>
    <ScalarVariable name="u" valueReference="1" causality="input"><Real start="0"/>
      </ScalarVariable>
    <ScalarVariable name="g" valueReference="2" variability="parameter"><Real start="2"/>
      </ScalarVariable>
  </ModelVariables>
  <Implementation><CoSimulation_StandAlone><Capabilities/></CoSimulation_StandAlone>
  </Implementation>
</fmiModelDescription>
'''

MODEL_EXCHANGE = FMI2.replace('<CoSimulation modelIdentifier="probe2"/>',
                              '<ModelExchange modelIdentifier="probe2"/>')


def write_fmu(path, model_description):
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("modelDescription.xml", model_description)
    return path


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("probes")
    texts = {"p2": FMI2, "p3": FMI3, "p1": FMI1, "me": MODEL_EXCHANGE,
             "p31": FMI3.replace('fmiVersion="3.0"', 'fmiVersion="3.1"'),
             "v4": FMI2.replace('fmiVersion="2.0"', 'fmiVersion="4.0"')}
    return {key: write_fmu(folder / f"{key}.fmu", text) for key, text in texts.items()}


@pytest.fixture(scope="module")
def probes(fmus):
    """The interfaces of the FMI 2.0 and 3.0 probes, read once."""
    return {key: read_interface(Component(key, fmus[key], f"resources/{key}.fmu"))
            for key in ("p2", "p3")}


def component(name, fmus, key="p2", connectors=(), bindings=()):
    return Component(name, fmus[key], f"resources/{key}.fmu", tuple(connectors),
                     tuple(bindings))


def conn(text, transformation=None, suppress=False):
    """A connection from its text 'a.x -> b.y'."""
    start, end = text.split(" -> ")
    (a, x), (b, y) = start.split(".", 1), end.split(".", 1)
    return Connection(a, x, b, y, transformation, suppress)


def links_of(probes, connections, keys=("p2", "p2"), connectors=((), ()), origin="s.ssd",
             units=None, enumerations=None):
    """connection_links of the components a and b (FMUs ``keys``) and ``connections``."""
    comps = tuple(Component(name, probes[key].path, f"resources/{key}.fmu", tuple(declared))
                  for name, key, declared in zip("ab", keys, connectors))
    system = System("s", comps, tuple(conn(c) if isinstance(c, str) else c
                                      for c in connections), origin=origin,
                    units=units or {}, enumerations=enumerations or {})
    return connection_links(system, {"a": probes[keys[0]], "b": probes[keys[1]]})


def links_error(probes, connections, **kwargs):
    with pytest.raises(UserError) as info:
        links_of(probes, connections, **kwargs)
    return str(info.value)


# -- the interface read from a model description -------------------------------------------

def test_an_fmi2_interface_has_its_variables_units_and_enumerations(fmus):
    system = System("s", (component("a", fmus), component("b", fmus, "p3")), ())
    interfaces = read_interfaces(system)
    assert list(interfaces) == ["a", "b"]
    fmu = interfaces["a"]
    assert (fmu.path, fmu.identifier, fmu.guid, fmu.fmi_version) == (
        fmus["p2"], "probe2", "{probe-2}", "2.0")
    assert fmu.description.modelName == "probe"  # fmpy's own ModelDescription
    assert fmu.units == {"km/h": Unit("km/h", SPEED, 0.2777777777777778),
                         "m/s": Unit("m/s", SPEED),
                         "degC": Unit("degC", (0, 0, 0, 0, 1, 0, 0, 0), 1.0, 273.15)}
    assert list(fmu.variables)[:6] == ["speed", "v", "raw", "mode", "k", "n"]
    found = fmu.variables
    assert found["speed"] == Variable("speed", 1, "Real", "output", "continuous", None, "km/h")
    # a variable's own unit wins over its declared type's
    assert found["v"] == Variable("v", 2, "Real", "input", "continuous", "0", "m/s")
    assert found["raw"] == Variable("raw", 3, "Real", "input", "continuous", "0", "m/s")
    assert found["k"] == Variable("k", 5, "Real", "parameter", "fixed", "2.5")
    assert found["n"] == Variable("n", 6, "Integer", "input", "discrete", "3")
    assert found["mode"] == Variable("mode", 4, "Enumeration", "output", "discrete", None)
    assert found["mode"].items == {"off": 10, "slow": 20}
    assert found["gear_in"].items == {"park": 0, "drive": 1}
    assert found["speed"].items is None and found["k"].items is None  # not enumerations
    assert [v.name for v in fmu.outputs()] == ["speed", "mode", "gear", "count", "flag", "y",
                                               "temp", "label"]


def test_an_fmi3_interface_has_its_arrays(fmus):
    fmu = read_interface(component("a", fmus, "p3"))
    assert (fmu.identifier, fmu.guid, fmu.fmi_version, fmu.units) == (
        "probe3", "{probe-3}", "3.0", {})
    assert fmu.variables["m"] == Variable("m", 1, "Float64", "output", "continuous", None,
                                          shape=(2, 3))
    assert fmu.variables["w"] == Variable("w", 3, "Float64", "input", "continuous", "0 0 0",
                                          shape=(3,))
    assert fmu.variables["m"].size == 6 and fmu.variables["x"].shape == ()
    assert fmu.variables["gain"].causality == "parameter"


def test_a_later_fmi3_version_reads_as_fmi3(fmus):
    assert read_interface(component("a", fmus, "p31")).fmi_version == "3.0"


def test_an_fmi1_input_stays_an_input_and_a_parameter_becomes_one(fmus):
    fmu = read_interface(component("a", fmus, "p1"))
    assert fmu.fmi_version == "1.0" and fmu.identifier == "probe1"
    assert fmu.variables["u"] == Variable("u", 1, "Real", "input", "continuous", "0")
    assert fmu.variables["g"] == Variable("g", 2, "Real", "parameter", "fixed", "2")


def test_an_fmi1_parameter_is_a_parameter_whatever_fmpy_reports(fmus, monkeypatch):
    """FMI 1.0 has no parameter causality: a reader that passes its attributes through
    (variability="parameter", causality "internal") still gives a fixed parameter."""
    read = interface.read_model_description

    def raw(path, validate):
        md = read(path, validate=validate)
        g = next(v for v in md.modelVariables if v.name == "g")
        g.causality, g.variability = "internal", "parameter"
        return md
    monkeypatch.setattr(interface, "read_model_description", raw)
    fmu = read_interface(component("a", fmus, "p1"))
    assert fmu.variables["g"] == Variable("g", 2, "Real", "parameter", "fixed", "2")
    assert fmu.variables["u"] == Variable("u", 1, "Real", "input", "continuous", "0")


def test_a_missing_fmu_is_named_with_its_source(tmp_path):
    path = tmp_path / "nothing.fmu"
    with pytest.raises(UserError) as info:
        read_interface(Component("plant", path, "resources/nothing.fmu"))
    assert str(info.value) == (f"component 'plant': FMU not found: {path} (source "
                               f"'resources/nothing.fmu')")
    assert (info.value.component, info.value.path, info.value.source) == (
        "plant", path, "resources/nothing.fmu")
    assert str(pickle.loads(pickle.dumps(info.value))) == str(info.value)


def test_a_name_too_long_for_the_system_is_not_found():
    path = Path("x" * 5000 + ".fmu")  # is_file raises ENAMETOOLONG
    with pytest.raises(UserError) as info:
        read_interface(Component("plant", path, "far.fmu"))
    assert str(info.value) == f"component 'plant': FMU not found: {path} (source 'far.fmu')"


def test_a_file_that_is_no_zip_archive_is_named(tmp_path):
    path = tmp_path / "text.fmu"
    path.write_text("not an archive")
    with pytest.raises(UserError) as info:
        read_interface(Component("plant", path, "text.fmu"))
    assert str(info.value) == f"component 'plant': {path} is not an FMU (not a zip archive)"


def test_an_unreadable_model_description_is_named_with_fmpys_words(tmp_path, fmus):
    empty = tmp_path / "empty.fmu"
    with zipfile.ZipFile(empty, "w") as archive:
        archive.writestr("other.txt", "")
    for path, words in [
            (empty, "\"There is no item named 'modelDescription.xml' in the archive\""),
            (fmus["v4"], "Unsupported FMI version: 4.0")]:
        with pytest.raises(UserError) as info:
            read_interface(Component("plant", path, "x.fmu"))
        assert str(info.value) == f"component 'plant': {path}: unreadable model description: " \
                                  f"{words}"


def test_an_error_without_words_is_named_by_its_type(fmus, monkeypatch):
    def failing(path, validate):
        raise RuntimeError()
    monkeypatch.setattr(interface, "read_model_description", failing)
    with pytest.raises(UserError) as info:
        read_interface(component("a", fmus))
    assert str(info.value) == (f"component 'a': {fmus['p2']}: unreadable model description: "
                               f"RuntimeError")


def test_an_fmi_version_beyond_3_is_refused_by_name(fmus, monkeypatch):
    """A reader that reads FMI 4.0 one day: the master still says what it needs."""
    read = interface.read_model_description

    def newer(path, validate):
        md = read(path, validate=validate)
        md.fmiVersion = "4.0"
        return md
    monkeypatch.setattr(interface, "read_model_description", newer)
    with pytest.raises(UserError) as info:
        read_interface(component("a", fmus))
    assert str(info.value) == (f"component 'a': {fmus['p2']} is FMI 4.0; FMI 1.0, 2.0 or 3.0 "
                               f"is required")


def test_an_fmu_offering_only_model_exchange_runs_as_model_exchange(fmus):
    fmu = read_interface(component("a", fmus, "me"))
    assert (fmu.implementation, fmu.model_exchange, fmu.identifier) == (
        "ModelExchange", True, "probe2")
    assert read_interface(component("a", fmus)).implementation == "CoSimulation"


def test_co_simulation_asked_of_a_model_exchange_fmu_is_refused(fmus):
    asked = replace(component("a", fmus, "me"), implementation="CoSimulation")
    with pytest.raises(UserError) as info:
        read_interface(asked)
    assert str(info.value) == (f"component 'a': {fmus['me']} does not support FMI 2.0 "
                               f"co-simulation (the component's implementation is "
                               f"'CoSimulation')")


def test_model_exchange_asked_of_a_co_simulation_fmu_is_refused(fmus):
    asked = replace(component("a", fmus), implementation="ModelExchange")
    with pytest.raises(UserError) as info:
        read_interface(asked)
    assert str(info.value) == (f"component 'a': {fmus['p2']} does not support FMI 2.0 "
                               f"model exchange (the component's implementation is "
                               f"'ModelExchange')")


# -- endpoints: a variable or an element of an array ---------------------------------------

@pytest.mark.parametrize("name, var, first, count", [
    ("m", "m", 0, 6), ("w", "w", 0, 3), ("x", "x", 0, 1),
    ("m[1,1]", "m", 0, 1), ("m[1,2]", "m", 1, 1), ("m[2,1]", "m", 3, 1),
    ("m[ 2 , 3 ]", "m", 5, 1), ("w[3]", "w", 2, 1)])
def test_an_endpoint_is_a_variable_or_one_element_row_major(probes, name, var, first, count):
    fmu = probes["p3"]
    assert endpoint(fmu, "a", name, "w") == Endpoint("a", fmu.variables[var], first, count)


@pytest.mark.parametrize("name, text", [
    ("m[3,1]", "'m[3,1]' is outside the array 'm' of shape [2, 3] (indices are 1-based)"),
    ("m[2,4]", "'m[2,4]' is outside the array 'm' of shape [2, 3] (indices are 1-based)"),
    ("m[0,1]", "'m[0,1]' is outside the array 'm' of shape [2, 3] (indices are 1-based)"),
    ("m[1]", "'m[1]' is outside the array 'm' of shape [2, 3] (indices are 1-based)"),
    ("w[1,1]", "'w[1,1]' is outside the array 'w' of shape [3] (indices are 1-based)"),
    ("x[1]", "component 'a': FMU p3.fmu has no variable 'x[1]'"),  # a scalar
    ("z[1]", "component 'a': FMU p3.fmu has no variable 'z[1]'"),
    ("z", "component 'a': FMU p3.fmu has no variable 'z'"),
])
def test_an_endpoint_that_is_not_there_is_named(probes, name, text):
    with pytest.raises(UserError) as info:
        endpoint(probes["p3"], "a", name, "connection a.z -> b.x_in")
    assert str(info.value) == f"connection a.z -> b.x_in: {text}"


# -- connections resolved into links -------------------------------------------------------

def test_links_resolve_each_end_and_convert_units_only_between_floats(probes):
    texts = ["a.speed -> b.v", "a.y -> b.u", "a.speed -> b.raw", "a.speed -> b.u2",
             "a.count -> b.count_in", "a.mode -> b.mode_in", "a.flag -> b.flag_in",
             "a.temp -> b.temp_same", "a.y -> b.hot"]
    # .ssd declarations of the FMUs' own types change nothing
    declared = ((Connector("speed", "output", "Real"), Connector("mode", "output",
                                                                 "Enumeration")),
                (Connector("u", "input", "Real"), Connector("v", "input")))
    links = links_of(probes, texts, connectors=declared)
    p2 = probes["p2"].variables
    assert [lk.connection for lk in links] == [conn(t) for t in texts]
    for lk, text in zip(links, texts):
        (a, x), (b, y) = (end.split(".") for end in text.split(" -> "))
        assert (lk.source, lk.target) == (Endpoint(a, p2[x], 0, 1), Endpoint(b, p2[y], 0, 1))
    assert links[0].function(36.0) == pytest.approx(10.0)  # km/h -> m/s
    assert links[2].function(36.0) == pytest.approx(10.0)
    # no unit on one side, the same name on both, or not floats (whatever the FMU's
    # types name): the value passes as it is
    assert [lk.function for lk in links[1:2] + links[3:]] == [None] * 7


def test_links_of_arrays_join_whole_arrays_and_single_elements(probes):
    texts = ["a.m -> b.m_in", "a.m[2,3] -> b.w[1]", "a.x -> b.w[3]", "a.m[1,1] -> b.x_in"]
    links = links_of(probes, texts, keys=("p3", "p3"))
    p3 = probes["p3"].variables
    assert links == [
        Link(conn(texts[0]), Endpoint("a", p3["m"], 0, 6), Endpoint("b", p3["m_in"], 0, 6)),
        Link(conn(texts[1]), Endpoint("a", p3["m"], 5, 1), Endpoint("b", p3["w"], 0, 1)),
        Link(conn(texts[2]), Endpoint("a", p3["x"], 0, 1), Endpoint("b", p3["w"], 2, 1)),
        Link(conn(texts[3]), Endpoint("a", p3["m"], 0, 1), Endpoint("b", p3["x_in"], 0, 1))]


@pytest.mark.parametrize("texts, text", [
    (["a.nosuch -> b.u"], "connection a.nosuch -> b.u: component 'a': FMU p2.fmu has no "
                          "variable 'nosuch'"),
    (["a.y -> b.nosuch"], "connection a.y -> b.nosuch: component 'b': FMU p2.fmu has no "
                          "variable 'nosuch'"),
    (["b.u -> a.u"], "component 'b': 'u' is an input of p2.fmu, the connection b.u -> a.u "
                     "needs an output"),
    (["a.y -> b.y"], "component 'b': 'y' is an output of p2.fmu, the connection a.y -> b.y "
                     "needs an input"),
    (["a.y -> b.n"], "connection a.y -> b.n: the output 'a.y' is Real, the input 'b.n' is "
                     "Integer: incompatible types"),
    (["a.y -> b.u", "a.speed -> b.u"], "input 'b.u' is connected more than once"),
    (["a.label -> b.u"], "connection a.label -> b.u: the output 'a.label' is String, the "
                         "input 'b.u' is Real: incompatible types"),
    (["a.mode -> b.gear_in"], "connection a.mode -> b.gear_in: the enumerations of the two "
                              "connectors differ; give an EnumerationMappingTransformation"),
])
def test_a_bad_connection_is_named(probes, texts, text):
    assert links_error(probes, texts) == text


@pytest.mark.parametrize("texts, text", [
    (["a.m -> b.w"], "connection a.m -> b.w: shapes differ ([2, 3] and [3]); connect arrays "
                     "of one shape, or elements"),
    (["a.x -> b.w"], "connection a.x -> b.w: shapes differ (scalar and [3]); connect arrays "
                     "of one shape, or elements"),
    (["a.row -> b.pair"], "connection a.row -> b.pair: shapes differ ([1, 2] and [2]); "
                          "connect arrays of one shape, or elements"),
    (["a.m -> b.m_in", "a.x -> b.m_in[2,1]"], "input 'b.m_in' is connected more than once"),
    (["a.blob -> b.x_in"], "connection a.blob -> b.x_in: the output 'a.blob' is Binary, the "
                           "input 'b.x_in' is Float64: incompatible types"),
    (["a.x -> b.blob_in"], "connection a.x -> b.blob_in: the output 'a.x' is Float64, the "
                           "input 'b.blob_in' is Binary: incompatible types"),
])
def test_a_bad_connection_of_fmi3_variables_is_named(probes, texts, text):
    assert links_error(probes, texts, keys=("p3", "p3")) == text


def test_binary_variables_connect_with_each_other(probes):
    (link,) = links_of(probes, ["a.blob -> b.blob_in"], keys=("p3", "p3"))
    assert (link.source.var.kind, link.target.var.kind) == ("Binary", "Binary")
    assert link.function is None or link.function(b"\x00\xff") == b"\x00\xff"


@pytest.mark.parametrize("origin, place", [("s.ssd", "s.ssd"), ("", "the .ssd")])
def test_a_connector_declared_with_another_type_is_named(probes, origin, place):
    # b declares its own 'y' as Real, and a its 'u' first: only a's 'y' itself counts
    declared = ((Connector("u", "input", "Real"), Connector("y", "output", "Integer")),
                (Connector("y", "output", "Real"), Connector("u", "input", "Real")))
    assert links_error(probes, ["a.y -> b.u"], connectors=declared, origin=origin) == (
        f"component 'a': connector 'y' is declared Integer in {place} but is Real in p2.fmu "
        f"(a.y -> b.u)")


UNITS = {"km/h": Unit("km/h", SPEED, 1 / 3.6), "m/s": Unit("m/s", SPEED)}


def test_units_declared_in_the_ssd_convert_connectors_the_fmu_gives_none(probes):
    declared = ((Connector("y", "output", "Real", "km/h"),),
                (Connector("u", "input", "Real", "m/s"),))
    [link] = links_of(probes, ["a.y -> b.u"], connectors=declared, units=UNITS)
    assert link.function(36.0) == pytest.approx(10.0)
    # and an .ssd unit wins over the FMU's own: m/s -> m/s on a.speed
    declared = ((Connector("speed", "output", "Real", "m/s"),),
                (Connector("v", "input", "Real", "m/s"),))
    [link] = links_of(probes, ["a.speed -> b.v"], connectors=declared, units=UNITS)
    assert link.function is None


def test_suppressed_unit_conversion_passes_the_value(probes):
    [link] = links_of(probes, [conn("a.speed -> b.v", suppress=True)])
    assert link.function is None


def test_a_transformation_applies_after_the_unit_conversion(probes):
    [link] = links_of(probes, [conn("a.speed -> b.v", LinearTransformation(2.0, 1.0))])
    assert link.function(36.0) == pytest.approx(21.0)  # 2 * (36 / 3.6) + 1


BOOL_FLIP = MappingTransformation("Boolean", ((True, False), (False, True)))
MODE_TO_GEAR = MappingTransformation("Enumeration", (("off", "drive"), ("slow", "park")))


def test_mappings_become_functions_of_the_values(probes):
    links = links_of(probes, [conn("a.flag -> b.flag_in", BOOL_FLIP),
                              conn("a.mode -> b.gear_in", MODE_TO_GEAR),
                              conn("a.gear -> b.mode_in", MappingTransformation(
                                  "Integer", ((0, 20), (1, 10))))])
    flip, by_name, by_value = (lk.function for lk in links)
    assert (flip(True), flip(False)) == (False, True)
    assert (by_name(10), by_name(20)) == (1, 0)  # off -> drive, slow -> park
    assert (by_value(0), by_value(1)) == (20, 10)


def test_an_enumeration_declared_in_the_ssd_names_the_items_of_a_mapping(probes):
    enumerations = {"Pace": {"stop": 10, "go": 20}, "Box": {"p": 0, "d": 1}}
    declared = ((Connector("mode", "output", "Enumeration", enumeration="Pace"),),
                (Connector("gear_in", "input", "Enumeration", enumeration="Box"),))
    mapping = MappingTransformation("Enumeration", (("stop", "d"), ("go", "p")))
    [link] = links_of(probes, [conn("a.mode -> b.gear_in", mapping)], connectors=declared,
                      enumerations=enumerations)
    assert (link.function(10), link.function(20)) == (1, 0)


@pytest.mark.parametrize("connection, text", [
    (conn("a.temp -> b.raw"), "unit 'degX' has no definition (neither in ssd:Units nor in "
                              "the FMU's UnitDefinitions); cannot convert 'degX' to 'm/s'"),
    (conn("a.speed -> b.temp_in"), "unit 'degY' has no definition (neither in ssd:Units nor "
                                   "in the FMU's UnitDefinitions); cannot convert 'km/h' to "
                                   "'degY'"),
    (conn("a.speed -> b.hot"), "unit 'km/h' (m s^-1) cannot be converted to 'degC' (K)"),
    (conn("a.y -> b.u", BOOL_FLIP),
     "BooleanMappingTransformation is not valid between float and float connectors"),
    (conn("a.mode -> b.gear_in", MappingTransformation("Integer", ((10, 1),))),
     "IntegerMappingTransformation has no entry for source value 20 ('slow')"),
    (conn("a.mode -> b.gear_in", MappingTransformation("Enumeration", (("off", "park"),))),
     "EnumerationMappingTransformation has no entry for source item 'slow'"),
    (conn("a.mode -> b.gear_in", MappingTransformation("Enumeration", (
        ("off", "park"), ("slow", "fifth")))),
     "EnumerationMappingTransformation target 'fifth' is not an item of the target "
     "enumeration (park, drive)"),
])
def test_a_connection_whose_function_cannot_be_made_is_named(probes, connection, text):
    assert links_error(probes, [connection]) == f"connection {connection}: {text}"


@pytest.mark.parametrize("end", ["a.y", "b.u"])
def test_an_ssd_unit_not_defined_is_named_with_its_connector(probes, end):
    comp, name = end.split(".")
    declared = tuple((Connector(name, "output" if comp == "a" else "input", "Real", "ft"),)
                     if c == comp else () for c in "ab")
    assert links_error(probes, ["a.y -> b.u"], connectors=declared, units=UNITS) == (
        f"connection a.y -> b.u: connector '{end}' (ssd:Units of s.ssd): unit 'ft' is not "
        f"defined (no unit definition of that name)")


# -- transformation functions --------------------------------------------------------------

def test_a_function_converts_units_first_then_transforms():
    assert function(None, None) is None
    assert function(None, (2.0, 1.0))(3.0) == 7.0
    assert function(LinearTransformation(3.0, 0.5), None)(2.0) == 6.5
    assert function(LinearTransformation(2.0, 1.0), (10.0, 0.5))(3.0) == 62.0  # 2 (30.5) + 1


def test_a_mapping_function_refuses_a_value_without_entry():
    mapped = function(MappingTransformation("Integer", ((1, 5), (2, 7))), None)
    assert (mapped(1), mapped(2)) == (5, 7)
    with pytest.raises(UnmappedValueError) as info:
        mapped(3)
    assert info.value.value == 3 and str(info.value) == "no mapping entry for source value 3"


def test_an_enumeration_mapping_maps_values_through_the_item_names():
    mapped = function(MappingTransformation("Enumeration", (("off", "drive"), ("slow", "park"))),
                      None, {"off": 10, "slow": 20}, {"park": 0, "drive": 1})
    assert (mapped(10), mapped(20)) == (1, 0)
    with pytest.raises(UnmappedValueError):
        mapped(0)  # a target value is no source value


@pytest.mark.parametrize("kind, fam", [
    ("Real", FLOAT), ("Float32", FLOAT), ("Float64", FLOAT), ("Integer", INTEGER),
    ("Int8", INTEGER), ("UInt64", INTEGER), ("Boolean", BOOLEAN), ("String", STRING),
    ("Enumeration", ENUMERATION), ("Binary", BINARY), ("Clock", None)])
def test_each_fmi_type_has_its_family(kind, fam):
    assert family(kind) == fam


# -- parameter plans -----------------------------------------------------------------------

SHARED = ParameterSet("shared", (Parameter("gain", "Real", 2.0), Parameter("k", "Real", 1.5)),
                      "shared.ssv")
OWN = ParameterSet("own", (Parameter("n", "Integer", 4),), "a.ssv")


def plan_of(fmus, probes, a_sets, b_sets, overrides=(), c_sets=None):
    comps = [component("a", fmus, "p2", bindings=a_sets),
             component("b", fmus, "p3", bindings=b_sets)]
    interfaces = {"a": probes["p2"], "b": probes["p3"]}
    if c_sets is not None:
        comps.append(component("c", fmus, "p2", bindings=c_sets))
        interfaces["c"] = probes["p2"]
    return resolve_parameters(System("s", tuple(comps), ()), interfaces, list(overrides))


def test_a_plan_holds_each_components_names_of_its_sets_then_the_overrides(fmus, probes):
    plan = plan_of(fmus, probes, (SHARED, OWN), (SHARED,),
                   [Override("b", "gain", "3"), Override("a", "k", "0.5", "case 2"),
                    Override.parse("a.n=-2")])
    p2, p3 = probes["p2"].variables, probes["p3"].variables
    assert plan == {"a": [(p2["k"], 1.5), (p2["n"], 4), (p2["k"], 0.5), (p2["n"], -2)],
                    "b": [(p3["gain"], 2.0), (p3["gain"], 3.0)]}
    assert [type(value) for _, value in plan["a"]] == [float, int, float, int]


def test_a_name_no_bound_component_has_is_named_with_those_components(fmus, probes):
    typo = ParameterSet("shared", SHARED.parameters + (Parameter("gian", "Real", 1.0),),
                        "shared.ssv")
    with pytest.raises(UserError) as info:
        plan_of(fmus, probes, (typo,), (typo,), c_sets=(OWN,))
    assert str(info.value) == "shared.ssv: parameter 'gian' is not a variable of 'a' or 'b'"


@pytest.mark.parametrize("a_sets, overrides, text", [
    ((ParameterSet("x", (Parameter("speed", "Real", 1.0),), "x.ssv"),), [],
     "x.ssv: parameter 'speed' (component 'a'): 'speed' is an output (continuous); only "
     "parameters and inputs can be set"),
    ((ParameterSet("x", (Parameter("n", "Real", 1.5),), "x.ssv"),), [],
     "x.ssv: parameter 'n' (component 'a'): 1.5 is not an integer"),
    ((), [Override("z", "k", "1")],
     "parameter override z.k=1: unknown component 'z' (components: a, b)"),
    ((), [Override("a", "kk", "1", "case 4")],
     "case 4: component 'a' (p2.fmu) has no variable 'kk'"),
    ((), [Override("a", "speed", "1")], "parameter override a.speed=1: 'speed' is an output "
                                        "(continuous); only parameters and inputs can be set"),
    ((), [Override("a", "n", "x", "case 3")], "case 3: 'x' is not an integer"),
])
def test_a_value_that_cannot_be_set_is_named_where_it_came_from(fmus, probes, a_sets,
                                                                 overrides, text):
    with pytest.raises(UserError) as info:
        plan_of(fmus, probes, a_sets, (), overrides)
    assert str(info.value) == text
