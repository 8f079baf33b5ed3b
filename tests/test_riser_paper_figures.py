"""The figures of docs/paper.md: drawn from the runs they show, the same bytes every time,
and readable (every axes labelled, plain tick labels, no empty half of an axes).

The runs the figures read take a few seconds together; the module is marked slow.
"""
import numpy as np
import pytest

from ssp.cosim import Settings, Simulation
from ssp.riser import paper
from ssp.riser.runs import controller_system, parameter_values, require_ok, run_jobs
from ssp.riser.systems import load

pytest.importorskip("matplotlib")
pytestmark = [pytest.mark.slow, pytest.mark.integration]

#: the runs write_figures reads
KEYS = {"none/paper", "afftc/paper", "afftc_no_inverse/paper", "afftc/nocur"} | {
    f"held_q{q:g}/paper" for q in paper.HELD_Q}


@pytest.fixture(autouse=True)
def _underflow_is_zero(_loud_numerics):
    """matplotlib's 3-D projection (Fig. 2's surfaces) underflows on small values: that
    rounds to zero and is no error; every other floating-point error still raises."""
    with np.errstate(under="ignore"):
        yield


@pytest.fixture(scope="module")
def runs():
    _, system = load(None, None, warn=print)
    systems = {v: controller_system(system, v) for v in paper.VARIANTS}
    values = parameter_values(Simulation(systems["afftc"], Settings()))
    jobs = [j for j in paper.jobs(values, {"afftc": None, "pd": None}) if j.key.text in KEYS]
    assert {j.key.text for j in jobs} == KEYS
    results = run_jobs(systems, jobs, workers=0)
    require_ok(results)
    return results, values


@pytest.fixture(scope="module")
def drawn(runs, tmp_path_factory):
    """write_figures once, into a folder of its own: (paths, file name -> the facts of
    each axes)."""
    facts = {}
    original = paper._save

    def record(fig, path):
        saved = original(fig, path)   # drawn by the save: the facts are what the file shows
        facts[path.name] = [{
            "title": ax.get_title(), "xlabel": ax.get_xlabel(), "ylabel": ax.get_ylabel(),
            "xlim": ax.get_xlim(), "legend": ax.get_legend() is not None,
            "yticks": [t.get_text() for t in ax.get_yticklabels(which="both")
                       if t.get_visible() and t.get_text()]} for ax in fig.axes]
        return saved

    with pytest.MonkeyPatch.context() as patch, np.errstate(under="ignore"):
        patch.setattr(paper, "_save", record)
        return paper.write_figures(*runs, tmp_path_factory.mktemp("figures")), facts


def test_writes_the_four_figures_the_same_bytes_each_time(runs, drawn, tmp_path):
    paths, _ = drawn
    assert {k: p.name for k, p in paths.items()} == paper.FIGURES
    first = {k: p.read_bytes() for k, p in paths.items()}
    assert all(b.startswith(b"\x89PNG") and len(b) > 10_000 for b in first.values())
    again = paper.write_figures(*runs, tmp_path / "again")
    assert {k: p.read_bytes() for k, p in again.items()} == first


def test_every_axes_of_the_paper_figures_is_labelled(drawn):
    _, facts = drawn
    for name in (paper.FIGURES["fig3"], paper.FIGURES["decay"], paper.FIGURES["estimates"]):
        for ax in facts[name]:
            assert ax["ylabel"], (name, ax["title"])
            assert ax["yticks"], (name, ax["title"])
        # every column's x axis is labelled under its lowest axes (Fig. 3: the last row)
        lowest = facts[name][-2:] if name == paper.FIGURES["fig3"] else facts[name]
        assert all(ax["xlabel"] for ax in lowest), name
    for name in (paper.FIGURES["decay"], paper.FIGURES["estimates"]):
        assert all(ax["title"] and ax["legend"] for ax in facts[name]), name


def test_log_axis_ticks_are_plain_numbers(drawn):
    _, facts = drawn
    log_axes = facts[paper.FIGURES["decay"]][1]
    assert log_axes["yticks"] and all(
        text.replace(".", "", 1).isdigit() for text in log_axes["yticks"]), log_axes["yticks"]


def test_the_estimates_start_at_the_start_of_the_run(drawn):
    _, facts = drawn
    theta = facts[paper.FIGURES["estimates"]][1]
    assert theta["title"].startswith("θ̂")
    assert theta["xlim"][0] == 0.0


def test_the_zoom_of_fig3_says_which_seconds_it_shows(drawn):
    _, facts = drawn
    top_right = facts[paper.FIGURES["fig3"]][1]
    start, end = paper.ZOOM
    assert top_right["title"].startswith(f"t = {start:g} to {end:g} s")
    assert start - 1.0 < top_right["xlim"][0] <= start and end <= top_right["xlim"][1] < end + 1
