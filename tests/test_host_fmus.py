"""Our FMUs outside Python: the C host against fmpy, several instances, requirements.

Every run feeds the same sampled inputs before each step, at the same communication
points t_k = k h, to the C host (``fmus/host/fmi2_host.c``) and to fmpy's FMU2Slave.
"""
import ast
import importlib.metadata
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from packaging.requirements import Requirement

from fmus.host import run_host, unpack_fmu, write_input_table
from host_runs import (STEP, STOP, TIMES, TOLERANCE, _disagreement, _fmpy_run, _inputs,
                       _real_outputs)

pytestmark = pytest.mark.integration

@pytest.fixture(scope="module")
def unpacked(built_fmus, tmp_path_factory):
    folder = tmp_path_factory.mktemp("unpacked")
    return {name: unpack_fmu(path, folder / name) for name, path in built_fmus.items()}


def _host_run(host, folder, name, tmp_path, instances=1, parameters=()):
    tmp_path.mkdir(parents=True, exist_ok=True)
    table = write_input_table(tmp_path / f"{name}_inputs.csv", TIMES, _inputs(name))
    return run_host(host, folder, stop=STOP, step=STEP, instances=instances,
                    parameters=parameters, input_table=table, csv=tmp_path / f"{name}.csv")


@pytest.mark.parametrize("name", ["riser_plant", "actuator", "afftc"])
def test_c_host_runs_the_fmu_for_10_s_like_fmpy(host, unpacked, built_fmus, tmp_path, name):
    outputs = _real_outputs(built_fmus[name])
    run = _host_run(host, unpacked[name], name, tmp_path)
    assert run.returncode == 0, run.stderr
    assert run.names == ["time"] + outputs
    np.testing.assert_array_equal(run.column("time"), TIMES)
    (reference,) = _fmpy_run(built_fmus[name], _inputs(name), outputs, [{}])
    assert np.all(np.isfinite(reference))
    assert np.ptp(reference, axis=0).max() > 0  # the outputs moved
    assert _disagreement(run.values[:, 1:], reference) <= TOLERANCE


# Two plants that must not see each other: different offsets, one undisturbed.
PLANT_A = {"initial_tip_offset": 4.0}
PLANT_B = {"initial_tip_offset": 2.0, "vessel_disturbance": 0.0, "n_segments": 16}


def _host_parameters(instance: int | None, values: dict) -> list[str]:
    prefix = "" if instance is None else f"{instance}:"
    return [f"{prefix}{k}={v!r}" for k, v in values.items()]


def test_two_plant_instances_in_the_c_host_are_independent(host, unpacked, tmp_path):
    folder = unpacked["riser_plant"]
    pair = _host_run(host, folder, "riser_plant", tmp_path / "pair", instances=2,
                     parameters=_host_parameters(1, PLANT_A) + _host_parameters(2, PLANT_B))
    assert pair.returncode == 0, pair.stderr
    singles = []
    for parameters in (PLANT_A, PLANT_B):
        single = _host_run(host, folder, "riser_plant", tmp_path / f"single{len(singles)}",
                           parameters=_host_parameters(None, parameters))
        assert single.returncode == 0, single.stderr
        singles.append(single.values[:, 1:])
    width = singles[0].shape[1]
    first, second = pair.values[:, 1:1 + width], pair.values[:, 1 + width:]
    assert _disagreement(first, singles[0]) <= TOLERANCE
    assert _disagreement(second, singles[1]) <= TOLERANCE
    assert np.max(np.abs(first - second)) > 0.5  # the instances really differ


def test_two_plant_instances_in_fmpy_are_independent(built_fmus):
    fmu = built_fmus["riser_plant"]
    outputs = _real_outputs(fmu)
    inputs = _inputs("riser_plant")
    first, second = _fmpy_run(fmu, inputs, outputs, [PLANT_A, PLANT_B])
    (alone_a,) = _fmpy_run(fmu, inputs, outputs, [PLANT_A])
    (alone_b,) = _fmpy_run(fmu, inputs, outputs, [PLANT_B])
    assert _disagreement(first, alone_a) <= TOLERANCE
    assert _disagreement(second, alone_b) <= TOLERANCE
    assert np.max(np.abs(first - second)) > 0.5


# -- the Python libraries inside the FMUs ----------------------------------------------

def _packed_sources(fmu: Path) -> dict[str, str]:
    with zipfile.ZipFile(fmu) as z:
        return {n: z.read(n).decode() for n in z.namelist()
                if n.startswith("resources/") and n.endswith(".py")}


def _requirements(fmu: Path) -> list[Requirement]:
    with zipfile.ZipFile(fmu) as z:
        assert "resources/requirements.txt" in z.namelist(), "no resources/requirements.txt"
        text = z.read("resources/requirements.txt").decode()
    return [Requirement(line) for line in text.splitlines()
            if line.strip() and not line.lstrip().startswith("#")]


def _imported_top_level(source: str) -> set[str]:
    """Top-level modules imported, except fallbacks in ``except ImportError:`` blocks."""
    tree = ast.parse(source)
    fallback = set()
    for handler in ast.walk(tree):
        if isinstance(handler, ast.ExceptHandler) and handler.type is not None:
            caught = {n.id for n in ast.walk(handler.type) if isinstance(n, ast.Name)}
            if caught & {"ImportError", "ModuleNotFoundError"}:
                fallback |= {id(n) for stmt in handler.body for n in ast.walk(stmt)}
    names = set()
    for node in ast.walk(tree):
        if id(node) in fallback:
            continue
        if isinstance(node, ast.Import):
            names |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def test_every_fmu_declares_the_libraries_its_code_imports(built_fmus):
    for name, fmu in built_fmus.items():
        sources = _packed_sources(fmu)
        packed = {Path(p).parts[1].removesuffix(".py") for p in sources}  # resources/<top>
        imported = set().union(*(_imported_top_level(s) for s in sources.values()))
        third_party = imported - packed - set(sys.stdlib_module_names) - {"__future__"}
        declared = {r.name.lower() for r in _requirements(fmu)}
        assert third_party <= declared, \
            f"{name}: imports {sorted(third_party - declared)} undeclared"
        assert {"numpy", "scipy"} & third_party, f"{name}: expected numpy or scipy imports"
        for requirement in _requirements(fmu):  # and this environment satisfies them
            installed = importlib.metadata.version(requirement.name)
            assert requirement.specifier.contains(installed, prereleases=True), (name, installed)


def test_pythonfmu_deploy_reads_and_installs_the_requirements(built_fmus):
    fmu = built_fmus["riser_plant"]
    proc = subprocess.run([sys.executable, "-m", "pythonfmu", "deploy", "-f", str(fmu)],
                          capture_output=True, text=True, timeout=600,
                          env={**os.environ, "PIP_DISABLE_PIP_VERSION_CHECK": "1"})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for requirement in _requirements(fmu):
        assert f"Requirement already satisfied: {requirement}" in proc.stdout, proc.stdout
