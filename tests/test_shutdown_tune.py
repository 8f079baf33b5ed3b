"""Objective terms that cannot be computed for a controller: a term over the reference
run whose denominator is zero is one error line naming the term and the controller,
before any run (a controller that commands nothing) or right after the reference run."""
import math

import pytest

from ssp.cli import main
from ssp.errors import UserError
from ssp.riser import tune as tuning

EFFORT_TERMS = ["command_chattering_d", "rms_force", "chattering", "peak_force",
                "peak_force_e", "rms_force_f", "chattering_d"]


def no_runs(*args, **kwargs):
    raise AssertionError("a run was started")


@pytest.mark.parametrize("term", EFFORT_TERMS)
def test_an_effort_term_for_a_controller_that_commands_nothing_is_refused(
        capsys, monkeypatch, term):
    monkeypatch.setattr(tuning, "run_jobs", no_runs)
    monkeypatch.setattr("ssp.riser.runs.run_jobs", no_runs)
    assert main(["tune", "--controller", "none", "--tune", "Kd_d=1e6:1e7", "--objective",
                 term, "--workers", "0", "--no-build"]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert f"objective term '{term}'" in lines[0] and "controller 'none'" in lines[0]


def test_the_default_objective_names_its_first_effort_term(capsys, monkeypatch):
    monkeypatch.setattr(tuning, "run_jobs", no_runs)
    assert main(["tune", "--controller", "none", "--tune", "Kd_d=1e6:1e7",
                 "--workers", "0", "--no-build"]) == 2
    assert "objective term 'rms_force'" in capsys.readouterr().err


def test_terms_that_need_no_effort_are_kept():
    for variant in ("none", "pd", "afftc", "my_own"):
        tuning.check_terms((("settling", 1.0), ("max_tip_last20_d", 1.0),
                            ("settling_e", 2.0), ("final_energy", 1.0)), variant)
    for variant in ("pd", "afftc", "my_own"):  # a controller that commands something
        tuning.check_terms(tuning.DEFAULT_OBJECTIVE, variant)
    assert tuning.commands_nothing("none") and not tuning.commands_nothing("pd")
    assert not tuning.commands_nothing("my_own")


class FakeTuner(tuning.Tuner):
    """A Tuner whose reference run gives ``reference``; no tuning run may start."""

    def __init__(self, terms, reference):
        super().__init__({}, "my_own", [tuning.parse_tuned("k=1:2")], terms, (), 0.1,
                         10.0, None, 10.0)
        self._reference = reference

    def run(self, param_sets):
        assert param_sets == [{}], "a tuning run was started"
        return [self._reference]

    def evaluate(self, xs):
        raise AssertionError("a tuning run was started")


@pytest.mark.parametrize("term, zero, shown", [
    ("command_chattering_d", {"command_chattering_d": 0.0}, "is 0"),
    ("command_chattering_e", {"command_chattering_e": math.nan}, "is nan"),
    ("rms_force", {f"rms_force_{j}": 0.0 for j in "def"}, "is 0"),
    ("final_energy", {"final_energy": 0.0}, "is 0")])
def test_a_zero_reference_is_refused_before_the_tuning_runs(term, zero, shown):
    reference = {name: 1.0 for name in tuning.METRIC_COLUMNS} | zero
    tuner = FakeTuner(((term, 1.0),), reference)
    with pytest.raises(UserError) as info:
        tuning.tune(tuner, maxiter=1, popsize=2, seed=0)
    message = str(info.value)
    assert f"objective term '{term}'" in message and "controller 'my_own'" in message
    assert message.endswith(shown)
