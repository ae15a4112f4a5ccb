"""One direction of a network link, computed per message in closed form.

Order of effects, as on a real bottleneck: drop-tail admission to the queue, FIFO serialization
over the link's service curve (bandwidth, trace, outages), then propagation delay with jitter,
loss and corruption. Without a rate limit, jitter larger than the spacing reorders messages.
With one, netem's rule holds (Linux >= 4.15, `sch_netem.c` since "netem: fix delay calculation in
rate extension"): send_time = max(now + delay, last_send_time) + tx_time, so order is kept and
consecutive arrivals are at least one transmission time apart. In service-curve terms: with
jitter, a message meets the bottleneck after its jittered delay (netem's order: delay, then rate),
never before the message sent before it, and is served FIFO over the curve (for a constant rate
exactly netem's formula; a message never uses capacity from before it was sent); without jitter
it is Mahimahi's order (`mm-delay` outside `mm-link`: the link, then the delay). On a trace the
two orders meet the trace's opportunities shifted by the delay.
The queue limit applies to what waits for the bottleneck (Mahimahi's droptail queue), not to what
is already propagating. With `loss_unit: message` a message enters the queue whole or not at all
(the paper's relay node forwards messages); with `loss_unit: packet` its packets are offered one by
one, as to Linux `bfifo`/`pfifo` or Mahimahi's droptail: each that fits is admitted (after the full
packets that fit, a short last fragment still is) and uses capacity although the message is lost.
"""

import itertools
import math
from collections import deque
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path

import numpy as np

from simulator.net.config import LinkConfig, LossUnit
from simulator.net.delay import DelaySampler
from simulator.net.loss import NoLossModel, make_loss_model
from simulator.net.outages import is_off, outage_windows
from simulator.net.random_stream import uniform_stream
from simulator.net.service_curve import ConstantRate, OutageCurve, ServiceCurve
from simulator.net.traces import load_trace_curve
from simulator.rng import component_rng


class Fate(IntEnum):
    DELIVERED = 0
    LOST = 1  # loss model (or outage drop) on the way
    QUEUE_FULL = 2  # drop-tail at the bottleneck queue
    CORRUPTED = 3  # arrives, but with a flipped byte: the receiver must reject it


FATE_NAMES = {f: f.name.lower() for f in Fate}

# An enum member lookup (Fate.DELIVERED) costs ~0.2 µs on CPython 3.11, more than the rest of a
# comparison; the per-message paths use these module-level names instead.
DELIVERED, LOST, QUEUE_FULL, CORRUPTED = Fate.DELIVERED, Fate.LOST, Fate.QUEUE_FULL, Fate.CORRUPTED


@dataclass(slots=True)  # slotted: counters are bumped several times per keyframe
class LinkStats:
    messages_sent: int = 0
    bytes_offered: int = 0
    bytes_admitted: float = 0.0  # into the bottleneck queue, later-lost ones too (served: Link.bytes_served_by)
    delivered: int = 0
    lost: int = 0
    queue_full: int = 0
    corrupted: int = 0


class Link:
    """A link direction. `transmit(now, size)` returns (fate, arrival time at the far end)."""

    def __init__(self, config: LinkConfig, run_seed: int, name: str, horizon_s: float, base_dir: Path | None = None):
        self.config = config
        self.name = name
        self.stats = LinkStats()
        self.mtu = config.mtu_bytes
        self.per_packet = config.loss_unit is LossUnit.PACKET
        # (CPython 3.11 keeps an instance's attributes fast while the class has at most 30 of them:
        # the delay and loss models are locals, only their draws are kept)
        delay = DelaySampler(
            config.delay_ms / 1000.0,
            config.jitter_ms / 1000.0,
            config.jitter_distribution,
            config.jitter_correlation,
            component_rng(run_seed, name, "delay"),
        )
        loss = make_loss_model(config.loss, component_rng(run_seed, name, "loss"))
        lossy = not isinstance(loss, NoLossModel)
        self._lost_packets = loss.lost if lossy and self.per_packet else None  # (n packets) -> lost
        self._lost_message = loss.message_losses() if lossy and not self.per_packet else None  # () -> lost
        self._corrupt_uniforms = uniform_stream(component_rng(run_seed, name, "corrupt"))
        self._corrupt_rate = config.corrupt_rate
        self._sample_delay = delay.sample if config.jitter_ms > 0 else None
        self._fixed_delay_s = config.delay_ms / 1000.0
        # a rate-limited link adds the delay after the bottleneck only without jitter (module docstring)
        self._delay_after_s = 0.0 if config.jitter_ms > 0 else self._fixed_delay_s
        self.outages = outage_windows(config.outages, horizon_s, component_rng(run_seed, name, "outages"))
        self._has_outages = bool(self.outages.size)
        self.curve = self._service_curve(config, base_dir)
        self._constant_rate = self.curve.rate_bytes_per_s if isinstance(self.curve, ConstantRate) else 0.0
        # the two common links get a `transmit` with only their steps (a subclass's own transmit stays)
        simple = not self.per_packet and not self._corrupt_rate and type(self).transmit is Link.transmit
        if simple and self.curve is None and not self._has_outages:
            self.transmit = self._transmit_delay_only  # type: ignore[method-assign]
        elif simple and self._constant_rate:
            self.transmit = self._transmit_constant_rate  # type: ignore[method-assign]
        self.keep_order = config.rate_limited
        self.limit_packets = config.queue.limit_packets
        self.limit_bytes = config.queue.bytes
        # packets an empty queue takes at once without a check (a byte limit is always checked)
        self._empty_queue_admits = self.limit_packets if self.limit_packets is not None else 0
        self._queue: deque[tuple[float, float, int]] = deque()  # (curve start, curve end, packets)
        self._queued_packets = 0
        # with jitter a message meets the queue after its sender's now: messages its join forgot were
        # served may still be in service at that now (readings at now must count them)
        self._served_later: deque[tuple[float, float, int]] = deque()
        self._served_to = -math.inf  # curve value at the end of the last admitted message (none yet)
        self._joined_s = -math.inf  # when the last message met the bottleneck (never decreases)
        # unlimited rate, in an outage: (until, packets, bytes) held; one attribute (CPython 3.11 keeps an
        # instance's attributes fast only below 30: a 30th cost ~600 instructions per transmit)
        self._held: tuple[float, int, int] = (-1.0, 0, 0)

    def _service_curve(self, config: LinkConfig, base_dir: Path | None) -> ServiceCurve | None:
        base: ServiceCurve | None
        if config.trace is not None:
            base = load_trace_curve(config.trace, base_dir)
        elif config.bandwidth_mbps is not None:
            base = ConstantRate(config.bandwidth_mbps * 1e6 / 8.0)
        else:
            base = None
        if base is not None and self.outages.size:
            return OutageCurve(base, self.outages)
        return base

    # --- queue state -------------------------------------------------------------------------
    def _drain(self, served_now: float, sender_now_bytes: float = math.inf) -> int:
        """Forget messages served by `served_now`, keeping those still in service at the sender's
        now (`sender_now_bytes` on the curve, before a jittered join); return the packets still
        waiting (head counted partially)."""
        queue = self._queue
        while queue and queue[0][1] <= served_now:
            entry = queue.popleft()
            self._queued_packets -= entry[2]
            if entry[1] > sender_now_bytes:
                self._forget_served_later(sender_now_bytes)  # (bounded without readings)
                self._served_later.append(entry)
        if not queue:
            return 0
        start, end, packets = queue[0]
        if served_now <= start:
            return self._queued_packets
        return self._queued_packets - packets + self._packets_left(packets, end - start, end - served_now)

    def _packets_left(self, packets: int, size: float, left: float) -> int:
        """Of a message's `packets` (all MTU-sized but the last), those not yet fully sent when
        `left` of its `size` bytes remain."""
        last = size - (packets - 1) * self.mtu
        return 1 if left <= last else 1 + math.ceil((left - last) / self.mtu)

    def _forget_served_later(self, served_bytes: float) -> None:
        """Drop the kept messages served by `served_bytes` (readings and sends only move forward)."""
        later = self._served_later
        while later and later[0][1] <= served_bytes:
            later.popleft()

    def _keep_served_later(self, sender_now_bytes: float) -> None:
        """Before a jittered join clears the queue: keep what is still in service at the sender's now."""
        self._forget_served_later(sender_now_bytes)
        self._served_later.extend(entry for entry in self._queue if entry[1] > sender_now_bytes)

    def _unserved(self, now: float) -> tuple[float, int]:
        """(bytes, packets) admitted but not served by `now`, without changing the queue state for
        later messages (which meet the bottleneck no earlier than the last one did). Readings come
        at the simulation's now, which never decreases."""
        if self.curve is None:
            until, held_packets, held_bytes = self._held
            return (float(held_bytes), held_packets) if now < until else (0.0, 0)
        later = self._served_later
        if not self._queue and not later:
            return 0.0, 0
        served_now = self.curve.bytes_by(now)
        self._forget_served_later(served_now)
        self._drain(self.curve.bytes_by(min(now, self._joined_s)))  # only what every later check drops too
        unserved_bytes, packets = 0.0, 0
        for start, end, n in itertools.chain(later, self._queue):
            if end <= served_now:
                continue
            done = served_now - start
            if done <= 0:
                unserved_bytes += end - start
                packets += n
            else:
                unserved_bytes += end - served_now
                packets += self._packets_left(n, end - start, end - served_now)
        return unserved_bytes, packets

    def backlog_bytes(self, now: float) -> float:
        return self._unserved(now)[0]

    def state_at(self, now: float) -> tuple[float, int, float]:
        """(backlog bytes, backlog packets, bytes served) at `now`, in one pass over the queue."""
        unserved_bytes, packets = self._unserved(now)
        served = self.stats.bytes_admitted - unserved_bytes if self.curve is not None else 0.0
        return unserved_bytes, packets, served

    def backlog_packets(self, now: float) -> int:
        return self._unserved(now)[1]

    def bytes_served_by(self, now: float) -> float:
        """Bytes the bottleneck has served by `now` (counted when served, not when queued: flat
        during an outage; never more than `capacity_bytes(0, now)`). Includes messages lost after
        the bottleneck and admitted fragments; 0 on a link without a rate limit (no bottleneck)."""
        if self.curve is None:
            return 0.0  # no bottleneck (no rate limit): nothing is counted
        return self.stats.bytes_admitted - self._unserved(now)[0]

    @property
    def delivers_in_order(self) -> bool:
        """Messages arrive in the order sent (ties in that order): with a rate limit (netem keeps
        order), or without jitter (FIFO service plus a constant delay)."""
        return self.keep_order or self.config.jitter_ms == 0

    def is_off(self, now: float) -> bool:
        return bool(self.outages.size) and is_off(self.outages, now)

    # --- one message -------------------------------------------------------------------------
    def _transmit_delay_only(self, now: float, size_bytes: int) -> tuple[Fate, float]:
        """`transmit` for a link that only delays and loses whole messages (no rate, no outages, no
        corruption): the usual ACK downlink. The same steps as the general path, the rest skipped."""
        stats = self.stats
        stats.messages_sent += 1
        stats.bytes_offered += size_bytes
        sample = self._sample_delay
        arrival = now + (sample() if sample is not None else self._fixed_delay_s)
        lost = self._lost_message
        if lost is not None and lost():
            stats.lost += 1
            return LOST, arrival
        stats.delivered += 1
        return DELIVERED, arrival

    def _transmit_constant_rate(self, now: float, size_bytes: int) -> tuple[Fate, float]:
        """`transmit` for a plain bandwidth limit that loses whole messages, without outages or
        corruption: the usual uplink. The same steps as the general path, the rest skipped. Its lines
        are copies, not calls, on purpose: it saves 1.9 % of the instructions and 3-4 % of the wall
        time of a link-only fleet round trip (interleaved A/B runs), and
        tests/net/test_link_fast_paths.py checks that it gives what the general path gives."""
        stats = self.stats
        stats.messages_sent += 1
        stats.bytes_offered += size_bytes
        mtu = self.mtu
        n_packets = (size_bytes + mtu - 1) // mtu or 1
        rate = self._constant_rate
        sample = self._sample_delay
        if sample is None:
            joined = now
        else:  # netem: the jittered delay before the rate limit, in the order sent
            joined = now + sample()
            if joined < self._joined_s:
                joined = self._joined_s
        self._joined_s = joined
        served_now = joined * rate
        sender_now_bytes = now * rate  # = served_now without jitter
        start = self._served_to
        if start <= served_now:  # idle: every message admitted before has been served
            if self._queued_packets:
                if start > sender_now_bytes:  # the last one is still in service at the sender's now
                    self._keep_served_later(sender_now_bytes)
                self._queue.clear()
                self._queued_packets = 0
            start = served_now
        if (self._queued_packets or n_packets > self._empty_queue_admits) and self._admit(
            served_now, start, n_packets, size_bytes, sender_now_bytes
        )[0] < n_packets:  # (an empty queue that takes the whole message needs no check)
            stats.queue_full += 1
            return QUEUE_FULL, now
        arrival = self._enqueue(start, size_bytes, n_packets) / rate + self._delay_after_s
        lost = self._lost_message
        if lost is not None and lost():
            stats.lost += 1
            return LOST, arrival
        stats.delivered += 1
        return DELIVERED, arrival

    def transmit(self, now: float, size_bytes: int) -> tuple[Fate, float]:
        stats = self.stats
        stats.messages_sent += 1
        stats.bytes_offered += size_bytes
        mtu = self.mtu
        n_packets = (size_bytes + mtu - 1) // mtu or 1
        curve = self.curve
        sample = self._sample_delay
        if curve is None:
            departure = self._hold_through_outage(now, n_packets, size_bytes) if self._has_outages else now
            if departure < 0:
                stats.queue_full += 1
                return QUEUE_FULL, now
            arrival = departure + (sample() if sample is not None else self._fixed_delay_s)
        else:
            if sample is None:
                joined = now
            else:  # netem: the jittered delay before the rate limit, in the order sent (module docstring)
                joined = now + sample()
                if joined < self._joined_s:
                    joined = self._joined_s
            self._joined_s = joined
            rate = self._constant_rate  # set for a plain bandwidth limit: the curve inlined
            served_now = joined * rate if rate else curve.bytes_by(joined)
            sender_now_bytes = (now * rate if rate else curve.bytes_by(now)) if joined != now else served_now
            start = self._served_to
            if start <= served_now:  # idle: every message admitted before has been served
                if self._queued_packets:
                    if start > sender_now_bytes:  # the last one is still in service at the sender's now
                        self._keep_served_later(sender_now_bytes)
                    self._queue.clear()
                    self._queued_packets = 0
                start = served_now
            if self._queued_packets or n_packets > self._empty_queue_admits:  # else it fits: skip the check
                admitted, admitted_bytes = self._admit(served_now, start, n_packets, size_bytes, sender_now_bytes)
                if admitted < n_packets:
                    stats.queue_full += 1
                    if admitted and self.per_packet:  # fragments that fit still use the link (and are wasted)
                        self._enqueue(start, admitted_bytes, admitted)
                    return QUEUE_FULL, now
            end = self._enqueue(start, size_bytes, n_packets)
            arrival = (end / rate if rate else curve.time_for(end)) + self._delay_after_s
        if self.per_packet:
            units = n_packets
            lost = self._lost_packets is not None and self._lost_packets(n_packets)
        else:
            units = 1
            lost = self._lost_message is not None and self._lost_message()
        if lost:
            stats.lost += 1
            return LOST, arrival
        c = self._corrupt_rate
        if c and self._corrupt_uniforms() < (c if units == 1 else 1.0 - (1.0 - c) ** units):
            stats.corrupted += 1
            return CORRUPTED, arrival
        stats.delivered += 1
        return DELIVERED, arrival

    def _hold_through_outage(self, now: float, n_packets: int, size_bytes: int) -> float:
        """No rate limit: a message sent during an outage waits for its end (drop-tail beyond the
        queue limit); otherwise it leaves at once. Returns -1 for a drop."""
        i = int(np.searchsorted(self.outages[:, 0], now, side="right")) - 1
        if i < 0 or now >= self.outages[i, 1]:
            return now
        end = float(self.outages[i, 1])
        until, held_packets, held_bytes = self._held
        if until != end:  # a new outage: its queue starts empty
            held_packets, held_bytes = 0, 0
        admitted, admitted_bytes = self._fragments_that_fit(
            self.limit_packets, self.limit_bytes, held_packets, held_bytes, n_packets, size_bytes
        )
        if admitted < n_packets:
            if admitted and self.per_packet:  # fragments that fit wait in the queue too (and are wasted)
                held_packets, held_bytes = held_packets + admitted, held_bytes + admitted_bytes
            self._held = (end, held_packets, held_bytes)
            return -1.0
        self._held = (end, held_packets + n_packets, held_bytes + size_bytes)
        return end

    def _fragments_that_fit(
        self,
        limit_packets: int | None,
        limit_bytes: float | None,
        queued_packets: int,
        queued_bytes: float,
        n_packets: int,
        size_bytes: int,
    ) -> tuple[int, int]:
        """(packets, bytes) of a message's packets that a drop-tail queue holding `queued_*` takes
        when they are offered one by one: full MTUs, then the short last one. With `loss_unit:
        message` the message fits whole or not at all ((0, 0))."""
        mtu = self.mtu
        if limit_bytes is not None:
            free = limit_bytes - queued_bytes
            if size_bytes <= free:
                return n_packets, size_bytes
            if not self.per_packet:
                return 0, 0
            last = size_bytes - (n_packets - 1) * mtu
            full = min(n_packets - 1, max(0, int(free // mtu)))
            if last <= free - full * mtu:  # refused full packets leave room the last fragment fits in
                return full + 1, full * mtu + last
            return full, full * mtu
        if limit_packets is not None:
            admitted = min(n_packets, max(0, limit_packets - queued_packets))
            if admitted == n_packets:
                return n_packets, size_bytes
            return (admitted, admitted * mtu) if self.per_packet else (0, 0)
        return n_packets, size_bytes

    def _admit(
        self, served_now: float, start: float, n_packets: int, size_bytes: int, sender_now_bytes: float
    ) -> tuple[int, int]:
        """(packets, bytes) of the message that fit in the drop-tail queue when it joins it."""
        if self.limit_bytes is not None:
            return self._fragments_that_fit(None, self.limit_bytes, 0, start - served_now, n_packets, size_bytes)
        if self.limit_packets is not None:
            queued = self._drain(served_now, sender_now_bytes) if self._queued_packets else 0
            return self._fragments_that_fit(self.limit_packets, None, queued, 0.0, n_packets, size_bytes)
        return n_packets, size_bytes

    def _enqueue(self, start: float, size_bytes: float, n_packets: int) -> float:
        end = start + size_bytes
        self._served_to = end
        self._queue.append((start, end, n_packets))
        self._queued_packets += n_packets
        self.stats.bytes_admitted += size_bytes
        return end

    def capacity_bytes(self, t0: float, t1: float) -> float:
        """What the link could have served in [t0, t1] (inf without a rate limit)."""
        if self.curve is None or not self.config.rate_limited:
            return float("inf")
        return self.curve.bytes_by(t1) - self.curve.bytes_by(t0)
