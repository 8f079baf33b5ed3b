"""Workarounds for faults of pythonfmu 0.7.0's binary, in one place.

Each fix below does nothing unless :data:`NEEDED` is true, that is unless the
pythonfmu in use is a version known to have the faults (0.7.0, the one measured;
an unknown version counts as affected). Dropping the workarounds for a fixed
pythonfmu is this module and its call sites:

- :func:`keep_namespace` / :func:`keep_class_namespace`: pythonfmu's native
  ``findClass()`` releases a *borrowed* reference to the slave module's
  ``__dict__`` once per ``fmi2Instantiate`` (a ``Py_DECREF`` of
  ``PyModule_GetDict``'s result). A script that defines no function (a generated
  controller variant, a test FMU) has nothing else holding that dict: the first
  instantiation frees it, the next one fails and the heap is corrupt (segfaults
  in the garbage collector). ``findClass()`` executes the script once per
  instantiation, which defines the slave class again: one reference kept each
  time a class is defined gives back what is taken, plus one from the import
  itself. ``fmus/slavekit.py`` calls :func:`keep_class_namespace` for every slave
  class; a plain ``Fmi2Slave`` script calls ``keep_namespace(globals())`` in its
  ``__init__`` (once per instance, which balances the same way).
- :func:`reused_class`: ``findClass()`` runs the slave script again at every
  ``fmi2Instantiate`` (the module's namespace as globals, a new dict as locals), walks
  the ``__mro__`` of every class the script leaves in those locals and never releases
  the list it makes of it (``PySequence_List``), then takes the class of the module by
  name. Each instantiation thus kept a new copy of the slave class alive, with its
  methods and ``abc`` data: three classes more per case of a sweep of the riser, the
  memory a long sweep grew by. The metaclass of ``slavekit.TableSlave`` asks
  :func:`reused_class` and, while the script is run that way, gives the class
  statement the module's class itself, the one ``findClass()`` returns anyway; the
  leaked list then holds the same class every time.
- :func:`keep_on_error`: when a Python exception leaves a slave method,
  ``handle_py_exception()`` releases the instance, its class and its log queue
  (``cleanPyObject``) without clearing the pointers, and the instance's destructor
  releases them again at ``fmi2FreeInstance``: a double free per error. Before an
  error leaves a slave, one more reference to each is kept, so every release the
  binary makes has a reference to take.
- :func:`arm_exit_fix`: a clean process exit in any host, below.

The linux64 binary keeps its embedded interpreter in a namespace-scope
``std::shared_ptr<PyState> pyState`` and clears it twice when the process exits:

1. the C++ static destructor of ``pyState`` (registered with ``__cxa_atexit``
   when the library is loaded) drops the last reference: ``~PyState`` wakes
   the worker thread, which runs ``Py_Finalize``, and the control block is
   freed;
2. afterwards ``_dl_fini`` runs the library's ``__attribute__((destructor))``
   ``onLibraryUnload``, which calls ``finalizePythonInterpreter()``, i.e.
   ``pyState = nullptr`` on the already destroyed ``shared_ptr``. That reads
   the freed control block and decrements its use count in freed heap memory.

Whether step 2 aborts depends on what the allocator has put into the freed
chunk: for our plant FMU, and for two or more instances of any numpy FMU,
glibc reports ``free(): corrupted unsorted chunks`` and the host dies with
SIGABRT after it has done all its work. Valgrind shows the invalid read in
``finalizePythonInterpreter`` under ``_dl_fini`` of a block freed by
``__run_exit_handlers``. A dlclose does not help: the library has GNU unique
symbols, so glibc never unloads it.

The fix runs inside the FMU, so it works in every host: for each loaded
pythonfmu library it registers the library's exported
``finalizePythonInterpreter`` with ``__cxa_atexit``. A handler registered now
runs before the static destructor registered at load time, so at exit the
interpreter is finalised once, while every other library is still intact,
and both later clean-ups find a null pointer. The library is pinned with
``RTLD_NODELETE`` so the handler can never point into unmapped memory.
(``fmi2_host -F`` does the same from the host side, for FMUs without this fix.)

The module is packed flat into every FMU (``resources/pythonfmu_compat.py``,
beside ``slavekit.py``) and imports nothing from pythonfmu or the project;
outside a pythonfmu binary :func:`arm_exit_fix` does nothing.
"""
from __future__ import annotations

import ctypes
import os
import sys

#: pythonfmu versions whose binary has the faults worked around here
AFFECTED_VERSIONS = frozenset({"0.7.0"})


def pythonfmu_version() -> str | None:
    """The pythonfmu version: of the pythonfmu already imported (in an FMU, the copy
    packed in it), else from the installed distribution's metadata (importing
    importlib.metadata and reading it costs about 20 ms); None when unknown."""
    module = sys.modules.get("pythonfmu")
    version = getattr(module, "__version__", None)
    if isinstance(version, str):  # imported: its own word, without the metadata's cost
        return version
    from importlib import metadata

    try:
        return metadata.version("pythonfmu")
    except metadata.PackageNotFoundError:
        return None


def needed_for(version: str | None) -> bool:
    """True when pythonfmu ``version`` has the faults (an unknown version has them)."""
    return version is None or version in AFFECTED_VERSIONS


#: whether the workarounds act; each function reads it when called
NEEDED: bool = needed_for(pythonfmu_version())


# -- the slave module's namespace --------------------------------------------------

_NAMESPACE_REFERENCES: list[dict] = []


def keep_namespace(namespace: dict) -> None:
    """Keep one reference to a slave script's namespace (its ``globals()``)."""
    if NEEDED:
        _NAMESPACE_REFERENCES.append(namespace)


def keep_class_namespace(cls: type) -> None:
    """Keep one reference to the namespace of the module that defines ``cls``."""
    if NEEDED:
        module = sys.modules.get(cls.__module__)
        if module is not None:
            _NAMESPACE_REFERENCES.append(vars(module))


def reused_class(name: str, namespace: dict, frame, kind: type = type):
    """The class ``name`` (an instance of ``kind``) of the slave module whose class
    statement is running in ``frame``, when ``findClass()`` runs the module's source
    again (``frame``'s locals are not its globals, and its globals are the module's
    namespace) and the module has that class already; else None, and the statement
    makes the class as usual. What the class's ``__init_subclass__`` does for each
    definition (:func:`keep_class_namespace`) is done here for the reused one."""
    if not NEEDED or frame.f_locals is frame.f_globals:
        return None
    module = sys.modules.get(namespace.get("__module__"))
    if module is None or vars(module) is not frame.f_globals:
        return None
    existing = vars(module).get(name)
    if not isinstance(existing, kind) or existing.__qualname__ != namespace.get("__qualname__"):
        return None
    keep_class_namespace(existing)
    return existing


# -- an error leaving a slave ------------------------------------------------------

_RELEASED_ON_ERROR: list[object] = []


def keep_on_error(slave) -> None:
    """Call just before an exception leaves a method of ``slave`` into the binary."""
    if NEEDED:
        _RELEASED_ON_ERROR.extend((slave, type(slave), slave.log_queue))


# -- the exit fix ------------------------------------------------------------------

#: the exported function of the pythonfmu binary that clears ``pyState``
FINALIZE_SYMBOL = "finalizePythonInterpreter"

_armed: set[str] = set()


_DELETED = " (deleted)"


def _candidate_libraries(maps: str = "/proc/self/maps") -> list[str]:
    """Mapped files ``.../linux64/<name>.so`` (where FMU binaries live), in map order.

    A master removes an FMU's unzipped folder when it closes the FMU, but the library
    stays loaded: the kernel then lists it as ``<path> (deleted)``. It is still found
    by its path (dlopen with RTLD_NOLOAD matches the loaded library's name and does not
    touch the file), so the exit fix also reaches FMUs whose files are gone."""
    try:
        with open(maps, "rb") as f:
            data = f.read()
    except OSError:
        return []
    found: dict[str, None] = {}
    for line in data.split(b"\n"):
        if b"/linux64/" not in line:
            continue
        fields = line.split(maxsplit=5)
        if len(fields) == 6:
            path = os.fsdecode(fields[5].strip())
            if path.endswith(_DELETED):
                path = path[: -len(_DELETED)]
            if path.startswith("/") and path.endswith(".so") and \
                    os.path.basename(os.path.dirname(path)) == "linux64":
                found.setdefault(path, None)
    return list(found)


def _exports_finalize(path: str) -> bool:
    try:
        lib = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_NOW)
    except OSError:  # not loaded (any more), or not a library dlopen accepts
        return False
    return hasattr(lib, FINALIZE_SYMBOL)


def _register_at_exit(path: str) -> bool:
    """Pin the library at ``path`` and put its finalizer on the C atexit list."""
    # RTLD_NODELETE: the atexit entry must never outlive the code it points to
    lib = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_NOW | os.RTLD_NODELETE)
    finalize = ctypes.cast(getattr(lib, FINALIZE_SYMBOL), ctypes.c_void_p)
    register = ctypes.CDLL(None).__cxa_atexit
    register.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
    register.restype = ctypes.c_int
    return register(finalize, None, None) == 0


def arm_exit_fix() -> list[str]:
    """Arm the exit fix for every pythonfmu library loaded and not yet armed.

    A pythonfmu library is one in a ``linux64`` folder that exports
    ``finalizePythonInterpreter``; every FMU in the process has its own copy, and
    each copy has the fault.  Cheap and idempotent: call it whenever a slave is
    instantiated.  Returns the paths armed by this call (none at build time, when
    no FMU binary is loaded, none outside Linux, and none when not :data:`NEEDED`).
    """
    if not NEEDED or not sys.platform.startswith("linux"):
        return []
    newly = []
    for path in _candidate_libraries():
        if path in _armed:
            continue
        if _exports_finalize(path) and _register_at_exit(path):
            _armed.add(path)
            newly.append(path)
    return newly


def armed() -> frozenset[str]:
    """The libraries armed so far in this process."""
    return frozenset(_armed)
