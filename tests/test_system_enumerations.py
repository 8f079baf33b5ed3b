"""Enumerations with the same item names and other values connect by item, never by
name alone.

The .ssd declares its own enumeration Speed (off 0, slow 1, fast 2): the item names of
the FMU's Mode (off 10, slow 20, fast 30), other values. Declared on b.gear_in (a Gear
variable of typed3, values 0, 1, 2), a connection from a.mode needs a mapping; with one
by item name, 10 arrives as 0, 20 as 1, 30 as 2.
"""
import numpy as np
import pytest

from ssp.cosim import Settings, Simulation
from ssp.description.ssd import load_system
from ssp.errors import UserError
from typed_systems import enumerations_xml, write_system

SPEED = {"off": 0, "slow": 1, "fast": 2}
MODE = {"off": 10, "slow": 20, "fast": 30}          # typed3's Mode
BY_NAME = ('<ssc:EnumerationMappingTransformation>' + "".join(
    f'<ssc:MapEntry source="{name}" target="{name}"/>' for name in MODE)
    + '</ssc:EnumerationMappingTransformation>')


def mode_into_speed(folder, typed_fmus, inner=""):
    declared = enumerations_xml(typed_fmus["typed3"]).replace(
        "</ssd:Enumerations>", '<ssc:Enumeration name="Speed">' + "".join(
            f'<ssc:Item name="{n}" value="{v}"/>' for n, v in SPEED.items())
        + "</ssc:Enumeration></ssd:Enumerations>")
    ssd = write_system(folder, typed_fmus, {"a": "typed3", "b": "typed3"},
                       [("a", "mode", "b", "gear_in", inner)] if inner else
                       [("a", "mode", "b", "gear_in")], stop=0.6, enumerations=declared)
    text = ssd.read_text()
    gear_in = '<ssd:Connector name="gear_in" kind="input"><ssc:Enumeration name="Gear"/>'
    assert text.count(gear_in) == 1
    ssd.write_text(text.replace(gear_in, gear_in.replace('"Gear"', '"Speed"')))
    return load_system(ssd)


def test_same_item_names_with_other_values_need_a_mapping(typed_fmus, tmp_path):
    system = mode_into_speed(tmp_path, typed_fmus)
    with pytest.raises(UserError, match=r"connection a.mode -> b.gear_in: the enumerations "
                                        r"of the two connectors differ"):
        Simulation(system)


def test_a_mapping_by_item_name_carries_the_target_values(typed_fmus, tmp_path):
    system = mode_into_speed(tmp_path, typed_fmus, BY_NAME)
    with Simulation(system, Settings(algorithm="jacobi")) as sim:
        rec = sim.run()
    mode, speed = rec.column("a.mode"), rec.column("b.gear_in")
    assert set(mode) == set(MODE.values())
    by_value = {MODE[name]: SPEED[name] for name in MODE}
    np.testing.assert_array_equal(speed, [by_value[int(m)] for m in mode])
