"""Controller names that work: new-controller and build-controller refuse, in one line
and with exit status 2, a name the FMU cannot carry (a keyword, a built-in, a module the
FMU imports, a name of the templates, too long), leave nothing behind when writing
fails, and refuse a script that exits on import or defines no slave class."""
import errno
from pathlib import Path

import pytest

from ssp.cli import main
from ssp.riser import newcontroller


def one_line(capsys, argv, start):
    status = main(argv)
    err = capsys.readouterr().err
    assert status == 2, err
    assert err.count("\n") == 1 and err.startswith(f"riser-cosim: error: {start}"), err
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize("name, needle", [
    ("compute", "uses for something else"), ("PARAMETERS", "uses for something else"),
    ("np", "uses for something else"), ("main", "uses for something else"),
    ("print", "uses for something else"), ("type", "uses for something else"),
    ("tqdm", "module the FMU imports"), ("fmpy", "module the FMU imports"),
    ("scipy", "module the FMU imports"), ("slavetable", "module the FMU imports"),
    ("ssp", "module the FMU imports"), ("json", "module the FMU imports"),
    ("match", "keyword"), ("a" * 65, "at most 64 characters"),
    ("a" * 250, "at most 64 characters")])
def test_a_name_the_fmu_cannot_carry_is_refused(capsys, tmp_path, name, needle):
    err = one_line(capsys, ["new-controller", name, "--dir", str(tmp_path / "x")],
                   "new-controller")
    assert needle in err
    assert not (tmp_path / "x").exists()


def test_a_long_name_is_refused_where_the_default_folder_would_be(capsys, tmp_path,
                                                                  monkeypatch):
    monkeypatch.chdir(tmp_path)
    one_line(capsys, ["new-controller", "a" * 250], "new-controller")
    assert list(tmp_path.iterdir()) == []


def test_the_longest_name_is_written(tmp_path):
    name = "c" * newcontroller.MAX_NAME
    files = newcontroller.write_controller(name, tmp_path / "x")
    assert files["test"].name == f"test_{name}.py" and files["script"].is_file()


def test_every_name_of_the_templates_is_reserved():
    names = newcontroller.template_names()
    assert {"compute", "PARAMETERS", "MONITORS", "INPUTS", "DIRECTIONS", "np",
            "keep_class_namespace", "Fmi2Slave", "main", "HERE"} <= names


@pytest.mark.parametrize("failing", ["compat", "test"])
def test_a_failed_write_leaves_nothing(capsys, tmp_path, monkeypatch, failing):
    folder = tmp_path / "deep" / "ctl"

    def fail(*args, **kwargs):
        raise OSError(errno.ENAMETOOLONG, "File name too long", str(folder / "x"))
    if failing == "compat":  # the compatibility module, after the script was written
        monkeypatch.setattr(newcontroller, "write_bytes", fail)
    else:  # the test file, after the script and the compatibility module
        original = newcontroller.write_text

        def write_text(path, *args, **kwargs):
            if Path(path).name.startswith("test_"):
                fail()
            return original(path, *args, **kwargs)
        monkeypatch.setattr(newcontroller, "write_text", write_text)
    err = one_line(capsys, ["new-controller", "ctl", "--dir", str(folder)], "new-controller")
    assert "File name too long" in err
    assert list(tmp_path.iterdir()) == []  # neither the files nor the folders made


def test_a_folder_name_too_long_leaves_nothing(capsys, tmp_path):
    err = one_line(capsys, ["new-controller", "ctl", "--dir", str(tmp_path / ("d" * 300))],
                   "new-controller")
    assert "File name too long" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("body, needle", [
    ("import sys\nsys.exit(0)\n", "exits when imported (sys.exit(0))"),
    ("raise SystemExit('bye')\n", "exits when imported (sys.exit('bye'))"),
    ("x = 1\n", "No child class of Fmi2Slave")])
def test_a_script_that_exits_or_has_no_slave_builds_no_fmu(capsys, tmp_path, body, needle):
    script = tmp_path / "ctl.py"
    script.write_text(body)
    err = one_line(capsys, ["build-controller", str(script)], "build-controller")
    assert needle in err and "ctl.py" in err
    assert [p.name for p in tmp_path.iterdir()] == ["ctl.py"]


@pytest.mark.parametrize("stem", ["numpy", "compute", "class"])
def test_a_script_named_as_a_module_or_a_template_name_is_refused(capsys, tmp_path, stem):
    script = tmp_path / f"{stem}.py"
    script.write_text("x = 1\n")
    err = one_line(capsys, ["build-controller", str(script)], "build-controller")
    assert "the script's name" in err
    assert [p.name for p in tmp_path.iterdir()] == [f"{stem}.py"]


@pytest.mark.integration
@pytest.mark.processes
def test_the_longest_name_builds_and_runs(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    name = "c" * newcontroller.MAX_NAME
    folder = tmp_path / "x"
    assert main(["new-controller", name, "--dir", str(folder)]) == 0
    assert main(["build-controller", str(folder / f"{name}.py")]) == 0
    status = main(["run", "--swap", f"controller={folder / f'{name}.fmu'}", "--stop", "1",
                   "--out", str(tmp_path / "r.csv")])
    assert status == 0, capsys.readouterr().err
