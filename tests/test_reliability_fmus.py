"""FMUs are written by the one result writer (ssp.cosim.files): built in a private
folder, then copied into a new file beside the target (never through a symlink),
fsynced and renamed over it. A failure leaves the old FMU and nothing else; concurrent
builds of one FMU never mix bytes."""
import errno
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from fmus import build, loader
from ssp.errors import UserError

ROOT = Path(__file__).resolve().parent.parent


def _loader_available() -> bool:
    try:
        loader.runtime_text()
    except loader.LoaderUnavailableError:
        return False
    import shutil
    return shutil.which(os.environ.get("CC", "gcc")) is not None


def test_a_link_planted_beside_the_fmu_is_never_followed(tmp_path):
    """The loader's rewrite of the archive once went through a fixed name beside the FMU
    (``.NAME.fmu.partial``), opened through a symlink planted there."""
    if not _loader_available():
        pytest.skip("the loader cannot be built here")
    victim = tmp_path / "paper.ssv"
    victim.write_text("<ssv/>\n")
    dest = tmp_path / "fmus"
    dest.mkdir()
    planted = [dest / ".none.fmu.partial", dest / ".none.fmu.tmp", dest / "none.fmu.partial"]
    for link in planted:
        link.symlink_to(victim)
    fmu = build.build_one("none", dest)
    assert victim.read_text() == "<ssv/>\n"
    assert fmu.is_file() and not fmu.is_symlink()
    assert all(link.is_symlink() and link.resolve() == victim for link in planted)
    with zipfile.ZipFile(fmu) as z:
        assert loader.RUNTIME_MEMBER in z.namelist()
    assert sorted(p.name for p in dest.iterdir()) == sorted(
        ["none.fmu", *(link.name for link in planted)])


def test_a_target_that_is_a_link_is_replaced_not_followed(tmp_path):
    victim = tmp_path / "paper.ssv"
    victim.write_text("<ssv/>\n")
    (tmp_path / "none.fmu").symlink_to(victim)
    fmu = build.build_one("none", tmp_path)
    assert victim.read_text() == "<ssv/>\n"
    assert not fmu.is_symlink() and zipfile.is_zipfile(fmu)


@pytest.mark.parametrize("failing", ["loader", "fsync"])
def test_a_failed_build_leaves_the_old_fmu_and_nothing_else(tmp_path, monkeypatch, failing):
    """A failure after pythonfmu's archive is made (putting in the loader, syncing the
    copy to disk) keeps the FMU that was there and leaves no half-written one."""
    old = tmp_path / "none.fmu"
    old.write_bytes(b"the FMU of an earlier build")

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    if failing == "loader":
        monkeypatch.setattr(loader, "install_loader", full)
    else:
        monkeypatch.setattr(os, "fsync", full)
    with pytest.raises((OSError, UserError)):
        build.build_one("none", tmp_path)
    assert old.read_bytes() == b"the FMU of an earlier build"
    assert [p.name for p in tmp_path.iterdir()] == ["none.fmu"]


def test_a_new_fmu_gets_the_mode_of_an_ordinary_file(tmp_path):
    mask = os.umask(0o022)
    os.umask(mask)
    fmu = build.build_one("none", tmp_path)
    assert fmu.stat().st_mode & 0o777 == 0o666 & ~mask


def test_concurrent_builds_of_one_fmu_never_mix(tmp_path):
    """Two builders of one FMU in one folder at the same time: both succeed, and the FMU
    is one of theirs, whole."""
    script = ("import sys, pathlib; from fmus.build import build_one\n"
              "for _ in range(2): build_one('none', pathlib.Path(sys.argv[1]))\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), os.environ.get("PYTHONPATH", "")])}
    runs = [subprocess.Popen([sys.executable, "-c", script, str(tmp_path)], env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for _ in range(2)]
    for run in runs:
        _, err = run.communicate(timeout=300)
        assert run.returncode == 0, err
    assert [p.name for p in tmp_path.iterdir()] == ["none.fmu"]
    with zipfile.ZipFile(tmp_path / "none.fmu") as z:
        assert z.testzip() is None


def test_build_controller_checks_its_fmu_against_the_modules_it_packs(tmp_path):
    from ssp.riser.newcontroller import build_controller, write_controller

    files = write_controller("mine", tmp_path / "mine")
    helper = files["script"].with_name("helper.py")
    helper.write_text("GAIN = 2.0\n")
    target = files["script"].with_suffix(".fmu")
    target.symlink_to(helper)
    with pytest.raises(UserError, match=r"helper\.py"):
        build_controller(files["script"], target)
    assert helper.read_text() == "GAIN = 2.0\n"
