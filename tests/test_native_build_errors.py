"""`riser-cosim build --native` refusing what it cannot do: one line, exit 2, no
half-written FMU."""
import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.integration


def _build(tmp_path, *args, env=None):
    return subprocess.run([sys.executable, "-m", "ssp.cli", "build", "--native", *args],
                          capture_output=True, text=True, cwd=tmp_path, env=env, timeout=600)


def test_a_compiler_named_by_cc_that_is_not_there_is_one_line(tmp_path):
    env = {**os.environ, "CC": "no-such-cc"}
    done = _build(tmp_path, str(tmp_path / "out"), env=env)
    assert done.returncode == 2
    errors = [line for line in done.stderr.splitlines() if "error" in line]
    assert errors == ["riser-cosim: error: building the native riser_plant.fmu failed: "
                      "$CC = 'no-such-cc' is not on PATH"]
    assert not (tmp_path / "out" / "native").exists() or \
        not list((tmp_path / "out" / "native").iterdir())


def test_a_destination_that_is_a_file_is_one_line(tmp_path):
    (tmp_path / "taken").write_text("not a folder\n")
    done = _build(tmp_path, str(tmp_path / "taken"))
    assert done.returncode == 2
    assert done.stderr.strip().endswith(f"{tmp_path / 'taken'}: not a folder")
    assert (tmp_path / "taken").read_text() == "not a folder\n"
