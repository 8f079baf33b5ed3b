"""Compile and load the C kernels of the cores (``plant/kernel.c`` and the like) with ctypes.

A kernel is one C file beside the numpy code it mirrors. Its shared library is named after
a hash of the source, the compiler flags and the platform (``kernel-<hash>.so``), so a
library never outlives its source: ``riser-cosim build`` compiles it into the package
folder, from where it is packed into the FMU with the package; loaded from anywhere else
(the source tree, an FMU unpacked on another platform) a missing library is compiled once
with the system C compiler into the package folder, or the user cache when that is read
only, and found there by every later run. Without a compiler and without the library,
:func:`load` returns the reason and the caller keeps its numpy path.

Flags: -O3 and -ffp-contract=off (no fused multiply-add: each operation is rounded as
numpy rounds it); no -march, so a packed library runs on any x86-64.
"""
from __future__ import annotations

import ctypes
import functools
import hashlib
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


def cache_folder() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "riser-cosim" / "kernels"


def _candidates(source: Path) -> list[Path]:
    name = library_name(source)
    return [source.parent / name, source.parent.parent / name, cache_folder() / name]


def find_library(source: Path) -> Path | None:
    """The compiled library of ``source`` if one exists where :func:`load` looks."""
    return next((p for p in _candidates(Path(source)) if p.is_file()), None)


def build_library(source: Path, folder: Path | None = None) -> Path:
    """Compile ``source`` into ``folder`` (default: beside it, or the user cache when that
    is not writable); remove that folder's libraries of older versions of the source.
    Returns the library's path; KernelUnavailableError without a compiler or on its error."""
    source = Path(source).resolve()
    cc = compiler()
    if cc is None:
        raise KernelUnavailableError("no C compiler found (cc, gcc, clang or $CC)")
    if folder is None:
        folder = source.parent if os.access(source.parent, os.W_OK) else cache_folder()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    target = folder / library_name(source)
    for old in folder.glob(f"{source.stem}-*{SUFFIX}"):
        if old != target:
            old.unlink(missing_ok=True)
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
