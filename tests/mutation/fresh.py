"""Recheck surviving mutants of functions that run at import, each in a fresh process.

    python tests/mutation/fresh.py NAME...     (from the project root, after mutmut run)
    python tests/mutation/fresh.py --tests FILE[,FILE...] NAME...

mutmut forks each mutant's test run from a process that imported the code already, so a
mutant of a function called at module level (a table such as plant.riser's
OUTPUT_NAMES = _output_table()) is never active under its tests. Of the named mutants,
those of such functions are switched on (MUTANT_UNDER_TEST) before anything is imported,
and the fast tests of their module (its own test file, else its package's room, from
[tool.mutmut]'s test selection) run with -x in mutants/. The names whose tests fail are
added to mutants/fresh-kills.txt (one a line), which tests/mutation/score.py counts as
detected.

The surviving mutants of the code that runs in processes the tests start (the isolated
FMUs' workers, the command line under signals) are rechecked the same way under the fast
tests marked ``processes`` of their own test file (PROCESS_TESTS): the mutation run leaves
those tests out (mutmut would start them for every mutant of the master), but they are
fast tests, and with MUTANT_UNDER_TEST set the processes they start run the mutant too.

With ``--tests`` the named mutants (survivors of a run) are rechecked under those test
files' fast tests alone: tests written after the run, without running it again.
"""
from __future__ import annotations

import ast
import os
import subprocess
import sys
import tomllib
from pathlib import Path

ROOMS = {"plant": ("test_plant_", "test_core_edges"),
         "actuator": ("test_actuator_",),
         "controller": ("test_controller_", "test_core_edges"),
         "ssp": ("test_cosim_", "test_description_", "test_cli_")}


TIMEOUT = 150  # seconds; each recheck takes under 60 with the original code

# the code run in processes the tests start -> the test file of its `processes` tests
PROCESS_TESTS = {
    "ssp.cosim.isolation.": "tests/test_cosim_isolation.py",
    "ssp.cosim.master.xǁSimulationǁ_isolated_": "tests/test_cosim_isolation.py",
    "ssp.cosim.master.x__release_": "tests/test_cosim_isolation.py",
    "ssp.cosim.master.xǁSimulationǁclose_": "tests/test_cosim_isolation.py",
    "ssp.cosim.master.x_run_to_csv_": "tests/test_cli_signals.py",
    "ssp.cosim.master.xǁ_Interruptsǁ": "tests/test_cli_signals.py",
}


def process_tests(name: str) -> str | None:
    """The test file whose ``processes`` tests run the code of mutant ``name``, if any."""
    return next((path for prefix, path in PROCESS_TESTS.items() if name.startswith(prefix)),
                None)


def room_tests(name: str, selection: list[str]) -> list[str]:
    """The tests of a mutant's module: its own file (tests/test_plant_riser.py for
    plant.riser) if the selection has one, else every file of its package's room."""
    package, module = name.split(".")[0], name.split(".")[-2]
    own = [t for t in selection if Path(t).name == f"test_{package}_{module}.py"]
    prefixes = ROOMS[package]
    return own or [t for t in selection if Path(t).name.startswith(prefixes)]


def called_at_import(module: str) -> set[str]:
    """Names of the functions a module's top-level statements call."""
    path = Path(*module.split(".")).with_suffix(".py")
    if not path.is_file():
        path = path.with_suffix("") / "__init__.py"
    tree = ast.parse(path.read_text())
    found = set()
    for stmt in tree.body:
        if isinstance(stmt, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            continue
        for node in ast.walk(stmt):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
                found.add(node.func.id)
    return found


def at_import(name: str) -> bool:
    """True for a mutant (module.x_function__mutmut_N) of a function called at import."""
    module, _, rest = name.rpartition(".x_")
    return bool(module) and rest.split("__mutmut_")[0] in called_at_import(module)


def main(names: list[str]) -> int:
    config = tomllib.loads(Path("pyproject.toml").read_text())["tool"]["mutmut"]
    args = config["pytest_add_cli_args"]
    selection = config["pytest_add_cli_args_test_selection"]
    if names[:1] == ["--tests"]:  # the named mutants under these test files only
        tests, names = names[1].split(","), names[2:]
        runs = [(n, args, tests) for n in names]
    else:
        marker = args.index("-m") + 1
        in_processes = [*args[:marker], "processes and not slow", *args[marker + 1:]]
        runs = [(n, args, room_tests(n, selection)) for n in names if at_import(n)]
        runs += [(n, in_processes, [process_tests(n)]) for n in names if process_tests(n)]
    killed = []
    for name, options, tests in runs:
        env = {**os.environ, "MUTANT_UNDER_TEST": name}
        try:
            run = subprocess.run([sys.executable, "-m", "pytest", "-x", *options, *tests],
                                 cwd="mutants", env=env, capture_output=True, text=True,
                                 timeout=TIMEOUT)
            verdict = "killed" if run.returncode not in (0, 5) else "survived"
        except subprocess.TimeoutExpired:  # the mutant hangs them: detected, as by mutmut
            verdict = "killed"
        print(f"    fresh process ({' '.join(tests)}): {verdict}: {name}", flush=True)
        if verdict == "killed":
            killed.append(name)
    with open("mutants/fresh-kills.txt", "a") as out:  # xargs may call in several batches
        out.writelines(f"{n}\n" for n in killed)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
