"""Processors: a device's cores as a SimPy PriorityResource, with the time each job is charged.

Tracking asks with priority 0, backend work with 1: when every core is busy with backend jobs (local
single-device mode), the next frame waits for a core, which is how tracking time rises there.
"""

from collections.abc import Generator
from typing import Any

import simpy

TRACKING_PRIORITY = 0
BACKEND_PRIORITY = 1


class Processor:
    def __init__(self, env: simpy.Environment, cores: int, speed: float, name: str) -> None:
        self.env = env
        self.cores = simpy.PriorityResource(env, capacity=cores)
        self.speed = speed
        self.name = name
        self.busy_s = 0.0

    def run(self, host_seconds: float, priority: int) -> Generator[simpy.Event, Any, float]:
        """Hold one core for `host_seconds / speed`; returns the time from request to finish."""
        start = self.env.now
        with self.cores.request(priority=priority) as request:
            yield request
            duration = host_seconds / self.speed
            self.busy_s += duration
            yield self.env.timeout(duration)
        return self.env.now - start
