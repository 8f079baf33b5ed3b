"""The console script takes the signals from its first line: a signal that arrives while
the command line is still being imported ends it with one line and 128 + n, as one that
arrives later does."""
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# the signal arrives while ``from .cli import main`` runs, as a user's Ctrl-C or a
# scheduler's SIGTERM may in the first tenths of a second
_EARLY = """
import builtins, os, signal, sys
import ssp.console
real, number = builtins.__import__, getattr(signal, sys.argv[1])
def importing(name, *args, **kwargs):
    if name == "cli":
        os.kill(os.getpid(), number)
    return real(name, *args, **kwargs)
builtins.__import__ = importing
sys.argv[1:] = ["--help"]
sys.exit(ssp.console.main())
"""


@pytest.mark.processes
@pytest.mark.parametrize("name", ["SIGINT", "SIGTERM", "SIGHUP"])
def test_a_signal_while_the_command_line_is_imported_is_one_line(name):
    done = subprocess.run([sys.executable, "-c", _EARLY, name], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    number = getattr(signal, name)
    assert done.returncode == 128 + number, (done.returncode, done.stderr)
    assert done.stderr == f"riser-cosim: error: interrupted by {name}\n"
    assert done.stdout == ""


@pytest.mark.processes
def test_the_console_script_runs_the_command_line():
    done = subprocess.run([sys.executable, "-c", "import sys, ssp.console; "
                           "sys.argv[1:] = ['--version']; sys.exit(ssp.console.main())"],
                          cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("riser-cosim ")


@pytest.mark.processes
def test_an_ignored_sighup_stays_ignored():
    """Under nohup SIGHUP is ignored: the console script leaves it so."""
    code = ("import signal, sys, ssp.console; signal.signal(signal.SIGHUP, signal.SIG_IGN); "
            "import ssp.cli; ssp.cli.main = lambda: "
            "print(signal.getsignal(signal.SIGHUP) is signal.SIG_IGN) or 0; "
            "sys.exit(ssp.console.main())")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=60)
    assert (done.returncode, done.stdout) == (0, "True\n"), done.stderr
