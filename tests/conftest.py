import pytest

from simulator.paths import shared_data_dir


@pytest.fixture(scope="session")
def shared_data():
    path = shared_data_dir()
    if not path.is_dir():
        pytest.fail(f"shared data not found at {path} (set SLAMSIM_SHARED_DATA)")
    return path
