"""`link.transport: tcp`: each agent's keyframes as a byte stream over one TCP connection up and
its ACKs over one TCP connection down (ROS 1 TCPROS: a connection per topic), on the same links.

The connections of a run share one `tcp.EventQueue`, which runs in step with SimPy: a `Wakeup` at
the queue's next event handles every queue event of that instant before any other SimPy event of
the same instant (priority below the network's), so a copy fully received by the cloud and an ACK
message reaching the edge act at their own times, and every write into a stream happens at a time
the queue has reached. Several agents' flows on one shared uplink (`agents_per_cell`) meet in its
queue in time order, so they interact as they do on a real bottleneck.

The application's upload-ACK-release protocol runs on top unchanged: a (re)send of a keyframe is a
write of the whole keyframe into the stream (a retransmission by T_ack is a second copy behind the
first, as an application resend over TCP is); the cloud's ACK is a 64-byte message on the down
stream, written `ack_delay_ms` after the insert.
"""

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import simpy

from simulator.net.config import TcpConfig
from simulator.net.link import Link
from simulator.net.tcp import EventQueue
from simulator.net.tcp_ns3 import connection_type
from simulator.net.wakeup import Wakeup

if TYPE_CHECKING:
    from simulator.net.receiver import AckReceiver

TCPROS_LENGTH_PREFIX_BYTES = 4  # TCPROS frames each message with its length
_BEFORE_NETWORK_PRIORITY = -1.0  # the queue's events of an instant run before the agents' own


class TcpDriver:
    """Runs the run's TCP event queue in step with SimPy time."""

    def __init__(self, env: simpy.Environment) -> None:
        self.env = env
        self.queue = EventQueue()
        self._wake_s = math.inf

    def kick(self) -> None:
        """Something was added to the queue: make sure SimPy wakes for its next event."""
        t = self.queue.next_time()
        if t < self._wake_s:
            self._wake_s = t
            Wakeup(self.env, max(t, self.env.now), self._woken, t, _BEFORE_NETWORK_PRIORITY)

    def _woken(self, event: Wakeup) -> None:
        if event.value == self._wake_s:
            self._wake_s = math.inf
        self.queue.run_until(self.env.now)
        self.kick()

    def at(self, t_s: float, handler: Callable[[Any], None], arg: Any = None) -> None:
        self.queue.at(t_s, handler, arg)
        self.kick()


def handshake_rtt_s(uplink: Link, downlink: Link, header_bytes: int) -> float:
    """The SYN / SYN-ACK round trip that gives each connection its first RTT sample (base delays
    plus the two small packets' transmission times)."""
    rtt = uplink.config.delay_ms / 1000.0 + downlink.config.delay_ms / 1000.0
    for link in (uplink, downlink):
        if link.config.bandwidth_mbps is not None:
            rtt += header_bytes * 8 / (link.config.bandwidth_mbps * 1e6)
    return rtt


class AgentStreams:
    """One agent's two connections. The uploader `connect`s where fully received copies go and
    writes copies with `send_keyframe`; the cloud's inbox writes ACKs with `send_ack`, each handed
    to its `AckReceiver` (the uploader's arrivals) when the down stream delivers it."""

    def __init__(self, driver: TcpDriver, config: TcpConfig, uplink: Link, downlink: Link) -> None:
        self.driver = driver
        rtt = handshake_rtt_s(uplink, downlink, config.header_bytes)
        self.up = connection_type(config)(driver.queue, config, uplink, downlink, self._copy_arrived, rtt)
        self.down = connection_type(config)(driver.queue, config, downlink, uplink, self._ack_arrived, rtt)
        self._on_copy: Callable[[Any, float], None] | None = None

    def connect(self, on_copy: Callable[[Any, float], None]) -> None:
        """`on_copy(message, t_s)` is called, at t_s, when a copy written by `send_keyframe` is fully received."""
        self._on_copy = on_copy

    def send_keyframe(self, now: float, size_bytes: int, message: Any) -> None:
        self.up.write(now, size_bytes + TCPROS_LENGTH_PREFIX_BYTES, message)
        self.driver.kick()

    def send_ack(self, at_s: float, record: Any, ack_bytes: int, acks: "AckReceiver") -> None:
        """The cloud writes the ACK for `record` at `at_s` (now or later); `acks` gets it on arrival."""
        if at_s <= self.driver.env.now:
            self.down.write(self.driver.env.now, ack_bytes + TCPROS_LENGTH_PREFIX_BYTES, (record, acks))
            self.driver.kick()
        else:
            self.driver.at(at_s, self._write_ack, (record, acks, ack_bytes))

    def _write_ack(self, item: tuple[Any, "AckReceiver", int]) -> None:
        record, acks, ack_bytes = item
        self.down.write(self.driver.queue.now, ack_bytes + TCPROS_LENGTH_PREFIX_BYTES, (record, acks))

    def _copy_arrived(self, message: Any, t_s: float) -> None:
        if self._on_copy is None:
            raise RuntimeError("no uploader connected to this TCP stream")
        self._on_copy(message, t_s)

    def _ack_arrived(self, message: tuple[Any, "AckReceiver"], t_s: float) -> None:
        record, acks = message
        acks.ack_on_the_way(t_s, record, False)
