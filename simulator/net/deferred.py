"""What the network brings one agent, held in time order until it must be handled.

Two kinds of arrival: a copy reaching the cloud (`CopyAtCloud`) and an ACK reaching the edge
(`AckAtEdge`). Each is handled at its own simulated time, in the order sent, but not necessarily at
an event of its own: while the uploader is *quiet* (the producer has promised its next call and
nothing waits on the network: no keyframe ready to send, no waiter for space), arrivals simply wait
for that call (`run_due`), and the outcome is the same as with one event each
(tests/net/test_deferred_work.py checks it float for float). As soon as the uploader is not quiet,
a wake-up is scheduled at the earliest arrival's time.

Event order. Simultaneous events of one agent run in a fixed order, whatever their creation order:
what the network delivers (copies at the cloud, ACKs at the edge) first, then the producer's offers
(SimPy's NORMAL), then the retransmission timer. So an ACK arriving exactly at its deadline is in
time, and deferred work (handled before the call it waits for) gives the same order. Simultaneous
events of different agents (on a shared cell) run in agent order (`agent_rank`), so the order in
which events were created, which deferral changes, never matters.
"""

import itertools
import math
from collections.abc import Callable
from heapq import heappop, heappush

import simpy

from simulator.net.records import UploadRecord
from simulator.net.wakeup import Wakeup

NETWORK_PRIORITY, TIMER_PRIORITY = 0, 2  # SimPy's NORMAL (1), the producer's, lies between


def agent_rank(agent: int) -> float:
    """A tie-break in [0, 1), increasing with the agent id, added to an agent's event priorities."""
    return agent / (agent + 1.0)


# The two kinds of entry, in one heap ordered by (time, creation order). Plain tuples, not NamedTuples:
# a NamedTuple costs ~10x a tuple to build (one Python-level __new__ per ACK, +3 % of the instructions
# of a link-only round trip); the kind is told by the length.
AckAtEdge = tuple[float, int, UploadRecord, bool]
"""(at_s, order, record, corrupted): an ACK naming `record` reaches the edge (corrupted: the edge rejects it)."""

CopyAtCloud = tuple[float, int, UploadRecord, bool, object, int, float | None]
"""(at_s, order, record, corrupted, payload, attempt, deadline_s): a copy (the bytes as sent) of `attempt`
reaches the cloud; `deadline_s` is the attempt's ACK deadline if its retransmission timer is decided on
arrival, else None."""

_ACK_LENGTH = 4


class DeferredArrivals:
    """One agent's arrivals in time order. `quiet()` is the one rule for when they may wait; the
    handlers are called in time order, each with its arrival. `ack_on_the_way` is the uploader's ACK
    entry point (net.receiver.AckReceiver): its agent's inbox calls it directly."""

    __slots__ = ("_env", "_on_ack", "_on_copy", "_order", "_priority", "_quiet", "_wake_s", "heap")

    def __init__(
        self,
        env: simpy.Environment,
        priority: float,
        quiet: Callable[[], bool],
        on_ack: Callable[[AckAtEdge], None],
        on_copy: Callable[[CopyAtCloud], None],
    ) -> None:
        self._env = env
        self._priority = priority
        self._quiet = quiet
        self._on_ack = on_ack
        self._on_copy = on_copy
        self.heap: list[AckAtEdge | CopyAtCloud] = []  # read it for "anything pending?" (no call on the hot path)
        self._order = itertools.count()
        self._wake_s = math.inf  # the earliest wake-up scheduled

    def ack_on_the_way(self, at_s: float, record: UploadRecord, corrupted: bool) -> None:
        """The cloud sent an ACK for `record` that reaches the edge at `at_s`."""
        heappush(self.heap, (at_s, next(self._order), record, corrupted))
        if not self._quiet():
            self._wake_at(at_s)

    def add_copy(
        self,
        at_s: float,
        record: UploadRecord,
        corrupted: bool,
        attempt: int,
        deadline_s: float | None,
        own_time: bool,
    ) -> None:
        """`own_time`: the copy must be handled at its time even while quiet (the cloud is not
        instant, or the producer's next call comes too late for its timer)."""
        heappush(self.heap, (at_s, next(self._order), record, corrupted, record.payload, attempt, deadline_s))
        if own_time:  # its own wake-up: a shared one (_wake_at) is not renewed if the uploader turns quiet
            Wakeup(self._env, at_s, self._woken, None, self._priority)
        elif not self._quiet():
            self._wake_at(at_s)

    def wake_if_needed(self) -> None:
        """Call when the uploader may have stopped being quiet: the earliest arrival gets its wake-up."""
        heap = self.heap
        if heap and not self._quiet():
            self._wake_at(heap[0][0])

    def run_due(self) -> None:
        """Handle, in time order, every arrival due by now (handlers may add arrivals)."""
        heap, now = self.heap, self._env._now  # = env.now without the property call (hot path; simpy 4.1, pinned)
        while heap and heap[0][0] <= now:
            entry = heappop(heap)
            if len(entry) == _ACK_LENGTH:
                self._on_ack(entry)  # type: ignore[arg-type]  # told by its length
            else:
                self._on_copy(entry)  # type: ignore[arg-type]
        if heap and not self._quiet():
            self._wake_at(heap[0][0])

    def _wake_at(self, at_s: float) -> None:
        if at_s < self._wake_s:
            self._wake_s = at_s
            Wakeup(self._env, at_s, self._woken, at_s, self._priority)

    def _woken(self, event: Wakeup) -> None:
        if event.value == self._wake_s:
            self._wake_s = math.inf
        if self.heap:
            self.run_due()
