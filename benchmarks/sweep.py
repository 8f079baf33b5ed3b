"""Sweeps: the parallel efficiency of two workers, and the memory of many cases.

Default: a 100-case sweep (effectiveness_d x gap_right_d, 10 values each) of the paper
system, ``--stop`` seconds simulated per case, on a Dask LocalCluster of one worker and
of ``--workers`` workers, started in this process. Each cluster runs the sweep once cold
(the workers import the packages and load the FMUs) and then ``--repeats`` times warm;
the best warm time counts (timings on a shared machine only get slower than the work
needs). Prints the times, the speed-up and the parallel efficiency, time(1) / (n x
time(n)) (goal: at least 0.85 for two workers), and checks that both clusters give the
same metrics.

``--memory``: the peak resident memory of ``riser-cosim sweep`` on a tiny system (the
tests' integrator/gain loop, one step of 0.06 s per case) for 1,000 and for 10,000
random cases (``--workers 0``), each in a process of its own; prints each count's ratio
to the first (the goal: within 1.10) and the growth per case between counts. With
``--riser`` the cases are those of the paper system (the riser's own FMUs,
actuator.effectiveness_d drawn in [0.3, 1), ``--stop`` 0.12 s unless given; with
``--native`` those of the native editions' ``riser.ssp``). With
``--runner-only`` the cases run no FMU: a task gives a row of metrics at once, so the
figures are those of the sweep's own machinery (the batch runner's window, the results
file, sweep.md), apart from what the engine keeps per case.

    python -m benchmarks.sweep [--stop 1.2] [--workers 2] [--repeats 2]
    python -m benchmarks.sweep --memory [--cases 1000,10000] [--riser [--native] | --runner-only]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fmus import nativebuild
from ssp.cosim import Settings
from ssp.description.ssd import load_system
from ssp.riser import builds
from ssp.riser.batch import Batch
from ssp.riser.metrics import METRIC_COLUMNS
from ssp.riser.sweep import absolute_sources, grid_cases, parse_grid, run_sweep

ROOT = Path(__file__).resolve().parents[1]
GRID = ["actuator.effectiveness_d=" + ",".join(f"{0.1 * k:.1f}" for k in range(1, 11)),
        "actuator.gap_right_d=" + ",".join(f"{v:.0f}e3" for v in range(210, 400, 20))]


def timed_sweep(system, settings, cases, workers: int, repeats: int) -> dict:
    """Seconds of the cluster start, the cold sweep and each warm sweep, the rows of the
    last sweep, on a fresh LocalCluster."""
    started = time.perf_counter()
    with Batch(workers=workers) as local:
        out = {"start": time.perf_counter() - started}
        started = time.perf_counter()
        rows = run_sweep(system, settings, cases, client=local.client)
        out["cold"] = time.perf_counter() - started
        out["warm"] = []
        for _ in range(repeats):
            started = time.perf_counter()
            rows = run_sweep(system, settings, cases, client=local.client)
            out["warm"].append(time.perf_counter() - started)
        out["rows"] = rows
        return out


def efficiency(args) -> None:
    system = builds.ensure_built(load_system(builds.DEFAULT_SSD,
                                             fallbacks=(builds.fmus_folder(),)),
                                 builds.stderr_say)
    system = absolute_sources(system)
    cases = grid_cases([parse_grid(text) for text in GRID])
    settings = Settings(stop=args.stop)
    load_start = os.getloadavg()
    results = {n: timed_sweep(system, settings, cases, n, args.repeats)
               for n in (1, args.workers)}
    rows_one, rows_many = results[1]["rows"], results[args.workers]["rows"]
    failed = [r["error"] for r in rows_one + rows_many if r["status"] != "ok"]
    if failed:
        raise SystemExit(f"a case failed: {failed[0]}")
    same = all({m: a[m] for m in METRIC_COLUMNS} == {m: b[m] for m in METRIC_COLUMNS}
               for a, b in zip(rows_one, rows_many))
    print(f"{len(cases)} cases x {args.stop:g} s simulated, {os.cpu_count()} CPUs; load "
          f"average (1, 5, 15 min) at the start " + " ".join(f"{x:.2f}" for x in load_start)
          + ", at the end " + " ".join(f"{x:.2f}" for x in os.getloadavg()))
    if os.getloadavg()[0] > 0.5 * (os.cpu_count() or 1) + args.workers:
        print("note: other work is running on this machine; times are inflated and the "
              "efficiency is understated")
    print(f"{'workers':>7} {'start s':>8} {'cold s':>8} {'warm s':>8}  (warm runs)")
    for n, r in results.items():
        warm = min(r["warm"]) if r["warm"] else r["cold"]
        print(f"{n:7d} {r['start']:8.2f} {r['cold']:8.2f} {warm:8.2f}  "
              f"({', '.join(f'{t:.2f}' for t in r['warm'])})")
    best = {n: min(r["warm"]) if r["warm"] else r["cold"] for n, r in results.items()}
    speed_up = best[1] / best[args.workers]
    print(f"speed-up of {args.workers} workers over 1 (warm): {speed_up:.2f}x; parallel "
          f"efficiency {speed_up / args.workers:.2f} (goal >= 0.85); metrics identical: "
          f"{'yes' if same else 'NO'}")


def tiny_system(folder: Path) -> Path:
    """The tests' integrator/gain loop, its FMUs built into ``folder``."""
    sys.path.insert(0, str(ROOT / "tests"))
    from systems import build_test_fmus, write_loop_ssd  # the tests' own systems

    fmus = build_test_fmus(folder / "fmus", ["integrator", "gain"])
    return write_loop_ssd(folder / "system", fmus)


def peak_rss(ssd: Path | None, cases: int, out: Path, runner_only: bool,
             stop: float = 0.12) -> tuple[float, float]:
    """(peak resident memory in MB, seconds) of one sweep command of ``cases`` cases, of
    the tiny system at ``ssd`` or (None) of the paper system for ``stop`` seconds (or,
    ``runner_only``, of :func:`runner_sweep` in a process of its own)."""
    argv = [sys.executable, "-m", "ssp.cli", "sweep", str(ssd), "--samples", str(cases),
            "--range", "gain.k=-1:-0.1", "--stop", "0.06", "--step", "0.06",
            "--workers", "0", "--no-plots", "--out", str(out)]
    if ssd is None or ssd.suffix == ".ssp":
        argv = [sys.executable, "-m", "ssp.cli", "sweep", *([str(ssd)] if ssd else []),
                "--samples", str(cases),
                "--range", "actuator.effectiveness_d=0.3:1", "--stop", f"{stop!r}",
                "--workers", "0", "--no-plots", "--no-progress", "--out", str(out)]
    if runner_only:
        argv = [sys.executable, "-m", "benchmarks.sweep", "--run-without-fmus", str(cases),
                "--cases", str(out)]
    started = time.perf_counter()
    process = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.DEVNULL,
                               env={**os.environ, "PYTHONPATH": str(ROOT)})
    _, status, usage = os.wait4(process.pid, 0)
    process.returncode = os.waitstatus_to_exitcode(status)
    if process.returncode != 0:
        raise SystemExit(f"the sweep of {cases} cases ended with {process.returncode}")
    return usage.ru_maxrss / 1024.0, time.perf_counter() - started


def _metrics(case, workdir) -> dict:
    return {name: float(case.number) for name in METRIC_COLUMNS}


def runner_sweep(cases: int, out: Path) -> None:
    """A sweep of ``cases`` cases whose task is a row of metrics, streamed as the sweep
    command streams it: the batch here, the results file, sweep.md."""
    from ssp.riser import sweep

    axes = [sweep.parse_range("gain.k=-1:-0.1")]
    all_cases = sweep.sample_cases([], axes, cases, 0)
    results = sweep.ResultsFile(out / "sweep.csv", axes)
    with Batch(workers=0) as here:
        for done in here.imap(_metrics, all_cases):
            results.add(done.task, sweep.case_row(done))
    sweep.finish_results(results, all_cases, axes, plots=False)


def memory(args) -> None:
    counts = [int(text) for text in args.cases.split(",")]
    stop = args.stop if args.stop_given else 0.12
    with tempfile.TemporaryDirectory(prefix="sweep_memory_") as folder:
        ssd = None if args.riser else tiny_system(Path(folder))
        if args.riser and args.native:
            ssd = nativebuild.folder() / builds.ARCHIVE_NAME
            if not ssd.is_file():
                builds.build_native(None, 2, builds.stderr_say)
        elif args.riser:
            builds.ensure_built(load_system(builds.DEFAULT_SSD,
                                            fallbacks=(builds.fmus_folder(),)),
                                builds.stderr_say)
        figures = {n: peak_rss(ssd, n, Path(folder) / f"out{n}", args.runner_only, stop)
                   for n in counts}
    what = (f"the paper system{' (native editions)' if args.native else ''}, {stop:g} s "
            "per case" if args.riser else
            "no FMU" if args.runner_only else "the integrator/gain loop, one 0.06 s step")
    print(f"peak RSS of a sweep here (--workers 0), {what}, each count in a process of "
          f"its own:")
    base_n, (base, _) = counts[0], figures[counts[0]]
    previous = None
    for n, (mb, seconds) in figures.items():
        growth = ("" if previous is None else
                  f", {(mb - previous[1]) / (n - previous[0]):.4f} MB/case since {previous[0]}")
        print(f"{n:7d} cases: peak RSS {mb:7.1f} MB, {seconds:7.1f} s, "
              f"{mb / base:.3f} x the {base_n}-case sweep{growth}")
        previous = (n, mb)
    low, high = counts[0], counts[-1]
    print(f"peak RSS of {high} cases over {low}: {figures[high][0] / figures[low][0]:.3f} "
          f"(goal <= 1.10)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop", type=float, default=None,
                        help="simulated time per case, s (1.2; --memory --riser: 0.12)")
    parser.add_argument("--workers", type=int, default=2, help="workers of the faster cluster")
    parser.add_argument("--repeats", type=int, default=2, help="warm sweeps per cluster")
    parser.add_argument("--memory", action="store_true",
                        help="peak memory of many short cases instead")
    parser.add_argument("--cases", default="1000,10000",
                        help="--memory: the case counts, comma-separated")
    parser.add_argument("--runner-only", action="store_true",
                        help="--memory: cases that run no FMU (the sweep's own memory)")
    parser.add_argument("--riser", action="store_true",
                        help="--memory: cases of the paper system (the riser's FMUs)")
    parser.add_argument("--native", action="store_true",
                        help="--memory --riser: the native editions' riser.ssp")
    parser.add_argument("--run-without-fmus", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    args.stop_given = args.stop is not None
    if args.stop is None:
        args.stop = 1.2
    if args.run_without_fmus:
        runner_sweep(args.run_without_fmus, Path(args.cases))
    elif args.memory:
        memory(args)
    else:
        efficiency(args)


if __name__ == "__main__":
    main()
