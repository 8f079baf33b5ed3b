"""What the parts of a run of the paper scenario cost, outside the FMUs' stepping.

Per communication step (timeit, best of 5): the master's finiteness check of the three
units' outputs, its gathering of their inputs, the recorder's row copy, and one dot
product over the whole signal vector (a check once per step instead of once per unit);
the slaves' FMI calls in-process (``set_real``, ``do_step``, ``get_real`` of the master's
value references, no pythonfmu binary) against their cores' step and output write.
Per run (medians of 5): the communication points, reading the model descriptions,
unzipping and deleting the three FMUs, and instantiating and initialising the three slave
classes in-process. It reads the execution's units (``Simulation.units``) and calls
``Simulation.check_finite`` and ``Recorder.step_complete`` as the run does. Wall and
CPU, with the load average.

    python -m benchmarks.master_costs
"""
from __future__ import annotations

import os
import shutil
import statistics
import time
import timeit

import fmpy
import numpy as np

from benchmarks.cosim import in_process_cores, in_process_slaves
from ssp.cosim import Settings, Simulation
from ssp.cosim.settings import experiment_times
from ssp.cosim.timeline import communication_points
from ssp.description import load_system, read_interfaces
from ssp.riser import builds

N = 20000


def per_call(stmt: str, glob: dict, number: int = N) -> float:
    """Best of 5 timeit runs, µs per execution of ``stmt``."""
    return min(timeit.repeat(stmt, globals=glob, number=number, repeat=5)) / number * 1e6


def per_run(action, repeat: int = 5) -> tuple[float, float]:
    """Medians of (wall, cpu) in ms of ``action()``."""
    out = []
    for _ in range(repeat):
        wall, cpu = time.perf_counter(), time.process_time()
        action()
        out.append((time.perf_counter() - wall, time.process_time() - cpu))
    return tuple(1e3 * statistics.median(x[i] for x in out) for i in (0, 1))


def main() -> int:
    load_start = os.getloadavg()
    system = builds.ensure_built(load_system(builds.DEFAULT_SSD,
                                             fallbacks=(builds.fmus_folder(),)))
    settings = Settings(progress=False)
    lines = []
    with Simulation(system, settings) as sim:
        sim.initialize()
        recorder = sim.run()
        units = list(sim.units.values())
        y, zeros = sim.y, np.zeros(len(sim.y))
        glob = dict(sim=sim, units=units, rec=recorder, y=y, zeros=zeros)
        lines.append(("master: check_finite of the 3 units", per_call(
            "for u in units: sim.check_finite(u, 1.0, 1.0)", glob)))
        lines.append(("master: one dot over the signal vector", per_call(
            "y.dot(zeros)", glob)))
        lines.append(("master: gather the inputs of the 3 units", per_call(
            "for u in units: u.y.take(u.in_src, out=u.u)", glob)))
        lines.append(("master: recorder row copy (and rows reset)", per_call(
            "rec.rows = 1; rec.step_complete(5, 0.3)", glob)))
        connected = {u.name: len({c.start_connector for c in sim.system.connections
                                  if c.start_element == u.name}) for u in units}
        slaves = in_process_slaves(sim)
        for slave, vin, vout in slaves:
            g = dict(s=slave, vin=vin, vout=vout, u=[0.0] * len(vin))
            name = slave.instance_name
            if vin:
                lines.append((f"{name}: set_real of {len(vin)} inputs",
                              per_call("s.set_real(vin, u)", g)))
            lines.append((f"{name}: do_step", per_call("s.do_step(1.0, 0.06)", g, 5000)))
            lines.append((f"{name}: get_real of {len(vout)} outputs "
                          f"({connected[name]} connected)", per_call("s.get_real(vout)", g)))
        plant, actuator, controller = in_process_cores(sim)
        g = dict(plant=plant, actuator=actuator, controller=controller, meas=np.zeros(12),
                 z=np.zeros(3), y30=np.zeros(30), y6=np.zeros(6), y49=np.zeros(49))
        for label, stmt in (
                ("controller core: step + write_outputs",
                 "controller.step(1.0, 0.06, meas); controller.write_outputs(y30)"),
                ("actuator core: step + write_outputs",
                 "actuator.step(z, 0.06, t_start=1.0); actuator.write_outputs(y6)"),
                ("plant core: step + outputs", "plant.step(z, 0.06); plant.outputs(y49)")):
            lines.append((label, per_call(stmt, g, 5000)))
    t0, _, h, n = experiment_times(system, settings)
    runs = [("communication points", lambda: communication_points(t0, h, n)),
            ("read the 3 model descriptions", lambda: read_interfaces(system))]
    folders: list[str] = []
    runs.append(("unzip the 3 FMUs", lambda: folders.extend(
        fmpy.extract(str(c.source)) for c in system.components)))

    def delete():
        for folder in folders[:3]:
            shutil.rmtree(folder)
        del folders[:3]
    runs.append(("delete the 3 unzipped FMUs", delete))

    with Simulation(system, settings) as sim:
        def start_slaves():
            in_process_slaves(sim)
        runs.append(("instantiate + initialise the 3 slave classes", start_slaves))
        timed = [(label, per_run(action)) for label, action in runs]
    for folder in folders:
        shutil.rmtree(folder, ignore_errors=True)
    print("load average (1, 5, 15 min): start " + " ".join(f"{x:.2f}" for x in load_start)
          + ", end " + " ".join(f"{x:.2f}" for x in os.getloadavg())
          + f" on {os.cpu_count()} CPUs")
    print("per communication step, us (timeit, best of 5):")
    for label, value in lines:
        print(f"  {label:<52} {value:7.2f}")
    print("per run, ms (medians of 5, wall / cpu):")
    for label, (wall, cpu) in timed:
        print(f"  {label:<52} {wall:7.2f} / {cpu:7.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
