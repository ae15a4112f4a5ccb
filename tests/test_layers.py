"""The layering of docs/architecture: dependencies point downwards only.

cli -> experiment -> system -> {net, slam, world}; slam and world know nothing of simulated time
(no simpy) nor of each other (both use the leaf simulator.camera), net knows nothing of SLAM.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "simulator"
FORBIDDEN = {
    "slam": ("simpy", "simulator.world", "simulator.net", "simulator.system", "simulator.experiment", "simulator.cli"),
    "world": ("simpy", "simulator.slam", "simulator.net", "simulator.system", "simulator.experiment", "simulator.cli"),
    "net": ("simulator.slam", "simulator.world", "simulator.system", "simulator.experiment", "simulator.cli"),
    "system": ("simulator.experiment", "simulator.cli"),
    "experiment": ("simulator.cli",),
}


def imports_of(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_layer_imports_only_downwards(layer):
    bad = []
    for path in sorted((PACKAGE / layer).rglob("*.py")):
        for name in imports_of(path):
            if any(name == f or name.startswith(f + ".") for f in FORBIDDEN[layer]):
                bad.append(f"{path.relative_to(PACKAGE)} imports {name}")
    assert not bad, "\n".join(bad)
