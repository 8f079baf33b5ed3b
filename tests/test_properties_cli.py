"""Property tests of the command line's arguments: argument lists drawn by Hypothesis
from each command's options (run, validate, compare, sweep here, plot, new-controller,
host-env and the global ones), each value a plausible one, an odd one (NaN, huge,
negative, empty, unicode, the wrong kind of file, an input as the output) or no value.

Whatever the arguments: exit 0, or one ``riser-cosim: error:`` line and exit 2 (1 for
a run that an FMU failed mid-way); never a traceback, a hang or an "unexpected" error.
No file the command reads changes, a file that existed changes only if it is the
output named with --out, and new files appear only where the command writes (--out,
results/, the new controller's folder), none of them half-written; bad input leaves
nothing at all. Runs are kept short: every run gets --no-build and a --stop of at
most 0.3 s (or an odd one); compare and sweep get --no-plots, sweep --workers 0.
"""
import contextvars
import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from fuzzing import (ODD_NUMBERS, ODD_TEXT, SCENARIO, TIERS, hashes, run_cli)
from ssp.riser import builds

pytestmark = pytest.mark.integration

# odd text that stays inside the test's folder when taken as a path
_LOCAL_ODD = [t for t in ODD_TEXT if not t.startswith(("/", "\\"))]
odd = st.sampled_from(_LOCAL_ODD) | st.text(max_size=10).filter(
    lambda t: not t.startswith(("/", "\\")) and "\x00" not in t)


# the share of odd values in the argument list being drawn (set by argvs): none in
# some lists, so that whole runs are reached, a few or many in others
_ODD_SHARE = contextvars.ContextVar("odd_share", default=0.2)


@st.composite
def mostly(draw, good):
    """A value of ``good``, or an odd one (:data:`odd`) as often as the list's share."""
    odd_one = draw(st.integers(0, 99)) < 100 * _ODD_SHARE.get()
    return draw(odd if odd_one else good)


def pick(values):
    """One of ``values``, or now and then an odd one (:func:`mostly`)."""
    return mostly(st.sampled_from(values))


number = mostly(st.sampled_from(["0.06", "0.12", "0.5", "1", "3", "100", "1e5"])
                | st.sampled_from(ODD_NUMBERS) | st.floats().map(repr))
short_stop = pick(["0.06", "0.12", "0.18", "0.3", "0", "-0.06", "nan", "inf", "1e-320",
                   "0.0600000001"])
# (component, parameter) pairs of the riser system, and odd ones
PARAMETERS = [("plant", "EI"), ("plant", "initial_tip_offset"), ("plant", "n_segments"),
              ("plant", "model_uncertainty"), ("actuator", "gap_right_d"),
              ("actuator", "effectiveness_e"), ("controller", "k_d"), ("controller", "P_e"),
              ("controller", "c_pi"), ("plant", "k_d"), ("Plant", "EI"), ("x", "y"),
              ("plant", ""), ("", "EI"), ("controller", "é")]


@pytest.fixture
def work(built_fmus, tmp_path, monkeypatch):
    """tmp_path/work: the riser system in case/, a short scenario, the result of a short
    run (case/result.csv); the working folder work/cwd (so that '../x' stays inside)."""
    private = tmp_path / "private_tmp"
    private.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(private))
    work = tmp_path / "work"
    case = work / "case"
    builds.write_folder(case, built_fmus.values())
    (case / "scenario.json").write_text(SCENARIO)
    (work / "cwd").mkdir()
    monkeypatch.chdir(work / "cwd")
    run_cli(["run", str(case / "SystemStructure.ssd"), "--no-build", "--stop", "0.18",
             "--out", str(case / "result.csv")]).check("the riser as written", allowed=(0,))
    return work


def _option(draw, flag, values):
    """``[flag, value]``, ``[flag]`` (a missing value) now and then, or nothing."""
    kind = draw(st.integers(0, 19))
    if kind < 12:
        return []
    if kind == 12:
        return [flag]
    return [flag, draw(values)]


def _param(case):
    return mostly(st.tuples(st.sampled_from(PARAMETERS), number)
                  .map(lambda t: f"{t[0][0]}.{t[0][1]}={t[1]}"))


def _swap(case):
    fmus = {p.stem: str(p) for p in sorted((case / "resources").glob("*.fmu"))}
    variants = [f"controller={fmus[name]}" for name in fmus
                if name not in ("riser_plant", "actuator")]
    wrong = [f"plant={fmus['afftc']}", f"actuator={fmus['pd']}", "controller=pd.fmu",
             f"controller={case / 'none.fmu'}", f"controller={case / 'paper.ssv'}",
             f"={fmus['pd']}", "controller="]
    return mostly(st.tuples(st.sampled_from(variants) | st.sampled_from(wrong),
                            st.sampled_from(["", "", "", "@k_d=1", "@x=1", "@", "@k_d=nan,P_e="]))
                  .map("".join))


def _system_args(draw, case):
    system = draw(pick([str(case / "SystemStructure.ssd"), str(case), str(case / "missing.ssd"),
                        str(case / "result.csv"), str(case / "scenario.json"),
                        str(case / "paper.ssv"), None]))
    argv = [] if system is None else [system]
    argv += _option(draw, "--ssv", pick([str(case / "paper.ssv"),
                                         str(case / "faults_midrun.ssv"),
                                         str(case / "missing.ssv"), str(case / "scenario.json"),
                                         str(case / "SystemStructure.ssd")]))
    for _ in range(draw(st.integers(0, 2))):
        argv += ["--param", draw(_param(case))]
    return argv


def _run_args(draw, case):
    argv = ["--no-build", "--stop", draw(short_stop)]
    argv += _option(draw, "--start", number)
    argv += _option(draw, "--step", number)
    argv += _option(draw, "--algorithm", pick(["gauss-seidel", "jacobi"]))
    argv += _option(draw, "--scenario", pick([str(case / "scenario.json"),
                                              str(case / "missing.json"),
                                              str(case / "paper.ssv"), str(case / "result.csv")]))
    argv += _option(draw, "--fmu-dir", pick([str(case / "resources"), str(case / "missing")]))
    argv += draw(st.sampled_from([[], [], ["--progress"], ["--no-progress"]]))
    if draw(st.integers(0, 19)) == 0:  # worker processes: seconds each
        argv += ["--isolate"] + _option(draw, "--timeout", number)
    else:
        argv += _option(draw, "--timeout", number)
    return argv


def _out(case, name):
    """--out values: new files and folders, and inputs of every command that reads the
    riser system."""
    return pick([str(case / name), name, f"new/{name}", str(case),
                 str(case / "SystemStructure.ssd"), str(case / "resources"), "../x", ""])


def _sweep_args(draw, case):
    argv = ["--workers", "0", "--no-plots"] + _option(draw, "--out", _out(case, "swp"))
    grid = mostly(st.tuples(st.sampled_from(PARAMETERS), st.lists(number, min_size=1,
                                                                   max_size=2))
                  .map(lambda t: f"{t[0][0]}.{t[0][1]}={','.join(t[1])}"))
    for _ in range(draw(st.sampled_from([1, 1, 1, 0, 2]))):
        argv += ["--grid", draw(grid)]
    argv += _option(draw, "--range", pick(["plant.EI=1e5:2e5", "plant.EI=2:1",
                                           "plant.n_segments=1:3", "plant.EI=nan:1"]))
    argv += _option(draw, "--samples", st.sampled_from(["1", "2", "0", "-1", "x"]))
    return argv + _option(draw, "--seed", st.sampled_from(["0", "7", "-1", "1e3"]))


@st.composite
def argvs(draw, case: Path):
    _ODD_SHARE.set(draw(st.sampled_from([0.0, 0.0, 0.05, 0.15, 0.5])))
    command = draw(st.sampled_from(["run", "run", "run", "validate", "compare", "sweep",
                                    "plot", "new-controller", "host-env", "global"]))
    if command == "global":
        return draw(st.lists(pick(["--version", "--help", "--traceback", "-h", "run", "--x",
                                   "-"]), max_size=3))
    if command == "host-env":  # its options only: a command after them replaces this process
        return ["host-env", *draw(st.lists(st.sampled_from(["--json", "--help", "-x",
                                                            "--x=1"]), max_size=2))]
    if command == "plot":
        results = pick([str(case / "result.csv"), str(case), str(case / "none"),
                        str(case / "SystemStructure.ssd")])
        argv = ["plot", *draw(st.lists(results, min_size=0, max_size=2))]
        argv += _option(draw, "--out", _out(case, "figures"))
        argv += _option(draw, "--vars", pick(["plant.tip_d", "plant.tip_d,actuator.force_d",
                                              ",", "time", "none.x"]))
        return argv + _option(draw, "--y-range", pick(["auto", "shared"]))
    if command == "new-controller":
        argv = ["new-controller", draw(pick(["ctl", "my_ctl", "1x", "class"]))]
        return argv + _option(draw, "--dir", pick(["ctl", str(case / "ctl"), str(case)]))
    argv = [command, *_system_args(draw, case)]
    for _ in range(draw(st.integers(0, 2 if command != "compare" else 3))):
        argv += ["--swap", draw(_swap(case))]
    if command == "validate":
        return argv + _option(draw, "--fmu-dir", pick([str(case / "resources")]))
    argv += _run_args(draw, case)
    if command == "run":
        argv += _option(draw, "--out", _out(case, "r.csv"))
        argv += _option(draw, "--record", pick(["plant.tip_*", "*", "x", ",",
                                                "plant.tip_d,time"]))
        return argv + _option(draw, "--interval", number)
    if command == "compare":
        return argv + ["--no-plots"] + _option(draw, "--out", _out(case, "cmp"))
    return argv + _sweep_args(draw, case)  # here (--workers 0) and small


def _named_out(argv, work: Path) -> list[Path]:
    """Where ``argv`` may write: its --out (or --dir), results/ and a new controller's
    folder, resolved from the working folder."""
    cwd = work / "cwd"
    places = [cwd / "results"]
    for flag in ("--out", "--dir"):
        if flag in argv[:-1]:
            places.append((cwd / argv[argv.index(flag) + 1]).resolve())
    if argv[:1] == ["new-controller"] and len(argv) > 1:
        places.append((cwd / argv[1]).resolve())
    if argv[:1] == ["plot"] and "--out" not in argv:  # beside the first result
        places += [(cwd / a).resolve().parent for a in argv[1:2]]
    return places


def _under(path: Path, places) -> bool:
    return any(path == p or p in path.parents for p in places)


def _inputs(argv, work: Path) -> set[str]:
    """The files of the folder that ``argv`` reads: the ones it names, and the riser
    system's (its .ssd, parameter sets and FMUs) when it names the system."""
    cwd, case = work / "cwd", work / "case"
    named = set()
    for arg in argv:
        for part in {arg, arg.partition("=")[2].partition("@")[0]}:
            if not part:
                continue
            try:
                path = (cwd / part).resolve()
                if path.is_file() and work in path.parents:
                    named.add(str(path.relative_to(work)))
            except OSError:  # a name too long for a path, say
                continue
    if argv[:1] != ["plot"] and argv[:1] != ["new-controller"]:
        named |= {str(p.relative_to(work)) for p in case.rglob("*")
                  if p.is_file() and p.suffix in (".ssd", ".ssv", ".fmu")}
    return named


REPOSITORY = Path(builds.__file__).resolve().parents[2]


def _repository_files() -> dict[str, str]:
    """The riser system of the repository (the default system) and its built FMUs."""
    files = hashes(REPOSITORY / "ssp" / "riser")
    return {**files, **{f"fmus/{p.name}": h for p, h in
                        ((p, hashes(p.parent)[p.name]) for p in
                         sorted((REPOSITORY / "fmus").glob("*.fmu")))}}


@TIERS
def test_generated_arguments(tier, work):
    case = work / "case"
    pristine_folder = work.parent / "pristine"
    shutil.copytree(work, pristine_folder)
    pristine = hashes(work)
    repository = _repository_files()

    @settings(tier, max_examples=2 * tier.max_examples)  # most are quick
    @given(argvs(case))
    def prop(argv):
        _restore(work, pristine_folder, pristine)
        before = hashes(work)
        outcome = run_cli(argv)
        event(f"{argv[0] if argv else '-'} exit {outcome.status}")
        where = f"riser-cosim {argv}"
        outcome.check(where, allowed=(0, 1, 2))
        after = hashes(work)
        places = _named_out(argv, work)
        inputs = _inputs(argv, work)
        changed = [name for name in before if after.get(name) != before[name]]
        assert [name for name in changed if name in inputs] == [], where
        assert [name for name in changed if not _under(work / name, places)] == [], where
        made = [name for name in after if name not in before]
        assert [name for name in made if name.endswith((".partial", ".tmp"))] == [], where
        if outcome.status == 2:  # bad input: nothing written at all
            assert made == [] and changed == [], where
        else:
            assert [name for name in made if not _under(work / name, places)] == [], where
        assert list((work.parent / "private_tmp").iterdir()) == [], where
        assert hashes(REPOSITORY / "ssp" / "riser") == {
            k: v for k, v in repository.items() if not k.startswith("fmus/")}, where
    prop()
    assert _repository_files() == repository


def _restore(work: Path, pristine_folder: Path, pristine: dict[str, str]) -> None:
    """The folder as the fixture made it: what an example wrote removed, what it
    overwrote (an output it was allowed to write) copied back."""
    now = hashes(work)
    for name in set(now) - set(pristine):
        (work / name).unlink()
    for folder in sorted(work.rglob("*"), reverse=True):
        if folder.is_dir() and not (pristine_folder / folder.relative_to(work)).exists():
            shutil.rmtree(folder)
    for name, digest in pristine.items():
        if now.get(name) != digest:
            shutil.copy2(pristine_folder / name, work / name)
