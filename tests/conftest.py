"""Shared test setup: loud numerics and the built FMUs."""
import numpy as np
import pytest


@pytest.fixture(autouse=True)
def _loud_numerics():
    """Every floating-point error raises inside a test: a NaN never travels on."""
    old = np.seterr(all="raise")
    yield
    np.seterr(**old)


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory):
    """Every FMU of the project, built once per test session: name -> path."""
    from fmus.build import build_all

    return build_all(tmp_path_factory.mktemp("fmus"))


@pytest.fixture(scope="session")
def host(tmp_path_factory):
    """The C FMI host of fmus/host, compiled once per test session."""
    from fmus.host import compile_host

    try:
        return compile_host(tmp_path_factory.mktemp("host"))
    except FileNotFoundError as error:
        pytest.skip(f"cannot build the C host: {error}")
