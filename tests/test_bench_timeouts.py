"""Benchmarks that may render frames carry their own pytest timeout.

pyproject's `timeout = 600` applies to every test without a `timeout` marker. A benchmark that renders a
scene missing from the frame cache (`record_world`) takes longer on a loaded machine: bench_accuracy hit
"Timeout (>600 s)" that way while it had no marker. This reads the benchmark files' syntax trees, so it is
fast and needs none of their optional dependencies."""

import ast

from simulator.paths import PROJECT_ROOT

RENDERS = "record_world"
INI_TIMEOUT_S = 600


def _calls(node: ast.AST) -> set[str]:
    names = set()
    for n in ast.walk(node):
        if isinstance(n, ast.Call):
            f = n.func
            names.add(f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else "")
    return names


def _timeout_s(fn: ast.FunctionDef) -> float | None:
    for d in fn.decorator_list:
        if isinstance(d, ast.Call) and isinstance(d.func, ast.Attribute) and d.func.attr == "timeout" and d.args:
            arg = d.args[0]
            if isinstance(arg, ast.Constant) and isinstance(arg.value, int | float):
                return float(arg.value)
    return None


def rendering_tests_without_a_long_timeout(source: str) -> list[str]:
    """Test functions of a module that reach `record_world` (through the module's own functions) without a
    timeout marker above the ini's."""
    tree = ast.parse(source)
    functions = {n.name: n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
    calls = {name: _calls(fn) for name, fn in functions.items()}
    renders = {name for name, c in calls.items() if RENDERS in c}
    grown = True
    while grown:  # functions calling a rendering function render too
        more = {name for name, c in calls.items() if c & renders} - renders
        renders |= more
        grown = bool(more)
    return [
        name for name in sorted(renders)
        if name.startswith("test_") and (_timeout_s(functions[name]) or 0) <= INI_TIMEOUT_S
    ]


def test_the_check_sees_a_missing_marker():
    source = (
        "import pytest\n"
        "def helper():\n    return record_world(1)\n"
        "def test_a():\n    helper()\n"
        "@pytest.mark.timeout(7200)\ndef test_b():\n    helper()\n"
        "@pytest.mark.timeout(60)\ndef test_c():\n    record_world(2)\n"
        "def test_d():\n    pass\n"
    )
    assert rendering_tests_without_a_long_timeout(source) == ["test_a", "test_c"]


def test_every_rendering_benchmark_has_a_long_timeout():
    files = sorted((PROJECT_ROOT / "benchmarks").glob("bench_*.py"))
    assert files
    missing = {f.name: rendering_tests_without_a_long_timeout(f.read_text()) for f in files}
    assert {k: v for k, v in missing.items() if v} == {}
