"""TCP over slamsim's links, segment by segment: a byte stream of messages per connection.

Each segment (MSS = MTU - header) and each ACK is one `Link.transmit` of its wire size, so the
links' packet-level semantics (drop-tail queue, rate or trace, netem delay and jitter, loss,
outages) apply unchanged. The sender and receiver follow ns-3 3.44's TcpSocketBase and Linux
where they agree, and Linux where they differ (`tcp_ns3.Ns3Connection`: ns-3's rules there):

- sender: slow start and congestion avoidance (`tcp_cc`: CUBIC or NewReno), initial window 10;
  SACK scoreboard (RFC 6675: a segment is lost once `dupack_threshold` SACKed segments lie above
  it, lost segments are sent before new data, `pipe` = bytes in flight); fast retransmit on the
  third duplicate ACK or a lost head, recovery until the recovery point is ACKed, sending by
  proportional rate reduction (RFC 6937, ns-3's default; `recovery: classic`: cwnd = ssthresh);
  RTO (RFC 6298, min 200 ms, doubled per expiry, max 60 s; restarted by each ACK of
  new data and, as Linux does, by a resend of the oldest segment): cwnd = 1 MSS, every
  un-SACKed segment lost, ssthresh not lowered again for the same head. RTT samples from the
  timestamps option, or without it by Karn's rule (no sample from a retransmitted segment).
  Restart after idle as Linux (`tcp_slow_start_after_idle`): idle longer than the RTO with
  nothing in flight halves cwnd per RTO elapsed, not below the initial window.
- receiver: in-order data is consumed at once (the application reads on arrival); ACK every
  second segment or after the delayed-ACK timeout; an out-of-order segment, a duplicate, or a
  segment that fills a hole is ACKed at once, with up to 3 SACK blocks (most recent first);
  advertised window = receive buffer - out-of-order bytes.
- send buffer: the application's bytes enter TCP once they fit in `send_buffer_bytes` counted from
  the oldest unacknowledged byte (the writer blocks meanwhile, as ns-3's and ROS's do).

Not modelled (documented as approximations): Nagle (off, as ROS sets TCP_NODELAY), tail-loss probe and RACK (absent
from ns-3 3.44 too), ECN, pacing.

All connections of a run share one `EventQueue`, so links shared by several agents' flows (a
shared cell) see their packets in time order and the flows interact through the queue.
"""

import bisect
import heapq
import itertools
import math
from collections.abc import Callable
from typing import Any

from simulator.net.config import Recovery, TcpConfig
from simulator.net.link import DELIVERED, Link
from simulator.net.tcp_cc import Window, make_congestion_control

_OPEN, _RECOVERY, _LOSS = 0, 1, 2
_SACK_BLOCKS = 3
_CLOCK_GRANULARITY_S = 0.001


class EventQueue:
    """The time-ordered events of every TCP connection of a run (segments and ACKs arriving,
    timers). `run_until(t)` handles every event at or before t, in time order (ties: FIFO)."""

    __slots__ = ("_heap", "_order", "now")

    def __init__(self) -> None:
        self._heap: list[tuple[float, int, Callable[[Any], None], Any]] = []
        self._order = itertools.count()
        self.now = 0.0

    def at(self, t_s: float, handler: Callable[[Any], None], arg: Any = None) -> None:
        heapq.heappush(self._heap, (t_s, next(self._order), handler, arg))

    def next_time(self) -> float:
        return self._heap[0][0] if self._heap else math.inf

    def run_until(self, t_s: float) -> None:
        heap = self._heap
        while heap and heap[0][0] <= t_s:
            time_s, _, handler, arg = heapq.heappop(heap)
            self.now = time_s
            handler(arg)
        if t_s > self.now:
            self.now = t_s


class Segment:
    __slots__ = ("end", "in_flight", "lost", "retransmitted", "sacked", "sent_s", "start")

    def __init__(self, start: int, end: int, sent_s: float) -> None:
        self.start = start
        self.end = end
        self.sent_s = sent_s
        self.sacked = False
        self.lost = False
        self.in_flight = True  # counted in pipe
        self.retransmitted = False


def _segment_start(seg: Segment) -> int:
    return seg.start


class TcpStats:
    __slots__ = ("acks_sent", "fast_retransmits", "retransmitted_segments", "segments_sent", "timeouts")

    def __init__(self) -> None:
        self.segments_sent = 0
        self.retransmitted_segments = 0
        self.fast_retransmits = 0
        self.timeouts = 0
        self.acks_sent = 0


class TcpConnection:
    """One direction of a byte stream: data segments over `forward`, ACKs over `reverse`, with
    Linux's loss-recovery rules (`tcp_ns3.Ns3Connection`: ns-3 3.44's where they differ).

    `write(now, size, message)` appends a message; `on_delivered(message, t_s)` is called when its
    last byte reaches the receiving application (in order), at that time, from inside the queue.
    """

    REARM_RTO_ON_HEAD_RESEND = True  # Linux re-arms the RTO when it resends the oldest segment

    def __init__(
        self,
        queue: EventQueue,
        config: TcpConfig,
        forward: Link,
        reverse: Link,
        on_delivered: Callable[[Any, float], None],
        handshake_rtt_s: float | None = None,
    ) -> None:
        self.q = queue
        self.config = config
        self.forward = forward
        self.reverse = reverse
        self.on_delivered = on_delivered
        self.stats = TcpStats()
        self.mss = forward.mtu - config.header_bytes
        self.header = config.header_bytes
        self._send_buffer = config.send_buffer_bytes
        self._delack_segments = config.delayed_ack_segments
        self._delack_timeout_s = config.delayed_ack_timeout_ms / 1000.0
        self._forward_transmit = forward.transmit
        self.w = Window(self.mss, config.initial_window_segments)
        self.cc = make_congestion_control(config.congestion_control, self.w, config.hystart, config.cubic_tcp_friendly)
        # sender
        self.app_end = 0  # stream bytes the application has written
        self.una = 0
        self.nxt = 0  # next new byte (everything below was sent at least once)
        self._segs: list[Segment] = []  # outstanding segments from index _head on, by sequence
        self._head = 0
        self.pipe = 0
        self._lost_pending = 0  # segments marked lost and not yet retransmitted
        self.state = _OPEN
        self.recover = 0
        self.dupacks = 0
        self.rwnd = config.receive_buffer_bytes
        self.srtt: float | None = None
        self.rttvar = 0.0
        self.rto = config.initial_rto_ms / 1000.0
        self._min_rto, self._max_rto = config.min_rto_ms / 1000.0, config.max_rto_ms / 1000.0
        self._rto_deadline = math.inf
        self._rto_event_at = math.inf
        self._bytes_acked_carry = 0
        self._last_send_s = -math.inf
        self._cwnd_limited = False
        self._max_pipe = 0
        self._prr_enabled = config.recovery is Recovery.PRR
        self._prr_delivered = self._prr_out = 0
        self._recover_flight = 1
        # receiver
        self.rcv_nxt = 0
        self._ooo: list[list[int]] = []  # out-of-order [start, end) blocks, by sequence
        self._recent_blocks: list[int] = []  # block starts, most recently changed first
        self._ooo_bytes = 0
        self._ts_recent = 0.0
        self._last_ack_sent = 0
        self._unacked_segments = 0
        self._delack_generation = 0
        self._boundaries: list[tuple[int, Any]] = []  # (end offset, message), in stream order
        self._next_boundary = 0
        if handshake_rtt_s is not None:
            self._rtt_sample(handshake_rtt_s)

    # --- application side ----------------------------------------------------------------------
    def write(self, now: float, size_bytes: int, message: Any) -> None:
        """The application writes one message (its bytes follow the ones written before). The
        queue must stand at `now` (`EventQueue.run_until(now)`, or a handler running at `now`)."""
        self.app_end += size_bytes
        self._boundaries.append((self.app_end, message))
        self._send_pending(now)

    @property
    def unsent_bytes(self) -> int:
        return self.app_end - self.nxt

    # --- sender ----------------------------------------------------------------------------------
    def _rtt_sample(self, rtt_s: float) -> None:
        if self.srtt is None:
            self.srtt, self.rttvar = rtt_s, rtt_s / 2.0
        else:
            self.rttvar = 0.75 * self.rttvar + 0.25 * abs(self.srtt - rtt_s)
            self.srtt = 0.875 * self.srtt + 0.125 * rtt_s
        self.rto = self._rto_estimate()

    def _rto_estimate(self) -> float:
        """RFC 6298 2.4: SRTT + max(G, 4 RTTVAR), within [min RTO, max RTO], without backoff."""
        srtt = self.srtt if self.srtt is not None else self.config.initial_rto_ms / 1000.0
        rto = srtt + max(_CLOCK_GRANULARITY_S, 4.0 * self.rttvar)
        return min(max(rto, self._min_rto), self._max_rto)

    def _arm_rto(self, now: float) -> None:
        self._rto_deadline = now + self.rto
        if self._rto_deadline < self._rto_event_at:
            self._rto_event_at = self._rto_deadline
            self.q.at(self._rto_deadline, self._rto_fired)

    def _rto_fired(self, _: Any) -> None:
        now = self.q.now
        self._rto_event_at = math.inf
        if self.una >= self.nxt:
            self._rto_deadline = math.inf
            return
        if now < self._rto_deadline:  # restarted meanwhile: sleep until the new deadline
            self._rto_event_at = self._rto_deadline
            self.q.at(self._rto_deadline, self._rto_fired)
            return
        self.stats.timeouts += 1
        head = self._segs[self._head]
        w = self.w
        if self.state != _LOSS or not head.retransmitted:
            w.ssthresh = self.cc.ssthresh_on_loss(self.pipe)
        w.cwnd = w.mss
        self.state = _LOSS
        self.recover = self.nxt
        self.dupacks = 0
        self.cc.on_timeout(self.nxt, now)
        segs = self._segs
        for i in range(self._head, len(segs)):
            seg = segs[i]
            if not seg.sacked:  # every un-SACKed segment, a retransmission in flight too, is presumed lost
                if not seg.lost:
                    seg.lost = True
                    self._lost_pending += 1
                seg.in_flight = False
        self.pipe = 0
        self.rto = min(self.rto * 2.0, self._max_rto)
        self._rto_deadline = math.inf
        self._send_pending(now)

    def _transmit(self, seg: Segment, now: float) -> None:
        fate, arrival = self._forward_transmit(now, seg.end - seg.start + self.header)
        seg.sent_s = now
        seg.in_flight = True
        self.pipe += seg.end - seg.start
        if self.state == _RECOVERY:
            self._prr_out += seg.end - seg.start
        if self.pipe > self._max_pipe:
            self._max_pipe = self.pipe
        self._last_send_s = now
        self.stats.segments_sent += 1
        if fate is DELIVERED:  # else lost, refused by the queue, or corrupted (dropped by the checksum)
            self.q.at(arrival, self._on_segment, (seg.start, seg.end, now))
        if self._rto_deadline == math.inf:
            self._arm_rto(now)

    def _restart_after_idle(self, now: float) -> None:
        """Linux tcp_cwnd_restart: idle longer than the RTO with nothing in flight."""
        idle = now - self._last_send_s
        if self.una < self.nxt or idle <= self.rto:
            return
        w = self.w
        restart = min(self.config.initial_window_segments * w.mss, w.cwnd)
        w.ssthresh = max(w.ssthresh, (w.cwnd >> 1) + (w.cwnd >> 2))
        cwnd = w.cwnd
        while idle > self.rto and cwnd > restart:
            cwnd >>= 1
            idle -= self.rto
        w.cwnd = max(cwnd, restart)

    def _send_pending(self, now: float) -> None:
        w, mss = self.w, self.mss
        if self.config.restart_after_idle and self.nxt == self.una and self.nxt < self.app_end:
            self._restart_after_idle(now)
        while True:
            room = w.cwnd - self.pipe
            if self._lost_pending:
                seg = self._first_lost()
                length = seg.end - seg.start
                if room < mss and length > room:
                    self._cwnd_limited = True
                    return
                self._retransmit(seg, now)
                if self.REARM_RTO_ON_HEAD_RESEND and seg is self._segs[self._head]:
                    self._arm_rto_restart(now)  # Linux re-arms the timer when it resends the head
                continue
            sendable_end = min(self.app_end, self.una + self._send_buffer)
            if self.nxt >= sendable_end:
                return
            length = min(mss, sendable_end - self.nxt)
            if room < mss and length > room:
                self._cwnd_limited = True
                return
            if self.nxt + length > self.una + self.rwnd:
                return
            self._send_new(length, now)

    def _send_new(self, length: int, now: float) -> None:
        seg = Segment(self.nxt, self.nxt + length, now)
        self._segs.append(seg)
        self.nxt += length
        self._transmit(seg, now)

    def _retransmit(self, seg: Segment, now: float) -> None:
        """Send `seg` again: a lost one (marked, not yet resent), or one still counted in flight."""
        if seg.lost:
            seg.lost = False
            self._lost_pending -= 1
        elif seg.in_flight:
            seg.in_flight = False
            self.pipe -= seg.end - seg.start
        seg.retransmitted = True
        self.stats.retransmitted_segments += 1
        self._transmit(seg, now)

    def _first_lost(self) -> Segment:
        segs = self._segs
        for i in range(self._head, len(segs)):
            seg = segs[i]
            if seg.lost and not seg.sacked and not seg.in_flight:
                return seg
        raise AssertionError("lost segment count out of step")

    def _on_ack(self, ack_info: tuple[int, tuple[tuple[int, int], ...], float, int]) -> None:
        ack, blocks, ts_echo, rwnd = ack_info
        now = self.q.now
        self.rwnd = rwnd
        newly_sacked = self._apply_sack(blocks) if blocks else 0
        w = self.w
        if ack > self.una:
            karn_sent_s, fresh_bytes = self._pop_acked(ack)
            if self.config.timestamps:
                self._rtt_sample(now - ts_echo)
                self.cc.on_rtt(now, now - ts_echo, self.nxt)
            elif karn_sent_s is not None:
                self._rtt_sample(now - karn_sent_s)
                self.cc.on_rtt(now, now - karn_sent_s, self.nxt)
            self.una = ack
            self.dupacks = 0
            if self.state == _RECOVERY:
                if ack >= self.recover:
                    self.state = _OPEN
                    w.cwnd = w.ssthresh
                else:
                    self._prr(fresh_bytes + newly_sacked)
            else:
                if self.state == _LOSS and ack >= self.recover:
                    self.state = _OPEN
                # the bytes delivered by this ACK (ns-3's currentDelivered, Linux's acked_sacked)
                self._bytes_acked_carry += fresh_bytes + newly_sacked
                segments = self._bytes_acked_carry // self.mss
                self._bytes_acked_carry %= self.mss
                if self._may_grow():
                    self.cc.increase(now, segments, ack, self.nxt)
            self._cwnd_limited = False
            self._max_pipe = self.pipe
            if self.una < self.nxt:
                self._arm_rto_restart(now)
            else:
                self._rto_deadline = math.inf
        elif ack == self.una and self.una < self.nxt and (newly_sacked or not blocks):
            self.dupacks += 1
            if self.state == _OPEN and (
                self.dupacks >= self.config.dupack_threshold or self._segs[self._head].lost
            ):
                self._enter_recovery(newly_sacked, now)
            elif self.state == _RECOVERY:
                self._prr(newly_sacked)
        self._send_pending(now)

    def _prr(self, delivered_bytes: int) -> None:
        """RFC 6937 proportional rate reduction (with slow-start reduction bound), ns-3's default
        recovery: during recovery, send about ssthresh / flight size of what is delivered."""
        if not self._prr_enabled:
            return
        w = self.w
        self._prr_delivered += delivered_bytes
        if self.pipe > w.ssthresh:
            sndcnt = -(-self._prr_delivered * w.ssthresh // self._recover_flight) - self._prr_out
        else:
            limit = max(self._prr_delivered - self._prr_out, delivered_bytes) + self.mss
            sndcnt = min(w.ssthresh - self.pipe, limit)
        w.cwnd = self.pipe + max(sndcnt, 0)

    def _may_grow(self) -> bool:
        """Linux tcp_is_cwnd_limited: in slow start while cwnd < 2 x the most in flight, else only
        if the window held back data since the last ACK."""
        if not self.config.grow_only_when_cwnd_limited:
            return True
        w = self.w
        if w.cwnd < w.ssthresh:
            return w.cwnd < 2 * self._max_pipe
        return self._cwnd_limited

    def _arm_rto_restart(self, now: float) -> None:
        """RFC 6298 5.3: an ACK of new data restarts the timer."""
        self._rto_deadline = now + self.rto
        if self._rto_deadline < self._rto_event_at:
            self._rto_event_at = self._rto_deadline
            self.q.at(self._rto_deadline, self._rto_fired)

    def _enter_recovery(self, delivered_bytes: int, now: float) -> None:
        w = self.w
        self.stats.fast_retransmits += 1
        w.ssthresh = self.cc.ssthresh_on_loss(self.pipe)
        self.recover = self.nxt
        self.state = _RECOVERY
        head = self._segs[self._head]
        if not head.sacked and not head.lost and not head.retransmitted:
            self._mark_lost(head)
        if not self._prr_enabled:
            w.cwnd = w.ssthresh
            return
        self._prr_delivered = self._prr_out = 0
        self._recover_flight = max(self.nxt - self.una, 1)
        self._prr(delivered_bytes)
        if head.lost:  # the fast retransmit goes out whatever the window (ns-3, Linux)
            self._retransmit(head, now)
            self._arm_rto_restart(now)

    def _mark_lost(self, seg: Segment) -> None:
        seg.lost = True
        if seg.in_flight:
            seg.in_flight = False
            self.pipe -= seg.end - seg.start
        self._lost_pending += 1

    def _pop_acked(self, ack: int) -> tuple[float | None, int]:
        """Drop the segments below `ack`. Returns the send time of the last one if it was never
        retransmitted (Karn's rule; else None), and the bytes among them not SACKed before."""
        segs, i = self._segs, self._head
        karn: float | None = None
        fresh = 0
        while i < len(segs) and segs[i].end <= ack:
            seg = segs[i]
            if seg.in_flight:
                self.pipe -= seg.end - seg.start
            if seg.sacked:
                pass
            else:
                fresh += seg.end - seg.start
                if seg.lost:
                    self._lost_pending -= 1
            karn = None if seg.retransmitted else seg.sent_s
            i += 1
        self._head = i
        if i > 256 and i * 2 > len(segs):
            del segs[:i]
            self._head = 0
        return karn, fresh

    def _apply_sack(self, blocks: tuple[tuple[int, int], ...]) -> int:
        """Mark SACKed segments; then RFC 6675 IsLost. Returns the bytes newly SACKed."""
        segs, head = self._segs, self._head
        newly = 0
        for start, end in blocks:
            if end <= self.una:
                continue
            j = bisect.bisect_left(segs, start, lo=head, key=_segment_start)
            while j < len(segs) and segs[j].end <= end:
                seg = segs[j]
                if not seg.sacked:
                    seg.sacked = True
                    newly += seg.end - seg.start
                    if seg.in_flight:
                        seg.in_flight = False
                        self.pipe -= seg.end - seg.start
                    if seg.lost:
                        seg.lost = False
                        self._lost_pending -= 1
                j += 1
        if newly:
            self._mark_lost_by_sack()
        return newly

    def _mark_lost_by_sack(self) -> None:
        """RFC 6675 IsLost, from the top down. Below a segment an earlier pass marked lost (or that
        was resent since), every un-SACKed segment was marked then: stop there."""
        threshold = self.config.dupack_threshold
        sacked_above = 0
        segs = self._segs
        for i in range(len(segs) - 1, self._head - 1, -1):
            seg = segs[i]
            if seg.sacked:
                sacked_above += 1
            elif sacked_above >= threshold:
                if seg.lost or seg.retransmitted:
                    return
                self._mark_lost(seg)

    # --- receiver --------------------------------------------------------------------------------
    def _on_segment(self, seg: tuple[int, int, float]) -> None:
        start, end, sent_s = seg
        now = self.q.now
        if end <= self.rcv_nxt:  # a duplicate: ACK at once
            self._send_ack(now)
            return
        if start <= self.rcv_nxt:
            had_hole = bool(self._ooo)
            if start <= self._last_ack_sent:  # RFC 7323: echo the oldest segment not yet ACKed
                self._ts_recent = sent_s
            self.rcv_nxt = end
            self._merge_in_order()
            self._deliver(now)
            if had_hole:
                self._send_ack(now)
                return
            self._unacked_segments += 1
            if self._unacked_segments >= self._delack_segments:
                self._send_ack(now)
            elif self._unacked_segments == 1:
                self.q.at(now + self._delack_timeout_s, self._delack_fired, self._delack_generation)
            return
        self._add_block(start, end)
        self._send_ack(now)

    def _merge_in_order(self) -> None:
        ooo = self._ooo
        while ooo and ooo[0][0] <= self.rcv_nxt:
            block = ooo.pop(0)
            self._ooo_bytes -= block[1] - block[0]
            if block[0] in self._recent_blocks:
                self._recent_blocks.remove(block[0])
            if block[1] > self.rcv_nxt:
                self.rcv_nxt = block[1]

    def _add_block(self, start: int, end: int) -> None:
        ooo = self._ooo
        i = 0
        while i < len(ooo) and ooo[i][1] < start:
            i += 1
        new = [start, end]
        # merge every block touching [start, end)
        while i < len(ooo) and ooo[i][0] <= new[1]:
            block = ooo.pop(i)
            self._ooo_bytes -= block[1] - block[0]
            if block[0] in self._recent_blocks:
                self._recent_blocks.remove(block[0])
            new = [min(new[0], block[0]), max(new[1], block[1])]
        ooo.insert(i, new)
        self._ooo_bytes += new[1] - new[0]
        self._recent_blocks.insert(0, new[0])

    def _deliver(self, now: float) -> None:
        boundaries = self._boundaries
        while self._next_boundary < len(boundaries) and boundaries[self._next_boundary][0] <= self.rcv_nxt:
            self.on_delivered(boundaries[self._next_boundary][1], now)
            self._next_boundary += 1
        if self._next_boundary > 1024:
            del boundaries[: self._next_boundary]
            self._next_boundary = 0

    def _delack_fired(self, generation: int) -> None:
        if generation == self._delack_generation and self._unacked_segments:
            self._send_ack(self.q.now)

    def _send_ack(self, now: float) -> None:
        self._unacked_segments = 0
        self._delack_generation += 1
        self._last_ack_sent = self.rcv_nxt
        blocks: tuple[tuple[int, int], ...] = ()
        if self._ooo:
            by_start = {b[0]: b[1] for b in self._ooo}
            recent = self._recent_blocks[:_SACK_BLOCKS]
            blocks = tuple((start, by_start[start]) for start in recent if start in by_start)
        size = self.header + (2 + 8 * len(blocks) + 2 if blocks else 0)
        fate, arrival = self.reverse.transmit(now, size)
        self.stats.acks_sent += 1
        if fate is DELIVERED:
            rwnd = self.config.receive_buffer_bytes - self._ooo_bytes
            self.q.at(arrival, self._on_ack, (self.rcv_nxt, blocks, self._ts_recent, rwnd))
