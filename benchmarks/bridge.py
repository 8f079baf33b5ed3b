"""The fixed cost of one FMI call into a pythonfmu FMU (its C++/Python bridge).

A trivial FMU (``integrator`` of tests/fmus: y <- y + h u) and the plant FMU are loaded
with fmpy. Per call, median over ``--repeat`` rounds of ``--calls`` calls:

- ``fmpy``: through fmpy's FMU2Slave method (its Python wrapper checks the status);
- ``ctypes``: the same C function called directly through ctypes;
- ``python``: the slave's Python method on an instance made in this process (the work
  the bridge wraps).

``ctypes - python`` is the bridge: GIL, argument lists built in C++, the method lookup
and call, and the log-buffer check pythonfmu makes after every call. ``fmpy - ctypes`` is
fmpy's wrapper, which our master does not pay (it calls through ctypes). The master makes
nine such calls per communication step for the riser system (set inputs, doStep, get
outputs for three FMUs).

    python -m benchmarks.bridge [--calls 20000] [--repeat 5]
"""
from __future__ import annotations

import argparse
import ctypes
import importlib
import statistics
import sys
import tempfile
import time
from pathlib import Path


from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2ValueReference

from ssp.riser import builds
from tests.systems import build_test_fmus


def per_call(fn, calls: int, repeat: int) -> float:
    """Median µs per call of fn()."""
    rounds = []
    for _ in range(repeat):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        rounds.append((time.perf_counter() - start) / calls * 1e6)
    return statistics.median(rounds)


def load(path: Path, name: str):
    md = read_model_description(str(path), validate=False)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    return md, slave


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--calls", type=int, default=20000)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args(argv)
    n, r = args.calls, args.repeat

    tmp = Path(tempfile.mkdtemp(prefix="bench_bridge_"))
    trivial = build_test_fmus(tmp / "fmus")["integrator"]
    plant_fmu = builds.ensure_fmu(builds.fmus_folder() / "riser_plant.fmu")

    rows = []
    md, fmu = load(trivial, "trivial")
    c = fmu.component
    vr = {v.name: v.valueReference for v in md.modelVariables}
    one = (fmi2ValueReference * 1)(vr["y"])
    value = (ctypes.c_double * 1)()
    raw_step, raw_get = fmu.dll.fmi2DoStep, fmu.dll.fmi2GetReal
    # the same slave class, in this process (build_test_fmus put its folder on sys.path,
    # as the FMU has it beside the workaround module)
    local = importlib.import_module("integrator").integrator(instance_name="local")
    local.exit_initialization_mode()
    rows.append(("trivial doStep",
                 per_call(lambda: fmu.fmi2DoStep(c, 0.0, 1e-9, 1), n, r),
                 per_call(lambda: raw_step(c, 0.0, 1e-9, 1), n, r),
                 per_call(lambda: local.do_step(0.0, 1e-9), n, r)))
    rows.append(("trivial getReal(1)",
                 per_call(lambda: fmu.fmi2GetReal(c, one, 1, value), n, r),
                 per_call(lambda: raw_get(c, one, 1, value), n, r),
                 per_call(lambda: local.get_real([vr["y"]]), n, r)))

    md, plant = load(plant_fmu, "plant")
    c = plant.component
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    vrs = (fmi2ValueReference * len(outs))(*outs)
    values = (ctypes.c_double * len(outs))()
    raw_get = plant.dll.fmi2GetReal
    sys.path[:0] = [str(Path(builds.__file__).resolve().parent.parent / "fmus")]
    from plant_slave import riser_plant

    local = riser_plant(instance_name="local")
    local.exit_initialization_mode()
    rows.append((f"plant getReal({len(outs)})",
                 per_call(lambda: plant.fmi2GetReal(c, vrs, len(outs), values), n, r),
                 per_call(lambda: raw_get(c, vrs, len(outs), values), n, r),
                 per_call(lambda: local.get_real(outs), n, r)))

    print(f"µs per call, medians of {r} x {n} calls")
    print(f"{'call':<20} {'fmpy':>7} {'ctypes':>7} {'python':>7} {'bridge':>7} {'fmpy wrap':>9}")
    for name, f, ct, py in rows:
        print(f"{name:<20} {f:7.2f} {ct:7.2f} {py:7.2f} {ct - py:7.2f} {f - ct:9.2f}")
    bridge = statistics.mean(ct - py for _, _, ct, py in rows[:2])
    print(f"bridge cost per call (trivial FMU, mean of doStep and getReal): {bridge:.1f} µs; "
          f"nine calls per riser step: {9 * bridge:.0f} µs, "
          f"{9 * bridge * 3333 / 1e6:.2f} s per 200 s run of 3333 steps")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
