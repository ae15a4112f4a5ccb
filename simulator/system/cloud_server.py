"""The backend host as SimPy processes: packet decode + insert on any free core (then the ACK),
then loop detection, pose-graph optimisation and map updates one keyframe at a time (the graph and
maps are shared). Every job runs the real code and is charged the cost model's time."""

import logging
import time
from collections import Counter
from collections.abc import Callable, Generator
from typing import Any

import numpy as np
import simpy

from simulator.errors import PacketError
from simulator.net.receiver import AgentInbox
from simulator.net.records import KeyframeRecord
from simulator.slam.backend import CloudBackend, ProcessReport
from simulator.slam.keyframe import Keyframe
from simulator.slam.packet import decode_keyframe
from simulator.system.compute import BACKEND_PRIORITY, Processor
from simulator.system.config import Timing
from simulator.system.cost_model import CostModel

log = logging.getLogger(__name__)


def corrupt(payload: bytes, rng: np.random.Generator) -> bytes:
    """The packet as a corrupting link delivers it: one byte flipped."""
    data = bytearray(payload)
    i = int(rng.integers(len(data)))
    data[i] ^= 0xFF
    return bytes(data)


class BackendHost:
    """A CloudBackend on a Processor (the cloud's, or the edge's own in local single-device mode).
    Its `ingest` is the net layer's `CloudIngest`: decode, insert, then report to the agent's inbox."""

    def __init__(
        self,
        env: simpy.Environment,
        backend: CloudBackend,
        processor: Processor,
        cost: CostModel,
        timing: Timing,
        rng: np.random.Generator,
        charge_decode: bool = True,
        on_processed: Callable[[ProcessReport], None] | None = None,
    ) -> None:
        self.env = env
        self.backend = backend
        self.processor = processor
        self.cost = cost
        self.measured = timing is Timing.MEASURED
        self.rng = rng
        self.charge_decode = charge_decode
        self.on_processed = on_processed
        self.queue: simpy.Store = simpy.Store(env)
        self.busy = False
        self.processed: Counter[int] = Counter()
        self.decode_errors = 0
        self.last_done_s: dict[int, float] = {}
        self.loops = {"intra": 0, "inter": 0, "intra_rejected": 0, "inter_rejected": 0}
        self.batch_optimizations = 0
        env.process(self._worker())

    # --- ingest: decode, insert, then ACK ------------------------------------------------------------
    def ingest(self, record: KeyframeRecord, payload: object, corrupted: bool, inbox: AgentInbox) -> None:
        """net.receiver.CloudIngest: a copy arrived; `inbox.ingested` is called once it is decoded."""
        self.env.process(self._decode(record, payload, corrupted, inbox))

    def _decode(
        self, record: KeyframeRecord, payload: object, corrupted: bool, inbox: AgentInbox
    ) -> Generator[simpy.Event, Any, None]:
        data = payload if isinstance(payload, bytes) else b""
        if corrupted:
            data = corrupt(data, self.rng)
        started = time.perf_counter()
        kf: Keyframe | None
        try:
            kf = decode_keyframe(data)
        except PacketError as exc:
            log.info("agent %d seq %d: rejected packet: %s", record.agent, record.seq, exc)
            self.decode_errors += 1
            kf = None
        decode_s = time.perf_counter() - started
        inserted = False
        insert_s = 0.0
        if kf is not None:
            started = time.perf_counter()
            inserted = self.backend.insert(kf)
            insert_s = time.perf_counter() - started
        if self.measured:
            host_s = (decode_s if self.charge_decode else 0.0) + insert_s
        else:
            host_s = self.cost.decode.seconds({"packet_bytes": len(data)}) if self.charge_decode else 0.0
            if kf is not None:
                host_s += self.cost.insert.seconds({"keypoints": len(kf.descriptors), "pixels": kf.depth_m.size})
        yield from self.processor.run(host_s, BACKEND_PRIORITY)
        inbox.ingested(record, kf is not None)
        if kf is not None and inserted:
            self.queue.put(kf)

    # --- processing: one keyframe at a time ---------------------------------------------------------
    def _worker(self) -> Generator[simpy.Event, Any, None]:
        while True:
            kf = yield self.queue.get()
            self.busy = True
            started = time.perf_counter()
            report = self.backend.process(kf)
            measured_s = time.perf_counter() - started
            work = {k: float(v) for k, v in vars(report.work).items()}
            host_s = measured_s if self.measured else self.cost.backend.seconds(work)
            yield from self.processor.run(host_s, BACKEND_PRIORITY)
            self.busy = False
            self.processed[kf.agent_id] += 1
            self.last_done_s[kf.agent_id] = self.env.now
            self.loops["intra"] += report.intra_accepted
            self.loops["inter"] += report.inter_accepted
            self.loops["intra_rejected"] += report.intra_rejected
            self.loops["inter_rejected"] += report.inter_rejected
            self.batch_optimizations += int(report.work.batch_optimization)
            if self.on_processed is not None:
                self.on_processed(report)

    @property
    def idle(self) -> bool:
        return not self.busy and not self.queue.items
