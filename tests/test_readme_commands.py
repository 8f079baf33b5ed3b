"""Every `riser-cosim` command of the README and of the documentation site, as written,
runs (shortened) and leaves nothing outside results/.

The rule the README and the pages of docs/ follow, so that this test finds their commands:

- in the README, a command is a line of a code block (fenced with ``` or indented by four
  spaces); in a page of docs/, a line of a fenced block marked runnable
  (```` ```{.sh .runnable} ````), so that synopses and long recipes stay in plain blocks.
  It starts with ``riser-cosim `` (an optional ``$ `` prompt is dropped); a line ending in
  ``\\`` continues on the next; a trailing ``# comment`` is not part of it;
- other lines (``python``, ``pip``, ``eval``, ``gcc``, a C host) are not run here;
- a command with a placeholder (an upper-case word such as FILE, SYSTEM, DIR or NAME, or
  ``[``/``...``) is a synopsis and is not run, nor is one whose comment says
  ``# test: skip`` (say why in the comment), nor ``riser-cosim build`` (the test session
  builds the FMUs) and ``host-env --`` (it replaces the process);
- run, compare, sweep and tune are shortened: ``--stop`` is set to :data:`STOP` s (added
  if the command has none), and a sweep runs with ``--workers 0``. Everything else runs as
  written, in the order of the README and then of the site's navigation, from one fresh
  folder that has the repository's ``ssp/`` and the built FMUs under ``fmus/``, so a
  command may use the files an earlier one wrote on its page.
"""
import re
import shlex
from pathlib import Path

import pytest

from ssp.cli import main
from ssp.riser import builds

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[1]
STOP = "1.2"
SHORTENED = {"run", "compare", "sweep", "tune"}
NOT_RUN = {"build"}
_PLACEHOLDER = re.compile(r"(?<![A-Za-z0-9_])[A-Z]{1,}(?![a-z0-9_(])")


RUNNABLE = re.compile(r"^\s*```\s*\{[^}]*\.runnable\b[^}]*\}\s*$")


def readme_commands(text: str, runnable_only: bool = False) -> list[tuple[int, str, str]]:
    """(line number, command, comment) of every riser-cosim line in a code block (with
    ``runnable_only``: in a fenced block marked runnable)."""
    found, fenced, runnable, pending = [], False, False, None
    lines = text.splitlines()
    for number, line in enumerate(lines, start=1):
        if line.lstrip().startswith("```"):
            fenced = not fenced
            runnable = fenced and bool(RUNNABLE.match(line))
            continue
        in_block = runnable if runnable_only else fenced or line.startswith("    ")
        if pending is not None:
            start, parts = pending
            parts.append(line.strip())
            if not line.rstrip().endswith("\\"):
                found.append((start, *_split_comment(" ".join(p.rstrip("\\").strip()
                                                              for p in parts))))
                pending = None
            continue
        if not in_block:
            continue
        stripped = line.strip().removeprefix("$ ")
        if not stripped.startswith("riser-cosim "):
            continue
        if stripped.rstrip().endswith("\\"):
            pending = (number, [stripped])
        else:
            found.append((number, *_split_comment(stripped)))
    return found


def _split_comment(command: str) -> tuple[str, str]:
    tokens = shlex.split(command, comments=False)
    if "#" in tokens:
        i = tokens.index("#")
        return shlex.join(tokens[:i]), " ".join(tokens[i + 1:])
    for i, token in enumerate(tokens):
        if token.startswith("#"):
            return shlex.join(tokens[:i]), " ".join(tokens[i:]).lstrip("# ")
    return shlex.join(tokens), ""


def skip_reason(command: str, comment: str) -> str | None:
    argv = shlex.split(command)[1:]
    if "test: skip" in comment:
        return comment
    if not argv or argv[0] in NOT_RUN:
        return f"'riser-cosim {argv[0] if argv else ''}' is not run by this test"
    if argv[0] == "host-env" and "--" in argv:
        return "host-env -- replaces the process"
    if "[" in command or "..." in command:
        return "a synopsis"
    for token in argv:
        if _PLACEHOLDER.search(token) and not token.startswith("-"):
            return f"placeholder {token!r}"
    return None


def shortened(argv: list[str]) -> list[str]:
    argv = list(argv)
    if argv[0] in SHORTENED:
        if "--stop" in argv:
            argv[argv.index("--stop") + 1] = STOP
        else:
            argv += ["--stop", STOP]
    if argv[0] == "sweep":
        if "--workers" in argv:
            argv[argv.index("--workers") + 1] = "0"
        else:
            argv += ["--workers", "0"]
    return argv


def site_pages() -> list[Path]:
    """The Markdown pages of docs/ in the order of the site's navigation (mkdocs.yml),
    then any page the navigation does not list."""
    nav = re.findall(r"^\s*-\s*(?:[^:\n]*:\s*)?([\w./-]+\.md)\s*$",
                     (ROOT / "mkdocs.yml").read_text(encoding="utf-8"), re.M)
    listed = [ROOT / "docs" / name for name in nav]
    rest = sorted(set((ROOT / "docs").rglob("*.md")) - set(listed))
    return [page for page in listed + rest if page.is_file()]


def all_commands() -> list[tuple[str, int, str, str]]:
    """(file, line number, command, comment): the README's, then each page's."""
    found = [("README.md", *c)
             for c in readme_commands((ROOT / "README.md").read_text(encoding="utf-8"))]
    for page in site_pages():
        name = page.relative_to(ROOT).as_posix()
        found += [(name, *c) for c in readme_commands(page.read_text(encoding="utf-8"),
                                                      runnable_only=True)]
    return found


COMMANDS = all_commands()


def test_the_extractor_follows_the_rule():
    text = "\n".join([
        "Text riser-cosim run is not a command.",
        "",
        "    riser-cosim run --stop 60     # the paper scenario",
        "    python -m pytest",
        "```sh",
        "$ riser-cosim compare --swap controller=pd.fmu \\",
        "    --swap controller=none.fmu",
        "riser-cosim run --swap controller=FILE.fmu",
        "```",
        "    riser-cosim sweep --grid a.b=1 --workers 2   # test: skip (ten minutes)",
    ])
    found = readme_commands(text)
    assert [(n, c) for n, c, _ in found] == [
        (3, "riser-cosim run --stop 60"),
        (6, "riser-cosim compare --swap controller=pd.fmu --swap controller=none.fmu"),
        (8, "riser-cosim run --swap controller=FILE.fmu"),
        (10, "riser-cosim sweep --grid a.b=1 --workers 2")]
    reasons = [skip_reason(c, comment) for _, c, comment in found]
    assert reasons[:2] == [None, None]
    assert "placeholder" in reasons[2] and "test: skip" in reasons[3]
    assert shortened(["run", "--stop", "60"]) == ["run", "--stop", STOP]
    assert shortened(["sweep", "--workers", "2"]) == ["sweep", "--workers", "0", "--stop", STOP]


def test_the_pages_run_only_their_runnable_blocks():
    text = "\n".join([
        "    riser-cosim run --stop 60",
        "```sh",
        "riser-cosim sweep --grid a.b=1",
        "```",
        "```{.sh .runnable}",
        "riser-cosim run --swap controller=pd.fmu \\",
        "    --stop 6",
        "```",
        "```{ .sh .runnable }",
        "riser-cosim validate",
        "```",
    ])
    assert [(n, c) for n, c, _ in readme_commands(text, runnable_only=True)] == [
        (6, "riser-cosim run --swap controller=pd.fmu --stop 6"),
        (10, "riser-cosim validate")]
    assert len(readme_commands(text)) == 4


def test_every_page_of_the_site_is_searched():
    pages = {p.relative_to(ROOT).as_posix() for p in site_pages()}
    assert {"docs/index.md", "docs/guide/running.md", "docs/paper.md"} <= pages
    searched = {file for file, *_ in COMMANDS}
    assert {"README.md", "docs/guide/running.md", "docs/guide/scenarios.md",
            "docs/guide/own-controller.md"} <= searched


@pytest.fixture(scope="module")
def workdir(tmp_path_factory, built_fmus):
    """A fresh folder like a clone after `riser-cosim build`: ssp/ and fmus/."""
    folder = tmp_path_factory.mktemp("readme")
    (folder / "ssp").symlink_to(ROOT / "ssp", target_is_directory=True)
    fmus = folder / "fmus"
    fmus.mkdir()
    for path in built_fmus.values():
        (fmus / Path(path).name).symlink_to(path)
    builds.write_archive(fmus / builds.ARCHIVE_NAME, list(built_fmus.values()))
    return folder


def test_readme_has_commands():
    readme = [c for c in COMMANDS if c[0] == "README.md"]
    assert len([c for c in readme if skip_reason(c[2], c[3]) is None]) >= 5
    assert len([c for c in COMMANDS if skip_reason(c[2], c[3]) is None]) >= 40


def _pages() -> dict[str, list[tuple[int, str, str]]]:
    """COMMANDS by page, in page order: a page's commands may build on the ones before
    (a controller built, then run), so each page runs in one test, in one process (the
    suite's processes, ``-n auto``, each take whole tests)."""
    pages: dict[str, list[tuple[int, str, str]]] = {}
    for file, number, command, comment in COMMANDS:
        pages.setdefault(file, []).append((number, command, comment))
    return pages


PAGES = _pages()


@pytest.mark.parametrize("file", list(PAGES))
def test_readme_command_runs(file, workdir, monkeypatch, capsys):
    """Every runnable command of the page, in order, from a folder like a fresh clone."""
    monkeypatch.chdir(workdir)
    monkeypatch.setattr(builds, "fmus_folder", lambda: workdir / "fmus")
    ran = 0
    for number, command, comment in PAGES[file]:
        if skip_reason(command, comment):
            continue
        before = {p.name for p in workdir.iterdir()}
        argv = shortened(shlex.split(command)[1:])
        status = main(argv)
        captured = capsys.readouterr()
        assert status == 0, f"{file} line {number}: {command}\n{captured.err}"
        assert "Traceback" not in captured.err
        new = {p.name for p in workdir.iterdir()} - before - {"results"}
        assert not new, f"{file} line {number} wrote {sorted(new)} outside results/"
        ran += 1
    if not ran:
        pytest.skip(f"{file}: no command of this page is run by this test")
