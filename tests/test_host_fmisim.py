"""Our FMUs in fmi-sim (a Rust FMI simulator, ``cargo install fmi-sim@0.7.0``).

Skipped when ``fmi-sim`` is not on PATH: its build takes about 12 minutes on two cores
(README: "Using the FMUs in other tools"). It runs with a plain environment.
"""
import shutil
import subprocess

import numpy as np
import pytest

from host_runs import STEP, STOP, TIMES, TOLERANCE, _disagreement, _fmpy_run, _real_outputs

pytestmark = pytest.mark.integration

PLAIN = {"PATH": "/usr/bin:/bin"}


@pytest.fixture(scope="module")
def fmi_sim():
    exe = shutil.which("fmi-sim")
    if exe is None:
        pytest.skip("fmi-sim is not on PATH (cargo install fmi-sim@0.7.0, about 12 minutes; "
                    "needs libclang-dev and LIBCLANG_PATH)")
    return exe


def _run(exe, fmu, out, stop=STOP, step=STEP):
    return subprocess.run([exe, "--model", str(fmu), "-o", str(out), "co-simulation",
                           "-f", repr(stop), "--step", repr(step), "--output-interval",
                           repr(step)], capture_output=True, text=True, env=PLAIN, timeout=600)


@pytest.mark.parametrize("edition", ["built_fmus", "native_fmus"])
def test_fmi_sim_runs_every_fmi2_fmu_with_a_plain_environment(request, fmi_sim, tmp_path,
                                                             edition):
    for name, fmu in request.getfixturevalue(edition).items():
        run = _run(fmi_sim, fmu, tmp_path / f"{name}.csv", stop=1.0, step=0.05)
        assert run.returncode == 0, f"{name}: {run.stdout}{run.stderr}"
        values = np.loadtxt(tmp_path / f"{name}.csv", delimiter=",", skiprows=1, ndmin=2)
        assert values.shape[0] == 21 and np.isfinite(values).all(), name


@pytest.mark.parametrize("edition", ["built_fmus", "native_fmus"])
def test_fmi_sim_runs_the_plant_for_10_s_like_fmpy(request, fmi_sim, built_fmus, tmp_path,
                                                   edition):
    """The free plant (no input file: fmi-sim would interpolate inputs between rows); the
    reference is the pythonfmu edition in fmpy."""
    fmu = request.getfixturevalue(edition)["riser_plant"]
    outputs = _real_outputs(fmu)
    run = _run(fmi_sim, fmu, tmp_path / "plant.csv")
    assert run.returncode == 0, run.stdout + run.stderr
    with open(tmp_path / "plant.csv") as f:
        header = f.readline().strip().split(",")
    values = np.loadtxt(tmp_path / "plant.csv", delimiter=",", skiprows=1, ndmin=2)
    assert header == ["time"] + outputs
    np.testing.assert_allclose(values[:, 0], TIMES, rtol=0, atol=1e-9)
    (reference,) = _fmpy_run(built_fmus["riser_plant"], {}, outputs, [{}])
    assert np.ptp(reference, axis=0).max() > 0
    assert _disagreement(values[:, 1:], reference) <= TOLERANCE
