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
chunk: with numpy loaded and two or more instances, glibc reports
``free(): corrupted unsorted chunks`` and the host dies with SIGABRT after it
has done all its work. Valgrind shows the invalid read in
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


def _mapped_shared_objects(maps: str = "/proc/self/maps") -> list[str]:
    """Paths of the shared objects mapped into this process, in map order."""
    try:
        with open(maps, encoding="utf-8", errors="replace") as f:
            lines = f.readlines()
    except OSError:
        return []
    seen: dict[str, None] = {}
    for line in lines:
        fields = line.split(maxsplit=5)
        if len(fields) == 6:
            path = fields[5].strip()
            if path.startswith("/") and ".so" in os.path.basename(path):
                seen.setdefault(path, None)
    return list(seen)


def _pythonfmu_libraries() -> list[str]:
    """Mapped libraries that look like an FMU binary exporting the symbol."""
    found = []
    for path in _mapped_shared_objects():
        if os.path.basename(os.path.dirname(path)) != "linux64":
            continue
        try:
            lib = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_NOW)
        except OSError:
            continue
        if hasattr(lib, FINALIZE_SYMBOL):
            found.append(path)
    return found


def arm_exit_fix() -> list[str]:
    """Arm the exit fix for every pythonfmu library loaded and not yet armed.

    Cheap and idempotent: call it whenever a slave is instantiated. Returns
    the paths armed by this call (empty when there is nothing to do, e.g. at
    build time, where no FMU binary is loaded).
    """
    if not sys.platform.startswith("linux"):
        return []
    newly = []
    for path in _pythonfmu_libraries():
        if path in _armed:
            continue
        # pin the library: the atexit entry must never outlive its code
        lib = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_NOW | os.RTLD_NODELETE)
        finalize = ctypes.cast(getattr(lib, FINALIZE_SYMBOL), ctypes.c_void_p)
        libc = ctypes.CDLL(None)
        register = libc.__cxa_atexit
        register.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        register.restype = ctypes.c_int
        if register(finalize, None, None) != 0:
            continue
        _armed.add(path)
        newly.append(path)
    return newly


def armed() -> frozenset[str]:
    """The libraries armed so far in this process."""
    return frozenset(_armed)
