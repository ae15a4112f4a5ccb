"""A device's cores, shared by its threads as an operating system shares them (processor sharing).

With C cores and k jobs running, each job advances at min(1, C / k) of a core (`Scheduling.FAIR`,
Linux's default for threads of equal niceness). With `Scheduling.PRIORITY` the cores go to the
jobs of the most urgent priority first (lower number = more urgent), as SimPy's `PriorityResource`
serves its queue, but preemptive and shared: the n jobs of the most urgent class share
min(n, C) cores, the next class shares what is left, and so on (a real-time scheduling class).

Tracking, packet encoding and backend work are separate threads: on a single-device setup the
backend's jobs take cores from tracking, so tracking time per frame rises (the paper's Table 1),
and on a fast cloud with many cores decoding several agents' keyframes at once costs no one anything.
Each job's work is given in seconds of the calibration host and divided by the device's speed.
"""

import itertools
from collections.abc import Generator
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import simpy

_EPS = 1e-12

TRACKING_PRIORITY = 0  # the edge's tracking thread
INGEST_PRIORITY = 0  # the cloud's decode / insert / ACK workers
BACKEND_PRIORITY = 1  # loop closure, graph, maps; the edge's encoder


class Scheduling(StrEnum):
    FAIR = "fair"  # every job the same share: priorities are ignored
    PRIORITY = "priority"  # strict priority classes, processor sharing within a class


@dataclass
class _Job:
    remaining_s: float  # device seconds still to do
    priority: int
    done: simpy.Event
    rate: float = 0.0  # share of a core it gets now


class Processor:
    def __init__(
        self, env: simpy.Environment, cores: int, speed: float, name: str, scheduling: Scheduling = Scheduling.FAIR
    ) -> None:
        if cores < 1 or speed <= 0:
            raise ValueError(f"{name}: cores must be >= 1 and speed > 0, got {cores} and {speed}")
        self.env = env
        self.cores = cores
        self.speed = speed
        self.name = name
        self.scheduling = scheduling
        self.busy_s = 0.0  # core-seconds spent
        self._jobs: dict[int, _Job] = {}
        self._ids = itertools.count()
        self._last = env.now
        self._token = 0

    def _share(self) -> None:
        """Each job's share of a core under the scheduling policy."""
        if self.scheduling is Scheduling.FAIR:
            rate = min(1.0, self.cores / len(self._jobs)) if self._jobs else 0.0
            for job in self._jobs.values():
                job.rate = rate
            return
        free = float(self.cores)
        for _, group in itertools.groupby(sorted(self._jobs.values(), key=lambda j: j.priority), lambda j: j.priority):
            members = list(group)
            rate = min(1.0, free / len(members)) if free > 0 else 0.0
            for job in members:
                job.rate = rate
            free -= rate * len(members)

    def _advance(self) -> None:
        now = self.env.now
        dt = now - self._last
        if dt > 0 and self._jobs:
            for job in self._jobs.values():
                job.remaining_s -= dt * job.rate
                self.busy_s += dt * job.rate
        self._last = now

    def _reschedule(self) -> None:
        self._token += 1
        self._share()
        running = [job.remaining_s / job.rate for job in self._jobs.values() if job.rate > 0]
        if not running:
            return
        timer = self.env.timeout(max(min(running), 0.0), value=self._token)
        timer.callbacks.append(self._tick)

    def _tick(self, event: simpy.Event) -> None:
        if event.value != self._token:
            return  # superseded by a newer schedule
        self._advance()
        for job_id in [j for j, job in self._jobs.items() if job.remaining_s <= _EPS]:
            self._jobs.pop(job_id).done.succeed()
        self._reschedule()

    def run(self, host_seconds: float, priority: int = 0) -> Generator[simpy.Event, Any, float]:
        """Do `host_seconds` of calibration-host work at `priority` (used under `Scheduling.PRIORITY`);
        returns the elapsed time (sharing and waiting for a core included)."""
        start = self.env.now
        if host_seconds <= 0:
            return 0.0
        self._advance()
        done = self.env.event()
        self._jobs[next(self._ids)] = _Job(host_seconds / self.speed, priority, done)
        self._reschedule()
        yield done
        return self.env.now - start
