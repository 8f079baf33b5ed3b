"""Observers: what watches a run (after libcosim's ``cosim::observer``).

An :class:`Observer` is added to an execution (``Simulation.add_observer``) and is
called back: :meth:`Observer.simulation_initialized` once, after the initialisation,
with the run's :class:`Signals` (the columns it may read and their values at t0);
:meth:`Observer.step_complete` at every later communication point that is recorded
(every one, unless ``Settings.interval`` keeps fewer), after the step that reached it;
:meth:`Observer.simulation_ended` once when the run ends, completed or not. An observer
reads values only through :class:`Signals`, never the execution's internals.

The compiled step loop (:mod:`ssp.cosim.stepper`) reports a block of recorded points at
a time, after the block's last step, through :meth:`Observer.steps_complete` (the
points, their times and a row of the signal vector per point). Its default calls
:meth:`Observer.step_complete` per point with :attr:`Signals.vector` holding that
point's values, so an observer written for step_complete alone sees the same calls and
values as in the Python loop; the three observers here take the block whole.

Three observers come with the engine: a :class:`Recorder` keeps one row per recorded
communication point, stamped with the time its values belong to (row k is t0 + k h);
a :class:`CsvWriter` writes the rows as the run goes; a :class:`Progress` moves a
progress bar (on a terminal, for long runs).

Writing is atomic (a new temporary file in the target folder, then a rename:
:mod:`ssp.cosim.files`) and deterministic (floats as ``repr``, the shortest text that
reads back to the same double, formatted a block of rows at a time by
:func:`format_rows`, in C when a compiler is at hand: :mod:`ssp.cosim.csvformat`), so
identical runs give byte-identical files. The header quotes a column name as the csv
module does when it holds a comma, a quote or a line break, so
any component or variable name reads back.

A :class:`CsvStream` (what a :class:`CsvWriter` writes with; ``run_to_csv`` uses one)
writes to a new ``<target>.<random>.partial`` beside the target, whole rows at a time,
at least every second of wall time; the file is renamed to the target when the run
ends. After the process is killed (SIGKILL, a crash) that file is a CSV file up to its
last written row; after a failed write (a full disk) the rows written are kept as
``<target>.partial``.
"""
from __future__ import annotations

import contextlib
import csv
import fnmatch
import io
import os
import queue
import threading
import time
from pathlib import Path

import numpy as np


from ..inputs import read_text
from . import csvformat
from .files import WriteError, atomic_file, create_temporary, ensure_folder

FLUSH_SECONDS = 1.0  # a streamed result file is at most this far behind the run


class Signals:
    """What an observer sees of a run (libcosim's ``observable``).

    ``names``: the recorded columns, ``component.variable``; per component in .ssd
    order its connected inputs, then its outputs (``Settings.record`` keeps those it
    names). An input column repeats the output it is connected to.
    ``times``: the communication points observers are called at, ``steps`` their step
    indices (t0 + k h). ``vector``: the run's signal vector, holding the current values
    (read it, never write it); :meth:`positions` gives the places of columns in it.
    """

    def __init__(self, names: list[str], index, vector: np.ndarray, times: np.ndarray,
                 steps: np.ndarray):
        self.names = list(names)
        self.vector = vector
        self.times = times
        self.steps = steps
        self._place = dict(zip(self.names, (int(i) for i in index)))

    def positions(self, names) -> np.ndarray:
        """The places in ``vector`` of the columns ``names`` (for ``vector.take``)."""
        try:
            return np.array([self._place[name] for name in names], dtype=np.intp)
        except KeyError as missing:
            raise KeyError(f"no recorded column {missing.args[0]!r}") from None

    def value(self, name: str) -> float:
        """The current value of the column ``name``."""
        return float(self.vector[self.positions([name])[0]])


class Observer:
    """Callbacks of a run; each does nothing unless a subclass says otherwise."""

    def simulation_initialized(self, signals: Signals) -> None:
        """The FMUs are initialised; ``signals`` holds the values at t0 (step 0)."""

    def step_complete(self, step: int, time: float) -> None:
        """The step to the recorded communication point ``step`` (at ``time``) is done;
        the values at it are in the ``signals`` given to :meth:`simulation_initialized`."""

    def steps_complete(self, steps: np.ndarray, times: np.ndarray, rows: np.ndarray,
                       vector: np.ndarray) -> None:
        """The steps to several recorded communication points are done (the compiled
        step loop, :mod:`ssp.cosim.stepper`, reports a block at a time): ``steps`` and
        ``times`` of each point, in order, and ``rows[i]`` the signal vector at
        ``steps[i]`` (the places of :attr:`Signals.vector`: read a row with
        :meth:`Signals.positions`). ``vector`` is that signal vector.

        The default calls :meth:`step_complete` once per point, with ``vector`` holding
        that point's row, so an observer that implements only step_complete sees what
        it sees in the Python loop: the same calls, in order, with the same values in
        :attr:`Signals.vector` (the execution puts the current values back after the
        block). It is called later than there, after the block's last step, so an
        observer that reads the FMUs themselves (rather than the signals) sees later
        values; such an observer wants ``Settings(compiled_loop=False)``."""
        for step, at, row in zip(steps.tolist(), times.tolist(), rows):
            vector[:] = row
            self.step_complete(step, at)

    def simulation_ended(self) -> None:
        """The run ended: completed, failed or interrupted."""


class Recorder(Observer):
    """Rows of every recorded column (:attr:`Signals.names`), one per recorded
    communication point: ``Settings.record`` (fnmatch patterns) keeps the columns it
    names, and ``Settings.interval`` the rows of every m-th communication point and the
    last one. Empty until the run starts. ``ended_early``: (component, time) when an
    FMU asked to end the simulation before the stop time (the last row is that time),
    else None."""

    def __init__(self):
        self.ended_early: tuple[str, float] | None = None
        self.names: list[str] = []
        self.data = np.empty((0, 0))
        self.rows = 0
        self._times = np.empty(0)
        self._position: dict[str, int] = {}
        self._vector = self._index = None

    def simulation_initialized(self, signals: Signals) -> None:
        self.names = list(signals.names)
        self._position = {name: j for j, name in enumerate(self.names)}
        self._vector = signals.vector
        self._index = signals.positions(self.names)
        self._times = np.array(signals.times, dtype=float)  # each row's own time
        self.data = np.empty((len(self._times), len(self.names)))
        self.rows = 0
        self.step_complete(0, float(signals.times[0]))

    def step_complete(self, step: int, time: float) -> None:
        """Keep the recorded columns at the recorded point ``step``, at ``time``."""
        self._vector.take(self._index, out=self.data[self.rows])
        self._times[self.rows] = time
        self.rows += 1

    def steps_complete(self, steps, times, rows, vector) -> None:
        """Keep the recorded columns of a block of rows, in one take."""
        first, n = self.rows, len(steps)
        # mode "clip" (the places are valid) writes straight into out, unbuffered
        np.take(rows, self._index, axis=1, out=self.data[first:first + n], mode="clip")
        self._times[first:first + n] = times
        self.rows += n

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


class CsvWriter(Observer):
    """Writes every recorded row to ``target`` as the run goes, through a
    :class:`CsvStream` (``stream``, from the start of the run): ``finish()`` renames the
    file to ``target`` (the owner calls it, for a completed or a failed run), and
    ``discard()`` removes it. ``rows`` counts the rows written."""

    def __init__(self, target: Path | str):
        self.target = Path(target)
        self.stream: CsvStream | None = None
        self.rows = 0
        self.last_time: float | None = None

    def simulation_initialized(self, signals: Signals) -> None:
        self.stream = CsvStream(self.target, signals.names)
        self._vector = signals.vector
        self._index = signals.positions(signals.names)
        self.step_complete(0, float(signals.times[0]))

    def step_complete(self, step: int, time: float) -> None:
        self.stream.write_from(time, self._vector, self._index)
        self.rows += 1
        self.last_time = time

    def steps_complete(self, steps, times, rows, vector) -> None:
        """Write a block of rows (the same bytes as row by row)."""
        if not len(steps):
            return
        self.stream.write_rows(times, rows, self._index)
        self.rows += len(steps)
        self.last_time = float(times[-1])

    def finish(self) -> Path:
        return self.stream.finish()

    def discard(self) -> None:
        if self.stream is not None:
            self.stream.discard()


def progress_bar(n_steps: int, wanted: bool | None):
    """A progress bar of ``n_steps`` steps, or None. ``wanted`` None: on a terminal
    (standard error), for runs over 1000 steps."""
    if wanted is None:
        wanted = n_steps > 1000 and os.isatty(2)
    if not wanted:
        return None
    # imported for a bar only: tqdm reads its version from the package metadata, a
    # tenth of the start-up of a run
    from tqdm import tqdm

    return tqdm(total=n_steps, unit="step", desc="co-simulation", leave=False)


class Progress(Observer):
    """Moves ``bar`` (a tqdm bar of ``n_steps``) in hundredths of the run, or by the
    steps between recorded points where those are further apart."""

    def __init__(self, bar, n_steps: int):
        self.bar = bar
        self.chunk = max(1, n_steps // 100)
        self.shown = 0

    def step_complete(self, step: int, time: float) -> None:
        if step - self.shown >= self.chunk:  # at least a hundredth since the last move
            self.bar.update(step - self.shown)
            self.shown = step

    def steps_complete(self, steps, times, rows, vector) -> None:
        """The moves :meth:`step_complete` makes point by point, found by bisection:
        one pass per move (at most a hundred in a run), not per point."""
        while True:
            i = int(np.searchsorted(steps, self.shown + self.chunk))  # the next move's
            if i >= len(steps):
                return
            self.step_complete(int(steps[i]), float(times[i]))

    def simulation_ended(self) -> None:
        self.bar.close()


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


def format_rows(block: np.ndarray) -> str:
    """The CSV lines of ``block`` (rows of time and values, floats): each number as
    ``repr(float)`` writes it, the shortest text that reads back to the same double,
    the whole block in one call (:func:`format_rows_bytes`)."""
    return format_rows_bytes(block).decode("ascii")


def format_rows_bytes(block: np.ndarray) -> bytes:
    """:func:`format_rows` as ASCII bytes (what a file gets): by the C formatter
    (:mod:`ssp.cosim.csvformat`), else by :func:`format_rows_repr`, byte for byte the
    same."""
    block = np.ascontiguousarray(block, dtype=np.float64)
    native, _ = csvformat.formatter()
    if native is None:
        return format_rows_repr(block).encode("ascii")
    return native.rows(block)


def format_rows_repr(block: np.ndarray) -> str:
    """:func:`format_rows` by ``repr`` of the block as a nested list (every float as
    repr writes it, in one call), the list's brackets and separators then replaced by
    the CSV's (no float's text holds a bracket, a comma or a space)."""
    if block.shape[0] == 0:
        return ""
    text = repr(block.tolist())
    return text[2:-2].replace("], [", "\n").replace(", ", ",") + "\n"


def write_csv(path: Path | str, names: list[str], time: np.ndarray, table: np.ndarray) -> Path:
    """Write ``time`` and ``table`` columns to ``path`` atomically."""
    path = Path(path)
    block = np.empty((len(time), len(names) + 1))
    block[:, 0] = time
    block[:, 1:] = np.asarray(table, dtype=float).reshape(len(time), len(names))
    with atomic_file(path, suffix=".csv.tmp") as f:
        f.write(header_line(names))
        for first in range(0, len(block), CsvStream.BLOCK_ROWS):
            f.write(format_rows(block[first:first + CsvStream.BLOCK_ROWS]))
    return path


class _Formatting:
    """One block's lines, formatted on :class:`BlockFormatter`'s thread."""

    __slots__ = ("block", "lines", "error", "done")

    def __init__(self, block: np.ndarray):
        self.block, self.lines, self.error = block, b"", None
        self.done = threading.Event()

    def result(self) -> bytes:
        self.done.wait()
        if self.error is not None:
            raise self.error
        return self.lines


class BlockFormatter:
    """Formats blocks of rows (:func:`format_rows_bytes`) on a thread of its own, in
    the order given: the C formatter runs without the GIL, so a block is formatted
    while the run goes on. :meth:`close` ends the thread (a daemon: a stream that is
    never closed does not hold the process's exit)."""

    def __init__(self):
        self._jobs: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._work, name="csv-format", daemon=True)
        self._thread.start()

    def submit(self, block: np.ndarray) -> _Formatting:
        """Format ``block`` (owned by the formatter from now on)."""
        job = _Formatting(block)
        self._jobs.put(job)
        return job

    def _work(self) -> None:
        while (job := self._jobs.get()) is not None:
            try:
                job.lines = format_rows_bytes(job.block)
            except BaseException as error:  # handed to the stream's thread
                job.error = error
            job.block = None
            job.done.set()

    def close(self) -> None:
        self._jobs.put(None)
        self._thread.join()


class CsvStream:
    """Rows written as they come to a new temporary file ``<target>.<random>.partial``
    beside the target (created with O_EXCL and O_NOFOLLOW: a symlink at any name is
    never followed), whole rows at a time, at least every ``FLUSH_SECONDS`` of wall
    time; :meth:`finish` fsyncs it and renames it to the target (concurrent runs to one
    target never mix rows: the last to finish wins), :meth:`discard` removes it.

    When a write fails (a full disk), the whole rows written so far are kept as
    ``<target>.partial`` and a :class:`ssp.cosim.files.WriteError` names that file and
    the time of its last row.

    With the C formatter, full blocks are formatted on a :class:`BlockFormatter`'s
    thread while the run goes on; the bytes and their order are the same."""

    BLOCK_ROWS = 512  # rows formatted at a time

    def __init__(self, target: Path | str, names: list[str]):
        self.target = Path(target)
        self.partial = self.target.with_name(self.target.name + ".partial")
        ensure_folder(self.target.parent)
        self._fd, self.temporary = create_temporary(self.target, ".partial", hidden=False)
        self._block = np.empty((self.BLOCK_ROWS, len(names) + 1))
        self._filled = 0
        self._chunks: list[bytes | _Formatting] = [header_line(names).encode("utf-8")]
        self._threaded = csvformat.formatter()[0] is not None  # C: full blocks on a thread
        self._formatter: BlockFormatter | None = None  # started with the first full block
        self._times: list[float] = []  # of the rows in _chunks, in order
        self._header_pending = True
        self._size = 0  # bytes on disk
        self.last_time: float | None = None  # of the last row on disk
        self._last = time.monotonic()
        self.flush()

    def write(self, t: float, row: np.ndarray) -> None:
        self._block[self._filled, 0] = t
        self._block[self._filled, 1:] = row
        self._next()

    def write_from(self, t: float, vector: np.ndarray, index: np.ndarray) -> None:
        """:meth:`write` of the row ``vector[index]``, taken straight into the block."""
        self._block[self._filled, 0] = t
        vector.take(index, out=self._block[self._filled, 1:])
        self._next()

    def write_rows(self, times: np.ndarray, rows: np.ndarray, index: np.ndarray) -> None:
        """:meth:`write_from` of each row of ``rows`` (signal vectors) at its time in
        ``times``, a block at a time; the flush follows the block."""
        done, n = 0, len(times)
        while done < n:
            take = min(n - done, self.BLOCK_ROWS - self._filled)
            block = self._block[self._filled:self._filled + take]
            block[:, 0] = times[done:done + take]
            block[:, 1:] = rows[done:done + take].take(index, axis=1)
            done += take
            self._filled += take
            if self._filled == self.BLOCK_ROWS:
                self._format()
        self._flush_due()

    def _next(self) -> None:
        self._filled += 1
        if self._filled == self.BLOCK_ROWS:
            self._format()
        self._flush_due()

    def _flush_due(self) -> None:
        """Flush when ``FLUSH_SECONDS`` have passed since the last flush."""
        now = time.monotonic()
        if now - self._last >= FLUSH_SECONDS:
            self.flush()
            self._last = now

    def _format(self) -> None:
        block = self._block[: self._filled]
        self._times.extend(block[:, 0].tolist())
        if self._threaded and self._filled == self.BLOCK_ROWS:
            if self._formatter is None:
                self._formatter = BlockFormatter()
            self._chunks.append(self._formatter.submit(self._block))  # owned by the thread
            self._block = np.empty_like(self._block)
        elif self._filled:
            self._chunks.append(format_rows_bytes(block))
        self._filled = 0

    def flush(self) -> None:
        """Hand the rows so far to the operating system (whole rows)."""
        if self._fd is None:
            return
        self._format()
        if not self._chunks:
            return
        data = b"".join(c if isinstance(c, bytes) else c.result() for c in self._chunks)
        self._chunks.clear()
        written = 0
        try:
            while written < len(data):
                written += os.write(self._fd, data[written:])
        except OSError as error:
            self._fail(error, data, written)
        self._size += written
        self._header_pending = False
        if self._times:
            self.last_time = self._times[-1]
        self._times.clear()

    def _fail(self, error: OSError, data: bytes = b"", written: int = 0) -> None:
        """Keep the whole rows on disk as ``<target>.partial``; raise the WriteError."""
        keep = data.rfind(b"\n", 0, written) + 1
        rows = data.count(b"\n", 0, keep) - (1 if self._header_pending and keep else 0)
        if rows > 0:
            self.last_time = self._times[rows - 1]
        with contextlib.suppress(OSError):
            os.ftruncate(self._fd, self._size + keep)
        self._close()
        reason = error.strerror or str(error)
        if self.last_time is None:
            with contextlib.suppress(OSError):
                os.unlink(self.temporary)
            raise WriteError(f"cannot write {self.target}: {reason}; no rows were "
                             f"written") from None
        try:
            os.replace(self.temporary, self.partial)
        except OSError:
            kept = self.temporary
        else:
            kept = self.partial
        raise WriteError(f"cannot write {self.target}: {reason}; the rows up to t = "
                         f"{self.last_time:.6g} s are kept in {kept}", kept) from None

    def finish(self) -> Path:
        """Flush, fsync, close and rename to the target; returns the target."""
        self.flush()
        try:
            os.fsync(self._fd)
        except OSError as error:
            self._fail(error)
        self._close()
        os.replace(self.temporary, self.target)
        return self.target

    def discard(self) -> None:
        self._close()
        with contextlib.suppress(OSError):
            os.unlink(self.temporary)

    def _close(self) -> None:
        if self._formatter is not None:
            self._formatter.close()
            self._formatter = None
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def read_csv(path: Path | str) -> tuple[list[str], np.ndarray]:
    """(column names without time, array with time in column 0) of a result file, read
    with :func:`ssp.inputs.read_text`."""
    return parse_csv(read_text(path, "result file"))


def parse_csv(text: str) -> tuple[list[str], np.ndarray]:
    """(column names without time, array with time in column 0) of a result file's
    text; ValueError (or csv.Error) if it is not one."""
    f = io.StringIO(text, newline="")
    header = next(csv.reader(f), None)
    if not header:
        raise ValueError("no header")
    return header[1:], np.loadtxt(f, delimiter=",", ndmin=2)
