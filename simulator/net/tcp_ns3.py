"""ns-3 3.44's loss-recovery rules where they differ from Linux's (`tcp.TcpConnection`), read from
its `TcpSocketBase` (ReceivedAck, ProcessAck, DupAck, EnterRecovery, NewAck, EstimateRtt,
ReTxTimeout), `TcpTxBuffer` (NextSeg, IsRetransmittedDataAcked) and `TcpPrrRecovery`:

- RTO: started when a segment goes out with no timer running and restarted, with the backoff
  undone, by a "new ACK" (NewAck): every ACK of new data in the open state and in loss, but in
  fast recovery only the first partial ACK (RFC 6582's "impatient" variant), and not an ACK that
  advances SND.UNA while it SACKs new data (the disorder state). A retransmission never restarts
  it (Linux restarts it when it resends the oldest segment, and on every ACK of new data).
- A duplicate ACK is one that SACKs new data, whether or not it also advances SND.UNA; an ACK
  without new SACK information is not one. Fast recovery starts at exactly the third, or when the
  oldest segment is deemed lost (TcpTxBuffer::IsLost), which a segment stays once marked until it
  is SACKed or ACKed, resent or not: after a recovery, the first duplicate ACK starts another one
  if the oldest segment was resent in the last (Linux: three, and not for a resent one).
- PRR (`TcpPrrRecovery`): RecoverFS = pipe when recovery starts (after the oldest segment is
  marked lost); every duplicate ACK adds one MSS to prr_delivered on top of the bytes it delivers
  while prr_delivered < RecoverFS; a partial ACK that SACKs new data is counted twice (DupAck, then
  the partial-ACK branch); the slow-start bound adds one MSS only when the ACK covers a
  retransmission; prr_delivered x ssthresh is 32-bit unsigned arithmetic, as in ns-3 3.44.
- A partial ACK sends one segment whatever the window (DoRetransmit), unless the new oldest
  segment has been resent already: the first segment marked lost and not resent, else new data,
  else the oldest segment again.
- RTT samples from the timestamp option in whole milliseconds, only from ACKs that cover data sent
  for the first time after the last timeout (the RTT history is cleared then); CUBIC's delay
  minimum and HyStart see the smoothed RTT on every ACK (ns-3's PktsAcked).
- The fast retransmit goes out whatever the window with classic recovery too; after a timeout or a
  recovery only the segments ACKed beyond the recovery point grow the window, and only if the
  window was full after the last segment sent (m_isCwndLimited; Linux: in slow start while cwnd
  < 2 x the most in flight).
"""

import math
from typing import Any

from simulator.net.config import TcpConfig, TcpStack
from simulator.net.tcp import _LOSS, _OPEN, _RECOVERY, Segment, TcpConnection

_UINT32 = 0xFFFFFFFF


class Ns3Connection(TcpConnection):
    REARM_RTO_ON_HEAD_RESEND = False

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._first_partial_ack = True
        self._rtt_floor = -1  # an ACK must exceed this to give an RTT sample (the last RTO's SND.NXT)
        self._window_full = False  # m_isCwndLimited: cwnd < in flight + 1 MSS after the last send

    def _transmit(self, seg: Segment, now: float) -> None:
        super()._transmit(seg, now)
        self._window_full = self.w.cwnd < self.pipe + self.mss

    def _may_grow(self) -> bool:
        """TcpCubic::IncreaseWindow grows the window only if it was full at the last send."""
        return self._window_full or not self.config.grow_only_when_cwnd_limited

    def _new_ack(self, now: float) -> None:
        """NewAck(resetRTO=true): the timer restarts with the RTO recomputed from SRTT/RTTVAR."""
        self.rto = self._rto_estimate()
        self._arm_rto_restart(now)

    def _rto_fired(self, _: Any) -> None:
        timeouts = self.stats.timeouts
        super()._rto_fired(_)
        if self.stats.timeouts > timeouts:
            self._rtt_floor = self.recover

    def _enter_recovery(self, delivered_bytes: int, now: float) -> None:
        w = self.w
        self.stats.fast_retransmits += 1
        head = self._segs[self._head]
        if not head.sacked and not head.lost and not head.retransmitted:
            self._mark_lost(head)
        self.recover = self.nxt
        self.state = _RECOVERY
        w.ssthresh = self.cc.ssthresh_on_loss(self.pipe)  # pipe without the oldest segment, now lost
        if self._prr_enabled:
            self._prr_delivered = self._prr_out = 0
            self._recover_flight = max(self.pipe, 1)
            self._ns3_prr(delivered_bytes, True, False)
        else:
            w.cwnd = w.ssthresh
        self._retransmit(head, now)  # the fast retransmit, whatever the window

    def _ns3_prr(self, delivered: int, dupack: bool, retransmission_acked: bool) -> None:
        """TcpPrrRecovery::DoRecovery of ns-3 3.44."""
        if not self._prr_enabled:
            return
        w, mss = self.w, self.mss
        if dupack and self._prr_delivered < self._recover_flight:
            delivered += mss
        if delivered == 0:
            return
        self._prr_delivered += delivered
        if self.pipe > w.ssthresh:
            product = (self._prr_delivered * w.ssthresh) & _UINT32  # uint32_t x uint32_t in ns-3 3.44
            sndcnt = math.ceil(product / self._recover_flight) - self._prr_out
        else:
            if self._prr_delivered >= self._prr_out:
                limit = max(self._prr_delivered - self._prr_out, delivered)
            else:  # the unsigned difference wraps, wins the max and turns negative again as an int
                limit = self._prr_delivered - self._prr_out
            if retransmission_acked:
                limit += mss
            sndcnt = min(limit, w.ssthresh - self.pipe)
        sndcnt = max(sndcnt, 0 if self._prr_out > 0 else mss)
        w.cwnd = self.pipe + sndcnt

    def _retransmission_acked(self, ack: int) -> bool:
        """ns-3's m_isRetransDataAcked: a segment resent since the last timeout (and not SACKed)
        ends at one of the MSS steps below `ack` that this ACK covers."""
        segs, mss = self._segs, self.mss
        steps = (ack - self.una) // mss
        ends = {ack - i * mss for i in range(steps)}
        i = self._head
        while i < len(segs) and segs[i].end <= ack:
            seg = segs[i]
            if seg.retransmitted and not seg.lost and not seg.sacked and seg.end in ends:
                return True
            i += 1
        return False

    def _send_one_whatever_the_window(self, now: float) -> None:
        """DoRetransmit: NextSeg's first lost segment not resent, else new data, else the head."""
        if self._lost_pending:
            self._retransmit(self._first_lost(), now)
            return
        sendable_end = min(self.app_end, self.una + self._send_buffer)
        sent = self.nxt - self.una
        if self.nxt < sendable_end and sent <= self.rwnd:
            length = min(self.mss, sendable_end - self.nxt, self.rwnd - sent)
            if length > 0:
                self._send_new(length, now)
                return
        self._retransmit(self._segs[self._head], now)

    def _on_ack(self, ack_info: tuple[int, tuple[tuple[int, int], ...], float, int]) -> None:
        ack, blocks, ts_echo, rwnd = ack_info
        now = self.q.now
        self.rwnd = rwnd
        newly_sacked = self._apply_sack(blocks) if blocks else 0
        old_una = self.una
        advanced = ack > old_una
        retransmission_acked = False
        fresh = 0
        if advanced:
            if self.state == _RECOVERY and ack < self.recover:
                retransmission_acked = self._retransmission_acked(ack)
            karn_sent_s, fresh = self._pop_acked(ack)
            self.una = ack
            if self.config.timestamps:
                if ack > self._rtt_floor:  # TcpOptionTS: milliseconds
                    rtt = (math.floor(now * 1000.0) - math.floor(ts_echo * 1000.0)) / 1000.0
                    self._rtt_sample(rtt if rtt > 0 else 1e-6)
            elif karn_sent_s is not None:
                self._rtt_sample(now - karn_sent_s)
        if self.srtt is not None:
            self.cc.on_rtt(now, self.srtt, self.nxt)
        delivered = fresh + newly_sacked
        dupack = newly_sacked > 0
        if dupack and self.state != _LOSS:  # DupAck(): ignored in loss
            if self.state == _OPEN:
                self.dupacks += 1
                # TcpTxBuffer::IsLost(SND.UNA): a resent segment keeps its lost mark until (S)ACKed
                head = self._segs[self._head] if self.una < self.nxt else None
                head_lost = head is not None and (head.lost or head.retransmitted)
                if self.dupacks == self.config.dupack_threshold or head_lost:
                    self._enter_recovery(delivered, now)
            else:
                self._ns3_prr(delivered, True, retransmission_acked)
        if advanced:
            self._after_new_data_acked(ack, old_una, delivered, dupack, retransmission_acked, now)
            self._cwnd_limited = False
            self._max_pipe = self.pipe
            if self.una >= self.nxt:
                self._rto_deadline = math.inf
        self._send_pending(now)

    def _after_new_data_acked(
        self, ack: int, old_una: int, delivered: int, dupack: bool, retransmission_acked: bool, now: float
    ) -> None:
        """ProcessAck for an ACK that advances SND.UNA."""
        w, mss = self.w, self.mss
        self._bytes_acked_carry += delivered
        segments = self._bytes_acked_carry // mss
        self._bytes_acked_carry %= mss
        if not dupack:
            self.dupacks = 0
        if self.state == _RECOVERY and ack < self.recover:  # a partial ACK
            if segments >= 1:
                self._ns3_prr(delivered, False, retransmission_acked)
            head = self._segs[self._head]
            if not (head.retransmitted and not head.lost and not head.sacked and head.end == ack + mss):
                self._send_one_whatever_the_window(now)
            if self._first_partial_ack:
                self._first_partial_ack = False
                self._new_ack(now)
            return
        if self.state == _LOSS and ack < self.recover:
            if self._may_grow():
                self.cc.increase(now, segments, ack, self.nxt)
            self._new_ack(now)
            return
        if self.state == _RECOVERY:
            self._first_partial_ack = True
            segments = (ack - old_una) // mss
            self.state = _OPEN
            self.dupacks = 0
            self._new_ack(now)
            w.cwnd = w.ssthresh
        elif self.state == _LOSS:
            self._first_partial_ack = True
            segments = (ack - self.recover) // mss
            self.state = _OPEN
        if self.dupacks == 0:  # open, not disorder
            if self._may_grow():
                self.cc.increase(now, segments, ack, self.nxt)
            self._new_ack(now)


def connection_type(config: TcpConfig) -> type[TcpConnection]:
    """The connection class with the loss-recovery rules of `config.stack`."""
    return Ns3Connection if config.stack is TcpStack.NS3 else TcpConnection
