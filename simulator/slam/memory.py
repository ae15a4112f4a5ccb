"""Edge memory terms of eq. 1-2 from real byte counts: M_edge = M_0 + W·m_win + Q_t·m_kf (eq. 1 itself is
summed in one place, system.fabric.EdgeMemory; this module measures the window's share).

- m_win: bytes of one keyframe's share of the sliding-window local map, m_pose + N_points·m_point, as the
  frontend actually holds it (`Frontend.window_bytes()` is the sum over the W keyframes).
- m_kf: bytes of one serialized, compressed keyframe packet waiting in the upload queue (`len(packet)`).
"""

from __future__ import annotations

from dataclasses import dataclass

from simulator.slam.frontend import Frontend
from simulator.slam.local_map import WindowKeyframe

M_POSE_BYTES = 4 * 4 * 8  # float64 4x4 pose
M_POINT_BYTES = 3 * 4 + 32 + 1  # float32 xyz + ORB descriptor + pyramid level


@dataclass(frozen=True)
class WindowMemory:
    keyframes: int  # keyframes currently in the window (<= W)
    points: int
    window_bytes: int  # W · m_win, measured
    m_win_bytes: float  # mean bytes per window keyframe, measured

    @staticmethod
    def of(frontend: Frontend) -> WindowMemory:
        entries: list[WindowKeyframe] = frontend.local_map.keyframes
        total = sum(e.nbytes for e in entries)
        return WindowMemory(
            keyframes=len(entries),
            points=sum(len(e.points_w) for e in entries),
            window_bytes=total,
            m_win_bytes=total / len(entries) if entries else 0.0,
        )
