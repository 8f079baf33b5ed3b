"""The elements of an .ssd as the reader gives them: connectors, connections and their
linear, boolean, integer and enumeration transformations, the DefaultExperiment,
annotations, ssc:Units and enumerations; the declarations and system parts it refuses,
each with its exact one-line message."""
import logging

import pytest

from ssp.description import ssd
from ssp.description.model import (Connection, Connector, DefaultExperiment,
                                   LinearTransformation, MappingTransformation, Unit)
from ssp.errors import UserError
from systems import default_experiment, loop_ssd_text

LOOP = loop_ssd_text()
FIRST = ('<ssd:Connection startElement="integrator" startConnector="y" endElement="gain" '
         'endConnector="u"/>')
SECOND = ('<ssd:Connection startElement="gain" startConnector="y" endElement="integrator" '
          'endConnector="u"/>')
EXPERIMENT = default_experiment(2.0, 0.1, 0.0)
GAIN_CONNECTORS = ('<ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>\n'
                   '          <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>'
                   '\n        </ssd:Connectors>\n        <ssd:ParameterBindings>')
OSP_NOTE = "is not supported (only osp:FixedStepAlgorithm on DefaultExperiment)"


@pytest.fixture
def notes(caplog, capsys):
    """The notes the reader logs (INFO on ssp.description.ssd), once it has printed
    nothing: what a note looks like on stderr is the front end's business."""
    caplog.set_level(logging.INFO, logger="ssp")

    def taken():
        assert capsys.readouterr().err == ""
        return [r.getMessage() for r in caplog.records
                if (r.name, r.levelno) == ("ssp.description.ssd", logging.INFO)]
    return taken


def _edit(old: str, new: str, text: str = LOOP) -> str:
    assert text.count(old) >= 1, old
    return text.replace(old, new, 1)


def _second(inner: str = "", attributes: str = "") -> str:
    """The loop with its connection gain.y -> integrator.u given ``inner`` XML."""
    return _edit(SECOND, '<ssd:Connection startElement="gain" startConnector="y" '
                 f'endElement="integrator" endConnector="u"{attributes}>{inner}'
                 '</ssd:Connection>')


def _with_experiment(element: str) -> str:
    return _edit(EXPERIMENT, element)


def _before_experiment(xml: str) -> str:
    """The loop with ``xml`` (ssd:Enumerations, ssd:Units) after its ssd:System."""
    return _edit("</ssd:System>", f"</ssd:System>{xml}")


def _read(tmp_path, text: str):
    path = tmp_path / "loop.ssd"
    path.write_text(text)
    return ssd.read_ssd(path)


def _error(tmp_path, text: str) -> tuple[str, str]:
    """The message of reading ``text`` as an .ssd, and the path of the file."""
    path = tmp_path / "loop.ssd"
    path.write_text(text)
    with pytest.raises(UserError) as info:
        ssd.read_ssd(path)
    return str(info.value), str(path)


def _annotation(prefix: str, kind: str = "org.example.tool") -> str:
    return f'<{prefix}:Annotations><ssc:Annotation type="{kind}"/></{prefix}:Annotations>'


# -- connectors -----------------------------------------------------------------------

def test_connectors_are_read_with_their_kind_type_unit_and_enumeration(tmp_path):
    connectors = (
        '<ssd:Connector name="u" kind="input"><ssc:Real unit="km/h"/></ssd:Connector>'
        '<ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>'
        '<ssd:Connector name="n" kind="parameter"><ssc:Integer/></ssd:Connector>'
        '<ssd:Connector name="on" kind="input"><ssc:Boolean/></ssd:Connector>'
        '<ssd:Connector name="label" kind="output"><ssc:String/></ssd:Connector>'
        '<ssd:Connector name="mode" kind="input"><ssc:Enumeration name="modes"/>'
        '</ssd:Connector>'
        '<ssd:Connector name="free" kind="output"/>'
        '<ssd:Connector name="placed" kind="output"><ssd:ConnectorGeometry x="0" y="1"/>'
        '</ssd:Connector>\n        </ssd:Connectors>\n        <ssd:ParameterBindings>')
    system = _read(tmp_path, _edit(GAIN_CONNECTORS, connectors))
    assert system.component("gain").connectors == (
        Connector("u", "input", "Real", "km/h", None),
        Connector("y", "output", "Real", None, None),
        Connector("n", "parameter", "Integer", None, None),
        Connector("on", "input", "Boolean", None, None),
        Connector("label", "output", "String", None, None),
        Connector("mode", "input", "Enumeration", None, "modes"),
        Connector("free", "output", None, None, None),
        Connector("placed", "output", None, None, None))


def test_a_connector_with_only_an_annotation_has_no_type(tmp_path, notes):
    text = _edit('<ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>\n'
                 '        </ssd:Connectors>\n        <ssd:ParameterBindings>',
                 f'<ssd:Connector name="y" kind="output">{_annotation("ssd")}</ssd:Connector>'
                 '</ssd:Connectors><ssd:ParameterBindings>')
    system = _read(tmp_path, text)
    assert system.component("gain").connectors[1] == Connector("y", "output", None, None,
                                                               None)
    assert notes() == [
        f"{tmp_path / 'loop.ssd'}: component 'gain': annotation of type "
        "'org.example.tool' on Connector 'y' is not known and is skipped"]


def test_a_binary_connector_is_read_with_its_type(tmp_path):
    # whether the FMU's variable is Binary too is checked with the FMU (interface.py)
    system = _read(tmp_path, _edit(
        '<ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>\n'
        '        </ssd:Connectors>\n        <ssd:ParameterBindings>',
        '<ssd:Connector name="y" kind="output"><ssc:Binary/></ssd:Connector>'
        '</ssd:Connectors><ssd:ParameterBindings>'))
    assert system.component("gain").connectors[1] == Connector("y", "output", "Binary", None,
                                                               None)


# -- connections and their transformations --------------------------------------------

def test_connections_are_read_in_file_order_with_their_ends(tmp_path):
    system = _read(tmp_path, LOOP)
    assert system.connections == (Connection("integrator", "y", "gain", "u", None, False),
                                  Connection("gain", "y", "integrator", "u", None, False))


@pytest.mark.parametrize("value, suppressed", [("true", True), ("1", True), ("false", False),
                                               ("0", False)])
def test_suppress_unit_conversion_is_read_as_xs_boolean(tmp_path, value, suppressed):
    system = _read(tmp_path, _second(attributes=f' suppressUnitConversion="{value}"'))
    assert system.connections[1] == Connection("gain", "y", "integrator", "u", None,
                                               suppressed)
    assert system.connections[0].suppress_unit_conversion is False


@pytest.mark.parametrize("value, suppressed", [(" true ", True), ("\t1\n", True),
                                               (" false ", False)])
def test_suppress_unit_conversion_is_read_with_white_space_as_the_schema_does(
        tmp_path, value, suppressed):
    """xs:boolean collapses white space: the schema accepts ' true ' (the white space
    tolerance came with commit 7df2666, after the mutation run's tree)."""
    text = _second(attributes=f' suppressUnitConversion="{value}"')
    assert _read(tmp_path, text).connections[1].suppress_unit_conversion is suppressed


@pytest.mark.parametrize("attributes, factor, offset", [
    ('factor="2.5" offset="-1"', 2.5, -1.0),
    ('factor="3"', 3.0, 0.0),
    ('offset="4"', 1.0, 4.0),
    ('', 1.0, 0.0),
])
def test_a_linear_transformation_is_read_with_its_defaults(tmp_path, attributes, factor,
                                                           offset):
    system = _read(tmp_path, _second(f'<ssc:LinearTransformation {attributes}/>'))
    transformation = system.connections[1].transformation
    assert transformation == LinearTransformation(factor, offset)
    assert (type(transformation.factor), type(transformation.offset)) == (float, float)
    assert system.connections[0].transformation is None


def _mapping(kind: str, pairs) -> str:
    entries = "".join(f'<ssc:MapEntry source="{s}" target="{t}"/>' for s, t in pairs)
    return f"<ssc:{kind}MappingTransformation>{entries}</ssc:{kind}MappingTransformation>"


@pytest.mark.parametrize("kind, pairs, entries", [
    ("Boolean", [("true", "false"), ("false", "true")], ((True, False), (False, True))),
    ("Boolean", [("1", "0"), ("0", "1")], ((True, False), (False, True))),
    ("Integer", [("1", "2"), ("2", "1"), ("-7", "+40")], ((1, 2), (2, 1), (-7, 40))),
    ("Enumeration", [("red", "stop"), ("green", "go")], (("red", "stop"), ("green", "go"))),
])
def test_a_mapping_transformation_is_read_in_file_order(tmp_path, kind, pairs, entries):
    system = _read(tmp_path, _second(_mapping(kind, pairs)))
    transformation = system.connections[1].transformation
    assert transformation == MappingTransformation(kind, entries)
    types = {"Boolean": bool, "Integer": int, "Enumeration": str}[kind]
    assert {type(v) for pair in transformation.entries for v in pair} == {types}


def test_a_boolean_map_entry_is_read_with_white_space_as_the_schema_does(tmp_path):
    """As suppressUnitConversion: an xs:boolean (since commit 7df2666)."""
    system = _read(tmp_path, _second(_mapping("Boolean", [(" true ", "false"),
                                                          ("0", " 1 ")])))
    assert system.connections[1].transformation.entries == ((True, False), (False, True))


@pytest.mark.parametrize("kind, pairs, twice", [
    ("Boolean", [("true", "false"), ("1", "true")], "'1'"),
    ("Integer", [("1", "2"), ("3", "4"), ("01", "5")], "'01'"),
    ("Enumeration", [("red", "stop"), ("red", "go")], "'red'"),
])
def test_a_mapping_transformation_that_maps_a_value_twice_is_refused(tmp_path, kind, pairs,
                                                                      twice):
    message, path = _error(tmp_path, _second(_mapping(kind, pairs)))
    assert message == f"{path}: {kind}MappingTransformation maps source value {twice} twice"


@pytest.mark.parametrize("old, new, message", [
    (FIRST, FIRST.replace('startElement="integrator" ', ''),
     "connection .y -> gain.u: system 'loop' has no connector 'y'"),
    (FIRST, FIRST.replace('endElement="gain" ', ''),
     "connection integrator.y -> .u: system 'loop' has no connector 'u'"),
    (SECOND, SECOND.replace('endElement="integrator"', 'endElement="nowhere"'),
     "connection gain.y -> nowhere.u: unknown component 'nowhere' (components: integrator, "
     "gain)"),
    (SECOND, SECOND.replace('startElement="gain"', 'startElement="elsewhere"'),
     "connection elsewhere.y -> integrator.u: unknown component 'elsewhere' (components: "
     "integrator, gain)"),
])
def test_a_connection_to_no_known_component_is_refused(tmp_path, old, new, message):
    got, path = _error(tmp_path, _edit(old, new))
    assert got == f"{path}: {message}"


# -- the default experiment -----------------------------------------------------------

def _fixed_step(inner: str, outer: str = 'startTime="0.5" stopTime="3"') -> str:
    return (f'<ssd:DefaultExperiment {outer}><ssd:Annotations>'
            f'<ssc:Annotation type="com.opensimulationplatform">{inner}</ssc:Annotation>'
            '</ssd:Annotations></ssd:DefaultExperiment>')


@pytest.mark.parametrize("element, experiment", [
    (_fixed_step('<osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="0.25"/>'
                 '</osp:Algorithm>'), DefaultExperiment(0.5, 3.0, 0.25)),
    (_fixed_step('<osp:Algorithm><osp:FixedStepAlgorithm/></osp:Algorithm>'),
     DefaultExperiment(0.5, 3.0, None)),
    ('<ssd:DefaultExperiment stopTime="4"/>', DefaultExperiment(0.0, 4.0, None)),
    ('<ssd:DefaultExperiment startTime="1.5"/>', DefaultExperiment(1.5, None, None)),
    ('<ssd:DefaultExperiment/>', DefaultExperiment(0.0, None, None)),
    ('', DefaultExperiment(0.0, None, None)),
])
def test_the_default_experiment_is_read_with_its_defaults(tmp_path, element, experiment):
    got = _read(tmp_path, _with_experiment(element)).experiment
    assert got == experiment
    assert [type(v) for v in (got.start_time, got.stop_time, got.step_size)] == [
        type(v) for v in (experiment.start_time, experiment.stop_time, experiment.step_size)]


@pytest.mark.parametrize("inner, message", [
    ('<osp:Algorithm><osp:VariableStepAlgorithm baseStepSize="0.1"/></osp:Algorithm>',
     "only the osp:FixedStepAlgorithm is supported"),
    ('<osp:StepSizeHint value="0.1"/>',
     "OSP annotation element 'StepSizeHint' on DefaultExperiment is not supported (only "
     "osp:Algorithm)"),
    ('<hint/>', "OSP annotation element 'hint' on DefaultExperiment is not supported (only "
     "osp:Algorithm)"),
    ('<osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="0.1" stopTime="1"/>'
     '</osp:Algorithm>',
     "osp:FixedStepAlgorithm attribute 'stopTime' is not supported (only baseStepSize)"),
    ('<osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="fast"/></osp:Algorithm>',
     "FixedStepAlgorithm baseStepSize='fast' is not a number"),
])
def test_an_osp_algorithm_the_master_does_not_run_is_refused(tmp_path, inner, message):
    got, path = _error(tmp_path, _with_experiment(_fixed_step(inner)))
    assert got == f"{path}: {message}"


def test_an_unknown_annotation_beside_the_osp_one_is_skipped(tmp_path, notes):
    element = EXPERIMENT.replace('</ssd:Annotations>',
                                 '<ssc:Annotation type="org.example.tool"><thing/>'
                                 '</ssc:Annotation></ssd:Annotations>')
    assert _read(tmp_path, _with_experiment(element)).experiment == DefaultExperiment(
        0.0, 2.0, 0.1)
    assert notes() == [
        f"{tmp_path / 'loop.ssd'}: annotation of type 'org.example.tool' "
        "on DefaultExperiment '' is not known and is skipped"]


# -- annotations ----------------------------------------------------------------------

INLINE_MAPPING = (
    '<ssd:ParameterMapping><ssm:ParameterMapping version="1.0">'
    '<ssm:MappingEntry source="gain" target="k">{entry}</ssm:MappingEntry>'
    '{mapping}</ssm:ParameterMapping></ssd:ParameterMapping></ssd:ParameterBinding>')
SSM_NS = 'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping" xmlns:osp='


def _mapped_loop(entry: str = "", mapping: str = "") -> str:
    """The loop with its gain parameter set named 'gain' mapped onto k."""
    text = _edit('<ssv:Parameter name="k">', '<ssv:Parameter name="gain">',
                 _edit('xmlns:osp=', SSM_NS))
    return _edit("</ssd:ParameterValues></ssd:ParameterBinding>",
                 "</ssd:ParameterValues>" + INLINE_MAPPING.format(entry=entry,
                                                                   mapping=mapping), text)


ANNOTATED = {  # where: (old, new, origin after the path, element and name in the note)
    "root": (f"{EXPERIMENT}\n", f"{EXPERIMENT}{_annotation('ssd')}",
             "", "SystemStructureDescription 'loop'"),
    "system": ("</ssd:Connections>", f"</ssd:Connections>{_annotation('ssd')}",
               "", "System 'loop'"),
    "component": ("</ssd:ParameterBindings>", f"</ssd:ParameterBindings>{_annotation('ssd')}",
                  ": component 'gain'", "Component 'gain'"),
    "connector": ('<ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>',
                  f'<ssd:Connector name="u" kind="input"><ssc:Real/>{_annotation("ssd")}'
                  '</ssd:Connector>', ": component 'integrator'", "Connector 'u'"),
    "connection": (SECOND, SECOND[:-2] + f">{_annotation('ssd')}</ssd:Connection>",
                   ": connection gain.y -> integrator.u", "Connection ''"),
    "unit": ("</ssd:System>", '</ssd:System><ssd:Units><ssc:Unit name="cm"><ssc:BaseUnit '
             f'm="1" factor="0.01"/>{_annotation("ssc")}</ssc:Unit></ssd:Units>',
             "", "Unit 'cm'"),
    "enumeration": ("</ssd:System>", '</ssd:System><ssd:Enumerations><ssc:Enumeration '
                    f'name="modes"><ssc:Item name="off" value="0"/>{_annotation("ssc")}'
                    '</ssc:Enumeration></ssd:Enumerations>', "", "Enumeration 'modes'"),
    "parameter set": ("</ssv:Parameters>", f"</ssv:Parameters>{_annotation('ssv')}",
                      " (inline parameter set 'gain_values')", "ParameterSet 'gain_values'"),
}


@pytest.mark.parametrize("where", sorted(ANNOTATED))
def test_an_unknown_annotation_is_skipped_with_a_note_naming_its_element(tmp_path, notes,
                                                                        where):
    old, new, origin, element = ANNOTATED[where]
    _read(tmp_path, _edit(old, new))
    assert notes() == [
        f"{tmp_path / 'loop.ssd'}{origin}: annotation of type "
        f"'org.example.tool' on {element} is not known and is skipped"]


@pytest.mark.parametrize("entry, mapping, element", [
    (_annotation("ssm"), "", "MappingEntry ''"),
    ("", _annotation("ssm"), "ParameterMapping ''"),
])
def test_an_unknown_annotation_of_a_parameter_mapping_is_skipped(tmp_path, notes, entry,
                                                                 mapping, element):
    system = _read(tmp_path, _mapped_loop(entry, mapping))
    assert [(p.name, p.value) for p in system.component("gain").bindings[0].parameters] == [
        ("k", -0.5)]
    assert notes() == [
        f"{tmp_path / 'loop.ssd'}: ParameterBinding 1 of 'gain' (inline "
        f"parameter mapping): annotation of type 'org.example.tool' on {element} is not known "
        "and is skipped"]


OSP = _annotation("ssd", "com.opensimulationplatform")


@pytest.mark.parametrize("old, new, origin, element", [
    ("</ssd:ParameterBindings>", f"</ssd:ParameterBindings>{OSP}",
     ": component 'gain'", "Component 'gain'"),
    (SECOND, SECOND[:-2] + f">{OSP}</ssd:Connection>", ": connection gain.y -> integrator.u",
     "Connection ''"),
])
def test_an_osp_annotation_elsewhere_is_refused_naming_its_element(tmp_path, old, new,
                                                                   origin, element):
    message, path = _error(tmp_path, _edit(old, new))
    assert message == f"{path}{origin}: the OSP annotation on {element} {OSP_NOTE}"


# -- units and enumerations -----------------------------------------------------------

UNITS = ('<ssd:Units>'
         '<ssc:Unit name="km/h"><ssc:BaseUnit m="1" s="-1" factor="0.2777777777777778"/>'
         '</ssc:Unit>'
         '<ssc:Unit name="degC"><ssc:BaseUnit K="1" offset="273.15"/></ssc:Unit>'
         '<ssc:Unit name="every"><ssc:BaseUnit kg="1" m="2" s="3" A="4" K="5" mol="6" cd="7" '
         'rad="8" factor="2.5" offset="-3"/></ssc:Unit>'
         '<ssc:Unit name="one"><ssc:BaseUnit/></ssc:Unit>'
         '</ssd:Units>')


def test_ssc_units_are_read_by_name_with_their_defaults(tmp_path):
    units = _read(tmp_path, _before_experiment(UNITS)).units
    assert list(units.items()) == [
        ("km/h", Unit("km/h", (0, 1, -1, 0, 0, 0, 0, 0), 0.2777777777777778, 0.0)),
        ("degC", Unit("degC", (0, 0, 0, 0, 1, 0, 0, 0), 1.0, 273.15)),
        ("every", Unit("every", (1, 2, 3, 4, 5, 6, 7, 8), 2.5, -3.0)),
        ("one", Unit("one", (0,) * 8, 1.0, 0.0))]
    assert {type(v) for u in units.values() for v in (u.factor, u.offset)} == {float}
    assert _read(tmp_path, LOOP).units == {}


def test_a_unit_defined_twice_is_refused(tmp_path):
    message, path = _error(tmp_path, _before_experiment(
        '<ssd:Units><ssc:Unit name="cm"><ssc:BaseUnit m="1" factor="0.01"/></ssc:Unit>'
        '<ssc:Unit name="cm"><ssc:BaseUnit m="1"/></ssc:Unit></ssd:Units>'))
    assert message == f"{path}: unit 'cm' is defined twice"


@pytest.mark.parametrize("attributes, factor, offset", [
    ('factor="0"', "0.0", "0.0"),
    ('factor="-0"', "-0.0", "0.0"),
    ('factor="NaN"', "nan", "0.0"),
    ('factor="INF"', "inf", "0.0"),
    ('factor="-INF" offset="1"', "-inf", "1.0"),
    ('factor="2" offset="NaN"', "2.0", "nan"),
    ('factor="2" offset="-INF"', "2.0", "-inf"),
])
def test_a_unit_factor_or_offset_that_converts_nothing_is_refused(tmp_path, attributes,
                                                                   factor, offset):
    """A zero factor made units.conversion divide by zero, NaN and INF made NaN values
    (refused since commit 7df2666, after the mutation run's tree)."""
    message, path = _error(tmp_path, _before_experiment(
        '<ssd:Units><ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit>'
        f'<ssc:Unit name="b"><ssc:BaseUnit m="1" {attributes}/></ssc:Unit></ssd:Units>'))
    assert message == (f"{path}: unit 'b': BaseUnit factor {factor} and offset {offset} "
                       "must be finite, the factor not 0")


def test_enumerations_are_read_by_name_with_their_items(tmp_path):
    text = _before_experiment(
        '<ssd:Enumerations><ssc:Enumeration name="modes"><ssc:Item name="off" value="0"/>'
        '<ssc:Item name="on" value="+1"/></ssc:Enumeration><ssc:Enumeration name="levels">'
        '<ssc:Item name="low" value="-2"/></ssc:Enumeration></ssd:Enumerations>')
    enumerations = _read(tmp_path, text).enumerations
    assert list(enumerations.items()) == [("modes", {"off": 0, "on": 1}),
                                          ("levels", {"low": -2})]
    assert _read(tmp_path, LOOP).enumerations == {}


# -- system parts and declarations the reader refuses -------------------------------------

@pytest.mark.parametrize("old, new, message", [
    ('<ssd:System name="loop">', '<ssd:System name="loop"><ssd:Connectors><ssd:Connector '
     'name="x" kind="input"><ssc:Real/></ssd:Connector><ssd:Connector name="x" '
     'kind="input"><ssc:Real/></ssd:Connector></ssd:Connectors>',
     "system 'loop': connector 'x' is declared twice"),
    ('</ssd:Connections>', '</ssd:Connections><ssd:SignalDictionaries><ssd:SignalDictionary '
     'name="d"/></ssd:SignalDictionaries>',
     "system 'loop': signal dictionaries (ssd:SignalDictionaries) are not supported"),
])
def test_a_system_part_the_master_does_not_implement_is_refused(tmp_path, old, new, message):
    got, path = _error(tmp_path, _edit(old, new))
    assert got == f"{path}: {message}"


def _parse_error(data: bytes) -> str:
    with pytest.raises(UserError) as info:
        ssd.parse_xml(data, "doc.xml")
    return str(info.value)


REFUSED = "declarations are not allowed (entity expansion is refused)"


@pytest.mark.parametrize("data, word", [
    (b'<?xml version="1.0"?>\n<!DOCTYPE a>\n<a/>', "DOCTYPE"),
    (b'<?xml version="1.0"?>\n<!doctype a>\n<a/>', "DOCTYPE"),  # a parser would stop at it
    (b'<?xml version="1.0"?><!ENTITY x "y"><a/>', "ENTITY"),  # outside a DOCTYPE
    (b'<?xml version="1.0"?><!entity x "y"><a/>', "ENTITY"),
    ('<?xml version="1.0" encoding="UTF-16"?><!DOCTYPE a [<!ENTITY e "x">]><a>&e;</a>'
     .encode("utf-16"), "DOCTYPE"),  # not in the bytes as ASCII: the parsed document has it
    ('<?xml version="1.0" encoding="UTF-16"?><!DOCTYPE a><a/>'.encode("utf-16"), "DOCTYPE"),
])
def test_a_declaration_is_refused_in_any_spelling_and_encoding(data, word):
    assert _parse_error(data) == f"doc.xml: XML {word} {REFUSED}"


@pytest.mark.parametrize("data, place, reason", [
    (b"", "line 1, column 1", "no element found"),
    (b"<a>", "line 1, column 4", "no element found"),
    (b"<a></a>\n<b/>", "line 2, column 1", "junk after document element"),
    (b"<a x='1' x='2'/>", "line 1, column 15", "duplicate attribute"),
    (b"<a>&foo;</a>", "line 1, column 9", "undefined entity"),
    (b"<p:a/>", "line 1, column 5", "unbound prefix"),
    (b"<a", "line 1, column 3", "unclosed token"),
    (b"<a>\xff</a>", "line 1, column 4", "not well-formed (invalid token)"),
    (b"<a>\x01</a>", "line 1, column 4", "not well-formed (invalid token)"),
])
def test_a_malformed_file_is_placed_and_its_fault_named_in_few_words(data, place, reason):
    assert _parse_error(data) == f"doc.xml: malformed XML at {place}: {reason}"


def test_comments_and_processing_instructions_are_not_elements(tmp_path):
    plain = _read(tmp_path, LOOP)
    text = _edit("<ssd:Elements>", "<ssd:Elements><!-- the FMUs --><?tool hint?>")
    text = _edit('<ssv:Parameter name="k">', '<ssv:Parameter name="k"><!-- gain -->', text)
    text = _edit('<ssd:Connector name="u" kind="input">',
                 '<ssd:Connector name="u" kind="input"><!-- typed below -->', text)
    assert _read(tmp_path, text) == plain


def _nested(levels: int, closed_sibling: bool = False) -> bytes:
    """``levels`` elements inside each other; with an empty element at the third level
    before the chain goes on (an end tag that must give back one level only)."""
    sibling = "<s/>" if closed_sibling else ""
    return ("<a>" + sibling + "<a>" * (levels - 1) + "</a>" * levels).encode()


def test_nesting_is_limited_to_64_levels():
    assert ssd.MAX_XML_DEPTH == 64
    assert ssd.parse_xml(_nested(64), "doc.xml").tag == "a"
    message = "doc.xml: XML elements nest deeper than 64 levels (the limit for SSP files)"
    assert _parse_error(_nested(65)) == message
    # <a><s/> reaches two levels and gives one back: the chain then reaches 65
    assert _parse_error(b"<r>" + _nested(64, closed_sibling=True) + b"</r>") == message


def test_many_elements_side_by_side_are_not_nesting():
    root = ssd.parse_xml(b"<r>" + b"<a><b/></a>" * 200 + b"</r>", "doc.xml")
    assert len(root) == 200
