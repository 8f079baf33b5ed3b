"""fmus.hostenv: the environment a non-Python host needs, for this interpreter."""
import ctypes
import json
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy
import pytest

from fmus import hostenv


def test_libpython_is_the_running_interpreters_and_exports_the_c_api():
    lib = hostenv.libpython_path()
    assert lib.is_file()
    version = f"{sys.version_info.major}.{sys.version_info.minor}"
    assert lib.name.startswith(f"libpython{version}")
    # the very symbol whose absence breaks a non-Python host
    loaded = ctypes.CDLL(str(lib))
    assert ctypes.c_void_p.in_dll(loaded, "_Py_NoneStruct") is not None
    assert hasattr(loaded, "Py_InitializeEx")


def test_environment_points_at_this_interpreter_and_its_packages():
    env = hostenv.host_environment()
    assert set(env) == set(hostenv.VARIABLES)
    assert env["PYTHONHOME"] == sys.base_prefix
    assert env["PATH"] == str(Path(sys.executable).parent)
    entries = env["PYTHONPATH"].split(os.pathsep)
    numpy_home = str(Path(numpy.__file__).resolve().parent.parent)
    assert numpy_home in entries
    stdlib = Path(sysconfig.get_paths()["stdlib"]).resolve()
    assert str(stdlib) not in entries
    assert len(entries) == len(set(entries))


def test_full_environment_keeps_what_the_caller_had():
    base = {"LD_PRELOAD": "/x/libother.so", "PATH": "/usr/bin", "HOME": "/h"}
    env = hostenv.host_environment(base)
    assert env["HOME"] == "/h"
    assert env["LD_PRELOAD"] == f"{hostenv.libpython_path()}:/x/libother.so"
    assert env["PATH"].endswith(os.pathsep + "/usr/bin")


def test_export_lines_give_the_same_values_in_a_shell(tmp_path):
    env = hostenv.host_environment()
    script = (hostenv.export_lines(env)
              + 'printf "%s\\n" "$LD_PRELOAD" "$PYTHONHOME" "$PYTHONPATH" "$PATH"\n')
    out = subprocess.run(["sh", "-c", script], capture_output=True, text=True, check=True,
                         env={"PATH": "/usr/bin:/bin"}).stdout.splitlines()
    assert out[:3] == [env["LD_PRELOAD"], env["PYTHONHOME"], env["PYTHONPATH"]]
    assert out[3] == env["PATH"] + ":/usr/bin:/bin"


def test_main_prints_json_and_export_lines(capsys):
    assert hostenv.main(["--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    expected = hostenv.host_environment()
    assert printed["PATH"] == expected["PATH"] + os.pathsep + os.environ["PATH"]
    assert {k: v for k, v in printed.items() if k != "PATH"} == {
        k: v for k, v in expected.items() if k != "PATH"}
    assert hostenv.main([]) == 0
    out = capsys.readouterr().out
    assert out.count("export ") == 4 and f"export PYTHONHOME={sys.base_prefix}" in out


def test_main_runs_a_command_in_the_environment():
    code = "import os; print(os.environ['PYTHONHOME']); print(os.environ['LD_PRELOAD'])"
    out = subprocess.run([sys.executable, "-m", "fmus.hostenv", "--", sys.executable, "-c", code],
                         capture_output=True, text=True, check=True).stdout.split()
    assert out[0] == sys.base_prefix
    assert out[1].split(":")[0] == str(hostenv.libpython_path())


def test_a_python_without_shared_libpython_is_reported(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(hostenv.sysconfig, "get_config_var", lambda name: str(tmp_path))
    monkeypatch.setattr(hostenv.sys, "base_prefix", str(tmp_path))
    with pytest.raises(hostenv.HostEnvError, match="no shared libpython"):
        hostenv.libpython_path()
    assert hostenv.main([]) == 1
    assert "no shared libpython" in capsys.readouterr().err


def test_importing_hostenv_imports_no_pythonfmu():
    code = "import sys, fmus.hostenv; sys.exit('pythonfmu' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
