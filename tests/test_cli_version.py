"""``riser-cosim --version``: the version of the package metadata, without the engine."""
import os
import shutil
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

from ssp.cli import main

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("numpy", "scipy", "fmpy", "lxml", "pythonfmu", "ssp.cosim", "ssp.description",
         "ssp.riser")
VERSION_LINE = f"riser-cosim {metadata.version('riser-cosim')}\n"


def _env():
    return {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}


def test_the_version_comes_from_the_metadata_and_imports_no_engine():
    probe = ("import sys\nfrom ssp.cli import main\ncode = main(['--version'])\n"
             f"print([m for m in {HEAVY!r} if m in sys.modules])\nsys.exit(code)\n")
    done = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, env=_env(),
                          capture_output=True, text=True, timeout=120)
    assert (done.returncode, done.stderr) == (0, "")
    assert done.stdout == VERSION_LINE + "[]\n"


def test_the_console_script_prints_the_version():
    script = shutil.which("riser-cosim")
    if script is None:
        pytest.skip("the riser-cosim script is not installed (pip install -e .)")
    done = subprocess.run([script, "--version"], cwd=ROOT, env=_env(), capture_output=True,
                          text=True, timeout=120)
    assert (done.returncode, done.stdout, done.stderr) == (0, VERSION_LINE, "")


def test_the_version_option_after_another_option_prints_the_same(capsys):
    assert main(["--traceback", "--version"]) == 0
    assert capsys.readouterr().out == VERSION_LINE


def test_a_package_without_metadata_says_so(capsys, monkeypatch):
    def missing(name):
        raise metadata.PackageNotFoundError(name)
    monkeypatch.setattr(metadata, "version", missing)
    assert main(["--version"]) == 0
    assert capsys.readouterr().out == ("riser-cosim (version unknown: the package is not "
                                       "installed; pip install -e .)\n")
