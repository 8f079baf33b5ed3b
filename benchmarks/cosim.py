"""Co-simulation against in-process, and our master against libcosim (issue 6).

The paper scenario (ssp/riser/riser.ssd with paper.ssv: 200 s, step 0.06 s, 20 segments, AFFTC,
all three FMUs) is run, in each repeat and in this order, as:

1. ``in-process``: the three cores (plant, actuator, controller) called in one Python loop,
   in the master's Gauss-Seidel order, every output recorded each step: the floor;
2. ``co-simulation``: our master (ssp.cosim.Simulation, Gauss-Seidel) over the FMUs;
3. ``master, jacobi``: our master with libcosim's algorithm (Jacobi);
4. ``bare FMU calls``: the FMI calls the master makes each step (set inputs, doStep, get
   outputs), on freshly initialised instances, with nothing else: the FMU work;
   ``bare, connected``: the same, reading only the outputs a connection reads;
   ``cores alone``: the three cores' steps and output writes as the slaves make them;
5. ``slaves, no FMU``: the same calls on the three slave classes (fmus/*_slave.py)
   instantiated in this process, without pythonfmu's binary: the slaves' Python;
6. ``libcosim``: libcosimpy's fixed-step (Jacobi) execution of the same .ssd and FMUs.

Times are of the stepping only; the whole run of the co-simulation (constructing the
Simulation, instantiating and initialising the FMUs, stepping, closing: what a user
waits for) is reported apart, by phase, with the RTF over all of it (goal: 200 s in at
most 0.2 s, RTF >= 1,000). Each figure is the median over the repeats (the machine is
shared: medians, CPU time next to wall time, and the load average before and after).
The cost per step is split into the cores (in-process), the slaves' Python (slaves, no
FMU - in-process), pythonfmu's bridge (bare FMU calls - slaves, no FMU) and the master
(co-simulation - bare FMU calls). Printed: seconds, the real-time factor, µs per step,
and the ratios:

- co-simulation / in-process and the RTF of the stepping and of the whole run;
- master overhead per step = (master, jacobi) - (bare FMU calls), against libcosim's
  overhead = libcosim - (bare FMU calls), each the median of the differences within a
  repeat; libcosim reads only the connected outputs, so its bare FMU work is at most ours
  and its overhead estimate errs on the small side (goal: ours <= 0.5 x libcosim's);
- the same comparison on a trivial system (the integrator -> gain loop of tests/systems.py, two
  pythonfmu FMUs doing almost nothing), where the whole step is master plus bridge.

The in-process loop and the co-simulation must agree (same cores, same order): the
largest difference of the recorded plant tip is printed.

    python -m benchmarks.cosim [--repeat 5] [--stop 200] [--param plant.integrator=1 ...]
                               [--no-libcosim]
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import statistics
import tempfile
import time
from pathlib import Path


import numpy as np

from ssp.cosim import Settings, Simulation
from ssp.description import Override, load_system
from ssp.riser import builds
from tests.systems import build_test_fmus, write_loop_ssd


def clocks():
    return time.perf_counter(), time.process_time()


def since(start):
    wall, cpu = clocks()
    return wall - start[0], cpu - start[1]


# -- 1. the in-process loop -------------------------------------------------------------

def in_process_cores(sim: Simulation):
    """The three cores with the parameters the master would set (FMU defaults, then
    the .ssv bindings, then --param)."""
    from actuator import Actuator, ActuatorParameters
    from controller import make_controller
    from plant import RiserModel, RiserParameters

    values = {name: {v.name: value for v, value in sim.plan[name]} for name in sim.units}
    plant_values = dict(values["plant"])
    for name in ("n_segments", "integrator", "kernel"):
        if name in plant_values:
            plant_values[name] = int(plant_values[name])
    plant = RiserModel(RiserParameters(**plant_values))
    actuator_values = dict(values["actuator"])
    kernel = int(actuator_values.pop("kernel", 1))          # the FMU's default: compiled
    actuator = Actuator(ActuatorParameters.from_flat(actuator_values), kernel=kernel == 1)
    source = Path(sim.system.component("controller").source).stem
    controller = make_controller(source, values["controller"])
    return plant, actuator, controller


def run_in_process(sim: Simulation):
    """Gauss-Seidel like the master: controller (plant outputs at t_k), actuator, plant;
    all 85 outputs recorded per step. Returns (wall, cpu, recorded plant tip_d)."""
    plant, actuator, controller = in_process_cores(sim)
    times = sim.times.tolist()
    steps = np.diff(sim.times).tolist()
    n = sim.n_steps
    rows = np.empty((n + 1, 49 + 6 + 30))
    t0 = times[0]
    plant.reset(t0)
    controller.reset(t0)
    y = plant.outputs()
    actuator.reset(t0, np.zeros(3))
    rows[0, :49] = y
    start = clocks()
    for k in range(n):
        t, h = times[k], steps[k]
        controller.step(t, h, y[:12])
        command = controller.command
        monitors = controller.monitors()
        actuator.step(command, h, t_start=t)
        force = actuator.force
        backlash = actuator.backlash
        plant.step(force, h)
        y = plant.outputs()
        row = rows[k + 1]
        row[:49] = y
        row[49:52], row[52:55] = force, backlash
        row[55:58], row[58:] = command, monitors
    wall, cpu = since(start)
    return wall, cpu, rows[:, 0]


def run_cores(sim: Simulation):
    """The three cores' steps and output writes as the slaves make them (inputs held,
    nothing recorded): the floor under the slaves' Python."""
    plant, actuator, controller = in_process_cores(sim)
    t0 = float(sim.times[0])
    plant.reset(t0)
    controller.reset(t0)
    actuator.reset(t0, np.zeros(3))
    y_plant, y_act, y_ctl = np.zeros(49), np.zeros(6), np.zeros(30)
    meas, command, force = plant.outputs()[:12], np.zeros(3), np.zeros(3)
    times = sim.times.tolist()
    steps = np.diff(sim.times).tolist()
    start = clocks()
    for k in range(sim.n_steps):
        t, h = times[k], steps[k]
        controller.step(t, h, meas)
        controller.write_outputs(y_ctl)
        actuator.step(command, h, t_start=t)
        actuator.write_outputs(y_act)
        plant.step(force, h)
        plant.outputs(y_plant)
    return since(start)


# -- 2, 3. our master -----------------------------------------------------------------

def run_master(system, settings: Settings):
    """(wall, cpu) of the stepping, the phases' (wall, cpu) and the recorded tip_d."""
    phases = {}
    start = clocks()
    sim = Simulation(system, settings)
    with sim:
        phases["construct"] = since(start)
        start = clocks()
        sim.initialize()
        phases["instantiate + initialise"] = since(start)
        start = clocks()
        recorder = sim.run()
        wall, cpu = phases["step"] = since(start)
        tip = recorder.column("plant.tip_d").copy()
        start = clocks()
    phases["close"] = since(start)
    return wall, cpu, phases, tip


# -- 4. the bare FMU calls ---------------------------------------------------------------

def connected_outputs(sim: Simulation, unit) -> list[int]:
    """Value references of the unit's outputs that some connection reads."""
    read = {c.start_connector for c in sim.system.connections
            if c.start_element == unit.name}
    return [v.vr for v in unit.outputs if v.name in read]


def run_bare(system, settings: Settings, connected_only: bool = False):
    """The master's FMI calls per step (Jacobi order) on initialised instances, inputs
    held at their initial values, nothing recorded; with ``connected_only`` the outputs
    read each step are the connected ones alone."""
    with Simulation(system, settings) as sim:
        sim.initialize()
        units = list(sim.units.values())
        calls = []
        for u in units:
            dll = u.slave.dll                 # through ctypes, as the master calls them
            out_vr, n_out = u.out_vr, u.n_out
            if connected_only:
                vrs = connected_outputs(sim, u)
                out_vr, n_out = (u.out_vr._type_ * len(vrs))(*vrs), len(vrs)
            calls.append((dll.fmi2SetReal, dll.fmi2DoStep, dll.fmi2GetReal,
                          u.slave.component, u, out_vr, n_out))
        times = sim.times.tolist()
        steps = np.diff(sim.times).tolist()
        start = clocks()
        for k in range(sim.n_steps):
            t, h = times[k], steps[k]
            for set_real, _, _, c, u, _, _ in calls:
                set_real(c, u.in_vr, u.n_in, u.in_ptr)
            for _, do_step, _, c, _, _, _ in calls:
                do_step(c, t, h, 1)
            for _, _, get_real, c, u, out_vr, n_out in calls:
                get_real(c, out_vr, n_out, u.out_ptr)
        return since(start)


# -- 5. the slaves without the FMU binary ---------------------------------------------------

def in_process_slaves(sim: Simulation) -> list:
    """The three slave classes of fmus/, instantiated here with the parameters the master
    would set, initialised; returns [(slave, input vrs, output vrs)] in the master's order."""
    folder = str(Path(__file__).resolve().parent.parent / "fmus")
    if folder not in sys.path:       # the slave scripts import slavekit as the FMU does
        sys.path.insert(0, folder)
    from actuator_slave import hydraulic_actuator
    from controller_slave import ControllerSlave
    from plant_slave import riser_plant

    variant = Path(sim.system.component("controller").source).stem
    classes = {"plant": riser_plant, "actuator": hydraulic_actuator,
               "controller": type("Variant", (ControllerSlave,), {"VARIANT": variant})}
    out = []
    for name, unit in sim.units.items():
        slave = classes[name](instance_name=name)
        slave.parameters.update({v.name: value for v, value in sim.plan[name]})
        slave.setup_experiment(float(sim.times[0]))
        slave.exit_initialization_mode()
        out.append((slave, list(unit.in_vr), list(unit.out_vr)))
    return out


def run_slaves(system, settings: Settings):
    """The calls of ``run_bare`` made on in-process slaves: the slaves' Python alone."""
    with Simulation(system, settings) as sim:
        sim.initialize()
        slaves = in_process_slaves(sim)
        calls = [(s.set_real, s.do_step, s.get_real, vin, [0.0] * len(vin), vout)
                 for s, vin, vout in slaves]
        times = sim.times.tolist()
        steps = np.diff(sim.times).tolist()
        start = clocks()
        for k in range(sim.n_steps):
            t, h = times[k], steps[k]
            for set_real, _, _, vin, u, _ in calls:
                if vin:
                    set_real(vin, u)
            for _, do_step, _, _, _, _ in calls:
                do_step(t, h)
            for _, _, get_real, _, _, vout in calls:
                get_real(vout)
        return since(start)


# -- 6. libcosim ------------------------------------------------------------------------

def libcosim_folder(folder: Path, system, params) -> Path:
    """A loose copy of the system for libcosim, --param values appended to paper.ssv
    (libcosim applies component bindings only)."""
    ssd = builds.write_folder(folder, [Path(c.source) for c in system.components])
    if params:
        ssv = folder / "paper.ssv"
        text = ssv.read_text()
        extra = ""
        for p in params:
            name, value = p.name, p.text
            kind = "Integer" if name in ("n_segments", "integrator") else "Real"
            extra += (f'    <ssv:Parameter name="{name}"><ssv:{kind} value="{value}"/>'
                      f"</ssv:Parameter>\n")
        ssv.write_text(text.replace("  </ssv:Parameters>", extra + "  </ssv:Parameters>"))
    return ssd


def run_libcosim(ssd: Path, n_steps: int):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(ssd))
    execution.step(1)                       # initialisation and the first step, untimed
    start = clocks()
    execution.step(n_steps - 1)
    wall, cpu = since(start)
    scale = n_steps / (n_steps - 1)
    return wall * scale, cpu * scale


def trivial_comparison(folder: Path, n_steps: int, repeat: int) -> dict:
    """µs per step of our master (Jacobi) and libcosim on the trivial loop, medians."""
    fmus = build_test_fmus(folder / "fmus")
    stop = n_steps * 0.06
    ssd = write_loop_ssd(folder / "loop", {k: fmus[k] for k in ("integrator", "gain")},
                         name="SystemStructure.ssd", stop=stop, step=0.06)
    system = load_system(ssd)
    out: dict[str, list[float]] = {}
    for _ in range(repeat):
        wall, _, _, _ = run_master_loop(system, Settings(algorithm="jacobi", progress=False))
        out.setdefault("ours", []).append(wall / n_steps * 1e6)
        wall, _ = run_libcosim(ssd, n_steps)
        out.setdefault("libcosim", []).append(wall / n_steps * 1e6)
    return {k: statistics.median(v) for k, v in out.items()}


def run_master_loop(system, settings):
    with Simulation(system, settings) as sim:
        sim.initialize()
        start = clocks()
        sim.run()
        wall, cpu = since(start)
    return wall, cpu, None, None


# -- the report -------------------------------------------------------------------------

def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--stop", type=float, default=None, help="stop time (default: 200 s)")
    parser.add_argument("--param", action="append", default=[],
                        help="component.name=value, as for riser-cosim run")
    parser.add_argument("--no-libcosim", action="store_true")
    args = parser.parse_args(argv)
    params = [Override.parse(text) for text in args.param]

    system = builds.ensure_built(load_system(builds.DEFAULT_SSD,
                                             fallbacks=(builds.fmus_folder(),)))
    gs = Settings(stop=args.stop, params=params, progress=False)
    jacobi = Settings(stop=args.stop, params=params, algorithm="jacobi", progress=False)
    probe = Simulation(system, gs)
    n_steps, sim_time = probe.n_steps, probe.times[-1] - probe.times[0]
    try:
        import libcosimpy  # noqa: F401
        have_libcosim = not args.no_libcosim
    except ImportError:
        have_libcosim = False
    tmp = Path(tempfile.mkdtemp(prefix="bench_cosim_"))
    ssd = libcosim_folder(tmp, system, params) if have_libcosim else None

    trivial = None
    if have_libcosim:
        # first: once an FMU has run in this process, the imported pythonfmu is the copy
        # packed in that FMU's (since deleted) folder, and FMUs built then get no binary
        tmp2 = Path(tempfile.mkdtemp(prefix="bench_trivial_"))
        try:
            trivial = trivial_comparison(tmp2, n_steps, args.repeat)
        finally:
            shutil.rmtree(tmp2, ignore_errors=True)
    results: dict[str, list[tuple[float, float]]] = {}
    phases: dict[str, list[tuple[float, float]]] = {}
    agreement = []
    load_start = os.getloadavg()
    try:
        for _ in range(args.repeat):
            wall, cpu, tip_in = run_in_process(probe)
            results.setdefault("in-process", []).append((wall, cpu))
            wall, cpu, phase, tip_co = run_master(system, gs)
            results.setdefault("co-simulation", []).append((wall, cpu))
            for key, value in phase.items():
                phases.setdefault(key, []).append(value)
            phases.setdefault("whole run", []).append(tuple(
                sum(v[i] for v in phase.values()) for i in (0, 1)))
            agreement.append(float(np.abs(tip_in - tip_co).max()))
            wall, cpu, _, _ = run_master(system, jacobi)
            results.setdefault("master, jacobi", []).append((wall, cpu))
            results.setdefault("cores alone", []).append(run_cores(probe))
            results.setdefault("bare FMU calls", []).append(run_bare(system, jacobi))
            results.setdefault("bare, connected", []).append(
                run_bare(system, jacobi, connected_only=True))
            results.setdefault("slaves, no FMU", []).append(run_slaves(system, jacobi))
            if have_libcosim:
                results.setdefault("libcosim", []).append(run_libcosim(ssd, n_steps))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    med = {k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v))
           for k, v in results.items()}

    def paired(name):
        """Median over the repeats of (name - bare FMU calls), µs per step (wall, cpu)."""
        return [statistics.median((a[i] - b[i]) / n_steps * 1e6
                                  for a, b in zip(results[name], results["bare FMU calls"]))
                for i in (0, 1)]

    given = [f"{p.component}.{p.name}={p.text}" for p in params]
    print("load average (1, 5, 15 min): start " + " ".join(f"{x:.2f}" for x in load_start)
          + ", end " + " ".join(f"{x:.2f}" for x in os.getloadavg())
          + f" on {os.cpu_count()} CPUs")
    print(f"paper scenario: {sim_time:g} s, {n_steps} steps of {probe.h:g} s, "
          f"params {given}; medians of {args.repeat}")
    print(f"{'run':<16} {'wall s':>8} {'cpu s':>8} {'RTF':>8} {'us/step':>9}")
    for name, (wall, cpu) in med.items():
        print(f"{name:<16} {wall:8.3f} {cpu:8.3f} {sim_time / wall:8.1f} "
              f"{1e6 * wall / n_steps:9.1f}")
    print("the whole co-simulation run by phase, medians (wall s / cpu s):")
    for name, values in phases.items():
        print(f"  {name:<26} {statistics.median(w for w, _ in values):8.4f} / "
              f"{statistics.median(c for _, c in values):8.4f}")
    whole = [statistics.median(v[i] for v in phases["whole run"]) for i in (0, 1)]
    print(f"RTF of the whole run: wall {sim_time / whole[0]:.0f}, cpu {sim_time / whole[1]:.0f}"
          f"   (goal >= 1000, i.e. <= {sim_time / 1000:.2f} s)")
    print(f"in-process vs co-simulation, max |tip_d difference|: {max(agreement):.3g} m")
    floor, cosim = med["in-process"], med["co-simulation"]
    print(f"co-simulation / in-process: wall {cosim[0] / floor[0]:.2f}, "
          f"cpu {cosim[1] / floor[1]:.2f}")
    per_step = {k: [1e6 * x / n_steps for x in v] for k, v in med.items()}
    split = [("cores alone", per_step["cores alone"]),
             ("slaves' Python", [a - b for a, b in zip(per_step["slaves, no FMU"],
                                                       per_step["cores alone"])]),
             ("pythonfmu's bridge", [a - b for a, b in zip(per_step["bare FMU calls"],
                                                          per_step["slaves, no FMU"])]),
             ("master (Gauss-Seidel)", [a - b for a, b in zip(per_step["co-simulation"],
                                                             per_step["bare FMU calls"])])]
    print("cost per step, us (wall / cpu), from the medians above:")
    for name, (wall, cpu) in split:
        print(f"  {name:<26} {wall:7.1f} / {cpu:7.1f}")
    saved = [a - b for a, b in zip(per_step["bare FMU calls"], per_step["bare, connected"])]
    print(f"reading only the connected outputs saves {saved[0]:.1f} / {saved[1]:.1f} us "
          "per step (wall / cpu) of the FMU calls")
    ours = paired("master, jacobi")
    print(f"our master's overhead per step (jacobi - bare): wall {ours[0]:.1f} us, "
          f"cpu {ours[1]:.1f} us")
    if have_libcosim:
        lc = med["libcosim"]
        theirs = paired("libcosim")
        print(f"libcosim's overhead per step (libcosim - bare): wall {theirs[0]:.1f} us, "
              f"cpu {theirs[1]:.1f} us")
        print(f"ours / libcosim's overhead: wall {ours[0] / theirs[0]:.2f}, "
              f"cpu {ours[1] / theirs[1]:.2f}   (goal <= 0.5); whole step: wall "
              f"{med['master, jacobi'][0] / lc[0]:.2f}, cpu {med['master, jacobi'][1] / lc[1]:.2f}")
        print(f"trivial two-FMU loop, us per step (master + bridge): ours "
              f"{trivial['ours']:.1f}, libcosim {trivial['libcosim']:.1f}, ratio "
              f"{trivial['ours'] / trivial['libcosim']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
