"""The one input reader: regular files only, a size limit checked before reading, decoding
errors that name the file, NUL bytes and bad percent-escapes in URIs refused."""
import json
import os
import threading

import pytest

from ssp import inputs
from ssp.cli import main
from ssp.cosim.observers import read_csv
from ssp.errors import UserError
from ssp.inputs import check_regular, check_uri, read_bytes, read_text
from systems import loop_ssd_text, one_error, write_loop_ssd


@pytest.fixture
def loop(tmp_path, test_fmus, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return write_loop_ssd(tmp_path / "sys", test_fmus)



# -- what a file must be -----------------------------------------------------------------

def test_a_device_behind_a_link_is_refused_before_any_byte_is_read(tmp_path, monkeypatch):
    link = tmp_path / "z.ssd"
    link.symlink_to("/dev/zero")
    monkeypatch.setattr(inputs.os, "read", lambda *a: pytest.fail("a byte was read"))
    with pytest.raises(UserError) as info:
        read_bytes(link, "system description")
    assert str(info.value) == (f"{link}: system description is a character device, not a "
                               f"regular file")


def test_validate_of_a_link_to_dev_zero_is_one_line_not_a_memory_error(capsys, tmp_path):
    link = tmp_path / "z.ssd"
    link.symlink_to("/dev/zero")
    status, line = one_error(capsys, ["validate", str(link)])
    assert status == 2 and line.endswith(f"{link}: system description is a character "
                                         f"device, not a regular file")


def test_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path):
    fifo = tmp_path / "s.json"
    os.mkfifo(fifo)
    done = []
    reader = threading.Thread(target=lambda: done.append(_error(read_text, fifo, "scenario")),
                              daemon=True)
    reader.start()
    reader.join(timeout=10)
    assert not reader.is_alive(), "the reader waits on the FIFO"
    assert done == [f"{fifo}: scenario is a FIFO, not a regular file"]


def _error(function, *args) -> str:
    try:
        function(*args)
    except UserError as error:
        return str(error)
    raise AssertionError("no error")


def test_a_folder_and_a_missing_file_are_named(tmp_path):
    assert _error(read_bytes, tmp_path, "parameter set") == (
        f"{tmp_path}: parameter set is a folder, not a file")
    assert _error(read_bytes, tmp_path / "none.ssv", "parameter set") == (
        f"{tmp_path}/none.ssv: parameter set not found")
    assert _error(check_regular, tmp_path, "system archive") == (
        f"{tmp_path}: system archive is a folder, not a file")


def test_the_size_limit_is_checked_before_reading(tmp_path, monkeypatch):
    path = tmp_path / "big.ssv"
    path.write_bytes(b"x" * 101)
    assert read_bytes(path, "parameter set", limit=101) == b"x" * 101
    monkeypatch.setattr(inputs.os, "read", lambda *a: pytest.fail("a byte was read"))
    assert _error(read_bytes, path, "parameter set", 100) == (
        f"{path}: parameter set of 101 bytes is larger than the limit of 100 bytes")


def test_a_file_that_grows_past_the_limit_while_read_is_refused(tmp_path, monkeypatch):
    path = tmp_path / "grows.json"
    path.write_bytes(b"{}")
    real = inputs.os.read
    monkeypatch.setattr(inputs.os, "read", lambda fd, n: real(fd, n) or b"y" * n)
    assert _error(read_bytes, path, "scenario", 1000) == (
        f"{path}: scenario is larger than the limit of 1000 bytes")


def test_a_decoding_error_names_the_file_and_the_place(tmp_path):
    path = tmp_path / "m.csv"
    path.write_bytes(b"variant,a\n\"x\xe9\",1.0\n")
    assert _error(read_text, path, "metrics table") == (
        f"{path}: metrics table is not UTF-8 text (byte 0xe9 at offset 12, line 2)")


# -- the commands that read ---------------------------------------------------------------

def test_plot_of_a_metrics_table_that_is_not_utf8_is_one_line(capsys, loop, tmp_path):
    out = tmp_path / "cmp"
    assert main(["compare", str(loop), "--no-plots", "--swap",
                 f"gain={loop.parent / 'resources' / 'gain.fmu'}", "--out", str(out)]) == 0
    capsys.readouterr()
    (out / "metrics.csv").write_bytes(b"variant,x\n\"caf\xe9\",1.0\n")
    status, line = one_error(capsys, ["plot", str(out)])
    assert status == 2 and line.endswith(f"{out}/metrics.csv: metrics table is not UTF-8 "
                                         f"text (byte 0xe9 at offset 14, line 2)"), line


def test_plot_of_a_result_csv_that_is_not_utf8_is_one_line(capsys, tmp_path):
    csv = tmp_path / "r.csv"
    csv.write_bytes(b"time,a\xff\n0.0,1.0\n")
    status, line = one_error(capsys, ["plot", str(csv)])
    assert status == 2 and "r.csv: result CSV is not UTF-8 text (byte 0xff" in line, line


def test_read_csv_reads_through_the_reader(tmp_path):
    link = tmp_path / "r.csv"
    link.symlink_to("/dev/zero")
    with pytest.raises(UserError, match="is a character device"):
        read_csv(link)


@pytest.mark.parametrize("text, fault", [
    ("{not json", "not valid JSON at line 1 column 2"),
    ("[1, 2]", "not a JSON object"),
    ('{"parameters": {"k_d": "big"}, "objective": 1, "reference_objective": 2, '
     '"evaluations": 3, "command": "c", "note": "n"}', "parameter 'k_d': 'big' is not a finite"),
    ('{"parameters": {}, "objective": 1}', "no valid 'reference_objective'"),
    (b"\xff{}", "tuning result is not UTF-8 text"),
])
def test_paper_with_a_malformed_tuning_result_is_one_line_before_any_run(
        capsys, tmp_path, monkeypatch, text, fault):
    from ssp.riser import paper
    monkeypatch.setattr(paper, "run_jobs", lambda *a, **k: pytest.fail("the runs started"))
    tuned = tmp_path / "tune_afftc.json"
    tuned.write_bytes(text if isinstance(text, bytes) else text.encode())
    status, line = one_error(capsys, ["paper", "--out", str(tmp_path), "--workers", "0",
                                      "--no-build", "--no-plots"])
    assert status == 2 and str(tuned) in line and fault in line, line


def test_a_committed_tuning_result_reads(tmp_path):
    from ssp.riser import paper
    tuned = {"parameters": {"k_d": 1.5}, "objective": 0.5, "reference_objective": 1.0,
             "evaluations": 12, "command": "riser-cosim tune", "note": "ok",
             "reference_metrics": {"settling_d": float("inf")}}
    (tmp_path / "t.json").write_text(json.dumps(tuned))
    assert paper.read_tuned(tmp_path / "t.json") == tuned
    assert paper.read_tuned(tmp_path / "none.json") is None


def test_a_scenario_that_is_a_device_is_one_line(capsys, loop, tmp_path):
    link = tmp_path / "s.json"
    link.symlink_to("/dev/zero")
    status, line = one_error(capsys, ["run", str(loop), "--scenario", str(link)])
    assert status == 2 and line.endswith(f"{link}: scenario is a character device, not a "
                                         f"regular file"), line


def test_an_ssp_archive_that_is_a_device_is_refused(capsys, tmp_path):
    link = tmp_path / "z.ssp"
    link.symlink_to("/dev/zero")
    status, line = one_error(capsys, ["validate", str(link)])
    assert status == 2 and line.endswith("system archive is a character device, not a "
                                         "regular file"), line


def test_build_controller_refuses_a_script_that_is_a_device(capsys, tmp_path):
    link = tmp_path / "c.py"
    link.symlink_to("/dev/zero")
    status, line = one_error(capsys, ["build-controller", str(link)])
    assert status == 2 and "controller script is a character device" in line, line


# -- URIs -------------------------------------------------------------------------------------

@pytest.mark.parametrize("uri, fault", [
    ("resources/gain\0.fmu", "holds a NUL character"),
    ("resources/gain%00.fmu", "holds an escaped NUL (%00)"),
    ("resources/gain%zz.fmu", "bad percent-escape at '%zz'"),
    ("resources/gain%4.fmu", "bad percent-escape at '%4.'"),
    ("resources/gain%", "bad percent-escape at '%'"),
])
def test_a_uri_with_nul_or_a_bad_escape_is_refused(uri, fault):
    assert _error(check_uri, uri, "component 'gain'") == (
        f"component 'gain': source {uri!r}: {fault}")


def test_a_good_uri_passes(tmp_path):
    assert check_uri("resources/gain%20two.fmu", "x") == "resources/gain%20two.fmu"
    assert check_uri("file:///tmp/a%C3%A9.fmu", "x") == "file:///tmp/a%C3%A9.fmu"


def test_run_refuses_a_component_source_with_an_escaped_nul(capsys, loop):
    loop.write_text(loop_ssd_text(gain="resources/gain%00.fmu"))  # the schema lets it by
    status, line = one_error(capsys, ["run", str(loop)])
    assert status == 2 and line.endswith("component 'gain': source 'resources/gain%00.fmu': "
                                         "holds an escaped NUL (%00)"), line
