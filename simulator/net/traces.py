"""Readers of capacity traces: Mahimahi (`mm-link`) and Pensieve (`time_s throughput_mbps`).

Whatever a trace file holds ends as a `DataError` naming the file and, where one line is to blame,
the line: unreadable or non-UTF-8 files, non-numbers, NaN or infinite values, negative or
decreasing times, negative rates, Mahimahi timestamps beyond 10^12 ms (they overflowed int64
before), and a trace whose capacity (times `trace.scale`) lies outside the bandwidth bounds of
`link.*.bandwidth_mbps`: an all-zero trace never delivers, a 1e-300 Mbit/s one never finishes.
"""

from pathlib import Path

import numpy as np

from simulator.config_types import MAX_DURATION_S, format_bound
from simulator.errors import DataError
from simulator.input_files import finite_numbers, text_lines
from simulator.net.config import MAX_BANDWIDTH_MBPS, MIN_BANDWIDTH_MBPS, TraceConfig
from simulator.net.service_curve import MAHIMAHI_OPPORTUNITY_BYTES, MahimahiCurve, PiecewiseRateCurve, ServiceCurve
from simulator.paths import resolve_input_path

MAX_TRACE_BYTES = 256 * 2**20
MAX_MAHIMAHI_MS = int(MAX_DURATION_S * 1000)


def _lines(path: Path, what: str) -> list[tuple[int, str]]:
    """(line number, stripped text) of every non-blank line."""
    if not path.exists():
        raise DataError(f"cannot read {what} {path}: No such file or directory")
    return text_lines(path, error=DataError, max_bytes=MAX_TRACE_BYTES)


def read_mahimahi(path: Path) -> np.ndarray:
    values = []
    last = 0
    for lineno, line in _lines(path, "Mahimahi trace"):
        try:
            value = int(line)
        except ValueError:
            raise DataError(f"{path}:{lineno}: expected an integer millisecond timestamp, got {line[:40]!r}") from None
        if not 0 <= value <= MAX_MAHIMAHI_MS:
            raise DataError(f"{path}:{lineno}: timestamp must be in [0, {MAX_MAHIMAHI_MS}] ms, got {line[:40]}")
        if value < last:
            raise DataError(f"{path}:{lineno}: timestamps must be non-decreasing, {value} follows {last}")
        values.append(last := value)
    if not values:
        raise DataError(f"{path}: empty Mahimahi trace")
    if values[-1] <= 0:
        raise DataError(f"{path}: the last timestamp (the period) must be > 0")
    return np.array(values, dtype=np.int64)


def read_pensieve(path: Path) -> tuple[np.ndarray, np.ndarray]:
    times: list[float] = []
    rates: list[float] = []
    for lineno, line in _lines(path, "throughput trace"):
        fields = line.split()
        if len(fields) < 2:
            raise DataError(f"{path}:{lineno}: expected `time_s throughput_mbps`, got {line[:40]!r}")
        t, rate = finite_numbers(fields[:2], f"{path}:{lineno}", "`time_s throughput_mbps`", error=DataError)
        if rate < 0:
            raise DataError(f"{path}:{lineno}: throughput must be >= 0 Mbit/s, got {fields[1]}")
        if times and t <= times[-1]:
            raise DataError(f"{path}:{lineno}: times must increase, {fields[0]} follows {times[-1]}")
        times.append(t)
        rates.append(rate)
    if len(times) < 2:
        raise DataError(f"{path}: needs >= 2 rows of `time_s throughput_mbps`, got {len(times)}")
    return np.array(times, dtype=np.float64), np.array(rates, dtype=np.float64)


def _check_capacity(path: Path, mean_mbps: float, scale: float) -> None:
    if not MIN_BANDWIDTH_MBPS <= mean_mbps <= MAX_BANDWIDTH_MBPS:
        raise DataError(
            f"{path}: mean capacity {mean_mbps:.6g} Mbit/s (trace.scale {scale:g}) must be in "
            f"[{format_bound(MIN_BANDWIDTH_MBPS)}, {format_bound(MAX_BANDWIDTH_MBPS)}] Mbit/s"
            + (": every rate is 0, the trace never delivers" if mean_mbps == 0 else "")
        )


def load_trace_curve(config: TraceConfig, base_dir: Path | None = None) -> ServiceCurve:
    path = resolve_input_path(config.path, base_dir)
    if config.format == "mahimahi":
        opportunities = read_mahimahi(path)
        period_s = opportunities[-1] / 1000
        mean_mbps = opportunities.size * MAHIMAHI_OPPORTUNITY_BYTES * 8 / period_s / 1e6 * config.scale
        _check_capacity(path, mean_mbps, config.scale)
        return MahimahiCurve(opportunities, scale=config.scale)
    times, rates = read_pensieve(path)
    spans = np.diff(np.append(times, times[-1] + float(np.median(np.diff(times)))))
    mean_mbps = float(np.sum(rates * spans) / np.sum(spans)) * config.scale
    _check_capacity(path, mean_mbps, config.scale)
    return PiecewiseRateCurve(times, rates, scale=config.scale)
