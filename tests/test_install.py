"""An installed copy (not editable) runs from a read-only site-packages and writes nothing
into it: built FMUs and compiled kernels go to the user cache ($RISER_COSIM_CACHE here).

The package is installed with ``pip install --no-deps --no-build-isolation --target``
(no network), from a copy of the sources so that the build writes nothing into this
tree. The folder is made read-only with a read-only bind mount in a private mount
namespace (``unshare --mount``), which holds for root too; where that is refused, by
taking away the write permission bits (which root ignores). In any case the test
compares a snapshot of every path, size and mtime under the installed folder before
and after the run, and runs once more with the folder writable: an installed copy
writes nothing into it even where it could.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import ckernel
from fmus.build import ROOT

pytestmark = [pytest.mark.slow, pytest.mark.processes]

#: what the wheel is made of: pyproject.toml names README.md and these packages
SOURCES = ("pyproject.toml", "README.md", "plant", "actuator", "controller", "ckernel",
           "ssp", "fmus")
LEFTOVERS = shutil.ignore_patterns("__pycache__", "*.pyc", "*.fmu", "*.ssp", "*.so",
                                   "*.egg-info", "build")


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """A non-editable installation of this tree: the folder given to ``--target``."""
    pytest.importorskip("pip")
    work = tmp_path_factory.mktemp("install")
    source = work / "source"
    source.mkdir()
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, source / name, ignore=LEFTOVERS)
        else:
            shutil.copy2(ROOT / name, source / name)
    site = work / "site"
    done = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps",
                           "--no-build-isolation", "--no-index", "--quiet", "--target",
                           str(site), str(source)],
                          capture_output=True, text=True, timeout=600, cwd=work)
    assert done.returncode == 0, done.stderr
    assert not (site / "pyproject.toml").exists()
    return site


def snapshot(folder: Path) -> dict[str, tuple[int, int]]:
    """(size, mtime in ns) of every file and folder under ``folder``."""
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in [folder, *folder.rglob("*")]}


def environment(site: Path, cache: Path) -> dict[str, str]:
    """The installed copy first on the path (before the editable install of this tree);
    the cache in the test's folder."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "CC")}
    return {**env, "PYTHONPATH": str(site), ckernel.CACHE_VARIABLE: str(cache)}


READ_ONLY = ('mount --bind "$SITE" "$SITE" && mount -o remount,bind,ro "$SITE" && '
             '! touch "$SITE/.probe" 2>/dev/null && exec "$@"')


@contextlib.contextmanager
def made_read_only(site: Path, command: list[str]):
    """(``command`` run with ``site`` read-only, how it is made so) for the block."""
    unshare = shutil.which("unshare")
    if unshare:
        probe = subprocess.run([unshare, "--mount", "sh", "-c", READ_ONLY, "sh", "true"],
                               env={**os.environ, "SITE": str(site)}, capture_output=True)
        if probe.returncode == 0:
            yield [unshare, "--mount", "sh", "-c", READ_ONLY, "sh", *command], "bind mount"
            return
    if os.geteuid() == 0:
        yield command, "snapshot only (root without a private mount namespace)"
        return
    modes = {p: p.stat().st_mode for p in [site, *site.rglob("*")] if not p.is_symlink()}
    for path, mode in modes.items():
        path.chmod(mode & ~0o222)
    try:
        yield command, "permission bits"
    finally:
        for path, mode in modes.items():
            path.chmod(mode)


def test_the_installed_copy_is_the_one_that_runs(installed, tmp_path):
    code = "import ckernel, fmus, ssp; print(ssp.__file__, fmus.__file__, ckernel.__file__)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=environment(installed, tmp_path / "cache"), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert all(Path(f).is_relative_to(installed) for f in done.stdout.split())


@pytest.mark.parametrize("read_only", [True, False], ids=["read-only", "writable"])
def test_runs_from_site_packages_writing_nothing_there(installed, tmp_path, read_only):
    """Read-only, the run must not need to write there; writable, it must not even try."""
    cache, empty = tmp_path / "cache", tmp_path / "empty"
    empty.mkdir()
    command = [sys.executable, str(installed / "bin" / "riser-cosim"), "run", "--stop", "1.2"]
    env = {**environment(installed, cache), "SITE": str(installed),
           "PYTHONDONTWRITEBYTECODE": "1"}
    before = snapshot(installed)
    with (made_read_only(installed, command) if read_only
          else contextlib.nullcontext((command, "writable"))) as (command, how):
        done = subprocess.run(command, capture_output=True, text=True, timeout=600,
                              env=env, cwd=empty)
        assert done.returncode == 0, f"({how})\n{done.stderr}"
        assert snapshot(installed) == before, how
    assert (empty / "results" / "riser.csv").is_file()
    assert sorted(p.name for p in empty.iterdir()) == ["results"]
    built = sorted(p.name for p in cache.glob("fmus/*/*.fmu"))
    assert built == ["actuator.fmu", "afftc.fmu", "riser_plant.fmu"]
    if ckernel.compiler() is not None:
        assert len(list(cache.glob(f"kernels/*/kernel-*{ckernel.SUFFIX}"))) == 3
        # the CSV formatter's source is installed too: the writer compiled it
        assert len(list(cache.glob(f"kernels/*/csvformat-*{ckernel.SUFFIX}"))) == 1


def test_fmu_dir_chooses_the_folder_of_the_built_fmus(installed, tmp_path):
    script = installed / "bin" / "riser-cosim"
    done = subprocess.run([sys.executable, str(script), "run", "--stop", "0.12",
                           "--fmu-dir", "mine", "--swap", "controller=pd.fmu"],
                          capture_output=True, text=True, timeout=600,
                          env=environment(installed, tmp_path / "cache"), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in (tmp_path / "mine").iterdir()) == [
        "actuator.fmu", "afftc.fmu", "pd.fmu", "riser_plant.fmu"]
    assert not list((tmp_path / "cache").glob("fmus/*/*.fmu"))


@pytest.mark.skipif(ckernel.compiler() is None, reason="the native editions need a C compiler")
def test_the_installed_copy_builds_the_native_editions(installed, tmp_path):
    """Their C sources (fmus/csrc) are installed with the package."""
    script = installed / "bin" / "riser-cosim"
    done = subprocess.run([sys.executable, str(script), "build", "--native", "out"],
                          capture_output=True, text=True, timeout=600,
                          env=environment(installed, tmp_path / "cache"), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    built = sorted(p.name for p in (tmp_path / "out" / "native").iterdir())
    assert built == ["actuator.fmu", "afftc.fmu", "afftc_no_inverse.fmu",
                     "afftc_nonsmooth.fmu", "none.fmu", "pd.fmu", "riser.ssp",
                     "riser_plant.fmu"]
