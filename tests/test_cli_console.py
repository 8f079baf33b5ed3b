"""The console script takes the signals from its first line: a signal that arrives while
the command line is still being imported ends it with one line and 128 + n, as one that
arrives later does. When the command is done it leaves at once, with everything done
that the interpreter's own exit would do that anyone can see."""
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


# -- the fast exit -------------------------------------------------------------------

def _leaving(body: str, tmp_path=None, **env):
    """Run ``body`` then ``sys.exit(ssp.console.leave(3))`` in a fresh process."""
    code = f"import sys, ssp.console\n{body}\nsys.exit(ssp.console.leave(3))\n"
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=60, env={**__import__("os").environ, **env})


@pytest.mark.processes
def test_leaving_runs_the_exit_handlers_and_flushes_the_output():
    done = _leaving("import atexit\n"
                    "atexit.register(lambda: print('handler', file=sys.stderr))\n"
                    "print('buffered', end='')")
    assert done.returncode == 3, done.stderr
    assert (done.stdout, done.stderr) == ("buffered", "handler\n")


@pytest.mark.processes
def test_leaving_flushes_what_c_code_printed():
    """Through a pipe C's stdout is fully buffered: os._exit alone would lose it."""
    done = _leaving("import ctypes\nctypes.CDLL(None).printf(b'from C')")
    assert (done.returncode, done.stdout) == (3, "from C"), done.stderr


@pytest.mark.processes
def test_leaving_waits_for_a_thread_the_exit_would_wait_for():
    done = _leaving("import threading, time\n"
                    "threading.Thread(target=lambda: (time.sleep(0.3), print('joined'))).start()")
    assert (done.returncode, done.stdout) == (3, "joined\n"), done.stderr


@pytest.mark.processes
def test_leaving_does_not_wait_for_a_daemon_thread():
    done = _leaving("import threading, time\n"
                    "threading.Thread(target=lambda: (time.sleep(30), print('late')),"
                    " daemon=True).start()")
    assert (done.returncode, done.stdout) == (3, ""), done.stderr


@pytest.mark.processes
def test_leaving_with_a_closed_pipe_is_one_line_and_status_2():
    """stdout's reader is gone: the flush fails, one line says so (not Python's
    'Exception ignored'), and the status is 2, as for a write failing in the command."""
    code = ("import sys, ssp.console\nprint('x' * 100)\nsys.stdin.readline()\n"
            "sys.exit(ssp.console.leave(0))\n")
    env = {k: v for k, v in __import__("os").environ.items() if k != "PYTHONUNBUFFERED"}
    process = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, env=env,
                               stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE)
    process.stdout.close()  # before the child flushes its buffered line
    process.stdin.write(b"go\n")
    process.stdin.close()
    process.wait(timeout=60)
    assert (process.returncode, process.stderr.read()) == (2, b"riser-cosim: error: Broken pipe\n")


@pytest.mark.processes
def test_a_run_through_the_console_script_leaves_no_temporary_folder(test_fmus, tmp_path):
    """The system's archive and the FMUs are unzipped into temporary folders; the exit
    handlers and the run's own clean-up remove them before the process leaves."""
    from systems import write_loop_ssd

    ssd = write_loop_ssd(tmp_path / "system", {k: test_fmus[k] for k in ("integrator", "gain")})
    archive = tmp_path / "loop.ssp"
    import zipfile

    with zipfile.ZipFile(archive, "w") as z:
        for path in ssd.parent.rglob("*"):
            if path.is_file():
                z.write(path, "SystemStructure.ssd" if path == ssd
                        else path.relative_to(ssd.parent).as_posix())
    temporary = tmp_path / "tmp"
    temporary.mkdir()
    code = ("import sys, ssp.console; sys.argv[1:] = sys.argv[2:]; "
            "sys.exit(ssp.console.main())")
    done = subprocess.run([sys.executable, "-c", code, "-", "run", str(archive), "--stop",
                           "0.3", "--step", "0.1", "--out", str(tmp_path / "r.csv")],
                          cwd=ROOT, capture_output=True, text=True, timeout=120,
                          env={**__import__("os").environ, "TMPDIR": str(temporary)})
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "r.csv").read_text().count("\n") == 5  # the header, t = 0 to 0.3
    assert list(temporary.iterdir()) == []
