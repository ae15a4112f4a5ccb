"""The cloud server's work scheduling, SimPy-style: a fake backend whose every keyframe costs what the
test says, real packets, the real BackendHost and Processor; whole (event, now) logs asserted."""

from collections import Counter

import numpy as np
import pytest
import simpy

from simulator.camera import CameraIntrinsics
from simulator.net.records import UploadRecord
from simulator.slam.backend import BackendWork, ProcessReport
from simulator.slam.keyframe import Keyframe
from simulator.slam.packet import encode_keyframe
from simulator.slam.stage_log import Stage, StageLog, StageRun
from simulator.system.cloud_server import BackendHost
from simulator.system.compute import Processor, Scheduling
from simulator.system.config import AckOrder, CloudConfig, TimingConfig
from simulator.system.cost_model import DECODE, CostModel, StageCost


def _packet(agent: int, seq: int) -> bytes:
    intr = CameraIntrinsics(40.0, 40.0, 16.0, 12.0, 32, 24)
    rgb = np.zeros((24, 32, 3), np.uint8)
    kf = Keyframe(agent, seq, float(seq), intr, np.eye(4), rgb, np.ones((24, 32), np.float32),
                  np.zeros((0, 2), np.float32), np.zeros((0, 32), np.uint8))
    return encode_keyframe(kf)


class FakeBackend:
    """Inserts instantly; processing keyframe seq reports `batch_s[seq]` of batch optimisation."""

    def __init__(self, batch_s: dict[int, float]) -> None:
        self.batch_s = batch_s
        self.seen: set[tuple[int, int]] = set()

    def insert(self, kf: Keyframe, stages: StageLog | None = None) -> bool:
        if (kf.agent_id, kf.seq) in self.seen:
            return False
        self.seen.add((kf.agent_id, kf.seq))
        if stages is not None:
            with stages.stage(Stage.INSERT):
                pass
        return True

    def process(self, kf: Keyframe) -> ProcessReport:
        seconds = self.batch_s.get(kf.seq, 0.0)
        work = BackendWork(batch_optimization=seconds > 0)
        stages = {str(Stage.BATCH_OPTIMIZATION): StageRun({"seconds": int(seconds * 1000)})} if seconds else {}
        return ProcessReport(kf.agent_id, kf.seq, True, work, outcomes=Counter(), stages=stages)


# decode 0.1 s a packet, insert free, batch optimisation 1 ms per count (the fake reports ms)
COST = CostModel({
    DECODE: StageCost({"calls": 0.1}),
    str(Stage.INSERT): StageCost({}),
    str(Stage.BATCH_OPTIMIZATION): StageCost({"seconds": 1e-3}),
})


def _serve(arrivals: list[tuple[float, int, int]], batch_s: dict[int, float], cloud: CloudConfig):
    """arrivals: (time, agent, seq). Returns the log of ('ack', agent, seq, now) and the host."""
    env = simpy.Environment()
    cpu = Processor(env, cloud.cores, 1.0, "cloud", cloud.scheduling)
    backend = FakeBackend(batch_s)
    host = BackendHost(env, backend, cpu, COST, TimingConfig(), np.random.default_rng(0), cloud)  # type: ignore[arg-type]
    log = []

    class Inbox:  # the net layer's side: ACKs what the host reports inserted
        def ingested(self, record: UploadRecord, ok: bool) -> None:
            log.append(("ack" if ok else "malformed", record.agent, record.seq, round(env.now, 9)))

    def arrive(t: float, agent: int, seq: int):
        yield env.timeout(t)
        data = _packet(agent, seq)
        record = UploadRecord(agent, seq, len(data), t, data)
        host.ingest(record, data, False, Inbox())  # type: ignore[arg-type]

    for t, agent, seq in arrivals:
        env.process(arrive(t, agent, seq))
    env.run(until=100)
    return log, host


def test_an_ack_is_not_delayed_by_a_batch_optimisation_running_on_the_cloud():
    # keyframe 0 triggers a 5 s batch optimisation; keyframe 1 arrives at t = 1 and is ACKed after its decode
    log, host = _serve([(0.0, 0, 0), (1.0, 0, 1)], {0: 5.0}, CloudConfig(cores=2))
    assert log == [("ack", 0, 0, 0.1), ("ack", 0, 1, 1.1)]
    assert host.stats.ack_latency_s == pytest.approx([0.1, 0.1])
    assert host.stats.done_s == pytest.approx([5.1, 5.1])  # keyframe 1's backend work waited for the batch


def test_priority_keeps_the_ack_path_ahead_of_the_backend_on_one_core():
    one_core = {"cores": 1}
    fair, _ = _serve([(0.0, 0, 0), (1.0, 0, 1)], {0: 5.0}, CloudConfig(**one_core, scheduling=Scheduling.FAIR))
    urgent, _ = _serve([(0.0, 0, 0), (1.0, 0, 1)], {0: 5.0}, CloudConfig(**one_core))
    assert fair == [("ack", 0, 0, 0.1), ("ack", 0, 1, 1.2)]  # the decode shared the core with the batch
    assert urgent == [("ack", 0, 0, 0.1), ("ack", 0, 1, 1.1)]


def test_the_single_thread_order_acks_after_the_backend_work_of_everything_before():
    log, host = _serve([(0.0, 0, 0), (1.0, 0, 1)], {0: 5.0}, CloudConfig(ack_order=AckOrder.AFTER_BACKEND))
    # keyframe 0: decode 0.1 + batch 5 = ACK at 5.1; keyframe 1 waits for the thread, decodes, ACKs at 5.2
    assert log == [("ack", 0, 0, 5.1), ("ack", 0, 1, 5.2)]
    backlog = [(round(t, 9), n) for t, n in zip(host.stats.backlog_t_s, host.stats.backlog_n, strict=True)]
    assert backlog == [(0.0, 1), (0.0, 1), (1.0, 2), (5.1, 1), (5.1, 1), (5.2, 0)]


def _periodic(agents: int, rate_hz: float, duration_s: float) -> list[tuple[float, int, int]]:
    rng = np.random.default_rng(1)
    out = []
    for agent in range(agents):
        phase = rng.uniform(0, 1 / rate_hz)
        out += [(phase + k / rate_hz, agent, k) for k in range(int(duration_s * rate_hz))]
    return out


def test_ack_latency_grows_with_agents_on_two_cloud_cores():
    cloud = CloudConfig(cores=2)
    _, two = _serve(_periodic(2, 1.9, 30), {}, cloud)
    _, twelve = _serve(_periodic(12, 1.9, 30), {}, cloud)
    p99 = {n: float(np.percentile(h.stats.ack_latency_s, 99)) for n, h in ((2, two), (12, twelve))}
    assert p99[2] == pytest.approx(0.1)  # two agents' copies never meet at the decoders
    assert p99[12] > p99[2]  # twelve agents' do: they queue for the two ingest threads
