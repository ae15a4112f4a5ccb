"""Wakeup (a slotted one-shot event) is ordered exactly like SimPy's own timeouts."""

import simpy

from simulator.net.wakeup import Wakeup


def test_wakeups_and_timeouts_run_in_time_then_creation_order():
    env = simpy.Environment()
    seen: list[str] = []
    delays = [0.3, 0.1, 0.2, 0.1, 0.0, 0.3]
    for i, delay in enumerate(delays):
        name = f"{i}"
        if i % 2:
            Wakeup(env, delay, lambda e, name=name: seen.append(f"w{name}@{env.now}"), None)
        else:
            env.timeout(delay).callbacks.append(lambda e, name=name: seen.append(f"t{name}@{env.now}"))
    env.run()
    assert seen == ["t4@0.0", "w1@0.1", "w3@0.1", "t2@0.2", "t0@0.3", "w5@0.3"]


def test_wakeup_carries_its_value_and_runs_inside_processes_time():
    env = simpy.Environment()
    got: list[tuple[float, object]] = []

    def proc():
        yield env.timeout(1.0)
        Wakeup(env, env.now + 0.5, lambda e: got.append((env.now, e.value)), "payload")
        yield env.timeout(1.0)

    env.process(proc())
    env.run()
    assert got == [(1.5, "payload")] and env.now == 2.0
