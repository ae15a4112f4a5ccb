"""Record every agent's RGB-D or stereo stream once, into the content-addressed frame cache.

`record_world` resolves the scene, computes one cache key per agent (scene, robot path, camera,
noise, seed, frame count, code versions), reuses entries whose manifest verifies, and renders the
rest in parallel processes (one pybullet DIRECT client each, see `render_pool`) under a rich progress
bar. A corrupt or partial entry is logged, discarded and rendered again, never used.
"""

from __future__ import annotations

import itertools
import logging
import math
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from simulator.camera import CameraType
from simulator.errors import CacheError, ConfigError
from simulator.output_paths import check_parent
from simulator.rng import component_rng
from simulator.world import cache
from simulator.world.clearance import ROBOT_RADIUS_M, path_clearance_m
from simulator.world.config import CameraConfig, DepthNoiseConfig, RgbNoiseConfig, RobotConfig, WorldConfig
from simulator.world.geometry import mount_transform, planar_pose
from simulator.world.noise import noisy_depth, noisy_rgb, quantize_depth
from simulator.world.render_pool import PROGRESS_EVERY, render_in_processes, worker_count
from simulator.world.renderer import RgbdRenderer, renderer_name
from simulator.world.robot import simulate
from simulator.world.scene_build import scene_elements
from simulator.world.scene_spec import SceneSpec, load_scene
from simulator.world.sequence_writer import frame_timestamp, prepare_sequence_dir, write_frame, write_index
from simulator.world.stereo_recording import render_stereo_frames, write_stereo_sequence_index
from simulator.world.textures import TEXTURE_VERSION

log = logging.getLogger(__name__)

FRAMES_VERSION = 2  # bump when rendering, kinematics, noise or file layout change what gets written


@dataclass(frozen=True)
class RecordedSequence:
    agent_id: int
    path: Path  # the cached folder: TUM RGB-D layout, or EuRoC ASL layout for a stereo camera
    cache_key: str
    n_frames: int
    reused: bool = False  # True if a verified cache entry was used as is


@dataclass(frozen=True)
class AgentJob:
    """Everything one renderer process needs for one agent (picklable)."""

    agent_id: int
    key: str
    scene: SceneSpec
    robot: RobotConfig
    camera: CameraConfig  # this robot's
    depth_noise: DepthNoiseConfig
    rgb_noise: RgbNoiseConfig
    seed: int
    n_frames: int


def frame_count(duration_s: float, rate_hz: float) -> int:
    """Frames in a recording: frame k at k / rate_hz for every k with k / rate_hz < duration_s."""
    if duration_s <= 0:
        raise ConfigError(f"duration_s must be positive, got {duration_s}")
    return max(1, math.ceil(duration_s * rate_hz - 1e-9))


def camera_poses(robot: RobotConfig, camera: CameraConfig, n_frames: int) -> tuple[np.ndarray, np.ndarray]:
    """(base_T_cam (4, 4), world_T_cam (n_frames, 4, 4)) of the robot's camera at the frame times."""
    base_T_cam = mount_transform(camera.mount.height_m, camera.mount.forward_m, camera.mount.pitch_deg)
    traj = simulate(robot, n_frames, camera.rate_hz)
    poses = np.stack([planar_pose(x, y, yaw) @ base_T_cam for x, y, yaw in traj.xy_yaw])
    return base_T_cam, poses


def make_jobs(world: WorldConfig, scene: SceneSpec, duration_s: float, seed: int) -> list[AgentJob]:
    jobs = []
    for agent_id, robot in enumerate(world.robots):
        camera = world.camera_of(agent_id)
        n_frames = frame_count(duration_s, camera.rate_hz)
        payload: dict[str, Any] = {
            "frames_version": FRAMES_VERSION,
            "texture_version": TEXTURE_VERSION,
            "renderer": renderer_name(),
            "scene": scene.model_dump(mode="json"),
            "robot": robot.model_dump(mode="json", exclude={"camera"}),  # its camera is the next key
            "camera": camera.cache_identity(),  # the camera type and baseline, when stereo
            "depth_noise": world.depth_noise.model_dump(mode="json"),
            "rgb_noise": world.rgb_noise.model_dump(mode="json"),
            "seed": int(seed),
            "agent_id": agent_id,
            "n_frames": n_frames,
        }
        jobs.append(
            AgentJob(
                agent_id,
                cache.cache_key(payload),
                scene,
                robot,
                camera,
                world.depth_noise,
                world.rgb_noise,
                int(seed),
                n_frames,
            )
        )
    return jobs


@dataclass(frozen=True)
class FrameChunk:
    """Frames [start, stop) of one agent, rendered by one process into the agent's staging folder."""

    job: AgentJob
    start: int
    stop: int
    directory: Path

    @property
    def label(self) -> str:
        return f"agent {self.job.agent_id}"

    @property
    def n_frames(self) -> int:
        return self.stop - self.start


def render_chunk(chunk: FrameChunk, report: Callable[[int], None] | None = None) -> int:
    """Render, add sensor noise to and write the chunk's frames; returns how many."""
    job = chunk.job
    intr = job.camera.intrinsics()
    _, poses = camera_poses(job.robot, job.camera, job.n_frames)
    if job.camera.type is CameraType.STEREO:
        render_stereo_frames(job, poses, chunk.start, chunk.stop, chunk.directory, report)
        return chunk.n_frames
    with RgbdRenderer(job.scene, intr, job.camera.near_m, job.camera.far_m, job.camera.samples_per_pixel()) as renderer:
        for k in range(chunk.start, chunk.stop):
            image = renderer.render(poses[k])
            depth_rng = component_rng(job.seed, "world", job.agent_id, "depth_noise", k)
            rgb_rng = component_rng(job.seed, "world", job.agent_id, "rgb_noise", k)
            depth = quantize_depth(noisy_depth(image.depth_m, job.depth_noise, depth_rng), intr.depth_factor)
            rgb = noisy_rgb(image.rgb, job.rgb_noise, rgb_rng)
            write_frame(chunk.directory, frame_timestamp(k, job.camera.rate_hz), rgb, depth)
            done = k + 1 - chunk.start
            if report is not None and (done % PROGRESS_EVERY == 0 or k + 1 == chunk.stop):
                report(done)
    return chunk.n_frames


def write_sequence_index(job: AgentJob, directory: Path) -> None:
    """The index files and camera of a fully rendered agent (frames are already in `directory`)."""
    base_T_cam, poses = camera_poses(job.robot, job.camera, job.n_frames)
    if job.camera.type is CameraType.STEREO:
        write_stereo_sequence_index(job, base_T_cam, poses, directory)
        return
    stamps = [frame_timestamp(k, job.camera.rate_hz) for k in range(job.n_frames)]
    title = f"{job.scene.name} agent {job.agent_id}"
    write_index(directory, stamps, poses, job.camera.intrinsics(), base_T_cam, title)


def _split(n_frames: int, parts: int) -> list[tuple[int, int]]:
    edges = [round(i * n_frames / parts) for i in range(parts + 1)]
    return [(a, b) for a, b in itertools.pairwise(edges) if b > a]


def render_jobs(jobs: list[AgentJob], progress: bool, processes: int | None) -> None:
    """Render agents into staging folders, in parallel, then seal and commit each one.

    When the agents do not divide evenly among the processes (3 agents, 2 processes; or 1 agent),
    every agent is split into one chunk per process so that the processes finish together. The
    frames do not depend on the split: poses are computed up front and each frame has its own noise.
    """
    n_proc = worker_count(len(jobs), processes)
    per_job = 1 if len(jobs) % n_proc == 0 else n_proc
    staged = {job.key: cache.staging_dir(job.key) for job in jobs}
    try:
        chunks = []
        for job in jobs:
            if job.camera.type is CameraType.RGBD:
                prepare_sequence_dir(staged[job.key])
            chunks += [FrameChunk(job, a, b, staged[job.key]) for a, b in _split(job.n_frames, per_job)]
        render_in_processes(chunks, render_chunk, progress, n_proc)
        for job in jobs:
            write_sequence_index(job, staged[job.key])
            meta = {"agent_id": job.agent_id, "n_frames": job.n_frames, "scene": job.scene.name}
            cache.write_manifest(staged[job.key], job.key, meta)
            cache.commit(staged[job.key], cache.frames_root() / job.key)
    finally:
        for directory in staged.values():
            shutil.rmtree(directory, ignore_errors=True)  # a no-op for the committed ones


def _reusable(job: AgentJob, checksums: bool) -> bool:
    entry = cache.frames_root() / job.key
    if not entry.exists():
        return False
    try:
        cache.verify_entry(entry, job.key, checksums=checksums)
    except CacheError as exc:
        log.warning("discarding frame cache entry: %s; re-rendering agent %d", exc, job.agent_id)
        cache.discard(entry)
        return False
    return True


def record_world(
    world: WorldConfig,
    duration_s: float,
    seed: int,
    out_dir: Path | None = None,
    progress: bool = True,
    processes: int | None = None,
    scene_dir: Path | None = None,
    verify_checksums: bool = False,
) -> list[RecordedSequence]:
    """Make sure every agent's sequence is in the frame cache; one `RecordedSequence` per agent.

    `processes` caps the renderer processes (default: one per CPU; 1 renders in this process; agents
    are split into frame chunks when they do not divide evenly among the processes). Renderer
    processes are spawned, so a script calling this with more than one process needs the usual
    `if __name__ == "__main__":` guard. `out_dir`, if given, gets a symlink
    `agent<i>` to each cached sequence. `scene_dir` resolves a relative scene path (e.g. the scenario
    file's folder). A cached entry is checked by its manifest's file set, sizes and modification times
    (world/cache.py); `verify_checksums=True` hashes every file again (`slamsim record --verify`).
    """
    if out_dir is not None:
        check_link_targets(out_dir, list(range(len(world.robots))))
    scene = load_scene(world.scene, scene_dir)
    for agent_id, robot in enumerate(world.robots):
        clearance = path_clearance_m(scene, robot.waypoints_m, robot.loop)
        if clearance < ROBOT_RADIUS_M:
            log.warning(
                "agent %d's path comes within %.2f m of an obstacle in scene %s",
                agent_id,
                clearance,
                scene.name,
            )
    jobs = make_jobs(world, scene, duration_s, seed)
    cache.remove_stale()
    reused = {job.agent_id for job in jobs if _reusable(job, verify_checksums)}
    todo = [job for job in jobs if job.agent_id not in reused]
    if todo:
        scene_elements(scene)  # generate the textures once, before the renderer processes share them
        render_jobs(todo, progress, processes)
    results = [
        RecordedSequence(j.agent_id, cache.frames_root() / j.key, j.key, j.n_frames, j.agent_id in reused) for j in jobs
    ]
    for r in results:
        log.info("agent %d: %s (%d frames%s)", r.agent_id, r.path, r.n_frames, ", cached" if r.reused else "")
    if out_dir is not None:
        link_sequences(results, out_dir)
    return results


def check_link_targets(out_dir: Path, agent_ids: list[int]) -> None:
    """`out_dir` must be missing or a folder; an existing `agent<i>` in it may be replaced only if it
    is a symbolic link into the frame cache (an earlier `slamsim record --out`), never a user's file,
    folder or link elsewhere. Checked before rendering, and again before linking."""
    check_parent(out_dir)
    if (out_dir.exists() or out_dir.is_symlink()) and not out_dir.is_dir():
        raise ConfigError(f"{out_dir} exists and is not a folder; choose another --out")
    frames_root = cache.frames_root().resolve()
    for agent_id in agent_ids:
        link = out_dir / f"agent{agent_id}"
        if link.is_symlink() and not Path(os.readlink(link)).resolve().is_relative_to(frames_root):
            raise ConfigError(f"{link} is a link that slamsim did not make; remove it or choose another --out")
        if link.exists() and not link.is_symlink():
            raise ConfigError(f"{link} exists and is not a link; remove it or choose another --out")


def link_sequences(results: list[RecordedSequence], out_dir: Path) -> None:
    """Place `out_dir/agent<i>` symlinks to the cached sequences (replacing links of an earlier record)."""
    check_link_targets(out_dir, [r.agent_id for r in results])
    out_dir.mkdir(parents=True, exist_ok=True)
    for r in results:
        link = out_dir / f"agent{r.agent_id}"
        if link.is_symlink():
            link.unlink()
        link.symlink_to(r.path.resolve(), target_is_directory=True)
