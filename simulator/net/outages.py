"""Outage schedules: fixed windows plus exponential on/off periods (`mm-onoff`), merged and sorted."""

import numpy as np

from simulator.net.config import OutageConfig


def random_on_off_windows(
    mean_on_s: float, mean_off_s: float, horizon_s: float, rng: np.random.Generator
) -> list[tuple[float, float]]:
    """Off windows of an exponential on/off process that starts on, up to `horizon_s`."""
    windows: list[tuple[float, float]] = []
    t = 0.0
    while True:
        t += float(rng.exponential(mean_on_s))
        if t >= horizon_s:
            return windows
        off = float(rng.exponential(mean_off_s))
        windows.append((t, t + off))
        t += off


def merge_windows(windows: list[tuple[float, float]]) -> np.ndarray:
    """The union of possibly overlapping windows as a sorted (n, 2) array of disjoint windows."""
    merged: list[list[float]] = []
    for start, end in sorted(windows):
        if merged and start <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], end)
        else:
            merged.append([start, end])
    return np.array(merged, dtype=np.float64).reshape(-1, 2)


def outage_windows(config: OutageConfig, horizon_s: float, rng: np.random.Generator) -> np.ndarray:
    windows = [(float(a), float(b)) for a, b in config.windows_s]
    if config.random is not None:
        windows += random_on_off_windows(config.random.mean_on_s, config.random.mean_off_s, horizon_s, rng)
    return merge_windows(windows)


def is_off(windows: np.ndarray, t_s: float) -> bool:
    i = int(np.searchsorted(windows[:, 0], t_s, side="right")) - 1
    return i >= 0 and t_s < windows[i, 1]
