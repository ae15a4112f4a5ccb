"""The layering of the architecture guide, as import-linter contracts (pyproject.toml, also run by
`make lint`): cli -> experiment -> system -> {net | slam | world, independent} -> leaf modules; slam and
world know nothing of simulated time (no simpy); the experiment layer reads the system's outcome, not
the network's internals. Run here too, so that CI (make test) holds the contracts. In a subprocess:
import-linter reconfigures logging in the process it runs in."""

import subprocess
import sys

from simulator.paths import PROJECT_ROOT

LINT = "from importlinter.cli import lint_imports; raise SystemExit(lint_imports(config_filename={!r}, no_cache=True))"


def test_import_contracts_are_kept():
    config = str(PROJECT_ROOT / "pyproject.toml")
    result = subprocess.run([sys.executable, "-c", LINT.format(config)], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
