"""Speed-up of a sweep on a two-worker Dask LocalCluster over a one-worker one.

Eight cases (effectiveness_d x gap_right_d), 30 s of simulated time each (500 steps of
0.06 s), on the paper system. Each cluster is started and warmed up (the whole sweep once,
untimed: imports, FMU loading, first-run caches) before the clock starts; then the sweep
runs ``--repeats`` times and the best time counts (timings on a shared machine only get
slower, never faster, than the work needs). Prints the times and the ratio; checks that
both clusters give the same metrics.

    python -m benchmarks.sweep [--stop 30] [--workers 2] [--repeats 3]
"""
from __future__ import annotations

import argparse
import os
import time

from ssp.riser import builds
from ssp.cosim import Settings
from ssp.riser.metrics import METRIC_COLUMNS
from ssp.description.ssd import load_system
from ssp.riser.sweep import absolute_sources, grid_cases, local_cluster, parse_grid, run_on_client

GRID = ["actuator.effectiveness_d=0.25,0.5,0.75,1", "actuator.gap_right_d=2e5,3e5"]


def timed_sweep(system, settings, cases, workers: int,
                repeats: int) -> tuple[list[float], list[dict]]:
    """(wall times of ``repeats`` sweeps, rows of the last) on a fresh LocalCluster."""
    cluster, client = local_cluster(workers)
    try:
        run_on_client(client, system, settings, cases)  # warm-up, untimed
        times = []
        for _ in range(repeats):
            started = time.perf_counter()
            rows = run_on_client(client, system, settings, cases)
            times.append(time.perf_counter() - started)
        return times, rows
    finally:
        client.close()
        cluster.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop", type=float, default=30.0, help="simulated time per case, s")
    parser.add_argument("--workers", type=int, default=2, help="workers of the faster cluster")
    parser.add_argument("--repeats", type=int, default=3, help="timed sweeps per cluster")
    args = parser.parse_args()
    system = builds.ensure_built(load_system(builds.DEFAULT_SSD,
                                             fallbacks=(builds.fmus_folder(),)),
                                 builds.stderr_say)
    system = absolute_sources(system)
    cases = grid_cases([parse_grid(text) for text in GRID])
    settings = Settings(stop=args.stop)
    times_one, rows_one = timed_sweep(system, settings, cases, 1, args.repeats)
    times_many, rows_many = timed_sweep(system, settings, cases, args.workers, args.repeats)
    one, many = min(times_one), min(times_many)
    failed = [r["error"] for r in rows_one + rows_many if r["status"] != "ok"]
    if failed:
        raise SystemExit(f"a case failed: {failed[0]}")
    same = all({m: a[m] for m in METRIC_COLUMNS} == {m: b[m] for m in METRIC_COLUMNS}
               for a, b in zip(rows_one, rows_many))
    load = os.getloadavg()[0]
    print(f"{len(cases)} cases x {args.stop:g} s simulated, {os.cpu_count()} CPUs, "
          f"load average {load:.2f} at the end")
    if load > 0.5 * (os.cpu_count() or 1) + args.workers:
        print("note: other work is running on this machine; the speed-up is understated")
    for label, best, times in (("1 worker: ", one, times_one),
                               (f"{args.workers} workers:", many, times_many)):
        print(f"{label} {best:6.2f} s (best of {', '.join(f'{t:.2f}' for t in times)})")
    print(f"speed-up of {args.workers} workers over 1: {one / many:.2f}x "
          f"(metrics identical: {'yes' if same else 'NO'})")


if __name__ == "__main__":
    main()
