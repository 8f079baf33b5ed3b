"""The first co-simulation in a fresh process against the next ones in the same process.

What a user of ``riser-cosim run`` waits for includes what a benchmark that repeats runs
in one process never sees again: importing the packages, and the first instantiation of
each FMU, which imports its Python modules (numpy, the cores, pythonfmu) and loads its
compiled kernels. Each of ``--repeat`` fresh processes (``python -c``, this interpreter)
imports the master, then runs the paper scenario ``--runs`` times (whole runs:
construct, instantiate + initialise, step, close, as benchmarks.cosim times them).
Printed: medians over the processes, wall and CPU seconds of the imports and of each
phase, for the first run and for the last (the steady state), and the load average.

    python -m benchmarks.startup [--repeat 5] [--runs 3]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

CHILD = """
import json, sys, time
w0, c0 = time.perf_counter(), time.process_time()
from benchmarks.cosim import run_master
from ssp.cosim import Settings
from ssp.description import load_system
from ssp.riser import builds
imports = (time.perf_counter() - w0, time.process_time() - c0)
system = load_system(builds.DEFAULT_SSD, fallbacks=(builds.fmus_folder(),))
runs = []
for _ in range({runs}):
    _, _, phases, _ = run_master(system, Settings(progress=False))
    runs.append(phases)
print(json.dumps({{"imports": imports, "runs": runs}}))
"""

PHASES = ("construct", "instantiate + initialise", "step", "close")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=5, help="fresh processes")
    parser.add_argument("--runs", type=int, default=3, help="whole runs per process")
    args = parser.parse_args(argv)
    root = Path(__file__).resolve().parent.parent
    # the FMUs are built once here, so that no child times a build
    subprocess.run([sys.executable, "-c", "from ssp.riser import builds; from "
                    "ssp.description import load_system; builds.ensure_built(load_system("
                    "builds.DEFAULT_SSD, fallbacks=(builds.fmus_folder(),)))"],
                   cwd=root, check=True)
    load_start = os.getloadavg()
    results = []
    for _ in range(args.repeat):
        done = subprocess.run([sys.executable, "-c", CHILD.format(runs=args.runs)],
                              cwd=root, capture_output=True, text=True, check=True)
        results.append(json.loads(done.stdout.splitlines()[-1]))

    def med(values):
        return [statistics.median(v[i] for v in values) for i in (0, 1)]

    print("load average (1, 5, 15 min): start " + " ".join(f"{x:.2f}" for x in load_start)
          + ", end " + " ".join(f"{x:.2f}" for x in os.getloadavg())
          + f" on {os.cpu_count()} CPUs")
    print(f"paper scenario, {args.repeat} fresh processes x {args.runs} whole runs; medians, "
          "wall s / cpu s")
    imports = med([r["imports"] for r in results])
    print(f"{'imports of the master':<28} {imports[0]:8.4f} / {imports[1]:8.4f}")
    print(f"{'phase':<28} {'first run':>19} {'run ' + str(args.runs):>19}")
    totals = {0: [0.0, 0.0], -1: [0.0, 0.0]}
    for phase in PHASES:
        cells = []
        for which in (0, -1):
            wall, cpu = med([r["runs"][which][phase] for r in results])
            totals[which][0] += wall
            totals[which][1] += cpu
            cells.append(f"{wall:8.4f} / {cpu:8.4f}")
        print(f"{phase:<28} {cells[0]:>19} {cells[1]:>19}")
    print(f"{'whole run':<28} {totals[0][0]:8.4f} / {totals[0][1]:8.4f} "
          f"{totals[-1][0]:8.4f} / {totals[-1][1]:8.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
