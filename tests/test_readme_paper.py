"""The pages that quote the paper reproduction quote docs/paper.md: every number in them
stands in the document that ``riser-cosim paper`` writes from its runs (to the digits
the page gives), so none is typed by hand.

The quoting pages: the claims and the tuning of the site's paper section. The output the
paper scenario's page shows is checked against a run of the paper scenario."""
import re
from decimal import Decimal
from pathlib import Path

import pytest

from ssp.cli import main
from ssp.riser import builds

ROOT = Path(__file__).resolve().parents[1]
NUMBER = re.compile(r"(?<![\w.^])[-−]?\d+(?:\.\d+)?(?:e[-+−]?\d+)?(?![\w.])")
QUOTING = {
    # page: (start of the quoted part, its end or None for the end of the page, at least)
    "docs/the-paper/claims.md": ("Checked against each run's own monitors", None, 50),
    "docs/the-paper/tuning.md": ("Side by side in the paper scenario", None, 80),
}


def numbers(text: str) -> list[str]:
    return [n.replace("−", "-") for n in NUMBER.findall(text)]


def quoted_part(page: str) -> str:
    start, end, _ = QUOTING[page]
    text = (ROOT / page).read_text(encoding="utf-8")
    part = text[text.index(start):]
    return part if end is None else part[:part.index(end)]


def claims_section() -> str:
    return quoted_part("docs/the-paper/claims.md")


def half_unit(text: str) -> Decimal:
    """Half a unit of the last digit ``text`` gives (0.771 -> 0.0005, 7.88e4 -> 50)."""
    mantissa, _, exponent = text.lower().lstrip("-").partition("e")
    places = len(mantissa.partition(".")[2])
    return Decimal(5).scaleb(-places - 1 + int(exponent or 0))


def missing_from_the_document(text: str) -> list[str]:
    document = [Decimal(n) for n in numbers((ROOT / "docs" / "paper.md").read_text("utf-8"))]
    return [q for q in numbers(text)
            if not any(abs(d - Decimal(q)) <= half_unit(q) for d in document)]


@pytest.mark.parametrize("page", sorted(QUOTING))
def test_every_number_of_a_quoting_page_is_in_the_paper_document(page):
    quoted = numbers(quoted_part(page))
    assert len(quoted) >= QUOTING[page][2]
    missing = missing_from_the_document(quoted_part(page))
    assert not missing, f"{page}: numbers not in docs/paper.md: {missing}"


def test_a_number_typed_by_hand_is_found():
    assert missing_from_the_document("settles at 57.2 s, not 57.3 s") == ["57.3"]


@pytest.mark.integration
def test_the_paper_scenario_page_shows_what_run_prints(built_fmus, tmp_path, monkeypatch,
                                                       capsys):
    page = (ROOT / "docs" / "getting-started" / "paper-scenario.md").read_text("utf-8")
    shown = re.search(r"```text\n(\| variant .*?)```", page, re.S).group(1)
    (tmp_path / "ssp").symlink_to(ROOT / "ssp", target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(builds, "fmus_folder",
                        lambda: Path(next(iter(built_fmus.values()))).parent)
    assert main(["run", "--no-progress"]) == 0
    assert capsys.readouterr().out == shown
