"""The comparison report: metrics table (Markdown and CSV) and the paper-style plots.

Plots need matplotlib (the ``plots`` extra); without it the tables are still written and
one warning line names the extra. The figures are :mod:`ssp.riser.plot`'s: Fig. 2
analogue, the deflection d, e, f over depth (the plant's stations) and time, one row of
surfaces per variant; Fig. 3 analogue, command and force over time per direction.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..cosim.files import ensure_folder, write_text
from ..inputs import read_text
from .metrics import METRIC_COLUMNS, WINDOW, final_window, run_metrics
from . import plot
from .signals import DIRECTIONS, RISER, RiserSignals

HEADINGS = [
    ("max_tip_last20", "max abs tip, last 20 s (m)", "{:.3g}"),
    ("settling", "settling into 0.5 m (s)", "{:.1f}"),
    ("peak_force", "peak force (N)", "{:.3g}"),
    ("rms_force", "RMS force (N)", "{:.3g}"),
    ("chattering", "chattering: TV(force)/s (N/s)", "{:.3g}"),
    ("command_chattering", "TV(command)/s (N/s)", "{:.3g}"),
]


def format_cell(value: float, pattern: str) -> str:
    """A metric as a table cell: 'never' for inf, '-' for NaN."""
    if math.isinf(value):
        return "never"
    if math.isnan(value):
        return "-"
    return pattern.format(value)


def _columns(recorder) -> dict[str, np.ndarray]:
    return {name: recorder.column(name) for name in recorder.names}


def metrics_of(recorder, names: RiserSignals = RISER) -> dict[str, float] | None:
    """The metrics row of one run, or None if it lacks the riser signals."""
    try:
        return run_metrics(recorder.time, _columns(recorder), names)
    except KeyError:
        return None


def titles(windows=()) -> list[str]:
    """The column headings of HEADINGS; ``windows`` are the lengths (s) of the final
    windows of the runs in the table, so a run shorter than 20 s says how long its
    window really was."""
    found = sorted({round(float(w), 6) for w in windows})
    if not found or found == [WINDOW]:
        span = f"{WINDOW:g}"
    elif len(found) == 1:
        span = f"{found[0]:g}"
    else:
        span = f"{found[0]:g} to {found[-1]:g}"
    return [title.replace("last 20 s", f"last {span} s") for _, title, _ in HEADINGS]


def window_of(recorder) -> float:
    """The length of the final window of one run's metrics."""
    return final_window(recorder.time)


def markdown_table(rows: list[tuple[str, dict[str, float]]], windows=()) -> str:
    head = ["variant"] + [f"{title}, d / e / f" for title in titles(windows)] + [
        "final energy (J)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, m in rows:
        cells = [label]
        for key, _, pattern in HEADINGS:
            cells.append(" / ".join(format_cell(m[f"{key}_{j}"], pattern) for j in DIRECTIONS))
        cells.append(f"{m['final_energy']:.3g}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def summary_lines(recorder) -> list[str]:
    """A short table of one run for the terminal (empty if not a riser system)."""
    m = metrics_of(recorder)
    if m is None:
        return []
    return markdown_table([("this run", m)], [window_of(recorder)]).splitlines()


def write_report(results, out_dir: Path, plots: bool = True, command: str = "",
                 csvs=(), warn=None, y_range: str = "auto") -> dict:
    """``results``: [(label, recorder)]. Writes metrics.md, metrics.csv and, with
    matplotlib, the plots (``y_range``: see :mod:`ssp.riser.plot`); without it ``warn``
    gets one line naming the plots extra. ``csvs``: the variant result files already
    written into ``out_dir``; with the report's own files they are listed in
    :data:`MANIFEST`, so that the next report into the folder removes them first."""
    out_dir = Path(out_dir)
    ensure_folder(out_dir)
    rows = [(label, metrics_of(rec)) for label, rec in results]
    rows = [(label, m) for label, m in rows if m is not None]
    paths = {}
    text = markdown_table(rows, [window_of(rec) for _, rec in results if rec.rows])
    if command:
        text += f"\nProduced by: `{command}`\n"
    md = out_dir / "metrics.md"
    write_text(md, text)
    paths["markdown"] = md
    table = np.array([[m[c] for c in METRIC_COLUMNS] for _, m in rows])
    csv = out_dir / "metrics.csv"
    _write_metrics_csv(csv, [label for label, _ in rows], table)
    paths["csv"] = csv
    if plots and not plot.have_matplotlib():
        if warn is not None:
            warn(f"no plots: {plot.PLOTS_HINT}")
    elif plots:
        if plot.has_stations(results):
            paths["fig2"] = plot.plot_deflection(results, out_dir / "fig2_deflection.png")
        paths["fig3"] = plot.plot_forces(results, out_dir / "fig3_command_force.png",
                                         y_range)
    write_manifest(out_dir, [*csvs, *paths.values()])
    return paths


#: the list of the files a comparison wrote into its folder
MANIFEST = ".riser-cosim-compare"
#: the report's own files in its folder, the figures when there are plots
REPORT_FILES = ("metrics.md", "metrics.csv", MANIFEST)
FIGURE_FILES = ("fig2_deflection.png", "fig3_command_force.png")


def report_files(out_dir: Path, plots: bool = True) -> list[Path]:
    """Every file :func:`write_report` may write into ``out_dir`` (for the checks of a
    command's outputs before it runs)."""
    return [Path(out_dir) / name for name in (*REPORT_FILES, *(FIGURE_FILES if plots else ()))]


def write_manifest(out_dir: Path, files) -> Path:
    names = [Path(f).name for f in files if Path(f).parent.resolve() == Path(out_dir).resolve()]
    return write_text(Path(out_dir) / MANIFEST, "".join(f"{n}\n" for n in names))


def clear_previous(out_dir: Path) -> list[Path]:
    """Remove the files an earlier comparison listed in ``out_dir``'s manifest (and
    nothing else: a folder without one is left alone); return them."""
    out_dir = Path(out_dir)
    manifest = out_dir / MANIFEST
    if not manifest.is_file():
        return []
    removed = []
    for name in read_text(manifest, "report manifest").splitlines():
        path = out_dir / name
        if name and Path(name).name == name and path.is_file():
            path.unlink()
            removed.append(path)
    manifest.unlink()
    return removed


def _write_metrics_csv(path: Path, labels: list[str], table: np.ndarray) -> None:
    lines = ["variant," + ",".join(METRIC_COLUMNS)]
    for label, row in zip(labels, table.tolist()):
        lines.append(f'"{label}",' + ",".join(repr(v) for v in row))
    write_text(path, "\n".join(lines) + "\n")


__all__ = ["clear_previous", "markdown_table", "metrics_of", "report_files",
           "summary_lines", "write_report"]
