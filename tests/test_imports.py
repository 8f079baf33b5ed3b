"""The import contract of pyproject.toml ([tool.importlinter]) holds: the layers of ssp
(cli > riser > cosim > description), cores that import nothing of ssp, fmus or an FMI
library, and an engine that imports nothing of the riser application, fmus or the cli."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONTRACTS = 3  # the [[tool.importlinter.contracts]] of pyproject.toml


@pytest.fixture(scope="module")
def lint():
    """lint-imports (import-linter, the test extra) on this tree: (exit status, output)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    done = subprocess.run(
        [sys.executable, "-c", "import sys; from importlinter.cli import "
         "lint_imports_command; sys.exit(lint_imports_command())", "--no-cache"],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    return done.returncode, done.stdout + done.stderr


def test_every_contract_of_the_import_contract_is_kept(lint):
    status, output = lint
    assert status == 0, output
    assert f"Contracts: {CONTRACTS} kept, 0 broken." in output, output
