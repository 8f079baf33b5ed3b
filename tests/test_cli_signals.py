"""Results that survive: rows streamed to a partial file (flushed at least every second,
renamed on success), SIGTERM and SIGHUP handled like Ctrl-C, SIGKILL leaving a readable
partial CSV, an interrupted sweep keeping its finished cases; no temporary leftovers."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ssp.cosim import read_csv
from systems import write_loop_ssd

pytestmark = [pytest.mark.integration, pytest.mark.processes]
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def loop(tmp_path, test_fmus):
    return write_loop_ssd(tmp_path / "sys", test_fmus)


def start(args, tmp_path):
    """``python -m ssp.cli ARGS`` of this tree, with a private TMPDIR."""
    private = tmp_path / "private_tmp"
    private.mkdir(exist_ok=True)
    env = {**os.environ, "TMPDIR": str(private), "PYTHONPATH": str(ROOT)}
    process = subprocess.Popen([sys.executable, "-m", "ssp.cli", *args], cwd=ROOT, env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return process, private


def streamed(out: Path) -> list[Path]:
    """The files a run writes its rows to as it goes: ``<out>.<random>.partial``."""
    return sorted(out.parent.glob(f"{out.name}.*.partial"))


def wait_for_rows(out: Path, rows: int, process, limit: float = 60.0) -> Path:
    """Wait until the streamed file of ``out`` holds more than ``rows`` rows; return it."""
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        assert process.poll() is None, process.communicate()
        found = streamed(out)
        if found and found[0].read_text().count("\n") > rows:
            return found[0]
        time.sleep(0.05)
    raise AssertionError(f"{out}: no {rows} rows streamed within {limit} s")


def long_run(fmus):
    """A run of minutes (crashy mode 6 sleeps 2 ms a step), stopped long before its end."""
    return ["--stop", "1000", "--step", "0.01", "--swap", f"integrator={fmus['crashy']}",
            "--param", "integrator.mode=6", "--param", "integrator.at=0"]


@pytest.mark.parametrize("number", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_a_signal_keeps_the_rows_and_names_itself(loop, tmp_path, test_fmus, number):
    out = tmp_path / "r.csv"
    process, private = start(["run", str(loop), *long_run(test_fmus), "--out", str(out)], tmp_path)
    wait_for_rows(out, 10, process)
    process.send_signal(number)
    _, err = process.communicate(timeout=60)
    name = signal.Signals(number).name
    assert process.returncode == 128 + number, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"riser-cosim: error: interrupted by {name}")
    assert "written to" in lines[0]
    names, data = read_csv(out)
    assert names[0] == "integrator.u" and len(data) > 10
    assert streamed(out) == []
    assert list(private.iterdir()) == []


def test_an_isolated_run_interrupted_leaves_nothing(loop, tmp_path, test_fmus):
    out = tmp_path / "r.csv"
    process, private = start(["run", str(loop), *long_run(test_fmus), "--isolate",
                              "--out", str(out)], tmp_path)
    wait_for_rows(out, 10, process)
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 143, err
    assert len(read_csv(out)[1]) > 10
    assert list(private.iterdir()) == []


def test_rows_are_flushed_every_second_and_survive_sigkill(loop, tmp_path, test_fmus):
    out = tmp_path / "r.csv"
    process, _ = start(["run", str(loop), *long_run(test_fmus), "--out", str(out)], tmp_path)
    partial = wait_for_rows(out, 1, process)  # the first rows are on disk while it runs
    first = partial.read_text().count("\n")
    time.sleep(2.5)
    assert process.poll() is None
    later = partial.read_text().count("\n")
    assert later > first  # flushed again within the 2.5 s
    process.kill()
    process.communicate(timeout=60)
    names, data = read_csv(partial)  # readable CSV up to its last complete row
    assert len(names) == 4 and len(data) >= later - 1
    assert not out.exists()


def test_a_successful_run_renames_its_partial_file(loop, tmp_path):
    out = tmp_path / "r.csv"
    process, private = start(["run", str(loop), "--out", str(out)], tmp_path)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 0, err
    assert len(read_csv(out)[1]) == 21
    assert streamed(out) == []


def test_an_interrupted_sweep_keeps_the_finished_cases(loop, tmp_path, test_fmus):
    out = tmp_path / "sweep"
    # case 1 runs its 20 steps; case 2 hangs at t = 1 s (crashy mode 4) until stopped
    process, private = start(["sweep", str(loop), "--workers", "0", "--no-plots",
                              "--out", str(out),
                              "--swap", f"integrator={test_fmus['crashy']}",
                              "--grid", "integrator.mode=0,4"], tmp_path)
    # each case unzips its two FMUs into new riser_cosim_* folders (in the sweep's work
    # folder): four names seen
    # means case 2 runs (and hangs); case 2 hangs until stopped, so past the deadline
    # case 1 has finished too
    names: set[str] = set()
    deadline = time.monotonic() + 30
    while len(names) < 4 and time.monotonic() < deadline:
        names |= {p.name for p in private.glob("*/riser_cosim_*")}
        time.sleep(0.01)
    time.sleep(0.5)
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 143, err
    line = err.strip().splitlines()[-1]
    assert "interrupted by SIGTERM" in line and "the 1 of 2 cases that finished" in line, err
    rows = (out / "sweep.csv").read_text().splitlines()
    assert len(rows) == 2 and rows[1].startswith("1,0,ok,"), rows
    assert list(private.iterdir()) == []
