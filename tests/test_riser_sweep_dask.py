"""Sweeps on a two-worker Dask LocalCluster: the same metrics as the cases run one by
one, a failing case as an error row, the command line and its one-line errors."""
import csv
import sys

import pytest

from ssp.cli import main
from ssp.cosim import Settings, Simulation
from ssp.riser.metrics import METRIC_COLUMNS
from ssp.riser.report import metrics_of
from ssp.cosim.scenario import parse_scenario
from ssp.description.ssd import load_system
from ssp.riser.sweep import grid_cases, parse_grid, run_sweep

pytest.importorskip("dask.distributed")
pytestmark = pytest.mark.integration

STOP = 9.0  # 150 steps per case


@pytest.fixture(scope="module")
def client():
    from ssp.riser.batch import Batch

    with Batch(workers=2) as local:
        yield local.client


@pytest.fixture(scope="module")
def riser(riser_folder):
    return riser_folder("riser_sweep")


@pytest.fixture(scope="module")
def system(riser):
    return load_system(riser)


SCENARIO = parse_scenario({"defaults": {"model": "actuator", "action": "override"},
                           "events": [{"time": 6.0, "variable": "fault_amplitude_e",
                                       "value": 5e4}]}, "sweep.json")


def test_four_cases_on_two_workers_equal_the_cases_one_by_one(client, system):
    assert len(client.scheduler_info()["workers"]) == 2
    grids = [parse_grid("actuator.effectiveness_d=0.4,1"),
             parse_grid("actuator.gap_right_d=1e5,3e5")]
    cases = grid_cases(grids)
    settings = Settings(stop=STOP, scenario=SCENARIO)
    rows = run_sweep(system, settings, cases, client=client)
    assert [r["case"] for r in rows] == [1, 2, 3, 4]
    assert all(r["status"] == "ok" for r in rows), [r["error"] for r in rows]
    for case, row in zip(cases, rows):
        with Simulation(system, Settings(stop=STOP, scenario=SCENARIO,
                                         params=case.overrides())) as sim:
            alone = metrics_of(sim.run())
        assert {m: row[m] for m in METRIC_COLUMNS} == alone, case.label
    # the cases are really different runs
    assert len({row["rms_force_d"] for row in rows}) == 4


def test_a_failing_case_is_an_error_row_and_the_sweep_goes_on(client, system):
    cases = grid_cases([parse_grid("actuator.effectiveness_d=0,0.5,1.5")])
    rows = run_sweep(system, Settings(stop=1.2), cases, client=client)
    assert [r["status"] for r in rows] == ["error", "ok", "error"]
    for row in (rows[0], rows[2]):
        assert "exitInitializationMode" in row["error"] and "effectiveness_d" in row["error"]
        assert "must be in (0, 1]" in row["error"]
    assert rows[1]["peak_force_d"] > 0


def test_sweep_command_on_a_scheduler_and_in_process(client, riser, tmp_path, capsys):
    grid = ["--grid", "actuator.effectiveness_d=0,0.5", "--grid", "actuator.stuck_f=0,1"]
    common = ["sweep", str(riser), "--stop", "1.2", *grid, "--no-plots"]
    a, b = tmp_path / "a", tmp_path / "b"
    assert main([*common, "--scheduler", client.scheduler.address, "--out", str(a)]) == 0, \
        capsys.readouterr().err
    assert main([*common, "--workers", "0", "--out", str(b)]) == 0, capsys.readouterr().err
    out = capsys.readouterr().out
    assert "4 cases: 2 ran to the end, 2 failed" in out
    tables, workers = [], []
    for folder in (a, b):
        with open(folder / "sweep.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        tables.append([{k: v for k, v in row.items() if k not in ("seconds", "worker")}
                       for row in rows])
        workers.append({row["worker"] for row in rows})
        assert (folder / "sweep.md").is_file()
    assert tables[0] == tables[1]
    # each row names where it ran: a worker of the cluster, or this process ("")
    assert workers[0] <= set(client.scheduler_info()["workers"]) and workers[1] == {""}
    assert [r["status"] for r in tables[0]] == ["error", "error", "ok", "ok"]
    assert [r["actuator.stuck_f"] for r in tables[0]] == ["0", "1", "0", "1"]


def test_random_samples_from_the_command_line(riser, tmp_path, capsys):
    argv = ["sweep", str(riser), "--stop", "0.6", "--samples", "3", "--seed", "4",
            "--range", "actuator.effectiveness_d=0.2:1", "--workers", "0", "--out",
            str(tmp_path)]
    assert main(argv) == 0, capsys.readouterr().err
    with open(tmp_path / "sweep.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert len(table) == 3 and all(r["status"] == "ok" for r in table)
    assert all(0.2 <= float(r["actuator.effectiveness_d"]) < 1 for r in table)


@pytest.mark.parametrize("options, message", [
    (["--grid", "actuator.effectiveness_d"], "expected component.name=v1,v2"),
    (["--grid", "actuator.effectiveness_d=0.5,x"], "--grid actuator.effectiveness_d=0.5,x: "
                                                   "'x' is not a number"),
    (["--grid", "actuator.effectivenes_d=0.5"], "has no variable 'effectivenes_d'"),
    (["--grid", "pump.effectiveness_d=0.5"], "unknown component 'pump'"),
    (["--grid", "plant.tip_d=1"], "'tip_d' is an output"),
    (["--range", "actuator.effectiveness_d=0.2:1"], "--range needs --samples"),
    (["--samples", "2", "--range", "plant.n_segments=10:20"], "ranges are for Real"),
    (["--grid", "actuator.stuck_d=1", "--workers", "two"], "'two' is not a whole number"),
    (["--grid", "actuator.stuck_d=1", "--workers", "1", "--scheduler", "tcp://x:1"],
     "exclude each other"),
])
def test_bad_input_is_one_line_before_anything_runs(riser, tmp_path, capsys, options,
                                                    message):
    scenario = tmp_path / "late.json"
    scenario.write_text('{"defaults": {"model": "actuator", "action": "override"}, '
                        '"events": [{"time": 30, "variable": "stuck_d", "value": 1}]}')
    options = [str(scenario) if o == "SCENARIO" else o for o in options]
    out = tmp_path / "out"
    assert main(["sweep", str(riser), "--stop", "1.2", *options, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("riser-cosim: error: ") and err.count("\n") == 1, err
    assert message in err
    assert not out.exists()


def test_without_dask_the_message_names_the_extra(riser, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # import fails
    argv = ["sweep", str(riser), "--stop", "0.6", "--grid", "actuator.stuck_d=0,1",
            "--workers", "2", "--out", str(tmp_path / "out")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "riser-cosim[sweeps]" in err and "--workers 0" in err and err.count("\n") == 1
