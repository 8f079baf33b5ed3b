"""Atomic result files: written under a temporary name in the target folder, then renamed.

A reader never sees a half-written file, and a failed write leaves nothing behind. The
file gets the mode an ordinary ``open(path, "w")`` would give it (0o666 less the umask),
not the private 0o600 of :func:`tempfile.mkstemp`.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from ..errors import UserError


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
    where a folder should be (``--out README.md/x.csv``) or it cannot be made."""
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


@contextlib.contextmanager
def atomic_path(target: Path | str, suffix: str = ".tmp"):
    """Yield a temporary path next to ``target``; on success give it the ordinary file
    mode and rename it to ``target``; on any error remove it."""
    target = Path(target)
    ensure_folder(target.parent)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=target.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, default_mode())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_text(target: Path | str, text: str) -> Path:
    """Write ``text`` (UTF-8, ``\\n`` line ends) to ``target`` atomically."""
    with atomic_path(target) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
    return Path(target)


def check_writable(target: Path | str, label: str, inputs=(), folder: bool = False) -> Path:
    """Check, before a run, that ``target`` (a file, or with ``folder`` a folder) can be
    written: no regular file in its path, a writable folder, and none of ``inputs`` (the
    run's own files: system, parameter sets, scenario, FMUs) at that path. Returns it."""
    target = Path(target)
    resolved = target.resolve()
    for path in inputs:
        with contextlib.suppress(OSError):
            if Path(path).resolve() == resolved:
                raise UserError(f"{label} {target}: is one of the run's own inputs; "
                                f"give another file name")
    if target.exists() and not folder and target.is_dir():
        raise UserError(f"{label} {target}: is a folder; give a file name")
    if target.exists() and folder and not target.is_dir():
        raise UserError(f"{label} {target}: not a folder")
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
