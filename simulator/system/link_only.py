"""Link-only runs: synthetic keyframes through the real links and protocol, no SLAM."""

import gc
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import simpy

from simulator.net.config import NetworkConfig, ProtocolConfig
from simulator.rng import component_rng
from simulator.system.config import CloudConfig, MemoryConfig, OutputConfig, SyntheticSourceConfig
from simulator.system.fabric import EdgeMemory, NetworkFabric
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


@dataclass
class SimOutcome:
    """What a run produced, before it becomes metrics and files."""

    fabric: NetworkFabric
    end_s: float
    sources_stop_s: float
    wall_time_s: float
    n_agents: int
    status: str = "completed"
    failure_cause: str | None = None
    agent_metrics: dict[int, dict[str, object]] | None = None  # extra per-agent metrics (system mode)
    extra_metrics: dict[str, object] | None = None


def run_link_only(
    *,
    seed: int,
    n_agents: int,
    duration_s: float,
    drain_s: float,
    source: SyntheticSourceConfig,
    network: NetworkConfig,
    protocol: ProtocolConfig,
    memory: MemoryConfig,
    cloud: CloudConfig,
    output: OutputConfig,
    base_dir: Path | None = None,
) -> SimOutcome:
    started = time.perf_counter()
    env = simpy.Environment()
    horizon = duration_s + drain_s
    window_bytes = int(memory.window_keyframes * memory.window_keyframe_kb * 1000)
    memories = {a: EdgeMemory(int(memory.base_mb * BYTES_PER_MB), window_bytes) for a in range(n_agents)}
    fabric = NetworkFabric(
        env,
        n_agents,
        network,
        protocol,
        seed,
        horizon,
        memories,
        ack_delay_s=cloud.ack_delay_ms / 1000.0,
        base_dir=base_dir,
        run_reaches_s=duration_s,  # the run ends once drained, never before the sources stop
    )
    for agent, uploader in fabric.uploaders.items():
        rng = component_rng(seed, "source", agent)
        SyntheticSource(env, source, uploader, rng, duration_s)
    env.process(fabric.sample_links(output.timeseries_interval_s))
    done = env.process(fabric.drained(duration_s, horizon))
    with cyclic_gc_paused():
        env.run(until=done)
    return SimOutcome(
        fabric=fabric,
        end_s=env.now,
        sources_stop_s=duration_s,
        wall_time_s=time.perf_counter() - started,
        n_agents=n_agents,
    )
