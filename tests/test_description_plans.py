"""The description's small parts on their own: parameter override texts, parameter sets
no component claims, swap checks, transformations and units."""
import dataclasses

import pytest

from ssp.description import load_system
from ssp.description.interface import read_interface, read_interfaces
from ssp.description.model import LinearTransformation, MappingTransformation, Unit
from ssp.description.plans import Override, unclaimed_parameters
from ssp.description.transforms import UnmappedValueError, check
from ssp.description.types import BOOLEAN, ENUMERATION, FLOAT, INTEGER
from ssp.description.units import conversion, resolve
from ssp.errors import UserError
from ssp.riser.variants import check_swap_offers


@pytest.mark.parametrize("text, parsed", [
    ("plant.EI=1.5e9", ("plant", "EI", "1.5e9")),
    (" plant . tip.mass = 3 ", ("plant", "tip.mass", "3")),  # a structured FMI name
    ("gain.label=a=b", ("gain", "label", "a=b")),  # '=' in a value
])
def test_a_param_text_splits_at_its_first_dot_and_first_equals_sign(text, parsed):
    o = Override.parse(text, where="case 3")
    assert (o.component, o.name, o.text, o.where) == (*parsed, "case 3")
    assert Override.parse(text).origin == (f"parameter override {parsed[0]}.{parsed[1]}="
                                           f"{parsed[2]}")


def test_a_param_text_without_a_dot_names_a_connector_of_the_root_system():
    o = Override.parse("Input_cref=-3.7")
    assert (o.component, o.name, o.text, o.qualified) == ("", "Input_cref", "-3.7",
                                                          "Input_cref")


@pytest.mark.parametrize("text", ["plant.EI", ".EI=3", "plant.=3"])
def test_a_malformed_param_text_is_named(text):
    with pytest.raises(UserError, match=rf"^parameter override '{text}': expected "
                                        r"component.name=value$"):
        Override.parse(text)
    with pytest.raises(UserError, match=rf"^sweep case 2 '{text}': expected"):
        Override.parse(text, where="sweep case 2")


@pytest.fixture(scope="module")
def riser(riser_folder):
    system = load_system(riser_folder("plans"))
    return system, read_interfaces(system)


def test_one_parameter_set_shared_by_three_components_is_all_claimed(riser):
    system, interfaces = riser
    assert unclaimed_parameters(system, interfaces) == {}
    # the paper's set names the plant's, the actuator's and the controller's values:
    # a name is claimed when any component bound to the set has it
    origins = {b.origin for c in system.components for b in c.bindings}
    assert len(origins) == 1


def test_a_name_no_bound_component_has_is_unclaimed(riser):
    system, interfaces = riser
    for comp in system.components:
        assert comp.bindings
    plant = system.component("plant")
    pset = plant.bindings[0]
    extra = type(pset.parameters[0])("no_such_value", "Real", 1.0)
    bigger = type(pset)(pset.name, pset.parameters + (extra,), pset.origin, pset.source)
    system = system.with_bindings({c.name: (bigger,) for c in system.components})
    assert unclaimed_parameters(system, interfaces) == {pset.origin: ["no_such_value"]}


def test_a_swap_must_offer_what_the_system_connects_to_that_component(riser, test_fmus):
    system, interfaces = riser
    for name, fmu in interfaces.items():
        check_swap_offers(system, name, fmu)  # each offers its own connectors
    gain = read_interface(dataclasses.replace(system.component("controller"),
                                              source=test_fmus["gain"]))
    with pytest.raises(UserError, match=rf"^--swap controller={test_fmus['gain']}: the FMU "
                                        r"lacks the (in|out)put '\w+' that the system "
                                        r"connects \(has no such variable\)$"):
        check_swap_offers(system, "controller", gain)


def test_a_swap_offering_a_connector_with_another_causality_says_which(test_fmus,
                                                                        tmp_path):
    from systems import write_loop_ssd
    system = load_system(write_loop_ssd(tmp_path, test_fmus))
    gain = read_interface(system.component("gain"))
    flipped = {**gain.variables, "y": gain.variables["u"]}  # 'y' as an input
    fake = dataclasses.replace(gain, variables=flipped)
    with pytest.raises(UserError, match=r"lacks the output 'y' that the system connects "
                                        r"\(has it as input\)$"):
        check_swap_offers(system, "gain", fake)


BOOL_FLIP = MappingTransformation("Boolean", ((True, False), (False, True)))
ITEMS = {"off": 10, "slow": 20}
GEARS = {"park": 0, "drive": 1}


@pytest.mark.parametrize("transformation, families, items, message", [
    (LinearTransformation(2.0), (FLOAT, BOOLEAN), (None, None),
     "LinearTransformation is not valid between float and boolean connectors"),
    (LinearTransformation(2.0), (INTEGER, FLOAT), (None, None),
     "LinearTransformation is not valid between integer and float connectors"),
    (MappingTransformation("Boolean", ((False, True),)), (BOOLEAN, BOOLEAN), (None, None),
     "BooleanMappingTransformation has no entry for source value true"),
    (MappingTransformation("Boolean", ((True, True),)), (BOOLEAN, BOOLEAN), (None, None),
     "BooleanMappingTransformation has no entry for source value false"),
    (MappingTransformation("Integer", ((10, 1),)), (ENUMERATION, INTEGER), (ITEMS, None),
     "IntegerMappingTransformation has no entry for source value 20 ('slow')"),
    (MappingTransformation("Enumeration", (("off", "park"),)), (ENUMERATION, ENUMERATION),
     (ITEMS, None), "EnumerationMappingTransformation needs the enumeration items of both "
     "connectors"),
    (MappingTransformation("Enumeration", (("off", "park"), ("slow", "drive"),
                                           ("fast", "park"))),
     (ENUMERATION, ENUMERATION), (ITEMS, GEARS),
     "EnumerationMappingTransformation source 'fast' is not an item of the source "
     "enumeration"),
    (MappingTransformation("Enumeration", (("off", "park"), ("slow", "reverse"))),
     (ENUMERATION, ENUMERATION), (ITEMS, GEARS),
     "EnumerationMappingTransformation target 'reverse' is not an item of the target "
     "enumeration (park, drive)"),
])
def test_a_transformation_is_checked_against_its_connectors(transformation, families, items,
                                                            message):
    with pytest.raises(UserError) as info:
        check(transformation, *families, *items, "connection a.x -> b.y")
    assert str(info.value) == f"connection a.x -> b.y: {message}"


def test_valid_transformations_pass_their_check():
    check(LinearTransformation(2.0, 1.0), FLOAT, FLOAT, None, None, "w")
    check(BOOL_FLIP, BOOLEAN, BOOLEAN, None, None, "w")
    check(MappingTransformation("Integer", ((10, 1), (20, 2))), ENUMERATION, INTEGER, ITEMS,
          None, "w")
    check(MappingTransformation("Integer", ((5, 1),)), INTEGER, INTEGER, None, None, "w")
    check(MappingTransformation("Enumeration", (("off", "park"), ("slow", "drive"))),
          ENUMERATION, ENUMERATION, ITEMS, GEARS, "w")


def test_an_unmapped_value_keeps_the_value():
    error = UnmappedValueError(7)
    assert error.value == 7 and str(error) == "no mapping entry for source value 7"


def test_units_convert_by_dimensions_and_name_them_when_they_cannot():
    km_h = Unit("km/h", (0, 1, -1, 0, 0, 0, 0, 0), 1 / 3.6)
    m_s = Unit("m/s", (0, 1, -1, 0, 0, 0, 0, 0))
    deg_c = Unit("degC", (0, 0, 0, 0, 1, 0, 0, 0), 1.0, 273.15)
    ratio = Unit("1")
    assert conversion(km_h, m_s, "w") == pytest.approx((1 / 3.6, 0.0))
    assert conversion(m_s, m_s, "w") is None and conversion(None, m_s, "w") is None
    assert conversion(m_s, None, "w") is None
    kelvin = Unit("K", (0, 0, 0, 0, 1, 0, 0, 0))
    assert conversion(kelvin, deg_c, "w") == pytest.approx((1.0, -273.15))
    assert conversion(deg_c, kelvin, "w") == pytest.approx((1.0, 273.15))
    # another name of the same unit: nothing to convert
    assert conversion(m_s, Unit("meter/second", m_s.exponents), "w") is None
    with pytest.raises(UserError, match=r"^w: unit 'km/h' \(m s\^-1\) cannot be converted to "
                                        r"'degC' \(K\)$"):
        conversion(km_h, deg_c, "w")
    with pytest.raises(UserError, match=r"^w: unit '1' \(dimensionless\) cannot be converted "
                                        r"to 'm/s' \(m s\^-1\)$"):
        conversion(ratio, m_s, "w")
    assert resolve(None, {}, "w") is None and resolve("", {"": ratio}, "w") is None
    assert resolve("m/s", {"m/s": m_s}, "w") is m_s
    with pytest.raises(UserError, match=r"^w: unit 'ft' is not defined"):
        resolve("ft", {"m/s": m_s}, "w")


def test_an_fmus_unit_definition_is_read_with_its_base_unit():
    from types import SimpleNamespace as Ns

    from ssp.description.units import unit_from_fmpy
    km_h = Ns(name="km/h", baseUnit=Ns(m=1, s=-1, factor=1 / 3.6, offset=0.0))
    assert unit_from_fmpy(km_h) == Unit("km/h", (0, 1, -1, 0, 0, 0, 0, 0), 1 / 3.6, 0.0)
    deg_c = Ns(name="degC", baseUnit=Ns(K=1, offset=273.15))  # no factor given: 1
    assert unit_from_fmpy(deg_c) == Unit("degC", (0, 0, 0, 0, 1, 0, 0, 0), 1.0, 273.15)
    unset = Ns(name="rpm", baseUnit=Ns(kg=None, rad=1, s=-1, factor=None, offset=None))
    assert unit_from_fmpy(unset) == Unit("rpm", (0, 0, -1, 0, 0, 0, 0, 1), 1.0, 0.0)
    assert unit_from_fmpy(Ns(name="-")) == Unit("-")  # no base unit
    km = Ns(name="km", baseUnit=Ns(m=1, factor=1000.0))  # no offset given: 0
    assert unit_from_fmpy(km) == Unit("km", (0, 1, 0, 0, 0, 0, 0, 0), 1000.0, 0.0)


@pytest.mark.parametrize("kind, start, shape, values", [
    ("Real", "1.5", (), [1.5]),
    ("Real", None, (), [0.0]),
    ("Float64", "2", (2, 3), [0.0] * 6),  # arrays start at zero
    ("Integer", "3", (), [3]),
    ("Integer", "x", (), [0]),
    ("Integer", None, (), [0]),
    ("Boolean", "true", (), [True]),
    ("Boolean", "1", (), [True]),
    ("Boolean", "false", (), [False]),
    ("Boolean", None, (), [False]),
    ("String", "abc", (), ["abc"]),
    ("String", None, (), [""]),
    ("Enumeration", "2", (), [2]),
])
def test_a_typed_connector_starts_from_its_start_value(kind, start, shape, values):
    from ssp.cosim.exchange import _start_values
    from ssp.description.interface import Variable
    found = _start_values(Variable("x", 0, kind, "input", "discrete", start, shape=shape))
    assert found == values and [type(v) for v in found] == [type(v) for v in values]


# -- coerce: a value as the FMU variable needs it ---------------------------------------

def _var(kind, causality="parameter", variability="tunable", shape=()):
    from ssp.description.interface import Variable
    return Variable("v", 1, kind, causality, variability, None, shape=shape)


@pytest.mark.parametrize("kind, value, expected", [
    ("Int64", "9007199254740993", 9007199254740993),  # not through a double
    ("Integer", "1E3", 1000), ("Integer", "2.0e1", 20), ("Int8", -128, -128),
    ("UInt8", "255", 255), ("Enumeration", 3.0, 3),
    ("Real", "1e-3", 0.001), ("Float64", 2, 2.0), ("String", 7, "7"), ("String", "a b", "a b"),
    ("Boolean", " TRUE ", True), ("Boolean", "1", True), ("Boolean", "False", False),
    ("Boolean", "0", False), ("Boolean", 0, False), ("Boolean", 1, True)])
def test_coerce_gives_the_value_the_variable_needs(kind, value, expected):
    from ssp.description.plans import coerce
    got = coerce(value, _var(kind), "--param c.v")
    assert got == expected and type(got) is type(expected)


@pytest.mark.parametrize("kind, value, message", [
    ("Integer", "abc", "'abc' is not an integer"),
    ("Integer", "1.5", "'1.5' is not an integer"),
    ("Int8", "128", "'128' is outside the 8-bit Int8 range (-128 to 127)"),
    ("Int8", -129, "-129 is outside the 8-bit Int8 range (-128 to 127)"),
    ("UInt64", -1, "-1 is outside the 64-bit UInt64 range (0 to 18446744073709551615)"),
    ("Real", "x", "'x' is not a number"),
    ("Real", 10 ** 400, f"{10 ** 400!r} is too large for a Real (a double)"),
    ("Real", "nan", "nan is not a finite number"),
    ("Float64", "-inf", "-inf is not a finite number"),
    ("Boolean", "yes", "'yes' is not a boolean (true/false/1/0)"),
    ("Boolean", 2, "2 is not a boolean (true/false/1/0)"),
    ("Boolean", 0.25, "0.25 is not a boolean (true/false/1/0)"),
    ("Binary", "00", "variables of type Binary cannot be set")])
def test_coerce_refuses_a_value_the_variable_cannot_take(kind, value, message):
    from ssp.description.plans import coerce
    with pytest.raises(UserError) as info:
        coerce(value, _var(kind), "--param c.v")
    assert str(info.value) == f"--param c.v: {message}"


def test_coerce_refuses_an_array():
    from ssp.description.plans import coerce
    with pytest.raises(UserError) as info:
        coerce("1", _var("Float64", shape=(3,)), "--param c.v")
    assert str(info.value) == "--param c.v: 'v' is an array; setting arrays is not supported"


@pytest.mark.parametrize("causality, variability, settable", [
    ("parameter", "tunable", True), ("parameter", "fixed", True), ("input", "continuous", True),
    ("parameter", "constant", False), ("output", "continuous", False),
    ("local", "discrete", False), ("calculatedParameter", "fixed", False)])
def test_only_parameters_and_inputs_that_are_not_constant_can_be_set(causality, variability,
                                                                      settable):
    from ssp.description.plans import settable as check
    var = _var("Real", causality, variability)
    if settable:
        check(var, "--param c.v")
        return
    with pytest.raises(UserError) as info:
        check(var, "--param c.v")
    article = "an" if causality == "output" else "a"
    assert str(info.value) == (f"--param c.v: 'v' is {article} {causality} ({variability}); "
                               "only parameters and inputs can be set")
