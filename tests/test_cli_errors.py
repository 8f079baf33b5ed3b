"""Every bad input: one line on stderr naming it, a non-zero exit, no traceback, no file."""
import zipfile

import pytest

from ssp.cli import main
from ssp.testing import build_test_fmus, loop_ssd_text, write_loop_ssd


@pytest.fixture(scope="module")
def test_fmus(tmp_path_factory):
    return build_test_fmus(tmp_path_factory.mktemp("test_fmus"))


@pytest.fixture
def loop(tmp_path, test_fmus, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return write_loop_ssd(tmp_path / "sys", test_fmus)


def fails(capsys, argv, *needles, code=2, out=None):
    status = main(argv)
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert status == code, captured.err
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("riser-cosim: error: ")
    assert "Traceback" not in captured.err
    for needle in needles:
        assert needle in lines[0], lines[0]
    if out is not None:
        assert not out.exists()
        assert not list(out.parent.glob("*.tmp")) if out.parent.exists() else True
    return lines[0]


def test_malformed_xml(capsys, loop):
    loop.write_text(loop.read_text().replace("</ssd:Elements>", "</ssd:Elem>"))
    out = loop.parent / "r.csv"
    fails(capsys, ["run", str(loop), "--out", str(out)], "loop.ssd", "malformed XML", out=out)


def test_schema_invalid(capsys, loop):
    loop.write_text(loop.read_text().replace('kind="input"', 'kind="sideways"', 1))
    out = loop.parent / "r.csv"
    fails(capsys, ["run", str(loop), "--out", str(out)], "loop.ssd", "SSP schema", "sideways",
          out=out)


def test_entity_declaration(capsys, loop):
    text = loop.read_text().replace('?>', '?>\n<!DOCTYPE x [<!ENTITY e "boom">]>', 1)
    loop.write_text(text)
    fails(capsys, ["validate", str(loop)], "loop.ssd", "DOCTYPE")


def test_missing_fmu(capsys, loop):
    (loop.parent / "resources" / "gain.fmu").unlink()
    out = loop.parent / "r.csv"
    fails(capsys, ["run", str(loop), "--no-build", "--out", str(out)],
          "component 'gain'", "FMU not found", "gain.fmu", out=out)


def test_unknown_connector(capsys, loop):
    loop.write_text(loop.read_text().replace('startConnector="y" endElement="gain"',
                                             'startConnector="speed" endElement="gain"'))
    fails(capsys, ["validate", str(loop)], "component 'integrator'", "'speed'")


def test_unknown_component_in_connection(capsys, loop):
    loop.write_text(loop.read_text().replace('endElement="gain"', 'endElement="gian"'))
    fails(capsys, ["validate", str(loop)], "unknown component 'gian'")


@pytest.mark.parametrize("param, needles", [
    ("gain.kk=1", ["gain.kk", "no variable 'kk'"]),
    ("gian.k=1", ["unknown component 'gian'"]),
    ("gain.k=fast", ["gain.k=fast", "'fast' is not a number"]),
    ("gain.k", ["expected component.name=value"]),
])
def test_bad_param(capsys, loop, param, needles):
    out = loop.parent / "r.csv"
    fails(capsys, ["run", str(loop), "--param", param, "--out", str(out)], *needles, out=out)


@pytest.mark.parametrize("extra, needle", [
    (["--step", "0"], "step 0.0 must be > 0"),
    (["--step", "-0.1"], "must be > 0"),
    (["--step", "abc"], "step 'abc' is not a number"),
    (["--stop", "0"], "stop 0.0 must be > start 0.0"),
    (["--start", "3", "--stop", "1"], "must be > start"),
    (["--algorithm", "euler"], "invalid choice: 'euler'"),
])
def test_bad_times(capsys, loop, extra, needle):
    out = loop.parent / "r.csv"
    fails(capsys, ["run", str(loop), "--out", str(out), *extra], needle, out=out)


def test_archive_escaping_the_folder(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    archive = tmp_path / "evil.ssp"
    with zipfile.ZipFile(archive, "w") as z:
        z.writestr("SystemStructure.ssd", loop_ssd_text())
        z.writestr("../../outside.fmu", b"x")
    fails(capsys, ["run", str(archive)], "evil.ssp", "'../../outside.fmu'", "escapes")
    assert not (tmp_path.parent.parent / "outside.fmu").exists()
    assert not (tmp_path / "results").exists()


def test_missing_system(capsys, tmp_path):
    fails(capsys, ["run", str(tmp_path / "none.ssd")], "none.ssd", "not found")


def test_swap_errors(capsys, loop, test_fmus):
    fails(capsys, ["run", str(loop), "--swap", f"mixer={test_fmus['gain']}"],
          "unknown component 'mixer'")
    fails(capsys, ["run", str(loop), "--swap", "gain=elsewhere/gain2.fmu"], "FMU not found")
    # a variant without the output 'y' that the system connects: stop before simulating
    out = loop.parent / "r.csv"
    fails(capsys, ["run", str(loop), "--swap", f"gain={test_fmus['gain_renamed']}",
                   "--out", str(out)], "lacks the output 'y'", out=out)


def test_bad_ssv(capsys, loop, tmp_path):
    fails(capsys, ["run", str(loop), "--ssv", str(tmp_path / "no.ssv")], "no.ssv", "not found")


def test_failure_mid_run_writes_good_rows(capsys, loop, test_fmus):
    out = loop.parent / "r.csv"
    line = fails(capsys, ["run", str(loop), "--swap", f"integrator={test_fmus['failing']}",
                          "--out", str(out)],
                 "component 'integrator'", "failing.fmu", "t = 1 s", "deliberate failure",
                 code=1)
    assert str(out) in line
    rows = out.read_text().splitlines()
    assert rows[0] == "time,integrator.u,integrator.y,gain.u,gain.y"
    assert len(rows) == 12 and rows[-1].startswith("1.0,")  # t = 0 .. 1, the good steps


def test_help_for_every_subcommand(capsys):
    for command in ("build", "run", "compare", "validate"):
        assert main([command, "--help"]) == 0
        assert f"usage: riser-cosim {command}" in capsys.readouterr().out
    assert main(["--help"]) == 0
    assert "host-env" in capsys.readouterr().out


def test_unknown_command(capsys):
    fails(capsys, ["simulate"], "invalid choice: 'simulate'")


def test_host_env_without_helper(capsys, monkeypatch):
    import sys

    import fmus
    monkeypatch.setitem(sys.modules, "fmus.hostenv", None)  # as if the module were absent
    monkeypatch.delattr(fmus, "hostenv", raising=False)
    fails(capsys, ["host-env"], "host-env", "fmus.hostenv")


def test_host_env_hands_its_arguments_over(monkeypatch):
    import sys
    import types

    import fmus
    seen = []
    fake = types.SimpleNamespace(main=lambda argv: seen.append(argv) or 0)
    monkeypatch.setitem(sys.modules, "fmus.hostenv", fake)
    monkeypatch.setattr(fmus, "hostenv", fake, raising=False)
    assert main(["host-env", "--json"]) == 0
    assert seen == [["--json"]]
