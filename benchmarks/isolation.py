"""The cost of --isolate: each FMU in a worker process (ssp.cosim.isolation).

Runs the same system in-process and isolated, in each repeat and in this order, and
prints the medians over the repeats of

- the stepping time (initialisation apart) and its ratio isolated / in-process;
- the extra cost per communication step per FMU, (isolated - in-process) / (steps x FMUs):
  one round trip over the worker's socket pair per FMU and step;
- the start-up of an isolated system (workers started, FMUs loaded, initialised) against
  in-process.

Systems: ``loop`` (the integrator -> gain loop of tests/systems.py, two pythonfmu FMUs
doing almost nothing: the whole step is master and link) and ``riser`` (the paper scenario
with the built FMUs: the FMUs' own work dominates).

    python -m benchmarks.isolation [--system loop|riser] [--repeat 5] [--stop S]
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from ssp.cosim import Settings, Simulation
from ssp.description import load_system
from ssp.riser import DEFAULT_SSD, builds
from tests.systems import build_test_fmus, write_loop_ssd


def timed_run(system, settings) -> tuple[float, float, int]:
    """(start-up s, stepping s, steps) of one run."""
    started = time.perf_counter()
    with Simulation(system, settings) as sim:
        sim.initialize()
        ready = time.perf_counter()
        sim.run()
        done = time.perf_counter()
    return ready - started, done - ready, sim.n_steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--system", choices=("loop", "riser"), default="loop")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--stop", type=float, default=None)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        if args.system == "loop":
            fmus = build_test_fmus(Path(tmp) / "fmus", ("gain", "integrator"))
            system = load_system(write_loop_ssd(Path(tmp) / "sys", fmus))
            base = Settings(stop=args.stop or 20.0, step=0.001)
        else:
            system = builds.ensure_built(load_system(DEFAULT_SSD,
                                                     fallbacks=(builds.fmus_folder(),)),
                                         print)
            base = Settings(stop=args.stop or 200.0)
        n_fmus = len(system.components)
        rows = {False: [], True: []}
        for _ in range(args.repeat):
            for isolate in (False, True):
                settings = Settings(**{**base.__dict__, "isolate": isolate})
                rows[isolate].append(timed_run(system, settings))
    steps = rows[False][0][2]
    start_in, step_in = (statistics.median(r[i] for r in rows[False]) for i in (0, 1))
    start_iso, step_iso = (statistics.median(r[i] for r in rows[True]) for i in (0, 1))
    extra = statistics.median((iso[1] - own[1]) / (steps * n_fmus)
                              for iso, own in zip(rows[True], rows[False]))
    print(f"system {args.system}: {n_fmus} FMUs, {steps} steps, median of {args.repeat}")
    print(f"stepping   in-process {step_in:8.3f} s   isolated {step_iso:8.3f} s   "
          f"ratio {step_iso / step_in:6.2f}")
    print(f"per step   in-process {1e6 * step_in / steps:8.1f} us  isolated "
          f"{1e6 * step_iso / steps:8.1f} us")
    print(f"extra cost per step and FMU: {1e6 * extra:.1f} us")
    print(f"start-up   in-process {start_in:8.3f} s   isolated {start_iso:8.3f} s")


if __name__ == "__main__":
    main()
