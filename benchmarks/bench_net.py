"""Link-only speed: 100 agents x 1 simulated hour at 1.9 keyframes/s with ACKs, 5 % loss and jitter.

Reported as keyframe round trips per wall second (target >= 50,000 on this 2-core machine, i.e.
the ~684,000 keyframes in under 15 s), and as a ratio to SimPy's bare timeout rate measured in the
same process, which is what this machine's load does not move (target >= 50,000 / 1.5 M = 0.033).
"""

import statistics
import time

import pytest
import simpy

from simulator.experiment.scenario import scenario_from_dict
from simulator.system.link_only import run_link_only

FLEET = {
    "name": "bench_fleet_100",
    "seed": 1,
    "duration_s": 3600,
    "drain_s": 30,
    "agents": 100,
    "synthetic": {"rate_hz": 1.9, "mean_size_mb": 0.5},
    "link": {
        "uplink": {"bandwidth_mbps": 50, "delay_ms": 50, "jitter_ms": 20, "loss": {"model": "bernoulli", "rate": 0.05}},
        "downlink": {"delay_ms": 50, "jitter_ms": 20, "loss": {"model": "bernoulli", "rate": 0.05}},
    },
    "output": {"timeseries_interval_s": 10},
}


def bare_timeouts_per_s(n: int = 500_000) -> float:
    env = simpy.Environment()

    def proc():
        for _ in range(n):
            yield env.timeout(1)

    env.process(proc())
    start = time.perf_counter()
    env.run()
    return n / (time.perf_counter() - start)


@pytest.mark.bench
def test_fleet_link_only_round_trips_per_second(bench_report):
    s = scenario_from_dict(FLEET)
    rates, walls, ratios = [], [], []
    for _ in range(3):
        simpy_rate = bare_timeouts_per_s()
        out = run_link_only(s)
        n = sum(a.uploader.generated for a in out.agents.values())
        assert sum(a.inbox.inserted for a in out.agents.values()) == n  # every keyframe made it
        rates.append(n / out.wall_time_s)
        walls.append(out.wall_time_s)
        ratios.append(rates[-1] / simpy_rate)
    bench_report(
        "net",
        {
            "keyframes": n,
            "wall_s_median": statistics.median(walls),
            "round_trips_per_s_median": statistics.median(rates),
            "ratio_to_bare_simpy_timeouts_median": statistics.median(ratios),
            "target_round_trips_per_s": 50_000,
            "target_ratio": 50_000 / 1.5e6,
        },
    )


SCALE_AGENTS = (1_000, 2_000, 4_000, 10_000)


@pytest.mark.bench
def test_fleet_cost_grows_linearly_in_agents(bench_report):
    """The bench fleet's links and protocol for 10 simulated seconds (then the drain) at 1,000 to
    10,000 agents: the cost should grow about as the agents (goal: ~10x from 1,000 to 10,000)."""
    points = []
    for agents in SCALE_AGENTS:
        s = scenario_from_dict({**FLEET, "name": f"scale_{agents}", "agents": agents, "duration_s": 10})
        cpu = time.process_time()
        out = run_link_only(s)
        points.append(
            {
                "agents": agents,
                "keyframes": sum(a.uploader.generated for a in out.agents.values()),
                "sim_end_s": out.end_s,
                "wall_s": out.wall_time_s,
                "cpu_s": time.process_time() - cpu,
            }
        )
    bench_report(
        "net_scale",
        {
            "points": points,
            "cpu_ratio_10k_to_1k": points[-1]["cpu_s"] / points[0]["cpu_s"],
            "target_ratio": 10.0,
        },
    )
