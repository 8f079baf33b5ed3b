"""The plant core against a plain C implementation of the same explicit scheme.

``benchmarks/plant_reference.c`` is the riser model and velocity Verlet scheme of
plant/riser.py (integrator 0) written the direct way in C, with its own main; this script
compiles it with the system C compiler (-O3, no -march, as ckernel compiles the kernels)
into a temporary folder and, for each grid (``--segments``), runs the paper scenario
without control for ``--stop`` seconds at h = 0.06 s, the 49 outputs read after every
step, as:

1. ``plain C``: the reference program (its own clock around the stepping);
2. ``core, kernel 1``: RiserModel with the compiled kernel (the default), step + outputs;
3. ``core, kernel 0``: the same with the numpy reference path.

Printed per grid: wall and CPU seconds (medians of ``--repeat``; the numpy path
``--numpy-repeat`` times), the ratio of each to plain C (goal: kernel 1 within 3x), and
the largest difference of the final outputs from plain C relative to their largest
entry (the two agree to rounding: another order of the same operations). The machine's
load average is printed before and after: on a shared machine wall time is inflated,
CPU time much less.

    python -m benchmarks.plant_reference [--segments 20 100 500] [--stop 200] [--repeat 5]
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import ckernel
from plant import EXPLICIT, RiserModel, RiserParameters

SOURCE = Path(__file__).resolve().parent / "plant_reference.c"
FLAGS = ("-O3", "-std=c99")


def load_average() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def compile_reference(folder: Path) -> Path:
    cc = ckernel.compiler()
    if cc is None:
        raise SystemExit("benchmarks.plant_reference: no C compiler (cc, gcc, clang or $CC)")
    target = folder / "plant_reference"
    subprocess.run([*cc.split(), *FLAGS, "-o", str(target), str(SOURCE), "-lm"], check=True)
    return target


def run_reference(program: Path, n: int, stop: float, h: float,
                  repeat: int) -> tuple[list[tuple[float, float]], np.ndarray]:
    """[(wall, cpu)] of each repeat and the final outputs of the plain C program."""
    done = subprocess.run([str(program), str(n), repr(stop), repr(h), str(repeat)],
                          capture_output=True, text=True, check=True)
    lines = done.stdout.splitlines()
    times = [(float(a), float(b)) for a, b, _ in (line.split() for line in lines[:-1])]
    final = np.array([float(x) for x in lines[-1].split()[1:]])
    return times, final


def run_core(n: int, stop: float, h: float, kernel: int) -> tuple[float, float, np.ndarray]:
    """(wall, cpu, final outputs) of the plant core stepped as the FMU steps it."""
    model = RiserModel(RiserParameters(n_segments=n, integrator=EXPLICIT, kernel=kernel))
    assert model.kernel_in_use == ("compiled" if kernel else "numpy"), model.kernel_note
    force = np.zeros(3)
    out = np.zeros(len(model.outputs()))
    n_steps = int(round(stop / h))
    wall0, cpu0 = time.perf_counter(), time.process_time()
    for _ in range(n_steps):
        model.step(force, h)
        model.outputs(out)
    return time.perf_counter() - wall0, time.process_time() - cpu0, out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--segments", type=int, nargs="+", default=[20, 100, 500])
    parser.add_argument("--stop", type=float, default=200.0)
    parser.add_argument("--step", type=float, default=0.06)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--numpy-repeat", type=int, default=1,
                        help="repeats of the numpy path (slow at fine grids; 0 = skip it)")
    args = parser.parse_args(argv)
    print(f"load average (1, 5, 15 min) at the start: {load_average()}")
    print(f"paper scenario without control, explicit scheme, {args.stop:g} s at "
          f"h = {args.step:g} s; medians of {args.repeat} (numpy: {args.numpy_repeat})")
    print(f"{'segments':>8} {'run':<15} {'wall s':>8} {'cpu s':>8} {'wall/C':>7} "
          f"{'cpu/C':>7} {'max rel diff':>12}")
    with tempfile.TemporaryDirectory(prefix="plant_reference_") as tmp:
        program = compile_reference(Path(tmp))
        for n in args.segments:
            c_times, c_final = run_reference(program, n, args.stop, args.step, args.repeat)
            rows = {"plain C": (c_times, c_final)}
            for kernel, repeat in ((1, args.repeat), (0, args.numpy_repeat)):
                runs = [run_core(n, args.stop, args.step, kernel) for _ in range(repeat)]
                if runs:
                    rows[f"core, kernel {kernel}"] = ([r[:2] for r in runs], runs[-1][2])
            base = [statistics.median(t[i] for t in c_times) for i in (0, 1)]
            scale = np.abs(c_final).max()
            for name, (times, final) in rows.items():
                wall = statistics.median(t[0] for t in times)
                cpu = statistics.median(t[1] for t in times)
                diff = float(np.abs(final - c_final).max() / scale)
                print(f"{n:8d} {name:<15} {wall:8.4f} {cpu:8.4f} {wall / base[0]:7.2f} "
                      f"{cpu / base[1]:7.2f} {diff:12.2e}")
    print(f"load average (1, 5, 15 min) at the end: {load_average()} "
          f"on {os.cpu_count()} CPUs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
