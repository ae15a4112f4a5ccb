"""Processor sharing: C cores, k jobs, each advances at min(1, C / k)."""

import pytest
import simpy

from simulator.system.compute import Processor, Scheduling


def _trace(cores, jobs, speed=1.0, scheduling=Scheduling.FAIR):
    """jobs: (name, start_s, work_s[, priority])."""
    env = simpy.Environment()
    cpu = Processor(env, cores, speed, "cpu", scheduling)
    log = []

    def job(name, start, work, priority=0):
        yield env.timeout(start)
        elapsed = yield from cpu.run(work, priority)
        log.append((name, round(env.now, 9), round(elapsed, 9)))

    for spec in jobs:
        env.process(job(*spec))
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


def test_fair_scheduling_ignores_priorities():
    log, _ = _trace(1, [("track", 0.0, 1.0, 0), ("backend", 0.0, 1.0, 1)])
    assert log == [("track", 2.0, 2.0), ("backend", 2.0, 2.0)]


def test_priority_scheduling_serves_the_urgent_class_first_and_preempts():
    # backend alone 0-0.5 (0.5 done); tracking arrives and takes the only core for 0.3 s; backend resumes
    log, cpu = _trace(1, [("backend", 0.0, 1.0, 1), ("track", 0.5, 0.3, 0)], scheduling=Scheduling.PRIORITY)
    assert log == [("track", 0.8, 0.3), ("backend", 1.3, 1.3)]
    assert cpu.busy_s == pytest.approx(1.3)


def test_priority_scheduling_gives_the_lower_class_the_cores_left_over():
    # 2 cores: one urgent job keeps one, the two backend jobs share the other until it ends at t=1
    log, _ = _trace(
        2, [("track", 0.0, 1.0, 0), ("b1", 0.0, 1.0, 1), ("b2", 0.0, 1.0, 1)], scheduling=Scheduling.PRIORITY
    )
    # 0-1: b1, b2 at 1/2 (0.5 done each); then 2 cores for 2 jobs: 0.5 more at full speed
    assert log == [("track", 1.0, 1.0), ("b1", 1.5, 1.5), ("b2", 1.5, 1.5)]


def test_a_processor_needs_a_core_and_a_speed():
    with pytest.raises(ValueError, match=r"cores must be >= 1 and speed > 0, got 0 and 1\.0"):
        Processor(simpy.Environment(), 0, 1.0, "edge/0")
