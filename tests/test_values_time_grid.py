"""Time grids a double can represent: a run whose communication steps are not kept in
double precision at its start or stop (t + h == t, or a step rounded by more than
STEP_TOLERANCE) is refused with a SettingsError naming start and step; a grid whose
points are all exact doubles, however large, runs."""
import numpy as np
import pytest

from ssp.cli import main
from ssp.cosim.settings import Settings, experiment_times
from ssp.cosim.timeline import STEP_TOLERANCE, communication_points, rounded_steps
from ssp.description.model import DefaultExperiment, System
from ssp.errors import SettingsError
from cosim_flags import both_phrasings, python_phrasing
from systems import write_loop_ssd


def system(start=0.0, stop=2.0, step=0.1):
    return System("s", (), (), DefaultExperiment(start, stop, step), origin="s.ssd")


def _refusal(settings):
    with pytest.raises(SettingsError) as info:
        experiment_times(system(), settings)
    python, cli = both_phrasings(info.value)
    assert python == python_phrasing(cli) and info.value.field == "step"
    return cli


@pytest.mark.parametrize("start, stop, step, shortest, longest, spacing", [
    (1e17, 1e17 + 17, 1.0, 0.0, 16.0, 16.0),      # 15 of 17 rows would repeat a time
    (1e15, 1e15 + 1, 0.1, 0.0, 0.125, 0.125),     # steps of 0.125 and 0
    (-1e15 - 1, -1e15, 0.1, 0.0, 0.125, 0.125),   # a negative start alike
    (1e16, 1e16 + 2, 0.5, 0.0, 2.0, 2.0),
])
def test_a_grid_whose_steps_doubles_cannot_keep_is_refused(start, stop, step, shortest,
                                                           longest, spacing):
    text = _refusal(Settings(start=start, stop=stop, step=step))
    assert text.startswith(f"--step {step!r} s cannot be kept in double precision at t = ")
    assert (f"where doubles are {spacing!r} s apart: the steps between communication "
            f"points would be {shortest!r} to {longest!r} s; give a longer --step or a "
            f"--start nearer 0") in text


def test_the_refused_steps_are_the_ones_the_fmus_would_get():
    """What the refusal says is what the run would do: repeated time stamps, zero
    steps."""
    t0, h, n = 1e17, 1.0, 17
    steps = np.diff(communication_points(t0, h, n))
    assert (steps == 0).sum() == 16 and set(steps.tolist()) == {0.0, 16.0}
    _, spacing, shortest, longest = rounded_steps(t0, h, n)
    assert (spacing, shortest, longest) == (16.0, 0.0, 16.0)


@pytest.mark.parametrize("start, stop, step", [
    (0.0, 600.0, 0.001),          # the riser's runs
    (0.0, 1e7, 1.0),              # the longest run of whole seconds
    (1e15, 1e15 + 10, 1.0),       # every point an exact double
    (1e16, 1e16 + 8, 2.0),
    (2.0**60, 2.0**60 + 2**10, 256.0),
    (1e6, 1e6 + 1, 0.001),        # rounded by far less than STEP_TOLERANCE
])
def test_a_grid_doubles_can_keep_runs(start, stop, step):
    t0, end, h, n = experiment_times(system(), Settings(start=start, stop=stop, step=step))
    steps = np.diff(communication_points(t0, h, n))
    assert np.all(np.abs(steps - h) <= STEP_TOLERANCE * h)


def test_the_command_line_refuses_it_in_one_line(tmp_path, test_fmus, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    loop = write_loop_ssd(tmp_path / "sys", test_fmus)
    out = tmp_path / "out.csv"
    status = main(["run", str(loop), "--out", str(out), "--start", "1e17", "--stop",
                   "100000000000000017", "--step", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1, err
    assert err[0].startswith("riser-cosim: error: --step 1.0 s cannot be kept in double "
                             "precision at t = 1.0000000000000002e+17 s"), err[0]
    assert not out.exists()
