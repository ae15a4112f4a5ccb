"""The small interface the protocol uses of the network: one direction, one message at a time.

An `EdgeUploader` hands each copy of a keyframe to its uplink, and an `AgentInbox` each ACK to its
downlink, through `transmit(now_s, size_bytes) -> (fate, arrival_s)`: the message's fate
(`net.link.Fate`) and when it reaches the far end, known when it is sent (a closed form per message:
the link's queue, service curve, delay, loss). `delivers_in_order` says whether messages sent later
never arrive earlier (ties in the order sent); the uploader relies on it only to compute an instant
cloud's reaction to a copy when the copy is sent (uploader.py).

`net.link.Link` is the message transport (the paper's drop node: a message is delivered whole, late,
or not at all). Another transport (e.g. TCP, which turns loss into delay and never reorders) fits
under the uploader by providing these two members; nothing else of a link is used by the protocol.
A transport that cannot know a message's fate when it is sent must still answer here: it would
return the fate and arrival it computes from the messages sent before (FIFO), not from later ones.
"""

from typing import Protocol

from simulator.net.link import Fate


class MessageTransport(Protocol):
    def transmit(self, now_s: float, size_bytes: int, /) -> tuple[Fate, float]:
        """Send one message of `size_bytes` at `now_s`: its fate and its arrival time at the far end
        (for a message lost or refused by the queue, a time nobody uses)."""
        ...

    @property
    def delivers_in_order(self) -> bool:
        """True if a message sent later never arrives earlier (ties in the order sent)."""
        ...
