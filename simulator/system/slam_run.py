"""The full system: edge agents and the backend as SimPy processes over the links, on rendered or
real frames; or everything on the edge device (local single-device mode)."""

import contextlib
import logging
import time
from collections.abc import Generator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import simpy

from simulator.errors import ConfigError
from simulator.net.config import LinkConfig, NetworkConfig
from simulator.rng import component_rng, derived_seed
from simulator.slam.backend import CloudBackend, ProcessReport
from simulator.slam.backend_config import BackendConfig
from simulator.slam.frontend_config import FrontendConfig
from simulator.slam.vocabulary import Vocabulary
from simulator.system.cloud_server import BackendHost
from simulator.system.compute import BACKEND_PRIORITY, Processor
from simulator.system.config import CloudConfig, Mode, SourceKind, SystemSpec
from simulator.system.cost_model import load_cost_model
from simulator.system.edge_agent import EdgeAgent
from simulator.system.fabric import EdgeMemory, NetworkFabric
from simulator.system.frame_source import FrameSource
from simulator.system.outcome import ComputeSeries, RunStatus, SimOutcome
from simulator.system.replay_cache import FrontendReplay, frontend_replays, single_threaded_opencv
from simulator.system.run_vocabulary import run_vocabulary
from simulator.system.slam_outputs import write_outputs
from simulator.system.spawn_frames import robot_geometry
from simulator.system.synthetic_source import BYTES_PER_MB

log = logging.getLogger(__name__)

MONITOR_INTERVAL_S = 0.5  # how often the end-of-run monitor looks at queues and the backend


def recorded_sequences(scenario: SystemSpec, base_dir: Path | None) -> list[Path]:
    """One sequence per robot of the world (rendered on first use) or per TUM sequence."""
    if scenario.tum is not None and scenario.source is SourceKind.TUM:
        return [Path(p) for p in scenario.tum.sequences]
    if scenario.euroc is not None and scenario.source is SourceKind.EUROC:
        return [Path(p) for p in scenario.euroc.sequences]
    if scenario.world is None:
        raise ConfigError(f"{scenario.name}: source {scenario.source} needs a world, tum or euroc section")
    from simulator.world.recording import record_world

    recorded = record_world(scenario.world, scenario.duration_s, scenario.seed, scene_dir=base_dir)
    return [r.path for r in sorted(recorded, key=lambda r: r.agent_id)]


def agent_sequences(scenario: SystemSpec, recorded: list[Path]) -> list[Path]:
    """Each agent's sequence: its robot's, or with `robot_replay` robot (agent mod R)'s."""
    return [recorded[agent % len(recorded)] for agent in range(scenario.agents)]


def sequence_dirs(scenario: SystemSpec, base_dir: Path | None) -> list[Path]:
    return agent_sequences(scenario, recorded_sequences(scenario, base_dir))


def start_delay_s(scenario: SystemSpec, agent: int, robots: int) -> float:
    """When an agent's camera starts: agents beyond the robots replay them `stagger_s` apart."""
    if scenario.robot_replay is None or scenario.source != "world":
        return 0.0
    return scenario.robot_replay.stagger_s * (agent // robots)


class SlamRun:
    def __init__(self, scenario: SystemSpec, replays: list[FrontendReplay], vocabulary: Vocabulary) -> None:
        self.scenario = scenario
        self.replays = replays
        self.env = env = simpy.Environment()
        s = scenario
        cost = load_cost_model(s.timing.model)
        n = len(replays)
        self.local = s.mode is Mode.LOCAL
        self.budget_bytes = int(s.memory.budget_mb * BYTES_PER_MB) if s.memory.budget_mb else None
        self.memories = {a: EdgeMemory(int(s.memory.base_mb * BYTES_PER_MB), 0) for a in range(n)}
        self.edge_cpus = {
            a: Processor(env, s.edge.cores, s.edge.speed, f"edge/{a}", s.edge.scheduling) for a in range(n)
        }
        self.sources = [FrameSource(replay, seeded_frontend_config(s)) for replay in replays]
        self.crash = env.event()
        self.failure_cause: str | None = None
        self.crashed_agent: int | None = None
        if self.local:
            self.hosts = {
                a: BackendHost(
                    env,
                    CloudBackend(seeded_backend_config(s), vocabulary, robot_geometry(s)),
                    self.edge_cpus[a],
                    cost,
                    s.timing,
                    component_rng(s.seed, "corrupt", a),
                    CloudConfig(ingest_workers=1),  # the device's own pipeline: one insert thread
                    charge_decode=False,
                    on_processed=self._local_memory,
                    ingest_priority=BACKEND_PRIORITY,
                )
                for a in range(n)
            }
            # one device: no link between tracking and backend, in either direction
            network = NetworkConfig(uplink=LinkConfig(), downlink=LinkConfig())
        else:
            cloud_cpu = Processor(env, s.cloud.cores, s.cloud.speed, "cloud", s.cloud.scheduling)
            shared = BackendHost(
                env,
                CloudBackend(seeded_backend_config(s), vocabulary, robot_geometry(s)),
                cloud_cpu,
                cost,
                s.timing,
                component_rng(s.seed, "corrupt"),
                s.cloud,
            )
            self.hosts = {a: shared for a in range(n)}
            network = s.link
        horizon = s.duration_s + s.drain_s
        self.fabric = NetworkFabric(env, n, network, s.protocol, s.seed, horizon, self.memories, ingest=self.hosts)
        self.agents = [
            EdgeAgent(
                env,
                source,
                cost,
                s.timing,
                self.edge_cpus[source.agent_id],
                self.fabric.uploaders[source.agent_id],
                self.memories[source.agent_id],
                self._memory_changed,
                s.duration_s,
                s.edge,
                encode=not self.local,
                start_s=start_delay_s(s, source.agent_id, len(s.world.robots) if s.world else n),
            )
            for source in self.sources
        ]
        env.process(self.fabric.sample_links(s.output.timeseries_interval_s))

    def _memory_changed(self, agent: int) -> None:
        self.fabric.update_memory(agent)
        self._check_budget(agent)

    def _local_memory(self, report: ProcessReport) -> None:
        agent = report.agent_id
        self.memories[agent].extra_bytes = self.hosts[agent].backend.memory_bytes()
        self._memory_changed(agent)

    def _check_budget(self, agent: int) -> None:
        if self.budget_bytes is None or self.crash.triggered:
            return
        uploader = self.fabric.uploaders[agent]
        uploader.sync()
        if uploader.m_edge_bytes > self.budget_bytes:
            self.failure_cause = "out of memory"
            self.crashed_agent = agent
            self.crash.succeed()

    def _finished(self) -> Generator[simpy.Event, Any, None]:
        env = self.env
        deadline = self.scenario.duration_s + self.scenario.drain_s
        yield simpy.AllOf(env, [a.process for a in self.agents])
        hosts = set(self.hosts.values())
        while env.now < deadline and not (self.fabric.all_queues_empty() and all(h.idle for h in hosts)):
            yield env.timeout(MONITOR_INTERVAL_S)

    def run(self) -> float:
        env = self.env
        finished = env.process(self._finished())
        # measured timing: OpenCV on this thread only, so the CPU time charged holds all the work
        with single_threaded_opencv() if self.scenario.timing.measured else contextlib.nullcontext():
            env.run(until=simpy.AnyOf(env, [finished, self.crash]))
        for source in self.sources:
            source.finish()  # frames tracked live become a replay entry of their own
        return env.now


def opencv_seed(run_seed: int, *names: str) -> int:
    """A component's seed for cv2.setRNGSeed (a C int): < 2^30, so the frontend's seed + frame index fits."""
    return derived_seed(run_seed, *names) >> 2


def seeded_frontend_config(spec: SystemSpec) -> FrontendConfig:
    """The frontend settings with OpenCV's RANSAC seed derived from the run seed (unless the scenario
    sets `frontend.rng_seed`): the same run seed gives the same frontend, another seed another draw."""
    if "rng_seed" in spec.frontend.model_fields_set:
        return spec.frontend
    return spec.frontend.model_copy(update={"rng_seed": opencv_seed(spec.seed, "frontend", "ransac")})


def seeded_backend_config(spec: SystemSpec) -> BackendConfig:
    """The backend settings with the loop closure's RANSAC seed derived from the run seed (unless the
    scenario sets `backend.seed`)."""
    if "seed" in spec.backend.model_fields_set:
        return spec.backend
    return spec.backend.model_copy(update={"seed": opencv_seed(spec.seed, "backend", "ransac")})


def duplicate_rows(backend: CloudBackend, agent: int) -> int:
    """Rows of the backend's keyframe database repeating one of `agent`'s seqs (0 unless the
    insert-once rule broke): the cloud counts duplicates against its own database."""
    seqs = [r.seq for r in backend.keyframes.agent_records(agent)]
    return len(seqs) - len(set(seqs))


@dataclass(frozen=True)
class RunInputs:
    """What a run reads from the caches: each agent's sequence, its frontend replay, the vocabulary."""

    dirs: list[Path]
    replays: list[FrontendReplay]
    vocabulary: Vocabulary


def run_inputs(spec: SystemSpec, base_dir: Path | None = None) -> RunInputs:
    """The run's inputs, filled into the caches on first use (frames rendered, the frontend replayed,
    the vocabulary trained): a sweep fills them once, ahead of its points (`executors.warm_caches`)."""
    recorded = recorded_sequences(spec, base_dir)
    dirs = agent_sequences(spec, recorded)
    replays = frontend_replays(dirs, seeded_frontend_config(spec))
    vocabulary = run_vocabulary(spec, recorded)  # every robot's frames, however many agents replay them
    return RunInputs(dirs, replays, vocabulary)


def run_slam_system(spec: SystemSpec, base_dir: Path | None = None, work_dir: Path | None = None) -> SimOutcome:
    """Edge agents on rendered (`spec.world`) or real (`spec.tum`) frames and the SLAM backend, over the
    links (or on one device, `mode: local`). `base_dir`: where the scenes start; trajectories and maps
    go into `work_dir` if given."""
    started = time.perf_counter()
    inputs = run_inputs(spec, base_dir)
    dirs = inputs.dirs
    run = SlamRun(spec, inputs.replays, inputs.vocabulary)
    end_s = run.run()
    agent_metrics, extra = write_outputs(run, dirs, work_dir, end_s, base_dir)
    if run.failure_cause:
        extra["crashed_agent"] = run.crashed_agent
    agents = run.fabric.agent_outcomes({a: duplicate_rows(run.hosts[a].backend, a) for a in run.fabric.uploaders})
    for agent, metrics in agent_metrics.items():
        agents[agent].slam = metrics
    uplinks, downlinks = run.fabric.link_outcomes(end_s)
    return SimOutcome(
        agents=agents,
        uplinks=uplinks,
        downlinks=downlinks,
        link_trace=run.fabric.link_trace,
        end_s=end_s,
        sources_stop_s=spec.duration_s,
        wall_time_s=time.perf_counter() - started,
        status=RunStatus.CRASHED if run.failure_cause else RunStatus.COMPLETED,
        failure_cause=run.failure_cause,
        slam=extra,
        compute=ComputeSeries(
            frames_skipped=sorted((a.agent, t, f) for a in run.agents for f, t in a.skipped),
            cloud_backlog=[] if run.local else list(zip(run.hosts[0].stats.backlog_t_s, run.hosts[0].stats.backlog_n,
                                                        strict=True)),
        ),
    )
