"""A device's cores, shared by its threads as an operating system shares them (processor sharing).

With C cores and k jobs running, each job advances at min(1, C / k) of a core. Tracking, packet
encoding and backend work are separate threads: on a single-device setup the backend's jobs take
cores from tracking, so tracking time per frame rises (the paper's Table 1), and on a fast cloud
with many cores decoding several agents' keyframes at once costs no one anything.
Each job's work is given in seconds of the calibration host and divided by the device's speed.
"""

import itertools
from collections.abc import Generator
from typing import Any

import simpy

_EPS = 1e-12


class Processor:
    def __init__(self, env: simpy.Environment, cores: int, speed: float, name: str) -> None:
        self.env = env
        self.cores = cores
        self.speed = speed
        self.name = name
        self.busy_s = 0.0  # core-seconds spent
        self._jobs: dict[int, list[Any]] = {}  # id -> [remaining device seconds, done event]
        self._ids = itertools.count()
        self._last = env.now
        self._token = 0

    def _rate(self) -> float:
        n = len(self._jobs)
        return 1.0 if n <= self.cores else self.cores / n

    def _advance(self) -> None:
        now = self.env.now
        dt = now - self._last
        if dt > 0 and self._jobs:
            rate = self._rate()
            for job in self._jobs.values():
                job[0] -= dt * rate
            self.busy_s += dt * min(len(self._jobs), self.cores)
        self._last = now

    def _reschedule(self) -> None:
        self._token += 1
        if not self._jobs:
            return
        soonest = min(job[0] for job in self._jobs.values())
        timer = self.env.timeout(max(soonest, 0.0) / self._rate(), value=self._token)
        timer.callbacks.append(self._tick)

    def _tick(self, event: simpy.Event) -> None:
        if event.value != self._token:
            return  # superseded by a newer schedule
        self._advance()
        for job_id in [j for j, job in self._jobs.items() if job[0] <= _EPS]:
            self._jobs.pop(job_id)[1].succeed()
        self._reschedule()

    def run(self, host_seconds: float, priority: int = 0) -> Generator[simpy.Event, Any, float]:
        """Do `host_seconds` of calibration-host work; returns the elapsed time (sharing included)."""
        del priority  # kept for callers' readability; the OS shares cores fairly
        start = self.env.now
        if host_seconds <= 0:
            return 0.0
        self._advance()
        done = self.env.event()
        self._jobs[next(self._ids)] = [host_seconds / self.speed, done]
        self._reschedule()
        yield done
        return self.env.now - start


TRACKING_PRIORITY = 0  # labels for readability at call sites
BACKEND_PRIORITY = 1
