"""riser-cosim new-controller / build-controller: the skeleton builds, swaps in, runs."""
import importlib.util
import sys
from fnmatch import fnmatch
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from ssp.cli import main
from ssp.cosim.observers import read_csv
from ssp.riser.newcontroller import TEMPLATES, contract_table

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def skeleton(tmp_path_factory):
    """The files of a new controller 'mydamper', written and built once."""
    folder = tmp_path_factory.mktemp("new") / "mydamper"
    assert main(["new-controller", "mydamper", "--dir", str(folder)]) == 0
    assert main(["build-controller", str(folder / "mydamper.py")]) == 0
    return folder


def test_writes_the_script_its_test_and_readme(skeleton):
    names = sorted(p.name for p in skeleton.iterdir())
    assert names == ["README.md", "mydamper.fmu", "mydamper.py", "pythonfmu_compat.py",
                     "test_mydamper.py"]
    script = (skeleton / "mydamper.py").read_text()
    assert "def compute(t, h, tip, tip_vel, tip_slope, tip_slope_rate, params, state):" in script
    assert "class mydamper(Fmi2Slave)" in script
    # a plain pythonfmu script: nothing of the project is imported
    imports = [line for line in script.splitlines() if line.startswith(("import ", "from "))]
    assert all(line.split()[1] in ("numpy", "pythonfmu", "pythonfmu.enums", "xml.etree.ElementTree",
                                   "pythonfmu_compat") for line in imports), imports
    readme = (skeleton / "README.md").read_text()
    assert contract_table() in readme
    assert "riser-cosim build-controller" in readme and "--swap controller=" in readme


@pytest.mark.parametrize("name, needle", [
    ("2fast", "a letter followed by"), ("my-ctl", "a letter followed by"),
    ("numpy", "the name of a Python module"), ("class", "keyword"), ("json", "module"),
])
def test_bad_names_are_one_line(capsys, tmp_path, name, needle):
    assert main(["new-controller", name, "--dir", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("riser-cosim: error: new-controller") and err.count("\n") == 1
    assert needle in err and not (tmp_path / "x").exists()


def test_never_overwrites(capsys, tmp_path):
    folder = tmp_path / "c"
    assert main(["new-controller", "ctl", "--dir", str(folder)]) == 0
    (folder / "ctl.py").write_text("# mine\n")
    capsys.readouterr()
    assert main(["new-controller", "ctl", "--dir", str(folder)]) == 2
    assert "ctl.py exists" in capsys.readouterr().err
    assert (folder / "ctl.py").read_text() == "# mine\n"


@pytest.mark.integration
def test_the_interface_is_the_shipped_controllers(skeleton, built_fmus):
    ours = read_model_description(str(skeleton / "mydamper.fmu"))
    shipped = read_model_description(str(built_fmus["afftc"]))

    def io(md, causality):
        return [(v.name, v.unit) for v in md.modelVariables if v.causality == causality]

    assert io(ours, "input") == io(shipped, "input")
    assert len(io(ours, "input")) == 12
    assert io(ours, "output") == io(shipped, "output")[:3]  # command_j; monitors optional
    assert [n for n, _ in io(ours, "output")] == ["command_d", "command_e", "command_f"]
    assert {u for _, u in io(ours, "output")} == {"N"}
    assert ours.coSimulation.modelIdentifier == "mydamper"
    assert validate_fmu(str(skeleton / "mydamper.fmu")) == []


@pytest.mark.integration
def test_validate_accepts_it_and_it_damps(capsys, skeleton, tmp_path):
    fmu = skeleton / "mydamper.fmu"
    assert main(["validate", "--swap", f"controller={fmu}"]) == 0
    captured = capsys.readouterr()
    assert "valid: 3 components, 18 connections" in captured.out
    # the AFFTC gains of paper.ssv: skipped with one warning line
    assert captured.err.count("warning") == 1 and "has no parameter k_d" in captured.err
    tips = {}
    for variant, swap in (("none", "none.fmu"), ("mydamper", str(fmu))):
        out = tmp_path / f"{variant}.csv"
        assert main(["run", "--swap", f"controller={swap}", "--stop", "30", "--out",
                     str(out)]) == 0
        names, data = read_csv(out)
        tips[variant] = np.abs(data[:, 1 + names.index("plant.tip_d")])
        command = data[:, 1 + names.index("controller.command_d")]
        assert np.isfinite(command).all()
    # the damper as shipped: the tip offset over the last 10 s well below the free swing
    assert tips["mydamper"][-167:].max() < 0.6 * tips["none"][-167:].max()


@pytest.mark.integration
def test_its_own_test_passes(skeleton, tmp_path):
    """The generated test_mydamper.py, run as pytest would run it."""
    spec = importlib.util.spec_from_file_location("test_mydamper",
                                                  skeleton / "test_mydamper.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    try:
        module.test_compute_gives_a_command_per_direction()
        module.test_builds_validates_and_runs_in_the_riser_system(tmp_path)
    finally:
        sys.path.remove(str(skeleton))


@pytest.mark.integration
def test_a_filled_in_controller_with_a_monitor(capsys, tmp_path):
    folder = tmp_path / "pdm"
    assert main(["new-controller", "pdm", "--dir", str(folder)]) == 0
    script = folder / "pdm.py"
    text = script.read_text()
    text = text.replace('MONITORS = {}', 'MONITORS = {"s": "m/s"}')
    text = text.replace("    return command, {}",
                        "    state['steps'] = state.get('steps', 0) + 1\n"
                        "    s = tip_vel + 4.9e-4 * 1000 * tip_slope\n"
                        "    return command - 4e6 * tip, {'s': s}")
    script.write_text(text)
    assert main(["build-controller", str(script), "--out", str(tmp_path / "pdm.fmu")]) == 0
    out = tmp_path / "pdm.csv"
    assert main(["run", "--swap", f"controller={tmp_path / 'pdm.fmu'}", "--stop", "3",
                 "--param", "controller.damping_d=2e7", "--out", str(out)]) == 0
    names, data = read_csv(out)
    col = {n: data[:, 1 + i] for i, n in enumerate(names)}
    assert {"controller.s_d", "controller.s_e", "controller.s_f"} <= set(col)
    # the command after row k is computed from the tip signals at row k
    k = 10
    expected = -2e7 * col["plant.tip_vel_d"][k] - 4e6 * col["plant.tip_d"][k]
    assert col["controller.command_d"][k + 1] == pytest.approx(expected, rel=1e-12)
    assert col["controller.s_f"][k + 1] == pytest.approx(
        col["plant.tip_vel_f"][k] + 0.49 * col["plant.tip_slope_f"][k], rel=1e-12)


@pytest.mark.integration
def test_an_error_in_compute_is_one_line_naming_the_component(capsys, tmp_path):
    folder = tmp_path / "bad"
    assert main(["new-controller", "badctl", "--dir", str(folder)]) == 0
    script = folder / "badctl.py"
    script.write_text(script.read_text().replace(
        "    command = -damping * tip_vel\n",
        "    command = -damping * tip_vel\n    if t > 0.5:\n        raise ValueError('no law')\n"))
    assert main(["build-controller", str(script)]) == 0
    capsys.readouterr()
    status = main(["run", "--swap", f"controller={folder / 'badctl.fmu'}", "--stop", "2",
                   "--out", str(tmp_path / "bad.csv")])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 1
    assert err[-1].startswith("riser-cosim: error: ") and "controller" in err[-1]
    assert "no law" in err[-1], err


def test_build_controller_errors(capsys, tmp_path):
    assert main(["build-controller", str(tmp_path / "missing.py")]) == 2
    assert "no such Python script" in capsys.readouterr().err
    broken = tmp_path / "broken.py"
    broken.write_text("import nothing_of_that_name\n")
    assert main(["build-controller", str(broken)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "broken.py" in err and "nothing_of_that_name" in err
    assert not (tmp_path / "broken.fmu").exists()


def test_the_contract_table_is_in_the_controller_readme():
    assert contract_table() in (ROOT / "controller" / "README.md").read_text()


def test_the_file_templates_are_package_data_and_filled_in(skeleton):
    tomllib = pytest.importorskip("tomllib")
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    globs = config["tool"]["setuptools"]["package-data"]["ssp.riser"]
    names = [p.relative_to(TEMPLATES.parent).as_posix() for p in TEMPLATES.iterdir()]
    assert {"templates/controller.py.tmpl", "templates/test_controller.py.tmpl",
            "templates/controller_README.md.tmpl"} <= set(names)
    assert all(any(fnmatch(name, glob) for glob in globs) for name in names), globs
    for name in ("mydamper.py", "test_mydamper.py", "README.md"):
        assert "${" not in (skeleton / name).read_text(), name
