"""The comparison report: metrics table (Markdown and CSV) and the paper-style plots.

Plots need matplotlib (the ``plots`` extra); without it the tables are still written.
Fig. 2 analogue: the deflection d, e, f over depth (the plant's stations) and time, one
row of surfaces per variant. Fig. 3 analogue: command and force over time per direction.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..cosim.files import write_text
from .metrics import METRIC_COLUMNS, WINDOW, final_window, run_metrics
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


def write_report(results, out_dir: Path, plots: bool = True, command: str = "") -> dict:
    """``results``: [(label, recorder)]. Writes metrics.md, metrics.csv and the plots."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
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
    if plots:
        try:
            import matplotlib  # optional: the plots extra
        except ImportError:
            return paths
        matplotlib.use("Agg")
        paths["fig2"] = plot_deflection(results, out_dir / "fig2_deflection.png")
        paths["fig3"] = plot_forces(results, out_dir / "fig3_command_force.png")
    return paths


def _write_metrics_csv(path: Path, labels: list[str], table: np.ndarray) -> None:
    lines = ["variant," + ",".join(METRIC_COLUMNS)]
    for label, row in zip(labels, table.tolist()):
        lines.append(f'"{label}",' + ",".join(repr(v) for v in row))
    write_text(path, "\n".join(lines) + "\n")


def _stations(recorder, j: str, names: RiserSignals = RISER) -> np.ndarray | None:
    found = names.stations(j, recorder.names)
    if not found:
        return None
    return np.column_stack([recorder.column(n) for n in found])


def plot_deflection(results, path: Path) -> Path:
    """Fig. 2 analogue: surfaces of d, e, f over depth fraction z/L and time."""
    import matplotlib.pyplot as plt  # optional (the plots extra): callers check for it

    fig = plt.figure(figsize=(12, 3.6 * len(results)))
    for row, (label, rec) in enumerate(results):
        for col, j in enumerate(DIRECTIONS):
            values = _stations(rec, j)
            ax = fig.add_subplot(len(results), 3, row * 3 + col + 1, projection="3d")
            if values is None:
                continue
            stride = max(1, rec.rows // 400)
            t = rec.time[::stride]
            z = np.linspace(0.0, 1.0, values.shape[1])
            T, Z = np.meshgrid(t, z, indexing="ij")
            ax.plot_surface(T, Z, values[::stride], cmap="viridis", linewidth=0)
            ax.set_xlabel("t (s)")
            ax.set_ylabel("z / L")
            ax.set_zlabel(f"{j} (m)")
            ax.set_title(f"{label}: {j}(z, t)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_forces(results, path: Path) -> Path:
    """Fig. 3 analogue: command w_j and force u_j over time, per direction."""
    import matplotlib.pyplot as plt  # optional (the plots extra): callers check for it

    fig, axes = plt.subplots(3, 1, figsize=(10, 9), sharex=True)
    for ax, j in zip(axes, DIRECTIONS):
        for label, rec in results:
            if RISER.force(j) in rec:
                ax.plot(rec.time, rec.column(RISER.force(j)), lw=0.8,
                        label=f"{label}: force u_{j}")
            if RISER.command(j) in rec:
                ax.plot(rec.time, rec.column(RISER.command(j)), lw=0.6, ls="--",
                        label=f"{label}: command w_{j}")
        ax.set_ylabel(f"direction {j} (N)")
        ax.legend(fontsize=7, ncol=2)
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


__all__ = ["markdown_table", "summary_lines", "write_report", "metrics_of"]
