"""The edge process of one agent: frames at the camera rate through the (replayed) frontend, keyframe
packets into the upload queue. Tracking never waits for the network: it waits only for a core."""

from collections.abc import Callable, Generator
from typing import Any

import numpy as np
import simpy

from simulator.net.records import DropReason, Offer
from simulator.net.uploader import EdgeUploader
from simulator.system.compute import BACKEND_PRIORITY, TRACKING_PRIORITY, Processor
from simulator.system.config import Timing
from simulator.system.cost_model import CostModel
from simulator.system.fabric import EdgeMemory
from simulator.system.replay_cache import FrontendReplay


class EdgeAgent:
    def __init__(
        self,
        env: simpy.Environment,
        replay: FrontendReplay,
        cost: CostModel,
        timing: Timing,
        processor: Processor,
        uploader: EdgeUploader,
        memory: EdgeMemory,
        memory_changed: Callable[[int], None],
        duration_s: float,
        encode: bool = True,
    ) -> None:
        self.env = env
        self.agent = replay.agent_id
        self.replay = replay
        self.cost = cost
        self.measured = timing is Timing.MEASURED
        self.encode = encode  # local single-device mode hands keyframes over in memory: no encoding
        self.processor = processor
        self.uploader = uploader
        self.memory = memory
        self.memory_changed = memory_changed
        self.t0 = float(replay.timestamps_s[0])
        last = int(np.searchsorted(replay.timestamps_s - self.t0, duration_s, side="left"))
        self.n_frames = min(replay.n_frames, max(last, 1))
        self.tracking_s: list[float] = []  # per frame: start to end of tracking (sharing cores included)
        self.frame_latency_s: list[float] = []  # per frame: image acquisition to tracked (a backlog included)
        self.frames_done = 0
        self.keyframes_made = 0
        self.done_s: float | None = None
        self.process = env.process(self._run())

    def _track_seconds(self, index: int) -> float:
        if self.measured:
            return float(self.replay.track_s[index])
        return self.cost.tracking.seconds(self.replay.frame_work(index))

    def _run(self) -> Generator[simpy.Event, Any, None]:
        env, replay = self.env, self.replay
        uploads: list[simpy.Process] = []
        for i in range(self.n_frames):
            t_frame = float(replay.timestamps_s[i]) - self.t0
            if env.now < t_frame:
                yield env.timeout(t_frame - env.now)
            elapsed = yield from self.processor.run(self._track_seconds(i), TRACKING_PRIORITY)
            self.tracking_s.append(elapsed)
            self.frame_latency_s.append(env.now - t_frame)
            self.frames_done += 1
            self.memory.window_bytes = int(replay.window_bytes[i])
            self.memory_changed(self.agent)
            seq = int(replay.keyframe_index[i])
            if seq >= 0:
                self.keyframes_made += 1
                uploads.append(env.process(self._encode_and_offer(seq)))  # the upload node's own thread
        self.done_s = env.now
        yield simpy.AllOf(env, uploads)  # every keyframe made is offered before the agent is done

    def _encode_and_offer(self, seq: int) -> Generator[simpy.Event, Any, None]:
        replay = self.replay
        if self.encode:
            host_s = (
                float(replay.encode_s[seq])
                if self.measured
                else self.cost.encode.seconds({"raw_bytes": float(replay.raw_bytes[seq])})
            )
            yield from self.processor.run(host_s, BACKEND_PRIORITY)
        packet = replay.packet(seq)
        if self.uploader.offer(seq, len(packet), self.env.now, packet) is Offer.BLOCKED:
            self.uploader.refuse(seq, len(packet), self.env.now, DropReason.BLOCKED_AT_EDGE)
