"""SSP 2.0 files: validated against the SSP 2.0 schemas (shipped in
ssp/description/schema/2.0), other versions refused by name; parameter values with units
converted into the variable's unit; one mapping source on several targets; OMSimulator's
step-size annotation; messages that name a file of an .ssp as ``archive.ssp!entry``."""
import logging
import shutil
import zipfile

import pytest

from omsimulator import needs_omsimulator, pack
from ssp.cosim import Settings, Simulation
from ssp.description import load_system, read_interfaces, read_ssv, ssd
from ssp.description.plans import resolve_parameters
from ssp.errors import UserError

NS = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
      'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
      'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
      'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"')
SSV_NS = ('xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
          'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"')
SSM_NS = ('xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
          'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"')
KM = '<ssc:Unit name="km"><ssc:BaseUnit m="1" factor="1000"/></ssc:Unit>'
SECOND = '<ssc:Unit name="s"><ssc:BaseUnit s="1"/></ssc:Unit>'


def system_text(version="2.0", binding="", k_unit="m", x0_unit="m", root_extra="",
                system_extra=""):
    """A loop (integrator -> gain -> integrator) of the test FMUs whose parameter
    connectors gain.k and integrator.x0 declare units (defined in ssd:Units), with
    ``binding`` (an ssd:ParameterBinding) on the system."""
    def unit(name):
        return f' unit="{name}"' if name else ""
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {NS} version="{version}" name="loop">
  <ssd:System name="loop">
    {f"<ssd:ParameterBindings>{binding}</ssd:ParameterBindings>" if binding else ""}
    <ssd:Elements>
      <ssd:Component name="integrator" source="resources/integrator.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="x0" kind="parameter"><ssc:Real{unit(x0_unit)}/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
      <ssd:Component name="gain" source="resources/gain.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="k" kind="parameter"><ssc:Real{unit(k_unit)}/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
  <ssd:Connection startElement="integrator" startConnector="y" endElement="gain" endConnector="u"/>
  <ssd:Connection startElement="gain" startConnector="y" endElement="integrator" endConnector="u"/>
    </ssd:Connections>
    {system_extra}
  </ssd:System>
  <ssd:Units>
    <ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit>
    {SECOND}
  </ssd:Units>
  <ssd:DefaultExperiment startTime="0" stopTime="0.5"/>
  {root_extra}
</ssd:SystemStructureDescription>
'''


def values(params, units="", version="2.0"):
    """An inline ssv:ParameterSet binding: ``params`` {name: value element}."""
    body = "".join(f'<ssv:Parameter name="{n}">{v}</ssv:Parameter>' for n, v in params.items())
    units = f"<ssv:Units>{units}</ssv:Units>" if units else ""
    return (f'<ssv:ParameterSet version="{version}" name="values"><ssv:Parameters>{body}'
            f'</ssv:Parameters>{units}</ssv:ParameterSet>')


def binding(params, units="", mapping=""):
    mapping = (f'<ssd:ParameterMapping><ssm:ParameterMapping version="2.0">{mapping}'
               '</ssm:ParameterMapping></ssd:ParameterMapping>') if mapping else ""
    return (f'<ssd:ParameterBinding><ssd:ParameterValues>{values(params, units)}'
            f'</ssd:ParameterValues>{mapping}</ssd:ParameterBinding>')


def write(folder, text, fmus):
    (folder / "resources").mkdir(exist_ok=True)
    for name in ("integrator", "gain"):
        shutil.copy2(fmus[name], folder / "resources" / f"{name}.fmu")
    path = folder / "SystemStructure.ssd"
    path.write_text(text)
    return path


def plan(path):
    system = load_system(path)
    interfaces = read_interfaces(system)
    return {(c, var.name): value for c, items in
            resolve_parameters(system, interfaces, []).items() for var, value in items}


def error(call, *args):
    with pytest.raises(UserError) as info:
        call(*args)
    message = str(info.value)
    assert "\n" not in message and "Traceback" not in message
    return message


# -- versions and schemas ------------------------------------------------------------

def test_a_version_2_0_system_runs(tmp_path, test_fmus):
    path = write(tmp_path, system_text(binding=binding(
        {"gain.k": '<ssv:Float64 value="-0.5"/>', "integrator.x0": '<ssv:Real value="1"/>'})),
        test_fmus)
    with Simulation(load_system(path), Settings(step=0.1)) as sim:
        rec = sim.run()
        assert sim.read("gain", "k") == -0.5
    assert rec.column("integrator.y")[0] == 1.0


def test_the_schema_of_the_file_s_version_applies(tmp_path, test_fmus):
    """kind="structuralParameter" is SSP 2.0: valid in a 2.0 file, a schema error (one
    line, naming the 1.0 schema) in a 1.0 file."""
    text = system_text().replace('name="x0" kind="parameter"',
                                 'name="x0" kind="structuralParameter"')
    path = write(tmp_path, text, test_fmus)
    assert load_system(path).component("integrator").connectors[2].kind == \
        "structuralParameter"
    path.write_text(text.replace('version="2.0" name="loop"', 'version="1.0" name="loop"'))
    message = error(load_system, path)
    assert message.startswith(
        f"{path}: not valid against the SSP schema SystemStructureDescription.xsd: ERROR "
        f"(line 10, column 0): Element 'ssd:Connector', attribute 'kind': [facet "
        f"'enumeration'] The value 'structuralParameter' is not an element of the set"), \
        message


def test_a_schema_error_in_a_2_0_file_is_one_line(tmp_path, test_fmus):
    path = write(tmp_path, system_text().replace(' endConnector="u"/>', '/>', 1), test_fmus)
    assert error(load_system, path) == (
        f"{path}: not valid against the SSP 2.0 schema SystemStructureDescription.xsd: "
        f"ERROR (line 22, column 0): Element 'ssd:Connection': The attribute "
        f"'endConnector' is required but missing.")


@pytest.mark.parametrize("version", ["3.0", "2.1", "0.9", "2"])
def test_another_version_is_refused_naming_it(tmp_path, test_fmus, version):
    path = write(tmp_path, system_text(version=version), test_fmus)
    assert error(load_system, path) == (
        f"{path}: SSP version '{version}' (the version of SystemStructureDescription) is "
        f"not supported; this reader reads SSP 1.0 and 2.0 files")


def test_another_version_of_an_ssv_or_ssm_file_is_refused_naming_it(tmp_path, test_fmus):
    ssv = tmp_path / "p.ssv"
    ssv.write_text(f'<ssv:ParameterSet {SSV_NS} version="3.0" name="p"><ssv:Parameters/>'
                   '</ssv:ParameterSet>')
    assert error(read_ssv, ssv) == (f"{ssv}: SSP version '3.0' (the version of "
                                    f"ParameterSet) is not supported; this reader reads "
                                    f"SSP 1.0 and 2.0 files")
    ssv.write_text(ssv.read_text().replace('"3.0"', '"2.0"'))
    (tmp_path / "m.ssm").write_text(f'<ssm:ParameterMapping {SSM_NS} version="3.0"/>')
    text = system_text(binding='<ssd:ParameterBinding source="p.ssv"><ssd:ParameterMapping '
                               'source="m.ssm"/></ssd:ParameterBinding>')
    path = write(tmp_path, text, test_fmus)
    assert error(load_system, path) == (
        f"{tmp_path / 'm.ssm'}: SSP version '3.0' (the version of ParameterMapping) is not "
        f"supported; this reader reads SSP 1.0 and 2.0 files")


@pytest.mark.parametrize("kind, text, message", [
    ("Int8", '<ssv:Int8 value="127"/>', None),
    ("Int8", '<ssv:Int8 value="128"/>', "'128' is not a valid value of the atomic type "
     "'xs:byte'"),
    ("UInt16", '<ssv:UInt16 value="-1"/>', "is not a valid value of the atomic type"),
    ("Float32", '<ssv:Float32 value="0.25"/>', None),
    ("String", '<ssv:String><ssv:Value value="a"/></ssv:String>',
     "array values (ssv:String/ssv:Value, SSP 2.0) are not supported"),
    ("Real", '<ssv:Real value="1"/><ssc:Dimension size="2"/>',
     "array parameters (ssc:Dimension, SSP 2.0) are not supported"),
])
def test_ssp_2_0_value_types(tmp_path, kind, text, message):
    ssv = tmp_path / "p.ssv"
    ssv.write_text(f'<ssv:ParameterSet {SSV_NS} version="2.0" name="p"><ssv:Parameters>'
                   f'<ssv:Parameter name="x">{text}</ssv:Parameter></ssv:Parameters>'
                   '</ssv:ParameterSet>')
    if message is None:
        (p,) = read_ssv(ssv).parameters
        assert (p.kind, p.value) == ({"Int8": "Integer"}.get(kind, "Real"),
                                     {"Int8": 127}.get(kind, 0.25))
    else:
        assert message in error(read_ssv, ssv)


@pytest.mark.parametrize("edit, message", [
    (('<ssc:Real unit="m"/></ssd:Connector>',
      '<ssc:Real unit="m"/><ssc:Dimension size="3"/></ssd:Connector>'),
     "connector 'x0': array connectors (ssc:Dimension, SSP 2.0) are not supported"),
    (('endConnector="u"/>', 'endConnector="u" startIndices="1"/>'),
     "connection integrator.y -> gain.u: startIndices (connections of array elements, "
     "SSP 2.0) are not supported"),
    (('<ssc:Real/></ssd:Connector>', '<ssc:Clock/></ssd:Connector>'),
     "connector 'u' is of type Clock; Clock connectors are not supported"),
    (('source="resources/gain.fmu"',
      'source="resources/gain.fmu" implementation="ScheduledExecution"'),
     "component 'gain': implementation 'ScheduledExecution' is not supported"),
])
def test_what_ssp_2_0_adds_and_the_master_does_not_implement_is_refused(tmp_path, test_fmus,
                                                                       edit, message):
    path = write(tmp_path, system_text().replace(*edit, 1), test_fmus)
    assert message in error(load_system, path)


def test_ssp_2_0_connector_types_are_read_by_family(tmp_path, test_fmus):
    path = write(tmp_path, system_text().replace('<ssc:Real/></ssd:Connector>',
                                                 '<ssc:Float64/></ssd:Connector>'), test_fmus)
    system = load_system(path)
    assert {c.type for c in system.component("gain").connectors} == {"Real"}
    with Simulation(system, Settings(step=0.1)) as sim:
        sim.run()


# -- parameter values with units -------------------------------------------------------

def test_a_value_in_km_sets_a_variable_in_m(tmp_path, test_fmus):
    """1.5 km is 1.5 * 1000 / 1 = 1500 m; 0.25 km into x0 declared without unit (the FMU
    gives none either): set as given."""
    path = write(tmp_path, system_text(x0_unit="", binding=binding(
        {"gain.k": '<ssv:Real value="1.5" unit="km"/>',
         "integrator.x0": '<ssv:Float64 value="0.25" unit="km"/>'}, KM)), test_fmus)
    assert plan(path) == {("gain", "k"): 1500.0, ("integrator", "x0"): 0.25}
    with Simulation(load_system(path), Settings(step=0.1)) as sim:
        sim.initialize()
        assert sim.read("gain", "k") == 1500.0


def test_a_value_in_the_variable_s_own_unit_is_unchanged(tmp_path, test_fmus):
    path = write(tmp_path, system_text(binding=binding(
        {"gain.k": '<ssv:Real value="0.1" unit="m"/>'},
        '<ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit>')), test_fmus)
    assert plan(path) == {("gain", "k"): 0.1}


def test_an_offset_unit_converts_by_factor_and_offset(tmp_path, test_fmus):
    """20 degC into K: (1 * 20 + 273.15 - 0) / 1."""
    units = ('<ssc:Unit name="K"><ssc:BaseUnit K="1"/></ssc:Unit>'
             '<ssc:Unit name="degC"><ssc:BaseUnit K="1" offset="273.15"/></ssc:Unit>')
    text = system_text(k_unit="K", binding=binding(
        {"gain.k": '<ssv:Real value="20" unit="degC"/>'}, units)).replace(
        SECOND, SECOND + '<ssc:Unit name="K"><ssc:BaseUnit K="1"/></ssc:Unit>')
    assert plan(write(tmp_path, text, test_fmus)) == {("gain", "k"): 20 + 273.15}


def test_incompatible_units_are_refused_by_name(tmp_path, test_fmus):
    path = write(tmp_path, system_text(binding=binding(
        {"gain.k": '<ssv:Real value="2" unit="s"/>'}, SECOND)), test_fmus)
    assert error(plan, path) == (
        f"{path} (inline parameter set 'values'): parameter 'k' (component 'gain'): unit "
        f"'s' (s) cannot be converted to 'm' (m)")


def test_a_unit_the_set_does_not_define_converts_nothing_with_a_note(tmp_path, test_fmus,
                                                                     caplog):
    path = write(tmp_path, system_text(binding=binding(
        {"gain.k": '<ssv:Real value="2" unit="[m]"/>'}, KM)), test_fmus)
    with caplog.at_level(logging.INFO, logger="ssp"):
        assert plan(path) == {("gain", "k"): 2.0}
    assert any("unit '[m]' of 1 parameter value (parameter 'gain.k') is not defined in "
               "the parameter set's ssv:Units; those values are set as given" in r.getMessage()
               for r in caplog.records)


def test_a_mapped_value_keeps_its_unit_and_a_linear_map_of_it_is_refused(tmp_path,
                                                                         test_fmus):
    params = {"len": '<ssv:Real value="2" unit="km"/>'}
    path = write(tmp_path, system_text(binding=binding(
        params, KM, '<ssm:MappingEntry source="len" target="gain.k"/>')), test_fmus)
    assert plan(path) == {("gain", "k"): 2000.0}
    linear = ('<ssm:MappingEntry source="len" target="gain.k">'
              '<ssc:LinearTransformation factor="3"/></ssm:MappingEntry>')
    path.write_text(system_text(binding=binding(params, KM, linear)))
    assert error(load_system, path).endswith(
        "mapping of 'len' to 'gain.k': a LinearTransformation of a value with a unit "
        "('km') is not supported; give suppressUnitConversion=\"true\" or the value "
        "without unit")
    suppressed = linear.replace('target="gain.k"',
                                'target="gain.k" suppressUnitConversion="true"')
    path.write_text(system_text(binding=binding(params, KM, suppressed)))
    assert plan(path) == {("gain", "k"): 6.0}


# -- parameter mappings ----------------------------------------------------------------

def test_one_mapping_source_on_two_targets(tmp_path, test_fmus, caplog):
    """SSP: an implementation can map the same parameter to several names. g = 0.5 sets
    gain.k as it is and integrator.x0 through 2 g + 1; 'unused' is mapped by no entry and
    is not applied; an entry with an empty source maps nothing."""
    mapping = ('<ssm:MappingEntry source="g" target="gain.k"/>'
               '<ssm:MappingEntry source="" target="gain.n"/>'
               '<ssm:MappingEntry source="g" target="integrator.x0">'
               '<ssc:LinearTransformation factor="2" offset="1"/></ssm:MappingEntry>')
    path = write(tmp_path, system_text(binding=binding(
        {"g": '<ssv:Real value="0.5"/>', "unused": '<ssv:Real value="9"/>'},
        mapping=mapping)), test_fmus)
    with caplog.at_level(logging.INFO, logger="ssp"):
        assert plan(path) == {("gain", "k"): 0.5, ("integrator", "x0"): 2.0}
    notes = [r.getMessage() for r in caplog.records]
    assert any("1 mapping entry with an empty source maps no parameter (target 'gain.n' "
               "keeps its value)" in n for n in notes), notes
    assert any("1 parameter no mapping entry maps is not applied ('unused')" in n
               for n in notes), notes
    with Simulation(load_system(path), Settings(step=0.1)) as sim:
        rec = sim.run()
        assert (sim.read("gain", "k"), sim.read("gain", "n")) == (0.5, 3)  # n: FMU's
    assert rec.column("integrator.y")[0] == 2.0


def test_two_sources_on_one_target_are_refused(tmp_path, test_fmus):
    mapping = ('<ssm:MappingEntry source="g" target="gain.k"/>'
               '<ssm:MappingEntry source="h" target="gain.k"/>')
    path = write(tmp_path, system_text(binding=binding(
        {"g": '<ssv:Real value="0.5"/>', "h": '<ssv:Real value="1"/>'}, mapping=mapping)),
        test_fmus)
    assert error(load_system, path).endswith(
        "(inline parameter mapping): 'gain.k' is the target of two mapping entries "
        "(sources 'g' and 'h'); a name takes one parameter")


# -- OMSimulator's annotations ----------------------------------------------------------

def oms(content):
    return ('<ssd:Annotations><ssc:Annotation type="org.openmodelica"><oms:Annotations '
            'xmlns:oms="urn:oms"><oms:SimulationInformation>'
            f'{content}</oms:SimulationInformation></oms:Annotations></ssc:Annotation>'
            '</ssd:Annotations>')


def test_omsimulator_step_size_where_the_default_experiment_gives_none(tmp_path, test_fmus,
                                                                       caplog):
    text = system_text(system_extra=oms(
        '<oms:FixedStepMaster description="oms-ma" stepSize="0.125" '
        'relativeTolerance="0.0001"/>'))
    path = write(tmp_path, text, test_fmus)
    with caplog.at_level(logging.INFO, logger="ssp"):
        system = load_system(path)
    assert (system.experiment.step_size, system.experiment.stop_time) == (0.125, 0.5)
    notes = [(r.name, r.getMessage()) for r in caplog.records]
    assert ("ssp.description.ssd", f"{path}: step size 0.125 s from OMSimulator's "
            "oms:FixedStepMaster (org.openmodelica annotation on System 'loop'): "
            "ssd:DefaultExperiment gives none") in notes
    assert any("oms:FixedStepMaster relativeTolerance skipped" in n for _, n in notes)
    with Simulation(system, Settings()) as sim:
        assert sim.run().rows == 5  # 0 .. 0.5 s by 0.125 s


@pytest.mark.parametrize("content, message", [
    ('<oms:VariableStepSolver description="cvode"/>',
     "OMSimulator annotation on System 'loop': oms:VariableStepSolver is not supported "
     "(only oms:FixedStepMaster, whose stepSize the master uses)"),
    ('<oms:FixedStepMaster stepSize="x"/>',
     "OMSimulator annotation on System 'loop': oms:FixedStepMaster stepSize='x' is not a "
     "number"),
])
def test_an_omsimulator_annotation_the_master_does_not_act_on_is_refused(tmp_path,
                                                                       test_fmus, content,
                                                                       message):
    path = write(tmp_path, system_text(system_extra=oms(content)), test_fmus)
    assert error(load_system, path) == f"{path}: {message}"


# -- messages about archives ------------------------------------------------------------

@needs_omsimulator
def test_a_message_names_the_archive_and_its_entry(tmp_path):
    archive = pack("LinearTransformation3", tmp_path)
    broken = tmp_path / "broken.ssp"
    with zipfile.ZipFile(archive) as source, zipfile.ZipFile(broken, "w") as target:
        for info in source.infolist():
            data = source.read(info)
            if info.filename == "resources/mappedParameter1.ssv":
                data = data.replace(b'value="2.0"/>', b'value="two"/>', 1)
            target.writestr(info, data)
    message = error(load_system, broken)
    assert message.startswith(f"{broken}!resources/mappedParameter1.ssv: not valid against "
                              f"the SSP 2.0 schema SystemStructureParameterValues.xsd"), message
    assert "riser_ssp_" not in message


@needs_omsimulator
def test_a_missing_fmu_of_an_archive_is_named_without_build_advice(tmp_path):
    from ssp.cli import error_line

    archive = pack("LinearTransformation", tmp_path)
    without = tmp_path / "without.ssp"
    with zipfile.ZipFile(archive) as source, zipfile.ZipFile(without, "w") as target:
        for info in source.infolist():
            if info.filename != "resources/Gain.fmu":
                target.writestr(info, source.read(info))
    system = load_system(without)
    with pytest.raises(UserError) as info:
        read_interfaces(system)
    assert error_line(info.value) == (f"component 'Gain1': FMU not found: "
                                      f"{without}!resources/Gain.fmu (source "
                                      f"'resources/Gain.fmu')")


def test_an_archive_file_is_named_archive_bang_entry(tmp_path, test_fmus):
    folder = tmp_path / "sys"
    folder.mkdir()
    write(folder, system_text(version="2.0").replace(' endConnector="u"/>', '/>', 1),
          test_fmus)
    archive = tmp_path / "loop.ssp"
    with zipfile.ZipFile(archive, "w") as z:
        for path in folder.rglob("*"):
            z.write(path, path.relative_to(folder).as_posix())
    message = error(load_system, archive)
    assert message.startswith(f"{archive}!SystemStructure.ssd: not valid against the SSP "
                              f"2.0 schema"), message
    assert ssd.ssd_path(archive).parent.name.startswith("riser_ssp_")


def test_metadata_and_signatures_are_skipped_with_a_note(tmp_path, caplog):
    ssv = tmp_path / "p.ssv"
    ssv.write_text(f'<ssv:ParameterSet {SSV_NS} version="2.0" name="p"><ssv:Parameters>'
                   '<ssv:Parameter name="x"><ssv:Real value="1"/></ssv:Parameter>'
                   '</ssv:Parameters><ssc:MetaData kind="general" type="text/plain" '
                   'source="about.txt"/></ssv:ParameterSet>')
    with caplog.at_level(logging.INFO, logger="ssp"):
        assert [p.value for p in read_ssv(ssv).parameters] == [1.0]
    assert [r.getMessage() for r in caplog.records] == [
        f"{ssv}: 1 ssc:MetaData element skipped (information the run does not use)"]
