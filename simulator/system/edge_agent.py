"""The edge process of one agent: the camera delivers frames at the sensor rate into the tracker's
queue (`FrameQueue`); the tracking thread takes them one at a time, runs the frontend on exactly the
frames it got (`FrameSource`) and is charged the cost model's time for each frame's work on the
edge's cores, which it shares with everything else there (the encoder and, in local mode, the whole
backend). Keyframes go to the upload node's own thread: encode, then into the upload queue. Tracking
never waits for the network: it waits only for a frame and for a core.
"""

from collections.abc import Callable, Generator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import simpy

from simulator.net.records import DropReason, Offer
from simulator.net.uploader import EdgeUploader
from simulator.slam.packet import packet_info
from simulator.system.compute import BACKEND_PRIORITY, TRACKING_PRIORITY, Processor
from simulator.system.config import EdgeConfig, TimingConfig
from simulator.system.cost_model import ENCODE, TRACKING, CostModel, codec_work, tracking_work
from simulator.system.fabric import EdgeMemory
from simulator.system.frame_queue import FrameQueue
from simulator.system.frame_source import FrameSource, TrackedFrame


@dataclass
class EdgeTrajectory:
    """The frames the edge tracked, in order: what it estimated and when."""

    frames: list[int] = field(default_factory=list)
    timestamps_s: list[float] = field(default_factory=list)
    poses: list[np.ndarray] = field(default_factory=list)
    tracked: list[bool] = field(default_factory=list)
    done_s: list[float] = field(default_factory=list)  # simulated time the pose was out

    def add(self, frame: TrackedFrame, now: float) -> None:
        self.frames.append(frame.index)
        self.timestamps_s.append(frame.timestamp_s)
        self.poses.append(frame.pose)
        self.tracked.append(frame.tracked)
        self.done_s.append(now)


class EdgeAgent:
    def __init__(
        self,
        env: simpy.Environment,
        source: FrameSource,
        cost: CostModel,
        timing: TimingConfig,
        processor: Processor,
        uploader: EdgeUploader,
        memory: EdgeMemory,
        memory_changed: Callable[[int], None],
        duration_s: float,
        edge: EdgeConfig,
        encode: bool = True,
        start_s: float = 0.0,
    ) -> None:
        """The camera delivers the sequence's frames from `start_s` on, until `duration_s`."""
        self.env = env
        self.source = source
        self.agent = source.agent_id
        self.cost = cost
        self.measured = timing.measured
        self.encode = encode  # local single-device mode hands keyframes over in memory: no encoding
        self.processor = processor
        self.uploader = uploader
        self.memory = memory
        self.memory_changed = memory_changed
        stamps = source.full.timestamps_s
        self.t0 = float(stamps[0])
        last = int(np.searchsorted(stamps - self.t0, duration_s - start_s, side="left"))
        self.n_frames = min(source.full.n_frames, max(last, 1))  # the frames the camera delivers
        self.frame_times_s = stamps[: self.n_frames] - self.t0 + start_s  # their arrival, in simulated time
        self.trajectory = EdgeTrajectory()
        self.tracking_s: list[float] = []  # per frame: start to end of tracking (sharing cores included)
        self.frame_latency_s: list[float] = []  # per frame: image acquisition to tracked (waiting included)
        self.skipped: list[tuple[int, float]] = []  # (frame, simulated time it was dropped)
        self.frame_work: list[tuple[dict[str, float], float]] = []  # per frame: its work, measured CPU time
        self.keyframes_made = 0
        self.done_s: float | None = None  # the last frame's pose
        self.queue = FrameQueue(env, edge.frame_queue.size, edge.frame_queue.policy, self._skip)
        env.process(self._camera())
        self.process = env.process(self._track())

    @property
    def frames_done(self) -> int:
        return len(self.trajectory.frames)

    def _skip(self, frame: int, now: float) -> None:
        self.skipped.append((frame, now))

    def _camera(self) -> Generator[simpy.Event, Any, None]:
        env = self.env
        for i in range(self.n_frames):
            t_frame = float(self.frame_times_s[i])
            if env.now < t_frame:
                yield env.timeout(t_frame - env.now)
            yield from self.queue.put(i)
        self.queue.close()

    def _track_seconds(self, frame: TrackedFrame) -> float:
        return frame.track_s if self.measured else self.cost.seconds(TRACKING, tracking_work(frame.work))

    def _track(self) -> Generator[simpy.Event, Any, None]:
        env = self.env
        uploads: list[simpy.Process] = []
        while True:
            index = yield from self.queue.get()
            if index is None:
                break
            frame = self.source.track(index)  # the real frontend's result for the frames taken so far
            self.frame_work.append((frame.work, frame.track_s))
            elapsed = yield from self.processor.run(self._track_seconds(frame), TRACKING_PRIORITY)
            self.tracking_s.append(elapsed)
            self.frame_latency_s.append(env.now - float(self.frame_times_s[index]))
            self.trajectory.add(frame, env.now)
            self.memory.window_bytes = frame.window_bytes
            self.memory_changed(self.agent)
            if frame.keyframe_seq >= 0:
                self.keyframes_made += 1
                uploads.append(env.process(self._encode_and_offer(frame)))  # the upload node's own thread
        self.done_s = env.now
        yield simpy.AllOf(env, uploads)  # every keyframe made is offered before the agent is done

    def _encode_and_offer(self, frame: TrackedFrame) -> Generator[simpy.Event, Any, None]:
        packet = frame.packet
        assert packet is not None
        if self.encode:
            codec = str(packet_info(packet).codec.value)
            host_s = (
                frame.encode_s
                if self.measured
                else self.cost.seconds(ENCODE, codec_work(codec, frame.raw_bytes, len(packet)))
            )
            yield from self.processor.run(host_s, BACKEND_PRIORITY)
        seq = frame.keyframe_seq
        if self.uploader.offer(seq, len(packet), self.env.now, packet) is Offer.BLOCKED:
            self.uploader.refuse(seq, len(packet), self.env.now, DropReason.BLOCKED_AT_EDGE)
