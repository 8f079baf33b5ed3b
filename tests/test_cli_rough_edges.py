"""The rough edges of the user's path, one test each."""
import json
import logging
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fmus import hostenv
from ssp.cli import main
from ssp.riser import batch, metrics, shipped_scenarios
from ssp.riser.report import MANIFEST
from systems import write_loop_ssd

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def loop(tmp_path, test_fmus, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return write_loop_ssd(tmp_path / "sys", test_fmus)


def one_line(capsys, *needles):
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("riser-cosim: "), err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


# -- compare: what it leaves in its folder -----------------------------------------------

def test_compare_removes_the_files_of_its_previous_report(capsys, loop, test_fmus, tmp_path):
    out = tmp_path / "cmp"
    mine = out / "notes.csv"
    first = ["compare", str(loop), "--out", str(out), "--no-plots",
             "--swap", f"gain={test_fmus['gain']}", "--swap", f"gain={test_fmus['gain']}@k=-2"]
    assert main(first) == 0, capsys.readouterr().err
    assert (out / "gain_k=-2_.csv").is_file()
    mine.write_text("time,x\n0,1\n")  # the user's own file in the folder
    assert main(["compare", str(loop), "--out", str(out), "--no-plots",
                 "--swap", f"gain={test_fmus['gain']}@k=-1"]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [MANIFEST, "gain_k=-1_.csv", "metrics.csv", "metrics.md", "notes.csv"])
    assert (out / MANIFEST).read_text().split() == ["gain_k=-1_.csv", "metrics.md",
                                                    "metrics.csv"]


def test_compare_leaves_a_folder_it_did_not_write_alone(capsys, loop, test_fmus, tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "old.csv").write_text("time,x\n0,1\n")
    assert main(["compare", str(loop), "--out", str(out), "--no-plots",
                 "--swap", f"gain={test_fmus['gain']}"]) == 0
    assert (out / "old.csv").is_file()


# -- a shipped scenario with a shorter --stop ---------------------------------------------

@pytest.mark.integration
def test_a_shipped_scenario_with_a_shorter_stop_warns_once(capsys, tmp_path, riser_folder):
    riser = riser_folder("short")
    out = tmp_path / "short.csv"
    scenario = shipped_scenarios()["combined"]
    assert main(["run", str(riser), "--scenario", str(scenario), "--stop", "1.2",
                 "--out", str(out)]) == 0
    err = capsys.readouterr().err
    warnings = [line for line in err.splitlines() if "warning" in line]
    assert warnings == [f"riser-cosim: warning: {scenario}: 5 events at t = 50, 80, 120 s lie "
                        f"after the last step of the run (it starts at 1.14 s); skipped"]
    assert out.is_file()


# -- a file where a folder should be -------------------------------------------------------

@pytest.mark.parametrize("command", [
    ["run", "SYS", "--out", "README.md/x.csv"],
    ["compare", "SYS", "--out", "README.md/cmp", "--swap", "gain=GAIN"],
    ["sweep", "SYS", "--out", "README.md/sw", "--grid", "gain.k=1,2", "--workers", "0"],
])
def test_out_below_a_file_is_one_line(capsys, loop, test_fmus, command):
    Path("README.md").write_text("# a file\n")
    argv = [str(loop) if a == "SYS" else a for a in command]
    argv = [f"gain={test_fmus['gain']}" if a == "gain=GAIN" else a for a in argv]
    assert main(argv) == 2
    one_line(capsys, "error: --out README.md/", "README.md is a file, not a folder")
    assert Path("README.md").read_text() == "# a file\n"
    assert not list(Path(".").glob("*.tmp")) and not list(Path(".").glob(".*.tmp"))


def test_plot_out_below_a_file_is_one_line(capsys, tmp_path, monkeypatch):
    pytest.importorskip("matplotlib")
    monkeypatch.chdir(tmp_path)
    Path("README.md").write_text("x\n")
    Path("r.csv").write_text("time,plant.tip_d\n0.0,1.0\n0.5,0.5\n")
    assert main(["plot", "r.csv", "--out", "README.md/figs"]) == 2
    one_line(capsys, "README.md is a file, not a folder")


# -- host-env --------------------------------------------------------------------------------

def test_host_env_with_a_missing_command_is_one_line(capsys):
    assert main(["host-env", "--", "no-such-command-here"]) == 127
    line = one_line(capsys, "host-env: cannot run 'no-such-command-here': command not found")
    assert "b'" not in line and "Errno" not in line


def test_host_env_with_a_command_that_cannot_run(capsys, tmp_path):
    script = tmp_path / "not-executable"
    script.write_text("#!/bin/sh\n")
    assert main(["host-env", "--", str(script)]) == 126
    one_line(capsys, "Permission denied")


def test_host_env_json_path_is_the_shell_lines_path(tmp_path):
    env = dict(os.environ, PATH="/usr/local/bin:/usr/bin:/bin")
    printed = json.loads(subprocess.run(
        [sys.executable, "-m", "fmus.hostenv", "--json"], env=env, cwd=ROOT,
        capture_output=True, text=True, check=True).stdout)
    shell = subprocess.run(
        ["bash", "-c", f'eval "$({sys.executable} -m fmus.hostenv)"; '
                       'printf "%s\\n" "$PATH" "$PYTHONHOME" "$PYTHONPATH" "$LD_PRELOAD"'],
        env=env, cwd=ROOT, capture_output=True, text=True, check=True).stdout.splitlines()
    assert [printed[k] for k in ("PATH", "PYTHONHOME", "PYTHONPATH", "LD_PRELOAD")] == shell
    assert printed["PATH"].endswith(":/usr/local/bin:/usr/bin:/bin")
    assert hostenv.json_environment(base={})["PATH"] == hostenv.host_environment()["PATH"]


# -- Dask's log ------------------------------------------------------------------------------

def test_a_dask_traceback_becomes_one_line():
    stream = logging.StreamHandler(stream=__import__("io").StringIO())
    stream.setFormatter(logging.Formatter("%(name)s - %(levelname)s - %(message)s"))
    stream.addFilter(batch.OneLineLog())
    log = logging.getLogger("distributed.test_one_line")
    log.addHandler(stream)
    log.propagate = False
    try:
        raise OSError("Timed out trying to connect\nafter 10 s")
    except OSError:
        log.exception("Failed to communicate with scheduler during heartbeat.")
    log.warning("two\nlines %s", "here")
    assert stream.stream.getvalue().splitlines() == [
        "distributed.test_one_line - ERROR - Failed to communicate with scheduler during "
        "heartbeat.: OSError: Timed out trying to connect after 10 s",
        "distributed.test_one_line - WARNING - two lines here"]


@pytest.mark.integration
@pytest.mark.processes
def test_the_local_cluster_logs_warnings_on_one_line_in_every_worker():
    pytest.importorskip("dask.distributed")
    with batch.Batch(workers=1) as local:
        def state():
            logger = logging.getLogger("distributed")
            handlers = [*logger.handlers, *logging.getLogger().handlers]
            return (logger.level, all(any(type(f).__name__ == "OneLineLog" for f in h.filters)
                                      for h in handlers), bool(handlers))
        for level, filtered, has_handlers in local.client.run(state).values():
            assert level == logging.WARNING and filtered and has_handlers


# -- settling at the end of the run; results/ ignored ---------------------------------------

def test_settling_only_at_the_last_sample_is_not_settled():
    t = np.linspace(0.0, 10.0, 11)
    x = np.full_like(t, 2.0)
    x[-1] = 0.1
    assert metrics.settling_time(t, x) == np.inf
    x[-2] = 0.1
    assert metrics.settling_time(t, x) == 9.0
    assert metrics.settling_time(t, np.zeros_like(t)) == 0.0


def test_results_are_ignored_by_git():
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    for path in ("results/riser.csv", "results/compare/fig3_command_force.png",
                 "fmus/afftc.fmu", "fmus/riser.ssp"):
        assert subprocess.run(["git", "check-ignore", "-q", path], cwd=ROOT).returncode == 0, path
