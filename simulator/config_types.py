"""Validated field types shared by every layer's config models.

Validators raise `ValueError` with a message that reads after the key's path, e.g.
`link.uplink.loss.rate must be in [0, 1]`; the scenario loader appends `, got <value>`.
"""

from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, ConfigDict, StrictInt

from simulator.rng import MAX_SEED


class StrictModel(BaseModel):
    """Base of every config model: unknown keys are errors, values are validated on assignment,
    and a float field never holds NaN or infinity (they would reach run.json and the metrics)."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, frozen=False, allow_inf_nan=False)


def _probability(value: float) -> float:
    if not 0.0 <= value <= 1.0:
        raise ValueError("must be in [0, 1]")
    return value


def _positive(value: float) -> float:
    if not value > 0:
        raise ValueError("must be > 0")
    return value


def _non_negative(value: float) -> float:
    if not value >= 0:
        raise ValueError("must be >= 0")
    return value


def _unit_interval_open_right(value: float) -> float:
    if not 0.0 <= value < 1.0:
        raise ValueError("must be in [0, 1)")
    return value


Probability = Annotated[float, AfterValidator(_probability)]
PositiveFloat = Annotated[float, AfterValidator(_positive)]
NonNegativeFloat = Annotated[float, AfterValidator(_non_negative)]
PositiveInt = Annotated[int, AfterValidator(_positive)]
NonNegativeInt = Annotated[int, AfterValidator(_non_negative)]
Correlation = Annotated[float, AfterValidator(_unit_interval_open_right)]


def format_bound(value: float) -> str:
    """1000000.0 -> '1e6', 0.001 -> '0.001', 65535 -> '65535': bounds as a user would write them."""
    if isinstance(value, int):
        return str(value)
    if value.is_integer() and abs(value) < 1e6:
        return str(int(value))
    text = f"{value:g}"
    if "e" in text:
        mantissa, exponent = text.split("e")
        text = f"{mantissa}e{int(exponent)}"
    return text


def in_range(low: float, high: float, *, low_open: bool = False, unit: str = "") -> AfterValidator:
    """A validator for `Annotated[float, in_range(0.001, 1e6, unit="Mbit/s")]`: the value must lie in
    [low, high] (or (low, high]), and the error names the bound:
    `link.uplink.bandwidth_mbps must be in [0.001, 1e6] Mbit/s, got 1e308`."""
    left = "(" if low_open else "["
    message = f"must be in {left}{format_bound(low)}, {format_bound(high)}]" + (f" {unit}" if unit else "")

    def check(value: Any) -> Any:
        if not ((low < value) if low_open else (low <= value)) or not value <= high:
            raise ValueError(message)
        return value

    return AfterValidator(check)


# Where the implementation's numbers end: times are float64 seconds, so durations up to 1e9 s keep
# sub-microsecond resolution; byte counts are int64; rates and sizes multiply into these.
MAX_DURATION_S = 1e9
MAX_DELAY_MS = 3.6e6  # one hour
MAX_RATE_HZ = 1e6
MAX_MEGABYTES = 1e9  # 1 PB
MAX_COUNT = 10**9

# A run seed: an integer (not a bool, float or string) in [0, 2^63 - 1], used whole (simulator.rng).
Seed = Annotated[StrictInt, in_range(0, MAX_SEED)]

# Bounded versions of the common kinds of field (the bound is named in the error message).
DurationS = Annotated[float, in_range(0, MAX_DURATION_S, low_open=True, unit="s")]
NonNegativeDurationS = Annotated[float, in_range(0, MAX_DURATION_S, unit="s")]
DelayMs = Annotated[float, in_range(0, MAX_DELAY_MS, unit="ms")]
Megabytes = Annotated[float, in_range(0, MAX_MEGABYTES, low_open=True, unit="MB")]
NonNegativeMegabytes = Annotated[float, in_range(0, MAX_MEGABYTES, unit="MB")]
Count = Annotated[int, in_range(1, MAX_COUNT)]
SpeedFactor = Annotated[float, in_range(1e-6, 1e6, unit="(x the calibration host)")]
