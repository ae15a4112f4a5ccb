"""Typed configuration of the rendered world: which scene, which robots on which paths, which camera.

The scenario schema embeds `world: WorldConfig`; `duration_s` and `seed` come from the scenario's top
level. Every model rejects unknown keys, and every number carries its unit in its name.
"""

from __future__ import annotations

import math
from enum import StrEnum
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

from simulator.camera import (
    EUROC_BASELINE_M,
    EUROC_CAM0,
    EUROC_RATE_HZ,
    TUM_DEPTH_FACTOR,
    CameraIntrinsics,
    CameraType,
    StereoCamera,
)

PositiveFloat = Annotated[float, Field(gt=0)]
Point2 = tuple[float, float]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class MountConfig(_Strict):
    """Where the camera sits on the robot base (base frame: x forward, y left, z up)."""

    height_m: float = Field(0.45, ge=0.0, le=3.0)  # [m] optical centre above the floor
    forward_m: float = 0.05  # [m] ahead of the base centre
    pitch_deg: float = Field(0.0, ge=-60.0, le=60.0)  # [deg] positive looks down


class CameraPreset(StrEnum):
    """Named cameras: `euroc` is EuRoC MAV's stereo VI-sensor (752x480 grey, 20 Hz, cam0's intrinsics
    without distortion, 0.110 m baseline)."""

    EUROC = "euroc"


_PRESETS: dict[CameraPreset, dict[str, Any]] = {
    CameraPreset.EUROC: {
        "type": CameraType.STEREO.value, "width": EUROC_CAM0.width, "height": EUROC_CAM0.height,
        "fx": EUROC_CAM0.fx, "fy": EUROC_CAM0.fy, "cx": EUROC_CAM0.cx, "cy": EUROC_CAM0.cy,
        "rate_hz": EUROC_RATE_HZ, "baseline_m": EUROC_BASELINE_M, "grey": True,
    },
}
_STEREO_ONLY = ("baseline_m", "grey")  # fields that mean nothing to an RGB-D camera
_STEREO_FIELDS = ("type", *_STEREO_ONLY, "preset")  # absent from an RGB-D camera's cache identity


class CameraConfig(_Strict):
    """Pinhole camera: RGB-D (colour + registered depth) or a rectified stereo pair (`type: stereo`, the right
    camera `baseline_m` along the left one's x axis; colour or `grey` images). Give either `hfov_deg` or all
    of fx, fy (cx, cy default to the centre); `preset: euroc` fills in EuRoC's stereo camera (any key given
    beside it wins)."""

    type: CameraType = CameraType.RGBD
    baseline_m: float | None = Field(None, gt=0.0, le=10.0)  # [m] stereo: left to right optical centre
    grey: bool = False  # stereo: 8-bit grey images (as EuRoC's) instead of colour
    # colour samples per pixel along each axis (renderer.RgbdRenderer); default 1 for RGB-D (as always),
    # 2 for stereo, whose sub-pixel disparities need the edges' partial coverage of pixels
    supersampling: int | None = Field(None, ge=1, le=4)
    preset: CameraPreset | None = None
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

    @model_validator(mode="before")
    @classmethod
    def _preset(cls, data: Any) -> Any:
        if not isinstance(data, dict) or data.get("preset") is None:
            return data
        try:
            preset = _PRESETS[CameraPreset(data["preset"])]
        except ValueError:
            return data  # the field's own validation names the bad value
        filled = dict(data)
        stereo = filled.get("type", preset["type"]) == CameraType.STEREO.value
        for key, value in preset.items():
            if key in _STEREO_ONLY and not stereo:
                continue
            if key in ("fx", "fy") and "hfov_deg" in filled:
                continue
            filled.setdefault(key, value)
        return filled

    @model_validator(mode="after")
    def _check(self) -> CameraConfig:
        if self.type is CameraType.STEREO and self.baseline_m is None:
            raise ValueError("a stereo camera needs baseline_m (or preset: euroc)")
        if self.type is CameraType.RGBD:
            given = [k for k in _STEREO_ONLY if getattr(self, k) not in (None, False)]  # defaults round-trip
            if given:
                raise ValueError(f"{', '.join(given)} applies to type: stereo only")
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

    def samples_per_pixel(self) -> int:
        if self.supersampling is not None:
            return self.supersampling
        return 2 if self.type is CameraType.STEREO else 1

    def stereo(self) -> StereoCamera:
        """The rectified pair of a stereo camera."""
        if self.type is not CameraType.STEREO or self.baseline_m is None:
            raise ValueError("not a stereo camera")
        return StereoCamera(self.intrinsics(), self.baseline_m)

    def cache_identity(self) -> dict[str, Any]:
        """What of the camera decides the rendered frames (a frame-cache key's part): an RGB-D camera's
        is what it has always been (no stereo fields), so existing cache entries stay valid."""
        exclude = set(_STEREO_FIELDS) if self.type is CameraType.RGBD else {"preset"}
        exclude |= {"supersampling"}
        identity = self.model_dump(mode="json", exclude=exclude)
        if self.samples_per_pixel() != 1:
            identity["supersampling"] = self.samples_per_pixel()
        return identity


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
    camera: CameraConfig | None = None  # this robot's sensor (default: the world's camera)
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
    camera: CameraConfig = CameraConfig()  # every robot's, unless it names its own
    depth_noise: DepthNoiseConfig = DepthNoiseConfig()
    rgb_noise: RgbNoiseConfig = RgbNoiseConfig()

    @model_validator(mode="after")
    def _one_mount(self) -> WorldConfig:
        # the cloud knows one robot geometry (system.spawn_frames.robot_geometry: the world camera's mount)
        for i, robot in enumerate(self.robots):
            if robot.camera is not None and robot.camera.mount != self.camera.mount:
                raise ValueError(f"robots[{i}].camera.mount must equal camera.mount (every robot has the same "
                                 "mount geometry)")
        return self

    def camera_of(self, agent_id: int) -> CameraConfig:
        """The camera robot `agent_id` carries."""
        own = self.robots[agent_id].camera
        return own if own is not None else self.camera
