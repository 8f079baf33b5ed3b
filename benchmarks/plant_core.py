"""The riser plant core alone: internal steps per second and the real-time factor.

For 20, 100 and 500 segments (``--segments``) and each integrator, the paper scenario
(Gamma, Theta, current, 4 m initial offset, no control force) is stepped for ``--stop``
seconds (200) at the communication step 0.06 s, with ``outputs()`` read after every step
as the FMU does. Printed per run (medians of ``--repeat``): the internal step, internal
steps per second of CPU, the real-time factor (simulated / wall time) and the ratio of
each integrator's time to the explicit one's in the same process.

    python -m benchmarks.plant_core [--segments 20 100 500] [--stop 200] [--repeat 3]
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np


from plant import EXPLICIT, IMEX, RiserModel, RiserParameters

RUNS = {
    "explicit": dict(integrator=EXPLICIT),
    "imex": dict(integrator=IMEX),
    "imex 0.06": dict(integrator=IMEX, implicit_step=0.06),
}


def timed_run(n_segments: int, stop: float, h: float, **params) -> dict:
    model = RiserModel(RiserParameters(n_segments=n_segments, **params))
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
    args = parser.parse_args(argv)
    print(f"paper scenario without control, {args.stop:g} s at h = {args.step:g} s, "
          f"medians of {args.repeat}")
    print(f"{'segments':>8} {'integrator':<10} {'dt (s)':>9} {'steps':>8} {'steps/s':>9} "
          f"{'wall s':>8} {'cpu s':>8} {'RTF':>8} {'/explicit':>9}")
    for n in args.segments:
        med = {}
        for _ in range(args.repeat):
            for name in args.runs:
                r = timed_run(n, args.stop, args.step, **RUNS[name])
                med.setdefault(name, []).append(r)
        base = statistics.median(r["wall"] for r in med[args.runs[0]])
        for name in args.runs:
            rs = med[name]
            wall = statistics.median(r["wall"] for r in rs)
            cpu = statistics.median(r["cpu"] for r in rs)
            r = rs[0]
            print(f"{n:8d} {name:<10} {r['dt']:9.5f} {r['internal']:8d} "
                  f"{r['internal'] / cpu:9.0f} {wall:8.3f} {cpu:8.3f} "
                  f"{args.stop / wall:8.1f} {wall / base:9.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
