"""Config models of the system layer: the synthetic keyframe source, edge memory, the cloud."""

from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any, Protocol

from pydantic import Field, model_validator

from simulator.config_types import (
    MAX_DURATION_S,
    MAX_RATE_HZ,
    Count,
    DelayMs,
    Megabytes,
    NonNegativeMegabytes,
    Probability,
    SpeedFactor,
    StrictModel,
    in_range,
)

# The network's config models are part of the system's spec (SystemSpec.link, .protocol): the layers
# above take them from here, and so depend on the system layer only (pyproject.toml's import contracts).
from simulator.net.config import (  # noqa: F401  (re-exported)
    GilbertElliottLoss,
    LinkConfig,
    NetworkConfig,
    NoLoss,
    ProtocolConfig,
    TimeoutMode,
    Transport,
)
from simulator.slam.backend_config import BackendConfig
from simulator.slam.frontend_config import FrontendConfig
from simulator.system.compute import Scheduling
from simulator.world.config import WorldConfig


class SourceKind(StrEnum):
    """Where an agent's keyframes come from."""

    SYNTHETIC = "synthetic"  # link-only: keyframes of a given rate and size feed the protocol
    WORLD = "world"  # frames rendered from the scenario's world, through the real frontend
    TUM = "tum"  # real TUM RGB-D sequences, one per agent
    EUROC = "euroc"  # real EuRoC MAV stereo sequences (ASL layout), one per agent


class Arrival(StrEnum):
    PERIODIC = "periodic"
    POISSON = "poisson"


class SizeDistribution(StrEnum):
    CONSTANT = "constant"
    NORMAL = "normal"
    LOGNORMAL = "lognormal"  # with the given mean and standard deviation


class SyntheticSourceConfig(StrictModel):
    """Keyframe arrivals for link-only runs (paper baseline: about 1.9 Hz and 0.50 MB)."""

    arrival: Arrival = Arrival.PERIODIC
    rate_hz: Annotated[float, in_range(1e-6, MAX_RATE_HZ, unit="Hz")] = 1.9
    size_distribution: SizeDistribution = SizeDistribution.CONSTANT
    # 1 byte to 10 GB: sizes are int64 bytes, and a lognormal tail must stay inside them
    mean_size_mb: Annotated[float, in_range(1e-6, 1e4, unit="MB")] = 0.50
    std_size_mb: Annotated[float, in_range(0, 1e4, unit="MB")] = 0.0
    random_phase: bool = True  # periodic agents start at a random offset within one period


class MemoryConfig(StrictModel):
    """Eq. 1: M_edge(t) = M_0 + W * m_win + Q_t * m_kf (m_kf from the real bytes held)."""

    base_mb: NonNegativeMegabytes = 120.0  # M_0
    window_keyframes: Annotated[int, in_range(1, 10**6)] = 10  # W (synthetic mode; the frontend's own W otherwise)
    # m_win (synthetic): 1000 points x (12 B xyz + 32 B ORB)
    window_keyframe_kb: Annotated[float, in_range(0, 1e6, unit="kB")] = 44.0
    budget_mb: Megabytes | None = None  # the edge's memory budget; None = unlimited


class AckOrder(StrEnum):
    """When the cloud acknowledges a keyframe."""

    AFTER_INSERT = "after_insert"  # a server: decode + insert + ACK workers, ahead of the backend's work
    AFTER_BACKEND = "after_backend"  # one thread per keyframe in arrival order (decode, insert, ACK,
    # backend): an ACK waits for the backend work of every keyframe that arrived before it


class CloudConfig(StrictModel):
    """The cloud server. Its cores are shared by all agents' work: `ingest_workers` threads decode and
    insert arriving keyframes and send the ACKs; one backend thread runs loop closure, the graph and
    the maps one keyframe at a time (they are shared state). With `scheduling: priority` the ingest
    threads get cores before the backend thread."""

    ack_delay_ms: DelayMs = 0.0  # link-only mode: time from arrival to ACK
    cores: Annotated[int, in_range(1, 100_000)] = 8
    speed: SpeedFactor = 1.0  # relative to the calibration host
    ingest_workers: Annotated[int, in_range(1, 100_000)] = 2
    ack_order: AckOrder = AckOrder.AFTER_INSERT
    scheduling: Scheduling = Scheduling.PRIORITY


class FramePolicy(StrEnum):
    """What the camera does when the tracker's input queue is full (a ROS subscriber's queue)."""

    DROP_OLDEST = "drop_oldest"  # the oldest waiting frame is skipped (a robot in real time)
    DROP_NEWEST = "drop_newest"  # the arriving frame is skipped
    BLOCK = "block"  # the camera waits (a recording played back): every frame is tracked, later


class FrameQueueConfig(StrictModel):
    size: Count | None = 1  # frames waiting for the tracker (besides the one it tracks); null = no limit
    policy: FramePolicy = FramePolicy.DROP_OLDEST


class TrackingFailureConfig(StrictModel):
    """When an edge trajectory counts as failed (the paper's "Fail"): tracking lost over more than
    `max_lost_share` of the run's time, or fewer than `min_keyframes` keyframes made."""

    max_lost_share: Probability = 0.3
    min_keyframes: Annotated[int, in_range(0, 10**9)] = 3


class EdgeConfig(StrictModel):
    """Each agent's onboard computer. In local mode the backend shares these cores with tracking.
    `speed` is relative to the calibration host: 0.5 does each piece of work in twice its time there."""

    cores: Annotated[int, in_range(1, 100_000)] = 2
    speed: SpeedFactor = 1.0  # relative to the calibration host (e.g. 0.3 for an embedded board)
    scheduling: Scheduling = Scheduling.FAIR  # priority: tracking preempts encoding and the backend
    frame_queue: FrameQueueConfig = Field(default_factory=FrameQueueConfig)
    tracking_failure: TrackingFailureConfig = Field(default_factory=TrackingFailureConfig)


class Mode(StrEnum):
    CLOUD_EDGE = "cloud_edge"  # tracking on the edge, backend in the cloud, keyframes over the links
    LOCAL = "local"  # the whole pipeline on the edge device (the paper's single-device baseline)


class TimingConfig(StrictModel):
    """How compute time is charged. `timing: model` (the default) or `timing: {model: PATH}`: the
    calibrated cost model, deterministic (PATH: a calibration file, default the packaged one);
    `timing: measured`: the CPU time the real code took here (not reproducible run to run)."""

    model: Path | None = None
    measured: bool = False

    @model_validator(mode="before")
    @classmethod
    def _shorthand(cls, value: Any) -> Any:
        if value == "model":
            return {}
        if value == "measured":
            return {"measured": True}
        if isinstance(value, str):
            raise ValueError("must be model, measured or {model: PATH}")
        return value

    @model_validator(mode="after")
    def _one_source(self) -> "TimingConfig":
        if self.measured and self.model is not None:
            raise ValueError("gives both measured and a model file")
        return self


class RobotReplayConfig(StrictModel):
    """`agents` other than the number of `world.robots` (a load test): agent k drives robot (k mod R)'s
    recording, its camera starting `stagger_s` x (k // R) later, so the copies of a robot pass each
    place one after another."""

    stagger_s: Annotated[float, in_range(0, MAX_DURATION_S, unit="s")] = 0.0


class TumSourceConfig(StrictModel):
    """Real TUM RGB-D sequences, one per agent (directories in the TUM layout)."""

    sequences: list[Path] = Field(min_length=1)


class EurocSourceConfig(StrictModel):
    """Real EuRoC MAV stereo sequences, one per agent (directories in the ASL layout: `mav0/cam0`, `cam1`)."""

    sequences: list[Path] = Field(min_length=1)


class OutputConfig(StrictModel):
    # link state sampling (Q_t is recorded at every change)
    timeseries_interval_s: Annotated[float, in_range(1e-3, MAX_DURATION_S, unit="s")] = 1.0
    write_messages: bool = True


class SystemSpec(Protocol):
    """What the system layer reads of a scenario (the experiment layer's `Scenario` satisfies it):
    the one argument of both runners (link_only.run_link_only, slam_run.run_slam_system)."""

    name: str
    seed: int
    duration_s: float
    drain_s: float
    agents: int
    source: SourceKind
    synthetic: SyntheticSourceConfig
    robot_replay: RobotReplayConfig | None
    mode: Mode
    timing: TimingConfig
    edge: EdgeConfig
    cloud: CloudConfig
    memory: MemoryConfig
    output: OutputConfig
    link: NetworkConfig
    protocol: ProtocolConfig
    frontend: FrontendConfig
    backend: BackendConfig
    world: WorldConfig | None
    tum: TumSourceConfig | None
    euroc: EurocSourceConfig | None
