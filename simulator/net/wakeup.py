"""The smallest event SimPy's loop can process: scheduled when made, one callback, one value.

`env.timeout(delay, value).callbacks.append(fn)` builds a full Timeout (a bound-class call, an
__init__ chain, a dict per instance) and goes through `Environment.schedule`. A fleet run
schedules millions of one-shot wake-ups, so this slotted object pushes itself onto SimPy's heap
exactly as `schedule` does (same key: time, priority, event id), and `Environment.step` reads only
its `callbacks` and `_ok`. Both are simpy 4.1 internals (pinned); tests/net/test_wakeup.py checks
that Wakeups and Timeouts interleave in the order SimPy gives its own events.
"""

from collections.abc import Callable
from heapq import heappush
from typing import Any

import simpy
from simpy.events import NORMAL


class Wakeup:
    __slots__ = ("_ok", "callbacks", "value")

    """Calls `callback(self)` at simulated time `at_s` (absolute, not a delay: no rounding of now + delay).
    At equal times, lower `priority` first (SimPy: URGENT 0, NORMAL 1), then creation order."""

    def __init__(
        self,
        env: simpy.Environment,
        at_s: float,
        callback: Callable[["Wakeup"], None],
        value: Any,
        priority: float = NORMAL,
    ) -> None:
        self.callbacks: list[Callable[[Wakeup], None]] | None = [callback]
        self._ok = True  # never fails: step() raises only for failed events
        self.value = value
        heappush(env._queue, (at_s, priority, next(env._eid), self))  # type: ignore[misc]  # = env.schedule(...)
