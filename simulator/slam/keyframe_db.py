"""The cloud's global keyframe database: one record per (agent, seq), inserted once.

A record keeps what the backend needs after the packet is gone: the edge pose, ORB keypoints and
descriptors, each keypoint's 3D point in the camera frame (from the depth image, NaN without a reading),
the BoW vector, and the planar depth scan (one ray per image column) that is cast into the occupancy grid
again after a loop. RGB and the full depth image are kept only if asked (`store_images`).
"""

import logging
from dataclasses import dataclass

import numpy as np

from simulator.camera import CameraIntrinsics
from simulator.slam.depth_scan import PlanarScan
from simulator.slam.frontend_config import FrontendConfig
from simulator.slam.keyframe import Keyframe
from simulator.slam.measurements import DepthSampler
from simulator.slam.vocabulary import BowVector

logger = logging.getLogger(__name__)


@dataclass
class StoredKeyframe:
    """What the cloud keeps of one inserted keyframe (the packet is gone); its upload's history is the
    net layer's `UploadRecord`."""

    entry: int  # insertion index, also the BoW database entry id
    agent_id: int
    seq: int
    timestamp_s: float
    segment: int
    intrinsics: CameraIntrinsics
    pose_odom_cam: np.ndarray  # (4, 4) the edge's estimate in the agent's odometry frame
    keypoints_uv: np.ndarray  # (N, 2) float32
    descriptors: np.ndarray  # (N, 32) uint8
    points_cam: np.ndarray  # (N, 3) float32, NaN where the keypoint has no depth
    bow: BowVector
    desc_nodes: np.ndarray  # (N,) vocabulary node of each descriptor at the matching level
    scan: PlanarScan  # the depth image as a 2-D scan for the occupancy grid
    rgb: np.ndarray | None = None
    depth_m: np.ndarray | None = None
    in_graph: bool = False

    def nbytes(self) -> int:
        arrays = [
            self.pose_odom_cam,
            self.keypoints_uv,
            self.descriptors,
            self.points_cam,
            self.desc_nodes,
            self.bow.words,
            self.bow.weights,
        ]
        if self.rgb is not None:
            arrays.append(self.rgb)
        if self.depth_m is not None:
            arrays.append(self.depth_m)
        return int(sum(a.nbytes for a in arrays)) + self.scan.nbytes + 128


_EDGE_TEST = FrontendConfig()  # the frontend's depth-discontinuity test (depth_patch_*), as the edge applies it


def keypoint_points(kf: Keyframe, min_depth_m: float, max_depth_m: float) -> np.ndarray:
    """3D camera-frame point of each keypoint from the depth image (nearest pixel), NaN if invalid or on a
    depth discontinuity (the frontend's `DepthSampler`: a mixed depth at an occluding edge would place the
    point between foreground and background; the covisibility edges' error grew by half with them)."""
    uv = np.asarray(kf.keypoints_uv, dtype=np.float64).reshape(-1, 2)
    out = np.full((len(uv), 3), np.nan, dtype=np.float32)
    if len(uv) == 0:
        return out
    sampler = DepthSampler(
        min_depth_m, max_depth_m, _EDGE_TEST.depth_patch_radius_px, _EDGE_TEST.depth_patch_max_inv_residual
    )
    z = sampler.sample(uv, kf.depth_m)
    ok = z > 0
    out[ok] = kf.intrinsics.backproject(uv[ok], z[ok]).astype(np.float32)
    return out


class KeyframeDatabase:
    """Records in insertion order, indexed by (agent, seq), with column arrays for vectorised filtering."""

    def __init__(self) -> None:
        self.records: list[StoredKeyframe] = []
        self._by_key: dict[tuple[int, int], int] = {}
        self._by_agent: dict[int, list[StoredKeyframe]] = {}
        self._agent = np.zeros(64, dtype=np.int64)
        self._seq = np.zeros(64, dtype=np.int64)
        self._time = np.zeros(64, dtype=np.float64)
        self._in_graph = np.zeros(64, dtype=bool)

    def __len__(self) -> int:
        return len(self.records)

    def __contains__(self, key: tuple[int, int]) -> bool:
        return key in self._by_key

    def get(self, agent_id: int, seq: int) -> StoredKeyframe | None:
        i = self._by_key.get((agent_id, seq))
        return None if i is None else self.records[i]

    def add(self, record: StoredKeyframe) -> bool:
        key = (record.agent_id, record.seq)
        if key in self._by_key:
            return False
        n = len(self.records)
        if record.entry != n:
            raise ValueError(f"record entry {record.entry} != next index {n}")
        if n == len(self._agent):
            self._agent, self._seq, self._time, self._in_graph = (
                np.concatenate([a, np.zeros_like(a)]) for a in (self._agent, self._seq, self._time, self._in_graph)
            )
        self._by_key[key] = n
        self.records.append(record)
        self._by_agent.setdefault(record.agent_id, []).append(record)
        self._agent[n], self._seq[n], self._time[n] = record.agent_id, record.seq, record.timestamp_s
        return True

    def mark_in_graph(self, record: StoredKeyframe) -> None:
        record.in_graph = True
        self._in_graph[record.entry] = True

    def columns(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(agent, seq, timestamp, in_graph) arrays over entries, for vectorised candidate filtering."""
        n = len(self.records)
        return self._agent[:n], self._seq[:n], self._time[:n], self._in_graph[:n].copy()

    def agent_records(self, agent_id: int) -> list[StoredKeyframe]:
        """The agent's records in insertion order."""
        return self._by_agent.get(agent_id, [])

    def agents(self) -> list[int]:
        return sorted(self._by_agent)

    def nbytes(self) -> int:
        columns = self._agent.nbytes + self._seq.nbytes + self._time.nbytes + self._in_graph.nbytes
        return sum(r.nbytes() for r in self.records) + 64 * len(self.records) + columns
