"""What a run produced, as plain data: per agent its keyframe records, Q_t trace and counters; per
link direction its counters; the sampled link state; how the run ended; and, for SLAM runs, the
SLAM metrics. Both runners (link_only.run_link_only, slam_run.run_slam_system) return a `SimOutcome`;
the experiment layer reads only this (and the net types re-exported here), never the simulation.
"""

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from simulator.net.link import FATE_NAMES, Fate, LinkStats
from simulator.net.records import DropReason, InboxStats, RecordStatus, UploaderStats, UploadRecord

__all__ = [
    "FATE_NAMES",
    "AgentOutcome",
    "ComputeSeries",
    "DropReason",
    "Fate",
    "InboxStats",
    "LinkOutcome",
    "LinkTrace",
    "QueueStep",
    "RecordStatus",
    "RunStatus",
    "SimOutcome",
    "UploadRecord",
    "UploaderStats",
]

QueueStep = tuple[float, int, int, int]  # (t_s, q, queue_bytes, fixed_bytes): M_edge = fixed + queue bytes


class RunStatus(StrEnum):
    COMPLETED = "completed"
    CRASHED = "crashed"  # e.g. out of memory (local mode past memory.budget_mb)


@dataclass
class LinkTrace:
    """The uplinks' state, sampled every `output.timeseries_interval_s`."""

    t_s: list[float] = field(default_factory=list)
    link: list[str] = field(default_factory=list)
    backlog_bytes: list[float] = field(default_factory=list)
    backlog_packets: list[int] = field(default_factory=list)
    off: list[bool] = field(default_factory=list)
    served_bytes: list[float] = field(default_factory=list)  # left the bottleneck by t_s


@dataclass
class ComputeSeries:
    """When compute shaped a SLAM run: every frame an edge skipped (its tracker was busy), and every
    change of the cloud backend's backlog (keyframes waiting for, or in, the backend thread)."""

    frames_skipped: list[tuple[int, float, int]] = field(default_factory=list)  # (agent, t_s, frame)
    cloud_backlog: list[tuple[float, int]] = field(default_factory=list)  # (t_s, keyframes)


@dataclass(frozen=True)
class LinkOutcome:
    """One link direction at the end of the run."""

    name: str
    stats: LinkStats  # a copy of its counters
    bytes_served: float  # bytes that left the bottleneck by the end (counted at departure)
    capacity_bytes: float | None  # what it could have served from 0 to the end (None: no rate limit)


@dataclass
class AgentOutcome:
    """One agent's upload at the end of the run (its uploader synced to the end)."""

    agent: int
    records: list[UploadRecord]  # one per keyframe, in the order offered
    queue_trace: list[QueueStep]  # every change of Q_t and M_edge
    uploader: UploaderStats  # a copy of the edge's counters
    inbox: InboxStats  # a copy of the cloud's protocol counters
    duplicates_inserted: int  # rows of the cloud's keyframe database holding a seq stored before
    rto_s: float  # the retransmission timeout of a first attempt at the end (adaptive mode: learnt)
    slam: dict[str, Any] = field(default_factory=dict)  # per-agent SLAM metrics (SLAM runs)


@dataclass
class SimOutcome:
    agents: dict[int, AgentOutcome]
    uplinks: dict[str, LinkOutcome]
    downlinks: dict[str, LinkOutcome]
    link_trace: LinkTrace
    end_s: float
    sources_stop_s: float
    wall_time_s: float
    status: RunStatus = RunStatus.COMPLETED
    failure_cause: str | None = None
    slam: dict[str, Any] = field(default_factory=dict)  # overall SLAM metrics (SLAM runs)
    compute: ComputeSeries = field(default_factory=ComputeSeries)  # (SLAM runs)

    @property
    def n_agents(self) -> int:
        return len(self.agents)

    def records(self) -> list[UploadRecord]:
        """Every record, agent after agent."""
        return [r for a in self.agents.values() for r in a.records]
