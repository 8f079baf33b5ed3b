"""ssd:ParameterMapping: names and values of a parameter set mapped onto an FMU's
variables (inline and from an .ssm file), against a reference loop on fmpy's slaves
(libcosim does not read parameter mappings)."""
import numpy as np
import pytest

from ssp.cosim import Settings, Simulation
from ssp.description import load_system
from ssp.errors import UserError
from systems import loop_ssd_text, write_loop_ssd
from test_cosim_typed import Reference

pytestmark = pytest.mark.integration

VALUES = ('<ssd:ParameterValues><ssv:ParameterSet version="1.0" name="gain_values">'
          '<ssv:Parameters>'
          '<ssv:Parameter name="gain_value"><ssv:Real value="-0.25"/></ssv:Parameter>'
          '<ssv:Parameter name="disabled"><ssv:Boolean value="false"/></ssv:Parameter>'
          '<ssv:Parameter name="count"><ssv:Integer value="7"/></ssv:Parameter>'
          '</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>')
ENTRIES = ('<ssm:MappingEntry source="gain_value" target="k">'
           '<ssc:LinearTransformation factor="2" offset="0"/></ssm:MappingEntry>'
           '<ssm:MappingEntry source="disabled" target="on"><ssc:BooleanMappingTransformation>'
           '<ssc:MapEntry source="true" target="false"/>'
           '<ssc:MapEntry source="false" target="true"/>'
           '</ssc:BooleanMappingTransformation></ssm:MappingEntry>'
           '<ssm:MappingEntry source="count" target="n"><ssc:IntegerMappingTransformation>'
           '<ssc:MapEntry source="7" target="3"/></ssc:IntegerMappingTransformation>'
           '</ssm:MappingEntry>')
SSM = ('<?xml version="1.0" encoding="UTF-8"?>\n<ssm:ParameterMapping version="1.0" '
       'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping" '
       f'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">{ENTRIES}'
       '</ssm:ParameterMapping>\n')
INLINE = (f'<ssd:ParameterBinding>{VALUES}<ssd:ParameterMapping>'
          f'<ssm:ParameterMapping version="1.0">{ENTRIES}</ssm:ParameterMapping>'
          '</ssd:ParameterMapping></ssd:ParameterBinding>')
FROM_FILE = (f'<ssd:ParameterBinding>{VALUES}<ssd:ParameterMapping source="gain.ssm"/>'
             '</ssd:ParameterBinding>')


def _loop(tmp_path, test_fmus, binding):
    ssd = write_loop_ssd(tmp_path, test_fmus)
    ssd.write_text(loop_ssd_text(gain_binding=binding).replace(
        'xmlns:osp=', 'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping" '
        'xmlns:osp='))
    (tmp_path / "gain.ssm").write_text(SSM)
    return ssd


@pytest.mark.parametrize("binding", [INLINE, FROM_FILE], ids=["inline", "ssm-file"])
def test_parameter_mapping_against_reference_loop(tmp_path, test_fmus, binding):
    ssd = _loop(tmp_path, test_fmus, binding)
    system = load_system(ssd)
    params = {p.name: p.value for p in system.component("gain").bindings[0].parameters}
    assert params == {"k": -0.5, "on": True, "n": 3}
    with Simulation(system, Settings(algorithm="jacobi")) as sim:
        rec = sim.run()
        assert sim.read("gain", "n") == 3 and sim.read("gain", "on") is True
    ref = Reference({"integrator": test_fmus["integrator"], "gain": test_fmus["gain"]},
                    tmp_path)
    same = float
    rows = ref.run([("integrator", "y", "gain", "u", same), ("gain", "y", "integrator", "u",
                                                             same)],
                   rec.rows - 1, 0.1, ["integrator.y", "gain.y"],
                   params=[("gain", "k", -0.5), ("gain", "on", True), ("gain", "n", 3)])
    for name in ("integrator.y", "gain.y"):
        np.testing.assert_array_equal(rec.column(name), rows[name])
    assert rec.column("integrator.y")[-1] < 0.5  # k = -0.5 made it decay


@pytest.mark.parametrize("edit, message", [
    (('source="7" target="3"', 'source="8" target="3"'),
     "mapping of 'count' to 'n': no mapping entry for the value 7"),
    (('<ssm:MappingEntry source="count"', '<ssm:MappingEntry source="counts"'),
     "mapping entry source 'counts' is not a parameter of"),
    (('IntegerMappingTransformation>', 'EnumerationMappingTransformation>'),
     "EnumerationMappingTransformation of parameter values is not supported"),
])
def test_parameter_mapping_errors(tmp_path, test_fmus, edit, message):
    ssd = _loop(tmp_path, test_fmus, INLINE.replace(*edit))
    with pytest.raises(UserError, match=message):
        load_system(ssd)


def _mapping_error(tmp_path, test_fmus, binding, ssm=None):
    ssd = _loop(tmp_path, test_fmus, binding)
    if ssm is not None:
        (tmp_path / "gain.ssm").write_text(ssm)
    with pytest.raises(UserError) as info:
        load_system(ssd)
    return ssd, str(info.value)


WHERE = "{ssd}: ParameterBinding 1 of 'gain'"
ANNOTATION = ('<ssm:Annotations><ssc:Annotation type="com.opensimulationplatform"><x/>'
              '</ssc:Annotation></ssm:Annotations>')
INT_MAP = ('<ssc:IntegerMappingTransformation><ssc:MapEntry source="7" target="3"/>'
           '</ssc:IntegerMappingTransformation>')


@pytest.mark.parametrize("ssm, message", [
    (SSM.replace("</ssm:ParameterMapping>", "</ssm:Mapping>"),
     "{ssm}: malformed XML at line 2, column"),
    (SSM.replace("ssm:ParameterMapping", "ssm:ParameterMappings"),
     "{ssm}: not an SSP parameter mapping (root element 'ParameterMappings', expected "
     "ssm:ParameterMapping)"),
    (SSM.replace('target="k"', ""), "{ssm}: not valid against the SSP schema"),
    ('<ParameterMapping version="1.0"/>', "{ssm}: not an SSP parameter mapping (root "
     "element 'ParameterMapping', expected ssm:ParameterMapping)"),  # no namespace
    (SSM.replace('target="n"', 'target="k"'),
     "{ssm}: 'k' is the target of two mapping entries (sources 'gain_value' and 'count'); "
     "a name takes one parameter"),
    (SSM.replace('factor="2"', 'factor="x"'), "{ssm}: not valid against the SSP schema"),
])
def test_an_ssm_file_error_names_the_file(tmp_path, test_fmus, ssm, message):
    ssd, error = _mapping_error(tmp_path, test_fmus, FROM_FILE, ssm)
    assert error.startswith(message.format(ssm=tmp_path / "gain.ssm", ssd=ssd)), error


@pytest.mark.parametrize("edit, message", [
    (('source="gain.ssm"', 'source="none.ssm"'), "{dir}/none.ssm: parameter mapping not found"),
    (('source="gain.ssm"', 'source="https://example.org/gain.ssm"'),
     WHERE + ": source 'https://example.org/gain.ssm': only local files are supported"),
    (('source="gain.ssm"', 'source="gain.ssm" sourceBase="component"'),
     WHERE + ": ParameterMapping sourceBase='component' is not supported"),
    (('source="gain.ssm"', 'source="gain.ssm" type="text/plain"'),
     WHERE + ": ParameterMapping type 'text/plain' is not supported"),
    (('<ssd:ParameterMapping source="gain.ssm"/>', '<ssd:ParameterMapping/>'),
     WHERE + ": ParameterMapping has neither a source nor an inline ssm:ParameterMapping"),
])
def test_a_mapping_reference_error_names_the_binding(tmp_path, test_fmus, edit, message):
    ssd, error = _mapping_error(tmp_path, test_fmus, FROM_FILE.replace(*edit))
    assert error == message.format(ssd=ssd, dir=tmp_path), error


@pytest.mark.parametrize("edit, message", [
    (('target="n"', 'target="k"'), "'k' is the target of two mapping entries (sources "
     "'gain_value' and 'count'); a name takes one parameter"),
    ((INT_MAP, '<ssc:LinearTransformation factor="2"/>'),
     "mapping of 'count' to 'n': LinearTransformation needs a Real value, not Integer"),
    ((INT_MAP, '<ssc:BooleanMappingTransformation><ssc:MapEntry source="true" '
      'target="false"/></ssc:BooleanMappingTransformation>'),
     "mapping of 'count' to 'n': BooleanMappingTransformation needs a Boolean value, "
     "not Integer"),
    ((INT_MAP, INT_MAP.replace("</ssc:Integer", '<ssc:MapEntry source="7" target="4"/>'
                                                '</ssc:Integer')),
     "IntegerMappingTransformation maps source value '7' twice"),
    (('factor="2"', 'factor="x"'),
     "not valid against the SSP schema SystemStructureParameterMapping.xsd: ERROR (line {line}, "
     "column 0): Element 'ssc:LinearTransformation', attribute 'factor': 'x' is not a "
     "valid value of the atomic type 'xs:double'."),
    (('</ssm:ParameterMapping>', ANNOTATION + '</ssm:ParameterMapping>'),
     "the OSP annotation on ParameterMapping '' is not supported (only "
     "osp:FixedStepAlgorithm on DefaultExperiment)"),
    (('offset="0"/>', 'offset="0"/>' + ANNOTATION),
     "the OSP annotation on MappingEntry '' is not supported (only osp:FixedStepAlgorithm "
     "on DefaultExperiment)"),
    (('<ssm:MappingEntry source="count"', ANNOTATION + '<ssm:MappingEntry source="count"'),
     "not valid against the SSP schema SystemStructureParameterMapping.xsd: ERROR (line {line}, "
     "column 0): Element 'ssm:MappingEntry': This element is not expected."),
])
def test_an_inline_mapping_error_names_the_binding(tmp_path, test_fmus, edit, message):
    ssd, error = _mapping_error(tmp_path, test_fmus, INLINE.replace(*edit))
    # a schema problem is placed on its line of the .ssd (the mapping's own line)
    line = next(n for n, text in enumerate(ssd.read_text().splitlines(), 1)
                if "<ssm:ParameterMapping" in text)
    message = message.replace("{line}", str(line))
    assert error == f"{WHERE.format(ssd=ssd)} (inline parameter mapping): {message}", error


@pytest.mark.parametrize("binding", [INLINE, FROM_FILE], ids=["inline", "ssm-file"])
def test_a_mapped_parameter_set_keeps_its_order_kinds_name_and_origin(tmp_path, test_fmus,
                                                                      binding):
    """The mapped parameters in the set's order, the linear map with an offset; a
    parameter no entry maps (k0) is not applied (SSP, ParameterMapping: "All parameters
    of the parameter source which are not referenced in a mapping entry will not be
    applied")."""
    binding = binding.replace(
        '<ssv:Parameters>', '<ssv:Parameters><ssv:Parameter name="k0"><ssv:Real value="1.5"/>'
        '</ssv:Parameter>').replace('factor="2" offset="0"', 'factor="2" offset="0.75"')
    ssd = _loop(tmp_path, test_fmus, binding)
    (tmp_path / "gain.ssm").write_text(SSM.replace('offset="0"', 'offset="0.75"'))
    pset = load_system(ssd).component("gain").bindings[0]
    assert [(p.name, p.kind, p.value) for p in pset.parameters] == [
        ("k", "Real", 0.25), ("on", "Boolean", True), ("n", "Integer", 3)]
    assert (pset.name, pset.origin, pset.source) == (
        "gain_values", f"{ssd} (inline parameter set 'gain_values')", None)


def test_a_mapped_parameter_set_from_a_file_keeps_its_file_as_origin_and_source(tmp_path,
                                                                               test_fmus):
    values = VALUES.replace("<ssd:ParameterValues>", "").replace("</ssd:ParameterValues>", "")
    (tmp_path / "gain.ssv").write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n' + values.replace(
            '<ssv:ParameterSet version="1.0"', '<ssv:ParameterSet version="1.0" xmlns:ssv='
            '"http://ssp-standard.org/SSP1/SystemStructureParameterValues"'))
    ssd = _loop(tmp_path, test_fmus, '<ssd:ParameterBinding source="gain.ssv">'
                '<ssd:ParameterMapping source="gain.ssm"/></ssd:ParameterBinding>')
    pset = load_system(ssd).component("gain").bindings[0]
    assert [(p.name, p.value) for p in pset.parameters] == [("k", -0.5), ("on", True), ("n", 3)]
    ssv = str(tmp_path / "gain.ssv")
    assert (pset.name, pset.origin, pset.source) == ("gain_values", ssv, ssv)
