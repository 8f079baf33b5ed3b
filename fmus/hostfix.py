"""A clean process exit for pythonfmu FMUs in any host.

The linux64 binary of pythonfmu 0.7.0 keeps its embedded interpreter in a
namespace-scope ``std::shared_ptr<PyState> pyState`` and clears it twice when
the process exits:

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

The fix here runs inside the FMU, so it works in every host: for each loaded
pythonfmu library it registers the library's exported
``finalizePythonInterpreter`` with ``__cxa_atexit``. A handler registered now
runs before the static destructor registered at load time, so at exit the
interpreter is finalised once, while every other library is still intact,
and both later clean-ups find a null pointer. The library is pinned with
``RTLD_NODELETE`` so the handler can never point into unmapped memory.

Nothing here imports pythonfmu; outside a pythonfmu binary it does nothing.
"""
from __future__ import annotations

import ctypes
import os
import sys

#: the exported function of the pythonfmu binary that clears ``pyState``
FINALIZE_SYMBOL = "finalizePythonInterpreter"

_armed: set[str] = set()


def _candidate_libraries(maps: str = "/proc/self/maps") -> list[str]:
    """Mapped files ``.../linux64/<name>.so`` (where FMU binaries live), in map order."""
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
    no FMU binary is loaded, and none outside Linux).
    """
    if not sys.platform.startswith("linux"):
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
