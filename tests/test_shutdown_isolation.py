"""Bounded isolated calls and a clean stop while the workers start: ``--timeout`` bounds
the loading of the FMU's binary and every FMI call, the error names the call that hung,
and a signal while a worker starts ends the run with one line, no worker left behind."""
import os
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

from ssp.cosim import read_csv
from systems import one_error, write_loop_ssd

pytestmark = [pytest.mark.integration, pytest.mark.processes]
ROOT = Path(__file__).resolve().parents[1]

# a shared library whose loading never ends (its constructor sleeps); with
# RISER_TEST_LOADING set, it first writes its process id to that file
HANGING_LIBRARY = r"""
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>
__attribute__((constructor)) static void hang(void) {
    const char *marker = getenv("RISER_TEST_LOADING");
    if (marker) { FILE *f = fopen(marker, "w"); fprintf(f, "%d", getpid()); fclose(f); }
    sleep(3600);
}
"""

# run at the start of every Python of the test's command (through PYTHONPATH): a worker
# of an isolated FMU (python -u -c "... serve(...)") writes its process id to the file
# RISER_TEST_WORKER_START and sleeps 3 s before its imports, the moment a signal hits
SLOW_WORKER_START = """
import os, sys, time
marker = os.environ.get("RISER_TEST_WORKER_START")
if marker and any("isolation import serve" in a for a in sys.orig_argv):
    with open(marker, "w") as f:
        f.write(str(os.getpid()))
    time.sleep(3.0)
"""


@pytest.fixture
def loop(tmp_path, test_fmus, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return write_loop_ssd(tmp_path / "sys", test_fmus)



def start(args, tmp_path, **env):
    """``python -m ssp.cli ARGS`` of this tree, with a private TMPDIR and ``env``."""
    private = tmp_path / "private_tmp"
    private.mkdir(exist_ok=True)
    path = os.pathsep.join([*env.pop("PREPEND", []), str(ROOT)])
    env = {**os.environ, "TMPDIR": str(private), "PYTHONPATH": path, **env}
    process = subprocess.Popen([sys.executable, "-m", "ssp.cli", *args], cwd=ROOT, env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return process, private


def wait_for(path: Path, process, limit: float = 60.0) -> int:
    """The process id written to ``path`` once it is there."""
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        assert process.poll() is None, process.communicate()
        if path.exists() and path.read_text():
            return int(path.read_text())
        time.sleep(0.02)
    raise AssertionError(f"no {path} within {limit} s")


def gone(pid: int, limit: float = 10.0) -> bool:
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    return False


@pytest.fixture
def hanging_gain(tmp_path, test_fmus):
    """The gain FMU with a binary whose loading hangs."""
    if shutil.which("cc") is None:
        pytest.skip("no C compiler")
    source = tmp_path / "hang.c"
    source.write_text(HANGING_LIBRARY)
    library = tmp_path / "gain.so"
    subprocess.run(["cc", "-shared", "-fPIC", "-o", str(library), str(source)], check=True)
    fmu = tmp_path / "gain.fmu"
    with zipfile.ZipFile(test_fmus["gain"]) as old, zipfile.ZipFile(fmu, "w") as new:
        for item in old.infolist():
            data = old.read(item)
            if item.filename.startswith("binaries/linux64/"):
                data = library.read_bytes()
            new.writestr(item, data)
    return fmu


# the step from t = 1 s hangs in fmi2GetReal (rows up to 1 s); mode 8 in fmi2SetReal
# before the step from t = 1.1 s (rows up to 1.1 s)
@pytest.mark.parametrize("mode, call, rows", [(7, "fmi2GetReal", 11), (8, "fmi2SetReal", 12)])
def test_a_hang_in_a_step_names_the_call_that_hung(capsys, loop, test_fmus, private_tmp,
                                                   mode, call, rows):
    out = loop.parent / "r.csv"
    _, line = one_error(capsys, ["run", str(loop), "--isolate", "--timeout", "1.5",
                              "--out", str(out), "--swap", f"integrator={test_fmus['crashy']}",
                              "--param", f"integrator.mode={mode}"], code=1)
    assert "component 'integrator' (crashy.fmu)" in line
    assert f"{call} did not return within 1.5 s" in line, line
    assert "fmi2DoStep" not in line
    assert len(read_csv(out)[1]) == rows
    assert list(private_tmp.iterdir()) == []


def test_the_timeout_bounds_the_loading_of_the_binary(loop, tmp_path, hanging_gain):
    process, private = start(["run", str(loop), "--isolate", "--timeout", "2",
                              "--swap", f"gain={hanging_gain}",
                              "--out", str(tmp_path / "r.csv")], tmp_path)
    began = time.monotonic()
    _, err = process.communicate(timeout=15)  # it waited 120 s before
    assert time.monotonic() - began < 15
    assert process.returncode == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "component 'gain'" in lines[0], err
    assert "loading the FMU's binary did not return within 2 s" in lines[0]
    assert list(private.iterdir()) == []


@pytest.mark.parametrize("number", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP])
def test_a_signal_while_a_worker_starts_ends_it_with_one_line(loop, tmp_path, number):
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(SLOW_WORKER_START)
    marker = tmp_path / "worker.pid"
    process, private = start(["run", str(loop), "--isolate", "--out", str(tmp_path / "r.csv")],
                             tmp_path, PREPEND=[str(hook)],
                             RISER_TEST_WORKER_START=str(marker))
    worker = wait_for(marker, process)
    process.send_signal(number)
    _, err = process.communicate(timeout=60)  # the pipe closes once the worker is gone too
    assert process.returncode == 128 + number, err
    lines = err.strip().splitlines()
    name = signal.Signals(number).name
    assert len(lines) == 1 and lines[0] == f"riser-cosim: error: interrupted by {name}", err
    assert gone(worker)
    assert list(private.iterdir()) == []


def test_a_signal_while_the_binary_loads_stops_the_worker(loop, tmp_path, hanging_gain):
    marker = tmp_path / "loading.pid"
    process, private = start(["run", str(loop), "--isolate", "--swap", f"gain={hanging_gain}",
                              "--out", str(tmp_path / "r.csv")], tmp_path,
                             RISER_TEST_LOADING=str(marker))
    worker = wait_for(marker, process)
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 143, err
    assert err.strip() == "riser-cosim: error: interrupted by SIGTERM", err
    assert gone(worker)
    assert list(private.iterdir()) == []


def test_without_memfd_the_shared_byte_is_an_unlinked_file(loop, test_fmus, private_tmp,
                                                           monkeypatch):
    from ssp.cosim import Settings, Simulation, isolation
    from ssp.description import Override, load_system
    from ssp.errors import SimulationError

    monkeypatch.delattr(isolation.os, "memfd_create")  # as on a system without memfd
    system = load_system(loop).with_source("integrator", test_fmus["crashy"])
    settings = Settings(isolate=True, timeout=1.5, params=[Override.parse("integrator.mode=7")])
    with pytest.raises(SimulationError, match="fmi2GetReal did not return within 1.5 s"):
        with Simulation(system, settings) as sim:
            sim.run()
    assert sim.result.rows == 11
    assert list(private_tmp.iterdir()) == []
