"""The README's Python API example runs as written (with the session's built FMUs)."""
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.integration


def api_example() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text[text.index("**Python API.**"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_api_example_runs(built_fmus, monkeypatch, capsys):
    code = api_example()
    assert 'fallbacks=["fmus"]' in code
    folder = Path(next(iter(built_fmus.values()))).parent
    monkeypatch.chdir(ROOT)
    exec(compile(code.replace('fallbacks=["fmus"]', f"fallbacks=[{str(folder)!r}]"),
                 "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert re.fullmatch(r"1001 rows; tip_d at 60 s: -?\d+\.\d{4} m\n", out), out
