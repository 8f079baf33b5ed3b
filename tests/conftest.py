"""Shared test setup: loud numerics, the built FMUs, the riser system and the test FMUs."""
import faulthandler
import os
import sys
import tempfile

import numpy as np
import pytest

from fmus.build import build_all, build_all_fmi3
from fmus.host import compile_host
from fmus.pythonfmu_compat import arm_exit_fix
from ssp.riser import builds
from systems import build_test_fmus
from typed_systems import build_typed_fmus


@pytest.fixture(autouse=True)
def _loud_numerics():
    """Every floating-point error raises inside a test: a NaN never travels on."""
    old = np.seterr(all="raise")
    yield
    np.seterr(**old)


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory):
    """Every FMU of the project, built once per test session: name -> path."""
    return build_all(tmp_path_factory.mktemp("fmus"))


@pytest.fixture(scope="session")
def built_fmus_fmi3(tmp_path_factory):
    """The FMI 3.0 edition of every FMU, built once per test session: name -> path."""
    return build_all_fmi3(tmp_path_factory.mktemp("fmus"))


@pytest.fixture(scope="session")
def native_fmus(built_fmus):
    """The native edition of every FMU (fmus.nativebuild), built once per test session
    into native/ beside the pythonfmu editions of ``built_fmus``: name -> path."""
    from fmus import nativebuild

    return nativebuild.build_all(next(iter(built_fmus.values())).parent)


@pytest.fixture(scope="session")
def riser_folder(built_fmus, tmp_path_factory):
    """A factory: ``riser_folder(name)`` lays out the riser system with the built FMUs
    in a new folder, as in the .ssp, and returns its SystemStructure.ssd."""
    def make(name: str = "riser"):
        return builds.write_folder(tmp_path_factory.mktemp(name), built_fmus.values())
    return make


@pytest.fixture(scope="session")
def test_fmus(tmp_path_factory):
    """The tiny test FMUs of tests/fmus, built once per test session: name -> path."""
    return build_test_fmus(tmp_path_factory.mktemp("test_fmus"))


@pytest.fixture(scope="session")
def typed_fmus(tmp_path_factory):
    """typed (FMI 2.0), typed3 (FMI 3.0, pythonfmu3) and identity (FMI 1.0, third-party),
    built or copied once per test session: name -> path."""
    pytest.importorskip("pythonfmu3")
    return build_typed_fmus(tmp_path_factory.mktemp("typed_fmus"))


@pytest.fixture
def private_tmp(tmp_path, monkeypatch):
    """A temporary folder of the test's own as the process's temp directory, so what a
    run leaves in it (unzipped FMUs, archives) can be counted."""
    folder = tmp_path / "private_tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


@pytest.fixture(scope="session")
def host(tmp_path_factory):
    """The C FMI host of fmus/host, compiled once per test session."""
    try:
        return compile_host(tmp_path_factory.mktemp("host"))
    except FileNotFoundError as error:
        pytest.skip(f"cannot build the C host: {error}")


def pytest_configure(config):
    """Under mutation testing (tests/mutation/run), mutmut first runs the tests to see
    which call which function, in its mode "stats", which it keeps in this process and
    in MUTANT_UNDER_TEST. The processes the tests start (isolated FMUs' workers, the
    command line) cannot record calls there: without the variable they run the plain
    code. With a mutant under test it stays, and they run the mutant too."""
    mutant = os.environ.get("MUTANT_UNDER_TEST")
    if mutant == "stats":
        del os.environ["MUTANT_UNDER_TEST"]
    elif "__mutmut_" in (mutant or ""):
        # mutmut's timeout counts CPU time: a mutant that leaves a test waiting on a
        # socket would wait for ever; it is ended (and so detected) after 5 minutes
        faulthandler.dump_traceback_later(300, exit=True, file=sys.__stderr__)


def pytest_unconfigure(config):
    """The test FMUs are plain pythonfmu 0.7.0 FMUs: put their exit clean-up in order
    (ours do it themselves) before the process ends."""
    arm_exit_fix()
