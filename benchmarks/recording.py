"""What recording costs: the paper scenario run with every output recorded at every step
against --interval and --record (only the connected outputs read between recorded
points), in the same process, medians of repeats.

    python -m benchmarks.recording [--repeat 5] [--interval 1.2] [--record 'plant.tip_*']
"""
from __future__ import annotations

import argparse
import os
import statistics
import time

from ssp import Settings, load_system, simulate
from ssp.riser import builds


def timed(system, settings) -> tuple[float, float]:
    wall, cpu = time.perf_counter(), time.process_time()
    simulate(system, settings)
    return time.perf_counter() - wall, time.process_time() - cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--interval", type=float, default=1.2)
    parser.add_argument("--record", default="plant.tip_*")
    args = parser.parse_args()
    system = builds.ensure_built(load_system(builds.DEFAULT_SSD,
                                             fallbacks=(builds.fmus_folder(),)))
    runs = {"every output, every step": Settings(progress=False),
            f"--interval {args.interval:g}": Settings(progress=False, interval=args.interval),
            f"--interval {args.interval:g} --record {args.record}":
                Settings(progress=False, interval=args.interval, record=(args.record,))}
    timed(system, Settings(progress=False, stop=6.0))  # warm up: imports, libraries
    results = {name: [] for name in runs}
    for _ in range(args.repeat):
        for name, settings in runs.items():
            results[name].append(timed(system, settings))
    base = statistics.median(c for _, c in results["every output, every step"])
    print(f"paper scenario, 200 s, whole runs; medians of {args.repeat}; "
          f"load average {os.getloadavg()[0]:.2f}")
    print(f"{'recording':<44} {'wall s':>8} {'cpu s':>8} {'cpu ratio':>10}")
    for name, values in results.items():
        wall = statistics.median(w for w, _ in values)
        cpu = statistics.median(c for _, c in values)
        print(f"{name:<44} {wall:8.3f} {cpu:8.3f} {cpu / base:10.2f}")


if __name__ == "__main__":
    main()
