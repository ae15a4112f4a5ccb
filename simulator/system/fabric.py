"""Wiring of the network: per-agent (or per-cell shared) uplinks, per-agent downlinks, each agent's
edge uploader and its cloud inbox, the recorder of link state, the end-of-run drain, and the
snapshot of it all as plain data (outcome.py)."""

import copy
from collections.abc import Generator, Mapping
from pathlib import Path
from typing import Any

import simpy

from simulator.net.config import NetworkConfig, ProtocolConfig, Transport
from simulator.net.link import Link
from simulator.net.receiver import AgentInbox, CloudIngest
from simulator.net.tcp_transport import AgentStreams, TcpDriver
from simulator.net.uploader import EdgeUploader, uploader_class
from simulator.system.outcome import AgentOutcome, LinkOutcome, LinkTrace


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
        ingest: Mapping[int, CloudIngest] | None = None,
        ack_delay_s: float = 0.0,
        base_dir: Path | None = None,
        run_reaches_s: float = 0.0,
    ) -> None:
        """`ingest`: each agent's cloud (None: an instant, link-only cloud). `run_reaches_s`: a time the
        run is sure to reach (link-only: the sources' stop), before which an instant cloud's reaction
        to a copy may be computed when it is sent."""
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
        self.streams: dict[int, AgentStreams] | None = None
        if network.transport is Transport.TCP:  # one TCP connection up and one down per agent
            driver = TcpDriver(env)
            self.streams = {
                agent: AgentStreams(driver, network.tcp, uplink_of[agent], self.downlinks[agent])
                for agent in range(n_agents)
            }
        self.inboxes = {
            agent: AgentInbox(
                env,
                agent,
                self.downlinks[agent],
                protocol.ack_size_bytes,
                ack_delay_s,
                ingest[agent] if ingest is not None else None,
                self.streams[agent] if self.streams is not None else None,
            )
            for agent in range(n_agents)
        }
        self.uploaders: dict[int, EdgeUploader] = {
            agent: uploader_class(protocol.policy)(
                env,
                agent,
                protocol,
                uplink_of[agent],
                self.inboxes[agent],
                memories[agent].total(0),
                run_reaches_s,
                self.streams[agent] if self.streams is not None else None,
            )
            for agent in range(n_agents)
        }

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
                backlog_bytes, backlog_packets, served_bytes = link.state_at(now)
                trace.backlog_bytes.append(backlog_bytes)
                trace.backlog_packets.append(backlog_packets)
                trace.off.append(link.is_off(now))
                trace.served_bytes.append(served_bytes)
            yield self.env.timeout(interval_s)

    def all_queues_empty(self) -> bool:
        """Every Q_t is empty now (O(agents): for a few agents; a fleet uses `drained`)."""
        for uploader in self.uploaders.values():
            uploader.sync()
            if uploader.queue:
                return False
        return True

    def drained(self, not_before_s: float, deadline_s: float) -> Generator[simpy.Event, Any, None]:
        """A process that ends once every Q_t is empty at or after the time `not_before_s`, or at the
        time `deadline_s`. It costs O(1) per event: it wakes only when a queue it waits for shrinks."""
        env = self.env
        if env.now < not_before_s:
            yield env.timeout(not_before_s - env.now)
        while env.now < deadline_s:
            watch = _DrainWatch(env, self.uploaders.values())  # O(agents), once per wave of refills
            if watch.all_empty.triggered:
                return
            yield env.any_of([watch.all_empty, env.timeout(deadline_s - env.now)])
            watch.active = False

    def agent_outcomes(self, duplicates_inserted: Mapping[int, int] | None = None) -> dict[int, AgentOutcome]:
        """Every agent's records, trace and counters now (uploaders synced first). `duplicates_inserted`:
        per agent, from the cloud's own keyframe database (default: the link-only inbox's)."""
        outcomes = {}
        for agent, uploader in self.uploaders.items():
            uploader.sync()
            inbox = self.inboxes[agent]
            outcomes[agent] = AgentOutcome(
                agent=agent,
                records=uploader.records,
                queue_trace=uploader.trace,
                uploader=copy.copy(uploader.stats),
                inbox=copy.copy(inbox.stats),
                duplicates_inserted=(
                    duplicates_inserted[agent] if duplicates_inserted is not None else inbox.duplicates_stored()
                ),
                rto_s=uploader.rto_s,
            )
        return outcomes

    def link_outcomes(self, end_s: float) -> tuple[dict[str, LinkOutcome], dict[str, LinkOutcome]]:
        """(uplinks by name, downlinks by name) at `end_s`."""
        return (
            {name: _link_outcome(link, end_s) for name, link in self.uplinks.items()},
            {link.name: _link_outcome(link, end_s) for link in self.downlinks.values()},
        )


def _link_outcome(link: Link, end_s: float) -> LinkOutcome:
    capacity = link.capacity_bytes(0.0, end_s)
    return LinkOutcome(
        name=link.name,
        stats=copy.copy(link.stats),
        bytes_served=link.bytes_served_by(end_s),
        capacity_bytes=capacity if capacity != float("inf") else None,
    )


class _DrainWatch:
    """Succeeds `all_empty` once every watched uploader's Q_t has been seen empty. Each non-empty one is
    woken by its own `space_freed` only: O(1) per event, whatever the number of agents. A queue seen
    empty may fill again (a producer's held keyframe, policy block): `drained` then checks every
    queue once more before it ends."""

    def __init__(self, env: simpy.Environment, uploaders: Any) -> None:
        self.all_empty = env.event()
        self.active = True
        self._busy = 0
        for uploader in uploaders:
            uploader.sync()
            if uploader.queue:
                self._busy += 1
                self._watch(uploader)
        if not self._busy:
            self.all_empty.succeed()

    def _watch(self, uploader: EdgeUploader) -> None:
        uploader.space_freed().callbacks.append(lambda _event: self._space_freed(uploader))

    def _space_freed(self, uploader: EdgeUploader) -> None:
        if not self.active:
            return
        uploader.sync()
        if uploader.queue:
            self._watch(uploader)
            return
        self._busy -= 1
        if not self._busy:
            self.all_empty.succeed()
