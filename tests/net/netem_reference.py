"""An independent reference for the link's promises, packet by packet, written from the tools'
semantics (../shared/guides/conventions.md, tc-netem(8), Mahimahi's LinkQueue), not from
slamsim's link code (which computes whole messages in closed form over service curves).

- A message of B bytes is ceil(B / MTU) packets, all full but the last, offered to the queue one
  after another at the time it is sent.
- Drop-tail: a packet is admitted if the queue, plus it, stays within the limit; the queue holds
  what has not finished transmission (netem's rate: a packet stays in the qdisc until its
  time_to_send; its limit does not count the delay line, as the README states). In bytes, the part
  of a packet already on the wire no longer counts. `loss_unit: message`: all of a message's
  packets are admitted or none.
- Constant rate: one packet at a time, each taking bytes / rate, FIFO; nothing is sent during an
  outage (a packet on the wire pauses and resumes).
- Mahimahi trace: opportunities at the listed milliseconds (looping with period = the last
  value), 1500 bytes each, used by the queued packets in order; a packet that needs more continues
  in the next opportunity and is delivered at the opportunity that finishes it; opportunities
  at or before a packet's arrival on an idle link are gone (Mahimahi serves opportunities up to
  `now` before it enqueues); opportunities inside an outage carry nothing.
- No rate limit: a packet leaves at once, or at the end of the outage it is sent in.
- Then the one-way delay (Mahimahi's `mm-delay` outside `mm-link`).
"""

import bisect
import math
from dataclasses import dataclass, field

OPPORTUNITY_BYTES = 1500


@dataclass
class _Packet:
    size: int
    start_s: float = 0.0  # when its transmission began (constant rate)
    done_s: float = 0.0  # when its last byte was sent
    served: list[tuple[float, int]] = field(default_factory=list)  # (opportunity time, bytes) on a trace


class ReferenceLink:
    def __init__(
        self,
        *,
        mtu: int,
        rate_bytes_per_s: float | None = None,
        opportunities_ms: list[int] | None = None,
        limit_packets: int | None = None,
        limit_bytes: int | None = None,
        delay_s: float = 0.0,
        outages: list[tuple[float, float]] = (),  # type: ignore[assignment]
        per_packet: bool = False,
    ) -> None:
        self.mtu = mtu
        self.rate = rate_bytes_per_s
        self.opps = opportunities_ms
        self.limit_packets = limit_packets
        self.limit_bytes = limit_bytes
        self.delay_s = delay_s
        self.outages = sorted(outages)
        self.per_packet = per_packet
        self.packets: list[_Packet] = []  # the admitted packets not yet finished (and the last one), in order
        self._opp_index = 0  # the next opportunity (counted over the loops)
        self._opp_left = 0  # bytes left in the opportunity before it (used by the last packet)

    # --- the outage schedule -------------------------------------------------------------------
    def _off_at(self, t: float) -> tuple[float, float] | None:
        for a, b in self.outages:
            if a <= t < b:
                return a, b
        return None

    # --- the queue -----------------------------------------------------------------------------
    def _served_bytes(self, p: _Packet, t: float) -> float:
        if self.opps is not None:
            return sum(b for ts, b in p.served if ts <= t)
        if self.rate is None:
            return p.size if p.done_s <= t else 0
        if t <= p.start_s:
            return 0.0
        end = min(t, p.done_s)
        on = end - p.start_s - sum(max(0.0, min(b, end) - max(a, p.start_s)) for a, b in self.outages)
        return min(p.size, on * self.rate)

    def _occupancy(self, t: float) -> tuple[int, float]:
        while len(self.packets) > 1 and self.packets[0].done_s <= t:  # sends come in time order
            self.packets.pop(0)
        waiting = [p for p in self.packets if p.done_s > t]
        return len(waiting), sum(p.size - self._served_bytes(p, t) for p in waiting)

    def _fits(self, count: int, queued_bytes: float, n: int, size: int) -> bool:
        if self.limit_packets is not None and count + n > self.limit_packets:
            return False
        return not (self.limit_bytes is not None and queued_bytes + size > self.limit_bytes)

    # --- service -------------------------------------------------------------------------------
    def _serve_at_rate(self, p: _Packet, t: float) -> None:
        s = max(t, self.packets[-1].done_s) if self.packets else t
        window = self._off_at(s)
        if window:
            s = window[1]
        p.start_s = s
        left = p.size / self.rate  # seconds of transmission
        while True:
            nxt = next(((a, b) for a, b in self.outages if a > s), None)
            if nxt is None or s + left <= nxt[0]:
                p.done_s = s + left
                return
            left -= nxt[0] - s
            s = nxt[1]

    def _opportunity_s(self, k: int) -> float:
        n = len(self.opps)
        period = self.opps[-1]
        return (k // n * period + self.opps[k % n]) / 1000.0

    def _next_open_opportunity(self, k: int) -> int:
        while self._off_at(self._opportunity_s(k)):
            k += 1
        return k

    def _serve_on_trace(self, p: _Packet, t: float) -> None:
        idle = not self.packets or self.packets[-1].done_s <= t
        if idle or self._opp_left == 0:
            if idle:  # the first opportunity after t (those at or before t are gone)
                n, period = len(self.opps), self.opps[-1]
                t_ms = t * 1000.0
                cycles = int(t_ms // period)
                k = cycles * n + bisect.bisect_right(self.opps, t_ms - cycles * period)
                self._opp_index = max(self._opp_index, k)
            self._opp_index = self._next_open_opportunity(self._opp_index)
            self._opp_left = OPPORTUNITY_BYTES
            self._opp_index += 1
        need = p.size
        while True:
            at = self._opportunity_s(self._opp_index - 1)
            used = min(need, self._opp_left)
            p.served.append((at, used))
            self._opp_left -= used
            need -= used
            if need == 0:
                p.done_s = at
                return
            self._opp_index = self._next_open_opportunity(self._opp_index)
            self._opp_left = OPPORTUNITY_BYTES
            self._opp_index += 1

    def _serve(self, p: _Packet, t: float) -> None:
        if self.opps is not None:
            self._serve_on_trace(p, t)
        elif self.rate is not None:
            self._serve_at_rate(p, t)
        else:
            window = self._off_at(t)
            p.start_s = p.done_s = window[1] if window else t

    # --- one message ---------------------------------------------------------------------------
    def send(self, t: float, size: int) -> tuple[str, float]:
        """('delivered' | 'queue_full', arrival time at the far end or None)."""
        n = max(1, math.ceil(size / self.mtu))
        sizes = [self.mtu] * (n - 1) + [size - (n - 1) * self.mtu]
        count, queued = self._occupancy(t)
        if not self.per_packet and not self._fits(count, queued, n, size):
            return "queue_full", math.nan
        admitted = 0
        for s in sizes:
            if self._fits(count, queued, 1, s):
                p = _Packet(s)
                self._serve(p, t)
                self.packets.append(p)
                if p.done_s > t:  # without a rate limit (and outside an outage) it has left already
                    count, queued = count + 1, queued + s
                admitted += 1
        if admitted < n:
            return "queue_full", math.nan
        return "delivered", self.packets[-1].done_s + self.delay_s
