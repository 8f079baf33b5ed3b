"""The batch runner (ssp.riser.batch) under sweeps, the paper and the tuner: errors as rows
here and on Dask, results in task order, no work folder left behind (after a batch with a
failing task, and after an interruption), and the run keys of the paper."""
import pytest

from ssp.cosim import Settings
from ssp.description.ssd import load_system
from ssp.errors import UserError
from ssp.riser import batch, paper
from ssp.riser.runs import STUDIES, Results, RunKey
from ssp.riser.sweep import grid_cases, parse_grid, run_sweep


def _inverse(task, workdir):
    """A task that fails two ways: 0 (a plain exception), a negative (bad input)."""
    if task < 0:
        raise UserError(f"task {task}: negative")
    return 1.0 / task


TASKS = [2, 0, -1, 4]
ROWS = [(2, 0.5, None), (0, None, "ZeroDivisionError: float division by zero"),
        (-1, None, "task -1: negative"), (4, 0.25, None)]


def _rows(done):
    return [(d.task, d.value, d.error) for d in done]


def test_errors_are_rows_here_in_task_order():
    ended = []
    done = batch.run(_inverse, TASKS, workers=0, on_done=ended.append)
    assert _rows(done) == ROWS
    assert [d.task for d in ended] == TASKS
    assert [d.ok for d in done] == [True, False, False, True]
    assert all(d.seconds >= 0 for d in done)


@pytest.mark.integration
@pytest.mark.processes
def test_errors_are_rows_on_dask_in_task_order():
    pytest.importorskip("dask.distributed")
    ended = []
    done = batch.run(_inverse, TASKS, workers=2, on_done=ended.append)
    assert _rows(done) == ROWS
    assert sorted(d.task for d in ended) == sorted(TASKS)


def test_a_task_gets_the_work_folder_that_is_removed_after(private_tmp):
    seen = []

    def look(task, workdir):
        seen.append((workdir, sorted(p.name for p in private_tmp.iterdir())))
        return task

    with batch.Batch(workers=0) as here:
        assert here.map(look, [1, 2])[1].value == 2
    folders = {workdir for workdir, _ in seen}
    assert len(folders) == 1 and folders.pop().startswith(str(private_tmp / "riser_batch_"))
    assert list(private_tmp.iterdir()) == []


# -- whole sweeps: no unzipped FMU left behind ----------------------------------------------

@pytest.fixture(scope="module")
def system(riser_folder):
    return load_system(riser_folder("riser_batch"))


def _left(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("riser_"))


# effectiveness 0 is refused at initialisation: an error row among rows that ran
FAILING = "actuator.effectiveness_d=0.5,0,1"


@pytest.mark.integration
@pytest.mark.parametrize("workers", [0, pytest.param(2, marks=pytest.mark.processes)])
def test_a_sweep_with_a_failing_case_leaves_no_work_folder(system, private_tmp, workers,
                                                           monkeypatch):
    if workers:
        pytest.importorskip("dask.distributed")
        monkeypatch.setenv("TMPDIR", str(private_tmp))  # the workers' temporary folder too
    rows = run_sweep(system, Settings(stop=0.6), grid_cases([parse_grid(FAILING)]),
                     workers=workers)
    assert [r["status"] for r in rows] == ["ok", "error", "ok"]
    assert "effectiveness_d" in rows[1]["error"] and rows[1]["error"].count("\n") == 0
    assert _left(private_tmp) == []


class Stop(KeyboardInterrupt):
    pass


@pytest.mark.integration
@pytest.mark.parametrize("workers", [0, pytest.param(2, marks=pytest.mark.processes)])
def test_an_interrupted_sweep_leaves_no_work_folder(system, private_tmp, workers,
                                                    monkeypatch):
    """Ctrl-C after the first case: on Dask the other cases are still running (their
    FMUs unzipped in the work folder) when the cluster goes."""
    if workers:
        pytest.importorskip("dask.distributed")
        monkeypatch.setenv("TMPDIR", str(private_tmp))  # the workers' temporary folder too
    cases = grid_cases([parse_grid("actuator.effectiveness_d=0.25,0.5,0.75,1")])
    during = []

    def interrupt(row):
        during.append(_left(private_tmp))
        raise Stop

    with pytest.raises(Stop):
        run_sweep(system, Settings(stop=9.0), cases, workers=workers, on_done=interrupt)
    assert len(during) == 1 and during[0][0].startswith("riser_batch_")
    assert _left(private_tmp) == []


# -- the run keys of the paper --------------------------------------------------------------

class _Any(dict):
    def __missing__(self, name):
        return 1.0


def _paper_jobs():
    values = {"actuator": _Any(), "controller": _Any(), "plant": _Any()}
    tuned = {"afftc": {"parameters": {"k_d": 2e6, "k_e": 2e6}}, "pd": None}
    return paper.jobs(values, tuned)


def test_every_run_key_of_the_paper_reads_back_from_its_text():
    keys = [job.key for job in _paper_jobs()]
    assert len({k.text for k in keys}) == len(keys)
    for key in keys:
        assert RunKey.parse(key.text) == key, key.text
    assert {k.name for k in keys} >= {*paper.VARIANTS, *set(STUDIES) - {"eval"},
                                      "theta_true", "in_process"}


@pytest.mark.parametrize("key, text", [
    (RunKey("afftc", phi="paper"), "afftc/paper"),
    (RunKey("afftc_no_inverse", phi="nocur"), "afftc_no_inverse/nocur"),
    (RunKey("afftc_P", "1e-4", "nocur"), "afftc_P1e-4/nocur"),
    (RunKey("held_q", "0.5", "paper"), "held_q0.5/paper"),
    (RunKey("sens", "step 0.1", "paper"), "sens:step 0.1/paper"),
    (RunKey("k_scan", "1.2e7"), "k_scan1.2e7"),
    (RunKey("faults", "paper, no current:afftc (tuned)"), "faults:paper, no current:afftc (tuned)"),
    (RunKey("eval", "3"), "eval 3"),
    (RunKey("in_process", phi="paper"), "in_process/paper"),
])
def test_run_key_texts(key, text):
    assert key.text == text
    assert RunKey.parse(text) == key


def test_run_keys_refuse_what_their_text_could_not_say():
    for bad in (lambda: RunKey("held_q", phi="paper"), lambda: RunKey("afftc", "1"),
                lambda: RunKey("afftc", phi="calm")):
        with pytest.raises(ValueError, match="run key"):
            bad()


def test_results_are_found_by_key_and_by_text():
    results = Results({RunKey("held_q", "2", "paper"): "q", RunKey("afftc", phi="nocur"): "a"})
    assert results[RunKey("held_q", "2", "paper")] == results["held_q2/paper"] == "q"
    assert results["afftc/nocur"] == "a"
    with pytest.raises(KeyError):
        results["afftc/paper"]
    with pytest.raises(KeyError):
        results[RunKey("pd", phi="nocur")]
