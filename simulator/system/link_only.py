"""Link-only runs: synthetic keyframes through the real links and protocol, no SLAM."""

import gc
import time
from collections.abc import Callable, Generator, Iterator
from contextlib import contextmanager
from pathlib import Path

import simpy

from simulator.rng import component_rng
from simulator.system.config import SystemSpec
from simulator.system.fabric import EdgeMemory, NetworkFabric
from simulator.system.outcome import SimOutcome
from simulator.system.synthetic_source import BYTES_PER_MB, SyntheticSource


@contextmanager
def cyclic_gc_paused() -> Iterator[None]:
    """Pause Python's cyclic garbage collector while the event loop runs: a fleet run allocates
    millions of short-lived, acyclic objects (events, tuples, records), and the collector's passes
    over the growing set of live records cost ~20 % of the run. Reference counting still frees them.

    On the way out, the survivors (millions of records) would all sit in the youngest generation,
    and the first collection after re-enabling would walk every one of them; freeze + unfreeze
    moves them to the oldest generation without a walk."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        gc.freeze()
        gc.unfreeze()
        if was_enabled:
            gc.enable()


Progress = Callable[[float, float], None]
PROGRESS_STEPS = 200


def _report_progress(env: simpy.Environment, progress: Progress, horizon_s: float) -> Generator[simpy.Event]:
    step = horizon_s / PROGRESS_STEPS
    while True:
        yield env.timeout(step)
        progress(env.now, horizon_s)


def run_link_only(
    spec: SystemSpec, base_dir: Path | None = None, work_dir: Path | None = None, progress: Progress | None = None
) -> SimOutcome:
    """Synthetic keyframes (`spec.synthetic`) from `spec.agents` agents through the real links and
    protocol to an instant cloud. `base_dir`: where relative trace paths start. `work_dir` is not used
    (a link-only run leaves no files of its own); it is there so both runners take the same arguments.
    `progress(now_s, horizon_s)` is called PROGRESS_STEPS times over the horizon (it only reads the
    clock: its timeouts reorder no other event, so results are the same with or without it)."""
    del work_dir
    started = time.perf_counter()
    with cyclic_gc_paused():  # from the start: building 10,000 agents' links would trigger full collections
        env = simpy.Environment()
        duration_s = spec.duration_s
        horizon = duration_s + spec.drain_s
        memory = spec.memory
        window_bytes = int(memory.window_keyframes * memory.window_keyframe_kb * 1000)
        memories = {a: EdgeMemory(int(memory.base_mb * BYTES_PER_MB), window_bytes) for a in range(spec.agents)}
        fabric = NetworkFabric(
            env,
            spec.agents,
            spec.link,
            spec.protocol,
            spec.seed,
            horizon,
            memories,
            ack_delay_s=spec.cloud.ack_delay_ms / 1000.0,
            base_dir=base_dir,
            run_reaches_s=duration_s,  # the run ends once drained, never before the sources stop
        )
        for agent, uploader in fabric.uploaders.items():
            rng = component_rng(spec.seed, "source", agent)
            SyntheticSource(env, spec.synthetic, uploader, rng, duration_s)
        env.process(fabric.sample_links(spec.output.timeseries_interval_s))
        done = env.process(fabric.drained(duration_s, horizon))
        if progress is not None:
            env.process(_report_progress(env, progress, horizon))
        env.run(until=done)
        agents = fabric.agent_outcomes()
    uplinks, downlinks = fabric.link_outcomes(env.now)
    return SimOutcome(
        agents=agents,
        uplinks=uplinks,
        downlinks=downlinks,
        link_trace=fabric.link_trace,
        end_s=env.now,
        sources_stop_s=duration_s,
        wall_time_s=time.perf_counter() - started,
    )
