"""What the cloud server's load looked like: how long ACKs took, how long the backend's queue got, how
fast keyframes went through, and how late loops were found (the paper's aggregation pressure, 4.4)."""

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from simulator.slam.backend import LoopOutcome, ProcessReport

ACCEPTED = (LoopOutcome.INTRA_ACCEPTED, LoopOutcome.INTER_ACCEPTED)


def _percentiles(prefix: str, values: list[float]) -> dict[str, float | None]:
    arr = np.asarray(values, dtype=np.float64)
    if not arr.size:
        return {f"{prefix}_p50_s": None, f"{prefix}_p99_s": None, f"{prefix}_max_s": None}
    return {
        f"{prefix}_p50_s": float(np.percentile(arr, 50)),
        f"{prefix}_p99_s": float(np.percentile(arr, 99)),
        f"{prefix}_max_s": float(arr.max()),
    }


@dataclass
class ServerStats:
    ack_latency_s: list[float] = field(default_factory=list)  # copy's arrival -> its ACK sent
    acked_s: list[float] = field(default_factory=list)
    backlog_t_s: list[float] = field(default_factory=list)  # every change of the backend's backlog
    backlog_n: list[int] = field(default_factory=list)
    done_s: list[float] = field(default_factory=list)  # keyframes through the backend
    first_arrival_s: float | None = None
    backend_delay_s: list[float] = field(default_factory=list)  # arrival -> through the backend
    loop_delay_s: list[float] = field(default_factory=list)  # made at the edge -> its loop found

    def acked(self, arrived_s: float, now: float) -> None:
        self.first_arrival_s = arrived_s if self.first_arrival_s is None else min(self.first_arrival_s, arrived_s)
        self.ack_latency_s.append(now - arrived_s)
        self.acked_s.append(now)

    def backlog(self, now: float, n: int) -> None:
        self.backlog_t_s.append(now)
        self.backlog_n.append(n)

    def keyframe_done(self, created_s: float, arrived_s: float, now: float, report: ProcessReport) -> None:
        self.first_arrival_s = arrived_s if self.first_arrival_s is None else min(self.first_arrival_s, arrived_s)
        self.done_s.append(now)
        self.backend_delay_s.append(now - arrived_s)
        if any(report.outcomes[o] for o in ACCEPTED):
            self.loop_delay_s.append(now - created_s)

    def _rate(self, times_s: list[float]) -> float | None:
        if self.first_arrival_s is None or not times_s or max(times_s) <= self.first_arrival_s:
            return None
        return len(times_s) / (max(times_s) - self.first_arrival_s)

    def backlog_mean(self, end_s: float) -> float:
        """Time-weighted over [first change, end_s]."""
        if not self.backlog_t_s:
            return 0.0
        t = np.asarray(self.backlog_t_s)
        durations = np.diff(np.append(t, max(end_s, float(t[-1]))))
        total = durations.sum()
        return float(np.dot(durations, self.backlog_n) / total) if total > 0 else float(self.backlog_n[-1])

    def metrics(self, end_s: float) -> dict[str, Any]:
        return {
            **_percentiles("cloud_ack_latency", self.ack_latency_s),
            "cloud_backlog_max": max(self.backlog_n, default=0),
            "cloud_backlog_mean": self.backlog_mean(end_s),
            "cloud_backlog_at_end": self.backlog_n[-1] if self.backlog_n else 0,
            "cloud_inserted_per_s": self._rate(self.acked_s),
            "cloud_processed_per_s": self._rate(self.done_s),
            **_percentiles("cloud_backend_delay", self.backend_delay_s),
            **_percentiles("loop_detection_delay", self.loop_delay_s),
        }
