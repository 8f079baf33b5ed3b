"""Our FMUs in hosts started with a plain environment: the loader finds the Python.

No LD_PRELOAD, PYTHONHOME or PYTHONPATH, and a PATH without the interpreter's folder:
the FMU's binary (``fmus/loader/fmu_loader.c``) loads the libpython recorded at build
time. A wrong recorded path must fail fmi2Instantiate with a message naming what is
missing, and the host must exit normally.
"""
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fmus.host import run_host, unpack_fmu, write_input_table
from fmus.loader import REAL_SUFFIX, RUNTIME_MEMBER
from host_runs import STEP, STOP, TIMES, TOLERANCE, _disagreement, _fmpy_run, _inputs, _real_outputs

pytestmark = pytest.mark.integration

#: a plain environment: no Python anywhere in it
PLAIN = {"PATH": "/usr/bin:/bin"}


@pytest.fixture(scope="module")
def unpacked(built_fmus, tmp_path_factory):
    folder = tmp_path_factory.mktemp("plain")
    return {name: unpack_fmu(path, folder / name) for name, path in built_fmus.items()}


def test_every_fmu_has_the_loader_and_the_recorded_python(built_fmus):
    for name, fmu in built_fmus.items():
        with zipfile.ZipFile(fmu) as z:
            names = z.namelist()
            runtime = z.read(RUNTIME_MEMBER).decode()
        identifier = Path([n for n in names if n.endswith(REAL_SUFFIX)][0]).name
        identifier = identifier.removesuffix(REAL_SUFFIX)
        assert f"binaries/linux64/{identifier}.so" in names, name
        keys = {line.split("=", 1)[0] for line in runtime.splitlines()
                if line and not line.startswith("#")}
        assert {"libpython", "home", "path", "version", "executable"} <= keys, name


def test_a_plain_environment_runs_every_fmu_and_exits_0(host, unpacked, tmp_path):
    for name, folder in unpacked.items():
        run = run_host(host, folder, stop=1.0, step=0.05, env=PLAIN, csv=tmp_path / f"{name}.csv")
        assert run.returncode == 0, f"{name}: {run.stderr}"
        assert run.values.shape[0] == 21, name
        assert np.all(np.isfinite(run.values)), name


@pytest.mark.parametrize("name", ["riser_plant", "actuator", "afftc"])
def test_plain_environment_results_equal_fmpy(host, unpacked, built_fmus, tmp_path, name):
    outputs = _real_outputs(built_fmus[name])
    table = write_input_table(tmp_path / "inputs.csv", TIMES, _inputs(name))
    run = run_host(host, unpacked[name], stop=STOP, step=STEP, input_table=table, env=PLAIN,
                   csv=tmp_path / f"{name}.csv")
    assert run.returncode == 0, run.stderr
    assert run.names == ["time"] + outputs
    (reference,) = _fmpy_run(built_fmus[name], _inputs(name), outputs, [{}])
    assert np.ptp(reference, axis=0).max() > 0
    assert _disagreement(run.values[:, 1:], reference) <= TOLERANCE


@pytest.mark.parametrize("name", ["riser_plant", "actuator", "afftc"])
def test_the_native_edition_in_an_empty_environment_equals_pythonfmu_in_fmpy(
        host, native_fmus, built_fmus, tmp_path, name):
    """``env -i fmi2_host ...``: the native edition needs nothing, not even PATH."""
    folder = unpack_fmu(native_fmus[name], tmp_path / name)
    outputs = _real_outputs(built_fmus[name])
    table = write_input_table(tmp_path / "inputs.csv", TIMES, _inputs(name))
    run = run_host(host, folder, stop=STOP, step=STEP, input_table=table, env={},
                   csv=tmp_path / f"{name}.csv")
    assert run.returncode == 0, run.stderr
    assert run.names == ["time"] + outputs
    (reference,) = _fmpy_run(built_fmus[name], _inputs(name), outputs, [{}])
    assert np.ptp(reference, axis=0).max() > 0
    assert _disagreement(run.values[:, 1:], reference) <= TOLERANCE


def _break_runtime(folder: Path, key: str, value: str) -> None:
    file = folder / RUNTIME_MEMBER
    lines = [f"{key}={value}" if line.startswith(f"{key}=") else line
             for line in file.read_text().splitlines()]
    file.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("key, what", [("libpython", "libpython"), ("home", "Python home"),
                                       ("path", "module folder")])
def test_a_missing_python_fails_instantiate_with_a_message(host, built_fmus, tmp_path, key,
                                                            what):
    folder = unpack_fmu(built_fmus["riser_plant"], tmp_path / "moved")
    missing = f"/nonexistent/{key}"
    _break_runtime(folder, key, missing)
    run = run_host(host, folder, stop=1.0, step=0.1, env=PLAIN, csv=tmp_path / "out.csv")
    assert run.returncode == 1, run.stderr  # an error, not a signal (a crash is negative)
    assert f"no {what} {missing}" in run.stderr or f", {what} {missing}" in run.stderr, \
        run.stderr
    assert "fmi2Instantiate returned NULL" in run.stderr
    assert str(folder / RUNTIME_MEMBER) in run.stderr  # says where the paths are recorded


def test_a_python_host_keeps_its_interpreter(built_fmus, tmp_path):
    """In fmpy the recorded Python is not used, so a wrong record does not matter."""
    folder = unpack_fmu(built_fmus["riser_plant"], tmp_path / "moved")
    _break_runtime(folder, "libpython", "/nonexistent/libpython3.so")
    _break_runtime(folder, "home", "/nonexistent")
    from fmpy import simulate_fmu

    result = simulate_fmu(str(folder), stop_time=1.0, output_interval=0.1,
                          fmi_call_logger=None, output=["tip_d"])
    assert np.isfinite(result["tip_d"]).all() and result["tip_d"][0] == pytest.approx(4.0)
    maps = Path("/proc/self/maps").read_text()
    assert "/nonexistent" not in maps
