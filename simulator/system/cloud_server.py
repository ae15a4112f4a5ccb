"""The backend host as a server of SimPy processes, on the cloud's cores (or the edge's own in local
single-device mode), shared by all agents' work. Every job runs the real code and is charged the
cost model's time for the work it reports.

Work scheduling (`CloudConfig`):
- `ack_order: after_insert` (default, a real server): arriving copies wait for one of
  `ingest_workers` threads, which decodes, inserts and ACKs them; inserted keyframes then wait for the
  one backend thread (loop detection and verification, iSAM2 step, batch optimisation after a loop,
  grid update or rebuild: the graph and maps are shared state). An ACK never waits for the backend's
  work, and with `scheduling: priority` the ingest threads get cores before the backend thread.
- `ack_order: after_backend` (one thread, as a single callback queue serves them): a copy is decoded,
  inserted and run through the backend, then ACKed, one at a time in arrival order, so an ACK waits
  for the backend work of every keyframe that arrived before it (a known copy is re-ACKed at once).
"""

import logging
import time
from collections import Counter
from collections.abc import Callable, Generator
from dataclasses import dataclass
from typing import Any

import numpy as np
import simpy

from simulator.errors import PacketError
from simulator.net.receiver import AgentInbox
from simulator.net.records import UploadRecord
from simulator.slam.backend import CloudBackend, LoopCorrection, LoopOutcome, ProcessReport
from simulator.slam.keyframe import Keyframe
from simulator.slam.packet import decode_keyframe, packet_info
from simulator.slam.stage_log import Stage, StageLog, StageRun
from simulator.system.cloud_stats import ServerStats
from simulator.system.compute import BACKEND_PRIORITY, INGEST_PRIORITY, Processor
from simulator.system.config import AckOrder, CloudConfig, TimingConfig
from simulator.system.cost_model import DECODE, CostModel, codec_work

log = logging.getLogger(__name__)

def corrupt(payload: bytes, rng: np.random.Generator) -> bytes:
    """The packet as a corrupting link delivers it: one byte flipped."""
    data = bytearray(payload)
    i = int(rng.integers(len(data)))
    data[i] ^= 0xFF
    return bytes(data)


@dataclass(frozen=True)
class Arrival:
    record: UploadRecord
    payload: object
    corrupted: bool
    inbox: AgentInbox  # told when the copy is inserted (then it ACKs) or rejected
    at_s: float


@dataclass(frozen=True)
class Inserted:
    keyframe: Keyframe
    record: UploadRecord
    arrived_s: float
    stages: dict[str, StageRun]  # decode and insert so far (the backend's stages join them)


@dataclass(frozen=True)
class KeyframeStages:
    """Every stage one keyframe went through at the host: work counts and measured CPU time (what the
    cost model is validated against)."""

    agent: int
    seq: int
    stages: dict[str, StageRun]


class BackendHost:
    """A CloudBackend served by ingest threads and one backend thread on a Processor. Its `ingest` is
    the net layer's `CloudIngest` (net.receiver): the inbox hears from it once per copy."""

    def __init__(
        self,
        env: simpy.Environment,
        backend: CloudBackend,
        processor: Processor,
        cost: CostModel,
        timing: TimingConfig,
        rng: np.random.Generator,
        cloud: CloudConfig,
        charge_decode: bool = True,
        on_processed: Callable[[ProcessReport], None] | None = None,
        ingest_priority: int = INGEST_PRIORITY,
    ) -> None:
        """`charge_decode` False and `ingest_priority` BACKEND_PRIORITY: the edge's own backend (local
        mode), which gets keyframes in memory and must not outrank tracking."""
        self.env = env
        self.backend = backend
        self.processor = processor
        self.cost = cost
        self.measured = timing.measured
        self.rng = rng
        self.charge_decode = charge_decode
        self.on_processed = on_processed
        self.arrivals: simpy.Store = simpy.Store(env)  # copies waiting for an ingest thread
        self.queue: simpy.Store = simpy.Store(env)  # inserted keyframes waiting for the backend thread
        self.busy = False  # the backend thread holds a keyframe
        self.ingesting = 0  # copies held by ingest threads
        self.processed: Counter[int] = Counter()
        self.decode_errors = 0
        self.last_done_s: dict[int, float] = {}
        self.loop_outcomes: Counter[LoopOutcome] = Counter()  # the one count of loops: summed reports
        self.loop_corrections: Counter[LoopCorrection] = Counter()  # keyframes whose loops went in by batch / iSAM2
        self.stats = ServerStats()
        self.keyframe_stages: list[KeyframeStages] = []  # in the order the backend finished them
        self.ingest_priority = ingest_priority
        self.single_thread = cloud.ack_order is AckOrder.AFTER_BACKEND
        if self.single_thread:
            env.process(self._single_thread())
        else:
            for _ in range(cloud.ingest_workers):
                env.process(self._ingest_thread())
            env.process(self._backend_thread())

    # --- the net layer's entry point: a copy arrived -------------------------------------------------
    def ingest(self, record: UploadRecord, payload: object, corrupted: bool, inbox: AgentInbox) -> None:
        """net.receiver.CloudIngest: a copy arrived; `inbox.ingested` is called once it is decoded."""
        self.arrivals.put(Arrival(record, payload, corrupted, inbox, self.env.now))
        if self.single_thread:
            self._backlog_changed()

    # --- decode and insert ---------------------------------------------------------------------------
    def _decode_insert(self, arrival: Arrival) -> Generator[simpy.Event, Any, tuple[bool, Inserted | None]]:
        """Decode and insert one copy (the real code), charged on the cores: (decoded, what was inserted)."""
        data = arrival.payload if isinstance(arrival.payload, bytes) else b""
        if arrival.corrupted:
            data = corrupt(data, self.rng)
        started = time.thread_time()
        kf: Keyframe | None
        try:
            kf = decode_keyframe(data)
        except PacketError as exc:
            log.info("agent %d seq %d: rejected packet: %s", arrival.record.agent, arrival.record.seq, exc)
            self.decode_errors += 1
            kf = None
        decode_s = time.thread_time() - started
        stages = StageLog()
        inserted = kf is not None and self.backend.insert(kf, stages)
        decode_work = self._decode_work(data)
        if self.measured:
            host_s = (decode_s if self.charge_decode else 0.0) + stages.cpu_s
        else:
            host_s = self.cost.seconds(DECODE, decode_work) if self.charge_decode else 0.0
            if inserted:
                host_s += self.cost.seconds(Stage.INSERT, stages.counts(Stage.INSERT))
        yield from self.processor.run(host_s, self.ingest_priority)
        if not inserted:
            return kf is not None, None
        assert kf is not None
        runs = dict(stages.runs)
        if self.charge_decode:
            runs[DECODE] = StageRun({k: int(v) for k, v in decode_work.items()}, decode_s)
        return True, Inserted(kf, arrival.record, arrival.at_s, runs)

    @staticmethod
    def _decode_work(data: bytes) -> dict[str, float]:
        try:
            info = packet_info(data)
        except PacketError:  # a mangled prelude: the decoder stops at once
            return {"calls": 1.0}
        return codec_work(str(info.codec.value), info.raw_size, len(data))

    def _ack(self, arrival: Arrival, decoded: bool) -> None:
        arrival.inbox.ingested(arrival.record, decoded)
        if decoded:
            self.stats.acked(arrival.at_s, self.env.now)

    # --- the threads -------------------------------------------------------------------------------
    def _ingest_thread(self) -> Generator[simpy.Event, Any, None]:
        while True:
            arrival = yield self.arrivals.get()
            self.ingesting += 1
            decoded, inserted = yield from self._decode_insert(arrival)
            self._ack(arrival, decoded)
            self.ingesting -= 1
            if inserted is not None:
                self.queue.put(inserted)
                self._backlog_changed()

    def _backend_thread(self) -> Generator[simpy.Event, Any, None]:
        while True:
            item = yield self.queue.get()
            self.busy = True
            yield from self._process(item)
            self.busy = False
            self._backlog_changed()

    def _single_thread(self) -> Generator[simpy.Event, Any, None]:
        while True:
            arrival = yield self.arrivals.get()
            self.busy = True
            self._backlog_changed()
            decoded, inserted = yield from self._decode_insert(arrival)
            if inserted is not None:
                yield from self._process(inserted)
            self._ack(arrival, decoded)
            self.busy = False
            self._backlog_changed()

    def _process(self, item: Inserted) -> Generator[simpy.Event, Any, None]:
        """Loop closure, graph and map for one keyframe (the real code), charged on the cores."""
        report = self.backend.process(item.keyframe)
        if self.measured:
            host_s = sum(run.cpu_s for run in report.stages.values())
        else:
            host_s = sum(self.cost.seconds(stage, run.work) for stage, run in report.stages.items())
        yield from self.processor.run(host_s, BACKEND_PRIORITY)
        agent = item.keyframe.agent_id
        self.processed[agent] += 1
        self.last_done_s[agent] = self.env.now
        self.loop_outcomes.update(report.outcomes)
        if report.correction is not None:
            self.loop_corrections[report.correction] += 1
        self.stats.keyframe_done(item.record.created_s, item.arrived_s, self.env.now, report)
        self.keyframe_stages.append(KeyframeStages(agent, item.keyframe.seq, {**item.stages, **report.stages}))
        if self.on_processed is not None:
            self.on_processed(report)

    def _backlog_changed(self) -> None:
        self.stats.backlog(self.env.now, self.backlog)

    @property
    def batch_optimizations(self) -> int:
        return self.loop_corrections[LoopCorrection.BATCH]

    @property
    def backlog(self) -> int:
        """Keyframes waiting for the backend or in it (one thread: every copy not yet through)."""
        waiting = len(self.arrivals.items) if self.single_thread else len(self.queue.items)
        return waiting + int(self.busy)

    @property
    def idle(self) -> bool:
        return not self.busy and not self.queue.items and not self.arrivals.items and not self.ingesting
