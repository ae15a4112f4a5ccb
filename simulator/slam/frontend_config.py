"""Settings of the edge frontend (tracking, keyframe selection, keyframe packets), units in the names."""

from __future__ import annotations

from enum import StrEnum

from pydantic import BaseModel, ConfigDict, Field, model_validator


class Codec(StrEnum):
    """Keyframe packet compression (the paper uses zlib)."""

    ZLIB = "zlib"
    ZSTD = "zstd"
    LZ4 = "lz4"
    NONE = "none"


class DepthEncoding(StrEnum):
    """How the packet stores depth: float32 metres (paper-like size) or uint16 millimetres."""

    FLOAT32_M = "float32_m"
    UINT16_MM = "uint16_mm"


class FrontendConfig(BaseModel):
    """Edge frontend parameters. Defaults suit 640x480 RGB-D at 10-30 Hz."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    # --- features ---
    n_features: int = Field(1000, ge=50, le=20000)  # ORB features kept per frame (N_feat of eq. 2)
    orb_levels: int = Field(8, ge=1, le=16)  # pyramid levels
    orb_scale_factor: float = Field(1.2, gt=1.0, le=2.0)  # pyramid scale step
    orb_fast_threshold: int = Field(20, ge=1, le=255)  # FAST threshold [grey levels]
    orb_min_fast_threshold: int = Field(7, ge=1, le=255)  # retry threshold when < n_features / 2 are found
    grid_cols: int = Field(8, ge=1, le=64)  # bucketing grid so features spread over the image
    grid_rows: int = Field(6, ge=1, le=64)
    # restrict detection to pixels with depth when at least this share of FAST corners lacks depth
    # (0 = always, > 1 = never)
    depth_mask_share: float = Field(0.5, ge=0.0)
    min_depth_m: float = Field(0.1, gt=0.0)  # valid depth range for map points
    max_depth_m: float = Field(8.0, gt=0.0)
    depth_patch_radius_px: int = Field(2, ge=0, le=10)  # depth must be consistent in this neighbourhood
    depth_patch_max_inv_residual: float = Field(0.01, gt=0.0)  # max deviation of 1/z from a plane [1/m]

    # --- sliding-window local map and keyframe selection (eq. 1-3) ---
    window_keyframes: int = Field(5, ge=1, le=200)  # W: keyframes whose map points form the local map
    # local bundle adjustment of the window's poses and points at each keyframe (slam/window_ba.py); off: on
    # the real TUM frames here it doubled the per-frame RPE (README "Accuracy against references", issue 15)
    local_ba: bool = False
    # virtual baseline of its depth residual, stiffer than tracking's: at 0.08 m the points drift along their
    # rays (rendered basic agent 0: APE 0.0086 -> 0.097 m)
    local_ba_depth_baseline_m: float = Field(0.5, gt=0.0)
    local_ba_fixed_keyframes: int = Field(1, ge=1, le=199)  # oldest window keyframes held fixed (the gauge)
    local_ba_rounds: int = Field(2, ge=1, le=10)  # outlier re-classification rounds
    local_ba_iterations: int = Field(10, ge=1, le=100)  # Levenberg-Marquardt iterations per round
    kf_translation_m: float = Field(0.10, gt=0.0)  # Δd_th: translation since the last keyframe [m]
    kf_rotation_deg: float = Field(10.0, gt=0.0)  # Δθ_th: rotation since the last keyframe [deg]
    tau_track: float = Field(0.25, ge=0.0, le=1.0)  # τ_track: inlier ratio below which a keyframe is made

    # --- matching ---
    match_radius_px: float = Field(10.0, gt=0.0)  # guided search radius around the predicted projection
    match_max_hamming: int = Field(64, ge=0, le=256)  # accept a descriptor match up to this distance [bits]
    match_ratio: float = Field(0.9, gt=0.0, le=1.0)  # best / second-best distance (guided search)
    bf_ratio: float = Field(0.8, gt=0.0, le=1.0)  # Lowe ratio for brute-force matching
    min_guided_matches: int = Field(60, ge=4)  # below this, fall back to brute-force matching
    second_pass_radius_px: float = Field(0.0, ge=0.0)  # re-search around the RANSAC pose (0 = off)

    # the rolling-shutter correction takes the camera's motion rate smoothed over this time constant [s]: a
    # one-frame difference of two tracked poses carries both poses' noise, and at the Kinect's readout the
    # correction moves edge rows by half a frame's motion, so that noise became per-frame jitter (0 = the last
    # frame's motion alone; README "Accuracy against references")
    rolling_shutter_velocity_time_s: float = Field(0.05, ge=0.0)

    # --- pose estimation ---
    ransac_iterations: int = Field(100, ge=1)  # PnP RANSAC iteration cap (tracking)
    reloc_ransac_iterations: int = Field(300, ge=1)  # PnP RANSAC iteration cap (relocalization)
    ransac_reprojection_px: float = Field(4.0, gt=0.0)  # RANSAC inlier threshold [px]
    ransac_confidence: float = Field(0.99, gt=0.0, lt=1.0)
    refine_rounds: int = Field(3, ge=1, le=10)  # robust refinement rounds (inliers re-classified)
    refine_iterations: int = Field(8, ge=1, le=50)  # Gauss-Newton iterations per round
    depth_baseline_m: float = Field(0.08, ge=0.0)  # virtual stereo baseline weighting depth residuals
    min_inliers: int = Field(20, ge=4)  # fewer inliers than this = tracking lost
    max_frame_translation_m: float = Field(0.5, gt=0.0)  # larger jump between frames = tracking lost
    max_lost_frames: int = Field(3, ge=0)  # lost frames (with features) before a new segment starts
    rng_seed: int = 0  # seeds OpenCV's RANSAC RNG (cv2.setRNGSeed) before each solve

    # --- keyframe packets ---
    codec: Codec = Codec.ZLIB
    level: int = Field(6, ge=0, le=22)  # codec level (zlib 0-9, zstd 1-22, lz4 0-16)
    depth_encoding: DepthEncoding = DepthEncoding.FLOAT32_M

    @model_validator(mode="after")
    def _check(self) -> FrontendConfig:
        if self.max_depth_m <= self.min_depth_m:
            raise ValueError(f"max_depth_m ({self.max_depth_m}) must exceed min_depth_m ({self.min_depth_m})")
        limits = {Codec.ZLIB: (0, 9), Codec.ZSTD: (1, 22), Codec.LZ4: (0, 16), Codec.NONE: (0, 22)}
        lo, hi = limits[self.codec]
        if not lo <= self.level <= hi:
            raise ValueError(f"level for codec {self.codec.value} must be in [{lo}, {hi}], got {self.level}")
        return self
