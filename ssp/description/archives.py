"""How messages name a file that came out of an .ssp archive.

An .ssp is extracted into a private temporary folder; a message about a file in it
names the archive as the user gave it and the entry inside it, joined by ``!`` (as
Java names a jar's entries): ``riser.ssp!SystemStructure.ssd``,
``riser.ssp!resources/gain.ssv``; never the temporary folder.
"""
from __future__ import annotations

from pathlib import Path

_FOLDERS: dict[Path, str] = {}  # extraction folder -> the archive, as the user named it


def register(folder: Path | str, archive: Path | str) -> None:
    """Files under ``folder`` are entries of ``archive`` (as the user gave it)."""
    folder = Path(folder)
    _FOLDERS[folder] = str(archive)
    _FOLDERS[folder.resolve()] = str(archive)


def shown(path: Path | str) -> str:
    """``path`` as messages name it: ``archive.ssp!entry`` for a file extracted from an
    archive, else the path as it is."""
    path = Path(path)
    for folder, archive in list(_FOLDERS.items()):  # another thread may extract one
        try:
            entry = path.relative_to(folder)
        except ValueError:
            continue
        return f"{archive}!{entry.as_posix()}"
    return str(path)


def in_message(text: str, path: Path | str) -> str:
    """``text`` (a message that begins with ``path``) with the path as :func:`shown`
    names it."""
    raw = str(path)
    return shown(path) + text[len(raw):] if text.startswith(raw) else text
