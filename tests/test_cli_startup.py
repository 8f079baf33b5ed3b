"""What the command line imports: its parsers nothing heavy, ``run`` only what it uses.

``--help``, ``--version``, every subcommand's ``--help``, every parse of a valid command
line and every argument error import none of the engine's or the application's
libraries; a run imports no scipy (unless the plant's IMEX integrator asks for it),
no Dask, no matplotlib and no jinja2. Each probe is a fresh ``python -c`` process of
this tree that prints ``sorted(sys.modules)`` after the steps; the FMUs run in that
process (pythonfmu embeds this interpreter), so their imports count too.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: what no parser may import: the libraries, the engine and the description, and
#: logging (the commands' log lines), which takes longer to import than argparse
HEAVY = ("numpy", "scipy", "fmpy", "lxml", "dask", "distributed", "matplotlib", "tqdm",
         "pythonfmu", "pythonfmu3", "jinja2", "ssp.cosim", "ssp.description", "logging")
#: what ``riser-cosim run`` of the paper scenario does not use (tqdm: no terminal, no bar)
UNUSED_BY_RUN = ("scipy", "dask", "distributed", "matplotlib", "jinja2", "tqdm")

#: a valid command line of each subcommand, with most of its options
VALID = {
    "build": ["build", "out", "--fmi", "3"],
    "run": ["run", "ssp/riser/riser.ssd", "--ssv", "ssp/riser/faults_midrun.ssv",
            "--param", "plant.EI=1.5e9", "--swap", "controller=pd.fmu", "--start", "0",
            "--stop", "0.6", "--step", "0.06", "--algorithm", "jacobi", "--no-build",
            "--fmu-dir", "fmus", "--no-progress", "--scenario", "s.json", "--isolate",
            "--timeout", "5", "--out", "r.csv", "--record", "plant.tip_*",
            "--interval", "0.12"],
    "compare": ["compare", "--swap", "controller=pd.fmu",
                "--swap", "controller=afftc.fmu@P_d=1e-4,P_e=1e-4", "--out", "cmp",
                "--no-plots", "--y-range", "shared"],
    "sweep": ["sweep", "--grid", "controller.P_d=1e-4,2e-4",
              "--range", "controller.P_e=1e-5:1e-3", "--samples", "4", "--seed", "1",
              "--workers", "0", "--out", "sw", "--no-plots"],
    "validate": ["validate", "ssp/riser/riser.ssd", "--swap", "controller=pd.fmu"],
    "paper": ["paper", "--out", "doc", "--workers", "0", "--no-build", "--no-plots"],
    "tune": ["tune", "--controller", "pd", "--tune", "P_d,P_e=1e-5:1e-3",
             "--objective", "settling=2", "--maxiter", "2", "--popsize", "3",
             "--seed", "1", "--workers", "0", "--out", "t.json"],
    "plot": ["plot", "r.csv", "--out", "figs", "--vars", "plant.tip_d",
             "--y-range", "per-variant"],
    "new-controller": ["new-controller", "mine", "--dir", "mine"],
    "build-controller": ["build-controller", "mine.py", "--out", "mine.fmu"],
    "host-env": ["host-env"],
}
#: argument errors: each ends the command line with exit status 2
ERRORS = [["simulate"], ["run", "--stop", "soon"], ["run", "--algorithm", "euler"],
          ["run", "--no-such-option"], ["sweep", "--samples", "0"], ["plot"],
          ["compare", "--y-range", "tall"], ["build", "--fmi", "1"]]

PROBE = """
import contextlib, io, json, sys
from ssp.cli import main, make_parser
steps = []

def loaded(step):
    steps.append((step, sorted(sys.modules)))

def quiet(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(argv)
    return status, out.getvalue(), err.getvalue()

loaded("import ssp.cli")
for step, argv, expected in json.loads(sys.argv[1]):
    if argv[0] == "parse":
        args = make_parser().parse_args(argv[1:])
        assert args.command == argv[1], (argv, args)
    else:
        status, out, err = quiet(argv)
        assert status == expected, (argv, status, out, err)
        if expected == 2:
            assert err.startswith("riser-cosim: error: ") and err.count("\\n") == 1, err
        else:
            assert out and not err, (argv, out, err)
    loaded(step)
print(json.dumps(steps))
"""


def _env():
    return {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}


def _steps():
    steps = [("--help", ["--help"], 0), ("--version", ["--version"], 0),
             ("--traceback --version", ["--traceback", "--version"], 0)]
    steps += [(f"{name} --help", [name, "--help"], 0) for name in VALID if name != "host-env"]
    steps += [(f"parse {name}", ["parse", *argv], None) for name, argv in VALID.items()]
    steps += [("error: " + " ".join(argv), argv, 2) for argv in ERRORS]
    return steps


def _heavy(modules, names):
    return [m for m in modules if any(m == h or m.startswith(h + ".") for h in names)]


@pytest.fixture(scope="module")
def probed():
    """step -> the modules loaded after it, all steps in one fresh process (a module
    shows first after the step that imported it)."""
    done = subprocess.run([sys.executable, "-c", PROBE, json.dumps(_steps())], cwd=ROOT,
                          env=_env(), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return dict(json.loads(done.stdout.splitlines()[-1]))


def test_every_subcommand_has_a_valid_command_line_probed():
    from ssp.cli import make_parser

    commands = next(a for a in make_parser()._actions if a.dest == "command")
    assert sorted(commands.choices) == sorted(VALID)


@pytest.mark.parametrize("step", ["import ssp.cli", *(s for s, _, _ in _steps())])
def test_the_parsers_import_nothing_heavy(probed, step):
    assert _heavy(probed[step], HEAVY) == []


def test_the_values_of_param_and_swap_are_read_after_the_parse():
    from ssp.cli import parse_arguments
    from ssp.description import Override

    args = parse_arguments(VALID["run"])
    assert args.param == [Override("plant", "EI", "1.5e9", "--param plant.EI=1.5e9")]
    assert [(s.component, s.file) for s in args.swap] == [("controller", "pd.fmu")]


def _run_modules(ssd: Path, tmp_path: Path, *extra: str) -> list[str]:
    """sorted(sys.modules) after ``riser-cosim run`` of ``ssd`` for 0.6 s (ten steps)."""
    wrapper = ("import sys\nfrom ssp.cli import main\ncode = main(sys.argv[1:])\n"
               "print(*sorted(sys.modules))\nsys.exit(code)\n")
    out = tmp_path / "r.csv"
    done = subprocess.run([sys.executable, "-c", wrapper, "run", str(ssd), "--no-build",
                           "--stop", "0.6", "--out", str(out), *extra], cwd=tmp_path,
                          env=_env(), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert out.read_text().count("\n") == 1 + 1 + 10  # the header, the start, ten steps
    return done.stdout.splitlines()[-1].split()


@pytest.mark.integration
@pytest.mark.processes
def test_a_run_imports_only_what_it_uses(riser_folder, tmp_path):
    modules = _run_modules(riser_folder(), tmp_path)
    assert _heavy(modules, UNUSED_BY_RUN) == []
    # what it does use, among it the FMUs' own modules, in this very process
    assert {"numpy", "fmpy", "lxml", "pythonfmu", "plant", "plant_slave"} <= set(modules)


@pytest.mark.integration
@pytest.mark.processes
def test_scipy_comes_with_the_imex_integrator_only(riser_folder, tmp_path):
    modules = _run_modules(riser_folder(), tmp_path, "--param", "plant.integrator=1")
    assert {"scipy.linalg", "scipy.sparse"} <= set(modules)
    assert _heavy(modules, ("scipy.optimize", *UNUSED_BY_RUN[1:])) == []


@pytest.mark.integration
@pytest.mark.processes
def test_checking_the_fmus_of_ours_does_not_import_the_builder(built_fmus, tmp_path):
    """The default system's FMUs are found in --fmu-dir and checked against their
    sources (fmus.recipes); with nothing to build, the builder is never imported."""
    folder = next(iter(built_fmus.values())).parent
    wrapper = ("import sys\nfrom ssp.cli import main\ncode = main(sys.argv[1:])\n"
               "print(*sorted(sys.modules))\nsys.exit(code)\n")
    done = subprocess.run([sys.executable, "-c", wrapper, "run", "--fmu-dir", str(folder),
                           "--stop", "0.6", "--out", str(tmp_path / "r.csv")], cwd=tmp_path,
                          env=_env(), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "building" not in done.stderr
    modules = done.stdout.splitlines()[-1].split()
    assert "fmus.recipes" in modules
    assert _heavy(modules, ("fmus.build", "fmus.loader", "fmus.nativebuild",
                            "py_compile")) == []
