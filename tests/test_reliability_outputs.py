"""``paper`` and ``plot`` check every file they write against every file they read, and
for being writable, before any work starts (``ssp.cosim.files.check_outputs``)."""
import hashlib
import json
import os
from pathlib import Path

import pytest

from ssp.cli import main
from ssp.errors import UserError
from ssp.riser import builds, paper
from ssp.riser import plot as plotting
from ssp.riser.systems import load

RESULT = "time,plant.tip_d,plant.tip_e\n0,1,2\n0.5,1.5,2.5\n1,2,3\n"
TUNED = {"parameters": {"gain_d": 1.0}, "objective": 1.0, "reference_objective": 2.0,
         "evaluations": 3, "command": "riser-cosim tune", "note": "a note"}


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


# -- plot ----------------------------------------------------------------------------------

@pytest.fixture
def results(tmp_path):
    pytest.importorskip("matplotlib")
    (tmp_path / "a.csv").write_text(RESULT)
    (tmp_path / "tips.png").write_text(RESULT)  # a result CSV under a figure's name
    return tmp_path


def test_plot_refuses_a_figure_that_is_one_of_its_results(capsys, results):
    """Two results: the figures take the report's names (tips.png) in the folder of the
    first; one of the results is that file."""
    before = _digest(results / "tips.png")
    assert main(["plot", str(results / "a.csv"), str(results / "tips.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "tips.png" in err[0] and "own inputs" in err[0], err
    assert _digest(results / "tips.png") == before


def test_plot_refuses_a_figure_that_is_a_hard_link_to_a_result(capsys, results):
    os.link(results / "a.csv", results / "a_tips.png")
    assert main(["plot", str(results / "a.csv")]) == 2
    err = capsys.readouterr().err
    assert "a_tips.png" in err and "own inputs" in err
    assert (results / "a_tips.png").read_text() == RESULT


def test_plot_finds_a_figure_it_cannot_write_before_drawing(capsys, results, monkeypatch):
    (results / "a_tips.png").mkdir()
    drawn = []
    monkeypatch.setattr(plotting, "time_series", lambda *a, **k: drawn.append(a))
    assert main(["plot", str(results / "a.csv")]) == 2
    assert "a_tips.png" in capsys.readouterr().err
    assert not drawn


def test_plot_writes_beside_its_results_otherwise(capsys, results):
    assert main(["plot", str(results / "a.csv")]) == 0, capsys.readouterr().err
    assert (results / "a_tips.png").read_bytes().startswith(b"\x89PNG")


# -- paper ---------------------------------------------------------------------------------

@pytest.fixture
def riser_system(built_fmus, monkeypatch):
    """The paper's system with the session's FMUs; no run may start."""
    monkeypatch.setattr(builds, "fmus_folder",
                        lambda: Path(next(iter(built_fmus.values()))).parent)

    def no_runs(*args, **kwargs):
        raise AssertionError("the runs started")
    monkeypatch.setattr(paper, "run_jobs", no_runs)
    return load(None, None, warn=lambda message: None)[1]


@pytest.mark.integration
def test_paper_finds_an_output_it_cannot_write_before_the_runs(tmp_path, riser_system):
    (tmp_path / paper.DOCUMENT).mkdir()
    with pytest.raises(UserError, match=r"paper: the document .*paper\.md: is a folder"):
        paper.make(riser_system, tmp_path, workers=0, build=False)


@pytest.mark.integration
def test_paper_refuses_an_output_that_is_its_tuning_result(tmp_path, riser_system):
    tuned = tmp_path / "tune_afftc.json"
    tuned.write_text(json.dumps(TUNED))
    os.link(tuned, tmp_path / paper.DATA_FILE)
    with pytest.raises(UserError, match=r"paper: the data .*paper_data\.json: is one of "
                                        r"the run's own inputs \(.*tune_afftc\.json\)"):
        paper.make(riser_system, tmp_path, workers=0, build=False)
    assert json.loads(tuned.read_text()) == TUNED


@pytest.mark.integration
def test_paper_under_a_file_is_one_line_before_the_runs(tmp_path, riser_system):
    (tmp_path / "notes.txt").write_text("mine\n")
    with pytest.raises(UserError, match=r"notes\.txt is a file, not a folder"):
        paper.make(riser_system, tmp_path / "notes.txt" / "paper", workers=0, build=False)
    assert (tmp_path / "notes.txt").read_text() == "mine\n"


def test_paper_rerender_refuses_a_document_that_is_its_data(tmp_path):
    data = tmp_path / paper.DATA_FILE
    data.write_text("{}")
    os.link(data, tmp_path / paper.DOCUMENT)
    with pytest.raises(UserError, match="own inputs"):
        paper.rerender(tmp_path)
    assert data.read_text() == "{}"
