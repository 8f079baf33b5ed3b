"""A clean stop at any moment: SIGINT, SIGTERM or SIGHUP during the last step, after it
(the FMUs' clean-up), while the report is written or while the FMUs are built ends the
command with one line naming the signal, exit status 128 + n, no traceback and nothing
left in the temporary folder or beside the results. Each moment is hit on purpose: the
test FMU crashy pauses there (CRASHY_PAUSE), or the test waits for the first file of
the stage it stops."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from systems import write_loop_ssd

pytestmark = [pytest.mark.integration, pytest.mark.processes]
ROOT = Path(__file__).resolve().parents[1]
SIGNALS = [signal.SIGTERM, signal.SIGINT, signal.SIGHUP]


def start(args, tmp_path, **env):
    private = tmp_path / "private_tmp"
    private.mkdir(exist_ok=True)
    env = {**os.environ, "TMPDIR": str(private), "PYTHONPATH": str(ROOT), **env}
    process = subprocess.Popen([sys.executable, "-m", "ssp.cli", *args], cwd=tmp_path,
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    return process, private


def wait_until(found, process, limit: float = 120.0):
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        hit = found()
        if hit:
            return hit
        assert process.poll() is None, process.communicate()
        time.sleep(0.01)
    raise AssertionError(f"the moment did not come within {limit} s")


def stopped(process, number) -> str:
    """Send ``number``; the one line the command ends with (checked)."""
    process.send_signal(number)
    _, err = process.communicate(timeout=120)
    name = signal.Signals(number).name
    assert process.returncode == 128 + number, err
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert lines and lines[-1].startswith(f"riser-cosim: error: interrupted by {name}"), err
    errors = [line for line in lines if line.startswith("riser-cosim: error:")]
    assert len(errors) == 1, err
    return lines[-1]


def leftovers(*folders) -> list[str]:
    return [p.name for folder in folders for p in Path(folder).iterdir()
            if p.name.endswith((".tmp", ".partial")) or p.name.startswith(".")
            or folder.name == "private_tmp"]


@pytest.fixture
def loop(tmp_path, test_fmus):
    return write_loop_ssd(tmp_path / "sys", test_fmus)


def crashy_run(test_fmus, *more):
    return ["--swap", f"integrator={test_fmus['crashy']}", "--param", "integrator.at=1.9",
            *more]


# in process, a signal that an FMU's Python swallows in fmi2Terminate is not reported
# (the run has ended; the command exits as it would have): isolated only
@pytest.mark.parametrize("where, isolate", [("last_step", False), ("last_step", True),
                                            ("terminate", True)])
@pytest.mark.parametrize("number", SIGNALS)
def test_a_signal_in_the_last_step_or_the_clean_up(loop, tmp_path, test_fmus, where,
                                                   isolate, number):
    marker = tmp_path / "paused"
    out = tmp_path / "out" / "r.csv"
    args = ["run", str(loop), "--out", str(out), *crashy_run(test_fmus)]
    process, private = start(args + (["--isolate"] if isolate else []), tmp_path,
                             CRASHY_PAUSE=f"{where}:{marker}")
    wait_until(marker.exists, process)
    stopped(process, number)
    assert leftovers(private, out.parent) == []


@pytest.mark.parametrize("number", SIGNALS)
def test_a_signal_while_the_report_is_written(loop, tmp_path, test_fmus, number):
    out = tmp_path / "cmp"
    process, private = start(["compare", str(loop), "--out", str(out),
                              "--swap", f"integrator={test_fmus['integrator']}",
                              "--swap", f"integrator={test_fmus['crashy']}"], tmp_path)
    # the report begins once the last variant's CSV is complete: its metrics, then the
    # figures (each takes a good part of a second to draw)
    wait_until(lambda: out.exists() and any(p.suffix in (".md", ".png") or
                                            p.name.endswith(".tmp") and "csv" not in p.name
                                            for p in out.iterdir()), process)
    stopped(process, number)
    assert leftovers(private, out) == []


@pytest.mark.parametrize("number", SIGNALS)
def test_a_signal_while_the_fmus_are_built(tmp_path, number):
    dest = tmp_path / "built"
    process, private = start(["build", str(dest)], tmp_path)
    # each FMU is built in a folder riser_fmu_* of the temporary folder
    wait_until(lambda: list(private.glob("riser_fmu_*")), process)
    stopped(process, number)
    assert leftovers(private, *([dest] if dest.exists() else [])) == []


@pytest.mark.parametrize("number", SIGNALS)
def test_a_signal_while_the_engine_is_imported(tmp_path, number):
    # the command's own process, stopped by its signal while the command imports the
    # engine (an import hook sends it when ssp.cosim is looked for)
    code = ("import importlib.abc, os, sys, time\n"
            "class Hook(importlib.abc.MetaPathFinder):\n"
            "    def find_spec(self, name, path, target=None):\n"
            "        if name == 'ssp.cosim':\n"
            f"            os.kill(os.getpid(), {int(number)})\n"
            "            time.sleep(10)\n"
            "        return None\n"
            "sys.meta_path.insert(0, Hook())\n"
            "import ssp.cli as cli\n"
            "assert 'ssp.cosim' not in sys.modules\n"
            "sys.exit(cli.main(['validate']))\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=60)
    name = signal.Signals(number).name
    assert done.returncode == 128 + number, done.stderr
    assert done.stderr == f"riser-cosim: error: interrupted by {name}\n"
