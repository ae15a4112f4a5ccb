"""Keyframes over TCP without the rest of the system: the workload of the ns-3 reference
(`../shared/tools/ns3_tcp_reference/ns3ref.py`), for validating `tcp.TcpConnection` against it.

Per agent: its own uplink and downlink; a data connection up (each keyframe written whole into
the stream when it is created, with a 4-byte length prefix as TCPROS frames messages) and an ACK
connection down (64 bytes per keyframe, written when the cloud has the whole keyframe). Nothing
is resent by the application: TCP alone recovers losses.
"""

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from simulator.net.config import LinkConfig, TcpConfig
from simulator.net.link import Link
from simulator.net.tcp import EventQueue, TcpConnection
from simulator.net.tcp_ns3 import connection_type

TCPROS_LENGTH_PREFIX_BYTES = 4


@dataclass
class KeyframeStreamCase:
    rate_mbps: float
    delay_ms: float
    loss: float
    created_s: Sequence[Sequence[float]]  # per agent, keyframe creation times
    keyframe_bytes: int = 500_000
    ack_bytes: int = 64
    down_delay_ms: float = 0.06
    queue_packets: int = 1000
    end_s: float = 90.0
    seed: int = 1

    def uplink(self) -> LinkConfig:
        return LinkConfig.model_validate({
            "bandwidth_mbps": self.rate_mbps, "delay_ms": self.delay_ms, "queue": {"packets": self.queue_packets},
            "loss": {"model": "bernoulli", "rate": self.loss},
        })

    def downlink(self) -> LinkConfig:
        return LinkConfig.model_validate({
            "bandwidth_mbps": self.rate_mbps, "delay_ms": self.down_delay_ms, "queue": {"packets": self.queue_packets},
        })


@dataclass
class KeyframeTimes:
    """Per keyframe: agent, seq, created, fully received at the cloud, ACK back at the edge (NaN: never)."""

    agent: list[int] = field(default_factory=list)
    seq: list[int] = field(default_factory=list)
    created_s: list[float] = field(default_factory=list)
    recv_s: list[float] = field(default_factory=list)
    acked_s: list[float] = field(default_factory=list)


def handshake_rtt_s(up: LinkConfig, down: LinkConfig, header_bytes: int) -> float:
    """The SYN / SYN-ACK round trip that gives a connection its first RTT sample."""
    rtt = (up.delay_ms + down.delay_ms) / 1000.0
    for link in (up, down):
        if link.bandwidth_mbps is not None:
            rtt += header_bytes * 8 / (link.bandwidth_mbps * 1e6)
    return rtt


def run_keyframe_stream(case: KeyframeStreamCase, tcp: TcpConfig) -> KeyframeTimes:
    queue = EventQueue()
    out = KeyframeTimes()
    writes: list[tuple[float, int, int]] = []  # (created, agent, row)
    ups: list[TcpConnection] = []
    rtt0 = handshake_rtt_s(case.uplink(), case.downlink(), tcp.header_bytes)
    horizon = case.end_s + 10.0
    for agent, created in enumerate(case.created_s):
        uplink = Link(case.uplink(), case.seed, f"uplink/{agent}", horizon)
        downlink = Link(case.downlink(), case.seed, f"downlink/{agent}", horizon)

        def acked(row: int, t_s: float) -> None:
            if np.isnan(out.acked_s[row]):
                out.acked_s[row] = t_s

        down = connection_type(tcp)(queue, tcp, downlink, uplink, acked, rtt0)

        def received(row: int, t_s: float, down: TcpConnection = down) -> None:
            out.recv_s[row] = t_s
            down.write(t_s, case.ack_bytes, row)

        ups.append(connection_type(tcp)(queue, tcp, uplink, downlink, received, rtt0))
        for seq, t in enumerate(created):
            row = len(out.agent)
            out.agent.append(agent)
            out.seq.append(seq)
            out.created_s.append(float(t))
            out.recv_s.append(float("nan"))
            out.acked_s.append(float("nan"))
            writes.append((float(t), agent, row))
    for t, agent, row in sorted(writes):
        queue.run_until(t)
        ups[agent].write(t, case.keyframe_bytes + TCPROS_LENGTH_PREFIX_BYTES, row)
    queue.run_until(case.end_s)
    return out


def max_waiting(created_s: Sequence[float], acked_s: Sequence[float]) -> int:
    """The most keyframes created and not yet acknowledged at once (an ACK before a creation at
    the same instant)."""
    events = sorted([(t, 1) for t in created_s] + [(t, -1) for t in acked_s if not np.isnan(t)], key=lambda e: e)
    q = peak = 0
    for _, step in events:
        q += step
        peak = max(peak, q)
    return peak


def stream_metrics(times: KeyframeTimes, duration_s: float = 60.0, keyframe_bits: float = 500_000 * 8) -> dict:
    """The reference's per-case metrics (analyze.py): median / p99 upload latency of the keyframes
    received, keyframes received by `duration_s` per agent, goodput by then, most waiting."""
    agent = np.array(times.agent)
    created = np.array(times.created_s)
    recv = np.array(times.recv_s)
    acked = np.array(times.acked_s)
    got = ~np.isnan(recv)
    latency = recv[got] - created[got]
    agents = np.unique(agent)
    n60 = float(np.sum(recv[got] <= duration_s)) / len(agents)
    return {
        "p50_s": float(np.median(latency)) if latency.size else float("nan"),
        "p99_s": float(np.quantile(latency, 0.99)) if latency.size else float("nan"),
        "received_by_60s": n60,
        "received_end": float(got.sum()) / len(agents),
        "goodput_mbps": n60 * keyframe_bits / duration_s / 1e6,
        "max_waiting": max(max_waiting(created[agent == a].tolist(), acked[agent == a].tolist()) for a in agents),
    }
