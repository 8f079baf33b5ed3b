"""Parameter sweeps: many whole co-simulations, one results row each, on Dask distributed.

A sweep is a list of :class:`Case` s, each a set of parameter values (component, name,
text) applied after the .ssd/.ssv bindings and --param, like --param. The cases are

- every combination of the ``--grid component.name=v1,v2,...`` axes (itertools.product,
  in the order the axes are given, the last one varying fastest), or
- ``--samples N`` cases drawn with ``numpy.random.default_rng(seed)``: every
  ``--range component.name=lo:hi`` uniformly in [lo, hi), every --grid axis uniformly
  among its values.

Each case is one task: :func:`run_case` builds its own :class:`ssp.cosim.Simulation`
(its own FMU instances, loaded in the worker process) from plain data, the system
description (a frozen dataclass of names, paths and values) and the settings, and returns
a plain dict: the case's metrics (``ssp.riser.metrics.run_metrics``, the columns of the
comparison report) or its error. A case that fails (an FMU that rejects a value at
initialisation, a run that diverges, even a worker process that dies) becomes a row with
its error; the other cases go on.

Where the tasks run: ``workers=0`` one after the other in this process (no Dask
needed); otherwise a ``dask.distributed.LocalCluster(n_workers, threads_per_worker=1,
processes=True)`` on this machine, or an existing cluster at ``scheduler`` (its workers
must see the FMU files at the same paths and have this package installed). One thread
per worker process: pythonfmu slaves run Python code under the GIL, so processes, not
threads, give parallel co-simulations.
"""
from __future__ import annotations

import csv
import io
import itertools
import logging
import math
import os
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..cosim import Simulation, experiment_times
from ..cosim.files import ensure_folder, write_text
from ..cosim.scenario import schedule
from ..description import Override, read_interfaces, resolve_parameters
from ..description.interface import lookup
from ..description.plans import coerce, settable
from ..errors import UserError
from . import plot
from .metrics import METRIC_COLUMNS
from .report import HEADINGS, format_cell, metrics_of, titles
from .signals import DIRECTIONS

INSTALL_HINT = ("install the sweeps extra (pip install 'riser-cosim[sweeps]'), or run the "
                "cases one after the other in this process with --workers 0")


# -- axes and cases ---------------------------------------------------------------------

class _Axis:
    """What every axis has: ``component``, ``name`` and the option ``text`` it came from."""

    @property
    def key(self) -> str:
        return f"{self.component}.{self.name}"


@dataclass(frozen=True)
class GridAxis(_Axis):
    """``component.name=v1,v2,...``: the values as given (the FMU's type decides)."""

    component: str
    name: str
    values: tuple[str, ...]
    text: str


@dataclass(frozen=True)
class RangeAxis(_Axis):
    """``component.name=lo:hi``: a Real parameter drawn uniformly in [lo, hi)."""

    component: str
    name: str
    low: float
    high: float
    text: str


@dataclass(frozen=True)
class Case:
    number: int                              # 1-based, the row order of the table
    params: tuple[tuple[str, str, str], ...]  # (component, name, text)

    @property
    def label(self) -> str:
        return ", ".join(f"{c}.{n}={v}" for c, n, v in self.params)

    def overrides(self) -> list[Override]:
        """The case's values as parameter overrides, named by the case in errors."""
        return [Override(c, n, v, f"case {self.number} ({c}.{n}={v})")
                for c, n, v in self.params]


def _split(text: str, option: str, form: str) -> tuple[str, str, str]:
    name, eq, rest = text.partition("=")
    comp, dot, var = name.strip().partition(".")
    if not (eq and dot and comp.strip() and var.strip() and rest.strip()):
        raise UserError(f"{option} {text!r}: expected {form}")
    return comp.strip(), var.strip(), rest.strip()


def parse_grid(text: str) -> GridAxis:
    """``component.name=v1,v2,...`` -> a :class:`GridAxis` (UserError if malformed)."""
    comp, var, rest = _split(text, "--grid", "component.name=v1,v2,...")
    values = tuple(v.strip() for v in rest.split(","))
    if any(not v for v in values):
        raise UserError(f"--grid {text!r}: empty value in {rest!r}")
    if len(set(values)) != len(values):
        raise UserError(f"--grid {text!r}: a value is listed twice")
    return GridAxis(comp, var, values, text)


def parse_range(text: str) -> RangeAxis:
    """``component.name=lo:hi`` -> a :class:`RangeAxis` (UserError if malformed)."""
    comp, var, rest = _split(text, "--range", "component.name=low:high")
    low_text, colon, high_text = rest.partition(":")
    if not colon:
        raise UserError(f"--range {text!r}: expected component.name=low:high")
    bounds = []
    for bound in (low_text, high_text):
        try:
            value = float(bound)
        except ValueError:
            raise UserError(f"--range {text!r}: {bound.strip()!r} is not a number") from None
        if not math.isfinite(value):
            raise UserError(f"--range {text!r}: {bound.strip()!r} is not a finite number")
        bounds.append(value)
    if not bounds[0] < bounds[1]:
        raise UserError(f"--range {text!r}: low {bounds[0]:g} must be below high {bounds[1]:g}")
    return RangeAxis(comp, var, bounds[0], bounds[1], text)


def _check_unique(axes) -> None:
    seen = set()
    for axis in axes:
        if axis.key in seen:
            raise UserError(f"sweep: {axis.key} is given by two --grid/--range options")
        seen.add(axis.key)


def grid_cases(grids: list[GridAxis]) -> list[Case]:
    """Every combination of the grid values, the last axis varying fastest."""
    if not grids:
        raise UserError("sweep: give at least one --grid component.name=v1,v2,... "
                        "(or --samples N with --range/--grid)")
    _check_unique(grids)
    combos = itertools.product(*[[(g.component, g.name, v) for v in g.values] for g in grids])
    return [Case(i, tuple(combo)) for i, combo in enumerate(combos, start=1)]


def sample_cases(grids: list[GridAxis], ranges: list[RangeAxis], samples: int,
                 seed: int) -> list[Case]:
    """``samples`` cases drawn from the ranges (uniform) and grids (uniform choice),
    reproducible from ``seed``; the axes are drawn in the order given."""
    if samples < 1:
        raise UserError(f"--samples {samples}: must be at least 1")
    if not (grids or ranges):
        raise UserError("sweep: --samples needs at least one --range component.name=low:high "
                        "or --grid")
    axes = [*ranges, *grids]
    _check_unique(axes)
    rng = np.random.default_rng(seed)
    cases = []
    for i in range(1, samples + 1):
        params = []
        for axis in axes:
            if isinstance(axis, RangeAxis):
                value = repr(float(rng.uniform(axis.low, axis.high)))
            else:
                value = axis.values[int(rng.integers(len(axis.values)))]
            params.append((axis.component, axis.name, value))
        cases.append(Case(i, tuple(params)))
    return cases


def check_cases(system, settings, axes, cases: list[Case]) -> None:
    """Every axis names a settable variable and every value fits it; the scenario and
    --param check out too. Reads model descriptions only: nothing runs."""
    experiment_times(system, settings)
    interfaces = read_interfaces(system)
    plan = resolve_parameters(system, interfaces, settings.params)
    for axis in axes:
        option = "--grid" if isinstance(axis, GridAxis) else "--range"
        where = f"{option} {axis.text}"
        _, var = lookup(interfaces, axis.component, axis.name, where)
        settable(var, where)
        if isinstance(axis, RangeAxis) and var.kind != "Real":
            raise UserError(f"{where}: '{axis.name}' is {var.kind}; ranges are for Real "
                            f"parameters (list the values with --grid)")
        if isinstance(axis, GridAxis):
            for value in axis.values:
                coerce(value, var, where)
    if settings.scenario is not None:
        _, _, h, n = experiment_times(system, settings)
        schedule(settings.scenario, interfaces, plan, h, n)
    if not cases:
        raise UserError("sweep: no cases")


# -- one case -----------------------------------------------------------------------------

def run_case(system, settings, case: Case) -> dict:
    """Run one case to the end (in whatever process calls it); a plain dict row:
    ``case``, ``status`` ("ok" or "error"), ``error``, ``seconds`` and the metrics."""
    started = time.perf_counter()
    row = {"case": case.number, "status": "ok", "error": ""}
    try:
        run_settings = replace(settings, params=[*settings.params, *case.overrides()],
                               progress=False)
        with Simulation(system, run_settings) as sim:
            recorder = sim.run()
        metrics = metrics_of(recorder)
        if metrics is None:
            metrics = {name: math.nan for name in METRIC_COLUMNS}
        row.update(metrics)
    except UserError as error:
        row.update(status="error", error=str(error))
    except Exception as error:  # a row, never a lost sweep
        message = " ".join(str(error).split()) or "no message"
        row.update(status="error", error=f"{type(error).__name__}: {message}")
    row["seconds"] = time.perf_counter() - started
    return row


def _error_row(case: Case, message: str) -> dict:
    return {"case": case.number, "status": "error", "error": " ".join(message.split()),
            "seconds": math.nan}


# -- many cases ---------------------------------------------------------------------------

def run_serial(system, settings, cases: list[Case], on_done=None) -> list[dict]:
    rows = []
    for case in cases:
        rows.append(run_case(system, settings, case))
        if on_done:
            on_done(rows[-1])
    return rows


def run_on_client(client, system, settings, cases: list[Case], on_done=None) -> list[dict]:
    """Submit one task per case to a ``dask.distributed.Client``; rows in case order."""
    from dask.distributed import as_completed  # optional (the sweeps extra), checked before

    futures = {client.submit(run_case, system, settings, case, pure=False): case
               for case in cases}
    rows = {}
    for future in as_completed(futures):
        case = futures[future]
        try:
            row = future.result()
        except Exception as error:  # the task itself died (e.g. its worker was killed)
            message = " ".join(str(error).split()) or type(error).__name__
            row = _error_row(case, f"task failed: {type(error).__name__}: {message}")
        rows[case.number] = row
        if on_done:
            on_done(row)
        future.release()
    return [rows[case.number] for case in cases]


def require_dask() -> None:
    """A UserError naming the extra to install when Dask distributed is missing."""
    try:
        import dask.distributed  # noqa: F401  (optional: the sweeps extra)
    except ImportError:
        raise UserError(f"sweep: Dask distributed is not installed; {INSTALL_HINT}") from None


class OneLineLog(logging.Filter):
    """Turns a log record into one line: its traceback becomes ``: Type: message`` at the
    end (a worker that loses the scheduler while the cluster closes logs a whole
    traceback per missed heartbeat)."""

    def filter(self, record: logging.LogRecord) -> bool:
        if record.exc_info:
            error = record.exc_info[1]
            if error is not None:
                detail = " ".join(str(error).split())
                record.msg = f"{record.getMessage()}: {type(error).__name__}" + (
                    f": {detail}" if detail else "")
                record.args = ()
            record.exc_info = None
            record.exc_text = None
        record.stack_info = None
        if isinstance(record.msg, str) and "\n" in record.msg:
            record.msg = " ".join(record.getMessage().split())
            record.args = ()
        return True


def quiet_dask_logs(level: int = logging.WARNING) -> None:
    """Dask's log at ``level`` (warnings by default), one line per record, in this
    process: on the ``distributed`` logger and every handler it writes through."""
    logger = logging.getLogger("distributed")
    logger.setLevel(level)
    for handler in [*logger.handlers, *logging.getLogger().handlers]:
        if not any(isinstance(f, OneLineLog) for f in handler.filters):
            handler.addFilter(OneLineLog())


def local_cluster(workers: int):
    """A LocalCluster of ``workers`` single-threaded worker processes, and its client;
    Dask's log at warnings, on one line, here and in every worker."""
    try:  # optional: the sweeps extra
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise UserError(f"sweep: Dask distributed is not installed; {INSTALL_HINT}") from None
    quiet_dask_logs()
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=":0", silence_logs=logging.WARNING)
    quiet_dask_logs()  # the cluster's handlers, if it made new ones
    client = Client(cluster)
    client.run(quiet_dask_logs)
    return cluster, client


def run_sweep(system, settings, cases: list[Case], workers: int | None = None,
              scheduler: str | None = None, client=None, on_done=None) -> list[dict]:
    """Run every case; one row each, in case order.

    ``client``: an existing ``dask.distributed.Client`` (used as it is); else
    ``scheduler``: the address of a running cluster; else ``workers`` > 0: a LocalCluster
    made and closed here (default: one worker per CPU, at most one per case);
    ``workers`` = 0: one after the other in this process.
    """
    system = absolute_sources(system)
    if client is not None:
        return run_on_client(client, system, settings, cases, on_done)
    if scheduler is None and workers == 0:
        return run_serial(system, settings, cases, on_done)
    try:  # optional: the sweeps extra
        from dask.distributed import Client
    except ImportError:
        raise UserError(f"sweep: Dask distributed is not installed; {INSTALL_HINT}") from None
    if scheduler is not None:
        try:
            own = Client(scheduler, timeout="10s")
        except Exception as error:
            message = " ".join(str(error).split()) or type(error).__name__
            raise UserError(f"--scheduler {scheduler}: cannot connect: {message}") from None
        with own:
            return run_on_client(own, system, settings, cases, on_done)
    n = workers if workers is not None else (os.cpu_count() or 1)
    n = max(1, min(n, len(cases)))
    # the workers unzip their FMUs into a folder of this process, removed at the end:
    # a worker that dies (killed, out of memory) leaves nothing in the temporary folder
    workdir = tempfile.mkdtemp(prefix="riser_sweep_")
    cluster, own = local_cluster(n)
    try:
        return run_on_client(own, system, replace(settings, workdir=workdir), cases, on_done)
    finally:
        own.close()
        cluster.close()
        shutil.rmtree(workdir, ignore_errors=True)


def absolute_sources(system):
    """The system with every FMU path absolute (workers may run in another folder)."""
    for comp in system.components:
        path = Path(comp.source)
        if not path.is_absolute():
            system = system.with_source(comp.name, path.resolve())
    return system


# -- the results table and the plot -----------------------------------------------------

def table_columns(axes) -> list[str]:
    return ["case", *[a.key for a in axes], "status", "error", *METRIC_COLUMNS, "seconds"]


def _case_values(case: Case) -> dict[str, str]:
    return {f"{c}.{n}": v for c, n, v in case.params}


def write_results(rows: list[dict], cases: list[Case], axes, out_dir: Path,
                  plots: bool = True, command: str = "", window: float | None = None,
                  warn=None) -> dict[str, Path]:
    """sweep.csv (every column), sweep.md (the report's headings; ``window``: the
    length of the final window of the runs, s) and, with matplotlib,
    sweep_settling.png (without it ``warn`` gets one line naming the plots extra).
    Every file is written atomically."""
    out_dir = Path(out_dir)
    ensure_folder(out_dir)
    by_case = {c.number: c for c in cases}
    columns = table_columns(axes)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        values = {**_case_values(by_case[row["case"]]), **row}
        writer.writerow([_csv_cell(values.get(c, "")) for c in columns])
    paths = {"csv": out_dir / "sweep.csv", "markdown": out_dir / "sweep.md"}
    write_text(paths["csv"], buffer.getvalue())
    write_text(paths["markdown"], markdown_table(rows, cases, axes, command, window))
    if plots and not plot.have_matplotlib():
        if warn is not None:
            warn(f"no plot: {plot.PLOTS_HINT}")
    elif plots:
        plotted = plot_settling(rows, cases, axes, out_dir / "sweep_settling.png")
        if plotted is not None:
            paths["plot"] = plotted
    return paths


def _csv_cell(value):
    if isinstance(value, float):
        return repr(value)
    return value


def markdown_table(rows: list[dict], cases: list[Case], axes, command: str = "",
                   window: float | None = None) -> str:
    by_case = {c.number: c for c in cases}
    head = (["case", *[a.key for a in axes]]
            + [f"{title}, d / e / f" for title in titles([window] if window else ())]
            + ["final energy (J)", "error"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        values = _case_values(by_case[row["case"]])
        cells = [str(row["case"]), *[values.get(a.key, "") for a in axes]]
        if row["status"] == "ok":
            for key, _, pattern in HEADINGS:
                cells.append(" / ".join(format_cell(row[f"{key}_{j}"], pattern)
                                        for j in DIRECTIONS))
            cells += [format_cell(row["final_energy"], "{:.3g}"), ""]
        else:
            cells += ["-"] * (len(HEADINGS) + 1) + [row["error"].replace("|", "\\|")]
        lines.append("| " + " | ".join(cells) + " |")
    failed = sum(1 for r in rows if r["status"] != "ok")
    text = "\n".join(lines) + "\n"
    text += f"\n{len(rows)} cases, {len(rows) - failed} ran to the end, {failed} failed.\n"
    if command:
        text += f"\nProduced by: `{command}`\n"
    return text


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def _axis_positions(values: list[str]) -> tuple[list[float], list[str] | None]:
    """Positions on the x axis: the numbers, or (values that are not all numbers) the
    index of each distinct value, with the values as tick labels."""
    numbers = [_number(v) for v in values]
    if all(math.isfinite(x) for x in numbers):
        return numbers, None
    distinct = list(dict.fromkeys(values))
    return [float(distinct.index(v)) for v in values], distinct


def plot_settling(rows, cases, axes, path: Path) -> Path | None:
    """Settling time into 0.5 m per direction against the first swept parameter,
    coloured by the second (if any). A case that never settles (inside the run) is not a
    time: it is drawn as x in a strip of its own above the settling-time axis, in the
    colour of its second parameter, so the colour scale is there even when no case
    settles."""
    plt = plot._pyplot()
    from matplotlib.colors import Normalize  # optional (the plots extra), as plot._pyplot

    if not axes:
        return None
    by_case = {c.number: c for c in cases}
    ok = [r for r in rows if r["status"] == "ok"]
    if not ok:
        return None
    x_key = axes[0].key
    c_key = axes[1].key if len(axes) > 1 else None
    values = [_case_values(by_case[r["case"]]) for r in ok]
    xs, ticks = _axis_positions([v.get(x_key, "") for v in values])
    colour_of = None
    norm = None
    if c_key:
        cs, c_ticks = _axis_positions([v.get(c_key, "") for v in values])
        finite = [c for c in cs if math.isfinite(c)]
        lo, hi = (min(finite), max(finite)) if finite else (0.0, 1.0)
        norm = Normalize(lo, hi if hi > lo else lo + 1.0)
        cmap = plt.get_cmap("viridis")
        colour_of = [cmap(norm(c)) for c in cs]
        # never-settling cases at one x stand apart in the strip, one level per colour
        levels = sorted({c for c in cs if math.isfinite(c)})
        level_of = [levels.index(c) if math.isfinite(c) else 0 for c in cs]
    else:
        levels, level_of = [0.0], [0] * len(ok)
    fig, grid = plt.subplots(2, len(DIRECTIONS), figsize=(13, 4.6), sharex="col",
                             sharey="row", squeeze=False, layout="constrained",
                             gridspec_kw={"height_ratios": [1, 5]})
    settled_any = False
    for col, j in enumerate(DIRECTIONS):
        strip, ax = grid[0, col], grid[1, col]
        ys = [r[f"settling_{j}"] for r in ok]
        settled = [i for i, y in enumerate(ys) if math.isfinite(y)]
        never = [i for i, y in enumerate(ys) if not math.isfinite(y)]
        settled_any = settled_any or bool(settled)
        default = "tab:blue"
        if settled:
            ax.scatter([xs[i] for i in settled], [ys[i] for i in settled],
                       c=[colour_of[i] for i in settled] if colour_of else default,
                       edgecolors="0.2", linewidths=0.4, zorder=3)
        if never:
            strip.scatter([xs[i] for i in never], [level_of[i] for i in never], marker="x",
                          c=[colour_of[i] for i in never] if colour_of else "tab:red",
                          zorder=3)
        strip.set_title(f"direction {j}", fontsize=9)
        strip.set_yticks([])
        strip.set_ylim(-0.8, len(levels) - 0.2)
        strip.grid(True, axis="x", lw=0.3, alpha=0.5)
        ax.grid(True, lw=0.3, alpha=0.5)
        ax.set_xlabel(x_key)
        if ticks is not None:
            ax.set_xticks(range(len(ticks)), ticks, rotation=30, fontsize=8)
    grid[0, 0].set_ylabel("never\nsettles", rotation=0, ha="right", va="center", fontsize=8)
    grid[1, 0].set_ylabel("settling into 0.5 m (s)")
    if not settled_any:
        for ax in grid[1]:
            ax.set_ylim(0.0, 1.0)
            ax.text(0.5, 0.5, "no case settles", transform=ax.transAxes, ha="center",
                    va="center", fontsize=9, color="0.4")
            ax.set_yticks([])
    else:
        grid[1, 0].set_ylim(bottom=0.0)
    if c_key:
        mappable = plt.cm.ScalarMappable(norm=norm, cmap="viridis")
        bar = fig.colorbar(mappable, ax=list(grid.ravel()), label=c_key)
        if c_ticks is not None:
            bar.set_ticks(range(len(c_ticks)), labels=c_ticks)
    return plot.save(fig, path)


def summary(rows: list[dict]) -> str:
    failed = [r for r in rows if r["status"] != "ok"]
    return (f"{len(rows)} cases: {len(rows) - len(failed)} ran to the end, "
            f"{len(failed)} failed")


def progress_printer(total: int, wanted: bool | None):
    """A callback that advances a tqdm bar per finished case (on a terminal), or None."""
    if wanted is None:
        wanted = sys.stderr.isatty()
    if not wanted:
        return None, None
    bar = tqdm(total=total, unit="case", desc="sweep", leave=False, file=sys.stderr)
    return (lambda row: bar.update(1)), bar
