"""OMSimulator's systems with system connectors and a nested system
(import_export_parameters1, toplevelparameter1) run through ssp.load_system /
ssp.simulate and the command line: the numbers their scripts print at the stop time.

The FMUs are OpenModelica's co-simulation FMUs of Modelica.Blocks.Math (Add, Add3,
Gain), FMI 2.0 with binaries for linux64; they load and run here. The values the scripts
set with oms_setReal before the run are read from the scripts and given as --param;
the expected values are the last block of the script's Result."""
from __future__ import annotations

import csv
import re
import subprocess
import sys

import pytest

import ssp
from ssp.description.systems import split_name
from tests.omsimulator import OMSIMULATOR, needs_omsimulator, pack, result_block

pytestmark = needs_omsimulator
STEP = "0.001"  # the stepSize of the systems' oms:FixedStepMaster annotation
SET = re.compile(r'^oms_setReal\("([^"]+)",\s*([^)]+)\)', re.M)
PRINTED = re.compile(r"^info:\s+(\S+)\s+:\s+(\S+)$")


def local(cref: str) -> str:
    """``model.root.addP.k1`` -> ``addP.k1`` (OMSimulator names the model and the root
    system; the master's names start below the root)."""
    return cref.split(".", 2)[2]


def script_settings(script: str) -> list[str]:
    """The --param texts of the script's oms_setReal calls before oms_instantiate."""
    text = (OMSIMULATOR / "tests" / script).read_text(encoding="utf-8")
    text = text[: text.index("oms_instantiate")]
    return [f"{local(cref)}={value.strip()}" for cref, value in SET.findall(text)]


def expected_at_stop(script: str) -> dict[str, float]:
    """The values of the last block the script prints (after oms_simulate)."""
    values = {}
    for line in result_block(script):
        found = PRINTED.match(line.strip())
        if found and found.group(1).count(".") >= 2:
            values[local(found.group(1))] = float(found.group(2))
    return values


CASES = [("import_export_parameters1", "import_export_parameters1.lua"),
         ("toplevelparameter1", "toplevelparameter1.lua")]


@pytest.mark.parametrize("name, script", CASES)
def test_the_system_gives_the_scripts_numbers_at_the_stop_time(tmp_path, name, script):
    system = ssp.load_system(pack(name, tmp_path))
    params = [ssp.Override.parse(text) for text in script_settings(script)]
    expected = expected_at_stop(script)
    assert expected
    with ssp.Simulation(system, ssp.Settings(step=float(STEP), params=params)) as sim:
        result = sim.run()
        got = {}
        for cref in expected:
            if cref in result:
                got[cref] = float(result.column(cref)[-1])
            else:  # a parameter: read back through the FMU
                got[cref] = sim.read(*split_name(cref, system.owners(), cref))
    assert result.time[-1] == system.experiment.stop_time
    assert got == expected


def test_import_export_parameters1_connections_win_over_bindings(tmp_path):
    """k_cref (30) and T_cref (20) reach addP.k1 and addI.k2 over the connections,
    over the system-level bindings (10, 2) and the script's settings (-60, -150)."""
    system = ssp.load_system(pack("import_export_parameters1", tmp_path))
    assert system.component_names() == ["addP", "addI", "P"]
    assert system.subsystems == ("foo",)
    assert {(f.source, f.component, f.variable) for f in system.feeds} == {
        ("T_cref", "addI", "k2"), ("k_cref", "addP", "k1"), ("Input_cref", "addP", "u1")}
    assert [(a.name, a.component, a.variable) for a in system.aliases] == [
        ("Output_cref", "addP", "y")]
    assert {v.name: v.value for v in system.values} == {
        "Input_cref": -20.0, "Input1": None, "T_cref": 20.0, "k_cref": 30.0,
        "foo.F_cref": 40.0}


@pytest.mark.parametrize("name, script", CASES)
def test_the_command_line_writes_the_scripts_numbers(tmp_path, name, script):
    out = tmp_path / "out.csv"
    archive = pack(name, tmp_path)
    stop = ssp.load_system(archive).experiment.stop_time
    command = [sys.executable, "-m", "ssp.cli", "run", str(archive), "--step", STEP,
               "--no-build", "--out", str(out)]
    for text in script_settings(script):
        command += ["--param", text]
    run = subprocess.run(command, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    with out.open(newline="") as file:
        rows = list(csv.DictReader(file))
    expected = expected_at_stop(script)
    recorded = {k: float(v) for k, v in rows[-1].items() if k in expected}
    assert recorded and recorded == {k: expected[k] for k in recorded}
    assert float(rows[-1]["time"]) == stop
