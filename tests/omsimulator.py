"""OMSimulator's test systems (../shared/thirdparty/omsimulator), for the tests that run
them: ``pack`` zips a system folder into an .ssp as OMSimulator's build does, and
``result_block`` gives the expected output at the end of the script that loads it.
Tests that use them skip when the folder is absent."""
from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

_DATA = Path("shared", "thirdparty", "omsimulator")
# beside the repository (../shared), found from the repository's copy in mutants/ too
OMSIMULATOR = next((up / _DATA for up in Path(__file__).resolve().parents[1:]
                    if (up / _DATA).is_dir()), Path(__file__).parents[1].parent / _DATA)

needs_omsimulator = pytest.mark.skipif(not OMSIMULATOR.is_dir(),
                                       reason=f"{OMSIMULATOR} is absent")


def pack(name: str, folder: Path) -> Path:
    """``folder/NAME.ssp``: the contents of resources/NAME/, SystemStructure.ssd at the root."""
    source = OMSIMULATOR / "resources" / name
    archive = Path(folder) / f"{name}.ssp"
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as ssp:
        for path in sorted(source.rglob("*")):
            if path.is_file():
                ssp.write(path, path.relative_to(source).as_posix())
    return archive


def result_block(script: str) -> list[str]:
    """The lines of the script's expected output (between ``Result:`` and ``endResult``),
    without the comment marks (``-- `` for Lua, ``## `` for Python)."""
    lines = (OMSIMULATOR / "tests" / script).read_text(encoding="utf-8").splitlines()
    mark = "-- " if script.endswith(".lua") else "## "
    start = next(i for i, line in enumerate(lines) if line.rstrip().endswith("Result:"))
    block = []
    for line in lines[start + 1:]:
        text = line[len(mark):] if line.startswith(mark) else line.lstrip("-#").lstrip()
        if text.strip() == "endResult":
            return block
        block.append(text)
    raise ValueError(f"{script}: no endResult")
