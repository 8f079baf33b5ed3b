"""Fuzzing the command line with mutated riser files: 2,000 cases from a fixed seed.

Each case copies the riser system (the built FMUs, SystemStructure.ssd, the .ssv files)
and a short scenario, mutates one of SystemStructure.ssd, paper.ssv and the scenario at
random (tests/fuzzing.py), and runs it in this process through ``ssp.cli.main`` for
three steps. Every case must end with exit status 0, 1 or 2; a failing case with one
``riser-cosim: error:`` line; never a traceback or an "unexpected" error; every file of
the case as it was; and nothing left behind: no temporary folder (a private tempdir), no
partial or temporary file. (The property tests, tests/test_properties_*.py, mutate the
same files structurally with Hypothesis; this one stays, with its seed, as it was.)
"""
import contextlib
import io
import os
import random
import shutil
import tempfile

import pytest

from fuzzing import SCENARIO, hashes, mutate
from ssp.cli import main
from ssp.riser import builds

CASES = 2000
SEED = 20240613
TARGETS = ("SystemStructure.ssd", "paper.ssv", "scenario.json")


@pytest.mark.slow
@pytest.mark.integration
def test_mutated_riser_files(built_fmus, tmp_path, monkeypatch):
    private = tmp_path / "private_tmp"
    private.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(private))
    original = builds.write_folder(tmp_path / "original", built_fmus.values()).parent
    (original / "scenario.json").write_text(SCENARIO)
    rng = random.Random(SEED)
    seen = {0: 0, 1: 0, 2: 0}
    case_dir = tmp_path / "case"
    for case in range(CASES):
        shutil.rmtree(case_dir, ignore_errors=True)
        shutil.copytree(original, case_dir, copy_function=_link_or_copy)
        target = case_dir / rng.choice(TARGETS)
        data = target.read_bytes()
        target.unlink()  # a new file: the hard-linked original stays as it is
        target.write_bytes(mutate(data, rng))
        before = hashes(case_dir)
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            status = main(["run", str(case_dir / "SystemStructure.ssd"), "--no-build",
                           "--stop", "0.18", "--scenario", str(case_dir / "scenario.json"),
                           "--out", str(case_dir / "r.csv")])
        where = f"case {case} ({target.name}): status {status}: {err.getvalue()!r}"
        assert status in (0, 1, 2), where
        assert "Traceback" not in err.getvalue() and "unexpected" not in err.getvalue(), where
        errors = [ln for ln in err.getvalue().splitlines() if ln.startswith("riser-cosim: error:")]
        assert len(errors) == (0 if status == 0 else 1), where
        assert all(ln.startswith("riser-cosim: ") for ln in err.getvalue().splitlines()), where
        assert list(private.iterdir()) == [], where
        after = hashes(case_dir)
        assert {name: after.get(name) for name in before} == before, where  # inputs as they were
        left = [p.name for p in case_dir.iterdir()
                if p.name.endswith((".partial", ".tmp")) or p.name.startswith(".r.csv")]
        assert left == [], where
        if status != 1:  # a run that failed mid-way keeps its rows; others all or none
            assert (case_dir / "r.csv").exists() == (status == 0), where
        seen[status] += 1
    # the mutations reach every outcome: runs that pass, runs that fail, bad input
    assert seen[0] > 50 and seen[2] > 1000, seen


def _link_or_copy(source, target):
    """Hard links for the FMUs (2,000 copies of megabytes), copies where that fails."""
    try:
        os.link(source, target)
    except OSError:
        shutil.copy2(source, target)
