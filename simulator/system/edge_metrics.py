"""What an edge did with its frames: processed and skipped, tracking time, runtime, and whether its
trajectory is usable (`edge_status`).

Tracking time is the tracking thread's time per frame, from taking a frame to its pose: a slower
share of the cores (the backend or the encoder running beside it) counts, as it does in a thread's
measured wall time; the time a frame waited in the queue before the tracker took it does not (that
is in `frame_latency_s`). The edge status rule (`TrackingFailureConfig`): failed when tracking was
lost over more than `max_lost_share` of the run's time (from the first frame to the last frame the
camera delivered, each processed frame's state holding until the next processed frame), or when
fewer than `min_keyframes` keyframes were made (too few to align a trajectory); then its APE and RPE
are not reported (the paper's "Fail").
"""

from enum import StrEnum
from typing import TYPE_CHECKING, Any

import numpy as np

from simulator.system.config import TrackingFailureConfig

if TYPE_CHECKING:
    from simulator.system.edge_agent import EdgeAgent


class EdgeStatus(StrEnum):
    OK = "ok"
    FAILED = "failed"


def lost_share(agent: "EdgeAgent") -> float:
    """Share of the run's time over which the edge's tracking was lost."""
    traj = agent.trajectory
    if not traj.frames:
        return 1.0
    t = np.asarray(traj.timestamps_s, dtype=np.float64)
    end = float(agent.frame_times_s[-1] - agent.frame_times_s[0]) + agent.t0  # the last frame delivered
    durations = np.diff(np.append(t, max(end, float(t[-1]))))
    lost = ~np.asarray(traj.tracked, dtype=bool)
    total = float(durations.sum())
    if total <= 0:
        return float(lost.mean())
    return float(durations[lost].sum() / total)


def edge_status(agent: "EdgeAgent", rule: TrackingFailureConfig) -> tuple[EdgeStatus, str | None]:
    share = lost_share(agent)
    if share > rule.max_lost_share:
        return EdgeStatus.FAILED, f"tracking lost over {share:.0%} of the run (> {rule.max_lost_share:.0%})"
    if agent.keyframes_made < rule.min_keyframes:
        return EdgeStatus.FAILED, f"{agent.keyframes_made} keyframes made (< {rule.min_keyframes})"
    return EdgeStatus.OK, None


def _median_mean(seconds: list[float]) -> tuple[float | None, float | None]:
    if not seconds:
        return None, None
    arr = np.asarray(seconds)
    return float(np.median(arr)), float(arr.mean())


def edge_agent_metrics(agent: "EdgeAgent", rule: TrackingFailureConfig) -> dict[str, Any]:
    status, reason = edge_status(agent, rule)
    median, mean = _median_mean(agent.tracking_s)
    return {
        "frames": agent.n_frames,  # delivered by the camera (processed and lost: slam_outputs.edge_frame_counts)
        "frames_skipped": len(agent.skipped),
        "frames_computed_live": agent.source.frames_computed,  # not served by a cached replay
        "lost_share": lost_share(agent),
        "edge_status": str(status),
        "edge_failure": reason,
        "tracking_time_median_s": median,
        "tracking_time_mean_s": mean,
        "frame_latency_median_s": _median_mean(agent.frame_latency_s)[0],
        "frame_latency_max_s": max(agent.frame_latency_s, default=0.0),
        "total_runtime_s": None if agent.done_s is None else agent.done_s - float(agent.frame_times_s[0]),
    }


def overall_edge_metrics(agents: list["EdgeAgent"], per_agent: list[dict[str, Any]]) -> dict[str, Any]:
    median, mean = _median_mean([t for a in agents for t in a.tracking_s])
    failed = [m for m in per_agent if m["edge_status"] == EdgeStatus.FAILED]
    runtimes = [m["total_runtime_s"] for m in per_agent if m["total_runtime_s"] is not None]
    return {
        "frames_processed": sum(m["frames_processed"] for m in per_agent),
        "frames_skipped": sum(m["frames_skipped"] for m in per_agent),
        "edge_status": str(EdgeStatus.FAILED if failed else EdgeStatus.OK),
        "edge_agents_failed": len(failed),
        "tracking_time_median_s": median,  # over every agent's frames
        "tracking_time_mean_s": mean,
        "total_runtime_s": max(runtimes) if runtimes else None,
    }
