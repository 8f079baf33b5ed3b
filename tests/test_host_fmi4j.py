"""Our FMUs in FMI4j (the JVM importer, info.laht.fmi4j:fmi-import from Maven Central).

``fmus/host/java`` is a small Java program; Maven builds it once per session (its
repository, with FMI4j, is cached in ~/.m2). The JVM runs with a plain environment:
the FMUs' loader finds Python (the native editions need none). Results, of either
edition, are compared with the pythonfmu edition in fmpy on the same schedule.
"""
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from fmus.host import write_input_table
from host_runs import STEP, STOP, TIMES, TOLERANCE, _disagreement, _fmpy_run, _inputs, _real_outputs

pytestmark = pytest.mark.integration

JAVA_PROJECT = Path(__file__).resolve().parent.parent / "fmus" / "host" / "java"
PLAIN = {"PATH": "/usr/bin:/bin"}


@pytest.fixture(scope="session")
def fmi4j_host(tmp_path_factory):
    """The command that runs riser.Fmi4jHost, built with Maven in a scratch copy."""
    for tool in ("java", "mvn"):
        if shutil.which(tool) is None:
            pytest.skip(f"{tool} is not on PATH: FMI4j needs Java 17 and Maven")
    project = tmp_path_factory.mktemp("fmi4j") / "java"
    shutil.copytree(JAVA_PROJECT, project, ignore=shutil.ignore_patterns("target"))
    build = subprocess.run(["mvn", "-q", "-B", "compile"], cwd=project, capture_output=True,
                           text=True, timeout=900)
    assert build.returncode == 0, build.stdout + build.stderr
    classpath = (project / "target" / "classpath.txt").read_text().strip()
    java = shutil.which("java")
    return [java, "-cp", f"{project / 'target' / 'classes'}{os.pathsep}{classpath}",
            "riser.Fmi4jHost"]


def _vr(fmu):
    from fmpy import read_model_description

    return {v.name: v.valueReference for v in read_model_description(fmu).modelVariables}


@pytest.mark.parametrize("edition", ["built_fmus", "native_fmus"])
@pytest.mark.parametrize("name", ["riser_plant", "actuator", "afftc"])
def test_fmi4j_runs_the_fmu_for_10_s_like_fmpy(request, fmi4j_host, built_fmus, tmp_path,
                                               name, edition):
    fmu = request.getfixturevalue(edition)[name]
    vr = _vr(fmu)
    outputs = _real_outputs(fmu)
    inputs = _inputs(name)
    table = write_input_table(tmp_path / "inputs.csv", TIMES, {str(vr[n]): v
                                                               for n, v in inputs.items()})
    out = tmp_path / "fmi4j.csv"
    run = subprocess.run([*fmi4j_host, str(fmu), repr(STOP), repr(STEP),
                          ",".join(str(vr[n]) for n in outputs), str(out), str(table)],
                         capture_output=True, text=True, env=PLAIN, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    values = np.loadtxt(out, delimiter=",", skiprows=1, ndmin=2)
    np.testing.assert_allclose(values[:, 0], TIMES, rtol=0, atol=1e-12)
    (reference,) = _fmpy_run(built_fmus[name], inputs, outputs, [{}])
    assert np.ptp(reference, axis=0).max() > 0
    assert _disagreement(values[:, 1:], reference) <= TOLERANCE
