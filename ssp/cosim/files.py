"""The one way a result file is written, and the checks made before any work starts.

Every file a command writes (CSV, metrics, manifests, plots, tuning results, documents,
FMUs, controller scaffolds) goes through :func:`atomic_file` or :func:`atomic_path`: a
uniquely named temporary file, created with ``O_EXCL | O_NOFOLLOW`` in the target's
folder (so a symlink planted at any name is never followed), written, flushed, fsynced
and renamed over the target with :func:`os.replace`. Concurrent writers of one target
never mix bytes: the last complete file wins; a reader never sees a half-written one.
The file gets the mode an ordinary ``open(path, "w")`` would give it (0o666 less the
umask), not the private 0o600 of :func:`tempfile.mkstemp`.

:func:`check_outputs` checks the targets of a command before it starts: none is one of
its inputs (the same file by inode, symlinks resolved), no two are the same file, and
each can be written (its folder is a folder and takes a new file).
"""
from __future__ import annotations

import contextlib
import os
import secrets
import stat
import tempfile
from pathlib import Path

from ..errors import UserError

CREATE_FLAGS = (os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
                | getattr(os, "O_CLOEXEC", 0))


class WriteError(UserError):
    """A result file could not be written (a full disk, a vanished folder); ``kept`` is
    the file holding what was written, if any."""

    def __init__(self, message: object, kept: Path | None = None):
        super().__init__(message)
        self.kept = kept


def _umask() -> int:
    """The process umask, read without changing it where the system allows."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def default_mode() -> int:
    """The permission bits of a newly created ordinary file."""
    return 0o666 & ~_umask()


def ensure_folder(folder: Path | str) -> Path:
    """Make ``folder`` and its parents; a UserError naming the path when a file stands
    where a folder should be (a result file ``README.md/x.csv``) or it cannot be made."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        blocking = next((p for p in [folder, *folder.parents] if p.exists() and not p.is_dir()),
                        folder)
        raise UserError(f"cannot write into {folder}: {blocking} is a file, not a folder"
                        ) from None
    except OSError as error:
        raise UserError(f"cannot make the folder {folder}: {error.strerror}") from None
    return folder


def create_temporary(target: Path, suffix: str = ".tmp", hidden: bool = True) -> tuple[int, Path]:
    """A new file beside ``target``, ``.<name>.<random><suffix>`` (without the dot when
    not ``hidden``), created with O_EXCL and O_NOFOLLOW: (descriptor, path)."""
    prefix = "." if hidden else ""
    for _ in range(100):
        path = target.with_name(f"{prefix}{target.name}.{secrets.token_hex(4)}{suffix}")
        try:
            return os.open(path, CREATE_FLAGS, 0o666), path
        except FileExistsError:
            continue
        except OSError as error:
            raise WriteError(f"cannot write {target}: {error.strerror or error}") from None
    raise WriteError(f"cannot write {target}: no free temporary name in {target.parent}")


def _sync_folder(folder: Path) -> None:
    """Make a rename in ``folder`` durable (where the system lets a folder be fsynced)."""
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def commit(tmp: Path, target: Path) -> Path:
    """fsync the finished temporary file ``tmp`` and rename it to ``target``."""
    fd = os.open(tmp, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, target)
    _sync_folder(target.parent)
    return target


def _failed(target: Path, error: OSError) -> WriteError:
    return WriteError(f"cannot write {target}: {error.strerror or error}")


@contextlib.contextmanager
def atomic_path(target: Path | str, suffix: str = ".tmp"):
    """Yield the path of a new, empty temporary file beside ``target`` for a writer that
    wants a file name (matplotlib, zipfile); on success rename it to ``target``; on any
    error remove it. An OSError while writing becomes a :class:`WriteError`."""
    target = Path(target)
    ensure_folder(target.parent)
    fd, tmp = create_temporary(target, suffix)
    os.close(fd)
    try:
        yield tmp
        commit(tmp, target)
    except BaseException as error:
        _abandon(tmp, target, error)
        raise


def _abandon(tmp, target: Path, error: BaseException) -> None:
    """Remove the temporary file of a write that failed with ``error``; an OSError
    becomes a :class:`WriteError` naming ``target``."""
    with contextlib.suppress(OSError):
        os.unlink(tmp)
    if isinstance(error, OSError) and not isinstance(error, UserError):
        raise _failed(target, error) from None


@contextlib.contextmanager
def atomic_file(target: Path | str, binary: bool = False, suffix: str = ".tmp"):
    """Yield an open file (text: UTF-8 with ``\\n`` line ends) whose content becomes
    ``target`` when the block ends without an error; removed otherwise."""
    target = Path(target)
    ensure_folder(target.parent)
    fd, tmp = create_temporary(target, suffix)
    try:
        with (os.fdopen(fd, "wb") if binary else
              os.fdopen(fd, "w", encoding="utf-8", newline="\n")) as f:
            yield f
        commit(tmp, target)
    except BaseException as error:
        _abandon(tmp, target, error)
        raise


def write_text(target: Path | str, text: str) -> Path:
    """Write ``text`` (UTF-8, ``\\n`` line ends) to ``target`` atomically."""
    with atomic_file(target) as f:
        f.write(text)
    return Path(target)


def write_bytes(target: Path | str, data: bytes) -> Path:
    """Write ``data`` to ``target`` atomically."""
    with atomic_file(target, binary=True) as f:
        f.write(data)
    return Path(target)


def _identity(path: Path) -> tuple[int, int] | None:
    """(device, inode) of the file at ``path``, symlinks followed; None if there is none."""
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return st.st_dev, st.st_ino


def _same(a: Path, b: Path) -> bool:
    """Whether ``a`` and ``b`` are one file: the same inode, or (for a file yet to be
    made) the same path with every symlink resolved."""
    ia, ib = _identity(a), _identity(b)
    if ia is not None and ib is not None:
        return ia == ib
    with contextlib.suppress(OSError, RuntimeError, ValueError):
        return a.resolve() == b.resolve()
    return False


def check_writable(target: Path | str, label: str, inputs=(), folder: bool = False) -> Path:
    """Check, before a run, that ``target`` (a file, or with ``folder`` a folder) can be
    written: no regular file in its path, a writable folder, and none of ``inputs`` (the
    run's own files: system, parameter sets, scenario, FMUs) is that file (the same
    inode, or the same path with symlinks resolved). Returns it."""
    target = Path(target)
    for path in inputs:
        if _same(Path(path), target):
            raise UserError(f"{label} {target}: is one of the run's own inputs "
                            f"({path}); give another file name")
    if target.exists() and not folder and target.is_dir():
        raise UserError(f"{label} {target}: is a folder; give a file name")
    if target.exists() and folder and not target.is_dir():
        raise UserError(f"{label} {target}: not a folder")
    if not folder and _identity(target) is not None and not stat.S_ISREG(os.stat(target).st_mode):
        raise UserError(f"{label} {target}: not a regular file; give a file name")
    existing = target if folder and target.is_dir() else target.parent
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise UserError(f"{label} {target}: {existing} is a file, not a folder")
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as error:
        raise UserError(f"{label} {target}: cannot write in {existing}: "
                        f"{error.strerror or error}") from None
    if target.is_file() and not os.access(target, os.W_OK):
        raise UserError(f"{label} {target}: the file is not writable")
    return target


def check_outputs(outputs, inputs=()) -> list[Path]:
    """Check every output of a command before it starts: ``outputs`` are ``(label,
    path)`` pairs (the label names the output in messages, as the caller calls it);
    each is checked with :func:`check_writable` against ``inputs``, and no two outputs
    may be one file. Returns the paths."""
    checked: list[tuple[str, Path]] = []
    for label, path in outputs:
        path = check_writable(path, label, inputs)
        for other_label, other in checked:
            if _same(path, other):
                raise UserError(f"{label} {path}: the command writes {other} ({other_label}) "
                                f"too; give another file name")
        checked.append((label, path))
    return [path for _, path in checked]
