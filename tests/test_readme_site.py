"""The site's generated pages follow the code: the command-line reference is written from
the parsers of ssp/cli.py and the FMU tables from the FMUs' model descriptions
(docs/hooks.py, run by ``mkdocs build``)."""
import argparse
import importlib.util
import re
from pathlib import Path
from types import SimpleNamespace

import pytest

from ssp import cli
from ssp.riser import builds

ROOT = Path(__file__).resolve().parents[1]


def _hooks():
    spec = importlib.util.spec_from_file_location("docs_hooks", ROOT / "docs" / "hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


hooks = _hooks()


def _subparsers(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices
    return {}


def test_the_cli_page_has_every_command_and_option():
    page = hooks.cli_reference()
    commands = _subparsers(cli.make_parser())
    assert len(commands) >= 10
    for name, sub in commands.items():
        assert f"## `{name}`" in page
        for action in sub._actions:
            for flag in action.option_strings:
                if flag not in ("-h", "--help"):
                    assert re.search(rf"^\| `[^`]*(?<![\w-]){re.escape(flag)}(?![\w-])", page,
                                     re.M), (name, flag)


def test_a_changed_help_text_changes_the_cli_page(monkeypatch):
    make_parser = cli.make_parser

    def changed():
        parser = make_parser()
        run = _subparsers(parser)["run"]
        next(a for a in run._actions if "--stop" in a.option_strings).help = "until <then>"
        return parser

    monkeypatch.setattr(cli, "make_parser", changed)
    page = hooks.cli_reference()
    assert "| `--stop STOP` | until &lt;then&gt; |" in page


def test_a_page_marker_is_replaced_and_an_unknown_one_refused():
    page = SimpleNamespace(file=SimpleNamespace(src_uri="reference/cli.md"))
    text = hooks.on_page_markdown("# CLI\n\n<!-- generated: cli -->\n", page, None, None)
    assert "<!-- generated" not in text and "## `run`" in text
    with pytest.raises(ValueError, match="unknown generated part 'nothing'"):
        hooks.on_page_markdown("<!-- generated: nothing -->", page, None, None)


@pytest.mark.integration
def test_the_fmu_page_lists_every_variable_of_every_fmu(built_fmus, monkeypatch):
    from fmpy import read_model_description

    monkeypatch.setattr(builds, "fmus_folder",
                        lambda: Path(next(iter(built_fmus.values()))).parent)
    page = hooks.fmu_reference()
    listed = set(re.findall(r"^\| `([^`]+)`", page, re.M))
    for name, path in built_fmus.items():
        assert Path(path).name in page, name
        for variable in read_model_description(str(path)).modelVariables:
            key, _ = hooks._direction_key(variable.name)
            grouped = re.sub(r"\[\d+\]$", "[0..10]", key)
            assert {variable.name, key, grouped} & listed, (name, variable.name)


def test_an_included_readme_links_into_the_site():
    text = hooks.include("controller/README.md", "reference/components/controller.md")
    assert "](../../paper.md)" in text
    assert not text.startswith("# ")


def test_an_included_readme_keeps_its_nested_lists():
    text = hooks._python_markdown_lists("Intro:\n- one\n  - one a\n  - one b\n- two\n")
    assert text == "Intro:\n\n- one\n    - one a\n    - one b\n\n- two\n"


def test_a_constant_of_the_code_is_shown_as_it_is(monkeypatch):
    from ssp.cosim import settings

    assert hooks.value("ssp.description.ssd.MAX_ARCHIVE_BYTES") == "1 GiB"
    monkeypatch.setattr(settings, "MAX_STEPS", 12345)
    page = SimpleNamespace(file=SimpleNamespace(src_uri="reference/limits.md"))
    text = hooks.on_page_markdown("| steps | <!-- value: ssp.cosim.settings.MAX_STEPS --> |",
                                  page, None, None)
    assert text == "| steps | 12,345 |"
