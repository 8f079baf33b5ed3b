"""The engine logs; the command line alone prints its records, as its own lines."""
import logging

import pytest

from ssp import cli


@pytest.fixture
def logging_command(monkeypatch):
    """``build`` replaced by a command that logs one record per (logger, level, text)."""
    def install(*records):
        def command(args):
            for name, level, text in records:
                logging.getLogger(name).log(level, text)
            return 0
        monkeypatch.setitem(cli.COMMANDS, "build", command)
    return install


def test_engine_records_are_printed_as_warnings_and_notes(capsys, logging_command):
    logging_command(("ssp.cosim.master", logging.WARNING, "a step was\n  repeated"),
                    ("ssp.description.ssd", logging.INFO, "an annotation is skipped"),
                    ("ssp.cosim.master", logging.DEBUG, "not for the user"))
    assert cli.main(["build"]) == 0
    assert capsys.readouterr().err.splitlines() == [
        "riser-cosim: warning: a step was repeated",
        "riser-cosim: note: an annotation is skipped"]


def test_the_records_do_not_reach_other_handlers_while_the_command_runs(caplog,
                                                                         logging_command):
    caplog.set_level(logging.DEBUG)
    logging_command(("ssp.cosim.master", logging.WARNING, "once on stderr"))
    assert cli.main(["build"]) == 0
    assert "once on stderr" not in caplog.text


def test_the_logger_is_as_it_was_after_the_command(capsys, logging_command):
    logger = logging.getLogger("ssp")
    before = (logger.propagate, logger.level, list(logger.handlers))
    logging_command(("ssp", logging.INFO, "note"))
    assert cli.main(["build"]) == 0
    assert (logger.propagate, logger.level, list(logger.handlers)) == before
    logging.getLogger("ssp.description.ssd").info("after the command")
    assert "after the command" not in capsys.readouterr().err


def test_a_reader_note_reaches_stderr_through_the_command_line(capsys, tmp_path,
                                                                test_fmus):
    from systems import write_loop_ssd
    loop = write_loop_ssd(tmp_path, test_fmus)
    text = loop.read_text().replace(
        "</ssd:Connections>", '</ssd:Connections><ssd:Annotations><ssc:Annotation '
        'type="org.example.x"><thing/></ssc:Annotation></ssd:Annotations>', 1)
    loop.write_text(text)
    assert cli.main(["validate", str(loop)]) == 0
    assert capsys.readouterr().err.splitlines() == [
        f"riser-cosim: note: {loop}: annotation of type 'org.example.x' on System 'loop' is "
        "not known and is skipped"]
