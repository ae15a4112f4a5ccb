"""Upload-acknowledge-release (the paper's eq. 1 and 3) as SimPy callbacks.

The edge gives each keyframe a sequence number and holds it in Q_t until the cloud's ACK for
(agent, seq) arrives. At most `window` keyframes are in flight; an attempt whose ACK does not come
within its timeout (T_ack, multiplied by `backoff_factor` per retry, capped) is sent again. The
cloud inserts each (agent, seq) once and re-ACKs duplicates (the first ACK was lost). When Q_t is
full (bytes budget or count cap), the queue policy decides, and every drop is counted with a reason.

Events are plain `Timeout`s with bound-method callbacks: a keyframe round trip costs about four
events (uplink arrival, ACK arrival, ACK timer, and the source's own), not a process per packet.
"""

import heapq
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

import simpy

from simulator.net.config import ProtocolConfig, QueuePolicy, TimeoutMode
from simulator.net.link import Fate, Link


class Offer(Enum):
    ACCEPTED = "accepted"
    BLOCKED = "blocked"  # policy block: the producer must hold the keyframe and retry later
    DROPPED = "dropped"  # policy drop_newest: the new keyframe was dropped (and counted)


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


@dataclass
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
    """

    def __init__(
        self,
        env: simpy.Environment,
        agent: int,
        config: ProtocolConfig,
        uplink: Link,
        deliver: Callable[[KeyframeRecord, object, bool], None],
        fixed_bytes: int = 0,
    ) -> None:
        self.env = env
        self.agent = agent
        self.config = config
        self.uplink = uplink
        self._deliver = deliver  # called at the cloud at arrival time: (record, payload sent, corrupted)
        self.budget_bytes = int(config.budget_mb * 1e6)
        self.max_count = config.max_queue_keyframes
        self.window = config.window
        self.queue: dict[int, KeyframeRecord] = {}  # Q_t, insertion (= seq) ordered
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

    # --- memory ---------------------------------------------------------------------------------
    def set_fixed_bytes(self, fixed_bytes: int) -> None:
        """The non-queue part of M_edge changed (window content, or the local backend's map)."""
        if fixed_bytes != self.fixed_bytes:
            self.fixed_bytes = fixed_bytes
            self.trace.append((self.env.now, len(self.queue), self.queue_bytes, fixed_bytes))

    @property
    def m_edge_bytes(self) -> int:
        return self.fixed_bytes + self.queue_bytes

    # --- producer side ------------------------------------------------------------------------
    def offer(self, seq: int, size_bytes: int, created_s: float, payload: object = None) -> Offer:
        if self.queue_bytes + size_bytes <= self.budget_bytes and (
            self.max_count is None or len(self.queue) < self.max_count
        ):
            self._accept(seq, size_bytes, created_s, payload)
            return Offer.ACCEPTED
        if size_bytes > self.budget_bytes:  # could never fit, whatever the policy
            self._drop(self._new_record(seq, size_bytes, created_s, payload), DropReason.TOO_LARGE)
            return Offer.DROPPED
        policy = self.config.policy
        if policy is QueuePolicy.BLOCK:
            self.stats.blocked_offers += 1
            return Offer.BLOCKED
        if policy is QueuePolicy.DROP_NEWEST:
            self._drop(self._new_record(seq, size_bytes, created_s, payload), DropReason.POLICY_DROP_NEWEST)
            return Offer.DROPPED
        while not self._fits(size_bytes):  # drop oldest until the new one fits
            oldest = next(iter(self.queue.values()))
            self._remove(oldest)
            self._drop(oldest, DropReason.POLICY_DROP_OLDEST)
        self._accept(seq, size_bytes, created_s, payload)
        return Offer.ACCEPTED

    def refuse(self, seq: int, size_bytes: int, created_s: float, reason: str) -> None:
        """Count a keyframe the producer could not hold (system mode under the block policy)."""
        self._drop(self._new_record(seq, size_bytes, created_s, None), reason)

    def _fits(self, size_bytes: int) -> bool:
        if self.max_count is not None and len(self.queue) >= self.max_count:
            return False
        return self.queue_bytes + size_bytes <= self.budget_bytes

    def _new_record(self, seq: int, size_bytes: int, created_s: float, payload: object) -> KeyframeRecord:
        record = KeyframeRecord(self.agent, seq, size_bytes, created_s, payload)
        self.records.append(record)
        self.stats.generated += 1
        return record

    def _accept(self, seq: int, size_bytes: int, created_s: float, payload: object) -> None:
        record = self._new_record(seq, size_bytes, created_s, payload)
        self.stats.accepted += 1
        queue = self.queue
        queue[seq] = record
        self.queue_bytes += size_bytes
        self.trace.append((self.env.now, len(queue), self.queue_bytes, self.fixed_bytes))
        if self._in_flight < self.window and not self._ready:
            self._send(record)  # the common case: straight onto the link
        else:
            heapq.heappush(self._ready, seq)
            self._pump()

    def _drop(self, record: KeyframeRecord, reason: str) -> None:
        record.dropped_s = self.env.now
        record.drop_reason = reason
        record.payload = None
        self.stats.dropped += 1

    def _remove(self, record: KeyframeRecord) -> None:
        queue = self.queue
        del queue[record.seq]
        self.queue_bytes -= record.size_bytes
        if record.in_flight:
            record.in_flight = False
            self._in_flight -= 1
        self.trace.append((self.env.now, len(queue), self.queue_bytes, self.fixed_bytes))
        waiter = self._space_waiter
        if waiter is not None:
            self._space_waiter = None
            waiter.succeed()

    def space_freed(self) -> simpy.Event:
        """An event that fires the next time Q_t shrinks (block policy, end-of-run drain)."""
        if self._space_waiter is None:
            self._space_waiter = self.env.event()
        return self._space_waiter

    # --- sending ---------------------------------------------------------------------------------
    def _pump(self) -> None:
        ready, queue = self._ready, self.queue
        while self._in_flight < self.window and ready:
            record = queue.get(heapq.heappop(ready))
            if record is not None and not record.in_flight:  # else released or dropped meanwhile
                self._send(record)

    def _send(self, record: KeyframeRecord) -> None:
        env = self.env
        now = env.now
        attempt = len(record.attempt_times)
        fate, arrival = self.uplink.transmit(now, record.size_bytes)
        record.attempt_times.append(now)
        record.attempt_fates.append(fate)
        record.in_flight = True
        self._in_flight += 1
        stats = self.stats
        stats.attempts += 1
        if attempt:
            stats.retransmissions += 1
        if fate is Fate.DELIVERED or fate is Fate.CORRUPTED:
            delay = arrival - now
            value = (record, record.payload, fate is Fate.CORRUPTED)  # the bytes on the wire, even if dropped later
            env.timeout(delay if delay > 0.0 else 0.0, value).callbacks.append(self._arrived)
        deadline = now + self._timeouts[attempt if attempt < 64 else 63]
        heapq.heappush(self._deadlines, (deadline, record.seq, attempt))
        if deadline < self._timer_at:
            self._arm(deadline)

    def _arm(self, deadline: float) -> None:
        self._timer_at = deadline
        delay = deadline - self.env.now
        self.env.timeout(delay if delay > 0.0 else 0.0, deadline).callbacks.append(self._timer_fired)

    def _arrived(self, event: simpy.Event) -> None:
        record, payload, corrupted = event._value  # a processed Timeout's value
        self._deliver(record, payload, corrupted)

    def _is_live(self, seq: int, attempt: int) -> KeyframeRecord | None:
        """The record if this (seq, attempt) is still the one in flight, else None (stale entry)."""
        record = self.queue.get(seq)
        if record is None or not record.in_flight or len(record.attempt_times) != attempt + 1:
            return None
        return record

    def _timer_fired(self, event: simpy.Event) -> None:
        if event.value != self._timer_at:
            return  # superseded by an earlier deadline that re-armed the timer
        now = self.env.now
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

    # --- ACKs ------------------------------------------------------------------------------------
    def on_ack(self, seq: int, corrupted: bool = False) -> None:
        stats = self.stats
        if corrupted:
            stats.malformed_acks += 1  # rejected; the timer will resend
            return
        stats.acks_received += 1
        record = self.queue.get(seq)
        if record is None:
            stats.duplicate_acks += 1
            return
        record.acked_s = self.env.now
        record.payload = None  # release the cached copy
        if self._adaptive and len(record.attempt_times) == 1:  # Karn: only unambiguous samples
            self._update_rto(record.acked_s - record.attempt_times[0])
        stats.acked += 1
        self._remove(record)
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
        return self._in_flight


@dataclass
class ReceiverStats:
    received: int = 0
    inserted: int = 0
    duplicates: int = 0
    malformed: int = 0
    acks_sent: int = 0


Ingest = Callable[[KeyframeRecord, object, bool, Callable[[KeyframeRecord, bool], None]], None]


class CloudReceiver:
    """The cloud side of the protocol: insert each (agent, seq) once, ACK every good arrival.

    Link-only mode inserts on arrival. In system mode an `ingest(record, corrupted, done)` hook
    decodes the real packet bytes that arrived (taking simulated time) and calls `done(record, ok)`; the ACK goes out
    only after a successful decode and insert, and a packet that fails to decode is counted as
    malformed and never ACKed (the edge resends it).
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
        self.downlinks = downlinks
        self.uploaders = uploaders
        self._ingest = ingest
        self.ack_delay_s = ack_delay_s
        self.inserted: set[tuple[int, int]] = set()
        self.per_agent: defaultdict[int, ReceiverStats] = defaultdict(ReceiverStats)
        self._ack_bytes = config.ack_size_bytes

    @property
    def stats(self) -> ReceiverStats:
        """The sums over agents."""
        total = ReceiverStats()
        for s in self.per_agent.values():
            for key, value in vars(s).items():
                setattr(total, key, getattr(total, key) + value)
        return total

    def deliver(self, record: KeyframeRecord, payload: object, corrupted: bool) -> None:
        self.per_agent[record.agent].received += 1
        if not corrupted and (record.agent, record.seq) in self.inserted:
            self._duplicate(record)
        elif self._ingest is not None:
            self._ingest(record, payload, corrupted, self._ingested)
        else:
            self._ingested(record, not corrupted)

    def _ingested(self, record: KeyframeRecord, ok: bool) -> None:
        agent_stats = self.per_agent[record.agent]
        if not ok:
            agent_stats.malformed += 1
            return
        key = (record.agent, record.seq)
        if key in self.inserted:  # two copies were decoding at once
            self._duplicate(record)
            return
        self.inserted.add(key)
        record.inserted_s = self.env.now
        agent_stats.inserted += 1
        self.send_ack(record.agent, record.seq)

    def _duplicate(self, record: KeyframeRecord) -> None:
        self.per_agent[record.agent].duplicates += 1
        self.send_ack(record.agent, record.seq)  # our first ACK was lost: acknowledge again

    def send_ack(self, agent: int, seq: int) -> None:
        env = self.env
        now = env.now
        fate, arrival = self.downlinks[agent].transmit(now + self.ack_delay_s, self._ack_bytes)
        self.per_agent[agent].acks_sent += 1
        if fate is Fate.DELIVERED or fate is Fate.CORRUPTED:
            delay = arrival - now
            value = (self.uploaders[agent].on_ack, seq, fate is Fate.CORRUPTED)
            env.timeout(delay if delay > 0.0 else 0.0, value).callbacks.append(self._ack_arrived)

    @staticmethod
    def _ack_arrived(event: simpy.Event) -> None:
        on_ack, seq, corrupted = event._value  # a processed Timeout's value
        on_ack(seq, corrupted)
