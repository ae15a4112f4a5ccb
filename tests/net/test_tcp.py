"""The TCP model segment by segment: timing without loss, fast retransmit, RTO with backoff and
Karn's rule, restart after idle, and reliable in-order delivery under loss, jitter and small queues."""

import numpy as np
import pytest

from simulator.net.config import CongestionControl, LinkConfig, TcpConfig, TcpStack
from simulator.net.link import Fate, Link
from simulator.net.tcp import EventQueue
from simulator.net.tcp_ns3 import connection_type

MSS = 1448


class DroppingLink(Link):
    """A link that loses the transmissions whose index (0-based, in order sent) is listed."""

    def __init__(self, config: LinkConfig, drop: set[int]) -> None:
        super().__init__(config, 1, "test", 1e4)
        self.drop = drop
        self.sent = 0
        self.log: list[tuple[float, int]] = []

    def transmit(self, now: float, size_bytes: int) -> tuple[Fate, float]:
        fate, arrival = super().transmit(now, size_bytes)
        index, self.sent = self.sent, self.sent + 1
        self.log.append((now, size_bytes))
        return (Fate.LOST, arrival) if index in self.drop else (fate, arrival)


def connection(up: Link, down: Link, config: TcpConfig | None = None, rtt: float | None = 0.1):
    q = EventQueue()
    delivered: list[tuple[object, float]] = []
    config = config or TcpConfig()
    conn = connection_type(config)(q, config, up, down, lambda m, t: delivered.append((m, t)), rtt)
    return q, conn, delivered


def test_a_message_within_the_initial_window_arrives_after_serialization_and_delay():
    up = Link(LinkConfig(bandwidth_mbps=10, delay_ms=50), 1, "up", 100)
    down = Link(LinkConfig(delay_ms=50), 1, "down", 100)
    q, conn, delivered = connection(up, down)
    conn.write(0.0, 10 * MSS, "kf")  # 10 full segments: the initial window
    q.run_until(10.0)
    assert delivered == [("kf", pytest.approx(10 * 1500 * 8 / 10e6 + 0.050, abs=1e-12))]
    assert conn.stats.segments_sent == 10 and conn.stats.retransmitted_segments == 0


@pytest.mark.parametrize("gate", [False, True])
def test_slow_start_doubles_per_round_while_the_window_limits(gate):
    """A 200-segment message over a fat 100 ms path: 10 segments in round one, then +1 MSS per MSS
    ACKed (CUBIC counts bytes), so 20, 40, 80 and the rest: five rounds. Without the cwnd-limited
    gate every ACKed MSS grows the window; with it (Linux) the ACKs of the last, app-limited round
    do not."""
    up = Link(LinkConfig(bandwidth_mbps=1000, delay_ms=50), 1, "up", 100)
    down = Link(LinkConfig(delay_ms=50), 1, "down", 100)
    q, conn, delivered = connection(up, down, TcpConfig(grow_only_when_cwnd_limited=gate))
    conn.write(0.0, 200 * MSS, "kf")
    q.run_until(10.0)
    t = delivered[0][1]
    assert 4 * 0.1 < t < 5 * 0.1 + 0.05
    if gate:
        assert 80 * MSS < conn.w.cwnd < 210 * MSS
    else:
        assert conn.w.cwnd == 10 * MSS + 200 * MSS


def test_one_lost_segment_is_recovered_by_fast_retransmit_not_by_timeout():
    up = DroppingLink(LinkConfig(bandwidth_mbps=10, delay_ms=20), drop={5})
    down = Link(LinkConfig(delay_ms=20), 1, "down", 100)
    q, conn, delivered = connection(up, down, rtt=0.04)
    conn.write(0.0, 10 * MSS, "kf")
    q.run_until(10.0)
    assert conn.stats.fast_retransmits == 1 and conn.stats.timeouts == 0
    assert conn.stats.retransmitted_segments == 1
    tx = 1500 * 8 / 10e6
    # the dupacks of segments 6..8 come back one RTT after them; the resend follows the third
    third_dupack = 9 * tx + 0.020 + 52 * 0 + 0.020
    assert delivered[0][1] == pytest.approx(third_dupack + tx + 0.020, abs=1e-9)
    # CUBIC: ssthresh = 0.7 x the window at the loss (10 + the 3 MSS the first ACKs added)
    assert conn.w.ssthresh == int(13 * 0.7) * MSS == conn.w.cwnd


def test_a_lost_lone_segment_waits_for_the_rto_which_doubles_per_expiry():
    """No later data, so no duplicate ACK: only the timer recovers it. The first RTO is the
    handshake's (RFC 6298: SRTT + 4 RTTVAR = 3 RTT, at least 200 ms), then 2x and 4x."""
    up = DroppingLink(LinkConfig(bandwidth_mbps=10, delay_ms=50), drop={0, 1, 2})
    down = Link(LinkConfig(delay_ms=50), 1, "down", 100)
    q, conn, delivered = connection(up, down, rtt=0.1)
    conn.write(0.0, 1000, "small")
    q.run_until(30.0)
    sends = [t for t, _ in up.log]
    rto = 0.3
    assert sends == pytest.approx([0.0, rto, rto + 2 * rto, rto + 2 * rto + 4 * rto], abs=1e-9)
    assert conn.stats.timeouts == 3
    assert delivered[0][1] == pytest.approx(sends[-1] + 1052 * 8 / 10e6 + 0.050, abs=1e-9)
    assert conn.w.cwnd == MSS  # one MSS after the timeout (the 1000 bytes ACKed are less than an MSS)


def test_without_timestamps_karns_rule_skips_the_sample_of_a_retransmission():
    def srtt_after(timestamps: bool) -> float:
        up = DroppingLink(LinkConfig(bandwidth_mbps=10, delay_ms=50), drop={0})
        down = Link(LinkConfig(delay_ms=50), 1, "down", 100)
        q, conn, _ = connection(up, down, TcpConfig(timestamps=timestamps), rtt=0.1)
        conn.write(0.0, 1000, "small")
        q.run_until(30.0)
        return conn.srtt

    assert srtt_after(False) == pytest.approx(0.1)  # the handshake's sample only
    # with timestamps the resend gives a sample: RTT + its transmission + the 40 ms delayed ACK
    assert srtt_after(True) == pytest.approx(0.875 * 0.1 + 0.125 * (0.1 + 1052 * 8 / 10e6 + 0.040))


@pytest.mark.parametrize("restart", [True, False])
def test_restart_after_idle_halves_the_window_per_idle_rto(restart):
    up = Link(LinkConfig(bandwidth_mbps=1000, delay_ms=5), 1, "up", 100)
    down = Link(LinkConfig(delay_ms=5), 1, "down", 100)
    q, conn, delivered = connection(up, down, TcpConfig(restart_after_idle=restart), rtt=0.01)
    conn.write(0.0, 300 * MSS, "big")
    q.run_until(2.0)
    grown = conn.w.cwnd
    assert grown > 100 * MSS
    conn.write(2.0, MSS, "after idle")  # idle ~2 s, RTO 200 ms: 9 RTOs
    if restart:
        assert conn.w.cwnd == 10 * MSS  # not below the initial window
        assert conn.w.ssthresh >= grown * 3 // 4
    else:
        assert conn.w.cwnd == grown


@pytest.mark.parametrize("stack", list(TcpStack))
@pytest.mark.parametrize("cc", list(CongestionControl))
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_every_message_arrives_once_in_order_under_loss_jitter_and_a_small_queue(stack, cc, seed):
    up = Link(
        LinkConfig.model_validate({
            "bandwidth_mbps": 5, "delay_ms": 30, "jitter_ms": 20, "queue": {"packets": 20},
            "loss": {"model": "gilbert_elliott", "p": 0.02, "r": 0.3, "loss_in_bad": 0.5},
        }),
        seed, "up", 1e4,
    )
    down = Link(LinkConfig(delay_ms=30, jitter_ms=25, loss={"model": "bernoulli", "rate": 0.05}), seed, "down", 1e4)
    q, conn, delivered = connection(up, down, TcpConfig(congestion_control=cc, stack=stack))
    rng = np.random.default_rng(seed)
    t = 0.0
    for i in range(60):
        t += float(rng.exponential(0.2))
        q.run_until(t)
        conn.write(t, int(rng.integers(1, 60_000)), i)
    q.run_until(3600.0)
    assert [m for m, _ in delivered] == list(range(60))
    times = [t for _, t in delivered]
    assert times == sorted(times)
    assert conn.una == conn.nxt == conn.app_end
    assert conn.stats.retransmitted_segments > 0  # losses happened and were repaired
