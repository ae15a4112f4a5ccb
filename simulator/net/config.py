"""Config models of links and the upload-ACK-release protocol (units in every name)."""

from enum import StrEnum
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, model_validator

from simulator.config_types import (
    MAX_DURATION_S,
    Correlation,
    Count,
    DelayMs,
    Megabytes,
    Probability,
    StrictModel,
    in_range,
)

# Link capacity: 1 kbit/s to 1 Tbit/s (beyond, a keyframe's serialization time underflows the
# float64 clock or a slow link's overflows any run).
MIN_BANDWIDTH_MBPS, MAX_BANDWIDTH_MBPS = 0.001, 1e6
BandwidthMbps = Annotated[float, in_range(MIN_BANDWIDTH_MBPS, MAX_BANDWIDTH_MBPS, unit="Mbit/s")]
# A retransmission timeout may be as long as any run ("never time out" in a test is 1e7 ms).
TimeoutMs = Annotated[float, in_range(0, MAX_DURATION_S * 1000, low_open=True, unit="ms")]
OutageTimeS = Annotated[float, in_range(0, MAX_DURATION_S, unit="s")]
MeanPeriodS = Annotated[float, in_range(1e-6, MAX_DURATION_S, unit="s")]


class JitterDistribution(StrEnum):
    UNIFORM = "uniform"
    NORMAL = "normal"
    PARETO = "pareto"
    PARETONORMAL = "paretonormal"


class LossUnit(StrEnum):
    MESSAGE = "message"
    PACKET = "packet"


class NoLoss(StrictModel):
    model: Literal["none"] = "none"


class BernoulliLoss(StrictModel):
    """netem `loss random P`: each unit (message or packet) is lost with probability `rate`."""

    model: Literal["bernoulli"] = "bernoulli"
    rate: Probability = 0.0


class GilbertElliottLoss(StrictModel):
    """netem `loss gemodel p r 1-h 1-k`: `loss_in_bad` is netem's 1-h, `loss_in_good` its 1-k."""

    model: Literal["gilbert_elliott"] = "gilbert_elliott"
    p: Probability
    r: Probability | None = None  # netem default: 1 - p
    loss_in_bad: Probability = 1.0
    loss_in_good: Probability = 0.0

    @property
    def r_effective(self) -> float:
        return 1.0 - self.p if self.r is None else self.r

    @model_validator(mode="after")
    def _chain_moves(self) -> "GilbertElliottLoss":
        if self.p + self.r_effective == 0:
            raise ValueError(f"p ({self.p}) and r ({self.r}) cannot both be 0 (the chain never moves)")
        return self


LossConfig = NoLoss | BernoulliLoss | GilbertElliottLoss


class RandomOutages(StrictModel):
    """Exponential on/off periods, like `mm-onoff`: the link starts on."""

    mean_on_s: MeanPeriodS
    mean_off_s: MeanPeriodS


class OutageConfig(StrictModel):
    windows_s: list[tuple[OutageTimeS, OutageTimeS]] = Field(default_factory=list, max_length=100_000)
    random: RandomOutages | None = None

    @model_validator(mode="after")
    def _windows_ordered(self) -> "OutageConfig":
        for start, end in self.windows_s:
            if end <= start:
                raise ValueError(f"window [{start}, {end}] must end after it starts")
        ordered = sorted(self.windows_s)
        for (a0, a1), (b0, b1) in zip(ordered, ordered[1:], strict=False):
            if b0 < a1:
                raise ValueError(f"windows overlap: [{a0}, {a1}] and [{b0}, {b1}]")
        return self


class TraceConfig(StrictModel):
    """Capacity from a trace: Mahimahi (ms opportunities of 1500 B) or Pensieve (`time_s mbps`)."""

    format: Literal["mahimahi", "pensieve"]
    path: Path
    scale: Annotated[float, in_range(1e-6, 1e6)] = 1.0  # multiply the trace's capacity


class QueueLimit(StrictModel):
    """Drop-tail limit of the link's buffer, in packets (netem `limit`, default 1000) or in bytes."""

    packets: Count | None = None
    bytes: Annotated[int, in_range(1, 10**15, unit="bytes")] | None = None

    @model_validator(mode="after")
    def _one_unit(self) -> "QueueLimit":
        if self.packets is not None and self.bytes is not None:
            raise ValueError(f"give either packets or bytes, not both (packets: {self.packets}, bytes: {self.bytes})")
        return self

    @property
    def limit_packets(self) -> int | None:
        if self.bytes is None and self.packets is None:
            return 1000  # netem's default
        return self.packets


class LinkConfig(StrictModel):
    """One direction of a link. `bandwidth_mbps: null` and no trace = no rate limit (pure delay)."""

    bandwidth_mbps: BandwidthMbps | None = None
    trace: TraceConfig | None = None
    queue: QueueLimit = Field(default_factory=QueueLimit)
    mtu_bytes: Annotated[int, in_range(68, 65535, unit="bytes")] = 1500  # IPv4's minimum to its largest datagram
    loss_unit: LossUnit = LossUnit.MESSAGE
    delay_ms: DelayMs = 0.0
    jitter_ms: DelayMs = 0.0
    jitter_distribution: JitterDistribution = JitterDistribution.UNIFORM
    jitter_correlation: Correlation = 0.0
    loss: LossConfig = Field(default_factory=NoLoss, discriminator="model")
    corrupt_rate: Probability = 0.0  # delivered with a flipped byte: the receiver must reject it
    outages: OutageConfig = Field(default_factory=OutageConfig)

    @model_validator(mode="after")
    def _one_capacity(self) -> "LinkConfig":
        if self.bandwidth_mbps is not None and self.trace is not None:
            raise ValueError(
                f"give either bandwidth_mbps or trace, not both (bandwidth_mbps: {self.bandwidth_mbps}, "
                f"trace: {self.trace.path})"
            )
        return self

    @property
    def rate_limited(self) -> bool:
        return self.bandwidth_mbps is not None or self.trace is not None


class Transport(StrEnum):
    MESSAGE = "message"  # the paper's drop node: whole keyframes lost or not, app-level ACK/retransmission
    TCP = "tcp"  # keyframes as a byte stream over TCP (ROS TCPROS): packet loss recovered by TCP


class CongestionControl(StrEnum):
    CUBIC = "cubic"
    NEWRENO = "newreno"


class TcpStack(StrEnum):
    """Whose loss-recovery rules the sender follows where Linux and ns-3 3.44 differ (RTO restarts,
    the PRR arithmetic, what a duplicate ACK is, the partial-ACK resend): README, "Transport"."""

    LINUX = "linux"
    NS3 = "ns3"  # ns-3 3.44's TcpSocketBase / TcpPrrRecovery: the validation reference's


class Recovery(StrEnum):
    PRR = "prr"  # RFC 6937 proportional rate reduction (Linux, ns-3 default)
    CLASSIC = "classic"  # cwnd = ssthresh for the whole recovery (RFC 6675 with pipe)


class TcpConfig(StrictModel):
    """One TCP connection per agent and direction (keyframes up, ACKs down), as ROS 1 TCPROS.
    Defaults are Linux's and ns-3 3.44's where they agree (header: IPv4 20 + TCP 20 + timestamps 12)."""

    congestion_control: CongestionControl = CongestionControl.CUBIC
    hystart: bool = True  # CUBIC's hybrid slow start (Linux and ns-3 default)
    cubic_tcp_friendly: bool = True  # CUBIC's TCP-friendly region (RFC 8312 4.2; Linux and ns-3 default)
    header_bytes: Count = 52  # per segment on the wire; MSS = mtu_bytes - header_bytes
    initial_window_segments: Count = 10  # RFC 6928
    send_buffer_bytes: Count = 1 << 20
    receive_buffer_bytes: Count = 1 << 20
    min_rto_ms: TimeoutMs = 200.0  # Linux TCP_RTO_MIN
    max_rto_ms: TimeoutMs = 60_000.0
    initial_rto_ms: TimeoutMs = 1000.0  # RFC 6298, before the handshake's RTT sample
    delayed_ack_segments: Count = 2  # ACK every second full segment ...
    delayed_ack_timeout_ms: TimeoutMs = 40.0  # ... or after this (Linux's minimum delayed ACK)
    dupack_threshold: Count = 3
    recovery: Recovery = Recovery.PRR
    timestamps: bool = True  # RFC 7323: RTT samples from every ACK; false: Karn's rule (no samples of retransmissions)
    restart_after_idle: bool = True  # Linux tcp_slow_start_after_idle (ns-3 3.44 lacks it)
    stack: TcpStack = TcpStack.LINUX  # linux | ns3: the loss-recovery rules where the two differ
    grow_only_when_cwnd_limited: bool = True  # Linux tcp_is_cwnd_limited (RFC 7661): no growth while app-limited

    @model_validator(mode="after")
    def _rto_order(self) -> "TcpConfig":
        if self.max_rto_ms < self.min_rto_ms:
            raise ValueError(f"max_rto_ms ({self.max_rto_ms}) must be >= min_rto_ms ({self.min_rto_ms})")
        return self


class NetworkConfig(StrictModel):
    uplink: LinkConfig = Field(default_factory=LinkConfig)
    downlink: LinkConfig = Field(default_factory=lambda: LinkConfig(delay_ms=0.06))
    agents_per_cell: Count | None = None  # None: one uplink per agent; N: N agents share one
    transport: Transport = Transport.MESSAGE
    tcp: TcpConfig = Field(default_factory=TcpConfig)

    @model_validator(mode="after")
    def _tcp_segments_fit(self) -> "NetworkConfig":
        if self.transport is Transport.TCP:
            for name, link in (("uplink", self.uplink), ("downlink", self.downlink)):
                if link.mtu_bytes <= self.tcp.header_bytes:
                    raise ValueError(
                        f"{name}.mtu_bytes ({link.mtu_bytes}) must exceed tcp.header_bytes ({self.tcp.header_bytes})"
                    )
        return self


class QueuePolicy(StrEnum):
    BLOCK = "block"
    DROP_OLDEST = "drop_oldest"
    DROP_NEWEST = "drop_newest"


class TimeoutMode(StrEnum):
    FIXED = "fixed"  # the paper's T_ack
    ADAPTIVE = "adaptive"  # RFC 6298: SRTT + 4 RTTVAR from ACKs of first attempts (Karn), at least T_ack


class ProtocolConfig(StrictModel):
    """Upload-acknowledge-release: the edge keeps a keyframe in Q_t until the cloud's ACK."""

    ack_timeout_ms: TimeoutMs = 1000.0  # T_ack (the minimum in adaptive mode)
    ack_timeout_mode: TimeoutMode = TimeoutMode.FIXED
    # timeout multiplies by this on each retry (at most 1000: the protocol tabulates factor**63) ...
    backoff_factor: Annotated[float, in_range(1, 1000)] = 2.0
    max_timeout_ms: TimeoutMs = 8000.0  # ... up to this
    max_retries: Count | None = None  # None: retry until acknowledged (the paper's mechanism)
    # at most this many keyframes in flight (sent, not yet acked or timed out)
    window: Annotated[int, in_range(1, 10**6)] = 4
    ack_size_bytes: Annotated[int, in_range(1, 65535, unit="bytes")] = 64
    budget_mb: Megabytes = 256.0  # memory budget of Q_t (bytes of held keyframes)
    max_queue_keyframes: Count | None = None  # optional count cap of Q_t
    policy: QueuePolicy = QueuePolicy.DROP_OLDEST

    @model_validator(mode="after")
    def _backoff(self) -> "ProtocolConfig":
        if self.max_timeout_ms < self.ack_timeout_ms:
            raise ValueError(
                f"max_timeout_ms ({self.max_timeout_ms}) must be >= ack_timeout_ms ({self.ack_timeout_ms})"
            )
        return self
