"""Bad input that must not hurt: each limit a one-line error with exit status 2; the
DOCTYPE/ENTITY ban in every encoding; --out checked before the run; CSV headers that
stay parseable; --traceback for developers."""
import json
import zipfile

import pytest

from ssp.cli import main
from ssp.cosim import read_csv, write_csv
from ssp.description import ssd
from systems import write_loop_ssd

BOMB = ('<?xml version="1.0" encoding="{enc}"?>\n<!DOCTYPE lolz [<!ENTITY lol "lol">'
        '<!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">]>\n'
        '<a>&lol2;</a>')


@pytest.fixture
def loop(tmp_path, test_fmus, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return write_loop_ssd(tmp_path / "sys", test_fmus)


def fails(capsys, argv, *needles, code=2):
    status = main(argv)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert status == code, err
    assert len(lines) == 1 and lines[0].startswith("riser-cosim: error: "), err
    assert "Traceback" not in err and "unexpected" not in err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize("enc, codec", [("UTF-8", "utf-8"), ("UTF-16", "utf-16-le"),
                                        ("UTF-16", "utf-16-be"), ("UTF-16", "utf-16"),
                                        ("ISO-8859-1", "latin-1"), ("windows-1252", "cp1252")])
def test_doctype_refused_in_every_encoding(capsys, loop, enc, codec):
    loop.write_bytes(BOMB.format(enc=enc).encode(codec))
    fails(capsys, ["validate", str(loop)], "loop.ssd", "DOCTYPE declarations are not allowed")


def test_entity_amplification_never_expands(tmp_path):
    path = tmp_path / "bomb.ssv"
    path.write_bytes(BOMB.format(enc="UTF-16").encode("utf-16-le"))
    with pytest.raises(ssd.UserError, match="entity expansion is refused"):
        ssd.read_ssv(path)


def test_xml_nesting_depth(capsys, loop):
    deep = "<a>" * (ssd.MAX_XML_DEPTH + 1) + "</a>" * (ssd.MAX_XML_DEPTH + 1)
    loop.write_text(f'<?xml version="1.0"?>{deep}')
    fails(capsys, ["validate", str(loop)], "loop.ssd", f"deeper than {ssd.MAX_XML_DEPTH}")
    loop.write_text(f'<?xml version="1.0"?>{"<a>" * 100000}{"</a>" * 100000}')
    fails(capsys, ["validate", str(loop)], "loop.ssd", "nest deeper")


def test_archive_size_checked_before_extracting(capsys, loop, tmp_path, monkeypatch,
                                                test_fmus):
    import tempfile

    private = tmp_path / "private_tmp"
    private.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(private))
    archive = tmp_path / "big.ssp"
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", loop.read_text())
        z.writestr("resources/filler.bin", b"\0" * 100_000)  # 100 kB, deflated to ~100 B
    monkeypatch.setattr(ssd, "MAX_ARCHIVE_BYTES", 50_000)
    fails(capsys, ["validate", str(archive)], "big.ssp", "would unpack to", "limit of 50000")
    assert list(private.iterdir()) == []  # nothing extracted
    # an FMU is checked the same way before it is unzipped
    monkeypatch.setattr(ssd, "MAX_ARCHIVE_BYTES", 1000)
    fails(capsys, ["run", str(loop), "--out", str(tmp_path / "r.csv")],
          "component 'integrator'", "would unpack to")
    assert list(private.iterdir()) == []


@pytest.mark.parametrize("argv, needle", [
    (["--stop", "1e12"], "more than 10000000 communication steps"),
    (["--stop", "1e308", "--step", "1e-300"], "more than 10000000 communication steps"),
])
def test_number_of_steps(capsys, loop, argv, needle):
    fails(capsys, ["run", str(loop), *argv], needle)


@pytest.mark.parametrize("value", ["4294967316", "-2147483649", "2147483648", "1e10"])
def test_integer_parameters_in_32_bits(capsys, loop, value):
    fails(capsys, ["run", str(loop), "--param", f"gain.n={value}"], "gain.n",
          "outside the 32-bit Integer range")


def test_integer_parameter_at_the_edge_passes(capsys, loop, tmp_path):
    assert main(["run", str(loop), "--param", "gain.n=2147483647",
                 "--out", str(tmp_path / "r.csv")]) == 0


@pytest.mark.parametrize("text, needle", [
    ("[" * 100 + "]" * 100, "deeper than 32 levels"),
    ("X" * 5 + "[" * 35, "deeper than 32 levels"),  # only brackets count
    ("X" * 40, "not valid JSON: Expecting value at line 1 column 1"),
    ('{"events": [{"time": 1e400, "model": "gain", "variable": "k", "value": 1}]}',
     "too large for a double"),
    ('{"events": [{"time": 1, "model": "gain", "variable": "k", "value": 1' + "0" * 400
     + "}]}", "too large for a double"),
    ('{"events": [{"time": 1, "model": "gain", "variable": "k", "value": 1' + "0" * 5000
     + "}]}", "scenario"),
])
def test_json_limits(capsys, loop, tmp_path, text, needle):
    scenario = tmp_path / "s.json"
    scenario.write_text(text)
    fails(capsys, ["run", str(loop), "--scenario", str(scenario)], needle)


def test_out_never_overwrites_an_input(capsys, loop, tmp_path):
    ssv = tmp_path / "p.ssv"
    scenario = tmp_path / "s.json"
    scenario.write_text(json.dumps({"events": []}))
    before = {p: p.read_bytes() for p in (loop, scenario)}
    fails(capsys, ["run", str(loop), "--out", str(loop)], "one of the run's own inputs")
    fails(capsys, ["run", str(loop), "--scenario", str(scenario), "--out", str(scenario)],
          "one of the run's own inputs")
    fmu = loop.parent / "resources" / "gain.fmu"
    fails(capsys, ["run", str(loop), "--out", str(fmu)], "one of the run's own inputs")
    assert all(p.read_bytes() == data for p, data in before.items())
    assert not ssv.exists()


def test_out_checked_before_the_run(capsys, loop, tmp_path, monkeypatch):
    from ssp.cosim import master

    ran = []
    monkeypatch.setattr(master.Simulation, "run", lambda *a, **k: ran.append(1))
    blocker = tmp_path / "plain"
    blocker.write_text("x")
    fails(capsys, ["run", str(loop), "--out", str(blocker / "sub" / "r.csv")],
          "is a file, not a folder")
    fails(capsys, ["run", str(loop), "--out", "/proc/riser/r.csv"], "cannot write")
    fails(capsys, ["compare", str(loop), "--out", str(blocker), "--swap",
                   f"gain={loop.parent / 'resources' / 'gain.fmu'}"], "not a folder")
    assert ran == []


def test_csv_headers_stay_parseable(tmp_path):
    import numpy as np

    names = ['a,b.c', 'q"uote.x', 'new\nline.y', "plain.z"]
    path = write_csv(tmp_path / "r.csv", names, np.array([0.0, 1.0]), np.ones((2, 4)))
    read_names, data = read_csv(path)
    assert read_names == names and data.shape == (2, 5)
    assert path.read_text().startswith('time,"a,b.c","q""uote.x","new\nline.y",plain.z\n')


def test_traceback_for_developers(capsys, loop, monkeypatch):
    from ssp import cli

    def broken(args):
        raise ZeroDivisionError("on purpose")
    monkeypatch.setitem(cli.COMMANDS, "validate", broken)
    assert main(["validate", str(loop)]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and "unexpected ZeroDivisionError: on purpose" in err
    assert main(["--traceback", "validate", str(loop)]) == 1
    assert "Traceback (most recent call last)" in capsys.readouterr().err
    monkeypatch.setenv("RISER_COSIM_TRACEBACK", "1")
    assert main(["validate", str(loop)]) == 1
    assert "Traceback (most recent call last)" in capsys.readouterr().err
