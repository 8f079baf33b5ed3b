"""Text that cannot be read as markup: every figure is drawn with matplotlib's math text
off, so a variant, a file or a parameter named with ``$`` and ``\\`` shows as written
(with math text on, ``p$\\foo$`` raises in matplotlib's TeX parser when the figure is
saved)."""
import shutil

import pytest

from ssp.cli import main
from ssp.riser import paper, plot, report, sweep
from systems import write_loop_ssd
from test_riser_plot import write_result

matplotlib = pytest.importorskip("matplotlib")

MARKUP = r"p$\foo$"  # no TeX command \foo: math text raises on it


@pytest.fixture
def texts(monkeypatch):
    """Every figure saved: file name -> [(text, parse_math)] of all its texts."""
    seen = {}
    original = plot.save

    def record(fig, path):
        saved = original(fig, path)  # drawn (and so parsed) by the save
        seen[path.name] = [(t.get_text(), t.get_parse_math())
                           for t in fig.findobj(matplotlib.text.Text) if t.get_text()]
        return saved
    monkeypatch.setattr(plot, "save", record)
    return seen


def test_every_riser_figure_shows_its_labels_as_written(tmp_path, texts):
    folder = tmp_path / "cmp"
    folder.mkdir()
    write_result(folder / f"{MARKUP}.csv")
    write_result(folder / "plain.csv", scale=2.0, seed=1)
    assert main(["plot", str(folder), "--out", str(tmp_path / "figs")]) == 0
    assert set(texts) == {"tips.png", "fig2_deflection.png", "fig3_command_force.png"}
    for name, found in texts.items():
        assert any(MARKUP in text for text, _ in found), name  # shown as written
        assert not any(parse for _, parse in found), name
    assert matplotlib.rcParams["text.parse_math"]  # matplotlib's own setting is back


def test_a_sweep_figure_shows_a_parameter_as_written(tmp_path, texts):
    axes = [sweep.parse_grid(f"controller.{MARKUP}=1e6,4e6")]
    cases = sweep.grid_cases(axes)
    rows = [{"case": c.number, "status": "ok", "error": "",
             **{f"settling_{j}": 20.0 + c.number for j in "def"}} for c in cases]
    assert sweep.plot_settling(rows, cases, axes, tmp_path / "s.png") is not None
    assert not any(parse for _, parse in texts["s.png"])


def test_the_papers_figures_are_drawn_with_math_text_off(tmp_path, monkeypatch):
    seen = []
    for name in ("_fig2_deflection", "_fig3_command_force", "_decay_figure",
                 "_estimates_figure"):
        monkeypatch.setattr(paper, name, lambda *args, name=name: seen.append(
            (name, matplotlib.rcParams["text.parse_math"])))
    paper.write_figures({}, {}, tmp_path)
    assert len(seen) == 4 and not any(parse for _, parse in seen)


@pytest.mark.integration
@pytest.mark.processes
def test_compare_with_a_file_named_as_markup_writes_its_report(tmp_path, test_fmus,
                                                               monkeypatch):
    monkeypatch.chdir(tmp_path)
    loop = write_loop_ssd(tmp_path / "sys", test_fmus)
    odd = tmp_path / f"{MARKUP}.fmu"
    shutil.copy(test_fmus["gain"], odd)
    out = tmp_path / "cmp"
    assert main(["compare", str(loop), "--out", str(out), "--swap", f"gain={odd}"]) == 0
    assert (out / report.MANIFEST).exists()
    assert list(out.glob("*.png"))
