"""The command line on the riser system with the project's FMUs (short runs)."""
import zipfile

import numpy as np
import pytest

from ssp.riser import builds
from ssp.cli import main
from ssp.cosim import Settings, Simulation
from ssp.cosim.observers import read_csv
from ssp.description.ssd import load_system
from ssp.description import Override

pytestmark = pytest.mark.integration

VARIANTS = ["afftc", "afftc_nonsmooth", "afftc_no_inverse", "pd", "none"]


@pytest.fixture(scope="module")
def riser(riser_folder):
    return riser_folder("riser")


def test_validate(capsys, riser):
    assert main(["validate", str(riser)]) == 0
    assert "valid: 3 components, 18 connections" in capsys.readouterr().out


@pytest.mark.parametrize("variant", VARIANTS)
def test_swap_each_variant(capsys, tmp_path, riser, built_fmus, variant):
    out = tmp_path / f"{variant}.csv"
    argv = ["run", str(riser), "--stop", "1.2", "--swap", f"controller={built_fmus[variant]}",
            "--out", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    names, data = read_csv(out)
    assert data.shape == (21, len(names) + 1)
    for column in ("plant.tip_d", "plant.energy", "plant.station_f[10]", "actuator.force_e",
                   "actuator.backlash_d", "controller.command_f", "actuator.command_f"):
        assert column in names
    # every controller output that is not connected is recorded as a monitor
    monitors = [n for n in names if n.startswith("controller.") and "command" not in n
                and not n.startswith("controller.tip")]
    assert monitors
    assert np.all(np.isfinite(data))


def test_parameters_from_ssv_and_command_line_reach_the_fmus(riser):
    system = load_system(riser)
    faults = builds.DEFAULT_SSD.parent / "faults_midrun.ssv"
    from ssp.description.ssd import read_ssv
    pset = read_ssv(faults)
    system = system.with_bindings({c.name: (pset,) for c in system.components})
    params = [Override("plant", "current_load", "0.25"), Override("controller", "P_e", "1e-4"),
              Override("plant", "n_segments", "16")]
    with Simulation(system, Settings(params=params)) as sim:
        sim.initialize()
        assert sim.read("actuator", "fault_start_d") == 60.0
        assert sim.read("actuator", "effectiveness_start_f") == 60.0
        assert sim.read("actuator", "effectiveness_e") == 0.5
        assert sim.read("plant", "current_load") == 0.25
        assert sim.read("plant", "n_segments") == 16
        assert sim.read("controller", "P_e") == 1e-4
        assert sim.read("controller", "P_d") == 20.0


def test_ssv_option_and_default_output(capsys, tmp_path, riser, monkeypatch):
    monkeypatch.chdir(tmp_path)
    faults = builds.DEFAULT_SSD.parent / "faults_midrun.ssv"
    assert main(["run", str(riser), "--stop", "0.6", "--ssv", str(faults)]) == 0
    assert (tmp_path / "results" / "SystemStructure-faults_midrun.csv").is_file()


def test_runs_are_byte_identical(tmp_path, riser):
    for algorithm in ("gauss-seidel", "jacobi"):
        a, b = tmp_path / f"a-{algorithm}.csv", tmp_path / f"b-{algorithm}.csv"
        for out in (a, b):
            assert main(["run", str(riser), "--stop", "3", "--algorithm", algorithm,
                         "--out", str(out)]) == 0
        assert a.read_bytes() == b.read_bytes()
    assert a.read_bytes() != (tmp_path / "a-gauss-seidel.csv").read_bytes()
    assert not list(tmp_path.glob("*.tmp"))


def test_compare_writes_table_and_plots(capsys, tmp_path, riser, built_fmus):
    out = tmp_path / "report"
    argv = ["compare", str(riser), "--stop", "2.4", "--out", str(out),
            "--swap", f"controller={built_fmus['none']}",
            "--swap", f"controller={built_fmus['afftc']}",
            "--swap", f"controller={built_fmus['afftc']}@P_d=1e-4,P_e=1e-4,P_f=1e-4"]
    assert main(argv) == 0, capsys.readouterr().err
    text = capsys.readouterr().out
    assert "| none |" in text and "| afftc |" in text and "afftc(P_d=1e-4" in text
    for name in ("metrics.md", "metrics.csv", "fig2_deflection.png", "fig3_command_force.png",
                 "none.csv", "afftc.csv"):
        assert (out / name).is_file(), name
    lines = (out / "metrics.csv").read_text().splitlines()
    assert lines[0].startswith("variant,max_tip_last20_d") and len(lines) == 4


def test_compare_needs_variants(capsys, riser):
    assert main(["compare", str(riser)]) == 2
    assert "--swap" in capsys.readouterr().err


def test_build_writes_fmus_and_archive(capsys, tmp_path):
    dest = tmp_path / "dist"
    assert main(["build", str(dest)]) == 0
    names = {p.name for p in dest.glob("*.fmu")}
    assert names == {"riser_plant.fmu", "actuator.fmu", "afftc.fmu", "afftc_nonsmooth.fmu",
                     "afftc_no_inverse.fmu", "pd.fmu", "none.fmu"}
    archive = dest / "riser.ssp"
    with zipfile.ZipFile(archive) as z:
        members = set(z.namelist())
    assert {"SystemStructure.ssd", "paper.ssv", "resources/riser_plant.fmu",
            "resources/afftc.fmu"} <= members
    out = tmp_path / "ssp.csv"
    assert main(["run", str(archive), "--stop", "0.6", "--out", str(out)]) == 0
    assert len(out.read_text().splitlines()) == 12  # header, t = 0 .. 0.6


def test_run_without_system_builds_what_is_missing(capsys, tmp_path, monkeypatch):
    # the README quick start, `riser-cosim run`, with the built-FMUs folder redirected
    folder = tmp_path / "built"
    folder.mkdir()
    monkeypatch.setattr(builds, "fmus_folder", lambda: folder)
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--stop", "0.6"]) == 0
    captured = capsys.readouterr()
    assert "building riser_plant.fmu (missing)" in captured.err
    assert "results: results/riser.csv" in captured.out
    assert "max abs tip" in captured.out
    assert main(["run", "--stop", "0.6"]) == 0
    assert "building" not in capsys.readouterr().err  # up to date now


@pytest.mark.parametrize("param, detail", [
    ("plant.rho=-1", "parameter 'rho' = -1.0: must be positive"),
    ("plant.n_segments=1", "parameter 'n_segments' = 1: must be an integer"),
])
def test_a_parameter_the_plant_rejects_reads_once(capsys, tmp_path, riser, param, detail):
    out = tmp_path / "r.csv"
    assert main(["run", str(riser), "--stop", "0.6", "--param", param,
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(
        f"riser-cosim: error: component 'plant' (riser_plant.fmu) rejected its parameters "
        f"in exitInitializationMode: {detail}")
    assert err[0].count("exitInitializationMode") == 1 and err[0].count(" at t = ") == 0
    assert not out.exists()
    assert main(["validate", str(riser), "--param", param]) == 2
    assert detail in capsys.readouterr().err


def test_a_stale_archive_is_pointed_out(capsys, tmp_path, built_fmus):
    import os

    archive = builds.write_archive(tmp_path / "riser.ssp", list(built_fmus.values()))
    assert main(["validate", str(archive)]) == 0
    captured = capsys.readouterr()
    assert "warning" not in captured.err
    assert captured.out.startswith(f"{archive}: valid")
    os.utime(archive, (1e9, 1e9))  # 2001: older than every source
    assert main(["validate", str(archive)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith(f"riser-cosim: warning: {archive} is older than the sources of "
                             f"riser_plant.fmu, actuator.fmu, afftc.fmu")
