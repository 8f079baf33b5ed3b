"""The README's account of the paper's claims quotes docs/paper.md: every number in that
section stands in the document that ``riser-cosim paper`` writes from its runs (to the
digits the README gives), so none is typed by hand."""
import re
from decimal import Decimal
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NUMBER = re.compile(r"(?<![\w.^])[-−]?\d+(?:\.\d+)?(?:e[-+−]?\d+)?(?![\w.])")


def numbers(text: str) -> list[str]:
    return [n.replace("−", "-") for n in NUMBER.findall(text)]


def claims_section() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text[text.index("### What holds of the paper's claims"):]
    return section[:section.index("\n## ")]


def half_unit(text: str) -> Decimal:
    """Half a unit of the last digit ``text`` gives (0.771 -> 0.0005, 7.88e4 -> 50)."""
    mantissa, _, exponent = text.lower().lstrip("-").partition("e")
    places = len(mantissa.partition(".")[2])
    return Decimal(5).scaleb(-places - 1 + int(exponent or 0))


def test_every_number_of_the_claims_is_in_the_paper_document():
    document = [Decimal(n) for n in numbers((ROOT / "docs" / "paper.md").read_text("utf-8"))]
    quoted = numbers(claims_section())
    assert len(quoted) > 50
    missing = [q for q in quoted
               if not any(abs(d - Decimal(q)) <= half_unit(q) for d in document)]
    assert not missing, f"README numbers not in docs/paper.md: {missing}"
