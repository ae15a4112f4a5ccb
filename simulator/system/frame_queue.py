"""The tracking thread's input queue, as a ROS subscriber's: at most `size` frames wait for the
tracker; a frame that finds the queue full is handled by the policy (`FramePolicy`): the oldest
waiting frame is skipped, the arriving one is skipped, or the camera waits for room (`block`).
Every skipped frame is reported to `on_skip(frame, now)`.
"""

from collections import deque
from collections.abc import Callable, Generator
from typing import Any

import simpy

from simulator.system.config import FramePolicy


class FrameQueue:
    def __init__(
        self, env: simpy.Environment, size: int | None, policy: FramePolicy, on_skip: Callable[[int, float], None]
    ) -> None:
        self.env = env
        self.size = size
        self.policy = policy
        self.on_skip = on_skip
        self.frames: deque[int] = deque()
        self.closed = False
        self._frame_waiting: simpy.Event | None = None  # the tracker waits for a frame
        self._room_waiting: simpy.Event | None = None  # the camera waits for room (block)

    def _full(self) -> bool:
        return self.size is not None and len(self.frames) >= self.size

    def put(self, frame: int) -> Generator[simpy.Event, Any, None]:
        """The camera delivers `frame` (a generator: under `block` it may wait)."""
        while self._full() and self.policy is FramePolicy.BLOCK:
            self._room_waiting = self.env.event()
            yield self._room_waiting
        if self._full():
            if self.policy is FramePolicy.DROP_NEWEST:
                self.on_skip(frame, self.env.now)
                return
            self.on_skip(self.frames.popleft(), self.env.now)
        self.frames.append(frame)
        self._wake_tracker()

    def close(self) -> None:
        """No more frames: the tracker ends once the queue is empty."""
        self.closed = True
        self._wake_tracker()

    def get(self) -> Generator[simpy.Event, Any, int | None]:
        """The next frame for the tracker (waits for one); None once closed and empty."""
        while not self.frames and not self.closed:
            self._frame_waiting = self.env.event()
            yield self._frame_waiting
        if not self.frames:
            return None
        frame = self.frames.popleft()
        if self._room_waiting is not None:
            event, self._room_waiting = self._room_waiting, None
            event.succeed()
        return frame

    def _wake_tracker(self) -> None:
        if self._frame_waiting is not None:
            event, self._frame_waiting = self._frame_waiting, None
            event.succeed()
