"""Readers of capacity traces: Mahimahi (`mm-link`) and Pensieve (`time_s throughput_mbps`)."""

from pathlib import Path

import numpy as np

from simulator.errors import DataError
from simulator.net.config import TraceConfig
from simulator.net.service_curve import MahimahiCurve, PiecewiseRateCurve, ServiceCurve


def _resolve(path: Path, base_dir: Path | None) -> Path:
    if not path.is_absolute() and base_dir is not None and (base_dir / path).exists():
        return base_dir / path
    return path


def read_mahimahi(path: Path) -> np.ndarray:
    try:
        text = path.read_text()
    except OSError as exc:
        raise DataError(f"cannot read Mahimahi trace {path}: {exc.strerror}") from exc
    values = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line:
            continue
        try:
            values.append(int(line))
        except ValueError:
            raise DataError(f"{path}:{lineno}: expected an integer millisecond timestamp, got {line!r}") from None
    opps = np.array(values, dtype=np.int64)
    if opps.size == 0:
        raise DataError(f"{path}: empty Mahimahi trace")
    if np.any(np.diff(opps) < 0):
        raise DataError(f"{path}: timestamps must be non-decreasing")
    if opps[-1] <= 0:
        raise DataError(f"{path}: the last timestamp (the period) must be > 0")
    return opps


def read_pensieve(path: Path) -> tuple[np.ndarray, np.ndarray]:
    try:
        rows = [line.split() for line in path.read_text().splitlines() if line.strip()]
    except OSError as exc:
        raise DataError(f"cannot read throughput trace {path}: {exc.strerror}") from exc
    try:
        data = np.array([[float(r[0]), float(r[1])] for r in rows], dtype=np.float64)
    except (ValueError, IndexError):
        raise DataError(f"{path}: expected rows of `time_s throughput_mbps`") from None
    if data.shape[0] < 2 or np.any(np.diff(data[:, 0]) <= 0):
        raise DataError(f"{path}: needs >= 2 rows with increasing times")
    return data[:, 0], data[:, 1]


def load_trace_curve(config: TraceConfig, base_dir: Path | None = None) -> ServiceCurve:
    path = _resolve(config.path, base_dir)
    if config.format == "mahimahi":
        return MahimahiCurve(read_mahimahi(path), scale=config.scale)
    times, rates = read_pensieve(path)
    return PiecewiseRateCurve(times, rates, scale=config.scale)
