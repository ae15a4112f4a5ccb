"""Stereo robots through the whole system: the real EuRoC V1_01 clip (`source: euroc`) and a mixed fleet of
an RGB-D and a stereo robot on rendered frames (`source: world`)."""

import json

import numpy as np
import pytest

from simulator.errors import ConfigError
from simulator.experiment.runner import run_scenario
from simulator.experiment.scenario import load_scenario
from simulator.paths import PROJECT_ROOT
from simulator.slam.map_io import read_map
from simulator.system.replay_cache import FRONTEND_SOURCES, frontend_code_digest
from tests.system.conftest import SCENARIOS

EUROC = PROJECT_ROOT / "scenarios/euroc/v101_stereo_cloud.yaml"


@pytest.fixture(scope="module")
def euroc_run(tmp_path_factory):
    return run_scenario(load_scenario(EUROC), out_dir=tmp_path_factory.mktemp("runs") / "euroc")


def test_real_stereo_clip_through_edge_link_and_cloud(euroc_run):
    """Measured: 15 keyframes, edge APE 0.91 mm, cloud APE 0.58 mm (body frame, evo SE(3)-aligned)."""
    m = euroc_run.metrics
    assert euroc_run.status == "completed" and m["decode_errors"] == 0
    agent = m["agents"]["0"]
    assert agent["frames"] == 95 and agent["frames_lost"] == 0
    assert m["keyframes_generated"] >= 10 and m["keyframes_processed"] == m["keyframes_generated"]
    assert m["ape_rmse_edge_m"] < 0.003 and m["ape_rmse_cloud_m"] < 0.003


def test_a_body_groundtruth_is_written_with_the_cameras_beside_it(euroc_run):
    folder = euroc_run.run_dir / "trajectories"
    body = np.loadtxt(folder / "agent0_groundtruth.tum")
    camera = np.loadtxt(folder / "agent0_groundtruth_camera.tum")
    assert body.shape == camera.shape and body.shape[1] == 8
    lever_m = np.linalg.norm(body[:, 1:4] - camera[:, 1:4], axis=1)
    np.testing.assert_allclose(lever_m, 0.0686, atol=5e-4)  # |t| of cam0's T_BS
    edge = np.loadtxt(folder / "agent0_edge.tum")
    assert len(edge) == 95


def test_the_scenario_source_is_checked():
    with pytest.raises(ConfigError, match="source: euroc needs a euroc section with sequences"):
        load_scenario(EUROC, overrides={"euroc": None})
    with pytest.raises(ConfigError, match=r"agents \(2\) must equal the number of euroc.sequences"):
        load_scenario(EUROC, overrides={"agents": 2})


def test_mixed_fleet_of_an_rgbd_and_a_stereo_robot(tmp_path):
    """Measured (6 s, 10 Hz, 320x240): RGB-D edge APE 18.7 mm, stereo 14.4 mm; both 12 keyframes, none lost."""
    result = run_scenario(load_scenario(SCENARIOS / "tiny_stereo_world.yaml"), out_dir=tmp_path / "run")
    m = result.metrics
    assert result.status == "completed" and m["decode_errors"] == 0
    assert m["keyframes_inserted"] == m["keyframes_processed"] == m["keyframes_generated"]
    rgbd, stereo = m["agents"]["0"], m["agents"]["1"]
    assert rgbd["frames_lost"] == stereo["frames_lost"] == 0 and stereo["keyframes_processed"] >= 8
    assert stereo["ape_rmse_edge_m"] < 1.5 * rgbd["ape_rmse_edge_m"] and stereo["ape_rmse_cloud_m"] < 0.05
    grid = read_map(tmp_path / "run/map/agent1.yaml")
    assert np.count_nonzero(grid.data == 0) > 100  # free space ray-cast from the stereo keyframes' depth
    run = json.loads((tmp_path / "run/run.json").read_text())
    assert run["status"] == "completed"


def test_the_stereo_sweep_names_both_scenarios():
    from simulator.experiment.sweep import load_sweep, scenario_of

    sweep = load_sweep(PROJECT_ROOT / "scenarios/sweeps/stereo.yaml")
    assert [scenario_of(point).name for point in sweep.points] == ["euroc_v101_stereo_cloud", "basic_stereo"]
    assert sweep.experiment == "stereo"


def test_every_file_the_replay_key_names_exists():
    from simulator.system import replay_cache

    slam_dir = PROJECT_ROOT / "simulator" / "slam"
    assert [n for n in FRONTEND_SOURCES if not (slam_dir / n).is_file()] == []
    assert len(set(FRONTEND_SOURCES)) == len(FRONTEND_SOURCES)
    assert len(frontend_code_digest()) == 16 and replay_cache.REPLAY_VERSION >= 1
