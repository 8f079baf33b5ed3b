"""The native FMUs against plain C: our master, libcosim and the plant's step.

The yardstick is ``plain C``: ``benchmarks/closed_loop.c``, the paper scenario's closed
loop (ssp/riser/riser.ssd with paper.ssv: plant, actuator, AFFTC; 200 s at h = 0.06 s)
with the three native models called directly, no FMI and no master. Each component's
model, kernel and generated table are staged as its FMU's sources are
(``fmus.nativebuild.stage_sources``) and compiled with the FMU binary's flags in their own
translation units, its model_* functions renamed per component. The driver hands it what
the master would use: the parameter values the master sets (FMU defaults, then
paper.ssv), the .ssd's connections, the master's orders (leaving initialisation: plant,
controller, actuator; each step, Gauss-Seidel: controller with the plant's outputs at t,
actuator, plant) and the communication points. Its clock covers the whole run (create,
start, every step, free); the medians of ``--repeat`` runs inside the program are used.

Against it, in this process, medians of ``--repeat``:

1. ``master, native``: our master (ssp.cosim.Simulation, as ``ssp.simulate`` makes it,
   one recorder of every output) on the native editions (``<fmus>/native``, built when
   missing or stale), the whole run (construct, initialise, step, close) and the
   stepping alone (goal: whole run <= 5x plain C). Its final outputs must equal plain
   C's to 1e-12 relative, or the program stops: a yardstick that does other work than
   the run compared with it measures nothing;
2. ``master, pythonfmu``: the same on the pythonfmu editions, for context;
3. ``libcosim, native``: libcosimpy (Jacobi, its fixed-step algorithm) on a loose copy
   of the system with the native editions: from_ssp_file and every step, and the steps
   alone (goal: whole run <= 2x plain C); skipped when libcosimpy is not installed.
   Jacobi is another scheme than Gauss-Seidel, so its results are not compared. Then
   ``libcosim, 3 idle FMUs``: three native actuators, nothing connected, whose steps
   cost a few hundred nanoseconds of C: libcosim's own cost per step, its floor;
4. ``plant step``: the native riser_plant.fmu's binary dlopened from C
   (``benchmarks/plant_step.c``) on the scenario of benchmarks/plant_reference (no
   control, explicit scheme, ``--segments``), its 49 outputs read with fmi2GetReal
   after every step, against plant_reference.c (goal: <= 1.5x), and the largest
   difference of the final outputs relative to their largest entry (as
   benchmarks.plant_reference prints it; it must be below 1e-9: the same model and
   scheme, other orders of the same operations).

The machine's load average is printed before and after: on a shared machine wall time
is inflated, CPU time much less.

    python -m benchmarks.native [--repeat 5] [--stop 200] [--segments 20 100]
                                [--fmus FOLDER] [--no-libcosim]
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import tempfile
import time
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import numpy as np

import ckernel
from benchmarks import plant_reference
from fmus import build as pythonfmu_build
from fmus import nativebuild
from ssp.cosim import Settings, Simulation
from ssp.cosim.algorithms import exit_order_for, gauss_seidel_order
from ssp.description import load_system
from ssp.riser import builds

HERE = Path(__file__).resolve().parent
#: the closed loop's components: the .ssd's names, the prefixes of their C functions
COMPONENTS = ("plant", "actuator", "controller")
#: the largest relative difference of plain C's final outputs from the master's
CLOSED_LOOP_AGREEMENT = 1e-12
#: the largest difference of the native plant's final outputs from plant_reference.c's,
#: relative to their largest entry
PLANT_AGREEMENT = 1e-9


def load_average() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def clocks() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def since(start: tuple[float, float]) -> tuple[float, float]:
    wall, cpu = clocks()
    return wall - start[0], cpu - start[1]


def compiler() -> list[str]:
    cc = ckernel.compiler()
    if cc is None:
        raise SystemExit("benchmarks.native: no C compiler (cc, gcc, clang or $CC)")
    return cc.split()


def compile_c(command: list[str]) -> None:
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"benchmarks.native: {' '.join(command[:1])} failed: "
                         f"{done.stderr.strip()}")


# -- the native editions -------------------------------------------------------------

def fmu_names(system) -> dict[str, str]:
    """Component of the system -> the FMU (fmus.build.RECIPES key) it runs."""
    by_file = {recipe.file: name for name, recipe in pythonfmu_build.RECIPES.items()}
    return {c.name: by_file[Path(c.source).name] for c in system.components}


def native_editions(dest: Path, names) -> dict[str, Path]:
    """The native editions ``names`` in ``dest``/native, built when missing or stale."""
    out = {}
    for name in names:
        target = nativebuild.folder(dest) / pythonfmu_build.RECIPES[name].file
        out[name] = (nativebuild.build_one(name, dest) if nativebuild.is_stale(target, name)
                     else target)
    return out


def pythonfmu_system(dest: Path):
    return builds.ensure_built(load_system(builds.DEFAULT_SSD, fallbacks=(dest,)))


def native_system(dest: Path):
    """riser.ssd with paper.ssv on the native editions of ``dest``."""
    names = fmu_names(load_system(builds.DEFAULT_SSD, fallbacks=(dest,)))
    native_editions(dest, names.values())
    system = load_system(builds.DEFAULT_SSD, fallbacks=(nativebuild.folder(dest),))
    for component in system.components:
        if Path(component.source).parent != nativebuild.folder(dest):
            raise SystemExit(f"benchmarks.native: component '{component.name}' runs "
                             f"{component.source}, not the native edition")
    return system


# -- 1. plain C -------------------------------------------------------------------------

def compile_closed_loop(folder: Path, system, dest: Path) -> Path:
    """The closed-loop program: each component's model, kernel and table staged in
    ``folder``/<component> and compiled there, the three linked with closed_loop.c."""
    cc = compiler()
    flags = [*nativebuild.FLAGS, *nativebuild.WARNINGS]
    names = fmu_names(system)
    if sorted(names) != sorted(COMPONENTS):
        raise SystemExit(f"benchmarks.native: the system's components are {sorted(names)}, "
                         f"closed_loop.c knows {sorted(COMPONENTS)}")
    objects = []
    for component in COMPONENTS:
        sources = folder / component
        compiled, _ = nativebuild.stage_sources(names[component], sources, 2, dest)
        shutil.copy2(HERE / "closed_loop_component.c", sources / "closed_loop_component.c")
        renames = [f"-D{f}={component}_{f}" for f in
                   ("model_new", "model_start", "model_retune", "model_step", "model_free",
                    "native_repr")] + [f"-DCOMPONENT_TABLE={component}_table"]
        for name in [n for n in compiled if not n.endswith("_wrapper.c")] \
                + ["closed_loop_component.c"]:
            obj = sources / (Path(name).stem + ".o")
            compile_c([*cc, *flags, *renames, "-I", str(sources), "-c", "-o", str(obj),
                       str(sources / name)])
            objects.append(obj)
    program = folder / "closed_loop"
    compile_c([*cc, *flags, "-I", str(folder / COMPONENTS[0]), "-o", str(program),
               str(HERE / "closed_loop.c"), *map(str, objects), "-lm"])
    return program


def closed_loop_input(sim: Simulation) -> str:
    """What closed_loop.c reads: the master's parameter values, connections, orders and
    communication points."""
    system = sim.system
    lines = [f"param {name} {var.name} {float(value)!r}"
             for name in COMPONENTS for var, value in sim.plan[name]]
    lines += [f"connect {c.start_element} {c.start_connector} {c.end_element} "
              f"{c.end_connector}" for c in system.connections]
    lines.append("init " + " ".join(exit_order_for(system)))
    lines.append("step " + " ".join(gauss_seidel_order(system)))
    lines.append(f"times {sim.n_steps} " + " ".join(repr(float(t)) for t in sim.times))
    return "\n".join(lines) + "\n"


def run_closed_loop(program: Path, text: str, repeat: int):
    """[(wall, cpu)] of each run and {component.output: final value}."""
    done = subprocess.run([str(program), str(repeat)], input=text, capture_output=True,
                          text=True)
    if done.returncode != 0:
        raise SystemExit(f"benchmarks.native: closed_loop failed: {done.stderr.strip()}")
    times, final = [], {}
    for line in done.stdout.splitlines():
        words = line.split()
        if words[0] == "run":
            times.append((float(words[1]), float(words[2])))
        else:
            final[f"{words[1]}.{words[2]}"] = float(words[3])
    return times, final


def disagreement(ours: dict[str, float], master: dict[str, float]) -> tuple[float, str]:
    """The largest relative difference |a - b| / max(|a|, |b|) over the outputs and the
    output it is in; every output of one must be in the other."""
    if set(ours) != set(master):
        raise AssertionError(f"plain C and the master have other outputs: "
                             f"{sorted(set(ours) ^ set(master))[:5]}")
    worst, where = 0.0, ""
    for name, a in ours.items():
        b = master[name]
        scale = max(abs(a), abs(b))
        diff = abs(a - b) / scale if scale > 0 else 0.0
        if not diff <= worst:                      # NaN counts as the worst
            worst, where = diff, name
    return worst, where


# -- 2. our master ------------------------------------------------------------------------

#: the phases of a whole run of the master
PHASES = ("construct", "initialise", "step", "close")


def run_master(system, settings: Settings, phases: dict | None = None):
    """(whole run, stepping) as (wall, cpu) and {component.output: final value}; the
    (wall, cpu) of each of :data:`PHASES` appended to ``phases`` when given."""
    marks = [clocks()]
    sim = Simulation(system, settings)
    with sim:
        marks.append(clocks())
        sim.initialize()
        marks.append(clocks())
        recorder = sim.run()
        marks.append(clocks())
    marks.append(clocks())
    spans = [tuple(b[i] - a[i] for i in (0, 1)) for a, b in zip(marks, marks[1:])]
    if phases is not None:
        for name, span in zip(PHASES, spans):
            phases.setdefault(name, []).append(span)
    whole = tuple(marks[-1][i] - marks[0][i] for i in (0, 1))
    final = {f"{unit}.{var.name}": float(recorder.column(f"{unit}.{var.name}")[-1])
             for unit in COMPONENTS for var in sim.units[unit].outputs}
    return whole, spans[2], final


# -- 3. libcosim --------------------------------------------------------------------------

def have_libcosim() -> bool:
    try:
        import libcosimpy  # noqa: F401
    except ImportError:
        return False
    return True


def run_libcosim(ssd: Path, n_steps: int):
    """(whole run, stepping) of libcosim's fixed-step execution of the .ssd."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    start = clocks()
    execution = CosimExecution.from_ssp_file(str(ssd))
    stepping = clocks()
    execution.step(n_steps)
    step = since(stepping)
    del execution
    return since(start), step


def libcosim_floor_folder(loose: Path, folder: Path) -> Path:
    """The loose system ``loose`` (a folder with SystemStructure.ssd) copied to ``folder``
    with every component the native actuator and no connection: three FMUs whose step
    is a few hundred nanoseconds of C, so what libcosim takes per step is its own."""
    shutil.copytree(loose, folder)
    ssd = folder / "SystemStructure.ssd"
    text = re.sub(r"<ssd:Connections>.*?</ssd:Connections>", "", ssd.read_text(),
                  flags=re.S)
    ssd.write_text(re.sub(r'source="resources/[^"]+\.fmu"', 'source="resources/actuator.fmu"',
                          text))
    return ssd


# -- 4. the plant's step -------------------------------------------------------------------

def compile_plant_step(folder: Path) -> Path:
    program = folder / "plant_step"
    compile_c([*compiler(), *plant_reference.FLAGS, "-I", str(nativebuild.fmi_headers()),
               "-o", str(program), str(HERE / "plant_step.c"), "-ldl", "-lm"])
    return program


def unpack_plant(fmu: Path, folder: Path) -> tuple[Path, str, str, dict[str, int]]:
    """(binary, GUID, resource URI, name -> value reference) of the unzipped native plant."""
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    root = ElementTree.parse(folder / "modelDescription.xml").getroot()
    identifier = root.find("CoSimulation").get("modelIdentifier")
    vrs = {v.get("name"): int(v.get("valueReference")) for v in root.find("ModelVariables")}
    outputs = [v.get("name") for v in root.find("ModelVariables")
               if v.get("causality") == "output"]
    binary = folder / "binaries" / "linux64" / f"{identifier}.so"
    return binary, root.get("guid"), (folder / "resources").as_uri(), \
        {"n_segments": vrs["n_segments"], "integrator": vrs["integrator"],
         **{name: vrs[name] for name in outputs}}


def run_plant_step(program: Path, plant: tuple, n: int, stop: float, h: float,
                   repeat: int) -> tuple[list[tuple[float, float]], np.ndarray]:
    binary, guid, uri, vrs = plant
    outputs = [str(vr) for name, vr in vrs.items() if name not in ("n_segments", "integrator")]
    done = subprocess.run([str(program), str(binary), guid, uri, str(n), repr(stop), repr(h),
                           str(repeat), str(vrs["n_segments"]), str(vrs["integrator"]),
                           *outputs], capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"benchmarks.native: plant_step failed: {done.stderr.strip()}")
    lines = done.stdout.splitlines()
    times = [(float(a), float(b)) for a, b in (line.split() for line in lines[:-1])]
    return times, np.array([float(x) for x in lines[-1].split()[1:]])


# -- the report ------------------------------------------------------------------------------

def median(times) -> tuple[float, float]:
    return tuple(statistics.median(t[i] for t in times) for i in (0, 1))


def row(name: str, times, base, goal: str = "") -> str:
    wall, cpu = median(times)
    return (f"{name:<26} {wall:8.4f} {cpu:8.4f} {wall / base[0]:7.2f} {cpu / base[1]:7.2f}"
            f"  {goal}").rstrip()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--stop", type=float, default=None,
                        help="stop time, s (default: the paper scenario's, 200)")
    parser.add_argument("--segments", type=int, nargs="+", default=[20, 100],
                        help="grids of the plant-step comparison")
    parser.add_argument("--fmus", type=Path, default=None,
                        help="the built-FMUs folder (default: riser-cosim's, fmus/)")
    parser.add_argument("--no-libcosim", action="store_true")
    args = parser.parse_args(argv)
    dest = args.fmus if args.fmus is not None else builds.fmus_folder()
    settings = Settings(stop=args.stop, progress=False)

    print(f"load average (1, 5, 15 min) at the start: {load_average()}")
    python_system = pythonfmu_system(dest)
    system = native_system(dest)
    probe = Simulation(system, settings)
    n_steps, span = probe.n_steps, float(probe.times[-1] - probe.times[0])
    libcosim = have_libcosim() and not args.no_libcosim
    results: dict[str, list[tuple[float, float]]] = {}
    phases: dict[str, list[tuple[float, float]]] = {}
    worst = []
    with tempfile.TemporaryDirectory(prefix="bench_native_") as tmp:
        tmp = Path(tmp)
        program = compile_closed_loop(tmp / "closed_loop", system, dest)
        c_times, c_final = run_closed_loop(program, closed_loop_input(probe), args.repeat)
        ssd = (builds.write_folder(tmp / "libcosim", [Path(c.source) for c in system.components])
               if libcosim else None)
        floor = libcosim_floor_folder(ssd.parent, tmp / "floor") if libcosim else None
        for _ in range(args.repeat):
            whole, step, final = run_master(system, settings, phases)
            results.setdefault("master, native", []).append(whole)
            results.setdefault("master, native (steps)", []).append(step)
            worst.append(disagreement(c_final, final))
            whole, step, _ = run_master(python_system, settings)
            results.setdefault("master, pythonfmu", []).append(whole)
            results.setdefault("master, pythonfmu (steps)", []).append(step)
            if libcosim:
                whole, step = run_libcosim(ssd, n_steps)
                results.setdefault("libcosim, native", []).append(whole)
                results.setdefault("libcosim, native (steps)", []).append(step)
                results.setdefault("libcosim, 3 idle FMUs (steps)", []).append(
                    run_libcosim(floor, n_steps)[1])
        diff, where = max(worst)
        if not diff <= CLOSED_LOOP_AGREEMENT:
            raise AssertionError(f"plain C and the master on the native FMUs disagree: "
                                 f"{where} differs by {diff:.3g} relative "
                                 f"(> {CLOSED_LOOP_AGREEMENT:g})")

        plant_rows = []
        stop = args.stop if args.stop is not None else 200.0
        h = probe.h
        reference = plant_reference.compile_reference(tmp)
        stepper = compile_plant_step(tmp)
        plant = unpack_plant(nativebuild.folder(dest) / pythonfmu_build.RECIPES[
            fmu_names(system)["plant"]].file, tmp / "plant")
        for n in args.segments:
            ref_times, ref_final = plant_reference.run_reference(reference, n, stop, h,
                                                                 args.repeat)
            fmu_times, fmu_final = run_plant_step(stepper, plant, n, stop, h, args.repeat)
            scale = np.abs(ref_final).max()
            plant_diff = float(np.abs(fmu_final - ref_final).max() / scale)
            if not plant_diff <= PLANT_AGREEMENT:
                raise AssertionError(f"the native plant and plant_reference.c disagree at "
                                     f"{n} segments: {plant_diff:.3g} relative "
                                     f"(> {PLANT_AGREEMENT:g})")
            plant_rows.append((n, ref_times, fmu_times, plant_diff))

    base = median(c_times)
    goals = {"master, native": "(goal <= 5)", "libcosim, native": "(goal <= 2)"}
    print(f"paper scenario (riser.ssd, paper.ssv): {span:g} s, {n_steps} steps of "
          f"{probe.h:g} s; medians of {args.repeat}; ratios to plain C's whole run")
    print(f"{'run':<26} {'wall s':>8} {'cpu s':>8} {'wall/C':>7} {'cpu/C':>7}")
    print(row("plain C, whole run", c_times, base))
    for name, times in results.items():
        print(row(name, times, base, goals.get(name, "")))
    print("master, native, the whole run by phase (wall s / cpu s): " + ", ".join(
        f"{name} {median(values)[0]:.4f} / {median(values)[1]:.4f}"
        for name, values in phases.items()))
    if not libcosim:
        print("libcosim: skipped" + (" (libcosimpy is not installed)" if not args.no_libcosim
                                     else ""))
    print(f"plain C and the master on the native FMUs, final outputs: largest relative "
          f"difference {diff:.3g}" + (f" ({where})" if where else ""))
    print(f"native plant step from C (fmi2DoStep + fmi2GetReal of the 49 outputs) against "
          f"plant_reference.c, no control, explicit scheme, {stop:g} s at h = {h:g} s:")
    print(f"{'segments':>8} {'run':<17} {'wall s':>8} {'cpu s':>8} {'wall/C':>7} "
          f"{'cpu/C':>7} {'max rel diff':>12}")
    for n, ref_times, fmu_times, plant_diff in plant_rows:
        ref = median(ref_times)
        for name, times, d in (("plain C", ref_times, 0.0),
                               ("native FMU", fmu_times, plant_diff)):
            wall, cpu = median(times)
            print(f"{n:8d} {name:<17} {wall:8.4f} {cpu:8.4f} {wall / ref[0]:7.2f} "
                  f"{cpu / ref[1]:7.2f} {d:12.2e}"
                  + ("  (goal <= 1.5)" if name == "native FMU" else ""))
    print(f"load average (1, 5, 15 min) at the end: {load_average()} "
          f"on {os.cpu_count()} CPUs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
