"""The network fabric: the end-of-run drain and the outcome snapshot."""

import simpy

from simulator.net.config import LinkConfig, NetworkConfig, ProtocolConfig
from simulator.net.uploader import EdgeUploader
from simulator.system.fabric import EdgeMemory, NetworkFabric


def fabric_of(env, n_agents, downlink_delay_ms=0.0, **protocol):
    network = NetworkConfig(uplink=LinkConfig(delay_ms=10), downlink=LinkConfig(delay_ms=downlink_delay_ms))
    memories = {a: EdgeMemory(100, 0) for a in range(n_agents)}
    return NetworkFabric(env, n_agents, network, ProtocolConfig(**protocol), 0, 100.0, memories)


def test_drained_waits_until_the_absolute_time_not_before():
    """Started at t = 4 with not_before_s = 10, the drain ends at 10 (a relative wait would end at 14)."""
    env = simpy.Environment()
    fabric = fabric_of(env, 1)
    log = []

    def later():
        yield env.timeout(4)
        yield env.process(fabric.drained(not_before_s=10, deadline_s=50))
        log.append(("drained", env.now))

    env.process(later())
    env.run()
    assert log == [("drained", 10)]


def test_drained_ends_at_the_last_ack_or_at_the_deadline():
    env = simpy.Environment()
    fabric = fabric_of(env, 3, downlink_delay_ms=5)
    for agent, uploader in fabric.uploaders.items():
        uploader.offer(0, 1000, 0.0)
        if agent == 2:
            uploader.offer(1, 1000, 0.0)
    done = env.process(fabric.drained(0.0, 50.0))
    env.run(until=done)
    assert env.now == 0.015  # every ACK back after 10 + 5 ms
    assert fabric.all_queues_empty()

    env = simpy.Environment()
    fabric = fabric_of(env, 2, downlink_delay_ms=5000)  # ACKs would come at 5.01 s
    fabric.uploaders[1].offer(0, 1000, 0.0)
    done = env.process(fabric.drained(0.0, 2.0))
    env.run(until=done)
    assert env.now == 2.0 and fabric.uploaders[1].q_len == 1


def test_drained_costs_o1_per_event_not_o_agents(monkeypatch):
    """Each agent's queue empties at its own time: the drain looks at each uploader a few times in all
    (watch, its own wake-up, the final check), not at every uploader on every event."""
    n = 200
    env = simpy.Environment()
    network = NetworkConfig(downlink=LinkConfig(delay_ms=0.0))
    memories = {a: EdgeMemory(100, 0) for a in range(n)}
    fabric = NetworkFabric(env, n, network, ProtocolConfig(), 0, 100.0, memories)
    for agent, uploader in fabric.uploaders.items():  # agent a's copy arrives after a ms
        fabric.uplinks[f"uplink/{agent}"]._fixed_delay_s = agent / 1000.0
        uploader.offer(0, 1000, 0.0)
    syncs = []
    original = EdgeUploader.sync
    monkeypatch.setattr(EdgeUploader, "sync", lambda self: (syncs.append(self.agent), original(self))[1])
    done = env.process(fabric.drained(0.0, 50.0))
    env.run(until=done)
    assert env.now == (n - 1) / 1000.0
    assert len(syncs) <= 4 * n  # an O(agents) scan per event would be ~n * n / 2 = 20,000


def test_the_outcome_snapshot_applies_what_arrived_by_the_end():
    """An ACK that arrived while the uploader was quiet (deferred to the producer's next call) is
    applied by the snapshot: its record is acked and Q_t is empty in the outcome."""
    env = simpy.Environment()
    fabric = fabric_of(env, 1, downlink_delay_ms=5)
    uploader = fabric.uploaders[0]
    uploader.offer(0, 1000, 0.0, next_call_s=10.0)  # quiet: the ACK (at 0.015 s) may wait for t = 10
    env.run(until=1.0)
    assert uploader.q_len == 1  # a pure read: not yet applied
    outcome = fabric.agent_outcomes()[0]
    assert outcome.records[0].acked_s == 0.015 and outcome.queue_trace[-1] == (0.015, 0, 0, 100)
    assert outcome.uploader.acked == 1 and outcome.inbox.inserted == 1
