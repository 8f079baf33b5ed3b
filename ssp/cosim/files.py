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


def check_folder(folder: Path | str) -> Path:
    """``folder`` if it is, or can become, a folder: the nearest existing path on the way
    to it is a folder; else a UserError naming the file in the way. Makes nothing."""
    folder = Path(folder)
    for path in [folder, *folder.parents]:
        if path.exists():
            if not path.is_dir():
                raise UserError(f"cannot write into {folder}: {path} is a file, not a folder")
            break
    return folder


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
