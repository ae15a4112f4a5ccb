"""Small builders shared by the network tests."""

from simulator.experiment.scenario import Scenario, scenario_from_dict
from simulator.system.link_only import SimOutcome, run_link_only


def scenario(**raw) -> Scenario:
    base = {"name": "t", "duration_s": 60, "agents": 1}
    base.update(raw)
    return scenario_from_dict(base)


def simulate(s: Scenario) -> SimOutcome:
    return run_link_only(
        seed=s.seed,
        n_agents=s.agents,
        duration_s=s.duration_s,
        drain_s=s.drain_s,
        source=s.synthetic,
        network=s.link,
        protocol=s.protocol,
        memory=s.memory,
        cloud=s.cloud,
        output=s.output,
    )
