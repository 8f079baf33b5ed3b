"""Check mutants quickly under the test files of their own module, in forked runs.

    python tests/mutation/targeted.py [--jobs N] NAME...    (from the project root, after
                                                            mutmut has made mutants/)

Each named mutant runs under the fast tests (-m "not slow and not processes") of the test
files written for its module (FILES), with -x, in a child forked from a process that has
imported those tests, with MUTANT_UNDER_TEST set: as mutmut runs a mutant, but under a
few files of unit tests instead of every test that calls the mutated function (for the
reader's and the master's functions, hundreds of runs of whole systems). A child that
runs longer than TIMEOUT seconds is stopped and the mutant counted as a timeout (mutmut's
own rule: a mutant that makes the tests hang is detected).

A mutant these files do not kill may still be killed by other tests: "survived" here is
an upper bound on the survivors, so a score made with it is a lower bound. Prints one
"name: killed|survived|timeout" line per mutant, the form of ``mutmut results``.
"""
from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

# the module of a mutant (by prefix) -> its test files, the quickest killers first
FILES = {
    "ssp.description.ssd.": ["test_description_ssd_files.py", "test_description_ssd_elements.py",
                             "test_description_reader.py", "test_cosim_parameter_mapping.py"],
    "ssp.description.": ["test_description_interface.py", "test_description_plans.py",
                         "test_description_reader.py"],
    "ssp.cosim.settings.": ["test_cosim_times.py", "test_cosim_settings.py"],
    "ssp.cosim.timeline.": ["test_cosim_times.py", "test_cosim_timeline.py"],
    "ssp.cosim.slaves.": ["test_cosim_slaves.py", "test_cosim_life_cycle.py",
                          "test_cosim_typed.py", "test_fmus_fmi3.py"],
    "ssp.cosim.": ["test_cosim_life_cycle.py", "test_cosim_master.py",
                   "test_cosim_engine_edges.py", "test_cosim_typed.py",
                   "test_cosim_recording.py", "test_cosim_order_and_initialisation.py",
                   "test_cosim_files.py", "test_cosim_slaves.py"],
}
TIMEOUT = 120.0  # seconds of wall time for one mutant (the files take under 30)
OPTIONS = ["-x", "-q", "-p", "no:cacheprovider", "-m", "not slow and not processes",
           "--no-header", "--tb=no"]


def files_of(name: str) -> list[str]:
    prefix = next(p for p in FILES if name.startswith(p))
    return [f"tests/{f}" for f in FILES[prefix]]


def run_child(name: str) -> int:
    """In the forked child: the mutant's files under pytest; never returns."""
    import pytest
    os.environ["MUTANT_UNDER_TEST"] = name
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    code = pytest.main([*OPTIONS, *files_of(name)])
    os._exit(int(code))


def main(argv: list[str]) -> int:
    jobs = 2
    if argv[:1] == ["--jobs"]:
        jobs, argv = int(argv[1]), argv[2:]
    os.chdir("mutants")
    sys.path.insert(0, os.getcwd())
    sys.path.insert(0, str(Path("tests").resolve()))
    import pytest
    every = sorted({f for name in argv for f in files_of(name)})
    os.environ.pop("MUTANT_UNDER_TEST", None)
    stdout = os.dup(1)
    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
    collected = pytest.main([*OPTIONS, "--collect-only", *every])  # imports them, once
    os.dup2(stdout, 1)
    if collected != 0:
        print("targeted.py: the test files do not collect", file=sys.stderr)
        return 2
    running: dict[int, tuple[str, float]] = {}
    pending = list(argv)

    def reap() -> None:
        for pid, (name, start) in list(running.items()):
            done, status = os.waitpid(pid, os.WNOHANG)
            if done == 0:
                if time.monotonic() - start > TIMEOUT:
                    os.kill(pid, signal.SIGKILL)
                    os.waitpid(pid, 0)
                    del running[pid]
                    print(f"{name}: timeout", flush=True)
                continue
            del running[pid]
            code = os.waitstatus_to_exitcode(status)
            print(f"{name}: {'survived' if code in (0, 5) else 'killed'}", flush=True)

    while pending or running:
        while pending and len(running) < jobs:
            name = pending.pop(0)
            pid = os.fork()
            if pid == 0:
                run_child(name)
            running[pid] = (name, time.monotonic())
        reap()
        time.sleep(0.02)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
