"""`stack: ns3` (simulator/net/tcp_ns3.py): ns-3 3.44's loss-recovery rules where they differ from
Linux's, each against the rule as ns-3's source states it."""

import numpy as np
import pytest

from simulator.net.config import LinkConfig, TcpConfig, TcpStack
from simulator.net.link import Fate, Link
from simulator.net.tcp import EventQueue, TcpConnection
from simulator.net.tcp_ns3 import Ns3Connection, connection_type

MSS = 1448


class DropSecondSendOf(Link):
    """Loses the first transmission of every segment in `segments` and the second one of `again`
    (segments by index, from the byte offset and MSS: each transmission is one segment)."""

    def __init__(self, config: LinkConfig, segments: set[int], again: set[int]) -> None:
        super().__init__(config, 1, "test", 1e4)
        self.segments, self.again = segments, again
        self.current: int | None = None
        self.sends: dict[int, int] = {}

    def transmit(self, now: float, size_bytes: int) -> tuple[Fate, float]:
        fate, arrival = super().transmit(now, size_bytes)
        index = self.current
        if index is None:
            return fate, arrival
        n = self.sends[index] = self.sends.get(index, 0) + 1
        if (n == 1 and index in self.segments) or (n == 2 and index in self.again):
            return Fate.LOST, arrival
        return fate, arrival


def run_with_lost_fast_retransmit(stack: TcpStack) -> tuple[TcpConnection, list[float], float, list[float]]:
    """Segment 5 of 40 is lost and so is its fast retransmission: only the RTO repairs it."""
    up = DropSecondSendOf(LinkConfig(bandwidth_mbps=10, delay_ms=20), segments={5}, again={5})
    down = Link(LinkConfig(delay_ms=20), 1, "down", 100)
    q = EventQueue()
    config = TcpConfig(stack=stack)
    conn = connection_type(config)(q, config, up, down, lambda m, t: None, 0.04)
    original = conn._transmit
    resend_at: list[float] = []

    def transmit(seg, now):  # tell the link which segment this is
        up.current = seg.start // MSS
        if seg.retransmitted and seg.start == 5 * MSS:
            resend_at.append(now)
        original(seg, now)

    conn._transmit = transmit  # type: ignore[method-assign]
    timeouts: list[float] = []
    fired = conn._rto_fired

    def rto_fired(arg):
        before = conn.stats.timeouts
        fired(arg)
        if conn.stats.timeouts > before:
            timeouts.append(q.now)

    conn._rto_fired = rto_fired  # type: ignore[method-assign]
    new_acks: list[float] = []  # times of ACKs that advanced SND.UNA and SACKed nothing new
    on_ack = conn._on_ack

    def ack_arrived(info):
        una = conn.una
        on_ack(info)
        if conn.una > una and conn.dupacks == 0:
            new_acks.append(q.now)

    conn._on_ack = ack_arrived  # type: ignore[method-assign]
    conn.write(0.0, 40 * MSS, "kf")
    q.run_until(30.0)
    assert conn.una == conn.app_end  # delivered in the end
    return conn, timeouts, resend_at[0], new_acks


def test_the_configured_stack_picks_the_connection_type():
    assert connection_type(TcpConfig()) is TcpConnection
    assert connection_type(TcpConfig(stack=TcpStack.NS3)) is Ns3Connection


def test_ns3_does_not_restart_the_rto_when_it_resends_the_oldest_segment():
    """Linux re-arms the timer at the fast retransmission, so the RTO for the lost resend fires one
    RTO (its 200 ms floor here) after it; ns-3 keeps the timer the last ACK of new data gave it
    (not one that also SACKs new data: the disorder state), so it fires earlier."""
    linux, linux_timeouts, linux_resend, _ = run_with_lost_fast_retransmit(TcpStack.LINUX)
    ns3, ns3_timeouts, ns3_resend, ns3_new_acks = run_with_lost_fast_retransmit(TcpStack.NS3)
    assert linux.stats.fast_retransmits == ns3.stats.fast_retransmits == 1
    assert linux_resend == pytest.approx(ns3_resend)
    assert linux_timeouts[0] == pytest.approx(linux_resend + 0.2, abs=1e-9)
    last_new_ack = max(t for t in ns3_new_acks if t < ns3_resend)
    assert ns3_timeouts[0] == pytest.approx(last_new_ack + 0.2, abs=1e-9)
    assert ns3_timeouts[0] < linux_timeouts[0] - 1e-3


def test_ns3_prr_counts_a_duplicate_ack_twice_and_wraps_its_32_bit_product():
    """TcpPrrRecovery::DoRecovery of 3.44: while prr_delivered < RecoverFS a duplicate ACK adds one
    MSS on top of what it delivered; prr_delivered x ssthresh is uint32_t arithmetic."""
    up, down = Link(LinkConfig(), 1, "u", 10), Link(LinkConfig(), 1, "d", 10)
    config = TcpConfig(stack=TcpStack.NS3)
    conn = connection_type(config)(EventQueue(), config, up, down, lambda m, t: None)
    assert isinstance(conn, Ns3Connection)
    conn.w.ssthresh = 70 * MSS
    conn.pipe = 80 * MSS  # above ssthresh: the proportional part
    conn._recover_flight, conn._prr_delivered, conn._prr_out = 100 * MSS, 0, 0
    conn._ns3_prr(MSS, True, False)
    assert conn._prr_delivered == 2 * MSS
    assert conn.w.cwnd == 80 * MSS + int(np.ceil(2 * MSS * 70 * MSS / (100 * MSS)))
    conn._prr_delivered = 60_000
    conn._ns3_prr(MSS, False, False)  # not a duplicate ACK: no bonus
    product = (61_448 * 70 * MSS) % 2**32  # 6.23e9 wraps
    assert conn.w.cwnd == 80 * MSS + int(np.ceil(product / (100 * MSS)))
