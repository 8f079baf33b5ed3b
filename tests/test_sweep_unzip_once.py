"""A sweep's cases in one process unzip each FMU once (Settings.reuse_unzipped, in the
batch's work folder) and give the same metrics as runs that unzip afresh; the unzipped
folders go with the work folder. A single run keeps a fresh folder of its own."""
import math

import pytest

from ssp.cosim import Settings, Simulation, instances
from ssp.description.ssd import load_system
from ssp.riser.sweep import grid_cases, parse_grid, run_case, run_sweep
from systems import write_loop_ssd, write_ssd

# 29 cases that run and one (effectiveness 0, the 16th) that the actuator refuses at
# initialisation with a fatal error
VALUES = [f"{0.3 + 0.025 * i:.3f}" for i in range(29)]
GRID = "actuator.effectiveness_d=" + ",".join(VALUES[:15] + ["0"] + VALUES[15:])


@pytest.fixture(scope="module")
def system(riser_folder):
    return load_system(riser_folder("riser_unzip_once"))


@pytest.fixture
def unzipped(monkeypatch):
    """The folders fmpy's extract unzipped into, in order."""
    folders = []
    original = instances.extract

    def noted(filename, unzipdir=None, **kwargs):
        folders.append(unzipdir)
        return original(filename, unzipdir=unzipdir, **kwargs)
    monkeypatch.setattr(instances, "extract", noted)
    return folders


@pytest.fixture
def loop(tmp_path, test_fmus):
    return load_system(write_loop_ssd(tmp_path, test_fmus))


def _metrics(row):
    return {k: v for k, v in row.items() if k not in ("case", "status", "error", "seconds",
                                                      "worker")}


def _same(a, b):
    return a.keys() == b.keys() and all(
        a[k] == b[k] or (math.isnan(a[k]) and math.isnan(b[k])) for k in a)


@pytest.mark.integration
def test_a_sweep_here_unzips_each_fmu_once_with_the_same_results(system, private_tmp,
                                                                  unzipped):
    cases = grid_cases([parse_grid(GRID)])
    settings = Settings(stop=0.6)
    seen = []

    def look(row):
        (work,) = private_tmp.iterdir()
        seen.append(sorted(p.name for p in work.iterdir() if p.name.startswith("riser_")))

    rows = run_sweep(system, settings, cases, workers=0, on_done=look)
    assert len(rows) == 30
    assert [r["status"] for r in rows] == ["ok"] * 15 + ["error"] + ["ok"] * 14
    assert "effectiveness_d" in rows[15]["error"]
    n = len(system.components)
    # once per component in the first case; the actuator again after its fatal error
    assert len(unzipped) == n + 1
    # (seen as each case ends: the new actuator folder from the case after the error on)
    assert all(s == seen[0] for s in seen[:16]) and all(s == seen[16] for s in seen[16:])
    assert len(seen[0]) == n and set(seen[0]) < set(seen[16]) and len(seen[16]) == n + 1
    assert all(name.startswith("riser_cosim_fmu-") for name in seen[16])
    assert list(private_tmp.iterdir()) == []  # gone with the batch's work folder

    del unzipped[:]
    ran = [(case, row) for case, row in zip(cases, rows) if row["status"] == "ok"]
    for case, row in ran:
        fresh = run_case(system, settings, case)  # no work folder: unzipped afresh
        assert _same(_metrics(row), fresh), case
    assert len(unzipped) == 29 * n and len(set(unzipped)) == 29 * n
    assert list(private_tmp.iterdir()) == []


def test_a_single_run_in_a_work_folder_unzips_afresh_and_removes_it(loop, tmp_path,
                                                                     unzipped):
    work = tmp_path / "work"
    work.mkdir()
    for _ in range(2):
        with Simulation(loop, Settings(workdir=str(work))) as sim:
            sim.run()
        assert list(work.iterdir()) == []
    assert len(unzipped) == 4 and len(set(unzipped)) == 4


def test_two_components_of_one_fmu_get_a_folder_each(tmp_path, test_fmus, unzipped):
    """A reused folder serves one instance at a time, as without reuse."""
    pair = load_system(write_ssd(tmp_path, test_fmus,
                                 [("a", "gain", {"k": 2.0}), ("b", "gain", {"k": 3.0})],
                                 [("a", "y", "b", "u")]))
    work = tmp_path / "work"
    work.mkdir()
    settings = Settings(workdir=str(work), reuse_unzipped=True)
    for _ in range(3):
        with Simulation(pair, settings) as sim:
            sim.run()
    assert len(unzipped) == 2
    assert sorted(p.name[:16] for p in work.iterdir()) == ["riser_cosim_fmu-"] * 2


@pytest.mark.processes
def test_isolated_runs_unzip_afresh(loop, tmp_path, unzipped):
    """With isolate the FMUs run in worker processes of their own: nothing is reused."""
    work = tmp_path / "work"
    work.mkdir()
    settings = Settings(workdir=str(work), reuse_unzipped=True, isolate=True)
    for _ in range(2):
        with Simulation(loop, settings) as sim:
            sim.run()
        assert list(work.iterdir()) == []
    assert len(unzipped) == 4 and len(set(unzipped)) == 4
