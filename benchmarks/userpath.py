"""The user's path: ``riser-cosim --help`` and ``riser-cosim run`` as a user waits for them.

Each repeat runs, one after another in fresh processes of this tree:

1. ``python -c "import argparse"``, the baseline of ``--help``;
2. ``riser-cosim --help`` (the console script beside this Python, else on PATH, else
   ``python -m ssp.cli``);
3. ``python -c "import numpy, fmpy.fmi2"``, the baseline of a run;
4. ``riser-cosim run`` of the paper scenario (200 s, 3,334 steps; the default system, its
   build check included) through a wrapper that marks its phases on the system-wide
   monotonic clock: start-up (from the launch of the process to the first
   instantiation: interpreter, imports, parsing, reading and checking the system),
   instantiate + initialise, steps (the run loop without the CSV writer's calls in it),
   writing (all the CSV writer's calls, in the loop and the file's finish after it),
   close (freeing the FMUs), metrics (from there to the end of ``ssp.cli.main``:
   importing the report, the summary table and the last lines), exit (from there until
   the process has ended, as this process sees it) and the rest (between the phases:
   the end of the other observers after the loop).

The processes write and read bytecode caches beside the sources, as an installed package
has them (the environment's PYTHONDONTWRITEBYTECODE and PYTHONPYCACHEPREFIX are dropped;
one unmeasured round fills the caches first). The FMUs' own modules, unzipped afresh for
every run, are read from the bytecode the FMUs carry, as they are for a user: a cache
prefix would make Python look for them elsewhere and compile them in every run.
``riser-cosim run`` is started as the console script starts it (``ssp.console.main``),
its fast exit included.

Printed: the medians over the repeats of wall and CPU seconds, and each ratio as the
median of the ratios within a repeat (the machine is shared: a repeat's target and its
baseline run back to back), with the goals: ``--help`` at most 3x ``import argparse``;
the run's start-up at most 1.1x ``import numpy, fmpy.fmi2``; the whole run at most 3x,
and at most 1.5x with the native editions (``riser-cosim run`` of the ``riser.ssp`` that
``build --native`` writes, timed the same way in the same repeat).

    python -m benchmarks.userpath [--repeat 7]
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# ``riser-cosim run`` with its phases marked: the wrapper imports the modules it
# instruments, which the command imports before it instantiates anyway
RUN = r"""
import json, sys, time

def clock():
    return time.monotonic(), time.process_time()

marks, writing, in_loop = {}, [0.0, 0.0], [0.0, 0.0]
looping = [False]

def around(owner, name, start=None, end=None, total=None, inside=None):
    original = getattr(owner, name)

    def timed(*args, **kwargs):
        begun = clock()
        if start and start not in marks:
            marks[start] = begun
        if inside is not None:
            looping[0] = True
        try:
            return original(*args, **kwargs)
        finally:
            done = clock()
            if inside is not None:
                looping[0] = False
            if end:
                marks[end] = done
            for sums in (total, in_loop if total is not None and looping[0] else None):
                if sums is not None:
                    sums[0] += done[0] - begun[0]
                    sums[1] += done[1] - begun[1]
    setattr(owner, name, timed)

from ssp.cosim import execution, observers
around(execution.Simulation, "initialize", start="instantiate", end="initialised")
around(execution.Simulation, "_loop", start="steps", end="stepped", inside=True)
for method in ("simulation_initialized", "step_complete", "steps_complete", "finish"):
    around(observers.CsvWriter, method, total=writing)
around(execution.Simulation, "close", start="close", end="closed")
import ssp.cli, ssp.console
command_line = ssp.cli.main

def marked(argv=None):
    code = command_line(argv)
    marks["main"] = clock()
    print(json.dumps({"marks": marks, "writing": writing, "in_loop": in_loop}), flush=True)
    return code

ssp.cli.main = marked  # the console script imports it when it runs
sys.exit(ssp.console.main())
"""

PHASES = ("start-up", "instantiate + initialise", "steps", "writing", "close", "metrics",
          "exit", "the rest")


def timed_process(command, env, cwd) -> tuple[tuple[float, float], float, str]:
    """(wall, cpu) seconds of one process, its launch on the monotonic clock, its stdout."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    launch = time.monotonic()
    done = subprocess.run(command, env=env, cwd=cwd, capture_output=True, text=True)
    wall = time.monotonic() - launch
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, command))}: exit {done.returncode}: "
                         f"{done.stderr.strip()}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return (wall, cpu), launch, done.stdout


def run_phases(command, env, cwd) -> dict[str, tuple[float, float]]:
    """Wall and CPU seconds of each phase of one ``riser-cosim run``, and the whole."""
    whole, launch, out = timed_process(command, env, cwd)
    found = json.loads(out.splitlines()[-1])
    marks, writing, in_loop = found["marks"], found["writing"], found["in_loop"]
    wall = {"launch": launch, "end": launch + whole[0], **{k: v[0] for k, v in marks.items()}}
    cpu = {"launch": 0.0, "end": whole[1], **{k: v[1] for k, v in marks.items()}}

    def between(a, b):
        return wall[b] - wall[a], cpu[b] - cpu[a]

    loop = between("steps", "stepped")
    phases = {"start-up": between("launch", "instantiate"),
              "instantiate + initialise": between("instantiate", "initialised"),
              "steps": (loop[0] - in_loop[0], loop[1] - in_loop[1]),
              "writing": tuple(writing),
              "close": between("close", "closed"),
              "metrics": between("closed", "main"),
              "exit": between("main", "end")}
    counted = [sum(v[i] for v in phases.values()) for i in (0, 1)]
    # between the loop's end and close: the recorder's and the other observers' ends
    phases["the rest"] = (whole[0] - counted[0], whole[1] - counted[1])
    phases["whole run"] = whole
    return phases


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=7, help="repeats (fresh processes)")
    args = parser.parse_args(argv)
    # the script beside this Python (a version manager's shim on PATH runs a shell first)
    beside = Path(sys.executable).with_name("riser-cosim")
    script = str(beside) if beside.is_file() else shutil.which("riser-cosim")
    cli = [script] if script else [sys.executable, "-m", "ssp.cli"]
    python = sys.executable
    load_start = os.getloadavg()
    rows: dict[str, list] = {}
    with tempfile.TemporaryDirectory() as work:
        env = {key: value for key, value in os.environ.items()
               if key not in ("PYTHONDONTWRITEBYTECODE", "PYTHONPYCACHEPREFIX")}
        env["PYTHONPATH"] = os.pathsep.join(
            [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])
        # the FMUs are built here, so that no run times a build
        subprocess.run([*cli, "build"], env=env, cwd=ROOT, check=True, capture_output=True)
        # the native editions into a folder of their own, with their riser.ssp
        native = Path(work) / "fmus"
        subprocess.run([*cli, "build", "--native", str(native)], env=env, cwd=ROOT,
                       check=True, capture_output=True)
        native_ssp = native / "native" / "riser.ssp"
        out = Path(work) / "paper.csv"
        for repeat in range(args.repeat + 1):  # the first fills the bytecode caches
            rows.setdefault("import argparse", []).append(
                timed_process([python, "-c", "import argparse"], env, work)[0])
            rows.setdefault("riser-cosim --help", []).append(
                timed_process([*cli, "--help"], env, work)[0])
            rows.setdefault("import numpy, fmpy.fmi2", []).append(
                timed_process([python, "-c", "import numpy, fmpy.fmi2"], env, work)[0])
            phases = run_phases([python, "-c", RUN, "run", "--out", str(out)], env, work)
            for phase, value in phases.items():
                rows.setdefault(phase, []).append(value)
            phases = run_phases([python, "-c", RUN, "run", str(native_ssp), "--out", str(out)],
                                env, work)
            for phase, value in phases.items():
                rows.setdefault(f"native {phase}", []).append(value)
            if repeat == 0:
                rows.clear()

    def median(name, i):
        return statistics.median(v[i] for v in rows[name])

    def ratio(name, base, i):
        return statistics.median(a[i] / b[i] for a, b in zip(rows[name], rows[base]))

    print("load average (1, 5, 15 min): start " + " ".join(f"{x:.2f}" for x in load_start)
          + ", end " + " ".join(f"{x:.2f}" for x in os.getloadavg())
          + f" on {os.cpu_count()} CPUs")
    print(f"{args.repeat} repeats; medians, wall s / cpu s")
    for name in ("import argparse", "riser-cosim --help", "import numpy, fmpy.fmi2"):
        print(f"{name:<30} {median(name, 0):8.4f} / {median(name, 1):8.4f}")
    print("riser-cosim run, paper scenario:")
    for name in (*PHASES, "whole run"):
        print(f"  {name:<28} {median(name, 0):8.4f} / {median(name, 1):8.4f}")
    print("riser-cosim run fmus/native/riser.ssp, the same with the native editions:")
    for name in (*PHASES, "whole run"):
        print(f"  {name:<28} {median('native ' + name, 0):8.4f} / "
              f"{median('native ' + name, 1):8.4f}")
    print("ratios (median within a repeat), wall / cpu, goal:")
    for name, base, goal in (("riser-cosim --help", "import argparse", 3.0),
                             ("start-up", "import numpy, fmpy.fmi2", 1.1),
                             ("whole run", "import numpy, fmpy.fmi2", 3.0),
                             ("native whole run", "import numpy, fmpy.fmi2", 1.5)):
        label = f"{'run ' if name != 'riser-cosim --help' else ''}{name} / {base}"
        print(f"  {label:<50} {ratio(name, base, 0):6.2f} / {ratio(name, base, 1):6.2f}"
              f"   <= {goal:g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
