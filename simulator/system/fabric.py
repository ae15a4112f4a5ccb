"""Wiring of the network: per-agent (or per-cell shared) uplinks, per-agent downlinks, the edge
uploaders and the cloud receiver, plus the recorders of Q_t, M_edge and link state."""

from collections.abc import Generator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import simpy

from simulator.net.config import NetworkConfig, ProtocolConfig
from simulator.net.link import Link
from simulator.net.protocol import CloudReceiver, EdgeUploader, Ingest, KeyframeRecord


@dataclass
class LinkTrace:
    t_s: list[float] = field(default_factory=list)
    link: list[str] = field(default_factory=list)
    backlog_bytes: list[float] = field(default_factory=list)
    backlog_packets: list[int] = field(default_factory=list)
    off: list[bool] = field(default_factory=list)
    served_bytes: list[float] = field(default_factory=list)


class EdgeMemory:
    """Eq. 1 with real byte counts: M_0 + (bytes the sliding window holds) + (bytes Q_t holds)."""

    def __init__(self, base_bytes: int, window_bytes: int) -> None:
        self.base_bytes = base_bytes
        self.window_bytes = window_bytes
        self.extra_bytes = 0  # local single-device mode: the backend's map and graph live here too

    def total(self, queue_bytes: int) -> int:
        return self.base_bytes + self.window_bytes + self.extra_bytes + queue_bytes


class NetworkFabric:
    def __init__(
        self,
        env: simpy.Environment,
        n_agents: int,
        network: NetworkConfig,
        protocol: ProtocolConfig,
        run_seed: int,
        horizon_s: float,
        memories: dict[int, EdgeMemory],
        ingest: Ingest | None = None,
        ack_delay_s: float = 0.0,
        base_dir: Path | None = None,
        run_reaches_s: float = 0.0,
    ) -> None:
        """`run_reaches_s`: a time the run is sure to reach (link-only: the sources' stop), before
        which an instant cloud's reaction to a copy may be computed when it is sent."""
        self.env = env
        self.memories = memories
        self.link_trace = LinkTrace()
        cell = network.agents_per_cell
        self.uplinks: dict[str, Link] = {}
        uplink_of: dict[int, Link] = {}
        for agent in range(n_agents):
            name = f"uplink/{agent}" if cell is None else f"uplink/cell{agent // cell}"
            if name not in self.uplinks:
                self.uplinks[name] = Link(network.uplink, run_seed, name, horizon_s, base_dir)
            uplink_of[agent] = self.uplinks[name]
        self.downlinks = {
            agent: Link(network.downlink, run_seed, f"downlink/{agent}", horizon_s, base_dir)
            for agent in range(n_agents)
        }
        self.uploaders: dict[int, EdgeUploader] = {}
        self.receiver = CloudReceiver(env, protocol, self.downlinks, self.uploaders, ingest, ack_delay_s)
        for agent in range(n_agents):
            self.uploaders[agent] = EdgeUploader(
                env,
                agent,
                protocol,
                uplink_of[agent],
                self.receiver.inboxes[agent].deliver,
                memories[agent].total(0),
                instant_cloud=ingest is None,
                run_reaches_s=run_reaches_s,
            )

    def update_memory(self, agent: int) -> None:
        """Call when the window or backend bytes change, so M_edge's trace stays exact."""
        self.uploaders[agent].set_fixed_bytes(self.memories[agent].total(0))

    def sample_links(self, interval_s: float) -> Generator[simpy.Event, Any, None]:
        trace = self.link_trace
        links = list(self.uplinks.items())  # downlinks carry only ACKs: their counters are in run.json
        while True:
            now = self.env.now
            for name, link in links:
                trace.t_s.append(now)
                trace.link.append(name)
                trace.backlog_bytes.append(link.backlog_bytes(now))
                trace.backlog_packets.append(link.backlog_packets(now))
                trace.off.append(link.is_off(now))
                trace.served_bytes.append(link.stats.bytes_served)
            yield self.env.timeout(interval_s)

    def all_queues_empty(self) -> bool:
        return all(not u.queue for u in self.uploaders.values())

    def records(self) -> list[KeyframeRecord]:
        return [r for u in self.uploaders.values() for r in u.records]

    def drained(self, not_before_s: float, deadline_s: float) -> Generator[simpy.Event, Any, None]:
        """A process that ends when every Q_t is empty after `not_before_s`, or at the deadline."""
        env = self.env
        yield env.timeout(not_before_s)
        while not self.all_queues_empty() and env.now < deadline_s:
            waits = [u.space_freed() for u in self.uploaders.values() if u.queue]
            yield env.any_of([*waits, env.timeout(deadline_s - env.now)])
