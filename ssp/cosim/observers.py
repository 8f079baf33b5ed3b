"""Observers: record the signals of a run and write them out.

A :class:`Recorder` keeps one row per communication point, stamped with the time its
values belong to (row k is t0 + k h). Writing is atomic (a temporary file in the target
folder, then a rename: :mod:`ssp.cosim.files`) and deterministic (floats as ``repr``, the
shortest text that reads back to the same double), so identical runs give
byte-identical files. The header quotes a column name as the csv module does when it
holds a comma, a quote or a line break, so any component or variable name reads back.

A :class:`CsvStream` writes the rows as the run goes (``run_to_csv`` uses it): to
``<target>.partial`` beside the target, whole rows at a time, at least every second of
wall time; the file is renamed to the target when the run ends. After the process is
killed (SIGKILL, a crash) the partial file is a CSV file up to its last written row.
"""
from __future__ import annotations

import contextlib
import csv
import fnmatch
import io
import os
import time
from pathlib import Path

import numpy as np

from .files import atomic_path, default_mode

FLUSH_SECONDS = 1.0  # a streamed result file is at most this far behind the run


class Recorder:
    """Rows of the outputs of a :class:`ssp.cosim.master.Simulation`, plus connected inputs.

    Columns, per component in .ssd order: its connected inputs, then its outputs, each
    named ``component.variable``; an input column repeats the output it is connected to.
    ``Settings.record`` (fnmatch patterns) keeps the columns it names, and
    ``Settings.interval`` the rows of every m-th communication point and the last one.
    """

    def __init__(self, sim):
        self.t0, self.h = sim.t0, sim.h
        order = []
        for comp in sim.system.component_names():
            order += [(f"{c}.{name}", src) for c, name, src in sim.connected_inputs if c == comp]
            order += [(f"{c}.{name}", i) for (c, name), i in zip(sim.columns, sim.column_index)
                      if c == comp]
        if sim.settings.record:
            order = [(name, i) for name, i in order if matches(name, sim.settings.record)]
        self.names = [name for name, _ in order]
        self._index = np.array([i for _, i in order], dtype=np.intp)
        self._position = {name: j for j, name in enumerate(self.names)}
        self._times = sim.times[sim.recorded]
        self.data = np.empty((len(self._times), len(self.names)))
        self.rows = 0
        self.stream: CsvStream | None = None  # rows also written as the run goes

    def record(self, k: int, y: np.ndarray) -> None:
        """Keep the recorded columns of ``y``, the signals at the recorded point ``k``."""
        row = self.data[self.rows]
        y.take(self._index, out=row)
        if self.stream is not None:
            self.stream.write(self._times[self.rows], row)
        self.rows += 1

    @property
    def time(self) -> np.ndarray:
        return self._times[: self.rows]

    def column(self, name: str) -> np.ndarray:
        """The recorded values of ``component.variable``."""
        return self.data[: self.rows, self._position[name]]

    def __contains__(self, name: str) -> bool:
        return name in self._position

    def table(self) -> np.ndarray:
        """(rows, columns) in ``names`` order, without time."""
        return self.data[: self.rows]

    def write_csv(self, path: Path | str) -> Path:
        return write_csv(path, self.names, self.time, self.table())


def matches(name: str, patterns) -> bool:
    """Whether ``component.variable`` matches one of the fnmatch ``patterns``."""
    return any(fnmatch.fnmatchcase(name, p) for p in patterns)


def format_time(t: float) -> str:
    return repr(float(t))


def header_line(names: list[str]) -> str:
    """The header row: ``time`` and the names, quoted as the csv module does."""
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow(["time", *names])
    return buffer.getvalue()


def row_line(t: float, row) -> str:
    return format_time(t) + "," + ",".join(map(repr, row)) + "\n"


def write_csv(path: Path | str, names: list[str], time: np.ndarray, table: np.ndarray) -> Path:
    """Write ``time`` and ``table`` columns to ``path`` atomically."""
    path = Path(path)
    with atomic_path(path, suffix=".csv.tmp") as tmp:
        with open(tmp, "w", newline="\n", encoding="utf-8") as f:
            f.write(header_line(names))
            for t, row in zip(time.tolist(), table.tolist()):
                f.write(row_line(t, row))
    return path


class CsvStream:
    """Rows written as they come to ``<target>.partial``: whole rows at a time, at
    least every ``FLUSH_SECONDS`` of wall time; :meth:`finish` renames the file to the
    target, :meth:`discard` removes it."""

    def __init__(self, target: Path | str, names: list[str]):
        self.target = Path(target)
        self.partial = self.target.with_name(self.target.name + ".partial")
        self.target.parent.mkdir(parents=True, exist_ok=True)
        self._fd = os.open(self.partial, os.O_WRONLY | os.O_CREAT | os.O_TRUNC,
                           default_mode())
        self._lines: list[str] = [header_line(names)]
        self._last = time.monotonic()
        self.flush()

    def write(self, t: float, row: np.ndarray) -> None:
        self._lines.append(row_line(t, row.tolist()))
        now = time.monotonic()
        if now - self._last >= FLUSH_SECONDS:
            self.flush()
            self._last = now

    def flush(self) -> None:
        """Hand the rows so far to the operating system (whole rows)."""
        if self._lines and self._fd is not None:
            data = "".join(self._lines).encode("utf-8")
            self._lines.clear()
            view = memoryview(data)
            while view:
                view = view[os.write(self._fd, view):]

    def finish(self) -> Path:
        """Flush, close and rename to the target; returns the target."""
        self.flush()
        self._close()
        os.replace(self.partial, self.target)
        return self.target

    def discard(self) -> None:
        self._close()
        with contextlib.suppress(OSError):
            os.unlink(self.partial)

    def _close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def read_csv(path: Path | str) -> tuple[list[str], np.ndarray]:
    """(column names without time, array with time in column 0) of a result file."""
    path = Path(path)
    with open(path, encoding="utf-8", newline="") as f:
        header = next(csv.reader(f))
        data = np.loadtxt(f, delimiter=",", ndmin=2)
    return header[1:], data
