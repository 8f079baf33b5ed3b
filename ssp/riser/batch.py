"""One runner for batches of independent tasks (sweep cases, the paper's and the tuner's
runs): here one after the other, or on Dask distributed.

A batch is a list (or a generator) of tasks and one function, run once per task as
``func(task, workdir, *shared)``; the results come back one :class:`Done` each, as they
end (:meth:`Batch.imap`) or in task order (:meth:`Batch.map`). What the runner promises:

- a bounded window: at most a few tasks per worker are submitted at a time, so a batch
  streamed through :meth:`Batch.imap` holds no more of its own for 10,000 tasks than
  for 100 (what each task leaves in the process that ran it is that task's business);
- ``shared`` values (a sweep's system) go to each worker once, not with every task;
- fail-fast on demand (``imap(..., fail_fast=True)``): the first task that raises ends
  the batch with that very error, the work folder removed as ever;
- errors as rows: a task that raises gives a ``Done`` with its one-line error (a
  :class:`~ssp.errors.UserError`: its message; anything else: ``Type: message``), and the
  other tasks go on; a task whose worker process dies gives ``task failed: ...``;
- one work folder per batch, in this process's temporary folder, for what the tasks
  unzip (``workdir``); it is removed when the batch ends, whether it ends well, with
  failed tasks or by KeyboardInterrupt (Ctrl-C), even when a worker died mid-task;
- one place that starts and stops a Dask cluster and its client: :class:`Batch`, a
  context manager. ``workers=0`` runs the tasks here (no Dask needed); otherwise a
  ``LocalCluster`` of ``workers`` single-threaded worker processes on this machine, or
  an existing cluster at ``scheduler`` (its workers need this package installed, not
  this machine's files: see :attr:`Batch.remote`; a worker that cannot import the
  package is named in a warning and gets no task; they may be other machines, so there
  the tasks unzip into their own temporary folders, which each run removes when it
  ends). A LocalCluster keeps its workers' folders (``worker-*``, their ``.dirlock``)
  in the work folder, so they go with it. One
  thread per worker process: pythonfmu slaves run Python code under the GIL, so
  processes, not threads, give parallel co-simulations;
- Dask's log at warnings, one line per record, here and in every worker.
"""
from __future__ import annotations

import logging
import math
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, replace

from ..cosim.interrupts import pending
from ..errors import Interrupted, UserError, one_line

_END = object()
LOG = logging.getLogger(__name__)
# what a worker must import to run a task: run there through the builtin exec, which every
# worker can unpickle, with or without this package
_WORKER_IMPORT = "import ssp.riser.batch"
INSTALL_HINT = ("install the sweeps extra (pip install 'riser-cosim[sweeps]'), or run the "
                "cases one after the other in this process with --workers 0")


@dataclass(frozen=True)
class Done:
    """What one task gave: its ``value``, or its one-line ``error`` (then ``value`` is
    None), the ``seconds`` it ran (NaN when its worker died) and the ``worker`` it ran
    on."""

    task: object
    value: object = None
    error: str | None = None
    seconds: float = math.nan
    worker: str = ""   # the Dask worker's address ("" here)

    @property
    def ok(self) -> bool:
        return self.error is None


def error_text(error: BaseException) -> str:
    """The one-line error of a failed task."""
    if isinstance(error, UserError):
        return str(error)
    return f"{type(error).__name__}: {one_line(error) or 'no message'}"


def worker_address() -> str:
    """The address of the Dask worker this runs in, or "" outside one."""
    distributed = sys.modules.get("distributed")
    if distributed is None:
        return ""
    try:
        return distributed.get_worker().address
    except ValueError:  # not in a worker
        return ""


def attempt(func, task, workdir: str | None, *shared) -> Done:
    """Run one task, ``func(task, workdir, *shared)`` (in whatever process calls it): its
    value or its error as a Done. KeyboardInterrupt and SystemExit go through."""
    started = time.perf_counter()
    try:
        value = func(task, workdir, *shared)
    except Exception as error:  # a row, never a lost batch
        signum = pending()
        if signum:  # a signal inside an FMU's Python, which reported it as a failure
            raise Interrupted(signum) from None
        return Done(task, error=error_text(error), seconds=time.perf_counter() - started,
                    worker=worker_address())
    return Done(task, value, seconds=time.perf_counter() - started, worker=worker_address())


def strict(func, task, workdir: str | None, *shared) -> Done:
    """Run one task like :func:`attempt`, but let its error go through (fail-fast)."""
    started = time.perf_counter()
    value = func(task, workdir, *shared)
    return Done(task, value, seconds=time.perf_counter() - started, worker=worker_address())


def require_dask(command: str = "sweep"):
    """``dask.distributed``, or a UserError naming the extra to install (``command``
    starts the message)."""
    try:
        import dask.distributed  # optional: the sweeps extra
    except ImportError:
        raise UserError(f"{command}: Dask distributed is not installed; "
                        f"{INSTALL_HINT}") from None
    return dask.distributed


class OneLineLog(logging.Filter):
    """Turns a log record into one line: its traceback becomes ``: Type: message`` at the
    end (a worker that loses the scheduler while the cluster closes logs a whole
    traceback per missed heartbeat)."""

    def filter(self, record: logging.LogRecord) -> bool:
        if record.exc_info:
            error = record.exc_info[1]
            if error is not None:
                detail = one_line(error)
                record.msg = f"{record.getMessage()}: {type(error).__name__}" + (
                    f": {detail}" if detail else "")
                record.args = ()
            record.exc_info = None
            record.exc_text = None
        record.stack_info = None
        if isinstance(record.msg, str) and "\n" in record.msg:
            record.msg = one_line(record.getMessage())
            record.args = ()
        return True


def quiet_dask_logs(level: int = logging.WARNING) -> None:
    """Dask's log at ``level`` (warnings by default), one line per record, in this
    process: on the ``distributed`` logger and every handler it writes through."""
    logger = logging.getLogger("distributed")
    logger.setLevel(level)
    # its scratch space lies in the batch's work folder, which is removed whole: a race
    # to remove a part of it first is no error of the run's
    logging.getLogger("distributed.diskutils").setLevel(logging.CRITICAL)
    for handler in [*logger.handlers, *logging.getLogger().handlers]:
        if not any(isinstance(f, OneLineLog) for f in handler.filters):
            handler.addFilter(OneLineLog())


class Batch:
    """Where the tasks of one or more batches run, opened and closed in one place::

        with Batch(workers=2) as batch:
            done = batch.map(func, tasks)

    ``client``: an existing ``dask.distributed.Client``, used as it is (never closed
    here); else ``scheduler``: the address of a running cluster; else ``workers`` = 0:
    here, one after the other; else a LocalCluster of ``workers`` single-threaded
    processes (None: one per CPU), at most ``most`` (the number of tasks, when known).
    ``workdir`` is the batch's work folder, made on entering when the tasks run here or
    on a cluster made here (a cluster at an address, or the client's, may have workers
    on other machines, which unzip into their own temporary folders).
    ``command`` names the command in the messages (``sweep: Dask distributed is not
    installed``). On leaving, the client and the cluster made here are closed and the
    work folder is removed.
    """

    def __init__(self, workers: int | None = None, scheduler: str | None = None,
                 client=None, most: int | None = None, command: str = "sweep"):
        self.workers, self.scheduler, self.most = workers, scheduler, most
        self.command = command
        self.client = client
        self.workdir: str | None = None   # where the tasks unzip (None: their own)
        self._own_client = self._cluster = None
        self._config = None   # Dask's configuration while our cluster runs

    @property
    def here(self) -> bool:
        """The tasks run in this process, one after the other."""
        return self.client is None and self.scheduler is None and self.workers == 0

    def __enter__(self) -> Batch:
        try:
            if self.client is None and self.scheduler is not None:
                self.client = self._own_client = self._connect(self.scheduler)
                return self
            if self.client is None:  # here or on a cluster of ours: a work folder
                self.workdir = self._new_workdir()
                if not self.here:
                    self._start_cluster()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Close the client and the cluster made here, remove the work folder."""
        own, cluster, config = self._own_client, self._cluster, self._config
        self._own_client = self._cluster = self._config = None
        try:
            if own is not None:
                own.close()
                self.client = None
            if cluster is not None:
                cluster.close()
        finally:
            if config is not None:
                config.__exit__(None, None, None)
            if self.workdir is not None:
                shutil.rmtree(self.workdir, ignore_errors=True)
                self.workdir = None

    def _new_workdir(self) -> str:
        try:
            return tempfile.mkdtemp(prefix="riser_batch_")
        except OSError as error:
            raise UserError(f"{self.command}: cannot make a work folder in "
                            f"{tempfile.gettempdir()}: "
                            f"{error.strerror or one_line(error)}") from None

    def _connect(self, address: str):
        distributed = require_dask(self.command)
        try:
            return distributed.Client(address, timeout="10s")
        except Exception as error:
            message = one_line(error) or type(error).__name__
            raise UserError(f"--scheduler {address}: cannot connect: {message}") from None

    def _start_cluster(self) -> None:
        """A LocalCluster of single-threaded worker processes and its client; Dask's log
        at warnings, on one line, here and in every worker."""
        distributed = require_dask(self.command)
        n = self.workers if self.workers is not None else (os.cpu_count() or 1)
        if self.most:
            n = min(n, self.most)
        n = max(1, n)
        quiet_dask_logs()
        import dask  # with distributed, above

        # Dask's own scratch folders (and their purge lock) in the work folder too
        self._config = dask.config.set({"temporary-directory": self.workdir})
        # the scheduler first, held here at once, then the workers: a batch stopped while
        # they start (Ctrl-C, SIGTERM) closes them before their folders go
        self._cluster = distributed.LocalCluster(
            n_workers=0, threads_per_worker=1, processes=True, dashboard_address=":0",
            silence_logs=logging.WARNING, local_directory=self.workdir)
        quiet_dask_logs()  # the cluster's handlers, if it made new ones
        self.client = self._own_client = distributed.Client(self._cluster)
        self._cluster.scale(n)
        self.client.wait_for_workers(n)
        self.client.run(quiet_dask_logs)

    @property
    def remote(self) -> bool:
        """The tasks run on workers that may not see this machine's files (a cluster at
        an address, or a client given)."""
        return not self.here and self.workdir is None

    def imap(self, func, tasks: Iterable, shared: tuple = (), fail_fast: bool = False,
             window: int | None = None) -> Iterator[Done]:
        """Run ``func(task, workdir, *shared)`` for every task; yields one :class:`Done`
        per task as each ends (in the order they end, here: task order). At most
        ``window`` tasks are submitted at a time (default: four per worker), so a batch
        of any size holds only those in memory; ``tasks`` may be a generator.
        ``shared`` values go to each worker once (Dask: scattered, broadcast), not with
        every task. ``fail_fast``: the first task that raises ends the batch with its
        error (the other tasks are cancelled), instead of becoming an error row.
        ``func``, the tasks and ``shared`` must pickle when the batch runs on Dask."""
        for _, done in self._numbered(func, tasks, shared, fail_fast, window):
            yield done

    def _numbered(self, func, tasks, shared, fail_fast, window):
        """:meth:`imap`, each Done with the task's place in ``tasks``."""
        runner = strict if fail_fast else attempt
        if self.here:
            for i, task in enumerate(tasks):
                yield i, runner(func, task, self.workdir, *shared)
            return
        from dask.distributed import as_completed  # optional, imported in __enter__

        client = self.client
        if window is None:
            window = 4 * max(1, len(client.scheduler_info().get("workers", {})))
        usable = self._usable_workers() if self.remote else None
        shared = tuple(client.scatter(value, broadcast=True, hash=True, workers=usable)
                       for value in shared)
        pending = enumerate(tasks)
        running: dict = {}
        queue = as_completed()

        def submit() -> bool:
            item = next(pending, _END)
            if item is _END:
                return False
            future = client.submit(runner, func, item[1], self.workdir, *shared, pure=False,
                                   workers=usable, allow_other_workers=False)
            running[future.key] = item
            queue.add(future)
            return True

        try:
            for _ in range(max(1, window)):
                if not submit():
                    break
            for future in queue:
                i, task = running.pop(future.key)
                try:
                    done = replace(future.result(), task=task)
                except Exception as error:  # the task died, or raised under fail_fast
                    if fail_fast:
                        raise
                    message = one_line(error) or type(error).__name__
                    done = Done(task, error=f"task failed: {type(error).__name__}: {message}")
                future.release()
                submit()
                yield i, done
        finally:
            for future in list(queue.futures):
                future.cancel()
            for future in shared:
                future.release()

    def _usable_workers(self) -> list[str] | None:
        """The workers of a cluster not made here that can import this package (None:
        all of them). Each one that cannot is named in a warning and gets no task; a
        cluster of which none can is a UserError."""
        found = self.client.run(exec, _WORKER_IMPORT, {}, on_error="return")
        lacking = {address: error for address, error in found.items()
                   if isinstance(error, BaseException)}
        if not lacking:
            return None
        for address, error in sorted(lacking.items()):
            LOG.warning("%s: worker %s cannot import riser-cosim (%s): it gets no case",
                        self.command, address, error_text(error))
        usable = sorted(set(found) - set(lacking))
        if not usable:
            address, error = min(lacking.items())
            raise UserError(f"{self.command}: no worker of the cluster can import "
                            f"riser-cosim (worker {address}: {error_text(error)}): install "
                            f"the package on the workers")
        return usable

    def map(self, func, tasks: list, on_done=None, shared: tuple = ()) -> list[Done]:
        """Run ``func(task, workdir, *shared)`` for every task; one :class:`Done` per
        task, in task order. ``on_done(done)`` is called as each task ends (in the order
        they end). See :meth:`imap`."""
        out: list[Done | None] = [None] * len(tasks)
        for i, done in self._numbered(func, tasks, shared, False, None):
            out[i] = done
            if on_done is not None:
                on_done(done)
        return out

def run(func, tasks: list, workers: int | None = None, scheduler: str | None = None,
        client=None, on_done=None, command: str = "sweep") -> list[Done]:
    """One batch: :meth:`Batch.map` on a :class:`Batch` opened and closed here."""
    with Batch(workers, scheduler, client, most=len(tasks), command=command) as batch:
        return batch.map(func, tasks, on_done)
