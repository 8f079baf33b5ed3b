"""The riser plant core alone: internal steps per second and the real-time factor.

For 20, 100 and 500 segments (``--segments``), each integrator and each fast path
(``--kernels``: 1 the compiled kernel, 0 the numpy reference), the paper scenario (Gamma,
Theta, current, 4 m initial offset, no control force) is stepped for ``--stop`` seconds
(200) at the communication step 0.06 s, with ``outputs()`` read after every step as the
FMU does. Printed per run (medians of ``--repeat``, CPU and wall): the internal step,
internal steps per second of CPU, the real-time factor (simulated / wall time), the ratio
of each run's CPU time to the first run's of its grid, and the speed-up of kernel 1 over
kernel 0 (CPU). The load average is printed before and after.

    python -m benchmarks.plant_core [--segments 20 100 500] [--stop 200] [--repeat 3]
                                    [--kernels 1 0]
"""
from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np


from plant import EXPLICIT, IMEX, RiserModel, RiserParameters

RUNS = {
    "explicit": dict(integrator=EXPLICIT),
    "imex": dict(integrator=IMEX),
    "imex 0.06": dict(integrator=IMEX, implicit_step=0.06),
}


def load_average() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def timed_run(n_segments: int, stop: float, h: float, **params) -> dict:
    model = RiserModel(RiserParameters(n_segments=n_segments, **params))
    assert model.kernel_in_use == ("numpy", "compiled")[params["kernel"]], model.kernel_note
    force = np.zeros(3)
    n_steps = int(round(stop / h))
    internal = 0
    wall0, cpu0 = time.perf_counter(), time.process_time()
    for _ in range(n_steps):
        model.step(force, h)
        model.outputs()
        internal += round(h / model.dt_last)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    tip = float(np.abs(model.tip()[:2]).max())
    return dict(wall=wall, cpu=cpu, internal=internal, dt=model.dt_last, tip=tip)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--segments", type=int, nargs="+", default=[20, 100, 500])
    parser.add_argument("--stop", type=float, default=200.0)
    parser.add_argument("--step", type=float, default=0.06)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--runs", nargs="+", default=list(RUNS), choices=list(RUNS))
    parser.add_argument("--kernels", type=int, nargs="+", default=[1, 0], choices=[0, 1])
    args = parser.parse_args(argv)
    print(f"load average (1, 5, 15 min) at the start: {load_average()}")
    print(f"paper scenario without control, {args.stop:g} s at h = {args.step:g} s, "
          f"medians of {args.repeat}")
    print(f"{'segments':>8} {'integrator':<10} {'kernel':>6} {'dt (s)':>9} {'steps':>8} "
          f"{'steps/s':>9} {'wall s':>8} {'cpu s':>8} {'RTF':>8} {'/first':>7} {'k0/k1':>7}")
    for n in args.segments:
        med = {}
        for _ in range(args.repeat):
            for name in args.runs:
                for kernel in args.kernels:
                    r = timed_run(n, args.stop, args.step, kernel=kernel, **RUNS[name])
                    med.setdefault((name, kernel), []).append(r)
        cpu = {key: statistics.median(r["cpu"] for r in rs) for key, rs in med.items()}
        base = cpu[(args.runs[0], args.kernels[0])]
        for (name, kernel), rs in med.items():
            wall = statistics.median(r["wall"] for r in rs)
            r = rs[0]
            speedup = ""
            if kernel == 1 and (name, 0) in cpu:
                speedup = f"{cpu[(name, 0)] / cpu[(name, 1)]:7.1f}"
            print(f"{n:8d} {name:<10} {kernel:6d} {r['dt']:9.5f} {r['internal']:8d} "
                  f"{r['internal'] / cpu[(name, kernel)]:9.0f} {wall:8.3f} "
                  f"{cpu[(name, kernel)]:8.3f} {args.stop / wall:8.1f} "
                  f"{cpu[(name, kernel)] / base:7.2f} {speedup:>7}")
    print(f"load average (1, 5, 15 min) at the end: {load_average()} on {os.cpu_count()} CPUs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
