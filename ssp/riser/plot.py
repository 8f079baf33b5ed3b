"""Figures of riser results: tip offsets, the Fig. 2 deflection surface, command and force.

Every function here takes ``results``, a list of ``(label, table)`` with one entry per
variant, where a table is a :class:`ssp.cosim.Recorder` of a run or a
:class:`ResultTable` read from a result CSV (the same ``time``, ``names``, ``rows``,
``column(name)`` and ``in``). matplotlib is the optional ``plots`` extra: the functions
that draw import it, and :func:`require_matplotlib` turns its absence into one line.

Readability with many variants: one colour per variant (tab10, tab20 beyond ten), one
line style per signal (force solid, command dashed), the legend outside the panels. The
y-range is ``shared`` (one panel per signal, every variant in it), ``per-variant`` (a row
of panels per variant, each scaled to its own data, so a spike in one variant does not
flatten the others) or ``auto``: per-variant when the variants' largest values differ by
more than a factor of :data:`SPREAD`, else shared.

Before any figure is drawn, :func:`plot_results` checks every figure it will write
against the files the results were read from (:func:`input_files`) with
``ssp.cosim.files.check_outputs``: a figure named like one of the result files (``plot
a.csv tips.png``, where ``tips.png`` holds a CSV) or a hard link to one is refused, and
an unwritable folder is found before the first figure.

Every figure is drawn with matplotlib's math text off (:func:`plain_text`): a label,
title or legend shows its text as written, so a variant named ``p$\\foo$`` (a file name
of the user's) is never read as TeX.
"""
from __future__ import annotations

import csv
import functools
import io
import re
import warnings
from pathlib import Path

import numpy as np

from controller.interface import MONITOR_UNITS

from ..cosim.files import atomic_path, check_outputs, ensure_folder
from ..cosim.observers import parse_csv
from ..errors import MissingExtraError, UserError, one_line
from ..inputs import read_text
from .choices import SPREAD, Y_RANGES
from .signals import DIRECTIONS, RISER, RiserSignals
from .variants import safe_name

PLOTS_HINT = "figures need the plots extra: pip install 'riser-cosim[plots]'"
#: unit of a variable by its base name (the direction suffix and station index removed)
UNITS = {"tip": "m", "tip_vel": "m/s", "tip_slope": "rad", "tip_slope_rate": "rad/s",
         "max_offset": "m", "energy": "J", "station": "m", "force": "N", "backlash": "N",
         "command": "N", **{name[:-2]: unit for name, unit in MONITOR_UNITS.items()}}
#: files of a compare folder that are not variant results
_NOT_RESULTS = {"metrics.csv", "sweep.csv"}


def have_matplotlib() -> bool:
    try:
        import matplotlib  # noqa: F401  (optional: the plots extra)
    except ImportError:
        return False
    return True


def require_matplotlib(command: str) -> None:
    """A one-line UserError naming the extra when matplotlib is missing."""
    if not have_matplotlib():
        raise MissingExtraError(f"{command}: {PLOTS_HINT}")


def _pyplot():
    import matplotlib  # optional (the plots extra): callers check with have_matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plain_text(draw):
    """``draw`` run with matplotlib's math text off (``text.parse_math`` False), from
    the figure's first text to its saving; matplotlib's settings are put back after."""
    @functools.wraps(draw)
    def drawing(*args, **kwargs):
        import matplotlib  # optional (the plots extra): callers check with have_matplotlib

        with matplotlib.rc_context({"text.parse_math": False}):
            return draw(*args, **kwargs)
    return drawing


def save(fig, path: Path | str) -> Path:
    """Write ``fig`` as PNG atomically (never a half-written file), and close it."""
    plt = _pyplot()
    try:
        with atomic_path(path, suffix=".png.tmp") as tmp:
            fig.savefig(tmp, dpi=90, format="png")
    finally:
        plt.close(fig)
    return Path(path)


def unit_of(column: str) -> str:
    """The unit of a result column (``component.variable``), '' when unknown."""
    variable = column.rsplit(".", 1)[-1]
    variable = re.sub(r"\[\d+\]$", "", variable)
    if variable in UNITS:
        return UNITS[variable]
    base = re.sub(r"_[def]$", "", variable)
    return UNITS.get(base, "")


def labelled(column: str) -> str:
    unit = unit_of(column)
    return f"{column} ({unit})" if unit else column


# -- reading results ---------------------------------------------------------------------

class ResultTable:
    """A result CSV (``time``, then ``component.variable`` columns), like a Recorder."""

    def __init__(self, path: Path | str):
        path = Path(path)
        if not path.exists():
            raise UserError(f"plot {path}: file not found")
        text = read_text(path, "result CSV")
        try:
            if not text.startswith("time,"):
                raise ValueError("the first column is not 'time'")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # numpy: "no data"; see below
                self.names, data = parse_csv(text)
        except (ValueError, csv.Error) as error:
            message = one_line(error)
            raise UserError(f"plot {path}: not a result CSV of riser-cosim run or "
                            f"compare ({message})") from None
        if data.shape[0] == 0 or data.shape[1] != len(self.names) + 1:
            raise UserError(f"plot {path}: not a result CSV (no rows, or rows that do not "
                            f"match the header)")
        self.path = path
        self.time = data[:, 0]
        self._data = data[:, 1:]
        self._position = {name: i for i, name in enumerate(self.names)}
        self.rows = data.shape[0]

    def column(self, name: str) -> np.ndarray:
        return self._data[:, self._position[name]]

    def __contains__(self, name: str) -> bool:
        return name in self._position


def read_results(paths) -> list[tuple[str, ResultTable]]:
    """``(label, table)`` of every result: a CSV file is one variant (labelled by its
    stem), a folder (a compare report) every result CSV in it."""
    labelled_files = []
    for path in map(Path, paths):
        if path.is_dir():
            found = sorted(p for p in path.glob("*.csv") if p.name not in _NOT_RESULTS)
            if not found:
                raise UserError(f"plot {path}: no result CSVs in this folder")
            labelled_files += _in_report_order(path, found)
        else:
            labelled_files.append((path.stem, path))
    results, seen = [], set()
    for label, file in labelled_files:
        if label in seen:
            label = str(file.with_suffix(""))
        seen.add(label)
        results.append((label, ResultTable(file)))
    return results


def _in_report_order(folder: Path, found: list[Path]) -> list[tuple[str, Path]]:
    """The CSVs of a compare folder in the order and with the labels of its
    metrics.csv (variants it does not list follow, by file name)."""
    labels = []
    metrics = folder / "metrics.csv"
    if metrics.is_file():
        text = read_text(metrics, "metrics table")
        try:
            labels = [row[0] for row in list(csv.reader(io.StringIO(text, newline="")))[1:]
                      if row]
        except csv.Error as error:
            raise UserError(f"plot {metrics}: not a metrics table of riser-cosim compare "
                            f"({one_line(error)})") from None
    by_file = {f"{safe_name(label)}.csv": label for label in labels}
    ordered = [(by_file[p.name], p) for p in found if p.name in by_file]
    ordered.sort(key=lambda item: labels.index(item[0]))
    return ordered + [(p.stem, p) for p in found if p.name not in by_file]


# -- the figures -------------------------------------------------------------------------

def colours(n: int) -> list:
    """``n`` distinct colours: tab10 up to ten, tab20 up to twenty, then a colormap."""
    plt = _pyplot()
    if n <= 10:
        return [plt.get_cmap("tab10")(i) for i in range(n)]
    if n <= 20:
        return [plt.get_cmap("tab20")(i) for i in range(n)]
    return [plt.get_cmap("turbo")(x) for x in np.linspace(0.05, 0.95, n)]


def choose_y_range(results, columns, y_range: str) -> str:
    """``shared`` or ``per-variant`` for ``y_range`` (``auto`` decides by the peaks)."""
    if y_range not in Y_RANGES:
        raise UserError(f"--y-range {y_range!r}: choose {', '.join(Y_RANGES)}")
    if y_range != "auto":
        return y_range
    if len(results) < 2:
        return "shared"
    peaks = []
    for _, table in results:
        values = [np.max(np.abs(table.column(c))) for c in columns if c in table]
        if values:
            peaks.append(max(values))
    peaks = [p for p in peaks if np.isfinite(p) and p > 0]
    if len(peaks) >= 2 and max(peaks) > SPREAD * min(peaks):
        return "per-variant"
    return "shared"


#: a panel: (title, y label, [(column, signal label, line style)])
Panel = tuple[str, str, list[tuple[str, str, str]]]


@plain_text
def time_series(results, panels: list[Panel], path: Path, y_range: str = "auto",
                title: str = "") -> Path:
    """One figure of time series: a column of ``panels`` (every variant in each) when the
    y-range is shared, a grid of variants x panels when it is per variant."""
    plt = _pyplot()
    from matplotlib.lines import Line2D  # optional (the plots extra), as _pyplot

    columns = [c for _, _, series in panels for c, _, _ in series]
    mode = choose_y_range(results, columns, y_range)
    palette = colours(len(results))
    rows = len(panels) if mode == "shared" else len(results)
    cols = 1 if mode == "shared" else len(panels)
    width = 11 if mode == "shared" else max(11, 4.2 * cols + 2.5)
    fig, axes = plt.subplots(rows, cols, figsize=(width, 2.6 * rows + 0.8), sharex=True,
                             squeeze=False, layout="constrained")
    for p, (panel_title, ylabel, series) in enumerate(panels):
        for v, (label, table) in enumerate(results):
            ax = axes[p, 0] if mode == "shared" else axes[v, p]
            for column, _, style in series:
                if column in table:
                    ax.plot(table.time, table.column(column), color=palette[v], ls=style,
                            lw=1.0 if style == "-" else 0.8)
            if mode == "shared":
                ax.set_title(panel_title, fontsize=9, loc="left")
                ax.set_ylabel(ylabel)
            else:
                if v == 0:
                    ax.set_title(panel_title, fontsize=9)
                ax.set_ylabel(f"{label}\n{ylabel}" if p == 0 else ylabel, fontsize=8)
            ax.grid(True, lw=0.3, alpha=0.5)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    handles = [Line2D([], [], color=palette[v], lw=1.5, label=label)
               for v, (label, _) in enumerate(results)]
    styles = list(dict.fromkeys((signal, style) for _, _, series in panels
                                for _, signal, style in series))
    if len(styles) > 1:
        handles += [Line2D([], [], color="0.2", ls=style, lw=1.0, label=signal)
                    for signal, style in styles]
    fig.legend(handles=handles, loc="outside right upper", fontsize=8, frameon=False)
    if title:
        fig.suptitle(f"{title} (y-range {mode})", fontsize=10)
    return save(fig, path)


def plot_tips(results, path: Path, y_range: str = "auto",
              names: RiserSignals = RISER) -> Path:
    """The tip offsets d, e, f over time."""
    panels = [(f"tip offset, direction {j}", f"{names.tip(j)} (m)",
               [(names.tip(j), "tip offset", "-")]) for j in DIRECTIONS]
    return time_series(results, panels, path, y_range, "tip offsets")


def plot_forces(results, path: Path, y_range: str = "auto",
                names: RiserSignals = RISER) -> Path:
    """Fig. 3 analogue: the command w_j (controller output) and the force u_j (actuator
    output) over time, per direction."""
    panels = [(f"direction {j}: force u_{j} and command w_{j}", "N",
               [(names.force(j), "force u_j (actuator output)", "-"),
                (names.command(j), "command w_j (controller output)", "--")])
              for j in DIRECTIONS]
    return time_series(results, panels, path, y_range, "command and force")


def plot_columns(results, columns: list[str], path: Path, y_range: str = "auto") -> Path:
    """The chosen columns over time, one panel each."""
    panels = [(column, labelled(column), [(column, column, "-")]) for column in columns]
    return time_series(results, panels, path, y_range, "selected columns")


def _stations(table, j: str, names: RiserSignals = RISER) -> np.ndarray | None:
    found = names.stations(j, table.names)
    if not found:
        return None
    return np.column_stack([table.column(n) for n in found])


def has_stations(results, names: RiserSignals = RISER) -> bool:
    return any(_stations(t, j, names) is not None for _, t in results for j in DIRECTIONS)


@plain_text
def plot_deflection(results, path: Path, names: RiserSignals = RISER) -> Path:
    """Fig. 2 analogue: surfaces of d, e, f over depth fraction z/L and time, one row per
    variant (each surface on its own vertical scale)."""
    plt = _pyplot()
    fig = plt.figure(figsize=(12, 3.6 * len(results)))
    for row, (label, table) in enumerate(results):
        for col, j in enumerate(DIRECTIONS):
            values = _stations(table, j, names)
            ax = fig.add_subplot(len(results), 3, row * 3 + col + 1, projection="3d")
            if values is None:
                ax.set_title(f"{label}: no station_{j} columns", fontsize=9)
                continue
            stride = max(1, table.rows // 400)
            t = table.time[::stride]
            z = np.linspace(0.0, 1.0, values.shape[1])
            T, Z = np.meshgrid(t, z, indexing="ij")
            ax.plot_surface(T, Z, values[::stride], cmap="viridis", linewidth=0)
            ax.set_xlabel("t (s)")
            ax.set_ylabel("z / L")
            ax.set_zlabel(f"{j} (m)")
            ax.set_title(f"{label}: {j}(z, t)", fontsize=9)
    fig.tight_layout()
    return save(fig, path)


def check_columns(results, columns: list[str]) -> None:
    """Every column of ``--vars`` is in some result; else a UserError naming it."""
    for column in columns:
        if not any(column in table for _, table in results):
            names = results[0][1].names
            hint = [n for n in names if column.split(".")[-1] in n][:5] or names[:5]
            raise UserError(f"plot --vars: no column {column!r} in the results (columns "
                            f"are component.variable, e.g. {', '.join(hint)})")


def input_files(results) -> list[Path]:
    """The files ``results`` were read from (each :class:`ResultTable`'s CSV) and the
    metrics table beside each, which orders a compare folder's variants."""
    files: list[Path] = []
    for _, table in results:
        path = getattr(table, "path", None)
        if path is not None:
            files += [path, path.parent / "metrics.csv"]
    return files


def figure_paths(results, out_dir: Path, prefix: str = "", columns=None,
                 names: RiserSignals = RISER) -> dict[str, Path]:
    """The figures :func:`plot_results` writes for ``results`` into ``out_dir``, by
    name; a UserError when the results have none of the signals (or ``columns``)."""
    out_dir = Path(out_dir)

    def has(column):
        return any(column in table for _, table in results)

    if columns:
        check_columns(results, columns)
        return {"columns": out_dir / f"{prefix}columns.png"}
    paths: dict[str, Path] = {}
    if any(has(names.tip(j)) for j in DIRECTIONS):
        paths["tips"] = out_dir / f"{prefix}tips.png"
    if has_stations(results, names):
        paths["fig2"] = out_dir / f"{prefix}fig2_deflection.png"
    if any(has(names.force(j)) or has(names.command(j)) for j in DIRECTIONS):
        paths["fig3"] = out_dir / f"{prefix}fig3_command_force.png"
    if not paths:
        raise UserError(f"plot: no riser signals in the results (no {names.tip('d')}, "
                        f"{names.force('d')} or station columns); choose columns with --vars")
    return paths


def plot_results(results, out_dir: Path, prefix: str = "", columns=None,
                 y_range: str = "auto", names: RiserSignals = RISER,
                 inputs=()) -> dict[str, Path]:
    """Every figure the results allow, into ``out_dir``: tips.png, fig2_deflection.png
    (with the plant's stations), fig3_command_force.png (with the forces or commands),
    and with ``columns`` (``--vars``) only columns.png. Each is checked first against
    the files the results came from and ``inputs`` (``check_outputs``)."""
    out_dir = Path(out_dir)
    paths = figure_paths(results, out_dir, prefix, columns, names)
    check_outputs([("plot: the figure", path) for path in paths.values()],
                  [*input_files(results), *inputs])
    ensure_folder(out_dir)
    if columns:
        return {"columns": plot_columns(results, columns, paths["columns"], y_range)}
    if "tips" in paths:
        plot_tips(results, paths["tips"], y_range, names)
    if "fig2" in paths:
        plot_deflection(results, paths["fig2"], names)
    if "fig3" in paths:
        plot_forces(results, paths["fig3"], y_range, names)
    return paths
