"""How the plant's cost grows with the grid, 50 to 800 segments, for each integrator.

The paper scenario without control (the plant core alone, outputs read every step) runs
``--stop`` seconds at h = 0.06 s for each segment count. Printed per run (median of
``--repeat``): the internal step, CPU and wall seconds, the cost relative to the first
grid against the segment ratio, and the growth exponent p of cost ~ N^p between
consecutive grids (p = 1 is linear). The explicit integrator's step falls like dz (wave
speed); the IMEX one's is set by accuracy (``implicit_step``) until the explicit
nonlinear remainder's limit, about 9 times the wave-speed limit here, takes over.

    python -m benchmarks.finegrid [--segments 50 100 200 400 800] [--stop 200]
                                  [--integrators imex explicit] [--repeat 3]
"""
from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from plant import EXPLICIT, IMEX, RiserModel, RiserParameters

INTEGRATORS = {"imex": IMEX, "explicit": EXPLICIT}


def run(n: int, integrator: int, stop: float, h: float) -> tuple[float, float, float]:
    model = RiserModel(RiserParameters(n_segments=n, integrator=integrator))
    force = np.zeros(3)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    dts = []
    for _ in range(int(round(stop / h))):
        model.step(force, h)
        model.outputs()
        dts.append(model.dt_last)
    return time.perf_counter() - wall0, time.process_time() - cpu0, min(dts)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--segments", type=int, nargs="+", default=[50, 100, 200, 400, 800])
    parser.add_argument("--stop", type=float, default=200.0)
    parser.add_argument("--step", type=float, default=0.06)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--integrators", nargs="+", default=["imex", "explicit"],
                        choices=list(INTEGRATORS))
    args = parser.parse_args(argv)
    print(f"paper scenario without control, {args.stop:g} s at h = {args.step:g} s, "
          f"medians of {args.repeat}")
    for name in args.integrators:
        print(f"\n{name}:")
        print(f"{'segments':>8} {'min dt (s)':>10} {'wall s':>8} {'cpu s':>8} "
              f"{'cost/first':>10} {'N/first':>8} {'exponent':>8}")
        first = prev = None
        for n in args.segments:
            runs = [run(n, INTEGRATORS[name], args.stop, args.step) for _ in range(args.repeat)]
            wall = statistics.median(r[0] for r in runs)
            cpu = statistics.median(r[1] for r in runs)
            dt = runs[0][2]
            if first is None:
                first = (n, cpu)
            exponent = "" if prev is None else \
                f"{math.log(cpu / prev[1]) / math.log(n / prev[0]):8.2f}"
            print(f"{n:8d} {dt:10.5f} {wall:8.3f} {cpu:8.3f} {cpu / first[1]:10.2f} "
                  f"{n / first[0]:8.0f} {exponent:>8}")
            prev = (n, cpu)
        overall = math.log(prev[1] / first[1]) / math.log(prev[0] / first[0])
        print(f"overall exponent {first[0]} -> {prev[0]} segments: {overall:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
