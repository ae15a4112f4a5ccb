"""The edge side of upload-acknowledge-release (the paper's eq. 1 and 3): Q_t, the in-flight window,
the retransmission timer, and the queue policy.

The edge gives each keyframe a sequence number and holds it in Q_t until the cloud's ACK for it
arrives. At most `window` keyframes are in flight; an attempt whose ACK does not come within its
timeout (T_ack, multiplied by `backoff_factor` per retry, capped; or RFC 6298's adaptive timeout) is
sent again. When Q_t is full (bytes budget or count cap), the queue policy decides: each policy is a
subclass overriding one hook, `_when_full` (as SimPy's resources override `_do_put`), and every drop
is counted with a reason.

Events are one-shot `Wakeup`s with bound-method callbacks, not a process per packet. The timer is
armed only for attempts whose intact ACK cannot arrive before their deadline (known once the copy
reaches the cloud), and arrivals wait in `DeferredArrivals` until they must be handled (deferred.py).
When the cloud is instant (link-only) and this agent's copies reach it in the order sent, the
cloud's reaction to a copy (insert once, the ACK and its fate) is computed when the copy is sent,
at the copy's arrival time: the cloud's state for an agent is that agent's alone, so the order is
the same as at the copy's own event. A link-only round trip then costs about one event (the
source's) instead of four.

Reading state (`queue`, `in_flight`, `m_edge_bytes`) never changes it: call `sync()` first to apply
what the network has brought by now.
"""

import abc
import heapq
import math
from collections.abc import Mapping
from functools import partial
from typing import TYPE_CHECKING

import simpy

from simulator.net.config import ProtocolConfig, QueuePolicy, TimeoutMode
from simulator.net.deferred import (
    NETWORK_PRIORITY,
    TIMER_PRIORITY,
    AckAtEdge,
    CopyAtCloud,
    DeferredArrivals,
    agent_rank,
)
from simulator.net.link import CORRUPTED, DELIVERED, Fate
from simulator.net.receiver import AgentInbox
from simulator.net.records import ACCEPTED, BLOCKED, DROPPED, DropReason, Offer, UploaderStats, UploadRecord
from simulator.net.transport import MessageTransport
from simulator.net.wakeup import Wakeup

if TYPE_CHECKING:
    from simulator.net.tcp_transport import AgentStreams

_TIMEOUT_STEPS = 64  # backed-off timeouts precomputed per attempt (beyond: the last)


class EdgeUploader(abc.ABC):
    """One agent's Q_t and its sending. Build the class of its policy (`uploader_class`).

    Every change of Q_t appends `(t_s, q, queue_bytes, fixed_bytes)` to `trace`, where
    `fixed_bytes` = M_0 + W * m_win (+ the backend's bytes in local mode): the exact step function of
    Q_t and of M_edge = fixed_bytes + queue_bytes (eq. 1).

    Deferral needs the producer's help: `offer(..., next_call_s=t)` or `expect_call_at(t)` promises
    the next call at `t` (None: no promise). While the promise stands and nothing waits on the network,
    arrivals wait for that call. `run_reaches_s`: a time the run is sure to reach (link-only: the
    sources' stop); only copies arriving before it get the instant cloud's reaction at send time, so
    no copy is inserted after the run has ended.
    """

    policy: QueuePolicy  # set by each policy's subclass

    def __init__(
        self,
        env: simpy.Environment,
        agent: int,
        config: ProtocolConfig,
        uplink: MessageTransport,
        cloud: AgentInbox,
        fixed_bytes: int = 0,
        run_reaches_s: float = 0.0,
        stream: "AgentStreams | None" = None,
    ) -> None:
        self.env = env
        self.agent = agent
        self.config = config
        self.uplink = uplink
        if stream is not None:  # link.transport tcp: copies go into the agent's TCP stream (tcp_transport.py)
            # (bound here, not kept as an attribute: CPython 3.11 keeps instance attributes fast up to 30)
            self._send = partial(self._send_on_stream, stream)  # type: ignore[method-assign]
            stream.connect(self._copy_on_stream_arrives)
        self._deliver = cloud.deliver  # (record, payload, corrupted, arrival_s) -> intact ACK's arrival or None
        self.budget_bytes = int(config.budget_mb * 1e6)
        self.max_count = config.max_queue_keyframes
        self.window = config.window
        self._queue: dict[int, UploadRecord] = {}  # Q_t, insertion (= seq) ordered
        self.queue_bytes = 0
        self.fixed_bytes = fixed_bytes
        self.records: list[UploadRecord] = []
        self.trace: list[tuple[float, int, int, int]] = [(env.now, 0, 0, fixed_bytes)]
        self._ready: list[int] = []  # heap of seqs waiting to be (re)sent, oldest first
        self._in_flight = 0
        self.stats = UploaderStats()
        self._space_waiter: simpy.Event | None = None
        t_ack, t_max = config.ack_timeout_ms / 1000.0, config.max_timeout_ms / 1000.0
        self._t_ack, self._t_max = t_ack, t_max
        self._timeouts = [min(t_ack * config.backoff_factor**k, t_max) for k in range(_TIMEOUT_STEPS)]
        self._adaptive = config.ack_timeout_mode is TimeoutMode.ADAPTIVE
        self._srtt: float | None = None  # RFC 6298 state (adaptive mode)
        self._rttvar = 0.0
        self._deadlines: list[tuple[float, int, int]] = []  # heap of (deadline, seq, attempt)
        self._timer_at = math.inf  # when the armed retransmission timer fires
        self._next_call_s: float | None = None  # the producer's promised next call (None: no promise)
        rank = agent_rank(agent)  # equal-time events of different agents: in agent order, not creation order
        self._timer_priority = TIMER_PRIORITY + rank
        self._arrivals = DeferredArrivals(
            env, NETWORK_PRIORITY + rank, self.quiet, self._ack_arrives, self._copy_arrives
        )
        cloud.connect(self._arrivals)  # the inbox's ACKs for us go into our arrivals (ack_on_the_way)
        self._instant_cloud = cloud.instant  # deliver() touches only this agent's cloud state, at once
        self._react_at_send_before_s = run_reaches_s if cloud.instant and uplink.delivers_in_order else -math.inf

    # --- reading state (pure: call sync() first) ------------------------------------------------------
    def sync(self) -> None:
        """Apply what the network has brought by now (ACKs, copies at the cloud), in time order."""
        if self._arrivals.heap:
            self._arrivals.run_due()

    @property
    def queue(self) -> Mapping[int, UploadRecord]:
        """Q_t: the keyframes held until acknowledged, by seq (oldest first)."""
        return self._queue

    @property
    def q_len(self) -> int:
        return len(self._queue)

    @property
    def in_flight(self) -> int:
        return self._in_flight

    @property
    def m_edge_bytes(self) -> int:
        return self.fixed_bytes + self.queue_bytes

    @property
    def rto_s(self) -> float:
        """The current retransmission timeout of a first attempt."""
        return self._timeouts[0]

    def quiet(self) -> bool:
        """Arrivals may wait for the producer's promised call: nothing is waiting on them."""
        return self._next_call_s is not None and not self._ready and self._space_waiter is None

    # --- memory ---------------------------------------------------------------------------------
    def set_fixed_bytes(self, fixed_bytes: int) -> None:
        """The non-queue part of M_edge changed (window content, or the local backend's map)."""
        self.sync()
        if fixed_bytes != self.fixed_bytes:
            self.fixed_bytes = fixed_bytes
            self.trace.append((self.env.now, len(self._queue), self.queue_bytes, fixed_bytes))

    # --- producer side ------------------------------------------------------------------------
    def offer(
        self, seq: int, size_bytes: int, created_s: float, payload: object = None, next_call_s: float | None = None
    ) -> Offer:
        """Offer a new keyframe. `next_call_s`: when the producer will offer again (None: it
        promises nothing), as `expect_call_at` states it; given here to save a call per keyframe."""
        arrivals = self._arrivals
        if arrivals.heap:
            arrivals.run_due()
        if next_call_s is None and self._next_call_s is not None:
            self._next_call_s = None
            arrivals.wake_if_needed()
        else:
            self._next_call_s = next_call_s
        queue = self._queue
        if self.queue_bytes + size_bytes > self.budget_bytes or (
            self.max_count is not None and len(queue) >= self.max_count
        ):
            if size_bytes > self.budget_bytes:  # could never fit, whatever the policy
                self._drop(self._new_record(seq, size_bytes, created_s, payload), DropReason.TOO_LARGE)
                return DROPPED
            refused = self._when_full(seq, size_bytes, created_s, payload)
            if refused is not None:
                return refused
        record = self._new_record(seq, size_bytes, created_s, payload)
        self.stats.accepted += 1
        queue[seq] = record  # at the tail of Q_t
        self.queue_bytes += size_bytes
        now = self.env._now  # = env.now without the property call (hot path; simpy 4.1, pinned)
        self.trace.append((now, len(queue), self.queue_bytes, self.fixed_bytes))
        if self._in_flight < self.window and not self._ready:
            self._send(record, now)  # the common case: straight onto the link
        else:
            heapq.heappush(self._ready, seq)
            arrivals.wake_if_needed()  # an ACK now frees a slot for this keyframe: it must come on time
            self._pump()
        return ACCEPTED

    @abc.abstractmethod
    def _when_full(self, seq: int, size_bytes: int, created_s: float, payload: object) -> Offer | None:
        """The queue policy's hook: Q_t cannot take the keyframe (which would fit an empty Q_t).
        Return the offer's outcome, or None once room has been made for it."""

    def refuse(self, seq: int, size_bytes: int, created_s: float, reason: DropReason) -> None:
        """Count a keyframe the producer could not hold (system mode under the block policy)."""
        self.sync()
        self._drop(self._new_record(seq, size_bytes, created_s, None), reason)

    def _fits(self, size_bytes: int, count: int, queue_bytes: int) -> bool:
        if self.max_count is not None and count >= self.max_count:
            return False
        return queue_bytes + size_bytes <= self.budget_bytes

    def _new_record(self, seq: int, size_bytes: int, created_s: float, payload: object) -> UploadRecord:
        record = UploadRecord(self.agent, seq, size_bytes, created_s, payload)
        self.records.append(record)
        self.stats.generated += 1
        return record

    def _drop(self, record: UploadRecord, reason: DropReason) -> None:
        record.dropped_s = self.env.now
        record.drop_reason = reason
        record.payload = None
        self.stats.dropped += 1

    def _release(self, record: UploadRecord, now: float) -> None:
        """Take `record` out of Q_t (acknowledged or dropped)."""
        queue = self._queue
        del queue[record.seq]
        self.queue_bytes -= record.size_bytes
        if record.in_flight:
            record.in_flight = False
            self._in_flight -= 1
        self.trace.append((now, len(queue), self.queue_bytes, self.fixed_bytes))
        if self._space_waiter is not None:
            self._notify_space()

    def _notify_space(self) -> None:
        waiter = self._space_waiter
        if waiter is not None:
            self._space_waiter = None
            waiter.succeed()

    def space_freed(self) -> simpy.Event:
        """An event that fires the next time Q_t shrinks (block policy, end-of-run drain)."""
        self.sync()
        if self._space_waiter is None:
            self._space_waiter = self.env.event()
        self._arrivals.wake_if_needed()  # the waiter must wake at the next ACK's arrival
        return self._space_waiter

    # --- sending ---------------------------------------------------------------------------------
    def _pump(self) -> None:
        ready, queue = self._ready, self._queue
        now = self.env._now  # = env.now (hot path)
        while self._in_flight < self.window and ready:
            record = queue.get(heapq.heappop(ready))
            if record is not None and not record.in_flight:  # else released or dropped meanwhile
                self._send(record, now)

    def _attempt_made(self, record: UploadRecord, now: float, fate: Fate) -> tuple[int, float]:
        """Count an attempt sent now; returns its index and its retransmission deadline."""
        times = record.attempt_times
        attempt = len(times)
        times.append(now)
        record.attempt_fates.append(fate)
        record.in_flight = True
        self._in_flight += 1
        stats = self.stats
        stats.attempts += 1
        if attempt:
            stats.retransmissions += 1
        return attempt, now + self._timeouts[attempt if attempt < _TIMEOUT_STEPS else -1]

    def _send(self, record: UploadRecord, now: float) -> None:
        # (`_attempt_made`'s lines, inlined on purpose: the call cost 630 instructions, 1.2 %, of a
        # link-only fleet round trip; the TCP path, `_send_on_stream`, uses the helper)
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
        deadline = now + self._timeouts[attempt if attempt < _TIMEOUT_STEPS else -1]
        if fate is DELIVERED or fate is CORRUPTED:
            if arrival < self._react_at_send_before_s:
                # an instant cloud that gets this agent's copies in the order sent: its reaction
                # (insert, ACK, the ACK's fate) is known now, computed at the copy's arrival time
                ack_arrival_s = self._deliver(record, record.payload, fate is CORRUPTED, arrival)
                if ack_arrival_s is not None and ack_arrival_s < deadline:
                    return  # an intact ACK comes in time: no timer
            elif self._copy_on_the_way(record, fate is CORRUPTED, arrival, attempt, deadline):
                return
        self._watch(deadline, record.seq, attempt)

    def _send_on_stream(self, stream: "AgentStreams", record: UploadRecord, now: float) -> None:
        """`_send` over TCP: the copy is written into the stream, which calls
        `_copy_on_stream_arrives` when the cloud has all of it. TCP delivers what it accepted, so the
        attempt's fate is `delivered` (still in flight if the run ends first); the timer is armed."""
        stream.send_keyframe(now, record.size_bytes, (record, record.payload))
        attempt, deadline = self._attempt_made(record, now, DELIVERED)
        self._watch(deadline, record.seq, attempt)

    def _copy_on_stream_arrives(self, message: tuple[UploadRecord, object], t_s: float) -> None:
        """A copy written into the TCP stream is fully received by the cloud, now."""
        self.sync()
        record, payload = message
        self._deliver(record, payload, False, t_s)

    def _copy_on_the_way(
        self, record: UploadRecord, corrupted: bool, arrival: float, attempt: int, deadline: float
    ) -> bool:
        """The copy reaches the cloud at `arrival` (handled then, in time order). True: the timer is
        decided there, once the ACK's fate is known (an intact copy arriving before the deadline)."""
        decide_at_arrival = not corrupted and arrival < deadline
        # an instant cloud may handle the copy at the producer's next call, if that comes first and
        # (when the timer waits for it) still before the deadline
        next_call = self._next_call_s if self._instant_cloud else None
        at_next_call = (
            next_call is not None and arrival <= next_call and (not decide_at_arrival or next_call < deadline)
        )
        self._arrivals.add_copy(
            arrival, record, corrupted, attempt, deadline if decide_at_arrival else None, own_time=not at_next_call
        )
        return decide_at_arrival

    def _copy_arrives(self, copy: CopyAtCloud) -> None:
        """A copy queued by `_copy_on_the_way` reaches the cloud, now (its time)."""
        at_s, _, record, corrupted, payload, attempt, deadline = copy
        ack_arrival_s = self._deliver(record, payload, corrupted, at_s)
        if deadline is not None and (ack_arrival_s is None or ack_arrival_s >= deadline):
            self._watch(deadline, record.seq, attempt)  # no intact ACK before the deadline: arm for it

    # --- the retransmission timer -------------------------------------------------------------
    def _watch(self, deadline: float, seq: int, attempt: int) -> None:
        """Retransmit (seq, attempt) at `deadline` unless its ACK came first."""
        heapq.heappush(self._deadlines, (deadline, seq, attempt))
        if deadline < self._timer_at:
            self._arm(deadline)

    def _arm(self, deadline: float) -> None:
        self._timer_at = deadline
        Wakeup(self.env, max(deadline, self.env._now), self._timer_fired, deadline, self._timer_priority)

    def _is_live(self, seq: int, attempt: int) -> UploadRecord | None:
        """The record if this (seq, attempt) is still the one in flight, else None (stale entry)."""
        record = self._queue.get(seq)
        if record is None or not record.in_flight or len(record.attempt_times) != attempt + 1:
            return None
        return record

    def _timer_fired(self, event: Wakeup) -> None:
        if event.value != self._timer_at:
            return  # superseded by an earlier deadline that re-armed the timer
        self.sync()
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
        self._timer_at = math.inf
        if expired:
            self._pump()  # may send, and so arm the timer
        if deadlines and deadlines[0][0] < self._timer_at:
            self._arm(deadlines[0][0])

    def _expire(self, record: UploadRecord, attempt: int) -> None:
        self.stats.timeouts += 1
        if self._adaptive:  # RFC 6298 5.5: keep the backed-off timeout until a valid sample arrives
            self._set_rto(self._timeouts[0] * self.config.backoff_factor)
        record.in_flight = False
        self._in_flight -= 1
        max_retries = self.config.max_retries
        if max_retries is not None and attempt >= max_retries:
            self._release(record, self.env.now)
            self._drop(record, DropReason.RETRIES_EXHAUSTED)
        else:
            heapq.heappush(self._ready, record.seq)
            self._arrivals.wake_if_needed()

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
        self._timeouts = [min(rto * factor**k, self._t_max) for k in range(_TIMEOUT_STEPS)]

    # --- ACKs ------------------------------------------------------------------------------------
    def expect_call_at(self, t_s: float | None) -> None:
        """The producer promises to call `offer` again at `t_s` (None: no promise, e.g. it stops or
        is blocked). While a promise stands, arrivals may wait for that call (deferred.py)."""
        self.sync()
        self._next_call_s = t_s
        if t_s is None:
            self._arrivals.wake_if_needed()

    def _ack_arrives(self, ack: AckAtEdge) -> None:
        """An ACK reaches the edge, now (its time): release the keyframe it names."""
        now, _, record, corrupted = ack
        stats = self.stats
        if corrupted:
            stats.malformed_acks += 1  # rejected; the timer will resend
            return
        stats.acks_received += 1
        if record.acked_s is not None:
            stats.duplicate_acks += 1  # the cloud re-ACKed a resend
            return
        if record.dropped_s is not None:
            stats.late_acks += 1  # the edge gave it up before its ACK came
            return
        record.acked_s = now
        record.payload = None  # release the cached copy
        if self._adaptive and len(record.attempt_times) == 1:  # Karn: only unambiguous samples
            self._update_rto(now - record.attempt_times[0])
        stats.acked += 1
        self._release(record, now)
        if self._ready:
            self._pump()


class BlockingUploader(EdgeUploader):
    """Policy `block`: a full Q_t refuses the keyframe; the producer holds it and offers it again."""

    policy = QueuePolicy.BLOCK

    def _when_full(self, seq: int, size_bytes: int, created_s: float, payload: object) -> Offer | None:
        self.stats.blocked_offers += 1
        return BLOCKED


class DropNewestUploader(EdgeUploader):
    """Policy `drop_newest`: a full Q_t drops the new keyframe."""

    policy = QueuePolicy.DROP_NEWEST

    def _when_full(self, seq: int, size_bytes: int, created_s: float, payload: object) -> Offer | None:
        self._drop(self._new_record(seq, size_bytes, created_s, payload), DropReason.POLICY_DROP_NEWEST)
        return DROPPED


class DropOldestUploader(EdgeUploader):
    """Policy `drop_oldest`: a full Q_t drops its oldest keyframes until the new one fits.

    Only keyframes not in flight are dropped: a copy on the wire cannot be recalled, and dropping
    it would leave a keyframe that the cloud inserts and acknowledges after the edge counted it
    dropped. If dropping every keyframe not in flight would not make room, the new keyframe is
    dropped instead (`queue_full_all_in_flight`) and nothing else is."""

    policy = QueuePolicy.DROP_OLDEST

    def _when_full(self, seq: int, size_bytes: int, created_s: float, payload: object) -> Offer | None:
        victims: list[UploadRecord] = []
        count, queue_bytes = len(self._queue), self.queue_bytes
        for record in self._queue.values():  # oldest first
            if self._fits(size_bytes, count, queue_bytes):
                break
            if not record.in_flight:
                victims.append(record)
                count -= 1
                queue_bytes -= record.size_bytes
        if not self._fits(size_bytes, count, queue_bytes):
            self._drop(self._new_record(seq, size_bytes, created_s, payload), DropReason.POLICY_ALL_IN_FLIGHT)
            return DROPPED
        now = self.env.now
        for record in victims:
            self._release(record, now)
            self._drop(record, DropReason.POLICY_DROP_OLDEST)
        return None


UPLOADER_OF_POLICY: dict[QueuePolicy, type[EdgeUploader]] = {
    cls.policy: cls for cls in (BlockingUploader, DropNewestUploader, DropOldestUploader)
}


def uploader_class(policy: QueuePolicy) -> type[EdgeUploader]:
    """The uploader of a queue policy: `uploader_class(config.policy)(env, agent, config, uplink, inbox)`."""
    return UPLOADER_OF_POLICY[policy]
