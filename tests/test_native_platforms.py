"""The native FMUs' binaries on both platforms: what they link, and win64 under wine.

The linux64 binary needs only libc and libm (no libpython: the native editions carry no
Python); the win64 DLL only KERNEL32 and msvcrt. fmus/host/fmi2_host.c cross-compiled
with mingw-w64 runs each FMU's DLL under wine and must give what the same host gives with
the linux64 binary, every output at every step within 1e-12 relative (the two libms may
differ in the last bit).
"""
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from fmus.host import compile_host, run_host, unpack_fmu, write_input_table
from fmus.nativebuild import WIN64_COMPILER
from host_runs import STEP, STOP, TIMES, TOLERANCE, _disagreement, _inputs

pytestmark = pytest.mark.integration

#: what a linux64 binary of a native FMU may list in ldd
ALLOWED_LINUX = re.compile(r"^(linux-vdso\.so\.1|libc\.so\.6|libm\.so\.6|"
                           r"/lib(64|/x86_64-linux-gnu)/ld-linux-x86-64\.so\.2)$")
#: what a win64 DLL may import
ALLOWED_WINDOWS = {"kernel32.dll", "msvcrt.dll"}


@pytest.fixture(scope="module")
def folders(native_fmus, tmp_path_factory):
    base = tmp_path_factory.mktemp("native_platforms")
    return {name: unpack_fmu(native_fmus[name], base / name)
            for name in ("riser_plant", "actuator", "afftc")}


def _binaries(folder: Path, platform: str) -> list[Path]:
    found = sorted((folder / "binaries" / platform).glob("*"))
    assert found, f"{folder.name}: no binaries/{platform}"
    return found


def test_fmpy_validates_every_native_fmu(native_fmus):
    from fmpy.validation import validate_fmu

    for name, fmu in native_fmus.items():
        assert validate_fmu(str(fmu)) == [], name


def test_the_linux64_binaries_need_only_libc_and_libm(folders):
    if shutil.which("ldd") is None:
        pytest.skip("ldd is not installed")
    for name, folder in folders.items():
        for binary in _binaries(folder, "linux64"):
            listed = subprocess.run(["ldd", str(binary)], capture_output=True, text=True,
                                    check=True).stdout
            libraries = [line.split()[0] for line in listed.splitlines() if line.strip()]
            assert "libm.so.6" in libraries and "libc.so.6" in libraries, listed
            assert not [lib for lib in libraries if "python" in lib], f"{name}: {listed}"
            assert all(ALLOWED_LINUX.match(lib) for lib in libraries), f"{name}: {listed}"


def test_the_win64_dlls_import_only_the_system_dlls(folders):
    objdump = shutil.which("x86_64-w64-mingw32-objdump")
    if objdump is None or shutil.which(WIN64_COMPILER) is None:
        pytest.skip(f"{WIN64_COMPILER} is not installed: no win64 binaries "
                    "(apt-get install gcc-mingw-w64-x86-64)")
    for name, folder in folders.items():
        for dll in _binaries(folder, "win64"):
            table = subprocess.run([objdump, "-p", str(dll)], capture_output=True, text=True,
                                   check=True).stdout
            imports = {m.lower() for m in re.findall(r"DLL Name: (\S+)", table)}
            assert imports and imports <= ALLOWED_WINDOWS, f"{name}: {imports}"
            exports = re.findall(r"\]\s+(fmi2\w+)", table)
            assert {"fmi2Instantiate", "fmi2DoStep", "fmi2GetReal"} <= set(exports), name


# -- win64 under wine -------------------------------------------------------------------

def _windows_path(path: Path) -> str:
    """The path under wine's drive Z:, which maps the root of this file system."""
    return "Z:" + str(Path(path).resolve()).replace("/", "\\")


@pytest.fixture(scope="session")
def wine(tmp_path_factory):
    """(wine command, environment, win64 fmi2_host.exe) with a private prefix, started
    once per session (the first start writes the prefix: 5 to 60 s) and stopped at the
    end."""
    if shutil.which(WIN64_COMPILER) is None:
        pytest.skip(f"{WIN64_COMPILER} is not installed (apt-get install "
                    "gcc-mingw-w64-x86-64)")
    command = shutil.which("wine64") or shutil.which("wine")
    if command is None:
        pytest.skip("wine is not installed (apt-get install wine64)")
    exe = compile_host(tmp_path_factory.mktemp("host_win64"), cc=WIN64_COMPILER)
    env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": os.environ.get("HOME", "/"),
           "WINEDEBUG": "-all", "WINEDLLOVERRIDES": "mscoree,mshtml=",
           "WINEPREFIX": str(tmp_path_factory.mktemp("wineprefix"))}
    first = subprocess.run([command, str(exe)], capture_output=True, text=True, env=env,
                           timeout=300)
    assert first.returncode == 2 and "usage: fmi2_host" in first.stderr, first.stderr
    server = shutil.which("wineserver")
    if server is not None:   # kept running between the runs (each start costs seconds);
        # it forks into the background, so no pipe of ours may stay open in it
        subprocess.run([server, "-p"], env=env, stdin=subprocess.DEVNULL,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=60)
    yield command, env, exe
    if server is not None:
        subprocess.run([server, "-k"], env=env, stdin=subprocess.DEVNULL,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=60)


def _wine_run(wine, args, log: Path) -> tuple[int, str]:
    """Run fmi2_host.exe under wine with ``args``: (exit status, standard error). The
    output goes through a file, not a pipe: wine's services, which outlive the run in
    the kept server, would hold a pipe open."""
    command, env, exe = wine
    with open(log, "w+") as out:
        code = subprocess.run([command, str(exe), *args], stdin=subprocess.DEVNULL,
                              stdout=out, stderr=out, env=env, timeout=300).returncode
        out.seek(0)
        return code, out.read().replace("\r\n", "\n")


def _run_wine(wine, folder, csv, table):
    code, text = _wine_run(wine, ["-t", repr(STOP), "-h", repr(STEP), "-U", _windows_path(table),
                                  "-c", _windows_path(csv), _windows_path(folder)],
                           Path(csv).with_suffix(".log"))
    assert code == 0, text
    with open(csv) as f:
        names = f.readline().strip().split(",")
    import numpy as np

    return names, np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)


@pytest.mark.parametrize("name", ["riser_plant", "actuator", "afftc"])
def test_win64_under_wine_gives_what_linux64_gives(wine, host, folders, tmp_path, name):
    import numpy as np

    table = write_input_table(tmp_path / "inputs.csv", TIMES, _inputs(name))
    linux = run_host(host, folders[name], stop=STOP, step=STEP, input_table=table, env={},
                     csv=tmp_path / "linux.csv")
    assert linux.returncode == 0, linux.stderr
    names, windows = _run_wine(wine, folders[name], tmp_path / "win64.csv", table)
    assert names == linux.names
    assert windows.shape == linux.values.shape == (len(TIMES), len(names))
    np.testing.assert_array_equal(windows[:, 0], linux.values[:, 0])
    assert np.ptp(linux.values[:, 1:], axis=0).max() > 0
    assert _disagreement(windows[:, 1:], linux.values[:, 1:]) <= TOLERANCE


def test_a_win64_error_reads_as_on_linux(wine, host, folders, tmp_path):
    """A model's error through the DLL: the same log line (mingw's printf, not msvcrt's)."""
    folder = folders["riser_plant"]
    code, text = _wine_run(wine, ["-t", "1", "-h", "0.1", "-p", "L=-1e-05", "-c",
                                  _windows_path(tmp_path / "w.csv"), _windows_path(folder)],
                           tmp_path / "w.log")
    linux = run_host(host, folder, stop=1.0, step=0.1, parameters=["L=-1e-05"], env={},
                     csv=tmp_path / "l.csv")
    assert code == linux.returncode == 1, text
    line = [x for x in linux.stderr.splitlines() if "parameter 'L' = -1e-05" in x]
    assert line and line[0] in text.splitlines(), text
