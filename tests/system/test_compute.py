"""Processor sharing: C cores, k jobs, each advances at min(1, C / k)."""

import pytest
import simpy

from simulator.system.compute import Processor


def _trace(cores, jobs, speed=1.0):
    env = simpy.Environment()
    cpu = Processor(env, cores, speed, "cpu")
    log = []

    def job(name, start, work):
        yield env.timeout(start)
        elapsed = yield from cpu.run(work)
        log.append((name, round(env.now, 9), round(elapsed, 9)))

    for name, start, work in jobs:
        env.process(job(name, start, work))
    env.run()
    return log, cpu


def test_one_core_shared_by_two_jobs_halves_their_speed():
    log, cpu = _trace(1, [("track", 0.0, 1.0), ("backend", 0.0, 1.0)])
    assert log == [("track", 2.0, 2.0), ("backend", 2.0, 2.0)]
    assert cpu.busy_s == pytest.approx(2.0)


def test_a_late_job_slows_the_running_one_only_while_both_run():
    log, _ = _trace(1, [("track", 0.0, 1.0), ("backend", 0.5, 0.2)])
    # 0-0.5 alone (0.5 done), then both at half speed: backend needs 0.4 s, track gets 0.2 more
    assert log == [("backend", 0.9, 0.4), ("track", 1.2, 1.2)]


def test_enough_cores_means_no_slowdown_and_speed_scales_work():
    log, _ = _trace(2, [("a", 0.0, 1.0), ("b", 0.0, 1.0)], speed=0.5)
    assert log == [("a", 2.0, 2.0), ("b", 2.0, 2.0)]
