"""A sweep on a cluster that shares no files with the client: a scheduler and two workers
started with the Dask command line on 127.0.0.1, each worker in a folder of its own; the
client's copy of the system is deleted before the first case is submitted."""
import contextlib
import csv
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ssp.cli import main
from ssp.cosim import Settings
from ssp.description.ssd import load_system
from ssp.riser.metrics import METRIC_COLUMNS
from ssp.riser.sweep import grid_cases, parse_grid, run_sweep

distributed = pytest.importorskip("dask.distributed")
pytestmark = [pytest.mark.slow, pytest.mark.integration, pytest.mark.processes]
ROOT = Path(__file__).resolve().parents[1]
DASK = shutil.which("dask") or pytest.skip("no dask command", allow_module_level=True)
LIMIT = 60.0  # seconds for the cluster to come up
GRID = ["actuator.effectiveness_d=0.4,1", "actuator.gap_right_d=1e5,3e5"]


def _stop(processes) -> None:
    for process in processes:
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
    for process in processes:
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=20)


# a worker without the package: its interpreter finds no module ssp
_LACKING = ("import sys; sys.modules['ssp'] = None; "
            "from distributed.cli.dask_worker import main; sys.argv[0] = 'dask-worker'; "
            "main()")


@contextlib.contextmanager
def _cluster(base: Path, names=("w1", "w2"), lacking=()):
    """(scheduler address, {worker name: its local directory}) of a scheduler and one
    worker per name (those in ``lacking`` cannot import this package); the processes are
    stopped at the end whatever happens."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    scheduler_file = base / "scheduler.json"
    processes = []
    try:
        processes.append(subprocess.Popen(
            [DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(scheduler_file)], cwd=base, env=env,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        folders = {}
        for name in names:
            folder = base / name
            folder.mkdir()
            folders[name] = folder
            start = ([sys.executable, "-c", _LACKING, "--no-nanny"] if name in lacking
                     else [DASK, "worker"])  # no nanny: the worker is this interpreter
            processes.append(subprocess.Popen(
                [*start, "--scheduler-file", str(scheduler_file), "--name", name,
                 "--host", "127.0.0.1", "--nthreads", "1", "--no-dashboard",
                 "--local-directory", str(folder)], cwd=folder, env=env,
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        deadline = time.monotonic() + LIMIT
        while not scheduler_file.exists():
            assert time.monotonic() < deadline, "the scheduler did not start"
            assert processes[0].poll() is None, "the scheduler ended"
            time.sleep(0.1)
        with distributed.Client(scheduler_file=str(scheduler_file), timeout="20s") as client:
            client.wait_for_workers(len(names), timeout=LIMIT)
            address = client.scheduler.address
        assert address.startswith("tcp://127.0.0.1:")
        yield address, folders
    finally:
        _stop(processes)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    with _cluster(tmp_path_factory.mktemp("cluster")) as found:
        yield found


@pytest.fixture
def riser_copy(riser_folder, tmp_path):
    """The riser system in a folder of its own, which the test may delete."""
    ssd = Path(riser_folder("cluster_riser"))
    copy = tmp_path / "client_copy"
    shutil.copytree(ssd.parent, copy)
    return copy / ssd.name


def test_a_sweep_runs_on_workers_that_never_saw_its_files(cluster, riser_copy):
    address, folders = cluster
    system = load_system(riser_copy)
    cases = grid_cases([parse_grid(text) for text in GRID])
    settings = Settings(stop=1.2)
    alone = run_sweep(system, settings, cases, workers=0)
    with distributed.Client(address, timeout="20s") as client:
        scatter = client.scatter

        def scatter_then_delete(*args, **kwargs):
            futures = scatter(*args, **kwargs)
            shutil.rmtree(riser_copy.parent)  # the client's files go before any case
            return futures
        client.scatter = scatter_then_delete
        rows = run_sweep(system, settings, cases, client=client)
        workers = set(client.scheduler_info()["workers"])
    assert not riser_copy.parent.exists()
    assert [r["status"] for r in rows] == ["ok"] * 4, [r["error"] for r in rows]
    for mine, theirs in zip(alone, rows):
        assert {m: mine[m] for m in METRIC_COLUMNS} == {m: theirs[m] for m in METRIC_COLUMNS}
    assert {r["worker"] for r in rows} <= workers
    # each worker keeps one copy of the system, under its content hash, in its own folder
    for folder in folders.values():
        copies = list(folder.glob("**/riser_systems/*"))
        assert len(copies) <= 1, copies
        assert not list(folder.glob("**/riser_systems/.unpacking-*"))
    assert sum(len(list(f.glob("**/riser_systems/*"))) for f in folders.values()) >= 1


def test_the_sweep_command_on_the_cluster(cluster, riser_folder, tmp_path, capsys):
    address, _ = cluster
    riser = riser_folder("cluster_cli")
    out = tmp_path / "out"
    argv = ["sweep", str(riser), "--stop", "1.2", "--grid", "actuator.effectiveness_d=0,0.5",
            "--scheduler", address, "--no-plots", "--out", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    with open(out / "sweep.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert [r["status"] for r in table] == ["error", "ok"]
    assert all(r["worker"].startswith("tcp://127.0.0.1:") for r in table)


def test_a_scheduler_that_cannot_be_reached_is_one_line(riser_folder, tmp_path, capsys):
    riser = riser_folder("cluster_none")
    argv = ["sweep", str(riser), "--stop", "1.2", "--grid", "actuator.effectiveness_d=0.5",
            "--scheduler", "tcp://127.0.0.1:9", "--no-plots", "--out", str(tmp_path)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "--scheduler tcp://127.0.0.1:9: cannot connect" in err[-1], err
    assert not any("Traceback" in line for line in err), err
    assert not (tmp_path / "sweep.csv").exists()


def _worker_of(address: str, name: str) -> str:
    with distributed.Client(address, timeout="20s") as client:
        return next(a for a, info in client.scheduler_info()["workers"].items()
                    if info["name"] == name)


def test_a_worker_without_the_package_is_named_and_gets_no_case(riser_copy, tmp_path,
                                                                  caplog):
    system = load_system(riser_copy)
    cases = grid_cases([parse_grid(text) for text in GRID])
    with _cluster(tmp_path, lacking=("w2",)) as (address, _):
        good, bad = _worker_of(address, "w1"), _worker_of(address, "w2")
        with caplog.at_level("WARNING", logger="ssp"):
            rows = run_sweep(system, Settings(stop=0.12), cases, scheduler=address)
    assert [row["error"] for row in rows] == [""] * len(cases)
    assert {row["worker"] for row in rows} == {good}
    warned = [r.getMessage() for r in caplog.records if r.name.startswith("ssp")]
    assert len(warned) == 1 and bad in warned[0] and "ModuleNotFoundError" in warned[0], \
        warned


def test_a_cluster_none_of_whose_workers_has_the_package_is_one_line(riser_folder,
                                                                      tmp_path, capsys):
    with _cluster(tmp_path, names=("w1",), lacking=("w1",)) as (address, _):
        bad = _worker_of(address, "w1")
        status = main(["sweep", str(riser_folder("lacking")), "--grid", GRID[0],
                       "--stop", "0.12", "--scheduler", address, "--out",
                       str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 2, err
    lines = err.strip().splitlines()
    assert lines == [line for line in lines if line.startswith("riser-cosim: ")], err
    assert lines[-1].startswith("riser-cosim: error: sweep: no worker of the cluster can "
                                f"import riser-cosim (worker {bad}: "), err
    assert not (tmp_path / "out" / "sweep.csv").exists()
