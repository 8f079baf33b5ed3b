"""Reading .ssd/.ssp/.ssv files: components and their sources, parameter bindings and
sets, the system's own bindings, paths and archives, XML parsing and schema validation;
every error with its exact one-line message."""
import io
import zipfile
from pathlib import Path

import pytest

from ssp.description import ssd
from ssp.description.model import (Component, Connection, Connector, DefaultExperiment,
                                   Parameter, ParameterSet, System, Unit)
from ssp.errors import UserError
from systems import loop_ssd_text
from test_description_reader import SSV

SSM_NS = 'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"'
OSP_NOTE = "is not supported (only osp:FixedStepAlgorithm on DefaultExperiment)"
OSP_ANNOTATIONS = ('<{p}:Annotations><ssc:Annotation type="com.opensimulationplatform"/>'
                   '</{p}:Annotations>')


def _inline(parameters: dict, name: str | None = "s") -> str:
    """A ParameterBinding with an inline ssv:ParameterSet of ``parameters`` (name: Real)."""
    values = "".join(f'<ssv:Parameter name="{key}"><ssv:Real value="{value!r}"/>'
                     '</ssv:Parameter>' for key, value in parameters.items())
    named = f' name="{name}"' if name is not None else ""
    return ('<ssd:ParameterBinding><ssd:ParameterValues>'
            f'<ssv:ParameterSet version="1.0"{named}><ssv:Parameters>{values}'
            '</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>')


def _system_bindings(text: str, bindings: str) -> str:
    """``text`` with ``bindings`` (ssd:ParameterBinding elements) on the system itself."""
    return text.replace('<ssd:System name="loop">', '<ssd:System name="loop">'
                        f'<ssd:ParameterBindings>{bindings}</ssd:ParameterBindings>', 1)


def _write(folder: Path, text, name: str = "loop.ssd") -> Path:
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


def _error(read, *args) -> str:
    with pytest.raises(UserError) as info:
        read(*args)
    return str(info.value)


def _ssd_error(tmp_path, text) -> tuple[str, str]:
    """The message of reading ``text`` as an .ssd, and the path it names."""
    path = _write(tmp_path, text)
    return _error(ssd.read_ssd, path), str(path)


# -- the data model and the parts of a system ------------------------------------------

CM = '<ssc:Unit name="cm"><ssc:BaseUnit m="1" factor="0.01"/></ssc:Unit>'
UNITS = f"<ssd:Units>{CM}</ssd:Units>"
ENUMERATIONS = ('<ssd:Enumerations><ssc:Enumeration name="mode"><ssc:Item name="off" '
                'value="0"/><ssc:Item name="on" value="1"/></ssc:Enumeration>'
                '</ssd:Enumerations>')


def test_a_system_is_read_into_its_plain_data_model(tmp_path):
    text = loop_ssd_text(stop=3.0, step=0.25).replace(
        '<ssd:System name="loop">', '<ssd:System name="inner">').replace(
        '</ssd:System>', f'</ssd:System>{ENUMERATIONS}{UNITS}')
    path = _write(tmp_path, text)
    base = tmp_path.resolve()
    connectors = (Connector("u", "input", "Real"), Connector("y", "output", "Real"))
    inline = f"{path} (inline parameter set 'gain_values')"
    assert ssd.read_ssd(path) == System(
        name="inner",
        components=(
            Component("integrator", base / "resources" / "integrator.fmu",
                      "resources/integrator.fmu", connectors, ()),
            Component("gain", base / "resources" / "gain.fmu", "resources/gain.fmu",
                      connectors, (ParameterSet("gain_values", (Parameter("k", "Real", -0.5),),
                                                inline, None),))),
        connections=(Connection("integrator", "y", "gain", "u"),
                     Connection("gain", "y", "integrator", "u")),
        experiment=DefaultExperiment(0.0, 3.0, 0.25), origin=str(path),
        units={"cm": Unit("cm", (0, 1, 0, 0, 0, 0, 0, 0), 0.01, 0.0)},
        enumerations={"mode": {"off": 0, "on": 1}})


def test_a_system_without_elements_has_no_components(tmp_path):
    text = loop_ssd_text()
    start, end = text.index("<ssd:Elements>"), text.index("</ssd:Connections>")
    path = _write(tmp_path, text[:start] + text[end + len("</ssd:Connections>"):])
    system = ssd.read_ssd(path)
    assert (system.name, system.components, system.connections) == ("loop", (), ())


@pytest.mark.parametrize("implementation, read", [
    ("any", None), ("CoSimulation", "CoSimulation"), ("ModelExchange", "ModelExchange")])
def test_a_component_for_co_simulation_model_exchange_or_any_is_read(tmp_path,
                                                                      implementation, read):
    text = loop_ssd_text().replace('<ssd:Component name="gain"',
                                   f'<ssd:Component implementation="{implementation}" '
                                   'type="application/x-fmu-sharedlibrary" name="gain"')
    system = ssd.read_ssd(_write(tmp_path, text))
    assert system.component_names() == ["integrator", "gain"]
    assert [c.implementation for c in system.components] == [None, read]


@pytest.mark.parametrize("old, new, message", [
    ("</ssd:Connections>", '<ssd:Connection startElement="gain" startConnector="y" '
     'endElement="nowhere" endConnector="u"/></ssd:Connections>',
     "connection gain.y -> nowhere.u: unknown component 'nowhere' (components: integrator, "
     "gain)"),
    ("osp:FixedStepAlgorithm", "osp:VariableStepAlgorithm",
     "only the osp:FixedStepAlgorithm is supported"),
    ("</ssd:System>", f"</ssd:System><ssd:Units>{CM}{CM}</ssd:Units>",
     "unit 'cm' is defined twice"),
    ("</ssd:System>", "</ssd:System>" + ENUMERATIONS.replace(
        "</ssc:Enumeration>", OSP_ANNOTATIONS.format(p="ssc") + "</ssc:Enumeration>"),
     f"the OSP annotation on Enumeration 'mode' {OSP_NOTE}"),
])
def test_a_part_of_the_system_that_is_refused_names_the_file(tmp_path, old, new, message):
    text = loop_ssd_text()
    assert old in text, old
    got, path = _ssd_error(tmp_path, text.replace(old, new))
    assert got == f"{path}: {message}"


# -- component sources ------------------------------------------------------------------


@pytest.mark.parametrize("source, expected", [
    ("resources/my%20gain.fmu", "{base}/resources/my gain.fmu"),
    ("file://{base}/fmus/my%20gain.fmu", "{base}/fmus/my gain.fmu"),
    ("file://localhost{base}/fmus/gain.fmu", "{base}/fmus/gain.fmu"),
    ("/opt/fmus/gain.fmu", "/opt/fmus/gain.fmu"),
    ("C:/fmus/gain.fmu", "{base}/C:/fmus/gain.fmu"),  # a drive letter, not a URI scheme
])
def test_a_component_source_is_a_local_path(tmp_path, source, expected):
    base = tmp_path.resolve()
    text = loop_ssd_text(gain=source.format(base=base))
    gain = ssd.read_ssd(_write(tmp_path, text)).component("gain")
    assert (gain.source, gain.source_text) == (Path(expected.format(base=base)),
                                               source.format(base=base))


@pytest.mark.parametrize("source", ["https://example.org/gain.fmu", "xy:gain.fmu"])
def test_a_component_source_with_a_uri_scheme_is_refused(tmp_path, source):
    message, path = _ssd_error(tmp_path, loop_ssd_text(gain=source))
    assert message == (f"{path}: component 'gain': source '{source}': only local files are "
                       "supported")


def test_a_file_uri_on_another_host_is_refused(tmp_path):
    message, path = _ssd_error(tmp_path, loop_ssd_text(gain="file://server/share/gain.fmu"))
    assert message == (f"{path}: component 'gain': source 'file://server/share/gain.fmu': "
                       "only local files are supported")


def test_a_source_beside_the_ssd_wins_over_the_fallbacks(tmp_path):
    built, other = tmp_path / "built", tmp_path / "other"
    for folder in (built, other, tmp_path / "resources"):
        folder.mkdir()
    for fmu in (built / "gain.fmu", other / "gain.fmu", other / "integrator.fmu",
                tmp_path / "resources" / "gain.fmu"):
        fmu.write_bytes(b"")
    system = ssd.read_ssd(_write(tmp_path, loop_ssd_text()), (built, other))
    assert system.component("gain").source == tmp_path.resolve() / "resources" / "gain.fmu"
    assert system.component("integrator").source == other / "integrator.fmu"


def test_a_source_the_system_cannot_look_up_falls_back_by_name(tmp_path):
    built = tmp_path / "built"
    built.mkdir()
    (built / "gain.fmu").write_bytes(b"")
    source = "x" * 300 + "/gain.fmu"  # a folder name too long for the file system
    system = ssd.read_ssd(_write(tmp_path, loop_ssd_text(gain=source)), (built,))
    assert system.component("gain").source == built / "gain.fmu"
    assert ssd.read_ssd(tmp_path / "loop.ssd").component("gain").source == (
        tmp_path.resolve() / source)


# -- components refused -----------------------------------------------------------------

COMPONENT_REFUSALS = {
    "nested system named as a component": (
        '<ssd:Elements>', '<ssd:Elements><ssd:System name="gain"/>',
        "element name 'gain' is used twice"),
    "signal dictionary reference": (
        '<ssd:Elements>', '<ssd:Elements><ssd:SignalDictionaryReference name="r" '
        'dictionary="d"/>', "element 'r' is a SignalDictionaryReference; only FMU components "
        "are supported"),
    "non-FMU component": ('<ssd:Component name="gain"',
                          '<ssd:Component type="application/x-ssp-package" name="gain"',
                          "component 'gain' has type 'application/x-ssp-package'; only FMUs "
                          "(application/x-fmu-sharedlibrary) are supported"),
    "OSP annotation on a component": (
        '</ssd:Connectors>', '</ssd:Connectors>' + OSP_ANNOTATIONS.format(p="ssd"),
        f"component 'integrator': the OSP annotation on Component 'integrator' {OSP_NOTE}"),
    "name used twice": ('<ssd:Component name="integrator"', '<ssd:Component name="gain"',
                        "component name 'gain' is used twice"),
    "system connector declared twice": (
        '<ssd:System name="loop">',
        '<ssd:System name="loop"><ssd:Connectors><ssd:Connector name="x" kind="input">'
        '<ssc:Real/></ssd:Connector><ssd:Connector name="x" kind="parameter"><ssc:Real/>'
        '</ssd:Connector></ssd:Connectors>',
        "system 'loop': connector 'x' is declared twice"),
}


@pytest.mark.parametrize("case", sorted(COMPONENT_REFUSALS))
def test_a_component_the_master_cannot_run_is_refused_by_name(tmp_path, case):
    old, new, message = COMPONENT_REFUSALS[case]
    text = loop_ssd_text()
    assert old in text, old
    got, path = _ssd_error(tmp_path, text.replace(old, new, 1))
    assert got == f"{path}: {message}"


@pytest.mark.parametrize("where, old, new", [
    ("SystemStructureDescription 'loop'", "</ssd:SystemStructureDescription>",
     OSP_ANNOTATIONS.format(p="ssd") + "</ssd:SystemStructureDescription>"),
    ("System 'loop'", "</ssd:System>", OSP_ANNOTATIONS.format(p="ssd") + "</ssd:System>"),
])
def test_an_osp_annotation_on_the_system_is_refused_by_name(tmp_path, where, old, new):
    message, path = _ssd_error(tmp_path, loop_ssd_text().replace(old, new, 1))
    assert message == f"{path}: the OSP annotation on {where} {OSP_NOTE}"


# -- parameter bindings -----------------------------------------------------------------


def test_a_binding_reads_its_ssv_file_relative_to_the_ssd(tmp_path):
    _write(tmp_path, SSV, "values/p.ssv")
    binding = '<ssd:ParameterBinding source="values/p.ssv" sourceBase="SSD"/>'
    path = _write(tmp_path, loop_ssd_text(gain_binding=binding))
    ssv = str(tmp_path.resolve() / "values" / "p.ssv")
    assert ssd.load_system(path).component("gain").bindings == (
        ParameterSet("p", (Parameter("k", "Real", 2.5),), ssv, ssv),)


def test_a_binding_maps_its_names_inline_or_from_an_ssm_file(tmp_path):
    _write(tmp_path, SSV.replace('<ssv:Parameter name="k">', '<ssv:Parameter name="gain_k">'),
           "p.ssv")
    _write(tmp_path, f'<ssm:ParameterMapping version="1.0" {SSM_NS}><ssm:MappingEntry '
           'source="gain_k" target="k"/></ssm:ParameterMapping>', "m.ssm")
    from_file = '<ssd:ParameterBinding source="p.ssv"><ssd:ParameterMapping source="m.ssm"/>' \
        '</ssd:ParameterBinding>'
    inline = from_file.replace('<ssd:ParameterMapping source="m.ssm"/>', (
        f'<ssd:ParameterMapping><ssm:ParameterMapping version="1.0" {SSM_NS}>'
        '<ssm:MappingEntry source="gain_k" target="k"/></ssm:ParameterMapping>'
        '</ssd:ParameterMapping>'))
    ssv = str(tmp_path.resolve() / "p.ssv")
    path = _write(tmp_path, loop_ssd_text(gain_binding=from_file + inline))
    assert ssd.read_ssd(path).component("gain").bindings == (
        ParameterSet("p", (Parameter("k", "Real", 2.5),), ssv, ssv),) * 2


BINDING_REFUSALS = {
    "type": ('<ssd:ParameterBinding type="application/x-other"/>',
             "type 'application/x-other' is not supported"),
    "prefix": ('<ssd:ParameterBinding prefix="g." source="p.ssv"/>',
               "the prefix attribute is not supported"),
    "sourceBase": ('<ssd:ParameterBinding sourceBase="component" source="p.ssv"/>',
                   "sourceBase='component' is not supported"),
    "no values": ("<ssd:ParameterBinding/>",
                  "neither a source nor an inline ssv:ParameterSet"),
    "remote source": ('<ssd:ParameterBinding source="http://example.org/p.ssv"/>',
                      "source 'http://example.org/p.ssv': only local files are supported"),
    "mapping type": ('<ssd:ParameterBinding source="p.ssv"><ssd:ParameterMapping '
                     'type="text/x-other"/></ssd:ParameterBinding>',
                     "ParameterMapping type 'text/x-other' is not supported"),
}


@pytest.mark.parametrize("case", sorted(BINDING_REFUSALS))
def test_a_binding_the_reader_cannot_use_is_refused_by_its_number(tmp_path, case):
    binding, message = BINDING_REFUSALS[case]
    _write(tmp_path, SSV, "p.ssv")
    text = loop_ssd_text(gain_binding=_inline({"k": 1.0}) + binding)
    got, path = _ssd_error(tmp_path, text)
    assert got == f"{path}: ParameterBinding 2 of 'gain': {message}"


def test_a_missing_ssv_file_is_named(tmp_path):
    text = loop_ssd_text(gain_binding='<ssd:ParameterBinding source="none.ssv"/>')
    message, _ = _ssd_error(tmp_path, text)
    assert message == f"{tmp_path.resolve() / 'none.ssv'}: parameter set not found"


def _line_of(path: str, text: str) -> int:
    """The number of the first line of the file at ``path`` that holds ``text``."""
    return next(n for n, line in enumerate(Path(path).read_text().splitlines(), 1)
                if text in line)


def test_an_inline_parameter_set_without_a_name_is_invalid(tmp_path):
    message, path = _ssd_error(tmp_path, loop_ssd_text(gain_binding=_inline({"k": 1.0}, None)))
    # the line is the file's: the inline set is validated where it stands in the tree
    line = _line_of(path, "<ssv:ParameterSet")
    assert message == (f"{path} (inline parameter set ''): not valid against the SSP schema "
                       f"SystemStructureParameterValues.xsd: ERROR (line {line}, column 0): "
                       "Element 'ssv:ParameterSet': The attribute 'name' is required but "
                       "missing.")


def test_an_inline_parameter_set_value_is_checked_by_the_ssv_schema(tmp_path):
    text = loop_ssd_text(gain_binding=_inline({"k": 1.0}).replace('"1.0"/>', '"one"/>'))
    message, path = _ssd_error(tmp_path, text)
    line = _line_of(path, '<ssv:Real value="one"/>')
    assert message == (f"{path} (inline parameter set 's'): not valid against the SSP schema "
                       f"SystemStructureParameterValues.xsd: ERROR (line {line}, column 0): "
                       "Element 'ssv:Real', attribute 'value': 'one' is not a valid value of "
                       "the atomic type 'xs:double'.")


def test_an_osp_annotation_on_a_binding_is_refused_by_name(tmp_path):
    binding = _inline({"k": 1.0}).replace(
        "</ssd:ParameterBinding>", OSP_ANNOTATIONS.format(p="ssd") + "</ssd:ParameterBinding>")
    message, path = _ssd_error(tmp_path, loop_ssd_text(gain_binding=binding))
    assert message == (f"{path}: ParameterBinding 1 of 'gain': the OSP annotation on "
                       f"ParameterBinding '' {OSP_NOTE}")


# -- parameter sets ---------------------------------------------------------------------

SSV_NS = 'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" xmlns:ssv='
SET_REFUSALS = {
    "enumeration": ('<ssv:Real value="2.5"/>', '<ssv:Enumeration value="on"/>',
                    "parameter 'k': Enumeration parameter values (item names) are not "
                    "supported; give the item's value as an ssv:Integer"),
    "binary": ('<ssv:Real value="2.5"/>', '<ssv:Binary value="00"/>',
               "parameter 'k': type Binary is not supported (Real, Integer, Boolean, String, "
               "Enumeration; of SSP 2.0 also Float64, Float32, Int8 .. UInt64)"),
    "OSP annotation": ('</ssv:Parameters>',
                       '</ssv:Parameters>' + OSP_ANNOTATIONS.format(p="ssv"),
                       f"the OSP annotation on ParameterSet 'p' {OSP_NOTE}"),
}


@pytest.mark.parametrize("case", sorted(SET_REFUSALS))
def test_a_parameter_set_the_master_cannot_apply_is_refused_by_name(tmp_path, case):
    old, new, message = SET_REFUSALS[case]
    path = _write(tmp_path, SSV.replace("xmlns:ssv=", SSV_NS).replace(old, new), "p.ssv")
    assert _error(ssd.read_ssv, path) == f"{path}: {message}"


def test_a_parameter_set_file_gives_its_name_and_values(tmp_path):
    path = _write(tmp_path, SSV.replace('name="p"', 'name="paper"').replace(
        '</ssv:Parameters>', '<ssv:Parameter name="n"><ssv:Integer value="3"/>'
        '</ssv:Parameter></ssv:Parameters>'), "p.ssv")
    assert ssd.read_ssv(path) == ParameterSet(
        "paper", (Parameter("k", "Real", 2.5), Parameter("n", "Integer", 3)), str(path),
        str(path))


# -- the system's own bindings ----------------------------------------------------------


def test_a_system_binding_gives_each_component_its_part_after_its_own(tmp_path):
    _write(tmp_path, SSV.replace('name="k"', 'name="integrator.x0"'), "p.ssv")
    text = _system_bindings(loop_ssd_text(), _inline(
        {"gain.k": 2.0, "integrator.x0": 1.0, "gain.a.b": 3.0}, "top")
        + '<ssd:ParameterBinding source="p.ssv"/>')
    path = _write(tmp_path, text)
    system = ssd.read_ssd(path)
    inline, ssv = f"{path} (inline parameter set 'top')", str(tmp_path.resolve() / "p.ssv")
    own = ParameterSet("gain_values", (Parameter("k", "Real", -0.5),),
                       f"{path} (inline parameter set 'gain_values')")
    assert system.component("gain").bindings == (
        own, ParameterSet("top", (Parameter("k", "Real", 2.0), Parameter("a.b", "Real", 3.0)),
                          inline))
    assert system.component("integrator").bindings == (
        ParameterSet("top", (Parameter("x0", "Real", 1.0),), inline),
        ParameterSet("p", (Parameter("x0", "Real", 2.5),), ssv, ssv))
    assert [(c.name, c.source_text, c.connectors) for c in system.components] == [
        (c.name, c.source_text, c.connectors) for c in ssd.read_ssd(
            _write(tmp_path, loop_ssd_text(), "plain.ssd")).components]
    assert system.component("gain").source == tmp_path.resolve() / "resources" / "gain.fmu"


@pytest.mark.parametrize("name", ["k", "nowhere.k"])
def test_a_system_binding_must_name_a_component(tmp_path, name):
    message, path = _ssd_error(tmp_path, _system_bindings(loop_ssd_text(), _inline({name: 1.0})))
    assert message == (f"{path} (inline parameter set 's'): system-level parameter '{name}' "
                       "does not name a component (component.variable); components: "
                       "integrator, gain")


def test_a_system_binding_is_numbered_under_the_system_name(tmp_path):
    message, path = _ssd_error(tmp_path, _system_bindings(
        loop_ssd_text(), '<ssd:ParameterBinding prefix="x" source="p.ssv"/>'))
    assert message == f"{path}: ParameterBinding 1 of 'loop': the prefix attribute is not supported"


# -- files and paths --------------------------------------------------------------------


def test_a_system_file_that_cannot_be_read_is_named(tmp_path):
    missing, folder = tmp_path / "none.ssd", tmp_path / "folder.ssd"
    folder.mkdir()
    too_long = tmp_path / ("x" * 300 + ".ssd")
    assert _error(ssd.read_ssd, missing) == f"{missing}: system description not found"
    assert _error(ssd.read_ssd, folder) == f"{folder}: system description is a folder, not a file"
    assert _error(ssd.read_ssd, too_long) == (f"{too_long}: cannot read system description: "
                                              "File name too long")


def test_a_folder_names_its_system_structure_or_its_one_ssd(tmp_path):
    _write(tmp_path, loop_ssd_text(), "a/other.ssd")
    assert ssd.ssd_path(tmp_path / "a") == tmp_path / "a" / "other.ssd"
    _write(tmp_path, loop_ssd_text(), "a/SystemStructure.ssd")
    assert ssd.ssd_path(tmp_path / "a") == tmp_path / "a" / "SystemStructure.ssd"
    assert ssd.ssd_path(tmp_path / "a" / "other.ssd") == tmp_path / "a" / "other.ssd"
    upper = _write(tmp_path, loop_ssd_text(), "LOOP.SSD")
    assert ssd.ssd_path(upper) == upper


@pytest.mark.parametrize("files", [(), ("a.ssd", "b.ssd"), ("notes.txt",)])
def test_a_folder_without_a_single_ssd_is_refused(tmp_path, files):
    folder = tmp_path / "system"
    folder.mkdir()
    for name in files:
        _write(folder, loop_ssd_text(), name)
    assert _error(ssd.ssd_path, folder) == (f"{folder}: folder holds no single system "
                                            "description (.ssd)")


def test_a_system_argument_that_is_no_system_is_refused(tmp_path):
    missing, notes = tmp_path / "none.ssd", _write(tmp_path, "x", "notes.txt")
    assert _error(ssd.ssd_path, missing) == f"{missing}: system description not found"
    assert _error(ssd.ssd_path, notes) == (f"{notes}: not a system description (expected "
                                           ".ssd, .ssp or a folder)")
    assert _error(ssd.load_system, missing) == f"{missing}: system description not found"


@pytest.mark.parametrize("name", ["loop.ssp", "LOOP.SSP"])
def test_an_archive_argument_is_extracted(tmp_path, name):
    archive = tmp_path / name
    with zipfile.ZipFile(archive, "w") as z:
        z.writestr("SystemStructure.ssd", loop_ssd_text())
    path = ssd.ssd_path(archive)
    assert path.name == "SystemStructure.ssd" and path.parent.name.startswith("riser_ssp_")
    assert path.read_text() == loop_ssd_text()


def test_a_loaded_system_uses_the_fallback_folders(tmp_path):
    built = tmp_path / "built"
    built.mkdir()
    (built / "gain.fmu").write_bytes(b"")
    _write(tmp_path, loop_ssd_text(), "system/SystemStructure.ssd")
    system = ssd.load_system(tmp_path / "system", (built,))
    assert system.component("gain").source == built / "gain.fmu"
    assert system.origin == str(tmp_path / "system" / "SystemStructure.ssd")


def test_an_archive_may_unpack_to_the_limit_and_no_more(tmp_path):
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as z:
        z.writestr("a", b"x")
        z.writestr("b", b"y")
    with zipfile.ZipFile(buffer) as archive:
        first, second = archive.infolist()
        first.file_size, second.file_size = ssd.MAX_ARCHIVE_BYTES - 1, 1
        ssd.check_archive_size(archive, "big.ssp")
        second.file_size = 2
        assert _error(ssd.check_archive_size, archive, "big.ssp") == (
            "big.ssp: the archive would unpack to 1073741825 bytes, more than the limit of "
            "1073741824 bytes")


# -- XML parsing and schema validation --------------------------------------------------


@pytest.mark.parametrize("data, message", [
    # the column where the parser finds the fault: after the end tag that does not match
    (b"<a>\n  <b></a>", "malformed XML at line 2, column 10: mismatched tag"),
    (b"<a/>", "not an SSP system description (root element 'a', expected "
              "ssd:SystemStructureDescription)"),
    (SSV.encode(), "not an SSP system description (root element 'ParameterSet', expected "
                   "ssd:SystemStructureDescription)"),
    (b'<?xml version="1.0" encoding="bogus"?>\n<a/>', "malformed XML: unknown encoding: bogus"),
    (b'<!DOCTYPE a>\n<a/>', "XML DOCTYPE declarations are not allowed (entity expansion is "
                            "refused)"),
    # Python reads the encoding name u8 as UTF-8; the schema validator (libxml2) does not
    (loop_ssd_text().encode().replace(b'"UTF-8"', b'"u8"'),
     "malformed XML: Unsupported encoding: u8, line 1, column 34 (<string>, line 1)"),
])
def test_a_file_that_is_no_ssd_is_refused_with_its_place(tmp_path, data, message):
    path = _write(tmp_path, data)
    assert _error(ssd.read_ssd, path) == f"{path}: {message}"


def test_each_file_is_parsed_once_by_one_parser(tmp_path, monkeypatch):
    """The .ssd, the .ssv it binds and the .ssm that maps it: one lxml parse each, and
    neither the standard library's parsers nor a re-parse for the schema."""
    import xml.etree.ElementTree
    import xml.parsers.expat

    _write(tmp_path, SSV.replace('name="k"', 'name="gain_k"'), "p.ssv")
    _write(tmp_path, f'<ssm:ParameterMapping version="1.0" {SSM_NS}><ssm:MappingEntry '
           'source="gain_k" target="k"/></ssm:ParameterMapping>', "m.ssm")
    path = _write(tmp_path, loop_ssd_text(gain_binding=(
        '<ssd:ParameterBinding source="p.ssv"><ssd:ParameterMapping source="m.ssm"/>'
        '</ssd:ParameterBinding>')))
    parsed = []

    def counted(module, name):
        real = getattr(module, name)

        def parse(*args, **kwargs):
            parsed.append((name, args[0] if args else None))
            return real(*args, **kwargs)
        monkeypatch.setattr(module, name, parse)
    counted(ssd.etree, "fromstring")
    counted(ssd.etree, "XML")
    counted(xml.etree.ElementTree, "fromstring")
    counted(xml.etree.ElementTree, "XML")
    counted(xml.parsers.expat, "ParserCreate")
    system = ssd.read_ssd(path)
    assert system.component("gain").bindings[0].parameters == (Parameter("k", "Real", 2.5),)
    files = [(tmp_path / name).read_bytes() for name in ("loop.ssd", "p.ssv", "m.ssm")]
    assert parsed == [("fromstring", data) for data in files]


def test_parse_xml_gives_the_root_element():
    root = ssd.parse_xml(b'<a x="1"><b/></a>', "a.xml")
    assert (root.tag, root.get("x"), [child.tag for child in root]) == ("a", "1", ["b"])


SCHEMA = "not valid against the SSP schema SystemStructureDescription.xsd: "


@pytest.mark.parametrize("old, new, count, message", [
    ('endConnector="u"/>', "/>", 1, "ERROR (line 20, column 0): Element 'ssd:Connection': The "
                                    "attribute 'endConnector' is required but missing."),
    ('endConnector="u"/>', "/>", 2, "ERROR (line 20, column 0): Element 'ssd:Connection': The "
                                    "attribute 'endConnector' is required but missing. "
                                    "(and 1 more)"),
    ("<ssc:Real/>", '<ssc:Real unit=""/><ssc:Real/>', 1,
     "ERROR (line 7, column 0): Element 'ssc:Real': This element is not expected. Expected is "
     "one of ( ssd:ConnectorGeometry, ssd:Annotations )."),
])
def test_a_schema_problem_is_the_first_line_and_a_count(tmp_path, old, new, count, message):
    message_got, path = _ssd_error(tmp_path, loop_ssd_text().replace(old, new, count))
    assert message_got == f"{path}: {SCHEMA}{message}"
