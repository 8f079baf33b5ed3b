"""Model descriptions checked on load: a unit whose BaseUnit factor or offset is not a
finite number, two variables of one name, a value reference that is invalid or not
unique, a causality that does not go with its variability, a start value its type
cannot hold; each a one-line error naming the component, the FMU and the variable."""
import zipfile

import pytest

from ssp.description.interface import read_interface
from ssp.description.model import Component
from ssp.errors import UserError

HEAD = '''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="{version}" modelName="probe" {guid}>
  <CoSimulation modelIdentifier="probe"/>
'''
FMI2 = HEAD.format(version="2.0", guid='guid="{probe}"') + '''  <UnitDefinitions>
    <Unit name="km/h"><BaseUnit m="1" s="-1" factor="{factor}" offset="{offset}"/></Unit>
  </UnitDefinitions>
  <ModelVariables>
    <ScalarVariable name="x" valueReference="1" causality="output"><Real unit="km/h"/>
      </ScalarVariable>
    {variables}
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1"/></Outputs></ModelStructure>
</fmiModelDescription>
'''
FMI3 = HEAD.format(version="3.0", guid='instantiationToken="{probe}"') + '''  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="x" valueReference="1" causality="output"/>
    {variables}
  </ModelVariables>
  <ModelStructure><Output valueReference="1"/></ModelStructure>
</fmiModelDescription>
'''


def _read(tmp_path, text, name="probe"):
    path = tmp_path / f"{name}.fmu"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("modelDescription.xml", text)
    return read_interface(Component("c", path, f"resources/{name}.fmu")), path


def _fmi2(variables="", factor="3.6", offset="0"):
    return FMI2.replace("{variables}", variables).replace("{factor}", factor) \
        .replace("{offset}", offset)


def _refused(tmp_path, text):
    with pytest.raises(UserError) as info:
        _read(tmp_path, text)
    return str(info.value), str(tmp_path / "probe.fmu")


def test_a_valid_description_is_read(tmp_path):
    fmu, _ = _read(tmp_path, _fmi2())
    assert list(fmu.variables) == ["x"] and fmu.units["km/h"].factor == 3.6


@pytest.mark.parametrize("factor, offset", [("NaN", "0"), ("INF", "0"), ("1", "NaN"),
                                            ("1", "-INF"), ("0", "0")])
def test_an_fmu_unit_that_turns_values_into_nan_is_refused(tmp_path, factor, offset):
    message, path = _refused(tmp_path, _fmi2(factor=factor, offset=offset))
    assert message == (f"component 'c': {path}: unit 'km/h': BaseUnit factor "
                       f"{float(factor)!r} and offset {float(offset)!r} must be finite, the "
                       f"factor not 0")


def _scalar(name, vr, body, attributes=""):
    return (f'<ScalarVariable name="{name}" valueReference="{vr}" {attributes}>{body}'
            f'</ScalarVariable>')


K = _scalar("k", 2, '<Real start="1"/>', 'causality="parameter" variability="tunable"')


@pytest.mark.parametrize("variables, problem", [
    (_scalar("x", 2, '<Real start="0"/>', 'causality="input"'),
     'The variable name "x" (line 10) is not unique.'),
    (_scalar("on", 3, '<Boolean/>', 'causality="output" variability="continuous"'),
     'The variable "on" (line 10) is of type Boolean and must have variability != '
     '"continuous".'),
    (_scalar("k", 2, '<Real start="1"/>',
             'causality="parameter" variability="fixed" initial="approx"'),
     'The combination causality="parameter" and variability="fixed" in variable "k" '
     '(line 10) is not allowed.'),
    (_scalar("k", 2, '<Real start="1"/>', 'causality="output" initial="calculated"'),
     'The variable "k" (line 10) has initial="calculated" but provides a start value.'),
])
def test_fmpys_rules_are_applied_on_load(tmp_path, variables, problem):
    message, path = _refused(tmp_path, _fmi2(variables))
    assert message == f"component 'c': {path}: invalid model description: {problem}"


@pytest.mark.parametrize("variables, problem", [
    (_scalar("k", -1, '<Real start="1"/>', 'causality="parameter" variability="tunable"'),
     "variable 'k' has the value reference -1 (an unsigned 32-bit integer is required)"),
    (_scalar("k", 2**32, '<Real start="1"/>', 'causality="parameter" variability="tunable"'),
     "variable 'k' has the value reference 4294967296 (an unsigned 32-bit integer is "
     "required)"),
    (K + _scalar("k2", 2, '<Real start="2"/>', 'causality="parameter" variability="tunable"'),
     "variables 'k' and 'k2' share the Real value reference 2, and both give a start "
     "value"),
    (_scalar("n", 2, '<Integer start="2147483648"/>', 'causality="parameter" '
             'variability="fixed"'),
     "variable 'n': start value: '2147483648' is outside the 32-bit Integer range "
     "(-2147483648 to 2147483647)"),
    (_scalar("n", 2, '<Integer start="1.5"/>', 'causality="parameter" variability="fixed"'),
     "variable 'n': start value: '1.5' is not an integer"),
    (_scalar("k", 2, '<Real start="NaN"/>', 'causality="parameter" variability="fixed"'),
     "variable 'k': start value: nan is not a finite number"),
    (_scalar("on", 2, '<Boolean start="yes"/>', 'causality="parameter" variability="fixed"'),
     "variable 'on': start value: 'yes' is not a boolean (true/false/1/0)"),
])
def test_value_references_and_start_values_are_checked_on_load(tmp_path, variables,
                                                                 problem):
    message, path = _refused(tmp_path, _fmi2(variables))
    assert message == f"component 'c': {path}: invalid model description: {problem}"


def test_aliases_and_infinite_real_starts_are_valid(tmp_path):
    alias = K + _scalar("k_alias", 2, '<Real/>', 'causality="parameter" '
                        'variability="tunable"')
    bounds = _scalar("top", 3, '<Real start="INF"/>', 'causality="parameter" '
                     'variability="fixed"')
    fmu, _ = _read(tmp_path, _fmi2(alias + bounds))
    assert [v.vr for v in fmu.variables.values()] == [1, 2, 2, 3]


def test_fmi3_value_references_are_unique(tmp_path):
    text = FMI3.replace("{variables}", '<Float64 name="k" valueReference="1" '
                        'causality="parameter" variability="tunable" start="1"/>')
    message, path = _refused(tmp_path, text)
    assert message == (f"component 'c': {path}: invalid model description: Variable \"k\" "
                       f"(line 7) has the same value reference as variable \"x\" (line 6).")


def test_a_system_with_two_variables_of_one_name_does_not_run(tmp_path, test_fmus,
                                                               capsys, monkeypatch):
    """The gain FMU with a second 'y' (an input before the output): refused on load,
    where it ran and recorded the wrong variable."""
    from ssp.cli import main
    from systems import write_loop_ssd
    monkeypatch.chdir(tmp_path)
    loop = write_loop_ssd(tmp_path / "sys", test_fmus)
    gain = tmp_path / "sys" / "resources" / "gain.fmu"
    with zipfile.ZipFile(gain) as archive:
        members = {i.filename: archive.read(i) for i in archive.infolist()}
    text = members["modelDescription.xml"].decode()
    first = text.index("<ScalarVariable")
    twin = ('<ScalarVariable name="y" valueReference="999" causality="input">'
            '<Real start="0"/></ScalarVariable>\n    ')
    members["modelDescription.xml"] = (text[:first] + twin + text[first:]).encode()
    with zipfile.ZipFile(gain, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    status = main(["run", str(loop), "--out", "out.csv"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1, err
    assert "gain.fmu: invalid model description: The variable name \"y\"" in err[0]
    assert "is not unique" in err[0]
    assert not (tmp_path / "out.csv").exists()


def test_a_display_unit_fmpys_validator_trips_on_is_no_crash(tmp_path):
    """fmpy's validate_model_description raises KeyError on a display unit of a unit
    the FMU does not define; the other checks still apply."""
    shown = _scalar("v", 5, '<Real unit="m/s" displayUnit="km/h" start="0"/>',
                    'causality="input"')
    fmu, _ = _read(tmp_path, _fmi2(shown))
    assert fmu.variables["v"].unit == "m/s"
    twice = shown + _scalar("v", 6, '<Real start="0"/>', 'causality="input"')
    message, path = _refused(tmp_path, _fmi2(twice))
    assert message == (f"component 'c': {path}: invalid model description: The variable name "
                       f"\"v\" (line 10) is not unique.")
