import os

import pytest
from hypothesis import settings

from simulator.paths import shared_data_dir

# `make test` (and CI) draws the same hypothesis examples every run, so a failure is reproducible and
# CI does not fail at random; SLAMSIM_HYPOTHESIS=random searches anew (as `make fuzz` does for tests/fuzz).
settings.register_profile("fixed", derandomize=True)
settings.register_profile("random", derandomize=False)
settings.load_profile(os.environ.get("SLAMSIM_HYPOTHESIS", "fixed"))


@pytest.fixture(scope="session")
def shared_data():
    path = shared_data_dir()
    if not path.is_dir():
        pytest.fail(f"shared data not found at {path} (set SLAMSIM_SHARED_DATA)")
    return path


@pytest.fixture(scope="session")
def naive_pnp():
    """`naive_pnp_odometry` of benchmarks/naive_pnp.py, the accuracy reference (benchmarks/ is no package)."""
    import importlib.util
    import sys

    from simulator.paths import PROJECT_ROOT

    spec = importlib.util.spec_from_file_location("naive_pnp", PROJECT_ROOT / "benchmarks" / "naive_pnp.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass looks its module up there
    spec.loader.exec_module(module)
    return module.naive_pnp_odometry
