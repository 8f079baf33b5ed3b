"""The ``riser-cosim`` command line: build, run, compare, sweep, validate, host-env.

One small parser per subcommand. Every bad input ends with one line on stderr,
``riser-cosim: error: ...``, naming the file, component, variable or value, and a
non-zero exit (2 for bad input, 1 for a run that failed); never a traceback.
"""
from __future__ import annotations

import argparse
import math
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from .errors import SimulationError, UserError

PROG = "riser-cosim"


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (argparse prints the usage too, on two lines)."""

    def error(self, message):  # noqa: D401 (argparse's signature)
        sub = self.prog.split(" ", 1)[1] if " " in self.prog else ""
        raise UserError(f"{sub}: {message}" if sub else message)


# -- argument types -----------------------------------------------------------------

def _float(label):
    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{label} {text!r} is not a number") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{label} {text!r} is not a finite number")
        return value
    return parse


def _count(label, minimum=1):
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{label} {text!r} is not a whole number") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{label} {text!r} must be at least {minimum}")
        return value
    return parse


def _param(text):
    name, eq, value = text.partition("=")
    comp, dot, var = name.partition(".")
    if not (eq and dot and comp and var):
        raise argparse.ArgumentTypeError(
            f"--param {text!r}: expected component.name=value")
    return comp.strip(), var.strip(), value.strip()


@dataclass
class Swap:
    component: str
    file: str
    params: list[tuple[str, str]] = field(default_factory=list)
    text: str = ""  # the argument as given, for messages

    def overrides(self) -> list[tuple[str, str, str, str]]:
        """The @name=value parameters as overrides that name this --swap in errors."""
        return [(self.component, n, v, f"--swap {self.text}") for n, v in self.params]

    @property
    def label(self) -> str:
        stem = Path(self.file).stem
        if not self.params:
            return stem
        return f"{stem}({','.join(f'{n}={v}' for n, v in self.params)})"


def _swap(text):
    comp, eq, rest = text.partition("=")
    if not (eq and comp and rest):
        raise argparse.ArgumentTypeError(
            f"--swap {text!r}: expected component=FILE.fmu[@name=value,...]")
    file, at, extra = rest.partition("@")
    params = []
    if at:
        for item in extra.split(","):
            name, eq2, value = item.partition("=")
            if not (eq2 and name):
                raise argparse.ArgumentTypeError(
                    f"--swap {text!r}: {item!r} is not name=value")
            params.append((name.strip(), value.strip()))
    return Swap(comp.strip(), file.strip(), params, text)


# -- parsers ------------------------------------------------------------------------

def _system_arguments(p, swap_help):
    p.add_argument("system", nargs="?", metavar="SYSTEM",
                   help="an .ssd file, an .ssp archive or a folder with SystemStructure.ssd "
                        "(default: the paper scenario, ssp/riser.ssd with paper.ssv)")
    p.add_argument("--ssv", metavar="FILE.ssv",
                   help="use this parameter set wherever the system binds an .ssv file "
                        "(e.g. ssp/faults_midrun.ssv)")
    p.add_argument("--param", action="append", type=_param, default=[],
                   metavar="component.name=value",
                   help="set an FMU parameter after the .ssd/.ssv bindings (repeatable)")
    p.add_argument("--swap", action="append", type=_swap, default=[],
                   metavar="component=FILE.fmu", help=swap_help)


def _run_arguments(p):
    p.add_argument("--start", type=_float("start"), help="start time, s (default: .ssd)")
    p.add_argument("--stop", type=_float("stop"), help="stop time, s (default: .ssd, 200)")
    p.add_argument("--step", type=_float("step"),
                   help="communication step, s (default: .ssd, 0.06)")
    p.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"), default="gauss-seidel",
                   help="master algorithm (default gauss-seidel; jacobi is libcosim's)")
    p.add_argument("--no-build", action="store_true",
                   help="do not build missing or stale FMUs of ours first")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="show a progress bar (default: on a terminal, for long runs)")
    p.add_argument("--scenario", metavar="FILE.json",
                   help="apply the time-stamped changes of this scenario (libcosim's JSON "
                        "scenario format; examples in ssp/scenarios/) during the run")


def make_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description="Co-simulate the riser-vessel system (FMI 2.0, "
                                            "SSP 1.0).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    p = sub.add_parser("build", help="build every FMU and the .ssp archive",
                       description="Build every FMU (plant, actuator, each controller "
                                   "variant) and riser.ssp into DIR (default: fmus/).")
    p.add_argument("dir", nargs="?", metavar="DIR", help="destination folder (default fmus/)")

    p = sub.add_parser("run", help="run one system, write a CSV",
                       description="Run a system description and write its results as CSV "
                                   "(time, then one column per component.variable).")
    _system_arguments(p, "replace a component's FMU (repeatable)")
    _run_arguments(p)
    p.add_argument("--out", metavar="FILE.csv",
                   help="result file (default: results/<system>.csv)")

    p = sub.add_parser("compare", help="run variants, write the metrics table and plots",
                       description="Run the system once per --swap variant and write "
                                   "metrics.md, metrics.csv, one CSV per variant and plots.")
    _system_arguments(p, "one variant: component=FILE.fmu, optionally with parameters of "
                         "that component: controller=afftc.fmu@P_d=1e-4,P_e=1e-4 "
                         "(repeat for each variant)")
    _run_arguments(p)
    p.add_argument("--out", metavar="DIR", help="report folder (default: results/compare)")
    p.add_argument("--no-plots", action="store_true", help="skip the plots")

    p = sub.add_parser("sweep", help="run many parameter cases on Dask, write one table",
                       description="Run one co-simulation per case: every combination of "
                                   "the --grid values, or --samples cases drawn from "
                                   "--range (and --grid) with --seed. Cases run on a Dask "
                                   "LocalCluster (--workers processes), on an existing "
                                   "cluster (--scheduler), or here one by one (--workers "
                                   "0). Writes sweep.csv, sweep.md and a settling plot; a "
                                   "failed case is a row with its error.")
    _system_arguments(p, "replace a component's FMU for every case (repeatable)")
    _run_arguments(p)
    p.add_argument("--grid", action="append", default=[], metavar="component.name=v1,v2,...",
                   help="values of one parameter (repeatable; every combination runs)")
    p.add_argument("--range", action="append", default=[], metavar="component.name=low:high",
                   help="a Real parameter drawn uniformly in [low, high) (with --samples)")
    p.add_argument("--samples", type=_count("--samples"), metavar="N",
                   help="run N random cases instead of the full grid")
    p.add_argument("--seed", type=_count("--seed", minimum=0), default=0, metavar="S",
                   help="seed of the random cases (default 0)")
    p.add_argument("--workers", type=_count("--workers", minimum=0), metavar="N",
                   help="worker processes of the local Dask cluster (default: one per CPU; "
                        "0: run the cases one by one in this process, no Dask needed)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on an existing Dask cluster (e.g. tcp://host:8786); its "
                        "workers must see the FMUs at the same paths")
    p.add_argument("--out", metavar="DIR", help="results folder (default: results/sweep)")
    p.add_argument("--no-plots", action="store_true", help="skip the plot")

    p = sub.add_parser("validate", help="check a system against the schema and the FMUs",
                       description="Check the description against the SSP 1.0 schemas and "
                                   "every connection and parameter against the FMUs.")
    _system_arguments(p, "check with this component FMU instead (repeatable)")

    sub.add_parser("host-env", help="print the environment for running our FMUs in "
                                    "non-Python hosts (fmus.hostenv)", add_help=False)
    return parser


# -- shared steps -------------------------------------------------------------------

def _say(message: str) -> None:
    print(message, file=sys.stderr)


def _warn(message: str) -> None:
    _say(f"{PROG}: warning: {' '.join(message.split())}")


def _load(args, build: bool, settings=None):
    """The system of ``args`` with --ssv and FMUs of ours resolved (and built); the
    times of ``settings`` are checked before anything is built."""
    from . import builds
    from .ssd import load_system, read_ssv

    system_path = Path(args.system) if args.system else builds.DEFAULT_SSD
    system = load_system(system_path, fallbacks=(builds.fmus_folder(),))
    stale = builds.stale_in_archive(system_path, system)
    if stale:
        _warn(f"{system_path} is older than the sources of {', '.join(stale)}; it runs "
              f"the FMUs it holds ('riser-cosim build' updates it)")
    if args.ssv:
        pset = read_ssv(args.ssv)
        replaced = {c.name: tuple(pset if b.source else b for b in c.bindings)
                    for c in system.components}
        if not any(b.source for c in system.components for b in c.bindings):
            raise UserError(f"--ssv {args.ssv}: {system.origin} binds no .ssv file to replace")
        system = system.with_bindings(replaced)
    if settings is not None:
        from .master import experiment_times
        experiment_times(system, settings)
    if build:
        system = builds.ensure_built(system, _say)
    return system_path, system


def _swap_path(swap: Swap, build: bool) -> Path:
    from . import builds

    path = Path(swap.file)
    if path.suffix.lower() != ".fmu":
        raise UserError(f"--swap {swap.component}={swap.file}: not an .fmu file")
    if not path.is_file():
        fallback = builds.fmus_folder() / path.name
        if builds.recipe_for(path.name) is not None and (fallback.is_file() or build):
            path = fallback
        else:
            raise UserError(f"--swap {swap.component}={swap.file}: FMU not found")
    if build:
        path = builds.ensure_fmu(path, _say)
    return path


def _apply_swap(system, swap: Swap, build: bool):
    from .interface import check_swap_offers, read_interface

    if swap.component not in system.component_names():
        raise UserError(f"--swap {swap.component}={swap.file}: unknown component "
                        f"'{swap.component}' (components: {', '.join(system.component_names())})")
    system = system.with_source(swap.component, _swap_path(swap, build))
    check_swap_offers(system, swap.component, read_interface(system.component(swap.component)))
    return system


def _apply_swaps(system, swaps, build: bool):
    """The system with every --swap applied; parameters that the system's parameter
    sets give a replaced component and its new FMU lacks are skipped (one warning per
    component and set)."""
    originals = {}
    for swap in swaps:
        originals.setdefault(swap.component, system.component(swap.component)
                             if swap.component in system.component_names() else None)
        system = _apply_swap(system, swap, build)
    return _skip_missing_parameters(system, originals) if originals else system


def _skip_missing_parameters(system, originals):
    """Drop the names of bound parameter sets that no component has any more because
    their component was swapped (names the original FMU had; all unmatched names of
    the set when the original cannot be read). Any other unmatched name stays an error."""
    from .interface import (read_interface, read_interfaces, unclaimed_parameters,
                            without_parameters)

    unclaimed = unclaimed_parameters(system, read_interfaces(system))
    for name, original in originals.items():
        try:
            had = set(read_interface(original).variables)
        except UserError:
            had = None
        comp = system.component(name)
        for pset in comp.bindings:
            names = [n for n in unclaimed.get(pset.origin, []) if had is None or n in had]
            if not names:
                continue
            system = without_parameters(system, pset.origin, names)
            unclaimed[pset.origin] = [n for n in unclaimed[pset.origin] if n not in names]
            listed = ", ".join(names[:8]) + (", ..." if len(names) > 8 else "")
            count = f" ({len(names)} names)" if len(names) > 1 else ""
            origin = Path(pset.source).name if pset.source else pset.origin
            _warn(f"{name} ({Path(comp.source).name}) has no parameter {listed}{count} "
                  f"from {origin}; skipped")
    return system


def _settings(args, extra_params=()):
    from .master import Settings

    params = list(args.param) + list(extra_params)
    return Settings(start=args.start, stop=args.stop, step=args.step,
                    algorithm=args.algorithm, params=params, progress=args.progress,
                    scenario=_scenario(args))


def _scenario(args):
    """The --scenario file, read (and its form checked) once per command."""
    if not getattr(args, "scenario", None):
        return None
    if getattr(args, "_scenario_read", None) is None:
        from .scenario import read_scenario
        args._scenario_read = read_scenario(args.scenario)
    return args._scenario_read


def _run_one(sim, out: Path | None):
    """Run ``sim`` (a Simulation, not yet started); write the CSV (also the good rows
    of a failed run); return the recorder."""
    with sim:
        try:
            recorder = sim.run()
        except KeyboardInterrupt:
            if out is not None and sim.result is not None and sim.result.rows > 0:
                sim.result.write_csv(out)
                raise UserError(f"interrupted; results up to t = {sim.result.time[-1]:.6g} s "
                                f"written to {out}", code=130) from None
            raise
        except SimulationError as error:
            if out is not None and sim.result is not None and sim.result.rows > 0:
                sim.result.write_csv(out)
                t_last = sim.result.time[-1]
                raise SimulationError(f"{error}; results up to t = {t_last:.6g} s written "
                                      f"to {out}", error.component, error.time, t_last,
                                      code=error.code) from None
            raise
    if out is not None:
        recorder.write_csv(out)
    return recorder


def _check_initialization(system, settings) -> None:
    """Instantiate every FMU, apply the parameters and go through initialisation, so
    a value an FMU rejects is reported before anything runs; then free them."""
    from .master import Simulation

    with Simulation(system, settings) as sim:
        sim.initialize()


def _variant_labels(variants) -> list[str]:
    """One distinct label per variant: the file stem (with its @parameters); the same
    stem from other folders gets its parent folder(s) as a prefix, the same file for
    other components the component. A variant given twice is an error."""
    keys, paths = [], []
    for swap, system in variants:
        path = Path(system.component(swap.component).source).resolve()
        key = (swap.component, path, tuple(swap.params))
        if key in keys:
            raise UserError(f"compare: variant {swap.label!r} (--swap {swap.text}) is "
                            f"given twice")
        keys.append(key)
        paths.append(path)
    depth = [0] * len(variants)

    def label(i):
        swap = variants[i][0]
        parts = paths[i].parent.parts[len(paths[i].parent.parts) - depth[i]:] if depth[i] else ()
        return "/".join([*parts, swap.label])
    while True:
        labels = [label(i) for i in range(len(variants))]
        clashing = [i for i, lab in enumerate(labels) if labels.count(lab) > 1]
        if not clashing:
            break
        deeper = [i for i in clashing if depth[i] < len(paths[i].parent.parts) - 1]
        if not deeper or all(paths[i].parent == paths[clashing[0]].parent for i in clashing):
            labels = [f"{variants[i][0].component}:{lab}" if i in clashing else lab
                      for i, lab in enumerate(labels)]
            break
        for i in deeper:
            depth[i] += 1
    files = [_safe(lab) for lab in labels]
    for i, name in enumerate(files):
        if name in files[:i]:
            raise UserError(f"compare: variants {labels[files.index(name)]!r} and "
                            f"{labels[i]!r} would both write {name}.csv")
    return labels


def _default_name(system_path: Path, ssv: str | None) -> str:
    stem = system_path.stem if system_path.suffix else system_path.name
    return f"{stem}-{Path(ssv).stem}" if ssv else stem


def _check_out_file(out: Path) -> Path:
    if out.is_dir():
        raise UserError(f"--out {out}: is a folder; give a file name")
    return out


# -- commands -----------------------------------------------------------------------

def cmd_build(args) -> int:
    from . import builds

    built = builds.build(Path(args.dir) if args.dir else None, _say)
    print(f"built {len(built)} FMUs and {builds.ARCHIVE_NAME} in "
          f"{Path(next(iter(built.values()))).parent}")
    return 0


def cmd_run(args) -> int:
    from .master import Simulation
    from .report import summary_lines

    system_path, system = _load(args, build=not args.no_build, settings=_settings(args))
    system = _apply_swaps(system, args.swap, build=not args.no_build)
    extra = [o for swap in args.swap for o in swap.overrides()]
    name = _default_name(system_path, args.ssv)
    if args.scenario:
        name += f"-{Path(args.scenario).stem}"
    out = _check_out_file(Path(args.out) if args.out else Path("results") / f"{name}.csv")
    recorder = _run_one(Simulation(system, _settings(args, extra)), out)
    for line in summary_lines(recorder):
        print(line)
    print(f"results: {out} ({recorder.rows} rows, {len(recorder.names)} columns)")
    return 0


def cmd_compare(args) -> int:
    from .master import Simulation
    from .report import write_report

    if not args.swap:
        raise UserError("compare: give each variant with --swap component=FILE.fmu")
    system_path, base = _load(args, build=not args.no_build, settings=_settings(args))
    out_dir = Path(args.out) if args.out else Path("results") / "compare"
    if out_dir.exists() and not out_dir.is_dir():
        raise UserError(f"--out {out_dir}: not a folder")
    # every variant is checked (interfaces, connections, parameters, scenario, and the
    # FMUs' own initialisation) before any runs
    variants = [(swap, _apply_swaps(base, [swap], build=not args.no_build))
                for swap in args.swap]
    labels = _variant_labels(variants)
    sims = []
    for swap, system in variants:
        settings = _settings(args, swap.overrides())
        sims.append(Simulation(system, settings))
    for sim in sims:
        _check_initialization(sim.system, sim.settings)
    results = []
    for label, sim in zip(labels, sims):
        _say(f"riser-cosim: running {label}")
        results.append((label, _run_one(sim, out_dir / f"{_safe(label)}.csv")))
    paths = write_report(results, out_dir, plots=not args.no_plots, command=_command_line())
    for line in Path(paths["markdown"]).read_text().splitlines():
        print(line)
    print(f"report: {out_dir} ({', '.join(Path(p).name for p in paths.values())})")
    return 0


def cmd_sweep(args) -> int:
    from . import sweep

    grids = [sweep.parse_grid(text) for text in args.grid]
    ranges = [sweep.parse_range(text) for text in args.range]
    if args.samples is None:
        if ranges:
            raise UserError("sweep: --range needs --samples N (a grid lists its values "
                            "with --grid)")
        cases = sweep.grid_cases(grids)
    else:
        cases = sweep.sample_cases(grids, ranges, args.samples, args.seed)
    axes = [*ranges, *grids] if args.samples is not None else grids
    if args.scheduler is not None and args.workers is not None:
        raise UserError("sweep: --scheduler and --workers exclude each other (the "
                        "cluster at the address has its own workers)")
    if args.workers != 0:
        sweep.require_dask()
    settings = _settings(args)
    _, system = _load(args, build=not args.no_build, settings=settings)
    system = _apply_swaps(system, args.swap, build=not args.no_build)
    for swap in args.swap:
        settings.params.extend(swap.overrides())
    out_dir = Path(args.out) if args.out else Path("results") / "sweep"
    if out_dir.exists() and not out_dir.is_dir():
        raise UserError(f"--out {out_dir}: not a folder")
    sweep.check_cases(system, settings, axes, cases)  # every name and value, before any run
    where = (f"the cluster at {args.scheduler}" if args.scheduler else
             "this process" if args.workers == 0 else "a local Dask cluster")
    _say(f"riser-cosim: sweep of {len(cases)} cases on {where}")
    on_done, bar = sweep.progress_printer(len(cases), args.progress)
    try:
        rows = sweep.run_sweep(system, settings, cases, workers=args.workers,
                               scheduler=args.scheduler, on_done=on_done)
    finally:
        if bar is not None:
            bar.close()
    from .master import communication_points, experiment_times
    from .metrics import final_window
    t0, _, h, n = experiment_times(system, settings)
    paths = sweep.write_results(rows, cases, axes, out_dir, plots=not args.no_plots,
                                command=_command_line(),
                                window=final_window(communication_points(t0, h, n)))
    for line in Path(paths["markdown"]).read_text().splitlines():
        print(line)
    print(f"{sweep.summary(rows)}; results: {out_dir} "
          f"({', '.join(Path(p).name for p in paths.values())})")
    return 0


def cmd_validate(args) -> int:
    from .master import Settings, Simulation

    system_path, system = _load(args, build=False)
    system = _apply_swaps(system, args.swap, build=False)
    extra = [o for swap in args.swap for o in swap.overrides()]
    # the times do not matter here (setupExperiment gets the start time only)
    t0 = system.experiment.start_time
    settings = Settings(start=t0, stop=t0 + 1.0, step=1.0, params=list(args.param) + extra)
    # the interfaces, connections and parameter values, then the FMUs' initialisation
    with Simulation(system, settings) as sim:
        sim.initialize()
    n_values = sum(len(v) for v in sim.plan.values())
    shown = system_path if system_path.suffix.lower() == ".ssp" else system.origin
    print(f"{shown}: valid: {len(system.components)} components, "
          f"{len(system.connections)} connections, {n_values} parameter values; "
          f"schema, FMU interfaces and initialisation check out")
    return 0


def cmd_host_env(argv) -> int:
    try:
        from fmus import hostenv
    except ImportError:
        raise UserError("host-env: this installation has no fmus.hostenv module "
                        "(the host environment helper is not installed)") from None
    result = hostenv.main(list(argv))
    return int(result or 0)


def _safe(label: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "._-=," else "_" for ch in label)


def _command_line() -> str:
    return " ".join([PROG, *sys.argv[1:]]) if sys.argv and sys.argv[0] else PROG


COMMANDS = {"build": cmd_build, "run": cmd_run, "compare": cmd_compare,
            "sweep": cmd_sweep, "validate": cmd_validate}


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv and argv[0] == "host-env":
            return cmd_host_env(argv[1:])
        args = make_parser().parse_args(argv)
        with warnings.catch_warnings():
            # numpy inside a failing FMU warns before the FMU reports its error: the
            # error line says it all
            warnings.simplefilter("ignore", RuntimeWarning)
            return COMMANDS[args.command](args)
    except SystemExit as done:  # --help
        return int(done.code or 0) if not isinstance(done.code, str) else 2
    except UserError as error:
        print(f"{PROG}: error: {error}", file=sys.stderr)
        return error.code
    except KeyboardInterrupt:
        print(f"{PROG}: error: interrupted", file=sys.stderr)
        return 130
    except Exception as error:  # never a traceback; keep the message informative
        message = " ".join(str(error).split()) or "no message"
        print(f"{PROG}: error: unexpected {type(error).__name__}: {message}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
