"""Isolated FMUs (--isolate): a crashing, hanging or NaN FMU in its own process ends
the run with one error line naming the component and the time, keeps the rows up to
the last good step (exit status 1) and leaves nothing in the temporary folder."""

import numpy as np
import pytest

from ssp.cli import main
from ssp.cosim import Settings, Simulation, read_csv
from ssp.description import Override, load_system
from ssp.errors import SimulationError
from systems import write_loop_ssd

pytestmark = pytest.mark.integration


@pytest.fixture
def loop(tmp_path, test_fmus, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return write_loop_ssd(tmp_path / "sys", test_fmus)


def one_error(capsys, argv, code):
    status = main(argv)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert status == code, err
    assert len(lines) == 1 and lines[0].startswith("riser-cosim: error: "), err
    assert "Traceback" not in err
    return lines[0]


def test_isolated_run_gives_the_same_rows_as_in_process(loop):
    system = load_system(loop)
    results = []
    for isolate in (False, True):
        for algorithm in ("gauss-seidel", "jacobi"):
            with Simulation(system, Settings(isolate=isolate, algorithm=algorithm)) as sim:
                results.append(sim.run().table())
    np.testing.assert_array_equal(results[0], results[2])
    np.testing.assert_array_equal(results[1], results[3])
    assert results[0].shape == (21, 4)


@pytest.mark.parametrize("mode, how", [(1, "killed by SIGABRT"), (2, "exit status 3"),
                                       (3, "killed by SIGSEGV")])
def test_an_fmu_that_kills_its_process(capsys, loop, test_fmus, private_tmp, mode, how):
    out = loop.parent / "r.csv"
    line = one_error(capsys, ["run", str(loop), "--isolate", "--out", str(out),
                              "--swap", f"integrator={test_fmus['crashy']}",
                              "--param", f"integrator.mode={mode}"], code=1)
    assert "component 'integrator' (crashy.fmu)" in line
    assert "from t = 1 s" in line and how in line
    assert "results up to t = 1 s" in line
    names, data = read_csv(out)
    assert len(data) == 11 and data[-1, 0] == 1.0  # rows up to the last good step
    assert not (loop.parent / "r.csv.partial").exists()
    assert list(private_tmp.iterdir()) == []


def test_a_hung_fmu_is_stopped_by_the_timeout(capsys, loop, test_fmus, private_tmp):
    out = loop.parent / "r.csv"
    line = one_error(capsys, ["run", str(loop), "--isolate", "--timeout", "1.5",
                              "--out", str(out), "--swap", f"integrator={test_fmus['crashy']}",
                              "--param", "integrator.mode=4"], code=1)
    assert "component 'integrator' (crashy.fmu)" in line
    assert "fmi2DoStep did not return within 1.5 s" in line and "t = 1 s" in line
    assert len(read_csv(out)[1]) == 11
    assert list(private_tmp.iterdir()) == []


def test_a_hang_in_initialisation_names_the_call(capsys, loop, test_fmus, private_tmp):
    line = one_error(capsys, ["run", str(loop), "--isolate", "--timeout", "1",
                              "--out", str(loop.parent / "r.csv"),
                              "--swap", f"integrator={test_fmus['crashy']}",
                              "--param", "integrator.hang_in_init=1"], code=2)
    assert "component 'integrator'" in line
    assert "exitInitializationMode did not return within 1 s" in line
    assert not (loop.parent / "r.csv").exists()
    assert list(private_tmp.iterdir()) == []


def test_an_isolated_nan_output_is_reported(loop, test_fmus):
    system = load_system(loop).with_source("integrator", test_fmus["crashy"])
    settings = Settings(isolate=True, params=[Override.parse("integrator.mode=5")])
    with pytest.raises(SimulationError, match="non-finite output 'y' = nan at t = 1.1 s"):
        with Simulation(system, settings) as sim:
            sim.run()
    assert sim.result.rows == 11


def test_isolated_fmu_errors_read_as_in_process(loop, test_fmus):
    system = load_system(loop).with_source("integrator", test_fmus["flaky"])
    messages = []
    for isolate in (False, True):
        settings = Settings(isolate=isolate, params=[Override.parse("integrator.mode=3")])
        with pytest.raises(SimulationError) as info:
            with Simulation(system, settings) as sim:
                sim.run()
        messages.append(str(info.value))
    assert messages[0] == messages[1]
    assert "state overflowed at t = 1" in messages[1]


def test_timeout_needs_isolate(capsys, loop):
    line = one_error(capsys, ["run", str(loop), "--timeout", "2"], code=2)
    assert "--timeout needs --isolate" in line
    line = one_error(capsys, ["run", str(loop), "--isolate", "--timeout", "0"], code=2)
    assert "--timeout 0.0 must be a positive number" in line


def test_compare_and_sweep_take_isolate(capsys, loop, test_fmus, tmp_path):
    assert main(["compare", str(loop), "--isolate", "--no-plots", "--out",
                 str(tmp_path / "cmp"), "--swap", f"gain={test_fmus['gain']}"]) == 0
    capsys.readouterr()
    status = main(["sweep", str(loop), "--isolate", "--workers", "0", "--no-plots",
                   "--out", str(tmp_path / "sw"), "--grid", "gain.k=-0.5,-1"])
    assert status == 0, capsys.readouterr().err
    rows = (tmp_path / "sw" / "sweep.csv").read_text().splitlines()
    assert len(rows) == 3 and all(",ok," in r for r in rows[1:])


def test_a_dead_dask_worker_leaves_no_unzipped_fmus(loop, test_fmus, private_tmp,
                                                    monkeypatch):
    pytest.importorskip("dask.distributed")
    monkeypatch.setenv("TMPDIR", str(private_tmp))  # the workers' temporary folder too
    from ssp.riser.sweep import grid_cases, parse_grid, run_sweep

    # case 2 kills its Dask worker (crashy mode 2: os._exit in the FMU, not isolated)
    system = load_system(loop).with_source("integrator", test_fmus["crashy"])
    cases = grid_cases([parse_grid("integrator.mode=0,2")])
    rows = run_sweep(system, Settings(), cases, workers=1)
    assert [r["status"] for r in rows] == ["ok", "error"]
    assert "task failed" in rows[1]["error"]
    assert [p.name for p in private_tmp.iterdir() if p.name.startswith("riser_")] == []
