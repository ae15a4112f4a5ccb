"""A deliberately naive reference of upload-acknowledge-release, to compare the real uploader with
(simulator/net/uploader.py, deferred.py, receiver.py; tests/net/test_reference_uploader.py).

Written from the protocol's rules, not from the real code's structure: every copy of a keyframe is
a SimPy process of its own (sent, then waiting for its ACK or its timeout), every copy on the wire a
process that reaches the cloud at its arrival time, every ACK a process that reaches the edge at
its own. No deferral, no closed-form reaction of the cloud, no timer heap: the state is read and
changed only at the event where it happens. What it shares with the real code is only what is not
under test: the links (`net.link.Link.transmit`, each direction's closed form and random draws), the
synthetic source's size law (`size_sampler`) and the component seeds.

The rules it implements (README "Protocol", net/deferred.py "Event order"):
- Q_t holds each accepted keyframe until its ACK; at most `window` keyframes are in flight; the
  oldest keyframe waiting is sent first.
- attempt k of a keyframe times out after min(rto * backoff**k, max_timeout) (rto = T_ack, or RFC
  6298's in adaptive mode: alpha 1/8, beta 1/4, K 4, floor T_ack, Karn's rule, doubled on timeout);
  on its timeout the keyframe is sent again, or dropped after attempt `max_retries`.
- a full Q_t (bytes budget or count cap): block refuses the new keyframe (the producer retries when
  Q_t next shrinks), drop_newest drops it, drop_oldest drops the oldest keyframes not in flight until
  it fits (or, if that cannot make room, the new one); a keyframe larger than the budget is dropped.
- the cloud inserts each seq's first good copy once, ACKs every good copy, never ACKs a corrupted one;
  a corrupted ACK is rejected by the edge.
- equal times: what the network delivers first, then the producer, then the timers; the timers that
  expire at one instant all expire before anything is resent; between agents, in agent order.
- the run ends once every Q_t is empty after the sources stop, or at duration + drain; what the
  network has delivered by that instant is still handled.
"""

import itertools
from dataclasses import dataclass, field
from heapq import heappush
from typing import Any

import simpy
from simpy.events import NORMAL

from simulator.net.link import Fate, Link
from simulator.rng import component_rng
from simulator.system.synthetic_source import size_sampler

NETWORK, PRODUCER, TIMER = 0.0, float(NORMAL), 2.0
EDGE_COUNTERS = (
    "generated",
    "accepted",
    "acked",
    "dropped",
    "blocked_offers",
    "attempts",
    "retransmissions",
    "timeouts",
    "acks_received",
    "duplicate_acks",
    "late_acks",
    "malformed_acks",
)
CLOUD_COUNTERS = ("received", "inserted", "duplicates", "malformed", "acks_sent")
AFTER_TIMERS = 1e-6  # the agent's resend, after all its timers of the instant (agent ranks differ by >= 1e-3)


def at(env: simpy.Environment, t_s: float, priority: float) -> simpy.Event:
    """An event at the absolute time `t_s` (env.timeout(t_s - now) would round now + delay)."""
    event = env.event()
    event._ok, event._value = True, None
    heappush(env._queue, (t_s, priority, next(env._eid), event))  # type: ignore[attr-defined]
    return event


@dataclass
class Keyframe:
    seq: int
    size_bytes: int
    created_s: float
    attempt_times: list[float] = field(default_factory=list)
    attempt_fates: list[Fate] = field(default_factory=list)
    acked_s: float | None = None
    dropped_s: float | None = None
    drop_reason: str | None = None
    inserted_s: float | None = None
    in_flight: bool = False
    done: simpy.Event | None = None  # succeeds when the keyframe leaves Q_t


class ReferenceAgent:
    """One agent's edge (Q_t, window, timers, policy) and its instant cloud."""

    def __init__(
        self,
        env: simpy.Environment,
        agent: int,
        protocol: Any,
        uplink: Link,
        downlink: Link,
        ack_delay_s: float,
        service_s: float | None = None,
    ):
        self.env, self.agent, self.p = env, agent, protocol
        self.uplink, self.downlink, self.ack_delay_s = uplink, downlink, ack_delay_s
        rank = agent / (agent + 1.0)
        self.network_priority, self.timer_priority = NETWORK + rank, TIMER + rank
        self.budget_bytes = int(protocol.budget_mb * 1e6)
        self.queue: dict[int, Keyframe] = {}
        self.records: list[Keyframe] = []
        self.ready: list[int] = []  # seqs waiting to be (re)sent
        self.trace: list[tuple[float, int, int]] = [(0.0, 0, 0)]
        self.rto_s = protocol.ack_timeout_ms / 1000.0
        self.srtt: float | None = None
        self.rttvar = 0.0
        self.waiters: list[simpy.Event] = []  # succeed when Q_t next shrinks
        self.edge = dict.fromkeys(EDGE_COUNTERS, 0)
        self.cloud = dict.fromkeys(CLOUD_COUNTERS, 0)
        self.inserted: set[int] = set()
        self.resend_pending = False
        self.service_s = service_s  # None: an instant cloud (link-only); else each decode's time
        self.server = simpy.Resource(env, 1) if service_s is not None else None

    # --- Q_t ----------------------------------------------------------------------------------
    def queue_bytes(self) -> int:
        return sum(k.size_bytes for k in self.queue.values())

    def fits(self, size_bytes: int, held: list[Keyframe]) -> bool:
        if self.p.max_queue_keyframes is not None and len(held) >= self.p.max_queue_keyframes:
            return False
        return sum(k.size_bytes for k in held) + size_bytes <= self.budget_bytes

    def leave_queue(self, kf: Keyframe) -> None:
        del self.queue[kf.seq]
        if kf.seq in self.ready:
            self.ready.remove(kf.seq)
        kf.in_flight = False
        self.trace.append((self.env.now, len(self.queue), self.queue_bytes()))
        assert kf.done is not None
        kf.done.succeed()
        waiters, self.waiters = self.waiters, []
        for waiter in waiters:
            waiter.succeed()

    def drop(self, kf: Keyframe, reason: str) -> None:
        kf.dropped_s, kf.drop_reason = self.env.now, reason
        self.edge["dropped"] += 1

    def new_keyframe(self, seq: int, size_bytes: int, created_s: float) -> Keyframe:
        kf = Keyframe(seq, size_bytes, created_s, done=self.env.event())
        self.records.append(kf)
        self.edge["generated"] += 1
        return kf

    def offer(self, seq: int, size_bytes: int, created_s: float) -> str:
        held = list(self.queue.values())
        if not self.fits(size_bytes, held):
            if size_bytes > self.budget_bytes:
                self.drop(self.new_keyframe(seq, size_bytes, created_s), "larger_than_budget")
                return "dropped"
            if self.p.policy == "block":
                self.edge["blocked_offers"] += 1
                return "blocked"
            if self.p.policy == "drop_newest":
                self.drop(self.new_keyframe(seq, size_bytes, created_s), "queue_full_drop_newest")
                return "dropped"
            victims: list[Keyframe] = []  # drop_oldest: the oldest not in flight, until it fits
            for kf in held:
                if self.fits(size_bytes, [k for k in held if k not in victims]):
                    break
                if not kf.in_flight:
                    victims.append(kf)
            if not self.fits(size_bytes, [k for k in held if k not in victims]):
                self.drop(self.new_keyframe(seq, size_bytes, created_s), "queue_full_all_in_flight")
                return "dropped"
            for kf in victims:
                self.leave_queue(kf)
                self.drop(kf, "queue_full_drop_oldest")
        kf = self.new_keyframe(seq, size_bytes, created_s)
        self.edge["accepted"] += 1
        self.queue[seq] = kf
        self.trace.append((self.env.now, len(self.queue), self.queue_bytes()))
        self.ready.append(seq)
        self.send_what_the_window_allows()
        return "accepted"

    # --- sending ------------------------------------------------------------------------------
    def in_flight(self) -> int:
        return sum(k.in_flight for k in self.queue.values())

    def send_what_the_window_allows(self) -> None:
        while self.ready and self.in_flight() < self.p.window:
            seq = min(self.ready)
            self.ready.remove(seq)
            self.send(self.queue[seq])

    def send(self, kf: Keyframe) -> None:
        """Put a copy on the uplink now; its process waits for the ACK or the timeout."""
        now = self.env.now
        attempt = len(kf.attempt_times)
        fate, arrival_s = self.uplink.transmit(now, kf.size_bytes)
        kf.attempt_times.append(now)
        kf.attempt_fates.append(fate)
        kf.in_flight = True
        self.edge["attempts"] += 1
        self.edge["retransmissions"] += attempt > 0
        timeout_s = min(self.rto_s * self.p.backoff_factor**attempt, self.p.max_timeout_ms / 1000.0)
        if fate in (Fate.DELIVERED, Fate.CORRUPTED):
            self.env.process(self.copy_on_the_wire(kf, fate is Fate.CORRUPTED, arrival_s))
        self.env.process(self.copy(kf, attempt, now + timeout_s))

    def copy(self, kf: Keyframe, attempt: int, deadline_s: float):
        """One attempt, sent: wait for the keyframe's ACK or this attempt's timeout."""
        assert kf.done is not None
        timer = at(self.env, deadline_s, self.timer_priority)
        yield kf.done | timer
        if kf.done.triggered or len(kf.attempt_times) != attempt + 1:
            return  # acknowledged (or dropped) first
        self.edge["timeouts"] += 1
        if self.p.ack_timeout_mode == "adaptive":
            self.rto_s = min(self.rto_s * self.p.backoff_factor, self.p.max_timeout_ms / 1000.0)
        kf.in_flight = False
        if self.p.max_retries is not None and attempt >= self.p.max_retries:
            self.leave_queue(kf)
            self.drop(kf, "retries_exhausted")
        else:
            self.ready.append(kf.seq)
        if not self.resend_pending:  # after every timer of this instant
            self.resend_pending = True
            self.env.process(self.resend_after_timers())

    def resend_after_timers(self):
        yield at(self.env, self.env.now, self.timer_priority + AFTER_TIMERS)
        self.resend_pending = False
        self.send_what_the_window_allows()

    # --- the cloud ----------------------------------------------------------------------------
    def copy_on_the_wire(self, kf: Keyframe, corrupted: bool, arrival_s: float):
        yield at(self.env, arrival_s, self.network_priority)
        cloud = self.cloud
        cloud["received"] += 1
        if self.server is not None and (corrupted or kf.seq not in self.inserted):
            # a slow cloud decodes every copy but a good one of a keyframe it has (re-ACKed at once),
            # one at a time, in arrival order, `service_s` each
            with self.server.request() as turn:
                yield turn
                yield self.env.timeout(self.service_s)
        if corrupted:
            cloud["malformed"] += 1
            return
        if kf.seq in self.inserted:
            cloud["duplicates"] += 1
        else:
            self.inserted.add(kf.seq)
            kf.inserted_s = self.env.now
            cloud["inserted"] += 1
        cloud["acks_sent"] += 1
        fate, ack_arrival_s = self.downlink.transmit(self.env.now + self.ack_delay_s, self.p.ack_size_bytes)
        if fate in (Fate.DELIVERED, Fate.CORRUPTED):
            self.env.process(self.ack_on_the_wire(kf, fate is Fate.CORRUPTED, ack_arrival_s))

    # --- ACKs ---------------------------------------------------------------------------------
    def ack_on_the_wire(self, kf: Keyframe, corrupted: bool, arrival_s: float):
        yield at(self.env, arrival_s, self.network_priority)
        edge = self.edge
        if corrupted:
            edge["malformed_acks"] += 1
            return
        edge["acks_received"] += 1
        if kf.acked_s is not None:
            edge["duplicate_acks"] += 1
            return
        if kf.dropped_s is not None:
            edge["late_acks"] += 1
            return
        kf.acked_s = self.env.now
        edge["acked"] += 1
        if self.p.ack_timeout_mode == "adaptive" and len(kf.attempt_times) == 1:
            self.rtt_sample(self.env.now - kf.attempt_times[0])
        self.leave_queue(kf)
        self.send_what_the_window_allows()

    def rtt_sample(self, rtt_s: float) -> None:
        if self.srtt is None:
            self.srtt, self.rttvar = rtt_s, rtt_s / 2.0
        else:
            self.rttvar = 0.75 * self.rttvar + 0.25 * abs(self.srtt - rtt_s)
            self.srtt = 0.875 * self.srtt + 0.125 * rtt_s
        t_ack, t_max = self.p.ack_timeout_ms / 1000.0, self.p.max_timeout_ms / 1000.0
        self.rto_s = min(max(t_ack, self.srtt + 4.0 * self.rttvar), t_max)

    def space_freed(self) -> simpy.Event:
        waiter = self.env.event()
        self.waiters.append(waiter)
        return waiter


def source(env: simpy.Environment, agent: ReferenceAgent, config: Any, rng, stop_s: float):
    """Synthetic keyframes: periodic or Poisson; under block, the refused keyframe is held and
    offered again when Q_t shrinks, and the next one comes one gap after it was taken."""
    period_s = 1.0 / config.rate_hz
    poisson = config.arrival == "poisson"
    next_size = size_sampler(config, rng)
    if poisson:
        first_s = float(rng.exponential(period_s))
    else:
        first_s = float(rng.uniform(0.0, period_s)) if config.random_phase else 0.0
    if first_s >= stop_s:
        return
    yield at(env, first_s, PRODUCER)
    for seq in itertools.count():
        size_bytes, created_s = next_size(), env.now
        gap_s = float(rng.exponential(period_s)) if poisson else period_s
        while agent.offer(seq, size_bytes, created_s) == "blocked":
            yield agent.space_freed()
        next_s = env.now + gap_s
        if next_s >= stop_s:
            return
        yield at(env, next_s, PRODUCER)


@dataclass
class ReferenceOutcome:
    end_s: float
    agents: dict[int, ReferenceAgent]


def run_reference(s: Any, base_dir=None, service_s: float | None = None) -> ReferenceOutcome:
    """A link-only scenario (experiment.scenario.Scenario, UDP transport) through the reference;
    `service_s`: the cloud takes this long to decode each copy, one at a time (None: instant)."""
    env = simpy.Environment()
    horizon_s = s.duration_s + s.drain_s
    cell = s.link.agents_per_cell
    uplinks: dict[str, Link] = {}
    agents = {}
    for a in range(s.agents):
        name = f"uplink/{a}" if cell is None else f"uplink/cell{a // cell}"
        if name not in uplinks:
            uplinks[name] = Link(s.link.uplink, s.seed, name, horizon_s, base_dir)
        downlink = Link(s.link.downlink, s.seed, f"downlink/{a}", horizon_s, base_dir)
        ack_delay_s = s.cloud.ack_delay_ms / 1000.0
        agents[a] = ReferenceAgent(env, a, s.protocol, uplinks[name], downlink, ack_delay_s, service_s)
    for a, agent in agents.items():
        env.process(source(env, agent, s.synthetic, component_rng(s.seed, "source", a), s.duration_s))

    def drained():
        yield env.timeout(s.duration_s)
        while env.now < horizon_s:
            busy = [agent for agent in agents.values() if agent.queue]
            if not busy:
                return
            yield env.any_of([agent.space_freed() for agent in busy] + [env.timeout(horizon_s - env.now)])

    env.run(until=env.process(drained()))
    end_s = env.now
    while env._queue and env._queue[0][0] <= end_s and env._queue[0][1] < PRODUCER:  # type: ignore[attr-defined]
        env.step()  # what the network delivered by the end (and what it sets off at once)
    return ReferenceOutcome(end_s, agents)
