"""riser-cosim tune: differential evolution over whole co-simulations.

A cheap problem with a known optimum first (one PD gain against the settling time of one
direction, 30 s runs, the optimum found by a brute-force sweep here), then the riser: the
committed tuning of the AFFTC settles every direction, and a short fresh tuning does too.
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from ssp.cli import main
from ssp.errors import UserError
from ssp.riser import tune as tuning
from ssp.riser.runs import Job, RunKey, controller_system, run_jobs
from ssp.riser.systems import load

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_objective_terms_and_their_errors():
    assert tuning.parse_objective([]) == tuning.DEFAULT_OBJECTIVE
    assert tuning.parse_objective(["settling_d=2"]) == (("settling_d", 2.0),)
    for bad in ("speed", "settling=0", "settling=x"):
        with pytest.raises(UserError, match="--objective"):
            tuning.parse_objective([bad])
    v = tuning.parse_tuned("k_d,k_e=1e6:1.6e7")
    assert v.names == ("k_d", "k_e") and v.log and v.value(6.0) == pytest.approx(1e6)
    assert not tuning.parse_tuned("c_pi=1e-4:5e-4").log
    for bad in ("k_d=1:1", "k_d", "k_d=a:2", "k_d,k_d=1:2"):
        with pytest.raises(UserError, match="--tune"):
            tuning.parse_tuned(bad)


def test_settling_term_is_below_one_only_when_every_direction_settles():
    m = {f"settling_{j}": 50.0 for j in "def"} | {f"max_tip_last20_{j}": 0.1 for j in "def"}
    assert tuning.term_value("settling", m, m, 200.0) == 0.25
    m["settling_e"] = math.inf
    m["max_tip_last20_e"] = 0.7
    assert tuning.term_value("settling", m, m, 200.0) == pytest.approx(1.0 + 0.7 / 0.5)


def test_cli_refuses_bad_input(capsys):
    assert main(["tune", "--workers", "0"]) == 2
    assert "--tune" in capsys.readouterr().err
    assert main(["tune", "--tune", "no_such_gain=1:2", "--workers", "0", "--no-build"]) == 2
    assert "no_such_gain" in capsys.readouterr().err


@pytest.mark.integration
def test_pd_gain_against_settling_finds_the_brute_force_optimum(tmp_path):
    low, high, stop = 4e6, 3.2e7, 30.0
    out = tmp_path / "tune.json"
    assert main(["tune", "--controller", "pd", "--tune", f"Kd_d={low}:{high}",
                 "--objective", "settling_d", "--stop", str(stop), "--maxiter", "4",
                 "--popsize", "5", "--workers", "0", "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    best = result["parameters"]["Kd_d"]
    # brute force over the same box
    _, system = load(None, None, warn=print)
    systems = {"pd": controller_system(system, "pd")}
    grid = np.geomspace(low, high, 21)
    jobs = [Job(RunKey("eval", str(i)), "pd", (("controller", "Kd_d", repr(float(k))),),
                stop=stop) for i, k in enumerate(grid)]
    res = run_jobs(systems, jobs, workers=0)
    settling = np.array([res[j.key]["metrics"]["settling_d"] for j in jobs])
    assert np.all(np.isfinite(settling[len(grid) // 2:]))
    k_best = grid[int(np.argmin(settling))]
    # the tuned settling is at least as good as the grid's best (within one step)
    assert result["metrics"]["settling_d"] <= settling.min() + 0.06 + 1e-9
    # and it lies where the grid is near its best
    near = grid[settling <= settling.min() + 0.5]
    assert near.min() / 1.2 <= best <= near.max() * 1.2, (best, k_best)
    # a worse gain is worse: the optimum is not flat
    assert settling.max() > settling.min() + 2.0
    assert result["evaluations"] >= 12


def test_committed_afftc_tuning_settles_every_direction():
    path = DOCS / "tune_afftc.json"
    result = json.loads(path.read_text())
    assert result["settles_all"]
    for j in "def":
        assert math.isfinite(result["metrics"][f"settling_{j}"])
        assert result["metrics"][f"max_tip_last20_{j}"] < result["band"]
    assert result["objective"] < result["reference_objective"]
    # the reference is the paper's AFFTC: it does not settle transversely
    assert math.isinf(result["reference_metrics"]["settling_d"])


@pytest.mark.slow
@pytest.mark.integration
def test_short_tuning_of_the_afftc_settles_the_paper_scenario(tmp_path):
    out = tmp_path / "afftc.json"
    assert main(["tune", "--tune", "k_d,k_e=1e6:1.6e7", "--maxiter", "1", "--popsize",
                 "3", "--workers", "0", "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["settles_all"]
    assert result["parameters"]["k_d"] == result["parameters"]["k_e"] < 1.6e7
