"""The full system end to end on real TUM frames (short, so `make test` stays fast)."""

import json

import pytest

from simulator.experiment.runner import run_scenario
from simulator.experiment.scenario import load_scenario
from simulator.paths import PROJECT_ROOT
from simulator.slam.map_io import read_map

TUM = PROJECT_ROOT / "scenarios/tum/fr1_rpy_cloud.yaml"


@pytest.fixture(scope="module")
def cloud_run(tmp_path_factory):
    return run_scenario(load_scenario(TUM), out_dir=tmp_path_factory.mktemp("runs") / "cloud")


def test_cloud_edge_run_tracks_uploads_and_optimises_every_keyframe(cloud_run):
    m = cloud_run.metrics
    assert cloud_run.status == "completed"
    assert m["keyframes_generated"] > 10
    assert m["keyframes_inserted"] == m["keyframes_acked"] == m["keyframes_generated"]
    assert m["keyframes_processed"] == m["keyframes_generated"]
    assert m["cloud_input_kf_ratio"] == 1.0 and m["duplicates_inserted"] == 0
    assert m["agents"]["0"]["frames_lost"] == 0
    assert m["ape_rmse_edge_m"] < 0.05 and m["ape_rmse_cloud_m"] < 0.05  # evo, SE(3)-aligned, real groundtruth


def test_run_folder_has_trajectories_and_maps(cloud_run):
    folder = cloud_run.run_dir
    for name in ("agent0_edge.tum", "agent0_cloud.tum", "agent0_groundtruth.tum"):
        rows = [line for line in (folder / "trajectories" / name).read_text().splitlines() if not line.startswith("#")]
        assert rows and all(len(row.split()) == 8 for row in rows)
    grid = read_map(folder / "map/fused.yaml")
    assert (grid.data == 100).any() and (grid.data == 0).any()
    run = json.loads((folder / "run.json").read_text())
    assert run["metrics"]["mode"] == "cloud_edge" and run["status"] == "completed"


def test_cloud_trajectory_holds_the_optimised_keyframes(cloud_run):
    text = (cloud_run.run_dir / "trajectories/agent0_cloud.tum").read_text()
    rows = [line for line in text.splitlines() if not line.startswith("#")]
    assert len(rows) == cloud_run.metrics["keyframes_processed"]


def test_same_seed_gives_identical_metrics(cloud_run, tmp_path):
    again = run_scenario(load_scenario(TUM), out_dir=tmp_path / "again")
    assert again.metrics == cloud_run.metrics


def test_local_mode_crashes_out_of_memory_where_cloud_edge_completes(tmp_path):
    budget = {"memory.budget_mb": 122.2, "protocol.budget_mb": 1.6, "edge.cores": 1}  # M_0 is 120 MB
    local = run_scenario(load_scenario(TUM, overrides={**budget, "mode": "local"}), out_dir=tmp_path / "local")
    assert local.status == "crashed" and local.failure_cause == "out of memory"
    assert 0 < local.metrics["keyframes_processed"] < local.metrics["agents"]["0"]["frames"]
    run = json.loads((tmp_path / "local/run.json").read_text())
    assert run["status"] == "crashed" and run["failure_cause"] == "out of memory"
    cloud = run_scenario(load_scenario(TUM, overrides=budget), out_dir=tmp_path / "cloud")
    assert cloud.status == "completed" and cloud.metrics["keyframes_dropped"] == 0
    assert cloud.metrics["m_edge_max_bytes"] <= 122.2e6 < local.metrics["m_edge_max_bytes"]


def test_local_mode_backend_takes_cores_from_tracking(tmp_path):
    """Table 1's mechanism: on one core, the local backend's jobs slow the frames they overlap."""
    from simulator.system.cost_model import TRACKING, load_cost_model, tracking_work
    from simulator.system.replay_cache import frontend_replay
    from simulator.system.slam_run import seeded_frontend_config

    scenario = load_scenario(TUM)
    replay = frontend_replay(scenario.tum.sequences[0], seeded_frontend_config(scenario), 0)
    cost = load_cost_model()
    host_s = [cost.seconds(TRACKING, tracking_work(replay.frame_work(i))) for i in range(replay.n_frames)]
    speed = max(host_s) / (1 / 30 * 0.9)  # alone, every frame is tracked before the next one arrives
    alone_mean = sum(host_s) / len(host_s) / speed
    every_frame = {"mode": "local", "edge.speed": speed, "edge.frame_queue": {"policy": "block"}}
    local = run_scenario(load_scenario(TUM, overrides={**every_frame, "edge.cores": 1}), out_dir=tmp_path / "l")
    two_cores = run_scenario(load_scenario(TUM, overrides={**every_frame, "edge.cores": 2}), out_dir=tmp_path / "c")
    assert local.metrics["agents"]["0"]["frames_processed"] == replay.n_frames
    assert local.metrics["agents"]["0"]["tracking_time_mean_s"] > alone_mean + 1e-9  # jobs shared the core
    assert two_cores.metrics["agents"]["0"]["tracking_time_mean_s"] == pytest.approx(alone_mean)
    # one device: no link delay in either direction, so a keyframe is acknowledged when it is inserted
    agent = local.metrics["agents"]["0"]
    assert agent["upload_latency_s"] == agent["insert_latency_s"] and agent["upload_latency_s"]["max"] is not None


def test_lossy_link_still_delivers_every_keyframe_once(tmp_path):
    lossy = {
        "link.uplink.loss": {"model": "bernoulli", "rate": 0.3},
        "link.uplink.corrupt_rate": 0.2,
        "link.downlink.loss": {"model": "bernoulli", "rate": 0.2},
        "drain_s": 120,
    }
    run = run_scenario(load_scenario(TUM, overrides=lossy), out_dir=tmp_path / "lossy")
    m = run.metrics
    assert m["retransmissions"] > 0 and m["malformed_rejected"] > 0 and m["decode_errors"] == m["malformed_rejected"]
    assert m["keyframes_inserted"] == m["keyframes_generated"] and m["duplicates_inserted"] == 0


def test_slam_seeds_come_from_the_run_seed():
    """OpenCV's RANSAC seeds of the frontend and the loop closure derive from the run seed (one
    generator per component, simulator/rng.py) unless the scenario sets them."""
    from simulator.system.slam_run import opencv_seed, seeded_backend_config, seeded_frontend_config

    one, two = load_scenario(TUM, seed=1), load_scenario(TUM, seed=2)
    assert seeded_frontend_config(one).rng_seed == opencv_seed(1, "frontend", "ransac")
    assert seeded_frontend_config(one).rng_seed != seeded_frontend_config(two).rng_seed
    assert seeded_backend_config(one).seed == opencv_seed(1, "backend", "ransac") != seeded_backend_config(two).seed
    fixed = load_scenario(TUM, overrides={"frontend.rng_seed": 7, "backend.seed": 9}, seed=2)
    assert seeded_frontend_config(fixed).rng_seed == 7 and seeded_backend_config(fixed).seed == 9
