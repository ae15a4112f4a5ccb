"""The edge agent's threads, SimPy-style: a fake frontend whose every frame costs what the test says, real
packets, the real EdgeAgent, FrameQueue and Processor, a fake uploader; whole (event, now) logs asserted.

Camera at 10 Hz (frames 0..5 at 0.0, 0.1, ... 0.5 s), tracking 0.14 s a frame (slower than the camera),
a tracker queue of one frame that drops the oldest, keyframes at frames 0 and 4 whose encoding costs
0.02 s and 0.04 s. Tracking runs back to back from 0 to 0.70 s:
  f0 0-0.14, f1 0.14-0.28, f2 0.28-0.42 (f3 waits from 0.3 and is skipped at 0.4 when f4 comes),
  f4 0.42-0.56, f5 0.56-0.70.
"""

from typing import Any

import numpy as np
import pytest
import simpy

from simulator.camera import CameraIntrinsics
from simulator.net.records import ACCEPTED, BLOCKED, DropReason, Offer
from simulator.slam.keyframe import Keyframe
from simulator.slam.packet import encode_keyframe
from simulator.system.compute import Processor, Scheduling
from simulator.system.config import EdgeConfig, FramePolicy, TimingConfig
from simulator.system.cost_model import ENCODE, TRACKING, CostModel, StageCost
from simulator.system.edge_agent import EdgeAgent
from simulator.system.fabric import EdgeMemory
from simulator.system.frame_source import TrackedFrame

KEYFRAMES = {0: (0, 2000), 4: (1, 4000)}  # frame -> (keyframe seq, raw bytes)
COST = CostModel({TRACKING: StageCost({"calls": 0.14}), ENCODE: StageCost({"zlib_raw_bytes": 1e-5})})


def _packet(seq: int) -> bytes:
    intr = CameraIntrinsics(40.0, 40.0, 16.0, 12.0, 32, 24)
    kf = Keyframe(0, seq, 0.1 * seq, intr, np.eye(4), np.zeros((24, 32, 3), np.uint8),
                  np.ones((24, 32), np.float32), np.zeros((0, 2), np.float32), np.zeros((0, 32), np.uint8))
    return encode_keyframe(kf, codec="zlib")


class FakeSource:
    """Six frames at 10 Hz; `track` hands back a fixed result and notes which frames it was given."""

    agent_id = 0

    def __init__(self) -> None:
        self.full = type("Full", (), {"timestamps_s": 0.1 * np.arange(6), "n_frames": 6})()
        self.tracked: list[int] = []

    def track(self, index: int) -> TrackedFrame:
        self.tracked.append(index)
        seq, raw = KEYFRAMES.get(index, (-1, 0))
        return TrackedFrame(index=index, timestamp_s=0.1 * index, pose=np.eye(4), tracked=True, segment=0,
                            keyframe_seq=seq, window_bytes=1000 * (index + 1), work={}, track_s=0.0,
                            packet=_packet(seq) if seq >= 0 else None, raw_bytes=raw, encode_s=0.0)


class FakeUploader:
    """Logs each offer; refuses with `blocked` the keyframes in `block`."""

    def __init__(self, log: list, env: simpy.Environment, block: set[int] = frozenset()) -> None:  # type: ignore[assignment]
        self.log, self.env, self.block = log, env, block

    def offer(self, seq: int, size_bytes: int, now: float, payload: Any) -> Offer:
        assert now == self.env.now and size_bytes == len(payload)
        self.log.append(("offer", seq, round(now, 9)))
        return BLOCKED if seq in self.block else ACCEPTED

    def refuse(self, seq: int, size_bytes: int, now: float, reason: DropReason) -> None:
        self.log.append(("refused", seq, reason.value, round(now, 9)))


def _run(cores: int, scheduling: Scheduling, block: set[int] = frozenset()):  # type: ignore[assignment]
    env = simpy.Environment()
    log: list[tuple] = []
    memory = EdgeMemory(0, 0)

    class LoggingAgent(EdgeAgent):
        def _skip(self, frame: int, now: float) -> None:
            super()._skip(frame, now)
            log.append(("skipped", frame, round(now, 9)))

    def memory_changed(agent: int) -> None:
        log.append(("tracked", edge.trajectory.frames[-1], round(env.now, 9)))
        assert memory.window_bytes == 1000 * (edge.trajectory.frames[-1] + 1)

    source = FakeSource()
    cpu = Processor(env, cores, 1.0, "edge", scheduling)
    config = EdgeConfig(cores=cores, scheduling=scheduling, frame_queue={"size": 1, "policy": FramePolicy.DROP_OLDEST})
    edge = LoggingAgent(env, source, COST, TimingConfig(), cpu, FakeUploader(log, env, block),  # type: ignore[arg-type]
                        memory, memory_changed, 0.6, config)
    env.run(edge.process)
    return log, edge, source, env.now


TRACKING_LOG = [("tracked", 0, 0.14), ("tracked", 1, 0.28), ("skipped", 3, 0.4), ("tracked", 2, 0.42),
                ("tracked", 4, 0.56), ("tracked", 5, 0.7)]


def test_two_cores_encode_beside_tracking():
    log, edge, source, end = _run(2, Scheduling.FAIR)
    # each keyframe is encoded on the second core as soon as it is tracked, and offered at once
    assert log == [("tracked", 0, 0.14), ("offer", 0, 0.16), ("tracked", 1, 0.28), ("skipped", 3, 0.4),
                   ("tracked", 2, 0.42), ("tracked", 4, 0.56), ("offer", 1, 0.6), ("tracked", 5, 0.7)]
    assert source.tracked == [0, 1, 2, 4, 5]  # the frontend ran on exactly the frames the tracker got
    assert edge.skipped == [(3, pytest.approx(0.4))] and edge.keyframes_made == 2
    assert edge.done_s == pytest.approx(0.7) and end == pytest.approx(0.7)
    assert edge.tracking_s == pytest.approx([0.14] * 5)
    # acquisition to pose: f1 waited 0.04 s for the tracker, f2 0.08 s, f4 0.02 s, f5 0.06 s
    assert edge.frame_latency_s == pytest.approx([0.14, 0.18, 0.22, 0.16, 0.2])
    assert edge.trajectory.done_s == pytest.approx([0.14, 0.28, 0.42, 0.56, 0.7])


def test_one_core_with_priorities_the_encoder_waits_for_tracking_not_the_other_way():
    log, edge, _, end = _run(1, Scheduling.PRIORITY)
    # tracking never yields the core: both keyframes are encoded after the last frame, sharing the core
    # from 0.70 (seq 0's 0.02 s at half speed ends at 0.74; seq 1 then has 0.02 s left alone: 0.76)
    assert log == [*TRACKING_LOG, ("offer", 0, 0.74), ("offer", 1, 0.76)]
    assert edge.tracking_s == pytest.approx([0.14] * 5)  # the encoder took nothing from tracking
    assert edge.done_s == pytest.approx(0.7) and end == pytest.approx(0.76)  # the agent ends after its offers


def test_one_core_shared_fairly_the_encoder_slows_tracking():
    log, edge, _, _ = _run(1, Scheduling.FAIR)
    # f1 shares the core with seq 0's encoding from 0.14 to 0.18 (0.02 s of work at half speed), so it
    # ends 0.02 s late, at 0.30 (with f3's arrival: which comes first is a tie, not asserted)
    assert log[:2] == [("tracked", 0, 0.14), ("offer", 0, 0.18)]
    assert edge.tracking_s[:2] == pytest.approx([0.14, 0.16]) and edge.trajectory.done_s[1] == pytest.approx(0.3)


def test_a_keyframe_the_uploader_blocks_is_refused_not_kept():
    log, edge, _, _ = _run(2, Scheduling.FAIR, block={1})
    assert [e for e in log if e[0] != "tracked" and e[0] != "skipped"] == [
        ("offer", 0, 0.16), ("offer", 1, 0.6), ("refused", 1, DropReason.BLOCKED_AT_EDGE.value, 0.6)]
    assert edge.keyframes_made == 2
