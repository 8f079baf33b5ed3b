"""OMSimulator's test systems (SSP 2.0 files, LinearTransformation on a connection and in
a parameter mapping, a mapping with empty sources and one source on two targets) run
here and reproduce the numbers their scripts print (tests/omsimulator.py)."""
import logging
import re
from dataclasses import replace

import pytest

from omsimulator import needs_omsimulator, pack, result_block
from ssp.cosim import Settings, Simulation
from ssp.description import Override, load_system, read_interfaces
from ssp.errors import UserError

pytestmark = [pytest.mark.integration, needs_omsimulator]

STEP = 1e-3  # OMSimulator's default fixed step; the scripts set none (embrace does)


def printed(script: str) -> dict[str, float]:
    """The ``name: value`` lines the script printed last for each name (after the
    simulation), from its expected output."""
    values = {}
    for line in result_block(script):
        found = re.match(r"info:\s+(\S+)\s*:\s+(\S+)$", line.strip())
        if found:
            values[found.group(1)] = float(found.group(2))
    return values


def final_values(archive, settings: Settings, names) -> dict[str, float]:
    """The values of ``names`` (``system.component.variable``) at the stop time."""
    with Simulation(load_system(archive), settings) as sim:
        sim.run()
        return {n: float(sim.read(*n.split(".")[-2:])) for n in names}


def test_linear_transformation_on_a_connection(tmp_path):
    """LinearTransformation1.py: Gain1.y -> Add1.u1 with factor 2 and offset 3."""
    expected = printed("LinearTransformation1.py")
    assert expected == {"default.Gain1.y": 0.0, "default.Add1.u1": 3.0}
    archive = pack("LinearTransformation", tmp_path)
    assert final_values(archive, Settings(step=STEP), expected) == expected


def test_linear_transformation_in_a_parameter_mapping(tmp_path):
    """LinearTransformation3.py: a system-level binding whose .ssm maps two values with
    a LinearTransformation each: k = 4 * 2 + 5, u = 2 * 2 + 10, y = k * u."""
    expected = printed("LinearTransformation3.py")
    assert expected == {"default.Gain1.k": 13.0, "default.Gain1.u": 14.0,
                        "default.Gain1.y": 182.0, "default.Add1.u1": 182.0}
    archive = pack("LinearTransformation3", tmp_path)
    system = load_system(archive)
    assert system.experiment.stop_time == 1.0
    assert final_values(archive, Settings(step=STEP), expected) == expected


EMBRACE = [  # what embrace1.py sets before it runs
    ("ECS_HW", "eCS.MaxCoolPower.k", "5"), ("ECS_HW", "coolinPackAir.looptype", "2"),
    ("ECS_HW", "phSrc.looptype", "2"), ("ECS_HW", "pipeB.looptype", "2"),
    ("ECS_HW", "pipeA.looptype", "2")]


def test_embrace_mapping_with_empty_sources_and_one_source_on_two_targets(tmp_path,
                                                                          caplog):
    """embrace1.py: the .ssm maps one parameter (pipeLength) onto pipeB.L and pipeA.L
    and lists 201 targets with an empty source, which set nothing (pipeC.L keeps the
    FMU's 1.0); the script's values after initialisation.

    Two parts of the script are not reproduced: its ECS_SW FMU declares an Enumeration
    input continuous, which FMI 2.0 forbids and the master refuses (checked here), so it
    runs without ECS_SW and its connections; and the script's CSV table component (BC,
    a resource it adds) has no counterpart here (only FMU components are). The values
    it prints are parameters at initialisation, which neither one sets."""
    expected = printed("embrace1.py")
    assert len(expected) == 5
    archive = pack("embrace", tmp_path)
    with caplog.at_level(logging.INFO, logger="ssp"):
        system = load_system(archive)
    notes = [r.getMessage() for r in caplog.records]
    assert any("201 mapping entries with an empty source map no parameter" in n
               for n in notes), notes
    # the step size from OMSimulator's fixed-step master annotation, with a note
    assert system.experiment.step_size == 0.001
    assert any("step size 0.001 s from OMSimulator's oms:FixedStepMaster" in n
               for n in notes), notes
    params = {p.name: p.value for c in system.components if c.name == "ECS_HW"
              for b in c.bindings for p in b.parameters}
    assert params == {"pipeB.L": 0.976535328081166, "pipeA.L": 0.976535328081166}
    with pytest.raises(UserError, match=r"component 'ECS_SW': .*embrace\.ssp!resources/"
                       r"0002_ECS_SW\.fmu: invalid model description: The variable "
                       r"\"Input\.Aircraft_State\" .* is of type Enumeration"):
        read_interfaces(system)
    keep = [c for c in system.components if c.name != "ECS_SW"]
    system = replace(system, components=tuple(keep), connections=tuple(
        c for c in system.connections if "ECS_SW" not in (c.start_element, c.end_element)))
    settings = Settings(stop=0.01, params=[Override(*e) for e in EMBRACE])
    with Simulation(system, settings) as sim:
        sim.initialize()
        got = {f"embrace.root.ECS_HW.{name}": float(sim.read("ECS_HW", name))
               for name in ("coolinPackAir.looptype", "eCS.MaxCoolPower.k", "pipeC.L",
                            "pipeB.L", "pipeA.L")}
        sim.run()
    assert got == expected
