"""Upload-acknowledge-release (the paper's eq. 1 and 3) as SimPy callbacks.

The edge gives each keyframe a sequence number and holds it in Q_t until the cloud's ACK for
(agent, seq) arrives. At most `window` keyframes are in flight; an attempt whose ACK does not come
within its timeout (T_ack, multiplied by `backoff_factor` per retry, capped) is sent again. The
cloud inserts each (agent, seq) once and re-ACKs duplicates (the first ACK was lost). When Q_t is
full (bytes budget or count cap), the queue policy decides, and every drop is counted with a reason.

Events are one-shot `Wakeup`s with bound-method callbacks, not a process per packet. The
retransmission timer is armed only for attempts whose intact ACK cannot arrive before the deadline
(known once the copy reaches the cloud), and what the network brings an agent waits in a
time-ordered heap until the uploader is next called or must act (EdgeUploader). An instant
(link-only) cloud that gets an agent's copies in the order sent reacts to each copy when it is
sent, at the copy's arrival time. A link-only round trip costs about one event (the source's)
instead of four; tests/net/test_deferred_work.py checks that the outcome is the same, float for
float, as with one event each.
"""

import heapq
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from enum import Enum
from typing import Any

import simpy

from simulator.net.config import ProtocolConfig, QueuePolicy, TimeoutMode
from simulator.net.link import CORRUPTED, DELIVERED, Link
from simulator.net.wakeup import Wakeup


class Offer(Enum):
    ACCEPTED = "accepted"
    BLOCKED = "blocked"  # policy block: the producer must hold the keyframe and retry later
    DROPPED = "dropped"  # policy drop_newest: the new keyframe was dropped (and counted)


ACCEPTED, BLOCKED, DROPPED = Offer.ACCEPTED, Offer.BLOCKED, Offer.DROPPED  # cheap names for the hot path
_AT_CLOUD, _AT_EDGE = 0, 1  # kinds of deferred work: a copy reaching the cloud, an ACK reaching the edge
# Simultaneous events of one agent run in a fixed order, whatever their creation order: what the
# network delivers (copies at the cloud, ACKs at the edge) first, then the producer's offers
# (SimPy's NORMAL), then the retransmission timer. So an ACK arriving exactly at its deadline is in
# time, and deferred work (which is processed before the call it waits for) gives the same order.
_NETWORK_PRIORITY, _TIMER_PRIORITY = 0, 2


def agent_rank(agent: int) -> float:
    """A tie-break in [0, 1), increasing with the agent id, added to an agent's event priorities: so
    simultaneous events of different agents (on a shared cell) run in agent order, whatever the
    order their events were created in (which deferred work changes)."""
    return agent / (agent + 1.0)


class DropReason:
    POLICY_DROP_OLDEST = "queue_full_drop_oldest"
    POLICY_DROP_NEWEST = "queue_full_drop_newest"
    RETRIES_EXHAUSTED = "retries_exhausted"
    TOO_LARGE = "larger_than_budget"
    BLOCKED_AT_EDGE = "queue_full_blocked"  # system mode: tracking cannot wait, the keyframe is not kept


class KeyframeRecord:
    """Everything that happened to one keyframe; one row of messages.parquet."""

    __slots__ = (
        "acked_s",
        "agent",
        "attempt_fates",
        "attempt_times",
        "created_s",
        "drop_reason",
        "dropped_s",
        "in_flight",
        "inserted_s",
        "payload",
        "seq",
        "size_bytes",
    )

    def __init__(self, agent: int, seq: int, size_bytes: int, created_s: float, payload: object = None) -> None:
        self.agent = agent
        self.seq = seq
        self.size_bytes = size_bytes
        self.created_s = created_s
        self.payload = payload  # the real packet bytes in system mode; None in link-only mode
        self.attempt_times: list[float] = []
        self.attempt_fates: list[int] = []
        self.acked_s: float | None = None
        self.dropped_s: float | None = None
        self.drop_reason: str | None = None
        self.inserted_s: float | None = None
        self.in_flight = False

    @property
    def status(self) -> str:
        if self.acked_s is not None:
            return "acked"
        if self.dropped_s is not None:
            return "dropped"
        return "queued"


@dataclass(slots=True)  # slotted: counters are bumped several times per keyframe
class UploaderStats:
    generated: int = 0
    accepted: int = 0
    acked: int = 0
    dropped: int = 0
    blocked_offers: int = 0
    attempts: int = 0
    retransmissions: int = 0
    timeouts: int = 0
    acks_received: int = 0
    duplicate_acks: int = 0
    malformed_acks: int = 0


class EdgeUploader:
    """The edge side: Q_t, the in-flight window, the retransmission timer.

    Every change of Q_t appends `(t_s, q, queue_bytes, fixed_bytes)` to `trace`, where
    `fixed_bytes` = M_0 + W * m_win (+ the backend's bytes in local mode): the exact step function
    of Q_t and of M_edge = fixed_bytes + queue_bytes (eq. 1).

    What the network brings this agent (a copy reaching the cloud, an ACK reaching the edge) is
    kept in one time-ordered heap and processed, each item at its own time and in the order sent,
    whenever the uploader is called, read or woken. Wake-up events are scheduled only where an item
    must be handled at its own time: always, unless the producer has promised its next call
    (`expect_call_at`) and nothing waits on the network (no keyframe ready to send, no waiter for
    space). Then a copy reaching an instant (link-only) cloud before that call and before its ACK
    deadline, and every ACK, are simply processed at that call: the outcome is the same, and a
    link-only round trip costs about one event (the source's) instead of three.

    The copies need not wait at all when the cloud is instant and this agent's copies reach it in
    the order sent (a rate-limited or jitter-free uplink) before a time the run is sure to reach
    (`run_reaches_s`): the cloud's state for an agent is that agent's alone, so its reaction to a
    copy (insert once, the ACK and its fate on the downlink) is computed when the copy is sent, at
    the copy's arrival time, in the same order as at its own event. Only the ACK joins the heap.
    Simultaneous events of different agents run in agent order (`agent_rank`), so the order in
    which events were created, which all this changes, never matters.
    """

    def __init__(
        self,
        env: simpy.Environment,
        agent: int,
        config: ProtocolConfig,
        uplink: Link,
        deliver: Callable[[KeyframeRecord, object, bool, float], float | None],
        fixed_bytes: int = 0,
        instant_cloud: bool = False,
        run_reaches_s: float = 0.0,
    ) -> None:
        self.env = env
        self.agent = agent
        self.config = config
        self.uplink = uplink
        # called at the cloud with (record, payload sent, corrupted, arrival time); returns when an
        # intact ACK sent at once will arrive back (None: no such ACK, e.g. still decoding)
        self._deliver = deliver
        self._instant_cloud = instant_cloud  # deliver() touches only this agent's cloud state, at once
        self.budget_bytes = int(config.budget_mb * 1e6)
        self.max_count = config.max_queue_keyframes
        self.window = config.window
        self._queue: dict[int, KeyframeRecord] = {}  # Q_t, insertion (= seq) ordered
        self.queue_bytes = 0
        self.fixed_bytes = fixed_bytes
        self.records: list[KeyframeRecord] = []
        self.trace: list[tuple[float, int, int, int]] = [(env.now, 0, 0, fixed_bytes)]
        self._ready: list[int] = []  # heap of seqs waiting to be (re)sent, oldest first
        self._in_flight = 0
        self.stats = UploaderStats()
        self._space_waiter: simpy.Event | None = None
        t_ack, t_max = config.ack_timeout_ms / 1000.0, config.max_timeout_ms / 1000.0
        self._t_ack, self._t_max = t_ack, t_max
        self._timeouts = [min(t_ack * config.backoff_factor**k, t_max) for k in range(64)]
        self._adaptive = config.ack_timeout_mode is TimeoutMode.ADAPTIVE
        self._srtt: float | None = None  # RFC 6298 state (adaptive mode)
        self._rttvar = 0.0
        self._deadlines: list[tuple[float, int, int]] = []  # heap of (deadline, seq, attempt)
        self._timer_at = float("inf")  # when the armed retransmission timer fires
        self._next_call_s: float | None = None  # the producer's promised next call (None: no promise)
        # heap of (time_s, order, kind, *item): ACKs (seq, corrupted), copies (_to_cloud_at_arrival)
        self._due: list[tuple[Any, ...]] = []
        self._due_order = itertools.count()  # equal times keep the order the work was created in
        self._wake_s = math.inf  # the earliest wake-up scheduled for the network heap
        # copies reaching the cloud before this time get its reaction computed when sent (see _send):
        # an instant cloud, copies arriving in the order sent, and a time the run is sure to reach
        # (link-only: the sources' stop), so no copy is inserted after the run has ended
        self._react_at_send_before_s = run_reaches_s if instant_cloud and uplink.delivers_in_order else -math.inf
        rank = agent_rank(agent)  # equal-time events of different agents: in agent order, not creation order
        self._network_priority, self._timer_priority = _NETWORK_PRIORITY + rank, _TIMER_PRIORITY + rank

    # --- memory ---------------------------------------------------------------------------------
    def set_fixed_bytes(self, fixed_bytes: int) -> None:
        """The non-queue part of M_edge changed (window content, or the local backend's map)."""
        if self._due:
            self._catch_up()
        if fixed_bytes != self.fixed_bytes:
            self.fixed_bytes = fixed_bytes
            self.trace.append((self.env.now, len(self._queue), self.queue_bytes, fixed_bytes))

    @property
    def m_edge_bytes(self) -> int:
        if self._due:
            self._catch_up()
        return self.fixed_bytes + self.queue_bytes

    @property
    def queue(self) -> dict[int, KeyframeRecord]:
        """Q_t: the keyframes held until acknowledged, by seq (oldest first)."""
        if self._due:
            self._catch_up()
        return self._queue

    # --- producer side ------------------------------------------------------------------------
    def offer(
        self, seq: int, size_bytes: int, created_s: float, payload: object = None, next_call_s: float | None = None
    ) -> Offer:
        """Offer a new keyframe. `next_call_s`: when the producer will offer again (None: it
        promises nothing), as `expect_call_at` states it; given here to save a call per keyframe."""
        if self._due:
            self._catch_up()
        if next_call_s is None and self._next_call_s is not None:
            self._next_call_s = None
            self._wake_for_due()
        else:
            self._next_call_s = next_call_s
        queue = self._queue
        if self.queue_bytes + size_bytes > self.budget_bytes or (
            self.max_count is not None and len(queue) >= self.max_count
        ):
            refused = self._when_full(seq, size_bytes, created_s, payload)
            if refused is not None:
                return refused
        # accepted: a new record at the tail of Q_t (_new_record, inlined: one call less per keyframe)
        record = KeyframeRecord(self.agent, seq, size_bytes, created_s, payload)
        self.records.append(record)
        stats = self.stats
        stats.generated += 1
        stats.accepted += 1
        queue[seq] = record
        self.queue_bytes += size_bytes
        now = self.env._now  # = env.now without the property call (hot path; simpy 4.1, pinned)
        self.trace.append((now, len(queue), self.queue_bytes, self.fixed_bytes))
        if self._in_flight < self.window and not self._ready:
            self._send(record, now)  # the common case: straight onto the link
        else:
            heapq.heappush(self._ready, seq)
            self._wake_for_due()  # an ACK now frees a slot for this keyframe: it must come on time
            self._pump()
        return ACCEPTED

    def _when_full(self, seq: int, size_bytes: int, created_s: float, payload: object) -> Offer | None:
        """Q_t cannot take the keyframe: apply the policy. None: room was made (drop oldest)."""
        if size_bytes > self.budget_bytes:  # could never fit, whatever the policy
            self._drop(self._new_record(seq, size_bytes, created_s, payload), DropReason.TOO_LARGE)
            return DROPPED
        policy = self.config.policy
        if policy is QueuePolicy.BLOCK:
            self.stats.blocked_offers += 1
            return BLOCKED
        if policy is QueuePolicy.DROP_NEWEST:
            self._drop(self._new_record(seq, size_bytes, created_s, payload), DropReason.POLICY_DROP_NEWEST)
            return DROPPED
        while not self._fits(size_bytes):  # drop oldest until the new one fits
            oldest = next(iter(self._queue.values()))
            self._remove(oldest)
            self._drop(oldest, DropReason.POLICY_DROP_OLDEST)
        return None

    def refuse(self, seq: int, size_bytes: int, created_s: float, reason: str) -> None:
        """Count a keyframe the producer could not hold (system mode under the block policy)."""
        if self._due:
            self._catch_up()
        self._drop(self._new_record(seq, size_bytes, created_s, None), reason)

    def _fits(self, size_bytes: int) -> bool:
        if self.max_count is not None and len(self._queue) >= self.max_count:
            return False
        return self.queue_bytes + size_bytes <= self.budget_bytes

    def _new_record(self, seq: int, size_bytes: int, created_s: float, payload: object) -> KeyframeRecord:
        record = KeyframeRecord(self.agent, seq, size_bytes, created_s, payload)
        self.records.append(record)
        self.stats.generated += 1
        return record

    def _drop(self, record: KeyframeRecord, reason: str) -> None:
        record.dropped_s = self.env.now
        record.drop_reason = reason
        record.payload = None
        self.stats.dropped += 1

    def _remove(self, record: KeyframeRecord) -> None:
        queue = self._queue
        del queue[record.seq]
        self.queue_bytes -= record.size_bytes
        if record.in_flight:
            record.in_flight = False
            self._in_flight -= 1
        self.trace.append((self.env.now, len(queue), self.queue_bytes, self.fixed_bytes))
        if self._space_waiter is not None:
            self._notify_space()

    def _notify_space(self) -> None:
        waiter = self._space_waiter
        if waiter is not None:
            self._space_waiter = None
            waiter.succeed()

    def space_freed(self) -> simpy.Event:
        """An event that fires the next time Q_t shrinks (block policy, end-of-run drain)."""
        if self._due:
            self._catch_up()
        if self._space_waiter is None:
            self._space_waiter = self.env.event()
        self._wake_for_due()  # the waiter must wake at the next ACK's arrival
        return self._space_waiter

    # --- sending ---------------------------------------------------------------------------------
    def _pump(self) -> None:
        ready, queue = self._ready, self._queue
        now = self.env._now  # = env.now (hot path)
        while self._in_flight < self.window and ready:
            record = queue.get(heapq.heappop(ready))
            if record is not None and not record.in_flight:  # else released or dropped meanwhile
                self._send(record, now)

    def _send(self, record: KeyframeRecord, now: float) -> None:
        times = record.attempt_times
        attempt = len(times)
        fate, arrival = self.uplink.transmit(now, record.size_bytes)
        times.append(now)
        record.attempt_fates.append(fate)
        record.in_flight = True
        self._in_flight += 1
        stats = self.stats
        stats.attempts += 1
        if attempt:
            stats.retransmissions += 1
        deadline = now + self._timeouts[attempt if attempt < 64 else 63]
        if fate is DELIVERED or fate is CORRUPTED:
            if arrival < self._react_at_send_before_s:
                # an instant cloud that gets this agent's copies in the order sent: its reaction
                # (insert, ACK, the ACK's fate) is known now, computed at the copy's arrival time
                ack_arrival_s = self._deliver(record, record.payload, fate is CORRUPTED, arrival)
                if ack_arrival_s is not None and ack_arrival_s < deadline:
                    return  # an intact ACK comes in time: no timer
            elif self._to_cloud_at_arrival(record, fate is CORRUPTED, arrival, attempt, deadline):
                return
        self._watch(deadline, record.seq, attempt)

    def _to_cloud_at_arrival(
        self, record: KeyframeRecord, corrupted: bool, arrival: float, attempt: int, deadline: float
    ) -> bool:
        """The copy reaches the cloud at `arrival` (processed then, in time order). True: the timer
        is decided there, once the ACK's fate is known (an intact copy arriving before the deadline)."""
        decide_at_arrival = not corrupted and arrival < deadline
        # an instant cloud may handle the copy at the producer's next call, if that comes first and
        # (when the timer waits for it) still before the deadline
        next_call = self._next_call_s if self._instant_cloud else None
        at_next_call = (
            next_call is not None and arrival <= next_call and (not decide_at_arrival or next_call < deadline)
        )
        entry = (
            arrival,
            next(self._due_order),
            _AT_CLOUD,
            record,
            record.payload,
            corrupted,
            attempt,
            deadline if decide_at_arrival else None,
        )  # the bytes on the wire, as sent
        self._push_network(entry, own_time=not at_next_call)
        return decide_at_arrival

    def _watch(self, deadline: float, seq: int, attempt: int) -> None:
        """Retransmit (seq, attempt) at `deadline` unless its ACK came first."""
        heapq.heappush(self._deadlines, (deadline, seq, attempt))
        if deadline < self._timer_at:
            self._arm(deadline)

    def _arm(self, deadline: float) -> None:
        self._timer_at = deadline
        Wakeup(self.env, max(deadline, self.env._now), self._timer_fired, deadline, self._timer_priority)

    def _reach_cloud(self, entry: tuple[Any, ...]) -> None:
        """A copy queued by `_to_cloud_at_arrival` reaches the cloud at its time."""
        at_s, _, _, record, payload, corrupted, attempt, deadline = entry
        ack_arrival_s = self._deliver(record, payload, corrupted, at_s)
        if deadline is not None and (ack_arrival_s is None or ack_arrival_s >= deadline):
            self._watch(deadline, record.seq, attempt)  # no intact ACK before the deadline: arm for it

    def _is_live(self, seq: int, attempt: int) -> KeyframeRecord | None:
        """The record if this (seq, attempt) is still the one in flight, else None (stale entry)."""
        record = self._queue.get(seq)
        if record is None or not record.in_flight or len(record.attempt_times) != attempt + 1:
            return None
        return record

    def _timer_fired(self, event: Wakeup) -> None:
        if event.value != self._timer_at:
            return  # superseded by an earlier deadline that re-armed the timer
        if self._due:
            self._catch_up()
        now = self.env._now  # = env.now (hot path)
        deadlines = self._deadlines
        expired = False
        while deadlines and deadlines[0][0] <= now:
            _, seq, attempt = heapq.heappop(deadlines)
            record = self._is_live(seq, attempt)
            if record is not None:
                self._expire(record, attempt)
                expired = True
        while deadlines and self._is_live(deadlines[0][1], deadlines[0][2]) is None:
            heapq.heappop(deadlines)  # acked or superseded: no need to wake up for it
        self._timer_at = float("inf")
        if expired:
            self._pump()  # may send, and so arm the timer
        if deadlines and deadlines[0][0] < self._timer_at:
            self._arm(deadlines[0][0])

    def _expire(self, record: KeyframeRecord, attempt: int) -> None:
        self.stats.timeouts += 1
        if self._adaptive:  # RFC 6298 5.5: keep the backed-off timeout until a valid sample arrives
            self._set_rto(self._timeouts[0] * self.config.backoff_factor)
        record.in_flight = False
        self._in_flight -= 1
        max_retries = self.config.max_retries
        if max_retries is not None and attempt >= max_retries:
            self._remove(record)
            self._drop(record, DropReason.RETRIES_EXHAUSTED)
        else:
            heapq.heappush(self._ready, record.seq)
            self._wake_for_due()

    # --- ACKs ------------------------------------------------------------------------------------
    def expect_call_at(self, t_s: float | None) -> None:
        """The producer promises to call `offer` again at `t_s` (None: no promise, e.g. it stops or
        is blocked). While a promise stands, work may be deferred to that call (class docstring)."""
        if self._due:
            self._catch_up()
        self._next_call_s = t_s
        if t_s is None:
            self._wake_for_due()

    def ack_on_the_way(self, arrival_s: float, seq: int, corrupted: bool) -> None:
        """The cloud sent an ACK that will arrive at `arrival_s`."""
        heapq.heappush(self._due, (arrival_s, next(self._due_order), _AT_EDGE, seq, corrupted))
        if self._next_call_s is None or self._ready or self._space_waiter is not None:  # not quiet (inlined)
            self._wake_at(arrival_s)

    # --- the network heap ---------------------------------------------------------------------
    def _quiet(self) -> bool:
        """Arrivals may wait for the producer's promised call: nothing is waiting on them."""
        return self._next_call_s is not None and not self._ready and self._space_waiter is None

    def _push_network(self, entry: tuple[Any, ...], own_time: bool) -> None:
        """Something the network brings at `entry[0]`; `own_time`: it must be handled then even when quiet."""
        heapq.heappush(self._due, entry)
        if not self._quiet():
            self._wake_at(entry[0])
        elif own_time:
            Wakeup(self.env, entry[0], self._woken, None, self._network_priority)

    def _wake_for_due(self) -> None:
        """No longer quiet: make sure the heap's next item is handled at its time."""
        if self._due and not self._quiet():
            self._wake_at(self._due[0][0])

    def _wake_at(self, at_s: float) -> None:
        if at_s < self._wake_s:
            self._wake_s = at_s
            Wakeup(self.env, at_s, self._woken, at_s, self._network_priority)

    def _woken(self, event: Wakeup) -> None:
        if event.value == self._wake_s:
            self._wake_s = math.inf
        if self._due:
            self._catch_up()

    def _catch_up(self) -> None:
        """Process what the network has brought by now, in time order, each at its own time."""
        due, now = self._due, self.env._now  # = env.now (hot path)
        while due and due[0][0] <= now:
            entry = heapq.heappop(due)
            if entry[2] == _AT_EDGE:  # (time, order, kind, seq, corrupted)
                self._apply_ack(entry[3], entry[4], entry[0])
            else:
                self._reach_cloud(entry)  # may send an ACK: it joins the heap in time order
        if due and (self._next_call_s is None or self._ready or self._space_waiter is not None):  # not quiet
            self._wake_at(due[0][0])

    def on_ack(self, seq: int, corrupted: bool = False) -> None:
        """An ACK for `seq` arrives now."""
        if self._due:
            self._catch_up()
        self._apply_ack(seq, corrupted, self.env.now)

    def _apply_ack(self, seq: int, corrupted: bool, now: float) -> None:
        stats = self.stats
        if corrupted:
            stats.malformed_acks += 1  # rejected; the timer will resend
            return
        stats.acks_received += 1
        queue = self._queue
        record = queue.pop(seq, None)  # released (the common case of _remove, inlined: one call less per keyframe)
        if record is None:
            stats.duplicate_acks += 1
            return
        record.acked_s = now
        record.payload = None  # release the cached copy
        if self._adaptive and len(record.attempt_times) == 1:  # Karn: only unambiguous samples
            self._update_rto(now - record.attempt_times[0])
        stats.acked += 1
        self.queue_bytes -= record.size_bytes
        if record.in_flight:
            record.in_flight = False
            self._in_flight -= 1
        self.trace.append((now, len(queue), self.queue_bytes, self.fixed_bytes))
        if self._space_waiter is not None:
            self._notify_space()
        if self._ready:
            self._pump()

    def _update_rto(self, rtt_s: float) -> None:
        """RFC 6298 (alpha 1/8, beta 1/4, K = 4), never below T_ack nor above max_timeout_ms."""
        if self._srtt is None:
            self._srtt, self._rttvar = rtt_s, rtt_s / 2.0
        else:
            self._rttvar = 0.75 * self._rttvar + 0.25 * abs(self._srtt - rtt_s)
            self._srtt = 0.875 * self._srtt + 0.125 * rtt_s
        self._set_rto(max(self._t_ack, self._srtt + 4.0 * self._rttvar))

    def _set_rto(self, rto_s: float) -> None:
        rto = min(rto_s, self._t_max)
        factor = self.config.backoff_factor
        self._timeouts = [min(rto * factor**k, self._t_max) for k in range(64)]

    @property
    def rto_s(self) -> float:
        """The current retransmission timeout of a first attempt."""
        return self._timeouts[0]

    @property
    def q_len(self) -> int:
        return len(self.queue)

    @property
    def in_flight(self) -> int:
        if self._due:
            self._catch_up()
        return self._in_flight


@dataclass(slots=True)  # slotted: counters are bumped several times per keyframe
class ReceiverStats:
    received: int = 0
    inserted: int = 0
    duplicates: int = 0
    malformed: int = 0
    acks_sent: int = 0


Ingest = Callable[[KeyframeRecord, object, bool, Callable[[KeyframeRecord, bool], None]], None]


class AgentInbox:
    """The cloud's protocol state for one agent: the seqs it inserted, its counters, its ACK downlink.
    An agent's inbox is touched by that agent's copies only (so an instant cloud's reaction to a
    copy can be computed when it is sent: EdgeUploader._send)."""

    __slots__ = (
        "_ack_bytes",
        "_ack_delay_s",
        "_ingest",
        "_transmit",
        "_uploaders",
        "agent",
        "env",
        "inserted",
        "stats",
    )

    def __init__(
        self,
        env: simpy.Environment,
        agent: int,
        downlink: Link,
        uploaders: dict[int, EdgeUploader],
        ingest: Ingest | None,
        ack_bytes: int,
        ack_delay_s: float,
    ) -> None:
        self.env = env
        self.agent = agent
        self.stats = ReceiverStats()
        self.inserted: set[int] = set()
        self._transmit = downlink.transmit
        self._uploaders = uploaders
        self._ingest = ingest
        self._ack_bytes = ack_bytes
        self._ack_delay_s = ack_delay_s

    def deliver(self, record: KeyframeRecord, payload: object, corrupted: bool, now: float) -> float | None:
        """A copy arrived at `now`. Returns when an intact ACK sent at once will reach the edge, else None."""
        self.stats.received += 1
        if self._ingest is None:  # link-only: insert on arrival
            return self.insert_once(record, not corrupted, now)
        if not corrupted and record.seq in self.inserted:
            return self.insert_once(record, True, now)  # known already: re-ACK without decoding it again
        self._ingest(record, payload, corrupted, self._ingested)
        return None

    def _ingested(self, record: KeyframeRecord, ok: bool) -> None:
        """The ingest hook is done with a copy (system mode)."""
        self.insert_once(record, ok, self.env.now)

    def insert_once(self, record: KeyframeRecord, ok: bool, now: float) -> float | None:
        """Insert a good copy once and ACK it (re-ACK a duplicate: our first ACK was lost), or count it
        as malformed (never ACKed: the edge resends). Returns when an intact ACK will reach the edge."""
        stats = self.stats
        if not ok:
            stats.malformed += 1
            return None
        seq = record.seq
        inserted = self.inserted
        if seq in inserted:  # a lost ACK's resend, or two copies decoding at once
            stats.duplicates += 1
        else:
            inserted.add(seq)
            record.inserted_s = now
            stats.inserted += 1
        fate, arrival = self._transmit(now + self._ack_delay_s, self._ack_bytes)
        stats.acks_sent += 1
        if fate is DELIVERED:
            self._uploaders[self.agent].ack_on_the_way(arrival, seq, False)
            return arrival
        if fate is CORRUPTED:
            self._uploaders[self.agent].ack_on_the_way(arrival, seq, True)
        return None


class CloudReceiver:
    """The cloud side of the protocol: insert each (agent, seq) once, ACK every good arrival.

    Link-only mode inserts on arrival. In system mode an `ingest(record, corrupted, done)` hook
    decodes the real packet bytes that arrived (taking simulated time) and calls `done(record, ok)`;
    the ACK goes out only after a successful decode and insert, and a packet that fails to decode
    is counted as malformed and never ACKed (the edge resends it). Each agent has its own inbox.
    """

    def __init__(
        self,
        env: simpy.Environment,
        config: ProtocolConfig,
        downlinks: dict[int, Link],
        uploaders: dict[int, EdgeUploader],
        ingest: Ingest | None = None,
        ack_delay_s: float = 0.0,
    ) -> None:
        self.env = env
        self.config = config
        self.inboxes = {
            agent: AgentInbox(env, agent, link, uploaders, ingest, config.ack_size_bytes, ack_delay_s)
            for agent, link in downlinks.items()
        }

    @property
    def per_agent(self) -> dict[int, ReceiverStats]:
        return {agent: inbox.stats for agent, inbox in self.inboxes.items()}

    @property
    def inserted(self) -> set[tuple[int, int]]:
        """Every (agent, seq) inserted."""
        return {(agent, seq) for agent, inbox in self.inboxes.items() for seq in inbox.inserted}

    @property
    def stats(self) -> ReceiverStats:
        """The sums over agents."""
        total = ReceiverStats()
        for s in self.per_agent.values():
            for f in fields(ReceiverStats):
                setattr(total, f.name, getattr(total, f.name) + getattr(s, f.name))
        return total

    def deliver(self, record: KeyframeRecord, payload: object, corrupted: bool, now: float) -> float | None:
        """A copy of `record.agent`'s arrived at `now` (AgentInbox.deliver)."""
        return self.inboxes[record.agent].deliver(record, payload, corrupted, now)
