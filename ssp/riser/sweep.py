"""Parameter sweeps: many whole co-simulations, one results row each, on Dask distributed.

A sweep is a list of :class:`Case` s, each a set of parameter values (component, name,
text) applied after the .ssd/.ssv bindings and --param, like --param. The cases are

- every combination of the ``--grid component.name=v1,v2,...`` axes (itertools.product,
  in the order the axes are given, the last one varying fastest), or
- ``--samples N`` cases drawn with ``numpy.random.default_rng(seed)``: every
  ``--range component.name=lo:hi`` uniformly in [lo, hi), every --grid axis uniformly
  among its values.

Each case is one task of a batch (:mod:`ssp.riser.batch`): :func:`run_case` builds its
own :class:`ssp.cosim.Simulation` (its own FMU instances, loaded in the worker process)
from plain data, the system description (a frozen dataclass of names, paths and values)
and the settings, and returns the case's metrics (``ssp.riser.metrics.run_metrics``, the
columns of the comparison report). A case that fails (an FMU that rejects a value at
initialisation, a run that diverges, even a worker process that dies) becomes a row with
its error; the other cases go on. Where the cases run (here, a LocalCluster, a cluster
at an address) and what happens to the unzipped FMUs is the batch runner's business.

A cluster at an address shares no files with this machine: the system's FMUs travel to
each worker once (a :class:`Package`, by content), are written once per worker into its
own folder (Dask's ``--local-directory``, removed with the worker) under their content
hash, and every case there runs from that copy (:func:`unpack`).

The results stream: :class:`ResultsFile` appends each case's row to sweep.csv as the case
ends (whole rows), so a sweep that is stopped keeps every finished case, and at most a
few cases per worker are in flight (:meth:`ssp.riser.batch.Batch.imap`): the sweep holds
no row in memory (16 bytes a case, to put the rows in case order when the sweep ends).
What a process that runs cases keeps is the engine's: a loaded FMU library stays mapped,
so the cases of a batch with a work folder (here or on a LocalCluster) unzip each FMU
once per process and reuse it (``Settings.reuse_unzipped``, :mod:`ssp.cosim.instances`);
on a cluster at an address each case unzips its FMUs afresh, and a worker grows with
the cases it ran.
"""
from __future__ import annotations

import array
import contextlib
import csv
import functools
import hashlib
import io
import itertools
import math
import os
import shutil
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..cosim import Simulation, experiment_times
from ..cosim.files import atomic_path, default_mode, ensure_folder, write_text
from ..cosim.scenario import schedule
from ..description import Override, read_interfaces, resolve_parameters
from ..description.interface import lookup
from ..description.plans import coerce, settable
from ..errors import UserError
from . import batch, plot
from .metrics import METRIC_COLUMNS
from .report import HEADINGS, format_cell, metrics_of, titles
from .signals import DIRECTIONS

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


# -- the system on workers that share no files -----------------------------------------

@dataclass(frozen=True)
class Package:
    """A system's FMU files by content: ``files`` (sha256, file name, bytes), one per
    distinct FMU, ``sources`` (component, sha256); ``digest`` names the whole."""

    digest: str
    files: tuple[tuple[str, str, bytes], ...]
    sources: tuple[tuple[str, str], ...]


def package(system) -> Package:
    """The FMU files of ``system`` read into a :class:`Package` (a UserError naming the
    component and file when one cannot be read)."""
    files: dict[str, tuple[str, str, bytes]] = {}
    sources = []
    for comp in system.components:
        path = Path(comp.source)
        try:
            data = path.read_bytes()
        except OSError as error:
            raise UserError(f"component '{comp.name}': cannot read {path}: "
                            f"{error.strerror or error}") from None
        sha = hashlib.sha256(data).hexdigest()
        files.setdefault(sha, (sha, path.name, data))
        sources.append((comp.name, sha))
    whole = hashlib.sha256()
    for sha, name, _ in sorted(files.values()):
        whole.update(f"{sha} {name}\n".encode())
    return Package(whole.hexdigest(), tuple(files.values()), tuple(sources))


def cache_root() -> Path:
    """Where a worker keeps the systems it was sent: its Dask local directory, else this
    process's temporary folder."""
    distributed = sys.modules.get("distributed")
    if distributed is not None:
        with contextlib.suppress(ValueError):  # not in a worker
            return Path(distributed.get_worker().local_directory)
    return Path(tempfile.gettempdir())


def unpack(system, pack: Package, root: Path | None = None):
    """``system`` running from the FMUs of ``pack``, written (once: the folder is named
    by the package's digest, made under a temporary name and renamed) into
    ``root/riser_systems`` (default :func:`cache_root`)."""
    folder = Path(root or cache_root()) / "riser_systems" / pack.digest
    if not folder.is_dir():
        try:
            folder.parent.mkdir(parents=True, exist_ok=True)
            staging = Path(tempfile.mkdtemp(prefix=".unpacking-", dir=folder.parent))
            try:
                for sha, name, data in pack.files:
                    (staging / sha[:16]).mkdir()
                    (staging / sha[:16] / name).write_bytes(data)
                os.rename(staging, folder)
            except OSError:
                shutil.rmtree(staging, ignore_errors=True)
                if not folder.is_dir():  # not another task's copy, made meanwhile
                    raise
        except OSError as error:
            raise UserError(f"cannot unpack the system into {folder.parent}: "
                            f"{error.strerror or error}") from None
    names = {sha: name for sha, name, _ in pack.files}
    for comp, sha in pack.sources:
        system = system.with_source(comp, folder / sha[:16] / names[sha])
    return system


# -- one case -----------------------------------------------------------------------------

def run_case(system, settings, case: Case, workdir: str | None = None,
             pack: Package | None = None) -> dict:
    """Run one case to the end (in whatever process calls it), its FMUs unzipped into
    ``workdir`` (None: as ``settings`` say), from the FMU files of ``pack`` when given
    (:func:`unpack`); the case's metrics (NaN without a full window). Raises when the
    case fails: :func:`sweep_rows` makes that an error row."""
    if pack is not None:
        system = unpack(system, pack)
    run_settings = replace(settings, params=[*settings.params, *case.overrides()],
                           progress=False, workdir=workdir or settings.workdir,
                           reuse_unzipped=workdir is not None or settings.reuse_unzipped)
    with Simulation(system, run_settings) as sim:
        recorder = sim.run()
    metrics = metrics_of(recorder)
    if metrics is None:
        metrics = {name: math.nan for name in METRIC_COLUMNS}
    return metrics


def case_row(done: batch.Done) -> dict:
    """The results row of one finished case: ``case``, ``status`` ("ok" or "error"),
    ``error``, the metrics, ``seconds`` and ``worker`` (the Dask worker's address, ""
    here)."""
    row = {"case": done.task.number, "status": "ok" if done.ok else "error",
           "error": done.error or ""}
    if done.ok:
        row.update(done.value)
    row["seconds"] = done.seconds
    row["worker"] = done.worker
    return row


# -- many cases ---------------------------------------------------------------------------

def sweep_rows(system, settings, cases: list[Case], workers: int | None = None,
               scheduler: str | None = None, client=None) -> Iterator[tuple[Case, dict]]:
    """Run every case; yields (case, row) as each ends (in the order they end).

    ``client``: an existing ``dask.distributed.Client`` (used as it is); else
    ``scheduler``: the address of a running cluster; else ``workers`` > 0: a LocalCluster
    made and closed here (default: one worker per CPU, at most one per case);
    ``workers`` = 0: one after the other in this process (:mod:`ssp.riser.batch`). On a
    cluster not made here the FMUs travel to the workers (:func:`package`), read before
    the first case is submitted. Close the generator (``contextlib.closing``) to stop the
    sweep and its cluster early."""
    system = absolute_sources(system)
    func = functools.partial(run_case, system, settings)
    with batch.Batch(workers, scheduler, client, most=len(cases)) as runner:
        shared = (package(system),) if runner.remote else ()
        for done in runner.imap(func, cases, shared):
            yield done.task, case_row(done)


def run_sweep(system, settings, cases: list[Case], workers: int | None = None,
              scheduler: str | None = None, client=None, on_done=None) -> list[dict]:
    """Every row of :func:`sweep_rows` in case order; ``on_done(row)`` as each ends."""
    rows = []
    with contextlib.closing(sweep_rows(system, settings, cases, workers, scheduler,
                                       client)) as stream:
        for _, row in stream:
            rows.append(row)
            if on_done is not None:
                on_done(row)
    return sorted(rows, key=lambda row: row["case"])


def absolute_sources(system):
    """The system with every FMU path absolute (workers may run in another folder)."""
    for comp in system.components:
        path = Path(comp.source)
        if not path.is_absolute():
            system = system.with_source(comp.name, path.resolve())
    return system


# -- the results table and the plot -----------------------------------------------------

def table_columns(axes) -> list[str]:
    return ["case", *[a.key for a in axes], "status", "error", *METRIC_COLUMNS, "seconds",
            "worker"]


def _csv_line(row: dict, case: Case, columns: list[str]) -> str:
    buffer = io.StringIO()
    values = {**_case_values(case), **row}
    csv.writer(buffer, lineterminator="\n").writerow(
        [_csv_cell(values.get(c, "")) for c in columns])
    return buffer.getvalue()


class ResultsFile:
    """sweep.csv as the cases end: the header at once, then each case's row appended
    with one write (a reader, or a sweep stopped or killed mid-way, finds whole rows;
    the file gets the ordinary mode of :func:`ssp.cosim.files.default_mode`).
    :meth:`finish` puts the rows in case order (an atomic rewrite); :meth:`discard`
    removes a file without rows. ``count``/``failed``: the rows so far."""

    def __init__(self, path: Path | str, axes):
        self.path = Path(path)
        self.columns = table_columns(axes)
        ensure_folder(self.path.parent)
        try:
            self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC,
                               default_mode())
        except OSError as error:
            raise UserError(f"cannot write {self.path}: {error.strerror or error}") from None
        self.count = self.failed = 0
        # each row's case number and where it starts in the file: 16 bytes a row
        self._cases, self._starts = array.array("q"), array.array("q")
        buffer = io.StringIO()
        csv.writer(buffer, lineterminator="\n").writerow(self.columns)
        self._size = self._write(buffer.getvalue())

    def add(self, case: Case, row: dict) -> None:
        self._cases.append(case.number)
        self._starts.append(self._size)
        self._size += self._write(_csv_line(row, case, self.columns))
        self.count += 1
        self.failed += row["status"] != "ok"

    def _write(self, text: str) -> int:
        data = text.encode("utf-8")
        view = memoryview(data)
        while view:
            view = view[os.write(self._fd, view):]
        return len(data)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def finish(self) -> Path:
        """Close; the rows in case order (when they ended in another order, the file is
        rewritten atomically, a row at a time)."""
        self.close()
        cases = np.frombuffer(self._cases, dtype=np.int64)
        if np.all(cases[1:] > cases[:-1]):
            return self.path
        starts = np.frombuffer(self._starts, dtype=np.int64)
        ends = np.append(starts[1:], self._size)
        with open(self.path, "rb") as source, atomic_path(self.path, suffix=".csv.tmp") as tmp:
            with open(tmp, "wb") as target:
                target.write(source.read(int(starts[0])))  # the header
                for i in np.argsort(cases, kind="stable"):
                    source.seek(int(starts[i]))
                    target.write(source.read(int(ends[i] - starts[i])))
        return self.path

    def discard(self) -> None:
        self.close()
        with contextlib.suppress(OSError):
            self.path.unlink()


def read_rows(path: Path | str) -> Iterator[dict]:
    """The rows of a sweep.csv, one at a time: ``case`` an int, the metrics and
    ``seconds`` floats (an error row's metrics absent), the rest text."""
    numeric = {*METRIC_COLUMNS, "seconds"}
    with open(path, newline="", encoding="utf-8") as f:
        for cells in csv.DictReader(f):
            row = {k: (float(v) if k in numeric else v) for k, v in cells.items()
                   if not (k in numeric and v == "")}
            row["case"] = int(row["case"])
            yield row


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
    csv.writer(buffer, lineterminator="\n").writerow(columns)
    for row in rows:
        buffer.write(_csv_line(row, by_case[row["case"]], columns))
    paths = {"csv": out_dir / "sweep.csv", "markdown": out_dir / "sweep.md"}
    write_text(paths["csv"], buffer.getvalue())
    write_text(paths["markdown"], markdown_table(rows, cases, axes, command, window))
    paths.update(_plots(rows, cases, axes, out_dir, plots, warn))
    return paths


def finish_results(results: ResultsFile, cases: list[Case], axes, plots: bool = True,
                   command: str = "", window: float | None = None,
                   warn=None) -> dict[str, Path]:
    """The end of a streamed sweep: sweep.csv in case order, then sweep.md and the plot
    (as :func:`write_results`) made from it, a row at a time."""
    out_dir = results.path.parent
    paths = {"csv": results.finish(), "markdown": out_dir / "sweep.md"}
    with atomic_path(paths["markdown"]) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="\n") as f:
            for line in markdown_lines(read_rows(paths["csv"]), cases, axes, command,
                                       window):
                f.write(line)
    wanted = ("case", "status", *[f"settling_{j}" for j in DIRECTIONS])
    light = ({k: row[k] for k in wanted if k in row} for row in read_rows(paths["csv"]))
    paths.update(_plots(light, cases, axes, out_dir, plots, warn))
    return paths


def _plots(rows, cases, axes, out_dir: Path, plots: bool, warn) -> dict[str, Path]:
    paths = {}
    if plots and not plot.have_matplotlib():
        if warn is not None:
            warn(f"no plot: {plot.PLOTS_HINT}")
    elif plots:
        plotted = plot_settling(list(rows), cases, axes, out_dir / "sweep_settling.png")
        if plotted is not None:
            paths["plot"] = plotted
    return paths


def _csv_cell(value):
    if isinstance(value, float):
        return repr(value)
    return value


def markdown_table(rows: list[dict], cases: list[Case], axes, command: str = "",
                   window: float | None = None) -> str:
    return "".join(markdown_lines(rows, cases, axes, command, window))


def markdown_lines(rows, cases: list[Case], axes, command: str = "",
                   window: float | None = None) -> Iterator[str]:
    """sweep.md a line at a time (each with its line end), from the rows as they come."""
    by_case = {c.number: c for c in cases}
    head = (["case", *[a.key for a in axes]]
            + [f"{title}, d / e / f" for title in titles([window] if window else ())]
            + ["final energy (J)", "error"])
    yield "| " + " | ".join(head) + " |\n"
    yield "|" + "---|" * len(head) + "\n"
    count = failed = 0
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
            failed += 1
        count += 1
        yield "| " + " | ".join(cells) + " |\n"
    yield f"\n{count} cases, {count - failed} ran to the end, {failed} failed.\n"
    if command:
        yield f"\nProduced by: `{command}`\n"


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


@plot.plain_text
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
    failed = sum(1 for r in rows if r["status"] != "ok")
    return counts(len(rows), failed)


def counts(count: int, failed: int) -> str:
    return f"{count} cases: {count - failed} ran to the end, {failed} failed"


def progress_printer(total: int, wanted: bool | None):
    """A callback that advances a tqdm bar per finished case (on a terminal, with the
    rate and the time left), or None."""
    if wanted is None:
        wanted = sys.stderr.isatty()
    if not wanted:
        return None, None
    bar = tqdm(total=total, unit="case", desc="sweep", leave=False, file=sys.stderr,
               smoothing=0.1)
    return (lambda row: bar.update(1)), bar
