"""The ``riser-cosim`` command line: build, run, compare, sweep, validate, plot,
new-controller, build-controller, host-env.

One small parser per subcommand. Every bad input ends with one line on stderr,
``riser-cosim: error: ...``, naming the file, component, variable or value, and a
non-zero exit (2 for bad input, 1 for a run that failed); never a traceback.
"""
from __future__ import annotations

import argparse
import contextlib
import math
import os
import signal
import sys
import warnings
from pathlib import Path

from .errors import (InitializationError, Interrupted, MissingExtraError, SettingsError,
                     SimulationError, UserError, one_line)

# Building and parsing the arguments imports nothing of the engine, the application or
# their libraries (numpy, scipy, fmpy, lxml, tqdm, ...): --help, --version and argument
# errors are quick. Each command imports what it uses (tests/test_cli_startup.py).

PROG = "riser-cosim"
# the option of each ssp.Settings field, for the engine's messages about a field
FLAGS = {"start": "--start", "stop": "--stop", "step": "--step", "algorithm": "--algorithm",
         "record": "--record", "interval": "--interval", "isolate": "--isolate",
         "timeout": "--timeout", "scenario": "--scenario", "solver": "--solver",
         "relative_tolerance": "--tolerance", "max_step": "--max-step",
         "solver_step": "--solver-step"}
TRACEBACK_VARIABLE = "RISER_COSIM_TRACEBACK"  # set to 1: the catch-all prints a traceback


def version() -> str:
    """The installed version of the package, from its metadata."""
    from importlib import metadata

    return metadata.version("riser-cosim")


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
    """An Override that names its --param in messages (``--param plant.EI=1.5e9``)."""
    import dataclasses

    from .description import Override

    item = Override.parse(text, where="--param")
    return dataclasses.replace(item, where=f"--param {item.qualified}={item.text}")


def _swap(text):
    from .riser.variants import parse_swap

    try:
        return parse_swap(text)
    except ValueError as error:
        raise UserError(str(error)) from None


# the values read after the parse, as the engine's and the application's classes read
# them (the parsers import neither); a bad one is worded as argparse words its own errors
_READ_AFTER_PARSING = {"param": ("--param", _param), "swap": ("--swap", _swap)}


def parse_arguments(argv: list[str]) -> argparse.Namespace:
    """The arguments of a command line, every value read (UserError if one is bad)."""
    args = make_parser().parse_args(argv)
    for dest, (option, read) in _READ_AFTER_PARSING.items():
        if hasattr(args, dest):
            try:
                setattr(args, dest, [read(text) for text in getattr(args, dest)])
            except UserError as error:
                raise UserError(f"{args.command}: argument {option}: {error}") from None
    return args


# -- parsers: one per subcommand ---------------------------------------------------

def _system_arguments(p, swap_help):
    p.add_argument("system", nargs="?", metavar="SYSTEM",
                   help="an .ssd file, an .ssp archive or a folder with SystemStructure.ssd "
                        "(default: the paper scenario, ssp/riser/riser.ssd with paper.ssv)")
    p.add_argument("--ssv", metavar="FILE.ssv",
                   help="use this parameter set wherever the system binds an .ssv file "
                        "(e.g. ssp/riser/faults_midrun.ssv)")
    p.add_argument("--param", action="append", default=[],
                   metavar="component.name=value",
                   help="set an FMU parameter after the .ssd/.ssv bindings (repeatable)")
    p.add_argument("--swap", action="append", default=[],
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
    _fmu_dir_argument(p)
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="show a progress bar (default: on a terminal, for long runs)")
    p.add_argument("--scenario", metavar="FILE.json",
                   help="apply the time-stamped changes of this scenario (libcosim's JSON "
                        "scenario format; examples in ssp/riser/scenarios/) during the run")
    p.add_argument("--isolate", action="store_true",
                   help="run each FMU in a worker process of its own, so an FMU that "
                        "crashes or hangs cannot take the run down (for third-party FMUs)")
    p.add_argument("--timeout", type=_float("--timeout"), metavar="SECONDS",
                   help="with --isolate: the longest any one FMI call may take")
    g = p.add_argument_group(
        "model exchange FMUs", "integrating a model exchange FMU between communication "
        "points (an FMU offering only model exchange, or a component with "
        'implementation="ModelExchange" in the .ssd)')
    g.add_argument("--solver", choices=("cvode", "euler"), default="cvode",
                   help="cvode: variable step, error-controlled, state events located to "
                        "the tolerance (default); euler: forward Euler, fixed step")
    g.add_argument("--tolerance", type=_float("--tolerance"), default=1e-5,
                   metavar="RTOL",
                   help="cvode's relative tolerance (default 1e-5; absolute: RTOL times "
                        "each state's nominal value)")
    g.add_argument("--max-step", type=_float("--max-step"), metavar="SECONDS",
                   help="cvode's longest internal step (default: no limit)")
    g.add_argument("--solver-step", type=_float("--solver-step"), metavar="SECONDS",
                   help="euler's internal step (default: the communication step; a "
                        "communication step is cut into equal steps no longer than this)")


def _fmu_dir_argument(p):
    p.add_argument("--fmu-dir", metavar="DIR",
                   help="build and find the FMUs of ours in DIR (default: fmus/ of a source "
                        "checkout, else the user cache; see 'riser-cosim build')")


def _workers_argument(p):
    p.add_argument("--workers", type=_count("--workers", minimum=0), metavar="N",
                   help="worker processes of the local Dask cluster (default: one per CPU; "
                        "0: run the cases one by one in this process, no Dask needed)")


def _build_parser(sub):
    p = sub.add_parser("build", help="build every FMU and the .ssp archive",
                       description="Build every FMU (plant, actuator, each controller "
                                   "variant) and riser.ssp into DIR (default: fmus/ of a "
                                   "source checkout, else the user cache).")
    p.add_argument("dir", nargs="?", metavar="DIR",
                   help="destination folder (default: fmus/ of a source checkout, else "
                        "the user cache, $RISER_COSIM_CACHE if set)")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                   help="FMI version: 2 (default) writes DIR/*.fmu, 3 writes the FMI 3.0 "
                        "editions (pythonfmu3) and their riser.ssp into DIR/fmi3/")
    p.add_argument("--native", action="store_true",
                   help="build the native editions (C only, no Python needed to run them) "
                        "and their riser.ssp into DIR/native/ (with --fmi 3: "
                        "DIR/native/fmi3/)")


def _run_parser(sub):
    p = sub.add_parser("run", help="run one system, write a CSV",
                       description="Run a system description and write its results as CSV "
                                   "(time, then one column per component.variable).")
    _system_arguments(p, "replace a component's FMU (repeatable)")
    _run_arguments(p)
    p.add_argument("--out", metavar="FILE.csv",
                   help="result file (default: results/<system>.csv)")
    p.add_argument("--record", action="append", default=[], metavar="PATTERN[,PATTERN...]",
                   help="record only the columns matching these fnmatch patterns, e.g. "
                        "'plant.tip_*' (repeatable; default: every output and connected "
                        "input); outputs neither recorded nor connected are not read")
    p.add_argument("--interval", type=_float("--interval"), metavar="SECONDS",
                   help="record every SECONDS (a whole multiple of the step) and the last "
                        "point; between them only connected outputs are read")


def _compare_parser(sub):
    p = sub.add_parser("compare", help="run variants, write the metrics table and plots",
                       description="Run the system once per --swap variant and write "
                                   "metrics.md, metrics.csv, one CSV per variant and plots.")
    _system_arguments(p, "one variant: component=FILE.fmu, optionally with parameters of "
                         "that component: controller=afftc.fmu@P_d=1e-4,P_e=1e-4 "
                         "(repeat for each variant)")
    _run_arguments(p)
    p.add_argument("--out", metavar="DIR", help="report folder (default: results/compare)")
    p.add_argument("--no-plots", action="store_true", help="skip the plots")
    _y_range_argument(p)


def _sweep_parser(sub):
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
    _workers_argument(p)
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on an existing Dask cluster (e.g. tcp://host:8786); its "
                        "workers need this package installed; the FMUs are sent to them")
    p.add_argument("--out", metavar="DIR", help="results folder (default: results/sweep)")
    p.add_argument("--no-plots", action="store_true", help="skip the plot")


def _validate_parser(sub):
    p = sub.add_parser("validate", help="check a system against the schema and the FMUs",
                       description="Check the description against the SSP schemas of its "
                                   "version (1.0 or 2.0) and "
                                   "every connection and parameter against the FMUs.")
    _system_arguments(p, "check with this component FMU instead (repeatable)")
    _fmu_dir_argument(p)


def _paper_parser(sub):
    p = sub.add_parser("paper", help="regenerate the paper reproduction (docs/paper.md)",
                       description="Run every case of the paper reproduction (variants, "
                                   "claims, sensitivity, tuned gains under faults) and "
                                   "write paper.md, paper_data.json and the figures.")
    p.add_argument("--out", metavar="DIR", help="folder of the document (default: docs/); "
                                                "tuned gains are read from "
                                                "DIR/tune_afftc.json and DIR/tune_pd.json")
    _workers_argument(p)
    p.add_argument("--no-build", action="store_true",
                   help="do not build missing or stale FMUs of ours first")
    _fmu_dir_argument(p)
    p.add_argument("--no-plots", action="store_true", help="skip the figures")


def _tune_parser(sub):
    p = sub.add_parser("tune", help="tune controller parameters against an objective",
                       description="Tune the named controller parameters with scipy's "
                                   "differential evolution, each candidate a whole "
                                   "co-simulation (in parallel on a Dask cluster, or here "
                                   "with --workers 0). Objective terms: settling, "
                                   "rms_force, chattering, peak_force or any metric column; "
                                   "default settling + rms_force + chattering.")
    _system_arguments(p, "replace a component's FMU (repeatable)")
    _run_arguments(p)
    p.add_argument("--controller", default="afftc",
                   help="controller variant of ours to tune (afftc, pd, ...; default afftc)")
    p.add_argument("--tune", action="append", default=[], metavar="NAME[,NAME...]=low:high",
                   help="a tuned value set into every named controller parameter "
                        "(repeatable; searched in log10 if the bounds are positive and a "
                        "decade or more apart)")
    p.add_argument("--objective", action="append", default=[], metavar="TERM[=WEIGHT]",
                   help="an objective term and its weight (repeatable)")
    p.add_argument("--maxiter", type=_count("--maxiter"), default=4,
                   help="generations of differential evolution (default 4)")
    p.add_argument("--popsize", type=_count("--popsize"), default=6,
                   help="population per tuned variable (default 6)")
    p.add_argument("--seed", type=_count("--seed", minimum=0), default=0)
    _workers_argument(p)
    p.add_argument("--out", metavar="FILE.json",
                   help="result file (default: results/tune_<controller>.json)")


def _y_range_argument(p):
    from .riser.choices import SPREAD, Y_RANGES

    p.add_argument("--y-range", choices=Y_RANGES, default="auto",
                   help="time-series figures: one y-range shared by every variant (one "
                        "panel per signal), or each variant on its own (a row of panels "
                        "each); auto: per variant when the peaks differ by more than "
                        f"{SPREAD:g}x (default)")


def _plot_parser(sub):
    p = sub.add_parser("plot", help="draw the figures of a run or compare result",
                       description="Draw the tip offsets, the deflection surface (Fig. 2) "
                                   "and the command and force (Fig. 3) of result CSVs of "
                                   "'run' or 'compare' (a compare folder: every variant), "
                                   "or the columns chosen with --vars. Needs matplotlib "
                                   "(the plots extra).")
    p.add_argument("results", nargs="+", metavar="RESULT",
                   help="a result CSV, or a compare folder (each CSV is one variant)")
    p.add_argument("--out", metavar="DIR",
                   help="folder of the figures (default: the folder of the first result)")
    p.add_argument("--vars", metavar="COLUMN,...",
                   help="plot only these columns (component.variable, comma-separated), "
                        "one panel each")
    _y_range_argument(p)


def _new_controller_parser(sub):
    p = sub.add_parser("new-controller", help="write a pythonfmu controller to fill in",
                       description="Write NAME.py, a pythonfmu 0.7.0 controller script with "
                                   "the riser system's controller interface and a compute() "
                                   "to fill in (as written: a damper), beside "
                                   "pythonfmu_compat.py, test_NAME.py and README.md.")
    p.add_argument("name", metavar="NAME", help="the model identifier (a Python name)")
    p.add_argument("--dir", metavar="DIR", help="folder for the files (default: ./NAME)")


def _build_controller_parser(sub):
    p = sub.add_parser("build-controller", help="build a controller script into an FMU",
                       description="Build a pythonfmu slave script (e.g. from new-controller) "
                                   "into an FMU, with the pythonfmu 0.7.0 workarounds packed "
                                   "beside it.")
    p.add_argument("script", metavar="SCRIPT.py", help="the slave script")
    p.add_argument("--out", metavar="FILE.fmu",
                   help="the FMU to write (default: SCRIPT.fmu beside the script)")


def _host_env_parser(sub):
    sub.add_parser("host-env", help="print the environment for running our FMUs in "
                                    "non-Python hosts (fmus.hostenv)", add_help=False)


class _Version(argparse.Action):
    """``--version``: the version line, read from the package metadata only when asked
    (importing importlib.metadata takes longer than building every parser)."""

    def __init__(self, option_strings, dest, help=None):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS,
                         help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(_version_line())
        parser.exit()


def make_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description="Co-simulate the riser-vessel system, or any "
                                            "system of FMI 1.0, 2.0 and 3.0 FMUs "
                                            "(SSP 1.0 and 2.0).")
    parser.add_argument("--version", action=_Version,
                        help="print the version of the package and exit")
    parser.add_argument("--traceback", action="store_true",
                        help=f"for developers: an unexpected error prints its traceback "
                             f"(also with {TRACEBACK_VARIABLE}=1)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for add in (_build_parser, _run_parser, _compare_parser, _sweep_parser,
                _validate_parser, _paper_parser, _tune_parser, _plot_parser,
                _new_controller_parser, _build_controller_parser, _host_env_parser):
        add(sub)
    return parser


# -- what every command shares ------------------------------------------------------

def _say(message: str) -> None:
    print(message, file=sys.stderr)


def _warn(message: str) -> None:
    _say(f"{PROG}: warning: {one_line(message)}")


def _load(args, build: bool, settings=None):
    """(path, system) of ``args``; the times of ``settings`` (an ssp.Settings) are
    checked before anything is built."""
    from .riser import builds
    from .riser.systems import load

    system_path, system = load(args.system, args.ssv, warn=_warn)
    if settings is not None:
        _warn_late_events(system, settings)
    return system_path, (builds.ensure_built(system, _say) if build else system)


def _warn_late_events(system, settings) -> None:
    """Check the times; one warning line for the scenario changes after the run."""
    from .cosim import experiment_times
    from .cosim.scenario import late_warning

    _, _, h, n = experiment_times(system, settings)
    if settings.scenario is not None:
        message = late_warning(settings.scenario, h, n)
        if message:
            _warn(message)


def _swapped(system, swaps, build: bool):
    from .riser.variants import apply_swaps

    return apply_swaps(system, swaps, build, say=_say, warn=_warn)


def _settings(args, extra_params=()):
    """The ssp.Settings of the run options of ``args``."""
    from .cosim import Settings

    return Settings(start=args.start, stop=args.stop, step=args.step,
                    algorithm=args.algorithm, params=[*args.param, *extra_params],
                    progress=args.progress, scenario=_scenario(args),
                    isolate=args.isolate, timeout=args.timeout, solver=args.solver,
                    relative_tolerance=args.tolerance, max_step=args.max_step,
                    solver_step=args.solver_step,
                    record=tuple(p.strip() for text in getattr(args, "record", ())
                                 for p in text.split(",") if p.strip()),
                    interval=getattr(args, "interval", None))


def _inputs(args, system_path: Path | None = None, systems=()) -> list[Path]:
    """The files a run reads: system, parameter sets, scenario, FMUs (never outputs)."""
    paths = [Path(p) for p in (args.system, args.ssv, getattr(args, "scenario", None)) if p]
    paths += [Path(swap.file) for swap in args.swap]
    if system_path is not None:
        paths.append(system_path)
    for system in systems:
        paths.append(Path(system.origin))
        for comp in system.components:
            paths.append(Path(comp.source))
            paths += [Path(b.source) for b in comp.bindings if b.source]
    return paths


def _scenario(args):
    """The --scenario file, read (and its form checked) once per command."""
    if not getattr(args, "scenario", None):
        return None
    if getattr(args, "_scenario_read", None) is None:
        from .cosim import read_scenario

        args._scenario_read = read_scenario(args.scenario)
    return args._scenario_read


def _out_folder(args, default: str, inputs=()) -> Path:
    from .cosim.files import check_writable

    out_dir = Path(args.out) if args.out else Path("results") / default
    check_writable(out_dir, "--out", folder=True)
    for path in inputs:  # a file the report would write over
        if Path(path).resolve().parent == out_dir.resolve() and Path(path).suffix in (
                ".csv", ".md", ".png"):
            raise UserError(f"--out {out_dir}: the report would overwrite {path}, one of "
                            f"the run's own inputs")
    return out_dir


@contextlib.contextmanager
def _engine_log():
    """While a command runs, the records of logger ``ssp`` at INFO and above are printed
    as lines of this program on stderr only (not passed on to the root logger's
    handlers): ``warning:`` for WARNING and above, ``note:`` below."""
    import logging  # here: importing it would cost --help more than argparse does

    class LogLines(logging.Handler):
        """The stream is looked up per record, so a caller's redirection of stderr is
        followed."""

        def emit(self, record: logging.LogRecord) -> None:
            try:
                label = "warning" if record.levelno >= logging.WARNING else "note"
                print(f"{PROG}: {label}: {one_line(record.getMessage())}", file=sys.stderr)
            except Exception:  # as logging does: a broken record never stops the command
                self.handleError(record)

    logger = logging.getLogger("ssp")
    handler = LogLines(logging.INFO)
    saved = logger.propagate, logger.level
    logger.addHandler(handler)
    logger.propagate = False
    logger.setLevel(logging.INFO)
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.propagate = saved[0]
        logger.setLevel(saved[1])


def _one_line(error: BaseException) -> str:
    return one_line(error) or type(error).__name__


def _command_line() -> str:
    return " ".join([PROG, *sys.argv[1:]]) if sys.argv and sys.argv[0] else PROG


# -- commands -----------------------------------------------------------------------

def cmd_build(args) -> int:
    from .riser import builds

    dest = Path(args.dir) if args.dir else None
    if args.native:
        built = builds.build_native(dest, args.fmi, _say)
    else:
        built = (builds.build_fmi3 if args.fmi == 3 else builds.build)(dest, _say)
    print(f"built {len(built)} FMUs and {builds.ARCHIVE_NAME} in "
          f"{Path(next(iter(built.values()))).parent}")
    return 0


def cmd_run(args) -> int:
    from .cosim import Simulation, run_to_csv
    from .cosim.files import check_writable
    from .riser.systems import default_name

    system_path, system = _load(args, build=not args.no_build, settings=_settings(args))
    system = _swapped(system, args.swap, build=not args.no_build)
    extra = [o for swap in args.swap for o in swap.overrides()]
    name = default_name(system_path, args.ssv, args.scenario)
    out = Path(args.out) if args.out else Path("results") / f"{name}.csv"
    check_writable(out, "--out", _inputs(args, system_path, [system]))
    recorder = run_to_csv(Simulation(system, _settings(args, extra)), out)
    if args.interval is None:  # the metrics need every step (the chattering index)
        from .riser.report import summary_lines  # after the run: not before its first step

        for line in summary_lines(recorder):
            print(line)
    print(f"results: {out} ({recorder.rows} rows, {len(recorder.names)} columns)")
    return 0


def cmd_compare(args) -> int:
    import dataclasses

    from .cosim import Simulation, check_initialization, run_to_csv
    from .cosim.files import check_outputs
    from .inputs import read_text
    from .riser import batch
    from .riser.report import clear_previous, report_files, write_report
    from .riser.variants import safe_name, variant_labels

    if not args.swap:
        raise UserError("compare: give each variant with --swap component=FILE.fmu")
    base_path, base = _load(args, build=not args.no_build, settings=_settings(args))
    out_dir = _out_folder(args, "compare", _inputs(args, base_path, [base]))
    # every variant is checked (interfaces, connections, parameters, scenario, and the
    # FMUs' own initialisation) before any runs
    variants = [(swap, _swapped(base, [swap], build=not args.no_build)) for swap in args.swap]
    labels = variant_labels(variants)
    csvs = [out_dir / f"{safe_name(label)}.csv" for label in labels]
    check_outputs([*(("the report", path) for path in report_files(out_dir, not args.no_plots)),
                   *((f"--swap {swap.text}", csv) for (swap, _), csv in zip(variants, csvs))],
                  _inputs(args, base_path, [base]))
    sims = [Simulation(system, _settings(args, swap.overrides())) for swap, system in variants]
    for sim in sims:
        check_initialization(sim.system, sim.settings)
    clear_previous(out_dir)  # the files of an earlier comparison in this folder
    tasks = [(label, sim.system, sim.settings, csv) for label, sim, csv in zip(labels, sims, csvs)]

    def run_variant(task, workdir):
        """One variant's run, its CSV written as it goes (kept up to a failure)."""
        label, system, settings, csv = task
        _say(f"riser-cosim: running {label}")
        return run_to_csv(Simulation(system, dataclasses.replace(settings, workdir=workdir)),
                          csv)
    # one after the other here; the first variant that fails ends the comparison with
    # its own error (and exit status)
    with batch.Batch(workers=0, command="compare") as runner:
        results = [(done.task[0], done.value)
                   for done in runner.imap(run_variant, tasks, fail_fast=True)]
    paths = write_report(results, out_dir, plots=not args.no_plots, command=_command_line(),
                         csvs=csvs, warn=_warn, y_range=args.y_range)
    for line in read_text(paths["markdown"], "report").splitlines():
        print(line)
    print(f"report: {out_dir} ({', '.join(Path(p).name for p in paths.values())})")
    return 0


def cmd_sweep(args) -> int:
    from .cosim import communication_points, experiment_times
    from .riser import batch, sweep
    from .riser.metrics import final_window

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
        batch.require_dask("sweep")
    settings = _settings(args)
    system_path, system = _load(args, build=not args.no_build, settings=settings)
    system = _swapped(system, args.swap, build=not args.no_build)
    for swap in args.swap:
        settings.params.extend(swap.overrides())
    out_dir = _out_folder(args, "sweep", _inputs(args, system_path, [system]))
    sweep.check_cases(system, settings, axes, cases)  # every name and value, before any run
    where = (f"the cluster at {args.scheduler}" if args.scheduler else
             "this process" if args.workers == 0 else "a local Dask cluster")
    _say(f"riser-cosim: sweep of {len(cases)} cases on {where}")
    on_done, bar = sweep.progress_printer(len(cases), args.progress)
    t0, _, h, n = experiment_times(system, settings)
    window = final_window(communication_points(t0, h, n))
    results = sweep.ResultsFile(out_dir / "sweep.csv", axes)  # grows as the cases end
    try:
        with contextlib.closing(sweep.sweep_rows(system, settings, cases,
                                                 workers=args.workers,
                                                 scheduler=args.scheduler)) as rows:
            for case, row in rows:
                results.add(case, row)
                if on_done is not None:
                    on_done(row)
    except BaseException as stop:  # keep the cases that finished
        if bar is not None:
            bar.close()
        if not results.count:
            results.discard()
            raise
        sweep.finish_results(results, cases, axes, plots=False, command=_command_line(),
                             window=window)
        if not isinstance(stop, KeyboardInterrupt):
            raise
        signum = getattr(stop, "signum", 2)
        stopped = Interrupted(signum)
        raise Interrupted(signum, f"interrupted by {stopped.name}; the {results.count} of "
                          f"{len(cases)} cases that finished are in "
                          f"{results.path}") from None
    if bar is not None:
        bar.close()
    paths = sweep.finish_results(results, cases, axes, plots=not args.no_plots,
                                 command=_command_line(), window=window, warn=_warn)
    with open(paths["markdown"], encoding="utf-8") as table:
        for line in table:
            print(line, end="")
    print(f"{sweep.counts(results.count, results.failed)}; results: {out_dir} "
          f"({', '.join(Path(p).name for p in paths.values())})")
    return 0


def cmd_validate(args) -> int:
    from .cosim import Settings, Simulation

    system_path, system = _load(args, build=False)
    system = _swapped(system, args.swap, build=False)
    extra = [o for swap in args.swap for o in swap.overrides()]
    # the times do not matter here (setupExperiment gets the start time only)
    t0 = system.experiment.start_time
    settings = Settings(start=t0, stop=t0 + 1.0, step=1.0, params=[*args.param, *extra])
    # the interfaces, connections and parameter values, then the FMUs' initialisation
    with Simulation(system, settings) as sim:
        sim.initialize()
    n_values = sum(len(v) for v in sim.plan.values())
    shown = system_path if system_path.suffix.lower() == ".ssp" else system.origin
    # connections from system connectors are resolved into feeds of component variables
    n_connections = len(system.connections) + len(system.feeds)
    print(f"{shown}: valid: {len(system.components)} components, "
          f"{n_connections} connections, {n_values} parameter values; "
          f"schema, FMU interfaces and initialisation check out")
    if system.experiment.step_size is None:
        print(f"{PROG}: note: {shown} gives no communication step size: run it with "
              f"--step", file=sys.stderr)
    return 0


def cmd_paper(args) -> int:
    from .riser import batch, builds, paper
    from .riser.systems import load

    if args.workers != 0:
        batch.require_dask("paper")
    _, system = load(None, None, warn=_warn)
    if not args.no_build:
        system = builds.ensure_built(system, _say)
    out_dir = Path(args.out) if args.out else Path("docs")
    if out_dir.exists() and not out_dir.is_dir():
        raise UserError(f"--out {out_dir}: not a folder")
    paths = paper.make(system, out_dir, workers=args.workers, build=not args.no_build,
                       plots=not args.no_plots, say=_say)
    print(f"paper: {paths['document']} ({', '.join(Path(p).name for p in paths.values())})")
    return 0


def cmd_tune(args) -> int:
    import json

    from .cosim import experiment_times
    from .cosim.files import check_writable, write_text
    from .riser import batch, runs, sweep
    from .riser import tune as tuning

    if not args.tune:
        raise UserError("tune: give at least one --tune NAME[,NAME...]=low:high")
    if args.swap:
        raise UserError("tune: --swap is not used; choose the controller with --controller")
    variables = [tuning.parse_tuned(text) for text in args.tune]
    terms = tuning.parse_objective(args.objective)
    tuning.check_terms(terms, args.controller)
    if args.workers != 0:
        batch.require_dask("tune")
    settings = _settings(args)
    out = Path(args.out) if args.out else Path("results") / f"tune_{args.controller}.json"
    check_writable(out, "--out", _inputs(args))
    system_path, system = _load(args, build=not args.no_build, settings=settings)
    check_writable(out, "--out", _inputs(args, system_path, [system]))
    variant_system = runs.controller_system(system, args.controller, build=not args.no_build,
                                            say=_say)
    t0, stop, h, n = experiment_times(variant_system, settings)
    # every name and range is checked against the FMU before anything runs
    axes = [sweep.parse_range(f"controller.{name}={v.low!r}:{v.high!r}")
            for v in variables for name in v.names]
    sweep.check_cases(variant_system, settings, axes, [sweep.Case(1, ())])
    base = tuple((o.component, o.name, o.text) for o in args.param)
    with batch.Batch(workers=args.workers, command="tune") as runner:
        tuner = tuning.Tuner({args.controller: variant_system}, args.controller, variables,
                             terms, base, args.step, args.stop, args.scenario,
                             run_length=n * h, runner=runner)
        _say(f"riser-cosim: tuning {'; '.join(v.label for v in variables)} of "
             f"{args.controller} (differential evolution, up to {args.maxiter} generations)")
        result = tuning.tune(tuner, args.maxiter, args.popsize, args.seed)
    result["command"] = _command_line()
    result["note"] = tuning.note(result)
    write_text(out, json.dumps(result, indent=1, sort_keys=True) + "\n")
    for name, value in result["parameters"].items():
        print(f"{name} = {value:.6g}")
    print(f"objective {result['objective']:.4g} (before tuning "
          f"{result['reference_objective']:.4g}), {result['evaluations']} runs")
    print(result["note"])
    print(f"results: {out}")
    return 0


def cmd_plot(args) -> int:
    from .riser import plot

    plot.require_matplotlib("plot")
    results = plot.read_results(args.results)
    first = Path(args.results[0])
    out_dir = Path(args.out) if args.out else (first if first.is_dir() else first.parent)
    if out_dir.exists() and not out_dir.is_dir():
        raise UserError(f"--out {out_dir}: not a folder")
    # figures of one CSV are named after it; a compare folder's keep the report's names
    prefix = "" if first.is_dir() or len(results) > 1 else f"{first.stem}_"
    columns = [c.strip() for c in args.vars.split(",") if c.strip()] if args.vars else None
    if args.vars is not None and not columns:
        raise UserError("plot --vars: give one or more columns, comma-separated")
    paths = plot.plot_results(results, out_dir, prefix, columns, args.y_range)
    print(f"figures: {', '.join(str(p) for p in paths.values())}")
    return 0


def cmd_new_controller(args) -> int:
    from .riser import newcontroller

    files = newcontroller.write_controller(args.name, args.dir)
    script = files["script"]
    print(f"wrote {', '.join(str(p) for p in files.values())}")
    print(f"next: riser-cosim build-controller {script} && riser-cosim run --swap "
          f"controller={script.with_suffix('.fmu')} --stop 60")
    return 0


def cmd_build_controller(args) -> int:
    from .riser import newcontroller

    fmu = newcontroller.build_controller(args.script, args.out)
    print(f"built {fmu}")
    return 0


def cmd_host_env(argv) -> int:
    from fmus import hostenv

    # its arguments checked first by a parser of ours: a bad one is one error line
    hostenv.create_command_parser(_Parser(prog=f"{PROG} host-env")).parse_args(list(argv))
    return int(hostenv.main(list(argv)) or 0)


COMMANDS = {"build": cmd_build, "run": cmd_run, "compare": cmd_compare,
            "sweep": cmd_sweep, "validate": cmd_validate, "paper": cmd_paper,
            "tune": cmd_tune, "plot": cmd_plot, "new-controller": cmd_new_controller,
            "build-controller": cmd_build_controller}


def error_line(error: UserError) -> str:
    """The message of an error as this command line says it: a :class:`SettingsError`
    names the fields by their options (:data:`FLAGS`), and a missing FMU of ours says
    how to make it."""
    if isinstance(error, SettingsError):
        return error.phrased(FLAGS)
    # a MissingFmuError comes from the description, imported by the command that raised
    # it: until then no error is one (and an argument error imports nothing more)
    interface = sys.modules.get("ssp.description.interface")
    if interface is not None and isinstance(error, interface.MissingFmuError):
        from .riser import builds

        if builds.recipe_for(error.path.name) is not None:
            return f"{error}; run '{PROG} build' or fix the source"
    return str(error)


def _version_line() -> str:
    from importlib import metadata

    try:
        return f"{PROG} {version()}"
    except metadata.PackageNotFoundError:
        return f"{PROG} (version unknown: the package is not installed; pip install -e .)"


def exit_status(error: BaseException) -> int:
    """The process exit status of a command that ended with ``error``: 128 + n for
    signal n, 1 for an FMU that failed during the run or a missing extra, 2 for bad
    input (a bad file, name or value, or an FMU that refused it in initialisation)."""
    if isinstance(error, Interrupted):
        return 128 + error.signum
    if isinstance(error, InitializationError):
        return 2
    if isinstance(error, (SimulationError, MissingExtraError)):
        return 1
    return 2


def _interrupt(signum, frame):
    raise Interrupted(signum)


@contextlib.contextmanager
def _signals_while_loading():
    """SIGTERM and SIGHUP raise Interrupted (as SIGINT raises KeyboardInterrupt) while
    the engine is imported, before :func:`ssp.cosim.catch_signals` takes over: a signal
    then too ends the command with one line. Only in place of the default handlers."""
    taken = {}
    for number in (signal.SIGTERM, signal.SIGHUP):
        if signal.getsignal(number) == signal.SIG_DFL:
            with contextlib.suppress(ValueError):  # not the main thread: leave them
                taken[number] = signal.signal(number, _interrupt)
    try:
        yield
    finally:
        for number, previous in taken.items():
            signal.signal(number, previous)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status.

    SIGTERM and SIGHUP end a command like Ctrl-C (temporary folders removed, results so
    far kept, a message naming the signal, exit status 128 + its number)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--version"]:  # before the engine is imported: fast, and without it
        print(_version_line())
        return 0
    wants_traceback = ("--traceback" in argv[:1]
                       or os.environ.get(TRACEBACK_VARIABLE, "") not in ("", "0"))
    try:
        if argv[:1] == ["host-env"]:
            return _run(cmd_host_env, argv[1:])
        with _signals_while_loading():  # a signal while the arguments are read: one line
            args = parse_arguments(argv)
        return _run(COMMANDS[args.command], args, getattr(args, "fmu_dir", None))
    except SystemExit as done:  # --help
        return int(done.code or 0) if not isinstance(done.code, str) else 2
    except UserError as error:
        print(f"{PROG}: error: {error_line(error)}", file=sys.stderr)
        return exit_status(error)
    except OSError as error:  # a file the system refuses: bad input, not a fault of ours
        if wants_traceback:
            import traceback

            traceback.print_exc()
        where = f"{error.filename}: " if error.filename else ""
        print(f"{PROG}: error: {where}{error.strerror or _one_line(error)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as stop:
        if not isinstance(stop, Interrupted):
            stop = Interrupted(signal.SIGINT)
        print(f"{PROG}: error: {stop}", file=sys.stderr)
        return exit_status(stop)
    except Exception as error:  # never a traceback; keep the message informative
        if wants_traceback:
            import traceback

            traceback.print_exc()
        message = one_line(error) or "no message"
        print(f"{PROG}: error: unexpected {type(error).__name__}: {message}", file=sys.stderr)
        return 1


def _run(command, args, fmu_dir=None) -> int:
    """``command(args)`` as every command runs: SIGTERM and SIGHUP as Ctrl-C, the
    engine's log as lines on stderr, the FMUs of ours in ``fmu_dir``."""
    with _signals_while_loading():  # a signal while the engine is imported: one line too
        from .cosim import catch_signals
        from .riser import builds

    try:
        with catch_signals() as interrupts, _engine_log(), warnings.catch_warnings(), \
                builds.fmus_in(fmu_dir):
            # numpy inside a failing FMU warns before the FMU reports its error: the
            # error line says it all
            warnings.simplefilter("ignore", RuntimeWarning)
            try:
                return command(args)
            except Exception:
                if interrupts.seen:  # a signal inside an FMU's Python, reported by it
                    raise Interrupted(interrupts.seen) from None  # as a failed call
                raise
    finally:
        # pythonfmu 0.7.0 FMUs loaded by this process (ours arm it themselves) would
        # otherwise abort at exit: put their clean-up in order while they are loaded.
        # A pythonfmu FMU imports pythonfmu into this interpreter: without it in
        # sys.modules no such FMU was loaded and there is nothing to arm
        if "pythonfmu" in sys.modules:
            from fmus.pythonfmu_compat import arm_exit_fix

            arm_exit_fix()


if __name__ == "__main__":
    sys.exit(main())
