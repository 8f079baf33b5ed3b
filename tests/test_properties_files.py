"""Property tests of the file formats a user hands to the command line: SSD, SSV, SSM,
scenario JSON and the result CSV that ``plot`` reads.

Each test starts from a valid document of the riser system, lets Hypothesis mutate it
structurally (tests/fuzzing.py: elements dropped, duplicated, moved or renamed,
attributes set to NaN, huge, negative, empty or unicode values, JSON of the wrong shape,
CSV rows and columns dropped or cut) and runs the command line on it in this process.
Whatever the input: exit 0, or one ``riser-cosim: error:`` line and exit 2 (a run that
an FMU failed mid-way: exit 1); never a traceback, a hang or an "unexpected" error;
every file in the folder as it was, and nothing left behind but the result.
The fast tier runs a few dozen derandomized examples per format, the slow one hundreds.
"""
import shutil
import tempfile

import pytest
from hypothesis import event, given, settings

from fuzzing import (SCENARIO, TIERS, hashes, leftovers, mutated_csv, mutated_json,
                     mutated_xml, run_cli)
from fmpy import read_model_description
from ssp.description.ssd import read_ssv
from ssp.riser import builds

pytestmark = pytest.mark.integration

SSM = """<?xml version="1.0" encoding="UTF-8"?>
<ssm:ParameterMapping version="1.0"
    xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">
  <ssm:MappingEntry source="EI" target="EI">
    <ssc:LinearTransformation factor="1" offset="0"/>
  </ssm:MappingEntry>
  <ssm:MappingEntry source="n_segments" target="n_segments">
    <ssc:IntegerMappingTransformation><ssc:MapEntry source="20" target="20"/>
    </ssc:IntegerMappingTransformation>
  </ssm:MappingEntry>
  <ssm:MappingEntry source="L" target="L"/>
{same}</ssm:ParameterMapping>
"""
PLANT_BINDING = '<ssd:ParameterBinding source="paper.ssv"/>'
MAPPED_BINDING = ('<ssd:ParameterBinding source="paper.ssv">'
                  '<ssd:ParameterMapping source="plant.ssm"/></ssd:ParameterBinding>')


@pytest.fixture
def riser(built_fmus, tmp_path, monkeypatch):
    """A folder with the riser system (built FMUs, SystemStructure.ssd, the .ssv files),
    mapped.ssd (the same with plant.ssm mapping the plant's parameters), a short
    scenario and the result of a short run, result.csv; the process's temp directory and
    working folder private to the test."""
    private = tmp_path / "private_tmp"
    private.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(private))
    case = tmp_path / "case"
    ssd = builds.write_folder(case, built_fmus.values())
    text = ssd.read_text()
    (case / "mapped.ssd").write_text(text.replace(PLANT_BINDING, MAPPED_BINDING, 1))
    (case / "plant.ssm").write_text(_plant_mapping(case / "paper.ssv", built_fmus))
    (case / "scenario.json").write_text(SCENARIO)
    monkeypatch.chdir(tmp_path)
    for system in ("SystemStructure.ssd", "mapped.ssd"):  # the originals run
        run_cli(_run(case, system)).check(f"{system} as written", allowed=(0,))
    shutil.move(case / "r.csv", case / "result.csv")
    return case


def _plant_mapping(ssv, built_fmus) -> str:
    """SSM: EI, n_segments and L as written there, and every other plant parameter of
    ``ssv`` onto itself (a parameter no entry maps is not applied, as SSP says)."""
    plant = {v.name for v in read_model_description(str(built_fmus["riser_plant"]))
             .modelVariables}
    names = [p.name for p in read_ssv(ssv).parameters
             if p.name in plant and p.name not in ("EI", "n_segments", "L")]
    return SSM.format(same="".join(f'  <ssm:MappingEntry source="{n}" target="{n}"/>\n'
                                   for n in names))


def _run(case, system="SystemStructure.ssd"):
    return ["run", str(case / system), "--no-build", "--stop", "0.18",
            "--scenario", str(case / "scenario.json"), "--out", str(case / "r.csv")]


def _check_property(tier, case, target, strategy, argv, outputs, private, share=1.0):
    """Under settings ``tier``: for each mutation drawn from ``strategy`` of the file
    ``target`` in ``case``, the command ``argv`` keeps the promise, changes no file of
    the folder, and leaves nothing but ``outputs`` (glob patterns) behind; ``share``: of
    the tier's example count (for commands that take longer)."""
    original = (case / target).read_text()

    @settings(tier, max_examples=max(1, round(share * tier.max_examples)))
    @given(strategy(original))
    def prop(data):
        for pattern in outputs:
            for path in case.glob(pattern):
                path.unlink() if path.is_file() else shutil.rmtree(path)
        (case / target).write_bytes(data)
        before = hashes(case)
        outcome = run_cli(argv)
        event(f"exit {outcome.status}")
        where = f"{target} mutated to {data[:2000]!r}"
        outcome.check(where, allowed=(0, 1, 2))
        after = hashes(case)
        assert {k: after.get(k) for k in before} == before, where
        assert leftovers(case, before, outputs) == [], where
        assert list(private.iterdir()) == [], where
        made = [name for name in after if name not in before]
        if outcome.status == 2:  # bad input: all or nothing
            assert made == [], where
    prop()


@TIERS
def test_mutated_ssd(tier, riser):
    _check_property(tier, riser, "SystemStructure.ssd", mutated_xml, _run(riser),
                    ["r.csv"], riser.parent / "private_tmp")


@TIERS
def test_mutated_ssv(tier, riser):
    _check_property(tier, riser, "paper.ssv", mutated_xml, _run(riser), ["r.csv"],
                    riser.parent / "private_tmp")


@TIERS
def test_mutated_ssm(tier, riser):
    _check_property(tier, riser, "plant.ssm", mutated_xml, _run(riser, "mapped.ssd"),
                    ["r.csv"], riser.parent / "private_tmp")


@TIERS
def test_mutated_scenario(tier, riser):
    _check_property(tier, riser, "scenario.json", mutated_json, _run(riser), ["r.csv"],
                    riser.parent / "private_tmp")


@TIERS
def test_mutated_result_csv_for_plot(tier, riser):
    argv = ["plot", str(riser / "result.csv"), "--out", str(riser / "figures"),
            "--vars", "plant.tip_d,actuator.force_d"]
    _check_property(tier, riser, "result.csv", mutated_csv, argv, ["figures", "figures/*"],
                    riser.parent / "private_tmp", share=0.7)  # a figure: 0.5 s each
