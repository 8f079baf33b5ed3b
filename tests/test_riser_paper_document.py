"""docs/paper.md: rendered from docs/paper_data.json alone, every number from the data.

The fast tests read the committed data; the slow one reruns ``riser-cosim paper`` and
compares the committed document with what it writes (timing lines aside).
"""
import json
import re
from pathlib import Path

import pytest

from ssp.errors import UserError
from ssp.riser import paper

DOCS = Path(__file__).resolve().parents[1] / "docs"

# digits the template may hold: equation, figure and file names, exponents of the
# decay law, code spans (parameter names and values of commands)
ALLOWED = [r"`[^`]*`", r"(?m)^\*\*\d+\. ", r"\bclaims? \d+", r"Figures \d and \d",
           r"Assumption \d", r"4ι", r"eqs?\. \(\d+\)(-\(\d+\))?", r"Figs?\. \d",
           r"[\w./-]*\.(png|json|md|ssv)", r"\^?\(\d/\d\)", r"\(2k\)", r"\b2k\b",
           r"\b1/h\b", r"1/η", r"\(1 - "]


class Poison(float):
    """A number that prints as '#', and stays one under arithmetic."""

    def __new__(cls):
        return super().__new__(cls, 1.0)

    def __format__(self, spec):
        return "#"

    def _same(self, *_):
        return Poison()

    __add__ = __radd__ = __sub__ = __rsub__ = __mul__ = __rmul__ = _same
    __truediv__ = __rtruediv__ = __neg__ = _same


def poisoned(x):
    if isinstance(x, bool) or x is None:
        return x
    if isinstance(x, (int, float)):
        return Poison()
    if isinstance(x, str):
        return re.sub(r"[0-9]", "#", x)
    if isinstance(x, list):
        return [poisoned(v) for v in x]
    if isinstance(x, dict):
        return {k: poisoned(v) for k, v in x.items()}
    raise TypeError(type(x))


@pytest.fixture(scope="module")
def data():
    return json.loads((DOCS / paper.DATA_FILE).read_text(encoding="utf-8"))


def test_committed_document_is_the_rendering_of_the_committed_data(data):
    committed = (DOCS / paper.DOCUMENT).read_text(encoding="utf-8")
    assert paper.render(data) == committed


def test_every_number_of_the_document_comes_from_the_data(data):
    text = paper.render(poisoned(data))
    for pattern in ALLOWED:
        text = re.sub(pattern, "", text)
    stray = sorted({line for line in text.splitlines() if re.search(r"[0-9]", line)})
    assert not stray, stray[:5]


def test_poison_catches_a_number_typed_into_the_template(data, monkeypatch):
    original = paper.render
    monkeypatch.setattr(paper, "render", lambda d: original(d) + "settles in 42 s\n")
    text = paper.render(poisoned(data))
    for pattern in ALLOWED:
        text = re.sub(pattern, "", text)
    assert re.search(r"[0-9]", text)


def test_document_structure(data):
    text = (DOCS / paper.DOCUMENT).read_text(encoding="utf-8")
    headings = [line for line in text.splitlines() if line.startswith("## ")]
    assert headings == ["## Figures 2 and 3", "## Metrics, with and without the current",
                        "## The paper's claims, checked against the monitors",
                        "## Sensitivity to the choices the paper leaves open",
                        "## Tuned gains against the paper's, under faults",
                        "## How this was made"]
    for name in paper.FIGURES.values():
        assert f"]({name})" in text
        assert (DOCS / name).is_file()
    claims = re.findall(r"^\*\*(\d+)\. ", text, flags=re.M)
    assert claims == [str(i) for i in range(1, len(claims) + 1)] and len(claims) >= 8
    # both metrics tables list every variant; every sensitivity row is there
    for variant in paper.VARIANTS:
        assert text.count(f"| {variant} |") == 2
    for row in data["sensitivity"]:
        assert f"| {row['key']} |" in text
    assert sum(line.startswith(paper.TIMING_PREFIX) for line in text.splitlines()) == 1


def test_data_holds_what_the_claims_rest_on(data):
    c = data["claims"]
    d = c["decay"]["paper"]
    # the measured series is the measurement, not a line: its ends are the run's
    assert d["samples"][0][1] == data["values"]["initial_tip_offset"]
    assert d["samples"][-1][2] == pytest.approx(d["samples"][-1][1] ** (2 / 3))
    assert c["terms"]["paper"]["check"] < 1e-12
    assert c["in_process_check"] < 1e-9
    assert data["settings"]["runs"] > 40


def test_rerender_writes_the_document_from_the_data_beside_it(tmp_path):
    (tmp_path / paper.DATA_FILE).write_text(
        (DOCS / paper.DATA_FILE).read_text(encoding="utf-8"), encoding="utf-8")
    (tmp_path / paper.DOCUMENT).write_text("an old document\n", encoding="utf-8")
    assert paper.rerender(tmp_path) == tmp_path / paper.DOCUMENT
    rendered = (tmp_path / paper.DOCUMENT).read_text(encoding="utf-8")
    assert rendered == (DOCS / paper.DOCUMENT).read_text(encoding="utf-8")


@pytest.mark.parametrize("content, needle", [
    (None, "no such file"), ("{not json", "not the data of riser-cosim paper"),
    ('{"settings": {}}', "not the data of riser-cosim paper"),
])
def test_rerender_of_bad_data_is_one_line_naming_the_file(tmp_path, content, needle):
    if content is not None:
        (tmp_path / paper.DATA_FILE).write_text(content, encoding="utf-8")
    with pytest.raises(UserError) as error:
        paper.rerender(tmp_path)
    message = str(error.value)
    assert needle in message and str(tmp_path / paper.DATA_FILE) in message
    assert "\n" not in message
    assert not (tmp_path / paper.DOCUMENT).exists()


def test_strip_timing_removes_only_timing_lines():
    text = "a\nRun time: 12 s.\nb\n"
    assert paper.strip_timing(text) == "a\nb\n"


@pytest.mark.slow
@pytest.mark.integration
def test_committed_document_equals_a_fresh_run(tmp_path):
    for name in ("tune_afftc.json", "tune_pd.json"):
        if (DOCS / name).is_file():
            (tmp_path / name).write_text((DOCS / name).read_text(encoding="utf-8"))
    from ssp.cli import main
    assert main(["paper", "--out", str(tmp_path), "--no-plots"]) == 0
    fresh = (tmp_path / paper.DOCUMENT).read_text(encoding="utf-8")
    committed = (DOCS / paper.DOCUMENT).read_text(encoding="utf-8")
    assert paper.strip_timing(fresh) == paper.strip_timing(committed)
