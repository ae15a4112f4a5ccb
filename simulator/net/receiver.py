"""The cloud's side of upload-acknowledge-release: one `AgentInbox` per agent inserts each keyframe
once and ACKs every good copy (a duplicate is re-ACKed, not re-inserted: our first ACK was lost).

The seam between net and system is `CloudIngest`, the one thing the net layer asks of the cloud:

    EdgeUploader._send --copy--> AgentInbox.deliver --> CloudIngest.ingest (decode, insert: simulated time)
                                                                  |
    uploader's ack_on_the_way <--ACK-- AgentInbox.ingested <----+  (exactly once per ingest call)

A link-only run has no `CloudIngest`: the inbox inserts a copy the moment it arrives (an instant
cloud, optionally `ack_delay_s` before its ACK leaves). Each inbox is connected to its own agent's
uploader (`connect`), which is where its ACKs go.
"""

from typing import TYPE_CHECKING, Protocol

import simpy

from simulator.net.link import CORRUPTED, DELIVERED
from simulator.net.records import InboxStats, UploadRecord
from simulator.net.transport import MessageTransport

if TYPE_CHECKING:
    from simulator.net.tcp_transport import AgentStreams


class CloudIngest(Protocol):
    """What the cloud does with a copy between its arrival and its ACK (the system layer's part:
    system.cloud_server.BackendHost decodes the real packet bytes and inserts the keyframe into the
    SLAM backend, taking simulated time).

    `AgentInbox.deliver` calls `ingest` once for every copy that arrives, except a good copy of a
    keyframe already inserted (re-ACKed at once). The implementation must call
    `inbox.ingested(record, ok)` exactly once per call, at the simulated time the copy is inserted
    (`ok`) or rejected (not `ok`: it failed to decode, e.g. corrupted on the link). The inbox then
    sends the ACK, or counts the copy as malformed and never ACKs it (the edge resends)."""

    def ingest(self, record: UploadRecord, payload: object, corrupted: bool, inbox: "AgentInbox", /) -> None: ...


class AckReceiver(Protocol):
    """Where an inbox's ACKs go: its agent's uploader (the arrivals it handles in time order,
    net.deferred.DeferredArrivals)."""

    def ack_on_the_way(self, arrival_s: float, record: UploadRecord, corrupted: bool, /) -> None:
        """The cloud sent an ACK for `record` that reaches the edge at `arrival_s` (`corrupted`: with a
        flipped byte, which the edge rejects)."""
        ...


class AgentInbox:
    """The cloud's protocol state for one agent: the seqs it inserted, its counters, its ACK downlink.
    An agent's inbox is touched by that agent's copies only (so an instant cloud's reaction to a copy
    can be computed when the copy is sent: uploader.py)."""

    __slots__ = (
        "_ack_bytes",
        "_ack_delay_s",
        "_ack_stream",
        "_acks",
        "_ingest",
        "_transmit",
        "agent",
        "env",
        "inserted",
        "stats",
        "stored_seqs",
    )

    def __init__(
        self,
        env: simpy.Environment,
        agent: int,
        downlink: MessageTransport,
        ack_bytes: int,
        ack_delay_s: float = 0.0,
        ingest: CloudIngest | None = None,
        ack_stream: "AgentStreams | None" = None,
    ) -> None:
        self.env = env
        self.agent = agent
        self._ack_stream = ack_stream  # link.transport tcp: the ACKs go down the agent's TCP stream
        self.stats = InboxStats()
        self.inserted: set[int] = set()  # seqs inserted: a good copy of one of these is a duplicate
        # the link-only cloud's database, as its insertions in order: a seq stored twice would show here
        self.stored_seqs: list[int] = []
        self._transmit = downlink.transmit
        self._ingest = ingest
        self._ack_bytes = ack_bytes
        self._ack_delay_s = ack_delay_s
        self._acks: AckReceiver | None = None

    @property
    def instant(self) -> bool:
        """Insert on arrival, touching only this inbox (no CloudIngest): link-only mode."""
        return self._ingest is None

    def connect(self, edge: AckReceiver) -> None:
        """Send this inbox's ACKs to `edge`, its agent's uploader (which connects itself when built)."""
        if self._acks is not None:
            raise RuntimeError(f"agent {self.agent}'s inbox is already connected to an uploader")
        self._acks = edge

    def duplicates_stored(self) -> int:
        """Insertions of a seq that was already stored (0 unless the once-only rule broke)."""
        return len(self.stored_seqs) - len(set(self.stored_seqs))

    def deliver(self, record: UploadRecord, payload: object, corrupted: bool, now: float) -> float | None:
        """A copy arrived at `now`. Returns when an intact ACK sent at once will reach the edge, else None."""
        self.stats.received += 1
        ingest = self._ingest
        if ingest is None:  # link-only: insert on arrival
            return self._insert_once(record, not corrupted, now)
        if not corrupted and record.seq in self.inserted:
            return self._insert_once(record, True, now)  # known already: re-ACK without decoding it again
        ingest.ingest(record, payload, corrupted, self)
        return None

    def ingested(self, record: UploadRecord, ok: bool) -> None:
        """The CloudIngest is done with a copy, now: inserted (`ok`) or rejected."""
        self._insert_once(record, ok, self.env.now)

    def _insert_once(self, record: UploadRecord, ok: bool, now: float) -> float | None:
        """Insert a good copy once and ACK it (re-ACK a duplicate), or count it as malformed (never
        ACKed: the edge resends). Returns when an intact ACK will reach the edge (None: no such ACK)."""
        stats = self.stats
        if not ok:
            stats.malformed += 1
            return None
        seq = record.seq
        inserted = self.inserted
        if seq in inserted:  # a lost ACK's resend, or two copies decoding at once
            stats.duplicates += 1
        else:
            inserted.add(seq)
            self.stored_seqs.append(seq)
            record.inserted_s = now
            stats.inserted += 1
        acks = self._acks
        if acks is None:
            raise RuntimeError(f"agent {self.agent}'s inbox has no uploader to ACK (connect it first)")
        stats.acks_sent += 1
        if self._ack_stream is not None:  # over TCP: it reaches `acks` when the stream delivers it
            self._ack_stream.send_ack(now + self._ack_delay_s, record, self._ack_bytes, acks)
            return None
        fate, arrival = self._transmit(now + self._ack_delay_s, self._ack_bytes)
        if fate is DELIVERED:
            acks.ack_on_the_way(arrival, record, False)
            return arrival
        if fate is CORRUPTED:
            acks.ack_on_the_way(arrival, record, True)
        return None
