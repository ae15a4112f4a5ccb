"""One pybullet client (DIRECT, TinyRenderer) holding a scene and rendering ideal RGB-D images.

Use one `RgbdRenderer` per process: pybullet clients are not shared across processes. The hardware
EGL renderer is used only when asked for (`SLAMSIM_EGL=1`) and its plugin loads; its pixels differ
from TinyRenderer's, so the renderer's name is part of every frame-cache key.
"""

from __future__ import annotations

import importlib.util
import logging
import os
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from simulator.slam.camera import CameraIntrinsics
from simulator.world.geometry import gl_projection_matrix, gl_view_matrix, linearize_depth
from simulator.world.scene_build import BuiltScene, build_scene
from simulator.world.scene_spec import SceneSpec

log = logging.getLogger(__name__)

# Shading: fixed light, no specular term, so a surface looks the same from every viewpoint.
LIGHT = {
    "lightDirection": [0.35, 0.55, 1.0],
    "lightColor": [1.0, 1.0, 1.0],
    "lightAmbientCoeff": 0.65,
    "lightDiffuseCoeff": 0.4,
    "lightSpecularCoeff": 0.0,
    "shadow": 0,
}


def renderer_name() -> str:
    """'egl' when the user asked for EGL (and its plugin exists), else 'tiny'."""
    if os.environ.get("SLAMSIM_EGL") == "1" and importlib.util.find_spec("eglRenderer") is not None:
        return "egl"
    return "tiny"


@dataclass
class RgbdImage:
    rgb: np.ndarray  # (H, W, 3) uint8, RGB order
    depth_m: np.ndarray  # (H, W) float64 z along the optical axis, inf where nothing was hit


class RgbdRenderer:
    """Owns a pybullet DIRECT client with the scene loaded; `render(world_T_cam)` -> `RgbdImage`."""

    def __init__(self, spec: SceneSpec, intrinsics: CameraIntrinsics, near_m: float, far_m: float) -> None:
        self.intrinsics = intrinsics
        self.near_m, self.far_m = near_m, far_m
        self.client = pb.connect(pb.DIRECT)
        self._renderer = pb.ER_TINY_RENDERER
        if renderer_name() == "egl":
            self._load_egl()
        self.scene: BuiltScene = build_scene(self.client, spec)
        self._projection = gl_projection_matrix(intrinsics, near_m, far_m)

    def _load_egl(self) -> None:
        spec = importlib.util.find_spec("eglRenderer")
        filename = spec.origin if spec is not None else None
        if filename and pb.loadPlugin(filename, "_eglRendererPlugin", physicsClientId=self.client) >= 0:
            self._renderer = pb.ER_BULLET_HARDWARE_OPENGL
            log.info("using the EGL renderer")
        else:
            log.warning("EGL plugin did not load; using TinyRenderer")

    def render(self, world_T_cam: np.ndarray) -> RgbdImage:
        W, H = self.intrinsics.width, self.intrinsics.height
        _, _, rgba, depth, _ = pb.getCameraImage(
            W,
            H,
            viewMatrix=gl_view_matrix(world_T_cam),
            projectionMatrix=self._projection,
            renderer=self._renderer,
            flags=pb.ER_NO_SEGMENTATION_MASK,
            physicsClientId=self.client,
            **LIGHT,
        )
        rgb = np.ascontiguousarray(np.asarray(rgba, dtype=np.uint8).reshape(H, W, 4)[:, :, :3])
        depth_buf = np.asarray(depth, dtype=np.float32).reshape(H, W)
        return RgbdImage(rgb, linearize_depth(depth_buf, self.near_m, self.far_m))

    def close(self) -> None:
        if pb.isConnected(self.client):
            pb.disconnect(self.client)

    def __enter__(self) -> RgbdRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
