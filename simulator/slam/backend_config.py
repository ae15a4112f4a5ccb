"""Settings of the cloud backend: loop closure, pose graph, occupancy grid and fusion (units in names)."""

from enum import StrEnum
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, model_validator


class RobustKernel(StrEnum):
    """How loop-closure factors are protected against wrong loops."""

    NONE = "none"  # plain Gaussian
    HUBER = "huber"
    CAUCHY = "cauchy"
    GNC = "gnc"  # Cauchy factors in iSAM2, graduated non-convexity (TLS) in the batch optimisation


class InformationSource(StrEnum):
    """Where a loop factor's information matrix comes from."""

    PNP = "pnp"  # J^T J / s^2 of a PnP between the two keyframes (loop_closure.pnp_information)
    FIXED = "fixed"  # diagonal, from loop_sigma_rot_rad and loop_sigma_trans_m


class Anchoring(StrEnum):
    """How an agent's odometry frame gets tied into the global frame (agent 0's)."""

    LOOP_CLOSURE = "loop_closure"  # by its first accepted inter-agent loop (nothing known in advance)
    KNOWN_INITIAL_POSES = "known_initial_poses"  # from the start poses given with the run (as Gazebo spawns)


class LoopBatch(StrEnum):
    """When an accepted loop makes the backend re-optimise the whole graph in batch (Levenberg-Marquardt)
    instead of handing it to iSAM2 with the keyframe's other factors. Anchoring an agent always does."""

    NEVER = "never"
    EVERY_LOOP = "every_loop"
    # only when a new loop corrects the estimate: its chi² under the current estimate, with the loop's own
    # information, is above the `loop_significance` quantile of the chi² law of its dimension
    SIGNIFICANT_LOOP = "significant_loop"


class VocabularySource(BaseModel):
    """Where the bag-of-words vocabulary comes from: a DBoW2 file, or a tree trained from sequences."""

    model_config = ConfigDict(extra="forbid")

    dbow2_path: Path | None = None  # DBoW2 YAML (optionally .gz), e.g. ORB-SLAM's or Kimera's vocabulary
    trained_path: Path | None = None  # a tree written by `slamsim vocab train` (.npz)
    branching: int = Field(10, ge=2, le=64)  # k of the k-majority tree when training
    depth: int = Field(5, ge=1, le=8)  # L, levels of the tree when training (up to k^L words)

    @model_validator(mode="after")
    def _one_source(self) -> "VocabularySource":
        if self.dbow2_path is not None and self.trained_path is not None:
            raise ValueError("give at most one of dbow2_path and trained_path")
        return self


class BackendConfig(BaseModel):
    """Everything the cloud backend does per keyframe; defaults suit TUM-like RGB-D at about 2 Hz."""

    model_config = ConfigDict(extra="forbid")

    anchoring: Anchoring = Anchoring.LOOP_CLOSURE

    # --- loop closure -------------------------------------------------------------------------
    loop_closure: bool = True
    inter_agent_loops: bool = True
    min_time_gap_s: float = Field(10.0, ge=0.0)  # same-agent candidates must be at least this old
    min_keyframe_gap: int = Field(20, ge=1)  # ... and at least this many keyframes back
    min_score: float = Field(0.05, ge=0.0, le=1.0)  # DBoW2 L1 score, in [0, 1]
    max_candidates: int = Field(3, ge=1)  # candidates geometrically verified per query
    lowe_ratio: float = Field(0.8, gt=0.0, le=1.0)  # descriptor ratio test
    max_hamming: int = Field(50, ge=0, le=256)  # reject matches farther than this (bits; ORB-SLAM's TH_LOW)
    match_level: int = Field(3, ge=0)  # match only under the same vocabulary node of this level; 0 = all
    min_inliers: int = Field(30, ge=4)  # PnP RANSAC inliers for an accepted loop
    ransac_iterations: int = Field(100, ge=1)
    ransac_reprojection_px: float = Field(3.0, gt=0.0)
    ransac_confidence: float = Field(0.99, gt=0.0, lt=1.0)
    min_depth_m: float = Field(0.1, ge=0.0)
    max_depth_m: float = Field(8.0, gt=0.0)

    # --- pose graph (eq. 4) -------------------------------------------------------------------
    robust_kernel: RobustKernel = RobustKernel.CAUCHY
    robust_kernel_width: float = Field(3.0, gt=0.0)  # in whitened units (sigmas); 3 survives tests
    # Odometry between consecutive keyframes, per axis. The edge VO's measured error there (RMS against the
    # groundtruth of rendered basic_2agents / basic_3agents runs) is 0.4-0.8 mrad (one axis of one agent
    # 2.8 mrad) and 2-7 mm; weaker odometry lets the PnP-weighted loops bend the trajectories (cloud APE
    # 0.0207 m instead of 0.0138 m on basic_3agents with the former 0.01 rad / 0.02 m).
    odom_sigma_rot_rad: float = Field(0.001, gt=0.0)
    odom_sigma_trans_m: float = Field(0.004, gt=0.0)
    loop_information: InformationSource = InformationSource.PNP  # the loop's own PnP, or the fixed sigmas
    loop_sigma_rot_rad: float = Field(0.02, gt=0.0)
    loop_sigma_trans_m: float = Field(0.05, gt=0.0)
    prior_sigma_rot_rad: float = Field(1e-4, gt=0.0)  # anchors an agent's first keyframe
    prior_sigma_trans_m: float = Field(1e-4, gt=0.0)
    segment_prior_sigma_rot_rad: float = Field(1.0, gt=0.0)  # weak prior on a new tracking segment
    segment_prior_sigma_trans_m: float = Field(10.0, gt=0.0)
    # covisibility edges: each keyframe registered against its last N predecessors (slam/covisibility.py)
    covisibility: bool = True
    covisibility_window: int = Field(6, ge=1, le=50)
    isam2_relinearize_threshold: float = Field(0.1, gt=0.0)
    batch_after_loop: LoopBatch = LoopBatch.SIGNIFICANT_LOOP
    loop_significance: float = Field(0.99, gt=0.0, lt=1.0)  # the chi² test's probability for significant_loop
    batch_max_iterations: int = Field(100, ge=1)
    batch_relative_error_tol: float = Field(1e-5, gt=0.0)
    # GNC-TLS: a loop is an inlier while its chi² is below this quantile of the chi² law of its dimension
    gnc_inlier_probability: float = Field(0.99, gt=0.0, lt=1.0)

    # --- occupancy grid (eq. 5-7) -------------------------------------------------------------
    resolution_m: float = Field(0.05, gt=0.0)
    z_min_m: float = 0.05  # height band in the odometry frame (z up) whose points become obstacles
    z_max_m: float = 1.5
    max_range_m: float = Field(4.0, gt=0.0)
    scan_row_stride: int = Field(2, ge=1)  # planar scan: every depth column, every stride-th row
    l_occ: float = Field(0.85, gt=0.0)  # log-odds increment of an occupied observation
    # log-odds increment of a free observation: p_miss 0.35, so two views of a cell (or one beside a
    # well-observed cell of another agent in the fused average) make it free on a saved map (p < 0.25)
    l_free: float = Field(-0.62, lt=0.0)
    l_prior: float = 0.0  # L_0 (p = 0.5)
    l_min: float = -2.0  # clamping bounds
    l_max: float = 3.5
    delta_m: float = Field(0.05, gt=0.0)  # eq. 7's measurement tolerance delta
    reconstruct_after_loop: bool = True  # loop-triggered re-projection of the grids
    reconstruct_min_shift_m: float = Field(0.025, ge=0.0)  # rebuild an agent's grid only if a keyframe moved
    reconstruct_min_rotation_rad: float = Field(0.005, ge=0.0)  # ... this far (or turned this much)

    # --- fusion (Algorithm 1) -----------------------------------------------------------------
    p_unknown: float = -1.0  # sentinel of a cell without observation in a probability grid

    # --- keyframe database --------------------------------------------------------------------
    store_images: bool = False  # keep RGB and depth of every keyframe (memory heavy, 2 MB each at VGA)

    vocabulary: VocabularySource = Field(default_factory=VocabularySource)
    seed: int = 0  # cv2 RANSAC seed

    @model_validator(mode="after")
    def _consistent(self) -> "BackendConfig":
        if self.z_max_m <= self.z_min_m:
            raise ValueError(f"z_max_m ({self.z_max_m}) must exceed z_min_m ({self.z_min_m})")
        if not self.l_min < self.l_prior < self.l_max:
            raise ValueError(f"need l_min < l_prior < l_max, got {self.l_min}, {self.l_prior}, {self.l_max}")
        if self.min_depth_m >= self.max_depth_m:
            raise ValueError("min_depth_m must be below max_depth_m")
        return self
