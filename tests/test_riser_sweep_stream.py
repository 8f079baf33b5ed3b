"""Sweeps that stream and travel: sweep.csv grows a whole row per finished case, the
batch holds a bounded window of tasks, fail-fast lets the first error through, and a
system's FMUs are packed by content and unpacked once (or give an error row)."""
import csv
import functools
import tempfile
from pathlib import Path

import pytest

from ssp.cosim import Settings
from ssp.description.ssd import load_system
from ssp.errors import UserError
from ssp.riser import batch, sweep
from ssp.riser.metrics import METRIC_COLUMNS
from ssp.riser.sweep import grid_cases, parse_grid


def _inverse(task, workdir):
    if task == 0:
        raise ZeroDivisionError("no inverse of 0")
    return 1.0 / task


def test_imap_takes_a_generator_and_streams_in_order_here():
    seen = []

    def tasks():
        for task in (1, 2, 4):
            seen.append(task)
            yield task
    with batch.Batch(workers=0) as here:
        stream = here.imap(_inverse, tasks())
        first = next(stream)
        assert first.value == 1.0 and seen == [1]   # one task at a time, as they are asked
        assert [d.value for d in stream] == [0.5, 0.25]


def test_fail_fast_lets_the_first_error_through_and_removes_the_work_folder(private_tmp):
    ran = []

    def task(value, workdir):
        ran.append(value)
        return _inverse(value, workdir)
    with pytest.raises(ZeroDivisionError, match="no inverse of 0"):
        with batch.Batch(workers=0) as here:
            list(here.imap(task, [2, 0, 4], fail_fast=True))
    assert ran == [2, 0]               # the task after the failing one never ran
    assert list(private_tmp.iterdir()) == []


@pytest.fixture(scope="module")
def system(riser_folder):
    return load_system(riser_folder("riser_stream"))


def test_a_package_holds_each_fmu_once_and_unpacks_once(system, tmp_path, monkeypatch):
    pack = sweep.package(system)
    assert len(pack.files) == len({c.source for c in system.components})
    assert sweep.package(system).digest == pack.digest       # by content
    first = sweep.unpack(system, pack, tmp_path)
    folder = tmp_path / "riser_systems" / pack.digest
    stamp = {p: p.stat().st_mtime_ns for p in folder.rglob("*.fmu")}
    writes = []
    monkeypatch.setattr(Path, "write_bytes", lambda self, data: writes.append(self))
    second = sweep.unpack(system, pack, tmp_path)
    monkeypatch.undo()
    assert writes == []
    assert first == second
    assert {p: p.stat().st_mtime_ns for p in folder.rglob("*.fmu")} == stamp  # not rewritten
    for comp, original in zip(first.components, system.components):
        assert comp.source.read_bytes() == original.source.read_bytes()
        assert folder in comp.source.parents


@pytest.mark.integration
def test_a_system_that_cannot_be_unpacked_is_an_error_row(system, tmp_path, monkeypatch):
    pack = sweep.package(system)
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    cases = grid_cases([parse_grid("actuator.effectiveness_d=0.5,1")])
    with batch.Batch(workers=0) as here:
        monkeypatch.setattr(tempfile, "tempdir", str(blocker))  # the cache under a file
        func = functools.partial(sweep.run_case, system, Settings(stop=0.6))
        rows = [sweep.case_row(d) for d in here.map(func, cases, shared=(pack,))]
    assert [r["case"] for r in rows] == [1, 2]
    for row in rows:
        assert row["status"] == "error"
        assert row["error"].startswith(f"cannot unpack the system into {blocker}/riser_systems")


def _row(number, status="ok"):
    metrics = {m: float(number) for m in METRIC_COLUMNS} if status == "ok" else {}
    return {"case": number, "status": status, "error": "" if status == "ok" else "bad, |x|",
            **metrics, "seconds": 0.5, "worker": ""}


def test_the_results_file_grows_a_whole_row_per_case_and_ends_in_case_order(tmp_path):
    grids = [parse_grid("actuator.effectiveness_d=0.25,0.5,1")]
    cases = grid_cases(grids)
    results = sweep.ResultsFile(tmp_path / "sweep.csv", grids)
    assert (tmp_path / "sweep.csv").read_text().count("\n") == 1          # the header
    for number, status in ((3, "ok"), (1, "error")):
        results.add(cases[number - 1], _row(number, status))
        text = (tmp_path / "sweep.csv").read_text()
        assert text.endswith("\n") and text.count("\n") == 1 + results.count  # as they end
    assert [r["case"] for r in csv.DictReader(open(tmp_path / "sweep.csv"))] == ["3", "1"]
    results.add(cases[1], _row(2))
    paths = sweep.finish_results(results, cases, grids, plots=False, command="x")
    table = list(csv.DictReader(open(paths["csv"], newline="")))
    assert [r["case"] for r in table] == ["1", "2", "3"]
    assert table[0]["error"] == "bad, |x|" and table[2]["actuator.effectiveness_d"] == "1"
    # the same file as the rows written at once
    whole = sweep.write_results([_row(1, "error"), _row(2), _row(3)], cases, grids,
                                tmp_path / "whole", plots=False, command="x")
    assert paths["csv"].read_bytes() == whole["csv"].read_bytes()
    assert paths["markdown"].read_bytes() == whole["markdown"].read_bytes()
    assert (results.count, results.failed) == (3, 1)


def test_a_results_file_without_rows_is_discarded(tmp_path):
    results = sweep.ResultsFile(tmp_path / "sweep.csv", [])
    results.discard()
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "sweep.csv").mkdir()
    with pytest.raises(UserError, match="cannot write .*sweep.csv: Is a directory"):
        sweep.ResultsFile(tmp_path / "sweep.csv", [])


# -- compare: its variants on the batch runner, fail-fast --------------------------------

@pytest.mark.integration
def test_compare_stops_at_the_first_failing_variant_and_keeps_its_rows(capsys, tmp_path,
                                                                      test_fmus, private_tmp):
    from ssp.cli import main
    from systems import write_loop_ssd

    loop = write_loop_ssd(tmp_path / "sys", test_fmus)
    out = tmp_path / "cmp"
    code = main(["compare", str(loop), "--out", str(out), "--no-plots",
                 "--swap", f"integrator={test_fmus['flaky']}@mode=2",
                 "--swap", f"gain={test_fmus['gain']}@k=-2"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1, err                       # the SimulationError's exit status
    assert "non-finite output 'y' = nan" in err[-1] and "written to" in err[-1], err
    assert not any("running gain" in line for line in err), err   # never started
    kept = list(out.glob("flaky*.csv"))
    assert len(kept) == 1 and len(kept[0].read_text().splitlines()) == 12  # t = 0 .. 1 s
    assert not list(out.glob("gain*.csv"))
    assert list(private_tmp.iterdir()) == []    # the batch's work folder went
