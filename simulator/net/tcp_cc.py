"""TCP congestion control: CUBIC (with HyStart) and NewReno, window in bytes.

Both follow ns-3 3.44's `TcpCubic` / `TcpNewReno` (which follow Linux's bictcp and RFC 5681):

- NewReno: slow start adds one MSS per ACK that acknowledges new data; congestion avoidance adds
  max(1, MSS^2 / cwnd) bytes per ACK; on loss ssthresh = max(2 MSS, in flight / 2).
- CUBIC (RFC 8312, beta 0.7, C 0.4, fast convergence): slow start counts bytes (RFC 3465, as ns-3
  does to stand in for Linux's quick ACKs); in congestion avoidance the window follows
  W(t) = C (t - K)^3 + W_max in segments, one MSS added per `cnt` ACKed segments; on loss
  ssthresh = max(2, 0.7 cwnd) segments. The TCP-friendly region (RFC 8312 4.2, Linux and
  ns-3's `TcpFriendliness`) grows at least as fast as Reno would with the same beta. HyStart
  leaves slow start early on an ACK train longer than the minimum RTT or when the RTT of a round
  exceeds twice the minimum (ns-3's thresholds).
"""

import math
from typing import Protocol

from simulator.net.config import CongestionControl

_HYSTART_LOW_WINDOW_SEGMENTS = 16
_HYSTART_MIN_SAMPLES = 8
_HYSTART_ACK_DELTA_S = 0.002
_HYSTART_DELAY_MIN_S, _HYSTART_DELAY_MAX_S = 0.004, 1.0


class CongestionOps(Protocol):
    def increase(self, now: float, segments_acked: int, ack: int, high_tx: int) -> None:
        """New data ACKed while not in recovery."""
        ...

    def ssthresh_on_loss(self, in_flight_bytes: int) -> int:
        """The new ssthresh on a congestion event (fast retransmit or RTO)."""
        ...

    def on_rtt(self, now: float, rtt_s: float, high_tx: int) -> None:
        """An RTT sample from an ACK of new data."""
        ...

    def on_timeout(self, high_tx: int, now: float) -> None:
        """The retransmission timer fired (Linux/ns-3 CA_LOSS)."""
        ...


class Window:
    """cwnd and ssthresh in bytes, shared by the connection and its congestion control."""

    __slots__ = ("cwnd", "mss", "ssthresh")

    def __init__(self, mss: int, initial_segments: int) -> None:
        self.mss = mss
        self.cwnd = initial_segments * mss
        self.ssthresh = 1 << 62  # ns-3 / Linux: no threshold until the first loss


class NewReno:
    def __init__(self, window: Window) -> None:
        self.w = window

    def increase(self, now: float, segments_acked: int, ack: int, high_tx: int) -> None:
        w = self.w
        if w.cwnd < w.ssthresh and segments_acked >= 1:
            w.cwnd += w.mss
            segments_acked -= 1
        if w.cwnd >= w.ssthresh and segments_acked > 0:
            w.cwnd += max(1, (w.mss * w.mss) // w.cwnd)

    def ssthresh_on_loss(self, in_flight_bytes: int) -> int:
        return max(2 * self.w.mss, in_flight_bytes // 2)

    def on_rtt(self, now: float, rtt_s: float, high_tx: int) -> None:
        return None

    def on_timeout(self, high_tx: int, now: float) -> None:
        return None


class Cubic:
    BETA, C, CNT_CLAMP, DELTA_S = 0.7, 0.4, 20, 0.010

    def __init__(self, window: Window, hystart: bool = True, tcp_friendly: bool = True) -> None:
        self.w = window
        self.hystart = hystart
        self.tcp_friendly = tcp_friendly
        self._ack_count = 0  # segments ACKed in this epoch, towards the Reno-equivalent window
        self._reno_segments = 0
        self._count = 0  # ACKed segments since the last one-MSS increase
        self._last_max = 0  # W_max in segments (0: no loss yet, or reset by a timeout)
        self._origin = 0
        self._k = 0.0
        self._epoch_s: float | None = None
        self._delay_min: float | None = None
        self._found = False
        self._round_start_s = 0.0
        self._last_ack_s = 0.0
        self._end_seq = 0
        self._curr_rtt: float | None = None
        self._samples = 0

    def _hystart_reset(self, now: float, high_tx: int) -> None:
        self._round_start_s = self._last_ack_s = now
        self._end_seq = high_tx
        self._curr_rtt = None
        self._samples = 0

    def increase(self, now: float, segments_acked: int, ack: int, high_tx: int) -> None:
        w = self.w
        if w.cwnd < w.ssthresh:
            if self.hystart and ack > self._end_seq:
                self._hystart_reset(now, high_tx)
            w.cwnd += segments_acked * w.mss
            return
        if segments_acked > 0:
            self._count += segments_acked
            cnt = self._cnt(now, segments_acked)
            if self._count >= cnt:
                w.cwnd += w.mss
                self._count -= cnt

    def _cnt(self, now: float, segments_acked: int) -> int:
        segments = self.w.cwnd // self.w.mss
        self._ack_count += segments_acked
        if self._epoch_s is None:
            self._epoch_s = now
            self._ack_count = segments_acked
            self._reno_segments = segments
            if self._last_max <= segments:
                self._k, self._origin = 0.0, segments
            else:
                self._k = ((self._last_max - segments) / self.C) ** (1.0 / 3.0)
                self._origin = self._last_max
        t = now + (self._delay_min or 0.0) - self._epoch_s
        delta = int(self.C * abs(t - self._k) ** 3)
        target = self._origin - delta if t < self._k else self._origin + delta
        cnt = segments // (target - segments) if target > segments else 100 * segments
        if self._last_max == 0 and cnt > self.CNT_CLAMP:
            cnt = self.CNT_CLAMP
        if self.tcp_friendly:  # Reno with beta 0.7 adds 3 (1 - beta) / (1 + beta) segments per window
            per_segment = (segments * int(8 * (1 + self.BETA) / 3 / (1 - self.BETA))) >> 3
            while self._ack_count > per_segment > 0:
                self._ack_count -= per_segment
                self._reno_segments += 1
            if self._reno_segments > segments:
                cnt = min(cnt, segments // (self._reno_segments - segments))
        return max(cnt, 2)

    def ssthresh_on_loss(self, in_flight_bytes: int) -> int:
        segments = self.w.cwnd // self.w.mss
        if segments < self._last_max:  # fast convergence
            self._last_max = int(segments * (1 + self.BETA) / 2)
        else:
            self._last_max = segments
        self._epoch_s = None
        return max(int(segments * self.BETA), 2) * self.w.mss

    def on_rtt(self, now: float, rtt_s: float, high_tx: int) -> None:
        if self._epoch_s is not None and now - self._epoch_s < self.DELTA_S:
            return  # samples right after a recovery are discarded
        if self._delay_min is None or rtt_s < self._delay_min:
            self._delay_min = rtt_s
        w = self.w
        if self.hystart and w.cwnd <= w.ssthresh and w.cwnd >= _HYSTART_LOW_WINDOW_SEGMENTS * w.mss:
            self._hystart_update(now, rtt_s)

    def _hystart_update(self, now: float, rtt_s: float) -> None:
        if self._found:
            return
        delay_min = self._delay_min or rtt_s
        if now - self._last_ack_s <= _HYSTART_ACK_DELTA_S:  # an ACK train
            self._last_ack_s = now
            if now - self._round_start_s > delay_min:
                self._found = True
        if self._samples < _HYSTART_MIN_SAMPLES:
            if self._curr_rtt is None or rtt_s < self._curr_rtt:
                self._curr_rtt = rtt_s
            self._samples += 1
        elif self._curr_rtt is not None:
            threshold = min(max(delay_min, _HYSTART_DELAY_MIN_S), _HYSTART_DELAY_MAX_S)
            if self._curr_rtt > delay_min + threshold:
                self._found = True
        if self._found:
            self.w.ssthresh = self.w.cwnd

    def on_timeout(self, high_tx: int, now: float) -> None:
        self._last_max = 0
        self._origin = 0
        self._k = 0.0
        self._delay_min = None
        self._found = False
        self._hystart_reset(now, high_tx)


def make_congestion_control(
    kind: CongestionControl, window: Window, hystart: bool, tcp_friendly: bool
) -> CongestionOps:
    if kind is CongestionControl.NEWRENO:
        return NewReno(window)
    return Cubic(window, hystart, tcp_friendly)


def mathis_goodput_bps(mss_bytes: int, rtt_s: float, loss: float) -> float:
    """Mathis et al. (1997): the steady-state throughput of a loss-limited Reno flow,
    MSS / RTT * sqrt(3 / 2) / sqrt(p)."""
    return mss_bytes * 8 / rtt_s * math.sqrt(1.5) / math.sqrt(loss) if loss > 0 else math.inf
