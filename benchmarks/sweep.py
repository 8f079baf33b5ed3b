"""Speed-up of a sweep on a two-worker Dask LocalCluster over a one-worker one.

By default eight cases (effectiveness_d x gap_right_d), 30 s of simulated time each (500
steps of 0.06 s), on the paper system. ``--goal``: the sweep of the speed goal, 100 cases
(effectiveness_d x gap_right_d, 10 values each) of the whole paper scenario (200 s).

Each cluster is started (timed), then the sweep runs once cold (timed: the workers import
the packages and load the FMUs; cluster start plus this first sweep is what a user of
``riser-cosim sweep`` waits for), then ``--repeats`` times warm; the best warm time counts
as the sweep's cost (timings on a shared machine only get slower, never faster, than the
work needs). Prints the times, the CPU seconds of this process, the ratio of the workers,
the load average, and checks that both clusters give the same metrics.

    python -m benchmarks.sweep [--stop 30] [--workers 2] [--repeats 3] [--goal]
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
GOAL_GRID = ["actuator.effectiveness_d=" + ",".join(f"{0.1 * k:.1f}" for k in range(1, 11)),
             "actuator.gap_right_d=" + ",".join(f"{v:.0f}e3" for v in range(210, 400, 20))]


def timed_sweep(system, settings, cases, workers: int, repeats: int) -> dict:
    """Seconds of the cluster start, the cold sweep and each warm sweep, the rows of the
    last sweep, on a fresh LocalCluster."""
    started = time.perf_counter()
    cluster, client = local_cluster(workers)
    try:
        out = {"start": time.perf_counter() - started}
        started = time.perf_counter()
        rows = run_on_client(client, system, settings, cases)
        out["cold"] = time.perf_counter() - started
        out["warm"] = []
        for _ in range(repeats):
            started = time.perf_counter()
            rows = run_on_client(client, system, settings, cases)
            out["warm"].append(time.perf_counter() - started)
        out["rows"] = rows
        return out
    finally:
        client.close()
        cluster.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop", type=float, default=None,
                        help="simulated time per case, s (default 30; --goal: the scenario's)")
    parser.add_argument("--workers", type=int, default=2, help="workers of the faster cluster")
    parser.add_argument("--repeats", type=int, default=3, help="warm sweeps per cluster")
    parser.add_argument("--goal", action="store_true",
                        help="100 cases of the whole paper scenario (the speed goal)")
    args = parser.parse_args()
    stop = args.stop if args.stop is not None or args.goal else 30.0
    system = builds.ensure_built(load_system(builds.DEFAULT_SSD,
                                             fallbacks=(builds.fmus_folder(),)),
                                 builds.stderr_say)
    system = absolute_sources(system)
    cases = grid_cases([parse_grid(text) for text in (GOAL_GRID if args.goal else GRID)])
    settings = Settings(stop=stop)
    load_start = os.getloadavg()
    cpu0 = time.process_time()
    results = {n: timed_sweep(system, settings, cases, n, args.repeats)
               for n in (1, args.workers)}
    cpu = time.process_time() - cpu0
    rows_one, rows_many = results[1]["rows"], results[args.workers]["rows"]
    failed = [r["error"] for r in rows_one + rows_many if r["status"] != "ok"]
    if failed:
        raise SystemExit(f"a case failed: {failed[0]}")
    same = all({m: a[m] for m in METRIC_COLUMNS} == {m: b[m] for m in METRIC_COLUMNS}
               for a, b in zip(rows_one, rows_many))
    simulated = "the scenario's stop time" if stop is None else f"{stop:g} s"
    print(f"{len(cases)} cases x {simulated} simulated, {os.cpu_count()} CPUs; load average "
          f"(1, 5, 15 min) at the start " + " ".join(f"{x:.2f}" for x in load_start)
          + ", at the end " + " ".join(f"{x:.2f}" for x in os.getloadavg()))
    if os.getloadavg()[0] > 0.5 * (os.cpu_count() or 1) + args.workers:
        print("note: other work is running on this machine; times are inflated and the "
              "speed-up is understated")
    print(f"{'workers':>7} {'start s':>8} {'cold s':>8} {'start+cold':>10} {'warm s':>8}  "
          f"(warm runs)")
    for n, r in results.items():
        warm = min(r["warm"]) if r["warm"] else r["cold"]
        print(f"{n:7d} {r['start']:8.2f} {r['cold']:8.2f} {r['start'] + r['cold']:10.2f} "
              f"{warm:8.2f}  ({', '.join(f'{t:.2f}' for t in r['warm'])})")
    best = {n: min(r["warm"]) if r["warm"] else r["cold"] for n, r in results.items()}
    print(f"speed-up of {args.workers} workers over 1 (warm): {best[1] / best[args.workers]:.2f}x "
          f"(metrics identical: {'yes' if same else 'NO'}); CPU of this process (the "
          f"client): {cpu:.2f} s")
    if args.goal:
        many = results[args.workers]
        print(f"goal: {len(cases)} cases on {args.workers} workers in at most 30 s: "
              f"cold start + sweep {many['start'] + many['cold']:.1f} s, warm sweep "
              f"{best[args.workers]:.1f} s")


if __name__ == "__main__":
    main()
