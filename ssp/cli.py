"""The ``riser-cosim`` command line: build, run, compare, sweep, validate, host-env.

One small parser per subcommand. Every bad input ends with one line on stderr,
``riser-cosim: error: ...``, naming the file, component, variable or value, and a
non-zero exit (2 for bad input, 1 for a run that failed); never a traceback.
"""
from __future__ import annotations

import argparse
import math
import sys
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
    return Swap(comp.strip(), file.strip(), params)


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


def _load(args, build: bool, settings=None):
    """The system of ``args`` with --ssv and FMUs of ours resolved (and built); the
    times of ``settings`` are checked before anything is built."""
    from . import builds
    from .ssd import load_system, read_ssv

    system_path = Path(args.system) if args.system else builds.DEFAULT_SSD
    system = load_system(system_path, fallbacks=(builds.fmus_folder(),))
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


def _run_one(system, settings, out: Path | None):
    """Run; write the CSV (also the good rows of a failed run); return the recorder."""
    from .master import Simulation

    with Simulation(system, settings) as sim:
        try:
            recorder = sim.run()
        except SimulationError as error:
            if out is not None and sim.result is not None and sim.result.rows > 0:
                sim.result.write_csv(out)
                t_last = sim.result.time[-1]
                raise SimulationError(f"{error}; results up to t = {t_last:.6g} s written "
                                      f"to {out}", error.component, error.time, t_last) from None
            raise
    if out is not None:
        recorder.write_csv(out)
    return recorder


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
    from .report import summary_lines

    system_path, system = _load(args, build=not args.no_build, settings=_settings(args))
    extra = []
    for swap in args.swap:
        system = _apply_swap(system, swap, build=not args.no_build)
        extra += [(swap.component, n, v) for n, v in swap.params]
    name = _default_name(system_path, args.ssv)
    if args.scenario:
        name += f"-{Path(args.scenario).stem}"
    out = _check_out_file(Path(args.out) if args.out else Path("results") / f"{name}.csv")
    recorder = _run_one(system, _settings(args, extra), out)
    for line in summary_lines(recorder):
        print(line)
    print(f"results: {out} ({recorder.rows} rows, {len(recorder.names)} columns)")
    return 0


def cmd_compare(args) -> int:
    from .report import write_report

    if not args.swap:
        raise UserError("compare: give each variant with --swap component=FILE.fmu")
    system_path, base = _load(args, build=not args.no_build, settings=_settings(args))
    out_dir = Path(args.out) if args.out else Path("results") / "compare"
    if out_dir.exists() and not out_dir.is_dir():
        raise UserError(f"--out {out_dir}: not a folder")
    variants = []
    for swap in args.swap:  # check every variant before running any
        system = _apply_swap(base, swap, build=not args.no_build)
        variants.append((swap, system))
    labels = [s.label for s, _ in variants]
    if len(set(labels)) != len(labels):
        raise UserError(f"compare: variant {labels[0]!r} is given twice")
    if args.scenario:
        from .scenario import check_scenario
        for swap, system in variants:
            extra = [(swap.component, n, v) for n, v in swap.params]
            check_scenario(_scenario(args), system, _settings(args, extra))
    results = []
    for swap, system in variants:
        _say(f"riser-cosim: running {swap.label}")
        extra = [(swap.component, n, v) for n, v in swap.params]
        csv = out_dir / f"{_safe(swap.label)}.csv"
        results.append((swap.label, _run_one(system, _settings(args, extra), csv)))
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
    for swap in args.swap:
        if swap.params:
            settings.params.extend((swap.component, n, v) for n, v in swap.params)
        system = _apply_swap(system, swap, build=not args.no_build)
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
    paths = sweep.write_results(rows, cases, axes, out_dir, plots=not args.no_plots,
                                command=_command_line())
    for line in Path(paths["markdown"]).read_text().splitlines():
        print(line)
    print(f"{sweep.summary(rows)}; results: {out_dir} "
          f"({', '.join(Path(p).name for p in paths.values())})")
    return 0


def cmd_validate(args) -> int:
    from .interface import check_connections, read_interfaces, resolve_parameters

    _, system = _load(args, build=False)
    for swap in args.swap:
        system = _apply_swap(system, swap, build=False)
    interfaces = read_interfaces(system)
    check_connections(system, interfaces)
    extra = [(s.component, n, v) for s in args.swap for n, v in s.params]
    plan = resolve_parameters(system, interfaces, list(args.param) + extra)
    n_values = sum(len(v) for v in plan.values())
    print(f"{system.origin}: valid: {len(system.components)} components, "
          f"{len(system.connections)} connections, {n_values} parameter values; "
          f"schema and FMU interfaces check out")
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
