"""How the plant's cost grows with the grid, 50 to 800 segments, for each integrator.

The paper scenario without control (the plant core alone, outputs read every step) runs
``--stop`` seconds at h = 0.06 s for each segment count and each fast path
(``--kernels``: 1 the compiled kernel, 0 the numpy reference). Printed per run (median of
``--repeat``): the internal step, CPU and wall seconds, the cost relative to the first
grid against the segment ratio, the growth exponent p of cost ~ N^p between
consecutive grids (p = 1 is linear) and, in the second block, the speed-up of kernel 1
over kernel 0 (CPU).
The load average is printed before and after. The explicit integrator's step falls like dz (wave
speed); the IMEX one's is set by accuracy (``implicit_step``) until the explicit
nonlinear remainder's limit, about 9 times the wave-speed limit here, takes over.

    python -m benchmarks.finegrid [--segments 50 100 200 400 800] [--stop 200]
                                  [--integrators imex explicit] [--repeat 3] [--kernels 1 0]
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import time

import numpy as np

from plant import EXPLICIT, IMEX, RiserModel, RiserParameters

INTEGRATORS = {"imex": IMEX, "explicit": EXPLICIT}


def load_average() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def run(n: int, integrator: int, stop: float, h: float,
        kernel: int) -> tuple[float, float, float]:
    model = RiserModel(RiserParameters(n_segments=n, integrator=integrator, kernel=kernel))
    assert model.kernel_in_use == ("numpy", "compiled")[kernel], model.kernel_note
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
    parser.add_argument("--kernels", type=int, nargs="+", default=[1, 0], choices=[0, 1])
    args = parser.parse_args(argv)
    print(f"load average (1, 5, 15 min) at the start: {load_average()}")
    print(f"paper scenario without control, {args.stop:g} s at h = {args.step:g} s, "
          f"medians of {args.repeat}")
    for name in args.integrators:
        cpus: dict[tuple[int, int], float] = {}
        for kernel in args.kernels:
            print(f"\n{name}, kernel {kernel}:")
            print(f"{'segments':>8} {'min dt (s)':>10} {'wall s':>8} {'cpu s':>8} "
                  f"{'cost/first':>10} {'N/first':>8} {'exponent':>8} {'k0/k1':>6}")
            first = prev = None
            for n in args.segments:
                runs = [run(n, INTEGRATORS[name], args.stop, args.step, kernel)
                        for _ in range(args.repeat)]
                wall = statistics.median(r[0] for r in runs)
                cpu = cpus[(kernel, n)] = statistics.median(r[1] for r in runs)
                dt = runs[0][2]
                if first is None:
                    first = (n, cpu)
                exponent = "" if prev is None else \
                    f"{math.log(cpu / prev[1]) / math.log(n / prev[0]):8.2f}"
                both = (0, n) in cpus and (1, n) in cpus
                speedup = f"{cpus[(0, n)] / cpus[(1, n)]:6.1f}" if both else ""
                print(f"{n:8d} {dt:10.5f} {wall:8.3f} {cpu:8.3f} {cpu / first[1]:10.2f} "
                      f"{n / first[0]:8.0f} {exponent:>8} {speedup:>6}")
                prev = (n, cpu)
            if prev[0] != first[0]:
                overall = math.log(prev[1] / first[1]) / math.log(prev[0] / first[0])
                print(f"overall exponent {first[0]} -> {prev[0]} segments: {overall:.2f}")
    print(f"\nload average (1, 5, 15 min) at the end: {load_average()} on {os.cpu_count()} CPUs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
