"""Compile and load the C kernels of the cores (``plant/kernel.c`` and the like) with ctypes.

A kernel is one C file beside the numpy code it mirrors. Its shared library is named after
a hash of the source, the compiler flags and the platform (``kernel-<hash>.so``), so a
library never outlives its source. A library is compiled once, with the system C compiler,
into the per-user cache (:func:`library_folder`: one folder per compiler, so that a change
of compiler compiles afresh), never beside its source, and found there by every later run.
``riser-cosim build`` packs the library into each FMU, flat in its resources folder beside
the core package; the FMU's copy of this module finds it there, in any process, without a
compiler. Without a compiler and without the library, :func:`load` returns the reason and
the caller keeps its numpy path.

The cache is ``$RISER_COSIM_CACHE`` when that is set, else the user cache folder of
platformdirs (``~/.cache/riser-cosim`` on Linux); inside an FMU, whose Python may lack
platformdirs, ``$XDG_CACHE_HOME/riser-cosim`` or ``~/.cache/riser-cosim``.

Flags: -O3 and -ffp-contract=off (no fused multiply-add: each operation is rounded as
numpy rounds it); no -march, so a packed library runs on any x86-64.
"""
from __future__ import annotations

import ctypes
import functools
import hashlib
import importlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

FLAGS = ("-O3", "-std=c99", "-D_DEFAULT_SOURCE", "-ffp-contract=off", "-fno-fast-math",
         "-fno-math-errno",
         "-fPIC", "-shared")
SUFFIX = ".dll" if sys.platform == "win32" else ".dylib" if sys.platform == "darwin" else ".so"
APP = "riser-cosim"
#: set to a folder: the cache of built FMUs and compiled kernels (tests, CI)
CACHE_VARIABLE = "RISER_COSIM_CACHE"


class KernelUnavailableError(RuntimeError):
    """No library for a kernel and no compiler to make one."""


def compiler() -> str | None:
    """The C compiler: $CC, else cc, gcc or clang on PATH; None when there is none."""
    if os.environ.get("CC"):
        return shutil.which(os.environ["CC"].split()[0]) and os.environ["CC"]
    for name in ("cc", "gcc", "clang"):
        found = shutil.which(name)
        if found:
            return found
    return None


def library_name(source: Path) -> str:
    """``<stem>-<hash><suffix>``: the hash covers the source, the flags and the platform."""
    digest = hashlib.sha256(Path(source).read_bytes())
    digest.update(repr((FLAGS, sys.platform, platform.machine())).encode())
    return f"{Path(source).stem}-{digest.hexdigest()[:12]}{SUFFIX}"


def cache_root() -> Path:
    """The per-user cache of riser-cosim (built FMUs, compiled kernels): see above."""
    chosen = os.environ.get(CACHE_VARIABLE)
    if chosen:
        return Path(chosen).expanduser().resolve()
    try:
        # optional: an FMU packs this module and declares numpy and scipy only
        platformdirs = importlib.import_module("platformdirs")
    except ImportError:
        base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
        return Path(base) / APP
    return Path(platformdirs.user_cache_dir(APP, appauthor=False))


@functools.lru_cache(maxsize=None)
def _compiler_identity(cc: str) -> str:
    """A short hash of the compiler command and the first line of its ``--version``."""
    try:
        done = subprocess.run([*cc.split(), "--version"], capture_output=True, text=True,
                              timeout=60)
        version = done.stdout.strip().splitlines()[:1]
    except (OSError, subprocess.SubprocessError):
        version = []
    return hashlib.sha256(repr((cc, version)).encode()).hexdigest()[:12]


def library_folder() -> Path | None:
    """The cache folder of the libraries that this compiler compiles, or None without
    a compiler."""
    cc = compiler()
    if cc is None:
        return None
    return cache_root() / "kernels" / f"cc-{_compiler_identity(cc)}"


def _candidates(source: Path):
    """Where a library is looked for, in order: flat beside the core package (an FMU's
    resources folder, where ``riser-cosim build`` packs it), then the cache. The cache
    is only worked out (the compiler asked for its version) when the first is missing."""
    name = library_name(source)
    yield source.parent.parent / name
    folder = library_folder()
    if folder is not None:
        yield folder / name


def find_library(source: Path) -> Path | None:
    """The compiled library of ``source`` if one exists where :func:`load` looks."""
    return next((p for p in _candidates(Path(source)) if p.is_file()), None)


def build_library(source: Path, folder: Path | None = None) -> Path:
    """Compile ``source`` into ``folder`` (default: :func:`library_folder`), unless it is
    there already. Returns the library's path; KernelUnavailableError without a compiler
    or on its error."""
    source = Path(source).resolve()
    cc = compiler()
    if cc is None:
        raise KernelUnavailableError("no C compiler found (cc, gcc, clang or $CC)")
    folder = Path(folder) if folder is not None else library_folder()
    folder.mkdir(parents=True, exist_ok=True)
    target = folder / library_name(source)
    if target.is_file():
        return target
    fd, partial = tempfile.mkstemp(prefix=f".{target.name}.", dir=folder)
    os.close(fd)
    command = [*cc.split(), *FLAGS, "-o", partial, str(source), "-lm"]
    try:
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode != 0:
            raise KernelUnavailableError(f"compiling {source.name} failed: "
                                         f"{done.stderr.strip().splitlines()[-1:]}")
        os.replace(partial, target)     # atomic: a concurrent compile writes the same bytes
    finally:
        Path(partial).unlink(missing_ok=True)
    return target


@functools.lru_cache(maxsize=None)
def _load(source: Path) -> tuple[ctypes.CDLL | None, str]:
    try:
        path = find_library(source) or build_library(source)
        return ctypes.CDLL(str(path)), ""
    except (OSError, KernelUnavailableError) as error:
        return None, str(error)


def load(source: Path) -> tuple[ctypes.CDLL | None, str]:
    """(library, "") for the kernel ``source``, or (None, why not); once per process."""
    return _load(Path(source).resolve())
