"""The run's occupancy maps scored against the scene's ground truth (rendered worlds only).

The truth raster comes from the scene spec at the backend's resolution and obstacle band
(`world.map_truth`). What was observable comes from the ground-truth camera poses of the frames each
edge processed (every `OBSERVABLE_FRAME_STRIDE`-th), the camera's horizontal field of view and the
backend's `max_range_m` (`slam.map_metrics.observable`); an agent's map is scored against what that
agent could see, the fused map against what any agent could see.

Maps are placed in the world by the frame they are in, never by fitting them to the truth: the global
frame (agent 0's odometry frame) and an unanchored agent's own odometry frame sit at their robot's spawn
pose (`spawn_frames`), so whatever drift or misalignment the estimate has shows in the scores. The
truth is also written as `map/truth.{pgm,yaml,png}` in the global frame, on the fused map's lattice.
"""

import logging
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from simulator.slam.depth_scan import heading_rad
from simulator.slam.fusion import FusedMap, transform_grid_2d
from simulator.slam.map_io import SAVE_FREE_BELOW, SAVE_OCCUPIED_ABOVE, map_from_probability, write_map
from simulator.slam.map_metrics import Raster, observable, score_map
from simulator.system.spawn_frames import odom_poses_in_world
from simulator.world.map_truth import TruthRaster, truth_raster
from simulator.world.scene_spec import load_scene
from simulator.world.sequences import open_sequence, sequence_groundtruth

if TYPE_CHECKING:
    from simulator.system.slam_run import SlamRun

log = logging.getLogger(__name__)

OBSERVABLE_FRAME_STRIDE = 5  # every 5th camera frame (0.5 s at 10 Hz, about a keyframe spacing)


def _planar(t: np.ndarray) -> tuple[float, tuple[float, float]]:
    """(yaw, (x, y)) of a z-up rigid transform."""
    return math.atan2(t[1, 0], t[0, 0]), (float(t[0, 3]), float(t[1, 3]))


def _to_world(fused: FusedMap, world_T_frame: np.ndarray, p_unknown: float) -> Raster:
    """A map in some frame resampled on the world lattice (eq. 8, nearest neighbour)."""
    theta, t = _planar(world_T_frame)
    prob, origin = transform_grid_2d(fused.prob, fused.resolution_m, fused.origin_xy, theta, t, p_unknown)
    res = fused.resolution_m
    return Raster(prob, (round(origin[0] / res), round(origin[1] / res)))


def _truth_in_global(truth: TruthRaster, world_T_global: np.ndarray, p_unknown: float) -> FusedMap:
    """The truth as a probability map (occupied 1, floor 0, unknown off the floor) in the global frame."""
    prob = np.where(truth.occupied, 1.0, np.where(truth.floor, 0.0, p_unknown))
    theta, t = _planar(np.linalg.inv(world_T_global))
    moved, origin = transform_grid_2d(prob, truth.resolution_m, truth.origin_xy, theta, t, p_unknown)
    return FusedMap(moved, origin, truth.resolution_m)


def evaluate_maps(
    run: "SlamRun", dirs: list[Path], map_dir: Path | None, base_dir: Path | None
) -> tuple[dict[str, Any] | None, dict[int, dict[str, Any]]]:
    """(`metrics.map` of the fused map, agent -> that agent's `map` metrics); (None, {}) without a world."""
    s = run.scenario
    if s.world is None or s.source != "world":
        return None, {}
    cfg = s.backend
    res = cfg.resolution_m
    truth = truth_raster(load_scene(s.world.scene, base_dir), res, cfg.z_min_m, cfg.z_max_m)
    truth_r = Raster(truth.occupied, truth.origin_cell)
    frames = odom_poses_in_world(s.world)
    seen: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for agent_run, directory in zip(run.agents, dirs, strict=True):
        a = agent_run.agent
        gt = sequence_groundtruth(open_sequence(directory))  # RGB-D or stereo recording of this robot
        n = agent_run.frames_done
        if gt is None or n == 0:
            continue
        stamps, poses = gt.timestamps_s, gt.camera_poses()
        intr = s.world.camera_of(a % len(s.world.robots)).intrinsics()  # replaying agents: their robot's
        half_fov = math.atan((intr.width / 2.0) / intr.fx)
        last_s = float(run.replays[a].timestamps_s[n - 1])
        poses = poses[stamps <= last_s + 1e-6][::OBSERVABLE_FRAME_STRIDE]
        heading = np.array([heading_rad(p) for p in poses])
        seen[a] = observable(truth_r, res, poses[:, :2, 3], heading, half_fov, cfg.max_range_m)

    def score(fused: FusedMap, frame: np.ndarray, agents: list[int]) -> dict[str, Any]:
        free = np.logical_or.reduce([seen[k][0] for k in agents]) if agents else np.zeros_like(truth.occupied)
        surface = np.logical_or.reduce([seen[k][1] for k in agents]) if agents else np.zeros_like(truth.occupied)
        if fused.prob.size == 0:
            return {"coverage": 0.0 if free.any() else None, "known_cells": 0}
        placed = _to_world(fused, frame, cfg.p_unknown)
        return score_map(
            placed, truth_r, free, surface, res, SAVE_OCCUPIED_ABOVE, SAVE_FREE_BELOW, cfg.p_unknown
        ).as_dict()

    per_agent: dict[int, dict[str, Any]] = {}
    for agent_run in run.agents:
        a = agent_run.agent
        backend = run.hosts[a].backend
        frame = frames[0] if backend.agent_frame_anchored(a) else frames[a % len(frames)]  # its grid's frame
        per_agent[a] = score(backend.agent_map(a), frame, [a] if a in seen else [])
    if run.local:
        return None, per_agent
    backend = run.hosts[0].backend
    fused_agents = backend.fused_agents()
    overall = score(backend.fused_grid(), frames[0], [a for a in fused_agents if a in seen])
    overall["agents_fused"] = len(fused_agents)
    if map_dir is not None:
        truth_map = _truth_in_global(truth, frames[0], cfg.p_unknown)
        write_map(map_dir / "truth", map_from_probability(truth_map.prob, res, truth_map.origin_xy, cfg.p_unknown))
    return overall, per_agent
