"""A missing library of the SLAM path is an installation fault (a traceback naming the module), not a
user's configuration error."""

import sys

import pytest

from simulator.errors import ConfigError
from simulator.experiment.runner import simulate
from simulator.experiment.scenario import load_scenario
from simulator.paths import PROJECT_ROOT


def test_a_missing_module_of_the_slam_path_is_not_turned_into_a_config_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "simulator.system.slam_run", None)  # as if gtsam / cv2 were missing
    scenario = load_scenario(PROJECT_ROOT / "scenarios/tum/fr1_rpy_cloud.yaml")
    with pytest.raises(ModuleNotFoundError, match=r"simulator\.system\.slam_run") as raised:
        simulate(scenario)
    assert not isinstance(raised.value, ConfigError)
