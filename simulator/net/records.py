"""What the upload-acknowledge-release protocol leaves behind: one `UploadRecord` per keyframe,
the counters of the edge (`UploaderStats`) and of the cloud (`InboxStats`), and the closed sets
they use (offer outcomes, record statuses, drop reasons)."""

from dataclasses import dataclass
from enum import Enum, StrEnum


class Offer(Enum):
    """What `EdgeUploader.offer` did with a new keyframe."""

    ACCEPTED = "accepted"
    BLOCKED = "blocked"  # policy block: the producer must hold the keyframe and retry later
    DROPPED = "dropped"  # it was dropped (and counted with its reason)


ACCEPTED, BLOCKED, DROPPED = Offer.ACCEPTED, Offer.BLOCKED, Offer.DROPPED  # cheap names for the hot path


class RecordStatus(StrEnum):
    """How a keyframe's upload ended, as the edge sees it."""

    ACKED = "acked"  # the cloud's ACK released it
    DROPPED = "dropped"  # the edge gave it up (its drop reason says why)
    QUEUED = "queued"  # still held in Q_t when the run ended


class DropReason(StrEnum):
    """Why the edge gave a keyframe up; every drop is counted with one of these."""

    POLICY_DROP_OLDEST = "queue_full_drop_oldest"  # made room for a newer keyframe
    POLICY_DROP_NEWEST = "queue_full_drop_newest"
    # drop_oldest, but every held keyframe is in flight (a copy on the wire cannot be recalled): the new one goes
    POLICY_ALL_IN_FLIGHT = "queue_full_all_in_flight"
    RETRIES_EXHAUSTED = "retries_exhausted"
    TOO_LARGE = "larger_than_budget"
    BLOCKED_AT_EDGE = "queue_full_blocked"  # system mode: tracking cannot wait, the keyframe is not kept


class UploadRecord:
    """Everything that happened to one keyframe's upload, at the edge and at the cloud; one row of
    messages.parquet. The edge's fields (attempts, acked, dropped) and the cloud's (inserted) are
    written by each side's own code; the record is shared only so that the run can report both."""

    __slots__ = (
        "acked_s",
        "agent",
        "attempt_fates",
        "attempt_times",
        "created_s",
        "drop_reason",
        "dropped_s",
        "in_flight",
        "inserted_s",
        "payload",
        "seq",
        "size_bytes",
    )

    def __init__(self, agent: int, seq: int, size_bytes: int, created_s: float, payload: object = None) -> None:
        self.agent = agent
        self.seq = seq
        self.size_bytes = size_bytes
        self.created_s = created_s
        self.payload = payload  # the real packet bytes in system mode; None in link-only mode
        self.attempt_times: list[float] = []
        self.attempt_fates: list[int] = []  # net.link.Fate codes
        self.acked_s: float | None = None
        self.dropped_s: float | None = None
        self.drop_reason: DropReason | None = None
        self.inserted_s: float | None = None  # when the cloud inserted its first good copy
        self.in_flight = False

    @property
    def status(self) -> RecordStatus:
        if self.acked_s is not None:
            return RecordStatus.ACKED
        if self.dropped_s is not None:
            return RecordStatus.DROPPED
        return RecordStatus.QUEUED


@dataclass(slots=True)  # slotted: counters are bumped several times per keyframe
class UploaderStats:
    """The edge's counters of one agent."""

    generated: int = 0
    accepted: int = 0
    acked: int = 0
    dropped: int = 0
    blocked_offers: int = 0
    attempts: int = 0
    retransmissions: int = 0
    timeouts: int = 0
    acks_received: int = 0  # intact ACKs
    duplicate_acks: int = 0  # for a keyframe already acknowledged (the cloud re-ACKed a resend)
    late_acks: int = 0  # for a keyframe the edge had dropped before its ACK came
    malformed_acks: int = 0


@dataclass(slots=True)  # slotted: counters are bumped several times per keyframe
class InboxStats:
    """The cloud's protocol counters of one agent."""

    received: int = 0  # copies that arrived (intact or corrupted)
    inserted: int = 0  # first good copies: inserted into the cloud's database
    duplicates: int = 0  # good copies of a keyframe inserted before: re-ACKed, not re-inserted
    malformed: int = 0  # copies that failed the check (CRC, decode): never ACKed, the edge resends
    acks_sent: int = 0
