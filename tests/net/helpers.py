"""Small builders shared by the network tests."""

from simulator.experiment.runner import simulate as simulate_scenario
from simulator.experiment.scenario import Scenario, scenario_from_dict
from simulator.system.outcome import SimOutcome


def scenario(**raw) -> Scenario:
    base = {"name": "t", "duration_s": 60, "agents": 1}
    base.update(raw)
    return scenario_from_dict(base)


def simulate(s: Scenario) -> SimOutcome:
    return simulate_scenario(s)
