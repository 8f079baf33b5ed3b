"""Every SSP element the master does not implement is refused by name: one line on
stderr, exit status 2 (tried here once each, on the loop system of test_cli_errors)."""
import pytest

from ssp.cli import main
from systems import write_loop_ssd
from test_cli_errors import fails

REAL_IN = '<ssd:Connector name="x" kind="input"><ssc:Real/></ssd:Connector>'
INLINE_K = ('<ssd:ParameterValues><ssv:ParameterSet version="1.0" name="gain_values">'
            '<ssv:Parameters><ssv:Parameter name="k"><ssv:Real value="-0.5"/></ssv:Parameter>'
            '</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>')
OSP_HINT = ('<ssd:Annotations><ssc:Annotation type="com.opensimulationplatform">'
            '<osp:StepSizeHint value="0.2"/></ssc:Annotation></ssd:Annotations>')


@pytest.fixture
def loop(tmp_path, test_fmus, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return write_loop_ssd(tmp_path / "sys", test_fmus)


def _edit(path, old, new):
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))


CASES = {
    "nested system named as a component": ('<ssd:Elements>',
                                           '<ssd:Elements><ssd:System name="gain"/>',
                                           "element name 'gain' is used twice"),
    "system connector declared twice": (
        '<ssd:System name="loop">',
        f'<ssd:System name="loop"><ssd:Connectors>{REAL_IN}{REAL_IN}</ssd:Connectors>',
        "system 'loop': connector 'x' is declared twice"),
    "system connection": ('startElement="integrator" startConnector="y"',
                          'startConnector="y"', "system 'loop' has no connector 'y'"),
    "signal dictionaries": ('</ssd:Connections>', '</ssd:Connections><ssd:SignalDictionaries>'
                            '<ssd:SignalDictionary name="d"/></ssd:SignalDictionaries>',
                            "signal dictionaries (ssd:SignalDictionaries) are not supported"),
    "signal dictionary reference": (
        '<ssd:Elements>', '<ssd:Elements><ssd:SignalDictionaryReference name="r" '
        'dictionary="d"/>', "element 'r' is a SignalDictionaryReference; only FMU "
        "components are supported"),
    "non-local source": ('source="resources/gain.fmu"',
                         'source="https://example.org/gain.fmu"',
                         "source 'https://example.org/gain.fmu': only local files are "
                         "supported"),
    "non-FMU component": ('<ssd:Component name="gain"',
                          '<ssd:Component type="application/x-ssp-package" name="gain"',
                          "only FMUs (application/x-fmu-sharedlibrary) are supported"),
    "binary connector": ('<ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>',
                         '<ssd:Connector name="u" kind="input"><ssc:Binary/></ssd:Connector>',
                         "connector 'u' is declared Binary in"),
    "OSP step size hint": ('</ssd:ParameterBindings>', f'</ssd:ParameterBindings>{OSP_HINT}',
                           "the OSP annotation on Component 'gain' is not supported"),
    "OSP algorithm attribute": ('baseStepSize="0.1"',
                                'baseStepSize="0.1" startTime="0"',
                                "osp:FixedStepAlgorithm attribute 'startTime' is not "
                                "supported"),
    "binding prefix": ('<ssd:ParameterBinding>', '<ssd:ParameterBinding prefix="g.">',
                       "the prefix attribute is not supported"),
    "binding sourceBase": ('<ssd:ParameterBinding>',
                           '<ssd:ParameterBinding sourceBase="component" source="p.ssv">',
                           "sourceBase='component' is not supported"),
    "binding type": ('<ssd:ParameterBinding>',
                     '<ssd:ParameterBinding type="application/x-other">',
                     "type 'application/x-other' is not supported"),
    "SSP version": (' version="1.0" name="loop"', ' version="3.0" name="loop"',
                    "SSP version '3.0' (the version of SystemStructureDescription) is not "
                    "supported; this reader reads SSP 1.0 and 2.0 files"),
    "enumeration parameter": ('<ssv:Real value="-0.5"/>', '<ssv:Enumeration value="on"/>',
                              "Enumeration parameter values (item names) are not supported"),
    "mapping type": (f'{INLINE_K}</ssd:ParameterBinding>',
                     f'{INLINE_K}<ssd:ParameterMapping type="text/x-other"/>'
                     '</ssd:ParameterBinding>',
                     "ParameterMapping type 'text/x-other' is not supported"),
    "mapping sourceBase": (f'{INLINE_K}</ssd:ParameterBinding>',
                           f'{INLINE_K}<ssd:ParameterMapping sourceBase="component" '
                           'source="m.ssm"/></ssd:ParameterBinding>',
                           "ParameterMapping sourceBase='component' is not supported"),
    "binary parameter": ('<ssv:Real value="-0.5"/>', '<ssv:Binary value="00"/>',
                         "parameter 'k': type Binary is not supported"),
    "declared type": ('<ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>',
                      '<ssd:Connector name="u" kind="input"><ssc:Integer/></ssd:Connector>',
                      "connector 'u' is declared Integer in"),
    "undefined unit": ('<ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>',
                       '<ssd:Connector name="u" kind="input"><ssc:Real unit="furlong"/>'
                       '</ssd:Connector>', "unit 'furlong' is not defined"),
    "other OSP algorithm": ('<osp:FixedStepAlgorithm baseStepSize="0.1"/>',
                            '<osp:VariableStepAlgorithm baseStepSize="0.1"/>',
                            "only the osp:FixedStepAlgorithm is supported"),
    "SSP 2.0 array parameter": ('version="1.0" name="gain_values"><ssv:Parameters>'
                                '<ssv:Parameter name="k"><ssv:Real value="-0.5"/>',
                                'version="2.0" name="gain_values"><ssv:Parameters>'
                                '<ssv:Parameter name="k"><ssv:Real value="-0.5"/>'
                                '<ssc:Dimension size="2"/>',
                                "parameter 'k': array parameters (ssc:Dimension, SSP 2.0) "
                                "are not supported"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_refused_by_name(capsys, loop, case):
    old, new, needle = CASES[case]
    _edit(loop, old, new)
    fails(capsys, ["validate", str(loop)], needle)


def test_unknown_annotation_is_skipped_with_a_note(capsys, loop):
    _edit(loop, '<ssd:Connections>', '<ssd:Annotations><ssc:Annotation type="org.example.x">'
          '<thing/></ssc:Annotation></ssd:Annotations><ssd:Connections>')
    text = loop.read_text()
    # ssd:Annotations of a system come after its connections (SSP 1.0 schema order)
    start = text.index('<ssd:Annotations><ssc:Annotation type="org.example.x">')
    end = text.index('<ssd:Connections>', start)
    block = text[start:end]
    text = text[:start] + text[end:]
    loop.write_text(text.replace('</ssd:Connections>', '</ssd:Connections>' + block, 1))
    assert main(["validate", str(loop)]) == 0
    err = capsys.readouterr().err
    assert "riser-cosim: note:" in err and "'org.example.x'" in err and "skipped" in err
