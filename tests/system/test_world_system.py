"""The whole pipeline on rendered frames: world -> frontend -> lossy shared uplink -> backend -> maps."""

import json

import numpy as np

from simulator.experiment.runner import run_scenario
from simulator.experiment.scenario import load_scenario
from simulator.slam.map_io import read_map
from tests.system.conftest import SCENARIOS


def test_rendered_run_end_to_end(tmp_path):
    result = run_scenario(load_scenario(SCENARIOS / "tiny_world.yaml"), out_dir=tmp_path / "run")
    m = result.metrics
    assert result.status == "completed"
    assert m["keyframes_generated"] >= 10 and m["retransmissions"] > 0
    assert m["keyframes_inserted"] == m["keyframes_processed"] == m["keyframes_generated"]
    assert m["duplicates_inserted"] == 0 and m["keyframes_dropped"] == 0
    for agent in ("0", "1"):
        a = m["agents"][agent]
        assert a["frames_lost"] == 0
        assert a["ape_rmse_edge_m"] < 0.05 and a["ape_rmse_cloud_m"] < 0.05
    run = json.loads((tmp_path / "run/run.json").read_text())
    assert run["metrics"]["agents"]["1"]["keyframes_processed"] == m["agents"]["1"]["keyframes_processed"]
    grid = read_map(tmp_path / "run/map/agent0.yaml")
    assert np.count_nonzero(grid.data == 0) > 100  # free space ray-cast from the depth images
    gt = (tmp_path / "run/trajectories/agent1_groundtruth.tum").read_text().splitlines()
    assert len([line for line in gt if not line.startswith("#")]) == 60  # 6 s at 10 Hz, image timestamps
