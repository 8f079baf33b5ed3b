"""MkDocs hooks: the pages that are generated from the code at build time.

A page asks for a generated part with a marker on a line of its own:

    <!-- generated: cli -->            the command line, from the parsers of ssp/cli.py
    <!-- generated: fmus -->           every FMU's variables, from its model description
    <!-- include: plant/README.md -->  a file of the repository, its links made site links

and a constant of the code with ``<!-- value: ssp.cosim.settings.MAX_STEPS -->`` in a line.

So a changed ``--help`` text, a new parameter of an FMU or an edited component readme
changes the site on the next ``mkdocs build``; nothing generated is committed.
"""
from __future__ import annotations

import argparse
import importlib
import io
import os
import re
import tempfile
from contextlib import contextmanager, redirect_stderr, redirect_stdout
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MARKER = re.compile(r"^<!-- (generated|include): (\S+) -->$", re.M)
DIRECTIONS = ("d", "e", "f")
HELP_WIDTH = "68"  # the width argparse wraps usage lines to: a code block of the page


_ROLE = re.compile(r":(?:class|func|meth|data|attr|mod|exc):(<code>)")


VALUE = re.compile(r"<!-- value: ([\w.]+) -->")


def on_page_markdown(markdown, page, config, files):
    markdown = VALUE.sub(lambda m: value(m.group(1)), markdown)
    return MARKER.sub(lambda m: _expand(m.group(1), m.group(2), page.file.src_uri), markdown)


def value(dotted: str) -> str:
    """The constant ``package.module.NAME`` as a page shows it: a count with thousands
    separators, a ``*_BYTES`` size in KiB, MiB or GiB."""
    module_name, _, name = dotted.rpartition(".")
    number = getattr(importlib.import_module(module_name), name)
    if name.endswith("_BYTES"):
        for unit, size in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
            if number >= size and number % size == 0:
                return f"{number // size:,} {unit}"
        return f"{number:,} bytes"
    return f"{number:,}"


def on_page_content(html, page, config, files):
    """The docstrings' Sphinx roles (``:class:`Recorder```) read as plain code."""
    return _ROLE.sub(r"\1", html)


def _expand(kind: str, name: str, page_uri: str) -> str:
    if kind == "include":
        return include(name, page_uri)
    if name == "cli":
        return cli_reference()
    if name == "fmus":
        return fmu_reference()
    raise ValueError(f"{page_uri}: unknown generated part {name!r}")


# -- the command line ------------------------------------------------------------------

@contextmanager
def _columns(width: str):
    before = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = width
    try:
        yield
    finally:
        if before is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = before


def _subcommands(parser: argparse.ArgumentParser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            for name, sub in action.choices.items():
                yield name, helps.get(name, ""), sub


def _cell(text: str) -> str:
    """One line of Markdown that shows ``text`` as it is, also inside a table cell."""
    text = " ".join(str(text).split())
    for char, escaped in (("&", "&amp;"), ("<", "&lt;"), (">", "&gt;"), ("|", "\\|"),
                          ("*", "\\*")):
        text = text.replace(char, escaped)
    return text


def _code(text: str) -> str:
    """``text`` as a code span of one line (no Markdown is read inside one)."""
    return "`" + " ".join(str(text).split()) + "`"


def _argument_rows(parser: argparse.ArgumentParser) -> list[str]:
    rows = []
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        if action.help == argparse.SUPPRESS:
            continue
        if action.option_strings:
            flags = ", ".join(action.option_strings)
            if action.nargs != 0:
                metavar = action.metavar or (
                    "{" + ",".join(map(str, action.choices)) + "}" if action.choices
                    else action.dest.upper())
                flags = f"{flags} {metavar}"
        else:
            flags = action.metavar or action.dest
        text = action.help or ""
        if action.choices and action.option_strings and action.metavar:
            text += f" (one of: {', '.join(map(str, action.choices))})"
        rows.append(f"| {_code(flags)} | {_cell(text)} |")
    return rows


def cli_reference() -> str:
    """Markdown for every subcommand: its usage, what it does and each argument."""
    from ssp import cli

    with _columns(HELP_WIDTH):
        parser = cli.make_parser()
        parts = ["```", parser.format_usage().strip(), "```", "",
                 _cell(parser.description or ""), "", "| argument | meaning |", "|---|---|",
                 *_argument_rows(parser), ""]
        for name, help_text, sub in _subcommands(parser):
            summary = _cell(help_text).rstrip(".")
            parts += [f"## `{name}`", "", summary[:1].upper() + summary[1:] + ".", ""]
            rows = _argument_rows(sub)
            if not rows:  # a command that parses its own arguments: its own --help
                parts += ["```text", _own_help(cli, name), "```", ""]
                continue
            parts += ["```", sub.format_usage().strip(), "```", ""]
            if sub.description:
                parts += [_cell(sub.description), ""]
            parts += ["| argument | meaning |", "|---|---|", *rows, ""]
    return "\n".join(parts)


def _own_help(cli, name: str) -> str:
    """What ``riser-cosim NAME --help`` prints, for a command that parses its own
    arguments."""
    out = io.StringIO()
    with redirect_stdout(out), redirect_stderr(io.StringIO()):
        try:
            cli.main([name, "--help"])
        except SystemExit:
            pass
    text = out.getvalue().strip()
    if not text:
        raise ValueError(f"riser-cosim {name} --help printed nothing")
    return text


# -- the FMUs' variables ------------------------------------------------------------

def _model_descriptions() -> dict[str, object]:
    """recipe name -> fmpy model description of each FMU of ours: the built FMU where it
    is up to date, else one built into a temporary folder for this page."""
    from fmpy import read_model_description

    from fmus import build as builder
    from ssp.riser import builds

    folder = builds.fmus_folder()
    found, missing = {}, []
    for name, recipe in builder.RECIPES.items():
        path = folder / recipe.file
        if path.is_file() and not builder.is_stale(path, name):
            found[name] = read_model_description(str(path))
        else:
            missing.append(name)
    if missing:
        with tempfile.TemporaryDirectory(prefix="riser-docs-") as tmp:
            for name, path in builder.build_all(Path(tmp), names=missing).items():
                found[name] = read_model_description(str(path))
    return {name: found[name] for name in builder.RECIPES}


def _direction_key(name: str) -> tuple[str, str | None]:
    """``k_d`` -> (``k_j``, "d"); ``station_e[3]`` -> (``station_j[3]``, "e")."""
    match = re.fullmatch(r"(.*)_([def])(\[\d+\])?", name)
    if not match:
        return name, None
    return f"{match.group(1)}_j{match.group(3) or ''}", match.group(2)


def _start(variable) -> str:
    return "" if variable.start is None else str(variable.start)


def _rows(variables) -> list[tuple[str, str, str, str, str, str]]:
    """One row per variable, the three directions of a variable in one row, the stations
    of a direction in one row: (name, causality, variability, start, unit, description)."""
    groups: dict[str, list] = {}
    for variable in variables:
        key, _ = _direction_key(variable.name)
        key = re.sub(r"\[\d+\]$", "[i]", key)
        groups.setdefault(key, []).append(variable)
    rows = []
    for key, members in groups.items():
        first = members[0]
        if len(members) == 1:
            name = first.name
        elif key.endswith("[i]"):
            indices = [int(re.search(r"\[(\d+)\]$", v.name).group(1)) for v in members]
            name = key.replace("[i]", f"[{min(indices)}..{max(indices)}]")
        else:
            name = key
        starts = list(dict.fromkeys(_start(v) for v in members))
        start = " / ".join(_start(v) for v in members) if len(starts) > 1 else starts[0]
        description = first.description or ""
        if description == first.name:  # a name repeated as its description says nothing
            description = ""
        if len(members) > 1:
            description = re.sub(r"\bdirection [def]\b", "direction j", description)
        rows.append((name, first.causality, first.variability, start, first.unit or "",
                     description))
    return rows


def _table(variables, causality: str) -> list[str]:
    """The table of one causality; the variability column only where it varies."""
    chosen = [v for v in variables if v.causality == causality]
    if not chosen:
        return []
    rows = _rows(chosen)
    varied = len({row[2] for row in rows}) > 1 or causality == "parameter"
    head = ["name", *(["variability"] if varied else []), "start", "unit", "description"]
    out = [f"**{causality.capitalize()}s**" + ("" if varied else f" ({rows[0][2]})"), "",
           "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, _, variability, start, unit, description in rows:
        each = " (j = d, e, f)" if name.endswith("_j") or "_j[" in name else ""
        cells = [f"{_code(name)}{each}", *([variability] if varied else []), _cell(start),
                 _cell(unit), _cell(description)]
        out.append("| " + " | ".join(cells) + " |")
    return out + [""]


def _signature(description) -> tuple:
    return tuple((v.name, v.causality, v.variability, _start(v), v.unit)
                 for v in description.modelVariables)


def fmu_reference() -> str:
    """Markdown: one section per FMU (the controller variants share one when their
    variables are the same), each with its parameters, inputs and outputs."""
    from fmus import build as builder

    descriptions = _model_descriptions()
    sections: list[tuple[list[str], object]] = []
    for name, description in descriptions.items():
        for names, shown in sections:
            if _signature(shown) == _signature(description):
                names.append(name)
                break
        else:
            sections.append(([name], description))
    parts = []
    for names, description in sections:
        files = ", ".join(f"`{builder.RECIPES[n].file}`" for n in names)
        identifiers = ", ".join(f"`{descriptions[n].coSimulation.modelIdentifier}`"
                                for n in names)
        title = builder.RECIPES[names[0]].package
        parts += [f"## {title}", "",
                  f"File{'s' if len(names) > 1 else ''}: {files}; model "
                  f"identifier{'s' if len(names) > 1 else ''}: {identifiers}. "
                  f"FMI {description.fmiVersion}, co-simulation. "
                  f"{_cell(description.description or '')}", ""]
        if len(names) > 1:
            parts += ["These FMUs have exactly the same variables (names, causalities, "
                      "variabilities, start values and units); only the law inside differs.",
                      ""]
        for causality in ("parameter", "input", "output"):
            parts += _table(description.modelVariables, causality)
    return "\n".join(parts)


# -- files of the repository ----------------------------------------------------------

_LINK = re.compile(r"(\]\()([^)#\s]+)([)#])")


def include(name: str, page_uri: str) -> str:
    """The text of the repository file ``name`` with its relative links pointing at the
    page they become in the site, or at the file in the repository."""
    source = ROOT / name
    text = source.read_text(encoding="utf-8")
    page_dir = (ROOT / "docs" / page_uri).parent

    def relink(match):
        target = match.group(2)
        if re.match(r"[a-z]+:", target) or target.startswith("/"):
            return match.group(0)
        resolved = (source.parent / target).resolve()
        try:
            in_docs = resolved.relative_to(ROOT / "docs")
        except ValueError:
            return match.group(0)
        return f"{match.group(1)}{os.path.relpath(ROOT / 'docs' / in_docs, page_dir)}" \
               f"{match.group(3)}"

    text = _python_markdown_lists(_LINK.sub(relink, text))
    # the file's own title becomes the page's, one level down
    return re.sub(r"\A# .*\n", "", text)


_ITEM = re.compile(r"^(\s*)([-*]|\d+\.)\s")


def _python_markdown_lists(text: str) -> str:
    """A readme's lists as Python-Markdown reads them: a list nested by two spaces (as
    GitHub reads it) nested by four, and a blank line before an item that follows a
    paragraph line or a deeper item."""
    out, fenced, in_list = [], False, False
    for line in text.split("\n"):
        if line.lstrip().startswith("```"):
            fenced = not fenced
        item = None if fenced else _ITEM.match(line)
        if not fenced:
            if item and not item.group(1):
                in_list = True
            elif line.strip() and not line.startswith(" "):
                in_list = False
            if in_list and line.startswith("  ") and not line.lstrip().startswith("|"):
                depth = len(line) - len(line.lstrip(" "))
                if depth < 8:
                    line = " " * (2 * depth) + line.lstrip(" ")
                    item = _ITEM.match(line)
        if item and out and out[-1].strip():
            before = out[-1]
            deeper = len(before) - len(before.lstrip()) > len(item.group(1))
            if deeper or not _ITEM.match(before):
                out.append("")
        out.append(line)
    return "\n".join(out)
