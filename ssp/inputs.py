"""The one way an input file is read.

Every file a command reads (.ssd, .ssv, .ssm, .ssp, a scenario's JSON, a result CSV for
a plot, a tuning result, a controller script) goes through :func:`read_bytes` or
:func:`read_text`: only a regular file is read (a device, a FIFO or a socket is refused
before any byte is read, and a FIFO is opened without waiting for a writer), its size is
checked against a limit before reading, and a decoding error names the file. A source
URI is checked by :func:`check_uri`: NUL bytes and bad percent-escapes are refused.
"""
from __future__ import annotations

import os
import re
import stat
from pathlib import Path

from .errors import UserError, one_line

MAX_BYTES = 256 * 2**20  # an input file larger than this is refused unread

_KINDS = {stat.S_IFCHR: "a character device", stat.S_IFBLK: "a block device",
          stat.S_IFIFO: "a FIFO", stat.S_IFSOCK: "a socket", stat.S_IFDIR: "a folder"}
_BAD_ESCAPE = re.compile(r"%(?![0-9A-Fa-f]{2})")


def read_bytes(path: Path | str, what: str, limit: int = MAX_BYTES) -> bytes:
    """The bytes of the regular file ``path`` (``what`` it is, for messages: "scenario",
    "system description"); a UserError naming the file when it is missing, not a regular
    file, larger than ``limit`` bytes or unreadable: ``<path>: <what> not found``."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0)
                     | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise UserError(f"{path}: {what} not found") from None
    except IsADirectoryError:
        raise UserError(f"{path}: {what} is a folder, not a file") from None
    except (OSError, ValueError) as error:
        raise UserError(f"{path}: cannot read {what}: "
                        f"{getattr(error, 'strerror', None) or one_line(error)}") from None
    try:
        st = os.fstat(fd)
        _check_stat(path, what, limit, st)
        chunks, size = [], 0
        while True:  # a file that grows while it is read stops at the limit too
            chunk = os.read(fd, min(limit + 1 - size, 2**20))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
            if size > limit:
                raise UserError(f"{path}: {what} is larger than the limit of {limit} bytes")
        return b"".join(chunks)
    except OSError as error:
        raise UserError(f"{path}: cannot read {what}: "
                        f"{error.strerror or one_line(error)}") from None
    finally:
        os.close(fd)


def check_regular(path: Path | str, what: str, limit: int = MAX_BYTES) -> Path:
    """Check that ``path`` is a regular file of at most ``limit`` bytes, for a reader
    that opens it by name itself (zipfile); returns it. The messages of
    :func:`read_bytes`."""
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise UserError(f"{path}: {what} not found") from None
    except (OSError, ValueError) as error:
        raise UserError(f"{path}: cannot read {what}: "
                        f"{getattr(error, 'strerror', None) or one_line(error)}") from None
    _check_stat(path, what, limit, st)
    return path


def _check_stat(path: Path, what: str, limit: int, st: os.stat_result) -> None:
    """A UserError unless ``st`` is of a regular file of at most ``limit`` bytes."""
    if stat.S_ISDIR(st.st_mode):
        raise UserError(f"{path}: {what} is a folder, not a file")
    if not stat.S_ISREG(st.st_mode):
        kind = _KINDS.get(stat.S_IFMT(st.st_mode), "not a regular file")
        raise UserError(f"{path}: {what} is {kind}, not a regular file")
    if st.st_size > limit:
        raise UserError(f"{path}: {what} of {st.st_size} bytes is larger than the "
                        f"limit of {limit} bytes")


def decode(data: bytes, path: Path | str, what: str) -> str:
    """``data`` read from ``path`` as UTF-8; a UserError naming the file and the place
    of the first byte that is not."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        line = data.count(b"\n", 0, error.start) + 1
        raise UserError(f"{path}: {what} is not UTF-8 text (byte "
                        f"0x{data[error.start]:02x} at offset {error.start}, line {line})"
                        ) from None


def read_text(path: Path | str, what: str, limit: int = MAX_BYTES) -> str:
    """The UTF-8 text of the regular file ``path`` (see :func:`read_bytes`), with its
    line ends as they are."""
    return decode(read_bytes(path, what, limit), path, what)


def check_uri(uri: str, where: str) -> str:
    """``uri`` if it holds no NUL byte and every ``%`` starts a two-digit hex escape
    (that does not decode to NUL); a UserError naming ``where`` otherwise."""
    if "\0" in uri:
        raise UserError(f"{where}: source {uri!r}: holds a NUL character")
    bad = _BAD_ESCAPE.search(uri)
    if bad:
        raise UserError(f"{where}: source {uri!r}: bad percent-escape at "
                        f"{uri[bad.start():bad.start() + 3]!r}")
    if "%00" in uri:
        raise UserError(f"{where}: source {uri!r}: holds an escaped NUL (%00)")
    return uri
