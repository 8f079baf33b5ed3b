"""The Python examples of the README and of the walk-through run as written (with the
session's built FMUs): the README's **Python API.** block, and every fenced block of
docs/guide/python-api.md marked runnable (```` ```{.python .runnable} ````), in order, in
one namespace, from a folder laid out as the repository after ``riser-cosim build``."""
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
WALK_THROUGH = ROOT / "docs" / "guide" / "python-api.md"
RUNNABLE = re.compile(r"^```\{\.python \.runnable\}\n(.*?)^```", re.S | re.M)

pytestmark = pytest.mark.integration


def api_example() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text[text.index("**Python API.**"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def walk_through() -> list[str]:
    return RUNNABLE.findall(WALK_THROUGH.read_text(encoding="utf-8"))


def test_the_api_example_runs(built_fmus, monkeypatch, capsys):
    code = api_example()
    assert 'fallbacks=["fmus"]' in code
    folder = Path(next(iter(built_fmus.values()))).parent
    monkeypatch.chdir(ROOT)
    exec(compile(code.replace('fallbacks=["fmus"]', f"fallbacks=[{str(folder)!r}]"),
                 "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert re.fullmatch(r"1001 rows; tip_d at 60 s: -?\d+\.\d{4} m\n", out), out


def test_the_walk_through_has_its_blocks():
    blocks = walk_through()
    assert len(blocks) >= 4
    assert "ssp.simulate" in blocks[0] and "ssp.Simulation" in "".join(blocks)


def test_the_walk_through_runs(built_fmus, tmp_path, monkeypatch, capsys):
    (tmp_path / "ssp").symlink_to(ROOT / "ssp", target_is_directory=True)
    (tmp_path / "fmus").mkdir()
    for path in built_fmus.values():
        (tmp_path / "fmus" / Path(path).name).symlink_to(path)
    (tmp_path / "results").mkdir()
    monkeypatch.chdir(tmp_path)
    namespace = {}
    for number, code in enumerate(walk_through(), start=1):
        exec(compile(code, f"{WALK_THROUGH.name}, runnable block {number}", "exec"), namespace)
    out = capsys.readouterr().out
    assert "['plant', 'actuator', 'controller']" in out
    assert re.search(r"^1001 rows; tip_d at 60 s: -?\d+\.\d{4} m$", out, re.M), out
    assert re.search(r"^pd under the fault: \|tip_d\| at 60 s = \d+\.\d{3} m$", out, re.M), out
    assert re.search(r"^101 rows$", out, re.M), out
    assert (tmp_path / "results" / "api_tips.png").stat().st_size > 0
