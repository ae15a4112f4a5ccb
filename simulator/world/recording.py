"""Record every agent's RGB-D stream once, into the content-addressed frame cache.

`record_world` resolves the scene, computes one cache key per agent (scene, robot path, camera,
noise, seed, frame count, code versions), reuses entries whose manifest verifies, and renders the
rest in parallel processes (one pybullet DIRECT client each) under a rich progress bar. A corrupt
or partial entry is logged, discarded and rendered again, never used.
"""

from __future__ import annotations

import logging
import math
import multiprocessing as mp
import os
import queue
import shutil
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from simulator.errors import CacheError, ConfigError
from simulator.rng import component_rng
from simulator.world import cache
from simulator.world.clearance import ROBOT_RADIUS_M, path_clearance_m
from simulator.world.config import CameraConfig, DepthNoiseConfig, RgbNoiseConfig, RobotConfig, WorldConfig
from simulator.world.geometry import mount_transform, planar_pose
from simulator.world.noise import noisy_depth, noisy_rgb, quantize_depth
from simulator.world.renderer import RgbdRenderer, renderer_name
from simulator.world.robot import simulate
from simulator.world.scene_build import scene_elements
from simulator.world.scene_spec import SceneSpec, load_scene
from simulator.world.sequence_writer import SequenceWriter, frame_timestamp
from simulator.world.textures import TEXTURE_VERSION

log = logging.getLogger(__name__)

FRAMES_VERSION = 1  # bump when rendering, kinematics, noise or file layout change what gets written
PROGRESS_EVERY = 10  # frames between progress reports from a renderer process


@dataclass(frozen=True)
class RecordedSequence:
    agent_id: int
    path: Path  # the cached TUM RGB-D layout folder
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
    camera: CameraConfig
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
    n_frames = frame_count(duration_s, world.camera.rate_hz)
    jobs = []
    for agent_id, robot in enumerate(world.robots):
        payload: dict[str, Any] = {
            "frames_version": FRAMES_VERSION,
            "texture_version": TEXTURE_VERSION,
            "renderer": renderer_name(),
            "scene": scene.model_dump(mode="json"),
            "robot": robot.model_dump(mode="json"),
            "camera": world.camera.model_dump(mode="json"),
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
                world.camera,
                world.depth_noise,
                world.rgb_noise,
                int(seed),
                n_frames,
            )
        )
    return jobs


def render_sequence(job: AgentJob, directory: Path, report: Callable[[int], None] | None = None) -> int:
    """Render job's frames into `directory` (TUM RGB-D layout); returns the number of frames."""
    intr = job.camera.intrinsics()
    base_T_cam, poses = camera_poses(job.robot, job.camera, job.n_frames)
    title = f"{job.scene.name} agent {job.agent_id}"
    writer = SequenceWriter(directory, intr, base_T_cam, title)
    with RgbdRenderer(job.scene, intr, job.camera.near_m, job.camera.far_m) as renderer:
        for k, world_T_cam in enumerate(poses):
            image = renderer.render(world_T_cam)
            depth_rng = component_rng(job.seed, "world", job.agent_id, "depth_noise", k)
            rgb_rng = component_rng(job.seed, "world", job.agent_id, "rgb_noise", k)
            depth = quantize_depth(noisy_depth(image.depth_m, job.depth_noise, depth_rng), intr.depth_factor)
            writer.add(
                frame_timestamp(k, job.camera.rate_hz),
                noisy_rgb(image.rgb, job.rgb_noise, rgb_rng),
                depth,
                world_T_cam,
            )
            if report is not None and ((k + 1) % PROGRESS_EVERY == 0 or k + 1 == job.n_frames):
                report(k + 1)
    return writer.finish()


def render_job(job: AgentJob, report: Callable[[int], None] | None = None) -> int:
    """Render one agent into a staging folder, seal it with its manifest and commit it under its key."""
    staged = cache.staging_dir(job.key)
    try:
        n = render_sequence(job, staged, report)
        cache.write_manifest(
            staged, job.key, {"agent_id": job.agent_id, "n_frames": n, "scene": job.scene.name}
        )
        cache.commit(staged, cache.frames_root() / job.key)
    except BaseException:
        shutil.rmtree(staged, ignore_errors=True)
        raise
    return n


_progress_queue: Any = None


def _init_worker(progress_queue: Any) -> None:
    global _progress_queue
    _progress_queue = progress_queue


def _worker(job: AgentJob) -> int:
    q = _progress_queue
    return render_job(job, (lambda done: q.put((job.agent_id, done))) if q is not None else None)


def _reusable(job: AgentJob) -> bool:
    entry = cache.frames_root() / job.key
    if not entry.exists():
        return False
    try:
        cache.verify_entry(entry, job.key)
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
) -> list[RecordedSequence]:
    """Make sure every agent's sequence is in the frame cache; one `RecordedSequence` per agent.

    `processes` caps the renderer processes (default: one per CPU, at most one per agent; 1 renders
    in this process). Renderer processes are spawned, so a script calling this with more than one
    process needs the usual `if __name__ == "__main__":` guard. `out_dir`, if given, gets a symlink
    `agent<i>` to each cached sequence. `scene_dir` resolves a relative scene path (e.g. the scenario
    file's folder).
    """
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
    reused = {job.agent_id for job in jobs if _reusable(job)}
    todo = [job for job in jobs if job.agent_id not in reused]
    if todo:
        scene_elements(scene)  # generate the textures once, before the renderer processes share them
        _render_all(todo, progress, processes)
    results = [
        RecordedSequence(j.agent_id, cache.frames_root() / j.key, j.key, j.n_frames, j.agent_id in reused)
        for j in jobs
    ]
    for r in results:
        log.info("agent %d: %s (%d frames%s)", r.agent_id, r.path, r.n_frames, ", cached" if r.reused else "")
    if out_dir is not None:
        link_sequences(results, out_dir)
    return results


def _render_all(jobs: list[AgentJob], progress: bool, processes: int | None) -> None:
    n_proc = max(1, min(processes or os.cpu_count() or 1, len(jobs)))
    if mp.current_process().daemon:
        n_proc = 1  # a daemonic worker (e.g. of a process pool) may not start children
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        disable=not progress,
    ) as bar:
        tasks = {j.agent_id: bar.add_task(f"agent {j.agent_id}", total=j.n_frames) for j in jobs}

        def update(agent_id: int, done: int) -> None:
            bar.update(tasks[agent_id], completed=done)

        if n_proc == 1:
            for job in jobs:
                render_job(job, lambda done, a=job.agent_id: update(a, done))  # type: ignore[misc]
            return
        ctx = mp.get_context("spawn")
        progress_queue = ctx.Queue()
        with ProcessPoolExecutor(
            n_proc, mp_context=ctx, initializer=_init_worker, initargs=(progress_queue,)
        ) as pool:
            pending: set[Future[int]] = {pool.submit(_worker, job) for job in jobs}
            while pending:
                finished, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                _drain(progress_queue, update)
                for fut in finished:
                    fut.result()  # re-raise a renderer's error here
            _drain(progress_queue, update)


def _drain(progress_queue: Any, update: Callable[[int, int], None]) -> None:
    while True:
        try:
            agent_id, done = progress_queue.get_nowait()
        except queue.Empty:
            return
        update(agent_id, done)


def link_sequences(results: list[RecordedSequence], out_dir: Path) -> None:
    """Place `out_dir/agent<i>` symlinks to the cached sequences (replacing older links)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    for r in results:
        link = out_dir / f"agent{r.agent_id}"
        if link.is_symlink():
            link.unlink()
        elif link.exists():
            raise ConfigError(f"{link} exists and is not a link; remove it or choose another --out")
        link.symlink_to(r.path.resolve(), target_is_directory=True)
