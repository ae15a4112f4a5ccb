"""Rendering a robot's stereo camera: the rectified pair (left at the camera mount, right `baseline_m` along
the left camera's x axis), grey or colour, with its own noise per image, into the ASL layout
(`asl_writer`). A stereo camera has no depth sensor: the renderer's depth is not written."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from simulator.rng import component_rng
from simulator.world.asl_writer import frame_timestamp_ns, prepare_stereo_dir, write_stereo_frame, write_stereo_index
from simulator.world.config import CameraConfig
from simulator.world.noise import noisy_rgb
from simulator.world.render_pool import PROGRESS_EVERY
from simulator.world.renderer import RgbdRenderer

if TYPE_CHECKING:
    from simulator.world.recording import AgentJob


def right_offset_of(camera: CameraConfig) -> np.ndarray:
    pose = np.eye(4)
    pose[0, 3] = camera.stereo().baseline_m
    return pose


def _sensor_image(rgb: np.ndarray, camera: CameraConfig) -> np.ndarray:
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY) if camera.grey else rgb


def render_stereo_frames(
    job: AgentJob, poses: np.ndarray, start: int, stop: int, directory: Path, report: Callable[[int], None] | None
) -> None:
    """Render frames [start, stop) of `job` at the left camera's `poses` into `directory`."""
    camera = job.camera
    prepare_stereo_dir(directory)
    right_offset = right_offset_of(camera)
    intrinsics, samples = camera.intrinsics(), camera.samples_per_pixel()
    with RgbdRenderer(job.scene, intrinsics, camera.near_m, camera.far_m, samples) as renderer:
        for k in range(start, stop):
            images = []
            for side, pose in (("left", poses[k]), ("right", poses[k] @ right_offset)):
                rng = component_rng(job.seed, "world", job.agent_id, "rgb_noise", side, k)
                images.append(noisy_rgb(_sensor_image(renderer.render(pose).rgb, camera), job.rgb_noise, rng))
            write_stereo_frame(directory, frame_timestamp_ns(k, camera.rate_hz), images[0], images[1])
            done = k + 1 - start
            if report is not None and (done % PROGRESS_EVERY == 0 or k + 1 == stop):
                report(done)


def write_stereo_sequence_index(job: AgentJob, base_T_cam: np.ndarray, poses: np.ndarray, directory: Path) -> None:
    """The ASL index files of a fully rendered agent: the body is the robot base."""
    camera = job.camera
    stamps = [frame_timestamp_ns(k, camera.rate_hz) for k in range(job.n_frames)]
    world_T_body = poses @ np.linalg.inv(base_T_cam)
    write_stereo_index(directory, stamps, world_T_body, base_T_cam, camera.stereo(), camera.rate_hz,
                       f"{job.scene.name} agent {job.agent_id}")
