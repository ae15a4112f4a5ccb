"""A run's records and Q_t traces as columns, for metrics and the run folder's tables.

A fleet run leaves millions of records and trace steps; reading them attribute by attribute in a
Python loop per metric or column took longer than the run itself. Each is read here once, at C
speed (attrgetter, zip, numpy), in record order.
"""

from dataclasses import dataclass
from itertools import chain
from operator import attrgetter

import numpy as np

from simulator.system.outcome import QueueStep, RecordStatus, SimOutcome, UploadRecord

TraceColumns = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # t_s, q, queue_bytes, fixed_bytes

_FIELDS = (
    "agent",
    "seq",
    "size_bytes",
    "created_s",
    "inserted_s",
    "acked_s",
    "dropped_s",
    "drop_reason",
    "attempt_times",
    "attempt_fates",
)


@dataclass
class RecordColumns:
    """Times are float64 with NaN for "not yet" (None on the record)."""

    agent: list[int]
    seq: list[int]
    size_bytes: list[int]
    created_s: np.ndarray
    inserted_s: np.ndarray
    acked_s: np.ndarray
    dropped_s: np.ndarray
    drop_reason: list[str | None]
    attempt_offsets: np.ndarray  # record i's attempts are [offsets[i], offsets[i + 1]) of the two below
    attempt_times_s: list[float]
    attempt_fates: np.ndarray  # Fate codes, int8

    def __len__(self) -> int:
        return len(self.agent)

    def rows(self, start: int, stop: int) -> "RecordColumns":
        """Records [start, stop) (their attempts rebased)."""
        offsets = self.attempt_offsets[start : stop + 1]
        first, last = int(offsets[0]), int(offsets[-1])
        return RecordColumns(
            agent=self.agent[start:stop],
            seq=self.seq[start:stop],
            size_bytes=self.size_bytes[start:stop],
            created_s=self.created_s[start:stop],
            inserted_s=self.inserted_s[start:stop],
            acked_s=self.acked_s[start:stop],
            dropped_s=self.dropped_s[start:stop],
            drop_reason=self.drop_reason[start:stop],
            attempt_offsets=offsets - first,
            attempt_times_s=self.attempt_times_s[first:last],
            attempt_fates=self.attempt_fates[first:last],
        )

    @property
    def status(self) -> np.ndarray:
        """UploadRecord.status for every record (RecordStatus values): acked, else dropped, else queued."""
        dropped = np.where(np.isnan(self.dropped_s), RecordStatus.QUEUED.value, RecordStatus.DROPPED.value)
        return np.where(np.isnan(self.acked_s), dropped, RecordStatus.ACKED.value)


def record_columns(records: list[UploadRecord]) -> RecordColumns:
    rows = list(map(attrgetter(*_FIELDS), records))
    columns = [list(c) for c in zip(*rows, strict=True)] if rows else [[] for _ in _FIELDS]
    agent, seq, size, created, inserted, acked, dropped, reason, times, fates = columns
    offsets = np.zeros(len(records) + 1, np.int64)
    np.cumsum(np.fromiter(map(len, times), np.int64, len(records)), out=offsets[1:])
    return RecordColumns(
        agent=agent,
        seq=seq,
        size_bytes=size,
        created_s=np.array(created, np.float64),
        inserted_s=np.array(inserted, np.float64),  # None -> NaN
        acked_s=np.array(acked, np.float64),
        dropped_s=np.array(dropped, np.float64),
        drop_reason=reason,
        attempt_offsets=offsets,
        attempt_times_s=list(chain.from_iterable(times)),
        attempt_fates=np.frombuffer(bytes(chain.from_iterable(fates)), np.int8),  # Fate codes (IntEnum)
    )


def trace_columns(trace: list[QueueStep]) -> TraceColumns:
    """An uploader's trace as (t_s, q, queue_bytes, fixed_bytes) arrays (float64, int64, int64, int64)."""
    t, q, queue_bytes, fixed = zip(*trace, strict=True) if trace else ((), (), (), ())
    n = len(t)
    return (
        np.fromiter(t, np.float64, n),
        np.fromiter(q, np.int64, n),
        np.fromiter(queue_bytes, np.int64, n),
        np.fromiter(fixed, np.int64, n),
    )


@dataclass
class RunColumns:
    """Everything a run's metrics and tables read: built once per run."""

    records: RecordColumns  # every record, agent after agent (SimOutcome.records() order)
    agent_rows: dict[int, tuple[int, int]]  # agent -> its records' rows [start, stop)
    traces: dict[int, TraceColumns]  # agent -> its Q_t trace

    def agent_records(self, agent: int) -> RecordColumns:
        return self.records.rows(*self.agent_rows[agent])


def run_columns(outcome: SimOutcome) -> RunColumns:
    agent_rows, start = {}, 0
    for agent, agent_outcome in outcome.agents.items():
        agent_rows[agent] = (start, start + len(agent_outcome.records))
        start += len(agent_outcome.records)
    return RunColumns(
        records=record_columns(outcome.records()),
        agent_rows=agent_rows,
        traces={agent: trace_columns(a.queue_trace) for agent, a in outcome.agents.items()},
    )
