"""Timing the real code on a calibration workload: every stage call, its work counts and CPU seconds.

A workload is a scenario (rendered robots or TUM sequences). Its frames go through the frontend
(`tracking`), a sample of its keyframes through every codec (`encode`, `decode`), and all its
keyframes, every agent's, through one backend in the order their images were taken, as the cloud
would get them (`insert` and the backend's stages: loop query and verification, iSAM2 steps, batch
optimisations after loops, grid updates, map rebuilds). GNC batch optimisations, which the default
backend does not run, are timed on snapshots of the final graph.

Clock: the calling thread's CPU time (`time.thread_time`), with OpenCV held to one thread so that
no work escapes to a helper thread; the process's CPU time is summed alongside as a check (its
ratio to the thread's is stored: 1.0 means nothing ran elsewhere). Other processes on a loaded
machine do not enter a thread's CPU time; what remains (a busy hyperthread sibling, cache
pressure) is cut down by repeating every pass and keeping each call's minimum.
"""

import heapq
import logging
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from simulator.slam.backend import CloudBackend, LoopOutcome, configured_pose_graph
from simulator.slam.backend_config import BackendConfig, RobustKernel
from simulator.slam.frontend_config import Codec, FrontendConfig
from simulator.slam.keyframe import Keyframe
from simulator.slam.packet import decode_keyframe, encode_keyframe, raw_size
from simulator.slam.pose_graph import FactorKind, FactorSpec, diagonal_information, pose_key
from simulator.slam.stage_log import Stage, StageLog
from simulator.slam.vocabulary import Vocabulary
from simulator.system.cost_model import DECODE, ENCODE, TRACKING, codec_work, tracking_work
from simulator.system.replay_cache import FrontendReplay
from simulator.system.sequence_vo import frontend_for_sequence, track_frame
from simulator.world.sequences import Sequence

log = logging.getLogger(__name__)

CODEC_LEVELS = {"none": 0, "zlib": 6, "zstd": 3, "lz4": 0}  # each codec at its library's default level
GNC_SNAPSHOT_NODES = (100, 200, 400, 800)  # plus the whole graph


@dataclass(frozen=True)
class StageSample:
    """One timed call: which stage, the counts it reported, the CPU seconds it took."""

    stage: str
    work: dict[str, float]
    seconds: float
    keyframe: int = -1  # position in the backend's input (backend stages), else -1


@dataclass
class CpuCheck:
    """Thread CPU seconds timed, and the process's CPU seconds over the same calls."""

    thread_s: float = 0.0
    process_s: float = 0.0

    @property
    def ratio(self) -> float:
        return self.process_s / self.thread_s if self.thread_s > 0 else 1.0


@dataclass
class BackendStats:
    keyframes: int = 0
    agents: int = 0
    loop_candidates_verified: int = 0
    loops: dict[str, int] = field(default_factory=dict)
    batch_optimizations: int = 0
    final_nodes: int = 0


def minimum_over_repeats(runs: list[list[StageSample]]) -> list[StageSample]:
    """Each call's minimum over repeated passes (the passes must have made the same calls)."""
    first = runs[0]
    for other in runs[1:]:
        same = len(other) == len(first) and all(
            a.stage == b.stage and a.work == b.work for a, b in zip(first, other, strict=True)
        )
        if not same:
            log.warning("calibration passes differ in their work; using the first pass only")
            return first
    return [
        StageSample(s.stage, s.work, min(run[i].seconds for run in runs), s.keyframe) for i, s in enumerate(first)
    ]


def time_tracking(
    sequence: Sequence, config: FrontendConfig, agent_id: int, max_frames: int, check: CpuCheck
) -> list[StageSample]:
    """The frontend on the first `max_frames` frames (RGB-D or stereo), one sample per frame."""
    frontend = frontend_for_sequence(sequence, config, agent_id)
    samples = []
    for i in range(min(len(sequence), max_frames)):
        frame = sequence[i]
        p0, t0 = time.process_time(), time.thread_time()
        result = track_frame(frontend, frame)
        seconds = time.thread_time() - t0
        check.process_s += time.process_time() - p0
        check.thread_s += seconds
        samples.append(StageSample(TRACKING, tracking_work(result.work.as_dict()), seconds))
    return samples


def time_codecs(replay: FrontendReplay, config: FrontendConfig, every: int, check: CpuCheck) -> list[StageSample]:
    """Every `every`-th keyframe encoded and decoded with each codec."""
    samples = []
    for seq in range(0, replay.n_keyframes, every):
        kf = decode_keyframe(replay.packet(seq))
        raw = raw_size(kf, config.depth_encoding)
        for codec in Codec:
            name = str(codec.value)
            p0, t0 = time.process_time(), time.thread_time()
            data = encode_keyframe(kf, codec, CODEC_LEVELS.get(name, 0), config.depth_encoding)
            encode_s = time.thread_time() - t0
            t1 = time.thread_time()
            decode_keyframe(data)
            decode_s = time.thread_time() - t1
            check.process_s += time.process_time() - p0
            check.thread_s += encode_s + decode_s
            samples.append(StageSample(ENCODE, codec_work(name, raw, len(data)), encode_s))
            samples.append(StageSample(DECODE, codec_work(name, raw, len(data)), decode_s))
    return samples


def keyframe_stream(replays: list[FrontendReplay]) -> Iterator[Keyframe]:
    """Every agent's keyframes in the order their images were taken (time since each sequence began),
    decoded one at a time (all at once would hold gigabytes of images)."""
    heap: list[tuple[float, int, int]] = []
    for replay in replays:
        made = np.flatnonzero(replay.keyframe_index >= 0)
        t0 = float(replay.timestamps_s[0])
        for frame in made:
            t = float(replay.timestamps_s[frame]) - t0
            heapq.heappush(heap, (t, replay.agent_id, int(replay.keyframe_index[frame])))
    by_agent = {r.agent_id: r for r in replays}
    while heap:
        _, agent, seq = heapq.heappop(heap)
        yield decode_keyframe(by_agent[agent].packet(seq))


def time_backend(
    replays: list[FrontendReplay], config: BackendConfig, vocabulary: Vocabulary, check: CpuCheck
) -> tuple[list[StageSample], CloudBackend, BackendStats]:
    """All keyframes through one backend: insert, then process, each stage timed."""
    backend = CloudBackend(config, vocabulary)
    samples: list[StageSample] = []
    stats = BackendStats(agents=len(replays))
    for index, kf in enumerate(keyframe_stream(replays)):
        p0 = time.process_time()
        insert_log = StageLog()
        backend.insert(kf, insert_log)
        report = backend.process(kf)
        check.process_s += time.process_time() - p0
        for stage, run in {**insert_log.runs, **report.stages}.items():
            samples.append(StageSample(stage, {k: float(v) for k, v in run.work.items()}, run.cpu_s, index))
            check.thread_s += run.cpu_s
        stats.keyframes += 1
        stats.loop_candidates_verified += report.work.candidates_verified
        stats.batch_optimizations += int(report.work.batch_optimization)
        for outcome, n in report.outcomes.items():
            stats.loops[str(outcome)] = stats.loops.get(str(outcome), 0) + n
    stats.final_nodes = backend.graph.n_nodes
    for outcome in LoopOutcome:
        stats.loops.setdefault(str(outcome), 0)
    return samples, backend, stats


def time_gnc_snapshots(backend: CloudBackend, check: CpuCheck) -> list[StageSample]:
    """GNC batch optimisations of the final graph's first N keyframes (in the order they entered), for
    N in GNC_SNAPSHOT_NODES and the whole graph, with the factors among them. The first keyframe of each
    agent's tracking segment gets a weak prior (an anchored agent's own prior was dropped, and the loop
    that holds it may lie outside the snapshot), so every snapshot is well posed."""
    cfg = backend.config
    estimate = backend.graph.estimate()
    records = [r for r in backend.keyframes.records if r.in_graph]
    order = [pose_key(r.agent_id, r.seq) for r in records]
    # the first keyframe of each (agent, segment), in entry order: a weak prior holds each such piece
    seen: set[tuple[int, int]] = set()
    first_of_segment = []
    for r in records:
        if (r.agent_id, r.segment) not in seen:
            seen.add((r.agent_id, r.segment))
            first_of_segment.append(pose_key(r.agent_id, r.seq))
    sizes = sorted({n for n in GNC_SNAPSHOT_NODES if n < len(order)} | {len(order)})
    samples = []
    for n in sizes:
        keys = order[:n]
        graph = configured_pose_graph(cfg, RobustKernel.GNC)
        chosen = set(keys)
        for key in keys:
            graph.add_node(key, estimate.atPose3(key))
        for spec in backend.graph.specs:
            if spec is not None and set(spec.keys) <= chosen:
                graph.add_factor(spec)
        weak = diagonal_information(cfg.segment_prior_sigma_rot_rad, cfg.segment_prior_sigma_trans_m)
        for key in (k for k in first_of_segment if k in chosen):
            graph.add_factor(FactorSpec(FactorKind.PRIOR, (key,), estimate.atPose3(key).matrix(), weak))
        p0, t0 = time.process_time(), time.thread_time()
        batch = graph.optimize_batch()
        seconds = time.thread_time() - t0
        check.process_s += time.process_time() - p0
        check.thread_s += seconds
        it = float(max(batch.iterations, 0))
        work = {"calls": 1.0, "nodes": float(batch.nodes), "factors": float(batch.factors)}
        work.update({"iterations": it, "node_iterations": batch.nodes * it, "factor_iterations": batch.factors * it})
        samples.append(StageSample(str(Stage.BATCH_GNC), work, seconds))
    return samples
