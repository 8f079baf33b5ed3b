"""The FMU instances of a run: unzipped, loaded, instantiated, called, freed.

Each FMU is unzipped into its own ``riser_cosim_*`` temporary folder (in
``Settings.workdir``, else the system's temporary folder), removed when the instances
are closed, whatever happened. With ``Settings.reuse_unzipped`` (a batch's runs, in the
batch's work folder) an FMU is unzipped once per process and content (sha256 of the
.fmu file) into ``riser_cosim_fmu-<hash>-<pid>-<n>`` and that folder serves the later
runs of the process: no unzipping, the same library path, so the library loaded by the
first run is the one the next runs use (a loaded FMU library stays mapped: without
reuse each run would map another copy). A folder serves one instance at a time (two
components of one FMU in a run get two folders, as without reuse); it is kept after the
run (left alone after a fatal error of its FMU) and goes with the work folder. Every
FMU is reused so, whatever its model description says, as FMU masters that load an FMU
once per process do; an FMU that writes into its unzipped folder sees what earlier
runs wrote. With ``Settings.isolate`` nothing is reused, and an FMI 2.0 FMU runs in a worker
process of its own (:mod:`ssp.cosim.isolation`). A model exchange FMU runs with
the master's integrator (:mod:`ssp.cosim.modelexchange`).

Every FMI call outside the step loop goes through :meth:`Instances.call`: a failure
becomes a :class:`ssp.errors.SimulationError` (an :class:`InitializationError` before
the first step) naming the component, its file, the call, the time and the FMU's own
message.
"""
from __future__ import annotations

import functools
import hashlib
import itertools
import os
import shutil
import tempfile
import zipfile

import fmpy
from fmpy import extract

from ..description.archives import shown
from ..description.ssd import check_archive_size
from ..errors import InitializationError, SettingsError, SimulationError, UserError, one_line
from . import exchange
from .fmilog import FmiLog
from .modelexchange import ModelExchange
from .settings import Settings, check_solver
from .slaves import make_slave

ABANDONED: list = []  # loggers of instances left alive after a fatal error

# with Settings.reuse_unzipped: the FMUs unzipped in this process, by content
_DIGESTS: dict[tuple[str, int, int], str] = {}  # (path, mtime_ns, size): sha256
_UNZIPPED: dict[tuple[str, int, str], list[str]] = {}  # (workdir, pid, sha256): idle folders
_SERIAL = itertools.count()


def _text(error: BaseException) -> str:
    """The error's message on one line, or its type's name when it has none."""
    return one_line(error) or type(error).__name__


def _binary_problem(error: BaseException, unzipdir: str, fmu_path) -> str:
    """Why an unzipped FMU's binary did not load, naming its entries, never the
    temporary folder; when the binary is missing, the binaries/ folders the archive
    has (the unzipped folder holds this platform's only)."""
    text = _text(error).replace(str(unzipdir) + os.sep, "")
    if "Cannot find shared library" not in text:
        return text
    try:
        with zipfile.ZipFile(fmu_path) as archive:
            names = archive.namelist()
    except (zipfile.BadZipFile, OSError):
        names = []
    found = sorted({name.split("/")[1] for name in names
                    if name.startswith("binaries/") and name.count("/") >= 2})
    return f"{text} (its binaries: {', '.join(found) if found else 'none'})"


#: the binaries/ folders a master here loads from: FMI 1.0 and 2.0 name the platform
#: (linux64), FMI 3.0 by its tuple (x86_64-linux)
_PLATFORMS = frozenset({fmpy.platform, fmpy.platform_tuple})


def unzipped_member(name: str) -> bool:
    """Whether the archive member ``name`` of an FMU is unzipped to run it: all but its
    ``sources/`` and ``documentation/`` and the binaries of other platforms, which
    nothing reads while it runs (an FMU's own files are found through its resources
    folder)."""
    top, _, rest = name.partition("/")
    if top == "binaries":
        return rest.split("/", 1)[0] in _PLATFORMS
    return top not in ("sources", "documentation")


class Instances:
    """The units' FMUs: ``units`` ({component: unit}, .ssd order), ``interfaces``
    ({component: FmuInterface}); ``log`` (an :class:`FmiLog`) once instantiated."""

    def __init__(self, units: dict, interfaces: dict, settings: Settings):
        self.units = units
        self.interfaces = interfaces
        self.settings = settings
        self.log: FmiLog | None = None
        self._lent: dict[str, tuple] = {}  # {component: key in _UNZIPPED} of reused folders
        check_solver(settings)

    def instantiate(self, t0: float) -> None:
        """Unzip, load and instantiate every FMU."""
        self.log = FmiLog()
        for name, unit in self.units.items():
            fmu = unit.interface
            where = f"component '{name}' ({shown(fmu.path)})"
            raw_class = self._isolated(fmu, name)  # refuses before anything is unzipped
            lent = self._reused(fmu, where)
            if lent is not None:
                self._lent[name] = lent[0]
                unit.unzipdir = lent[1]
            else:
                unit.unzipdir = self._work_folder()
                _unzip(fmu, unit.unzipdir, where)
            cwd = os.getcwd()
            try:
                slave = (ModelExchange(fmu, unit.unzipdir, name, self.settings)
                         if fmu.model_exchange else
                         make_slave(fmu, unit.unzipdir, name, raw_class))
            except Exception as error:  # no binary for this platform, a broken library
                os.chdir(cwd)  # fmpy changes into the binary's folder and stays there
                raise UserError(f"{where}: cannot load the FMU's binary: "
                                f"{_binary_problem(error, unit.unzipdir, fmu.path)}") from None
            try:
                self.call(name, "instantiate", t0, slave.instantiate, self.log,
                          error=InitializationError)
            except BaseException:
                release(slave.raw)
                raise
            unit.adapter = slave
            unit.slave = slave.raw

    def _work_folder(self) -> str:
        """A new folder to unzip one FMU into, in ``Settings.workdir`` (else the system's
        temporary folder); an error naming the folder when it cannot be made."""
        parent = self.settings.workdir
        try:
            return tempfile.mkdtemp(prefix="riser_cosim_", dir=parent)
        except OSError as error:
            raise SettingsError(
                "workdir", "cannot make a folder to unzip the FMUs into in {folder}: "
                "{reason}", folder=parent or tempfile.gettempdir(),
                reason=error.strerror or _text(error)) from None

    def _reused(self, fmu, where: str) -> tuple[tuple, str] | None:
        """With ``Settings.reuse_unzipped`` (and a workdir, without isolate): (its key,
        an idle folder of this process holding ``fmu`` unzipped), unzipped now when there
        is none; None: a fresh folder of its own (also when the file cannot be read:
        the unzipping names the error)."""
        settings = self.settings
        if not (settings.reuse_unzipped and settings.workdir) or settings.isolate:
            return None
        try:
            sha = _digest(fmu.path)
        except OSError:
            return None
        key = (settings.workdir, os.getpid(), sha)
        idle = _UNZIPPED.setdefault(key, [])
        while idle:
            folder = idle.pop()
            if os.path.isdir(folder):
                return key, folder
        temporary = self._work_folder()
        try:
            _unzip(fmu, temporary, where)
            folder = os.path.join(settings.workdir, f"riser_cosim_fmu-{sha[:16]}-"
                                  f"{os.getpid()}-{next(_SERIAL)}")
            try:
                os.rename(temporary, folder)  # whole or not at all
            except OSError:
                folder = temporary  # a name taken: the unzipped folder as it is
        except BaseException:
            shutil.rmtree(temporary, ignore_errors=True)
            raise
        return key, folder

    def _isolated(self, fmu, name: str):
        """With ``Settings.isolate``: the class of an FMI 2.0 FMU's slave, a proxy of
        fmpy's FMU2Slave whose FMU runs in a worker process of its own
        (:mod:`ssp.cosim.isolation`); None runs it in this process."""
        if not self.settings.isolate:
            return None
        if fmu.model_exchange:
            raise SettingsError("isolate", "component '{component}' ({file}) is a model "
                                "exchange FMU; {isolate} runs co-simulation FMUs only",
                                component=name, file=fmu.path.name)
        if fmu.fmi_version != "2.0":
            raise SettingsError("isolate", "component '{component}' ({file}) is FMI "
                                "{version}; {isolate} runs FMI 2.0 FMUs only",
                                component=name, file=fmu.path.name, version=fmu.fmi_version)
        from .isolation import IsolatedSlave  # multiprocessing and sockets: only when asked

        return functools.partial(IsolatedSlave, log=self.log, timeout=self.settings.timeout)

    def close(self) -> None:
        """Terminate and free every instance, as far as FMI 2.0 allows: after an error
        only fmi2FreeInstance, after a fatal error no call at all (the instances are
        left to the process exit). The unzipped FMUs are removed in every case (a
        loaded shared library stays mapped; a fatally failed instance is never called
        again); a reused folder (``Settings.reuse_unzipped``) is kept for the next run
        of this process, but not the folder of an FMU that failed fatally (a fatal
        error leaves every instance of its library unusable): that one is left to the
        work folder, and the next run unzips the FMU anew."""
        fatal = any(u.status >= 4 for u in self.units.values())
        if fatal and self.log is not None:
            ABANDONED.append(self.log)  # the instances may still call the logger
        stop = None  # a signal during a call: no further calls, the folders still go
        for name, unit in self.units.items():
            slave = unit.adapter
            if slave is not None and not fatal and stop is None:
                # free the instance but keep the library loaded (pythonfmu binaries
                # cannot be unloaded cleanly)
                calls = [] if unit.status >= 3 else [slave.terminate]
                calls.append(slave.free)
                for action in calls:
                    try:
                        action()
                    except Exception:
                        pass
                    except KeyboardInterrupt as interrupt:
                        stop = interrupt
                        break
            release(unit.slave)
            unit.adapter = None
            unit.slave = None
            if unit.unzipdir:
                lent = self._lent.pop(name, None)
                if lent is None:
                    shutil.rmtree(unit.unzipdir, ignore_errors=True)
                elif unit.status < 4 and stop is None:
                    _UNZIPPED.setdefault(lent, []).append(unit.unzipdir)
                unit.unzipdir = None
        if stop is not None:
            raise stop

    def call(self, name: str, what: str, t: float, action, *args, last_good=None,
             error=SimulationError, message=None, **kwargs):
        """Run one FMI call of ``name``, ``action(*args, **kwargs)``; a failure is a
        SimulationError (``error``: its type) naming the component, the call (``what``)
        and the time, or ``message`` if given."""
        try:
            return action(*args, **kwargs)
        except UserError:
            raise
        except Exception as failure:  # fmpy's FMICallException, or its own Exception
            self.units[name].status = max(self.units[name].status,
                                          exchange.status_of(failure))
            detail = (self.log.last_error(name) if self.log else None) or _text(failure)
            head = message or f"failed in {what} at t = {t:.6g} s"
            raise error(
                f"component '{name}' ({self.interfaces[name].path.name}) {head}: {detail}",
                name, t, last_good) from None

    def variable(self, component: str, name: str):
        """The variable ``name`` of ``component``; an error naming both if there is none."""
        interface = self.interfaces.get(component)
        if interface is None:
            raise UserError(f"no component '{component}' in the system")
        var = interface.variables.get(name)
        if var is None:
            raise UserError(f"component '{component}' has no variable '{name}'")
        return var

    def read(self, component: str, name: str):
        """Read one variable back through the FMU (any type)."""
        var = self.variable(component, name)
        values = self.units[component].adapter.get(var.kind, [var.vr], var.size)
        return values if var.shape else values[0]

    def set(self, component: str, name: str, value, t: float, what: str = "setting") -> None:
        """Set one variable during the run (before the step from ``t``); a failure ends
        the run with the rows up to ``t``."""
        var = self.variable(component, name)
        self.call(component, f"{what} '{name}' = {value!r}", t,
                  self.units[component].adapter.set, var.kind, [var.vr], [value],
                  last_good=t)


def _unzip(fmu, folder: str, where: str) -> None:
    """Unzip what runs of ``fmu`` (:func:`unzipped_member`) into ``folder``, its size
    checked first; an error naming the component (``where``) when the archive is
    corrupt."""
    try:
        with zipfile.ZipFile(fmu.path) as archive:  # its size, before extracting
            check_archive_size(archive, where)
        extract(str(fmu.path), unzipdir=folder, include=unzipped_member)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, EOFError, ValueError,
            NotImplementedError, RuntimeError) as error:
        raise UserError(f"{where}: corrupt FMU archive: {_text(error)}") from None


def _digest(path) -> str:
    """The sha256 of the file at ``path``, read once per path, mtime and size."""
    stat = os.stat(path)
    key = (os.fspath(path), stat.st_mtime_ns, stat.st_size)
    digest = _DIGESTS.get(key)
    if digest is None:
        with open(path, "rb") as file:
            digest = _DIGESTS[key] = hashlib.file_digest(file, "sha256").hexdigest()
    return digest


def release(slave) -> None:
    """End the worker process of an isolated FMU (nothing for an in-process one)."""
    close_process = getattr(slave, "close_process", None) if slave is not None else None
    if close_process is not None:
        close_process()
