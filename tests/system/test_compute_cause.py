"""Compute as a cause, end to end on the real TUM fr1_rpy frames (30 Hz): a slow edge skips frames
when what shares its cores (local mode: the whole backend) makes tracking outlast the camera period;
`block` tracks every frame and the total runtime grows instead; a run that skips nothing is served
by the replay; an edge whose tracking was lost for most of the run is reported as failed."""

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from simulator.experiment.runner import run_scenario
from simulator.experiment.scenario import load_scenario
from simulator.paths import PROJECT_ROOT
from simulator.slam.frontend import Frontend
from simulator.slam.packet import packet_info
from simulator.system.config import TrackingFailureConfig
from simulator.system.cost_model import ENCODE, TRACKING, codec_work, load_cost_model, tracking_work
from simulator.system.edge_metrics import EdgeStatus, edge_status, lost_share
from simulator.system.replay_cache import frontend_replay
from simulator.system.slam_run import seeded_frontend_config

LOCAL = PROJECT_ROOT / "scenarios/tum/fr1_rpy_local.yaml"
PERIOD_S = 1 / 30
# lz4: the edge's encoding (the only work cloud-edge adds to tracking there) is light; zlib's ~50 ms a
# keyframe would itself outlast a 30 Hz frame on a slow single core.
LIGHT_ENCODING = {"frontend.codec": "lz4", "frontend.level": 0}


@pytest.fixture(scope="module")
def slow_edge():
    """One core, at a speed where tracking plus encoding fit in a frame period even at the slowest
    frame: a cloud-edge edge keeps up there, whatever the backend does in the cloud."""
    scenario = load_scenario(LOCAL, overrides=LIGHT_ENCODING)
    replay = frontend_replay(scenario.tum.sequences[0], seeded_frontend_config(scenario), 0)
    cost = load_cost_model()
    track = max(cost.seconds(TRACKING, tracking_work(replay.frame_work(i))) for i in range(replay.n_frames))
    encode = max(
        cost.seconds(ENCODE, codec_work(str(packet_info(p).codec.value), int(replay.raw_bytes[k]), len(p)))
        for k in range(replay.n_keyframes)
        if (p := replay.packet(k))
    )
    return {**LIGHT_ENCODING, "edge.cores": 1, "edge.speed": (track + encode) / (0.9 * PERIOD_S)}


def _run(tmp_path, name, **overrides):
    return run_scenario(load_scenario(LOCAL, overrides=overrides), out_dir=tmp_path / name)


def test_at_a_slow_edge_in_real_time_local_mode_skips_frames_and_cloud_edge_skips_none(slow_edge, tmp_path):
    # Slower and slower edges until the local backend's work on the core makes tracking fall behind.
    for step in range(8):
        edge = {**slow_edge, "edge.speed": slow_edge["edge.speed"] * 0.85**step}
        local = _run(tmp_path, f"local{step}", **edge)
        if local.metrics["frames_skipped"]:
            break
    cloud = _run(tmp_path, "cloud", **edge, mode="cloud_edge")
    lm, cm = local.metrics["agents"]["0"], cloud.metrics["agents"]["0"]
    assert lm["frames_skipped"] > 0 and cm["frames_skipped"] == 0
    assert lm["frames_processed"] + lm["frames_skipped"] == cm["frames_processed"] == 100
    skipped = pd.read_parquet(local.run_dir / "timeseries.parquet").query("kind == 'frame_skipped'")
    assert len(skipped) == lm["frames_skipped"] and skipped["agent"].eq(0).all()
    assert skipped["t_s"].is_monotonic_increasing and skipped["frame"].between(1, 99).all()
    # The frontend ran, as real code, on the frames local mode got (live, or from the replay a run with
    # exactly these frames recorded); the same run again is served by that replay: same results.
    again = _run(tmp_path, "again", **edge)
    assert again.metrics["agents"]["0"]["frames_computed_live"] == 0
    assert again.metrics["ape_rmse_edge_m"] == local.metrics["ape_rmse_edge_m"]


def test_with_block_every_frame_is_tracked_and_local_total_runtime_exceeds_cloud_edge(slow_edge, tmp_path):
    # half that speed: tracking alone now outlasts the camera period, so the edge falls behind
    block = {**slow_edge, "edge.speed": slow_edge["edge.speed"] / 2, "edge.frame_queue": {"size": 1, "policy": "block"}}
    local = _run(tmp_path, "local", **block)
    cloud = _run(tmp_path, "cloud", **block, mode="cloud_edge")
    lm, cm = local.metrics["agents"]["0"], cloud.metrics["agents"]["0"]
    assert lm["frames_processed"] == cm["frames_processed"] == 100 and lm["frames_skipped"] == 0
    assert lm["total_runtime_s"] > cm["total_runtime_s"] > 100 * PERIOD_S  # both behind the camera
    assert lm["tracking_time_mean_s"] > cm["tracking_time_mean_s"]
    assert local.metrics["total_runtime_s"] == lm["total_runtime_s"]


def test_a_run_that_skips_nothing_reuses_the_replay_without_calling_the_frontend(tmp_path, monkeypatch):
    _run(tmp_path, "warm", mode="cloud_edge")  # the replay exists (built here if missing)

    def refuse(*args, **kwargs):
        raise AssertionError("the frontend ran although nothing was skipped")

    monkeypatch.setattr(Frontend, "track", refuse)
    run = _run(tmp_path, "replayed", mode="cloud_edge")
    a = run.metrics["agents"]["0"]
    assert a["frames_skipped"] == 0 and a["frames_computed_live"] == 0 and a["frames_processed"] == 100
    assert a["edge_status"] == "ok" and a["ape_rmse_edge_m"] < 0.05


def _agent(tracked: list[bool], keyframes: int = 10) -> SimpleNamespace:
    """What the status rule reads of an edge: 10 frames at 10 Hz, their tracking state."""
    t = np.arange(len(tracked)) * 0.1
    return SimpleNamespace(trajectory=SimpleNamespace(timestamps_s=list(100.0 + t), tracked=tracked, frames=list(
        range(len(tracked)))), frame_times_s=t, t0=100.0, keyframes_made=keyframes)


def test_the_edge_status_turns_failed_when_tracking_is_lost_for_most_of_a_run():
    rule = TrackingFailureConfig(max_lost_share=0.3, min_keyframes=3)
    fine = _agent([True] * 8 + [False] * 2)
    assert lost_share(fine) == pytest.approx(1 / 9 * 1)  # the last frame's state ends with the run
    assert edge_status(fine, rule) == (EdgeStatus.OK, None)  # type: ignore[arg-type]
    lost = _agent([True, True] + [False] * 8)
    assert lost_share(lost) == pytest.approx(7 / 9)
    assert edge_status(lost, rule) == (EdgeStatus.FAILED, "tracking lost over 78% of the run (> 30%)")  # type: ignore[arg-type]
    assert edge_status(_agent([True] * 10, keyframes=2), rule) == (  # type: ignore[arg-type]
        EdgeStatus.FAILED, "2 keyframes made (< 3)")
