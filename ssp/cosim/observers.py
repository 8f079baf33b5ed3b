"""Observers: record the signals of a run and write them out.

A :class:`Recorder` keeps one row per communication point, stamped with the time its
values belong to (row k is t0 + k h). Writing is atomic (a temporary file in the target
folder, then a rename: :mod:`ssp.cosim.files`) and deterministic (floats as ``repr``, the
shortest text that reads back to the same double), so identical runs give
byte-identical files.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .files import atomic_path


class Recorder:
    """Rows of every output of a :class:`ssp.cosim.master.Simulation`, plus connected inputs.

    Columns, per component in .ssd order: its connected inputs, then its outputs, each
    named ``component.variable``. An input column repeats the output it is connected to.
    """

    def __init__(self, sim):
        self.t0, self.h = sim.t0, sim.h
        self._times = sim.times
        self.data = np.empty((sim.n_steps + 1, len(sim.y)))
        self.rows = 0
        order = []
        for comp in sim.system.component_names():
            order += [(f"{c}.{name}", src) for c, name, src in sim.connected_inputs if c == comp]
            order += [(f"{c}.{name}", i) for i, (c, name) in enumerate(sim.columns) if c == comp]
        self.names = [name for name, _ in order]
        self._index = np.array([i for _, i in order], dtype=np.intp)
        self._position = {name: j for j, name in enumerate(self.names)}

    def record(self, k: int, y: np.ndarray) -> None:
        self.data[k] = y
        self.rows = k + 1

    @property
    def time(self) -> np.ndarray:
        return self._times[: self.rows]

    def column(self, name: str) -> np.ndarray:
        """The recorded values of ``component.variable``."""
        return self.data[: self.rows, self._index[self._position[name]]]

    def __contains__(self, name: str) -> bool:
        return name in self._position

    def table(self) -> np.ndarray:
        """(rows, columns) in ``names`` order, without time."""
        return self.data[: self.rows][:, self._index]

    def write_csv(self, path: Path | str) -> Path:
        return write_csv(path, self.names, self.time, self.table())


def format_time(t: float) -> str:
    return repr(float(t))


def write_csv(path: Path | str, names: list[str], time: np.ndarray, table: np.ndarray) -> Path:
    """Write ``time`` and ``table`` columns to ``path`` atomically."""
    path = Path(path)
    with atomic_path(path, suffix=".csv.tmp") as tmp:
        with open(tmp, "w", newline="\n", encoding="utf-8") as f:
            f.write(",".join(["time", *names]) + "\n")
            for t, row in zip(time.tolist(), table.tolist()):
                f.write(format_time(t) + "," + ",".join(map(repr, row)) + "\n")
    return path


def read_csv(path: Path | str) -> tuple[list[str], np.ndarray]:
    """(column names without time, array with time in column 0) of a result file."""
    path = Path(path)
    with open(path, encoding="utf-8") as f:
        header = f.readline().rstrip("\n").split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return header[1:], data
