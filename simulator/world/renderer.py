"""One pybullet client (DIRECT, TinyRenderer) holding a scene and rendering ideal RGB-D images.

Use one `RgbdRenderer` per process: pybullet clients are not shared across processes.

Why not EGL: pybullet's EGL plugin does load here (Mesa llvmpipe, software), but it ignores meshes
given as vertex arrays (it wants mesh files), samples pixels at their centres (TinyRenderer at their
corners, see `geometry`), returned depth up to 2.5 mm off at 3 m on an oblique wall (TinyRenderer:
< 0.05 mm; the check is 1 mm), and took 70 ms of CPU per 640x480 frame of the basic scene (36 ms of
it fixed read-back cost) against TinyRenderer's ~105 ms. The renderer's name is part of every
frame-cache key, should another one be added.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import cv2
import numpy as np
import pybullet as pb

from simulator.camera import CameraIntrinsics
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
    """The renderer whose pixels a frame cache entry holds."""
    return "tiny"


@dataclass
class RgbdImage:
    rgb: np.ndarray  # (H, W, 3) uint8, RGB order
    depth_m: np.ndarray  # (H, W) float64 z along the optical axis, inf where nothing was hit


def supersampled(intrinsics: CameraIntrinsics, factor: int) -> CameraIntrinsics:
    """The camera whose `factor` x `factor` pixel blocks average to `intrinsics`' pixels: pixel u of the coarse
    image covers fine pixels factor u .. factor u + factor - 1, centred at factor u + (factor - 1) / 2."""
    k = factor
    return CameraIntrinsics(intrinsics.fx * k, intrinsics.fy * k, intrinsics.cx * k + (k - 1) / 2,
                            intrinsics.cy * k + (k - 1) / 2, intrinsics.width * k, intrinsics.height * k,
                            intrinsics.depth_factor)


class RgbdRenderer:
    """Owns a pybullet DIRECT client with the scene loaded; `render(world_T_cam)` -> `RgbdImage`.

    TinyRenderer samples one point per pixel (no anti-aliasing): an edge's position is known to a whole
    pixel. With `supersampling` k > 1 the colour image is rendered at k x k samples per pixel and averaged
    (a sensor's pixel integrates the light over its area), which a stereo camera needs for sub-pixel
    disparities; the depth image is then the sample nearest each pixel's centre (k odd) or one of the four
    nearest (k even), never an average across an edge.
    """

    def __init__(
        self, spec: SceneSpec, intrinsics: CameraIntrinsics, near_m: float, far_m: float, supersampling: int = 1
    ) -> None:
        if supersampling < 1:
            raise ValueError(f"supersampling must be >= 1, got {supersampling}")
        self.intrinsics = intrinsics
        self.supersampling = supersampling
        self.near_m, self.far_m = near_m, far_m
        self.client = pb.connect(pb.DIRECT)
        self.scene: BuiltScene = build_scene(self.client, spec)
        self._sampled = supersampled(intrinsics, supersampling)
        self._projection = gl_projection_matrix(self._sampled, near_m, far_m)

    def render(self, world_T_cam: np.ndarray) -> RgbdImage:
        W, H = self._sampled.width, self._sampled.height
        _, _, rgba, depth, _ = pb.getCameraImage(
            W,
            H,
            viewMatrix=gl_view_matrix(world_T_cam),
            projectionMatrix=self._projection,
            renderer=pb.ER_TINY_RENDERER,
            flags=pb.ER_NO_SEGMENTATION_MASK,
            physicsClientId=self.client,
            **LIGHT,
        )
        rgb = cv2.cvtColor(np.asarray(rgba, dtype=np.uint8).reshape(H, W, 4), cv2.COLOR_RGBA2RGB)
        depth_buf = np.asarray(depth, dtype=np.float32).reshape(H, W)
        k = self.supersampling
        if k > 1:
            rgb = cv2.resize(rgb, (self.intrinsics.width, self.intrinsics.height), interpolation=cv2.INTER_AREA)
            depth_buf = np.ascontiguousarray(depth_buf[k // 2 :: k, k // 2 :: k])
        return RgbdImage(rgb, linearize_depth(depth_buf, self.near_m, self.far_m))

    def close(self) -> None:
        if pb.isConnected(self.client):
            pb.disconnect(self.client)

    def __enter__(self) -> RgbdRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
