"""Refuse a mutation run whose own folder would not run the tests as a normal run does.

    python tests/mutation/selfcheck.py [--tests FILE...]     (from the project root)

mutmut runs the tests in mutants/, a copy of the project. If the copy lacks something
the tests need (a file that is not copied, the shared test data beside the repository,
the built FMUs, a git checkout), tests there fail or skip: failing, mutmut stops; skipping,
they kill no mutant, and their mutants survive or, if other tests are also fooled, count
as killed by tests that did not really run. So before mutating, the unmutated tests run
twice with [tool.mutmut]'s options (pytest_add_cli_args and the test selection, or the
files given): once in the project root, once in mutants/ laid out as mutmut lays it out
(each file of the source paths copied unless mutmut's copy is newer, the also_copy files
and mutmut's own extra copies over it). The outcome of every test must be the same and
none may fail: otherwise this prints one line saying what differs and exits 2.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RUN = ROOT / "mutants"
# the files mutmut 3 copies beside also_copy (mutmut/configuration.py)
MUTMUT_COPIES = ["tests", "test", "setup.cfg", "pyproject.toml"]


def settings() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mutmut"]


def lay_out(config: dict) -> None:
    """mutants/ as mutmut's first step makes it, before it writes any mutant: a source
    file is copied (mtime kept) unless mutmut's file there is newer, i.e. a mutated copy
    of this very source that mutmut will keep; the rest is copied over."""
    for source in config["source_paths"]:
        for path in sorted((ROOT / source).rglob("*")):
            if not path.is_file() or "__pycache__" in path.parts or path.suffix == ".pyc":
                continue
            target = RUN / path.relative_to(ROOT)
            if target.exists() and target.stat().st_mtime > path.stat().st_mtime:
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, target)
    for name in [*config.get("also_copy", []), *MUTMUT_COPIES]:
        path = ROOT / name
        if path.is_file():
            RUN.mkdir(exist_ok=True)
            shutil.copy2(path, RUN / name)
        elif path.is_dir():
            shutil.copytree(path, RUN / name, dirs_exist_ok=True,
                            ignore=shutil.ignore_patterns("__pycache__"))


def outcomes(folder: Path, args: list[str]) -> dict[str, tuple[str, str]]:
    """{test id: (passed|skipped|failed, the skip's reason)} of one pytest run in
    ``folder``."""
    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "report.xml"
        env = {k: v for k, v in os.environ.items() if k != "MUTANT_UNDER_TEST"}
        env["PYTHONPATH"] = os.pathsep.join([str(folder), *filter(None, [
            p for p in env.get("PYTHONPATH", "").split(os.pathsep)
            if Path(p).resolve() != ROOT])])
        subprocess.run([sys.executable, "-m", "pytest", *args, f"--junitxml={report}",
                        "-p", "no:cacheprovider"], cwd=folder, env=env,
                       capture_output=True, text=True)
        if not report.is_file():
            return {}
        found = {}
        for case in ET.parse(report).iter("testcase"):
            name = f"{case.get('classname')}::{case.get('name')}"
            kinds = {child.tag: child.get("message", "") for child in case}
            state = ("failed" if kinds.keys() & {"failure", "error"} else
                     "skipped" if "skipped" in kinds else "passed")
            found[name] = (state, kinds.get("skipped", "")[:100])
        return found


def unbuilt_fmus() -> list[str]:
    """The FMUs of ``riser-cosim build`` missing or older than their sources in fmus/."""
    sys.path.insert(0, str(ROOT))
    from fmus import build as builder
    folder = Path(builder.default_folder())
    return [recipe.file for name, recipe in builder.RECIPES.items()
            if not (folder / recipe.file).is_file()
            or builder.is_stale(folder / recipe.file, name)]


def _say(outcome: tuple[str, str] | None) -> str:
    if outcome is None:
        return "not run"
    return f"{outcome[0]} ({outcome[1]})" if outcome[1] else outcome[0]


def check(tests: list[str] | None = None) -> str:
    """"" if mutants/ runs the tests as the project root does, else why not, in one line."""
    config = settings()
    unbuilt = unbuilt_fmus()
    if unbuilt:
        return (f"the FMUs are not built or are stale ({', '.join(unbuilt)}): run "
                f"riser-cosim build")
    args = [*config.get("pytest_add_cli_args", []),
            *(tests or config.get("pytest_add_cli_args_test_selection", []))]
    normal = outcomes(ROOT, args)
    if not normal:
        return "a normal run of the selected tests ran no test"
    failed = sorted(n for n, (state, _) in normal.items() if state == "failed")
    if failed:
        return f"{len(failed)} tests fail in a normal run, e.g. {failed[0]}: fix them first"
    lay_out(config)
    mine = outcomes(RUN, args)
    differ = sorted(set(normal) ^ set(mine) | {n for n in set(normal) & set(mine)
                                                if normal[n][0] != mine[n][0]})
    if differ:
        first = differ[0]
        return (f"{len(differ)} of {len(normal)} tests run otherwise in mutants/ than in a "
                f"normal run, e.g. {first}: {_say(mine.get(first))} there, "
                f"{_say(normal.get(first))} here")
    return ""


def main(argv: list[str]) -> int:
    os.chdir(ROOT)
    tests = argv[1:] if argv[:1] == ["--tests"] else None
    why = check(tests)
    if why:
        print(f"mutation run refused: {why}")
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
