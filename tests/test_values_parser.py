"""One way to read a value: a parameter value from --param, an .ssv, an .ssm mapping or a
scenario meets the same rules for each FMI type (ssp.description.values), and every
factor, offset and step read from an .ssd, .ssv or .ssm is a finite number."""
import json

import pytest

from ssp.description import ssd
from ssp.description.interface import Variable
from ssp.description.types import RANGES
from ssp.description.values import coerce, convert, number
from ssp.errors import UserError
from systems import write_loop_ssd
from test_cli_errors import fails

def _var(kind, items=None):
    return Variable("v", 1, kind, "parameter", "tunable", None, items=items)


# -- the rules, type by type ------------------------------------------------------------

@pytest.mark.parametrize("value, given", [
    (0.25, "Real"), (1.0, "Real"), (1, "Integer"), ("true", "String")])
def test_no_typed_value_of_another_family_sets_a_boolean(value, given):
    with pytest.raises(UserError) as info:
        coerce(value, _var("Boolean"), "x.ssv: parameter 'on'", given)
    assert str(info.value) == (f"x.ssv: parameter 'on': an ssv:{given} value ({value!r}) "
                               f"cannot set a Boolean variable")


@pytest.mark.parametrize("value", [0.25, 1.0, 2, -1, "0.25", "yes", None])
def test_an_untyped_value_that_is_not_true_false_1_or_0_is_not_a_boolean(value):
    with pytest.raises(UserError) as info:
        coerce(value, _var("Boolean"), "--param gain.on=x")
    assert str(info.value) == f"--param gain.on=x: {value!r} is not a boolean (true/false/1/0)"


@pytest.mark.parametrize("kind", ["Real", "Float64", "Integer", "Int8", "UInt64",
                                  "Enumeration"])
def test_a_boolean_sets_no_number(kind):
    with pytest.raises(UserError, match="cannot set a"):
        coerce(True, _var(kind), "x.ssv: parameter 'k'", "Boolean")
    with pytest.raises(UserError, match=r"True is a boolean, not (a number|an integer)"):
        coerce(True, _var(kind), "scenario")


@pytest.mark.parametrize("kind", sorted(RANGES))
def test_every_integer_type_takes_its_whole_range_and_nothing_beyond(kind):
    low, high = RANGES[kind]
    assert convert(str(low), kind, "w") == low and convert(high, kind, "w") == high
    for outside in (low - 1, high + 1):
        with pytest.raises(UserError, match=f"is outside the {(high - low).bit_length()}-bit "
                                            f"{kind} range"):
            convert(str(outside), kind, "w")


def test_fmi2_integer_is_int32():
    assert RANGES["Integer"] == RANGES["Int32"] == (-2**31, 2**31 - 1)


def test_an_enumeration_takes_an_item_by_value_or_by_name():
    items = {"off": 10, "slow": 20}
    assert coerce("slow", _var("Enumeration", items), "w") == 20
    assert coerce(" off ", _var("Enumeration", items), "w") == 10
    assert coerce("20", _var("Enumeration", items), "w") == 20
    with pytest.raises(UserError, match="'fast' is not an integer"):
        coerce("fast", _var("Enumeration", items), "w")


@pytest.mark.parametrize("text", ["1_000", "0x10", "1e", "٣", "--1", ""])
def test_only_decimal_text_is_a_number(text):
    with pytest.raises(UserError, match="is not a number"):
        convert(text, "Real", "w")
    with pytest.raises(UserError, match="is not an integer"):
        convert(text, "Int64", "w")


@pytest.mark.parametrize("text", ["NaN", "INF", "-INF", "1e999"])
def test_a_factor_or_step_must_be_finite(text):
    with pytest.raises(UserError) as info:
        number(text, "x.ssd: LinearTransformation factor")
    assert str(info.value) == f"x.ssd: LinearTransformation factor={text!r} is not a finite number"
    assert number(" 2.5e-1 ", "w") == 0.25


# -- every source, the same rules ----------------------------------------------------------

SSV = '''<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    version="1.0" name="values"><ssv:Parameters>
  <ssv:Parameter name="{name}"><ssv:{kind} value="{value}"/></ssv:Parameter>
</ssv:Parameters></ssv:ParameterSet>
'''


def test_an_ssv_real_is_finite(tmp_path):
    path = tmp_path / "x.ssv"
    path.write_text(SSV.format(name="k", kind="Real", value="NaN"))
    with pytest.raises(UserError) as info:
        ssd.read_ssv(path)
    assert str(info.value) == f"{path}: parameter 'k': nan is not a finite number"


@pytest.fixture
def loop(tmp_path, test_fmus, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return write_loop_ssd(tmp_path / "sys", test_fmus)


def _bind(path, inner):
    """The loop with the gain's inline parameter set replaced by ``inner`` parameters."""
    text = path.read_text()
    old = '<ssv:Parameter name="k"><ssv:Real value="-0.5"/></ssv:Parameter>'
    assert old in text
    path.write_text(text.replace(old, inner, 1))


def test_an_ssv_real_bound_to_a_boolean_is_refused_like_a_param(loop, capsys):
    fails(capsys, ["run", str(loop), "--out", "out.csv", "--param", "gain.on=0.25"],
          "--param gain.on=0.25: '0.25' is not a boolean (true/false/1/0)")
    _bind(loop, '<ssv:Parameter name="on"><ssv:Real value="0.25"/></ssv:Parameter>')
    fails(capsys, ["run", str(loop), "--out", "out.csv"], "parameter 'on' (component 'gain'): "
          "an ssv:Real value (0.25) cannot set a Boolean variable")


def test_an_ssv_boolean_bound_to_a_real_is_refused(loop, capsys):
    _bind(loop, '<ssv:Parameter name="k"><ssv:Boolean value="true"/></ssv:Parameter>')
    fails(capsys, ["run", str(loop), "--out", "out.csv"], "parameter 'k' (component 'gain'): "
          "an ssv:Boolean value (true) cannot set a Real variable")


def test_an_ssm_mapping_of_a_real_onto_a_boolean_is_refused(loop, capsys):
    mapping = ('<ssd:ParameterMapping><ssm:ParameterMapping version="1.0">'
               '<ssm:MappingEntry source="gain_k" target="on"/></ssm:ParameterMapping>'
               '</ssd:ParameterMapping>')
    text = loop.read_text().replace(
        '<ssv:Parameter name="k"><ssv:Real value="-0.5"/></ssv:Parameter>',
        '<ssv:Parameter name="gain_k"><ssv:Real value="0.25"/></ssv:Parameter>')
    text = text.replace("</ssd:ParameterValues></ssd:ParameterBinding>",
                        f"</ssd:ParameterValues>{mapping}</ssd:ParameterBinding>", 1)
    text = text.replace('xmlns:ssd=', 'xmlns:ssm="http://ssp-standard.org/SSP1/'
                        'SystemStructureParameterMapping" xmlns:ssd=', 1)
    loop.write_text(text)
    fails(capsys, ["run", str(loop), "--out", "out.csv"], "parameter 'on' (component 'gain'): "
          "an ssv:Real value (0.25) cannot set a Boolean variable")


def test_a_scenario_value_meets_the_same_rules(loop, capsys, tmp_path):
    scenario = tmp_path / "s.json"
    scenario.write_text(json.dumps({"events": [
        {"time": 0.5, "action": "override", "model": "gain", "variable": "k", "value": True}]}))
    fails(capsys, ["run", str(loop), "--out", "out.csv", "--scenario", str(scenario)],
          "value True is not a number ('k' is Real)")


@pytest.mark.parametrize("inner, message", [
    ('<ssc:LinearTransformation factor="NaN"/>',
     "LinearTransformation factor='NaN' is not a finite number"),
    ('<ssc:LinearTransformation offset="-INF"/>',
     "LinearTransformation offset='-INF' is not a finite number")])
def test_a_linear_transformation_on_a_connection_is_finite(loop, capsys, inner, message):
    text = loop.read_text()
    old = ('startElement="gain" startConnector="y" endElement="integrator" '
           'endConnector="u"/>')
    assert old in text
    loop.write_text(text.replace(old, old[:-2] + f">{inner}</ssd:Connection>"))
    fails(capsys, ["run", str(loop), "--out", "out.csv"], message)


@pytest.mark.parametrize("attribute, value", [("startTime", "NaN"), ("stopTime", "INF")])
def test_the_default_experiments_times_are_finite(loop, capsys, attribute, value):
    text = loop.read_text()
    old = f'{attribute}="'
    start = text.index(old) + len(old)
    end = text.index('"', start)
    loop.write_text(text[:start] + value + text[end:])
    fails(capsys, ["run", str(loop), "--out", "out.csv"],
          f"DefaultExperiment {attribute}='{value}' is not a finite number")


@pytest.mark.parametrize("bounds, message", [
    ("1_0:20", "'1_0' is not a number"), ("0:٣", "'٣' is not a number"),
    ("0:inf", "inf is not a finite number"), ("x:1", "'x' is not a number")])
def test_tuning_boxes_read_their_bounds_by_the_same_rules(bounds, message):
    from ssp.riser.tune import parse_tuned
    with pytest.raises(UserError) as info:
        parse_tuned(f"k={bounds}")
    assert str(info.value) == f"--tune 'k={bounds}': {message}"
    assert parse_tuned("k=1e-3:1").low == 1e-3
