"""The command line alone words the engine's errors: Settings fields become its options."""
import argparse
import dataclasses

import pytest

from ssp import Settings, cli
from ssp.errors import SettingsError


@pytest.fixture
def raising_command(monkeypatch):
    def install(error):
        def command(args):
            raise error
        monkeypatch.setitem(cli.COMMANDS, "build", command)
    return install


def test_a_settings_error_names_the_fields_by_their_options(capsys, raising_command):
    raising_command(SettingsError("timeout", "{timeout} {seconds} s needs {isolate}",
                                  seconds=2.5))
    assert cli.main(["build"]) == 2
    assert capsys.readouterr().err == "riser-cosim: error: --timeout 2.5 s needs --isolate\n"


def test_text_from_the_user_is_never_read_as_a_field(capsys, raising_command):
    raising_command(SettingsError("record", "{record} {pattern!r} matches nothing",
                                  pattern="{step}*"))
    assert cli.main(["build"]) == 2
    assert capsys.readouterr().err == ("riser-cosim: error: --record '{step}*' matches "
                                       "nothing\n")


def test_each_flag_names_a_settings_field_and_an_option_of_run():
    fields = {f.name for f in dataclasses.fields(Settings)}
    assert set(cli.FLAGS) <= fields
    commands = next(a for a in cli.make_parser()._actions
                    if isinstance(a, argparse._SubParsersAction))
    run = commands.choices["run"]
    options = {o for action in run._actions for o in action.option_strings}
    # workdir is a field of the API only: no option sets it yet
    assert {flag for name, flag in cli.FLAGS.items() if name != "workdir"} <= options
