"""fmutool -check (fmu-manipulation-toolbox) on every FMU, FMI 2.0 and FMI 3.0, pythonfmu
and native editions: no complaint."""
import shutil
import subprocess

import pytest

pytestmark = pytest.mark.integration


def _check(fmu):
    fmutool = shutil.which("fmutool")
    if fmutool is None:
        pytest.skip("fmutool is not on PATH: pip install fmu-manipulation-toolbox")
    return subprocess.run([fmutool, "-input", str(fmu), "-check"], capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize("edition, version", [("built_fmus", "2.0"), ("built_fmus_fmi3", "3.0"),
                                              ("native_fmus", "2.0")])
def test_fmutool_finds_nothing_to_complain_about(request, edition, version):
    for name, fmu in request.getfixturevalue(edition).items():
        run = _check(fmu)
        out = run.stdout + run.stderr
        assert run.returncode == 0, f"{name}: {out}"
        assert f"This FMU seems to be compliant with FMI-{version}." in out, f"{name}: {out}"
        assert f"No semantic error against the FMI-{version[0]} standard." in out, \
            f"{name}: {out}"
        complaints = [line for line in out.splitlines()
                      if line.split("|")[0].strip() in ("WARNING", "ERROR", "CRITICAL")]
        assert not complaints, f"{name}: {complaints}"
