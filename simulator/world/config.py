"""Typed configuration of the rendered world: which scene, which robots on which paths, which camera.

The scenario schema embeds `world: WorldConfig`; `duration_s` and `seed` come from the scenario's top
level. Every model rejects unknown keys, and every number carries its unit in its name.
"""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, model_validator

from simulator.camera import TUM_DEPTH_FACTOR, CameraIntrinsics

PositiveFloat = Annotated[float, Field(gt=0)]
Point2 = tuple[float, float]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class MountConfig(_Strict):
    """Where the camera sits on the robot base (base frame: x forward, y left, z up)."""

    height_m: float = Field(0.45, ge=0.0, le=3.0)  # [m] optical centre above the floor
    forward_m: float = 0.05  # [m] ahead of the base centre
    pitch_deg: float = Field(0.0, ge=-60.0, le=60.0)  # [deg] positive looks down


class CameraConfig(_Strict):
    """Pinhole RGB-D camera. Give either `hfov_deg` or all of fx, fy (cx, cy default to the centre)."""

    width: int = Field(640, ge=16, le=4096)  # [px]
    height: int = Field(480, ge=16, le=4096)  # [px]
    hfov_deg: float | None = Field(None, gt=1.0, lt=179.0)  # [deg] horizontal field of view
    fx: float | None = Field(None, gt=0)  # [px]
    fy: float | None = Field(None, gt=0)  # [px]
    cx: float | None = None  # [px] default (width - 1) / 2
    cy: float | None = None  # [px] default (height - 1) / 2
    rate_hz: float = Field(10.0, gt=0, le=120.0)  # [Hz] frame rate
    near_m: float = Field(0.05, gt=0)  # [m] renderer clip planes (not the sensor range)
    far_m: float = Field(100.0, gt=0)  # [m] keep beyond the scene's diagonal
    mount: MountConfig = MountConfig()

    @model_validator(mode="after")
    def _check(self) -> CameraConfig:
        if self.hfov_deg is not None and (self.fx is not None or self.fy is not None):
            raise ValueError("give either hfov_deg or fx/fy, not both")
        if (self.fx is None) != (self.fy is None):
            raise ValueError("fx and fy must be given together")
        if self.far_m <= self.near_m:
            raise ValueError(f"far_m ({self.far_m}) must exceed near_m ({self.near_m})")
        return self

    def intrinsics(self) -> CameraIntrinsics:
        """The resolved intrinsics (default: TUM's 525 px focal length at 640 px width, scaled)."""
        if self.fx is not None and self.fy is not None:
            fx, fy = self.fx, self.fy
        elif self.hfov_deg is not None:
            fx = fy = self.width / 2.0 / math.tan(math.radians(self.hfov_deg) / 2.0)
        else:
            fx = fy = 525.0 * self.width / 640.0
        cx = self.cx if self.cx is not None else (self.width - 1) / 2.0
        cy = self.cy if self.cy is not None else (self.height - 1) / 2.0
        return CameraIntrinsics(fx, fy, cx, cy, self.width, self.height, TUM_DEPTH_FACTOR)


class DepthNoiseConfig(_Strict):
    """Kinect-like depth: sigma = k_per_m * z^2 (Khoshelham & Elberink 2012: ~1.4e-3), range-gated."""

    enabled: bool = True
    k_per_m: float = Field(1.4e-3, ge=0.0)  # [1/m] sigma [m] = k_per_m * z[m]^2
    min_range_m: float = Field(0.3, ge=0.0)  # [m] closer -> 0 (no reading)
    max_range_m: float = Field(8.0, gt=0.0)  # [m] farther -> 0 (no reading)

    @model_validator(mode="after")
    def _check(self) -> DepthNoiseConfig:
        if self.max_range_m <= self.min_range_m:
            raise ValueError(f"max_range_m ({self.max_range_m}) must exceed min_range_m ({self.min_range_m})")
        return self


class RgbNoiseConfig(_Strict):
    """Additive Gaussian noise on the 8-bit colour channels (off by default)."""

    enabled: bool = False
    sigma: float = Field(2.0, ge=0.0, le=64.0)  # [intensity levels of 255]


class RobotConfig(_Strict):
    """A TurtleBot-like differential-drive robot following waypoints (turn in place, then drive).

    The robot starts at the first waypoint facing `start_yaw_deg` (default: towards the second one).
    With `loop`, it returns to the first waypoint and repeats the path until the recording ends;
    otherwise it stops at the last waypoint.
    """

    name: str | None = None
    waypoints_m: list[Point2] = Field(min_length=2)  # [m] (x, y) in the world frame
    loop: bool = True
    start_yaw_deg: float | None = None  # [deg] default: facing the second waypoint
    speed_mps: PositiveFloat = 0.3  # [m/s] top linear speed (TurtleBot 3 Waffle: 0.26)
    turn_rate_dps: PositiveFloat = 30.0  # [deg/s] top angular speed
    accel_mps2: PositiveFloat = 0.5  # [m/s^2]
    turn_accel_dps2: PositiveFloat = 90.0  # [deg/s^2]

    @model_validator(mode="after")
    def _check(self) -> RobotConfig:
        for a, b in zip(self.waypoints_m, self.waypoints_m[1:], strict=False):
            if math.dist(a, b) < 0.05:
                raise ValueError(f"consecutive waypoints {a} and {b} are closer than 0.05 m")
        return self


class WorldConfig(_Strict):
    """The rendered world of one scenario: scene, robots (one per agent), camera and sensor noise."""

    scene: str  # a name under scenarios/worlds/ (e.g. "basic") or a path to a scene YAML
    robots: list[RobotConfig] = Field(min_length=1)
    camera: CameraConfig = CameraConfig()
    depth_noise: DepthNoiseConfig = DepthNoiseConfig()
    rgb_noise: RgbNoiseConfig = RgbNoiseConfig()
