"""A sweep on a LocalCluster stopped by SIGTERM: while the cluster starts (one line, exit
143, no Dask traceback, no work folder or worker lock left) and mid-sweep (no unzipped
FMU left, the finished cases kept)."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("dask.distributed")
pytestmark = [pytest.mark.slow, pytest.mark.integration, pytest.mark.processes]
ROOT = Path(__file__).resolve().parents[1]


def start(args, private: Path):
    """``python -m ssp.cli ARGS`` of this tree, with ``private`` as its TMPDIR."""
    private.mkdir(exist_ok=True)
    env = {**os.environ, "TMPDIR": str(private), "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-m", "ssp.cli", *args], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for(found, process, limit: float = 90.0):
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        assert process.poll() is None, process.communicate()
        hit = found()
        if hit:
            return hit
        time.sleep(0.02)
    process.kill()
    raise AssertionError(f"not seen within {limit} s: {process.communicate()}")


def left_in(private: Path, limit: float = 20.0) -> list[str]:
    """What is still in ``private`` once it settles (the workers may end a little after
    the command)."""
    deadline = time.monotonic() + limit
    while True:
        left = sorted(str(p.relative_to(private)) for p in private.rglob("*"))
        if not left or time.monotonic() > deadline:
            return left
        time.sleep(0.2)


@pytest.fixture
def riser(riser_folder):
    return riser_folder("sweep_signals")


def _stopped(process) -> list[str]:
    process.send_signal(signal.SIGTERM)
    try:
        _, err = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 143, err
    assert "Traceback" not in err, err
    return err.strip().splitlines()


def test_sigterm_while_the_cluster_starts(riser, tmp_path):
    private = tmp_path / "private"
    process = start(["sweep", str(riser), "--workers", "2", "--stop", "30", "--no-plots",
                     "--grid", "actuator.effectiveness_d=0.5,1", "--out",
                     str(tmp_path / "out")], private)
    # the moment: the cluster's workers are making their folders, no case has begun
    wait_for(lambda: list(private.glob("riser_batch_*/**/worker-*")), process)
    lines = _stopped(process)
    assert len(lines) == 2 and "sweep of 2 cases" in lines[0], lines
    assert lines[1] == "riser-cosim: error: interrupted by SIGTERM", lines
    assert left_in(private) == []
    assert not (tmp_path / "out" / "sweep.csv").exists()


def test_sigterm_mid_sweep_leaves_no_unzipped_fmu(riser, tmp_path):
    private = tmp_path / "private"
    process = start(["sweep", str(riser), "--workers", "2", "--stop", "60", "--no-plots",
                     "--grid", "actuator.effectiveness_d=0.2,0.4,0.6,0.8,1", "--out",
                     str(tmp_path / "out")], private)
    wait_for(lambda: list(private.glob("riser_batch_*/riser_cosim_*")), process)
    time.sleep(0.5)
    lines = _stopped(process)
    assert "interrupted by SIGTERM" in lines[-1], lines
    assert not list(private.rglob("riser_cosim_*"))
    assert left_in(private) == []


def test_sigterm_inside_an_fmus_python_ends_a_sweep_run_here(test_fmus, tmp_path):
    """With --workers 0 the cases run in this process: a SIGTERM while an FMU's own
    Python runs (it sleeps in exitInitializationMode) is reported by the FMU as a failed
    call; the sweep still ends as interrupted, not with an error row and the next case."""
    from systems import write_loop_ssd

    loop = write_loop_ssd(tmp_path / "sys", test_fmus)
    process = start(["sweep", str(loop), "--workers", "0", "--swap",
                     f"integrator={test_fmus['crashy']}", "--grid",
                     "integrator.hang_in_init=1,2", "--out", str(tmp_path / "out")],
                    tmp_path / "private")
    time.sleep(4.0)  # the first case is in exitInitializationMode by then
    process.send_signal(signal.SIGTERM)
    try:
        _, err = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    lines = err.strip().splitlines()
    assert process.returncode == 143, err
    assert lines[-1].startswith("riser-cosim: error: interrupted by SIGTERM"), err
    assert "Traceback" not in err
