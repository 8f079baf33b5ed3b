"""The mutation runs refuse to start when their own folder would run the tests otherwise
than a normal run (tests/mutation/selfcheck.py, and the same check in c_kernels.py).

The pytest runs are stood in by tables of outcomes here: what is checked is the rule,
one line naming the first difference."""
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "mutation"))
import c_kernels  # noqa: E402
import selfcheck  # noqa: E402

NORMAL = {"tests.test_a::test_one": ("passed", ""),
          "tests.test_a::test_two": ("skipped", "no libcosimpy")}


@pytest.fixture
def runs(monkeypatch):
    """selfcheck.check with the two pytest runs given: {folder name: outcomes}."""
    given = {}
    monkeypatch.setattr(selfcheck, "unbuilt_fmus", lambda: [])
    monkeypatch.setattr(selfcheck, "lay_out", lambda config: None)
    monkeypatch.setattr(selfcheck, "outcomes", lambda folder, args: given[folder.name])

    def check(normal, mine):
        given[selfcheck.ROOT.name], given[selfcheck.RUN.name] = normal, mine
        return selfcheck.check(["tests/test_a.py"])
    return check


def test_the_same_outcomes_let_the_run_start(runs):
    assert runs(NORMAL, dict(NORMAL)) == ""


def test_a_test_that_skips_only_in_the_run_folder_is_refused(runs):
    mine = {**NORMAL, "tests.test_a::test_one": ("skipped", "not a git checkout")}
    assert runs(NORMAL, mine) == (
        "1 of 2 tests run otherwise in mutants/ than in a normal run, e.g. "
        "tests.test_a::test_one: skipped (not a git checkout) there, passed here")


def test_a_test_missing_in_the_run_folder_is_refused(runs):
    mine = {"tests.test_a::test_one": ("passed", "")}
    assert "e.g. tests.test_a::test_two: not run there, skipped (no libcosimpy) here" in \
        runs(NORMAL, mine)


def test_a_failing_normal_run_is_refused(runs):
    normal = {**NORMAL, "tests.test_a::test_one": ("failed", "")}
    assert runs(normal, normal) == ("1 tests fail in a normal run, e.g. "
                                    "tests.test_a::test_one: fix them first")


def test_unbuilt_fmus_are_refused(monkeypatch):
    monkeypatch.setattr(selfcheck, "unbuilt_fmus", lambda: ["afftc.fmu"])
    assert selfcheck.check() == ("the FMUs are not built or are stale (afftc.fmu): run "
                                 "riser-cosim build")


def test_the_c_run_refuses_a_kernel_whose_tests_count_otherwise(monkeypatch, tmp_path):
    monkeypatch.setattr(c_kernels, "WORK", tmp_path)
    monkeypatch.setattr(c_kernels, "normal_counts", lambda core: (30, 1, 0))

    def run_tests(core, library, counts=None, timeout=0.0):
        counts.write_text("30 0 0")          # one test more skipped in a normal run
        return "survived"
    monkeypatch.setattr(c_kernels, "run_tests", run_tests)
    text = c_kernels.mutable_text(c_kernels.kernel_of("actuator").read_text())
    with pytest.raises(c_kernels.RefusalError) as refused:
        c_kernels.self_check("actuator", text)
    assert str(refused.value) == (
        "actuator: the unmutated kernel gives a pass with (passed, skipped, failed) = "
        "(30, 0, 0) in the mutation run, (30, 1, 0) in a normal run: the run would not "
        "measure the tests")


def test_the_c_run_sees_through_comments_and_braces():
    """universalmutator skips lines with /* and everything after "{-": the text it
    mutates has neither, line for line the same code."""
    source = "int a; /* x\n y */ int b;\nconst double c[2] = {-1.0, 2.0}; // z\n"
    text = c_kernels.mutable_text(source)
    assert text.splitlines()[1].strip() == "int b;"
    assert "/*" not in text and "//" not in text and "{-" not in text
    assert len(text.splitlines()) == len(source.splitlines())
