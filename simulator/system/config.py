"""Config models of the system layer: the synthetic keyframe source, edge memory, the cloud."""

from typing import Literal

from simulator.config_types import NonNegativeFloat, PositiveFloat, PositiveInt, StrictModel


class SyntheticSourceConfig(StrictModel):
    """Keyframe arrivals for link-only runs (paper baseline: about 1.9 Hz and 0.50 MB)."""

    arrival: Literal["periodic", "poisson"] = "periodic"
    rate_hz: PositiveFloat = 1.9
    size_distribution: Literal["constant", "normal", "lognormal"] = "constant"
    mean_size_mb: PositiveFloat = 0.50
    std_size_mb: NonNegativeFloat = 0.0
    random_phase: bool = True  # periodic agents start at a random offset within one period


class MemoryConfig(StrictModel):
    """Eq. 1: M_edge(t) = M_0 + W * m_win + Q_t * m_kf (m_kf from the real bytes held)."""

    base_mb: NonNegativeFloat = 120.0  # M_0
    window_keyframes: PositiveInt = 10  # W (synthetic mode; the frontend's own W otherwise)
    window_keyframe_kb: NonNegativeFloat = 44.0  # m_win (synthetic): 1000 points x (12 B xyz + 32 B ORB)
    budget_mb: PositiveFloat | None = None  # the edge's memory budget; None = unlimited


class CloudConfig(StrictModel):
    ack_delay_ms: NonNegativeFloat = 0.0  # link-only mode: time from arrival to ACK


class OutputConfig(StrictModel):
    timeseries_interval_s: PositiveFloat = 1.0  # link state sampling (Q_t is recorded at every change)
    write_messages: bool = True
