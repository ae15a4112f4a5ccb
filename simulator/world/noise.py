"""Sensor models applied to the renderer's ideal images: Kinect-like depth noise, TUM depth
quantization and optional RGB noise. Each frame draws from its own seeded generator."""

from __future__ import annotations

import numpy as np

from simulator.world.config import DepthNoiseConfig, RgbNoiseConfig

UINT16_MAX = 65535


def noisy_depth(depth_m: np.ndarray, cfg: DepthNoiseConfig, rng: np.random.Generator) -> np.ndarray:
    """Ideal metric depth -> sensor depth in metres, 0 where there is no reading.

    The range gate [min_range_m, max_range_m] always applies (it is the sensor's range); Gaussian
    noise with sigma = k_per_m * z^2 is added only when `cfg.enabled`.
    """
    z = np.array(depth_m, dtype=np.float64)
    valid = np.isfinite(z) & (z >= cfg.min_range_m) & (z <= cfg.max_range_m)
    z[~valid] = 0.0
    if cfg.enabled and cfg.k_per_m > 0.0:
        sigma = np.float32(cfg.k_per_m) * np.square(z, dtype=np.float32)
        z += rng.standard_normal(z.shape, dtype=np.float32) * sigma
        z[z < 0.0] = 0.0
    return z


def quantize_depth(depth_m: np.ndarray, depth_factor: float) -> np.ndarray:
    """Metres -> 16-bit TUM depth (round(z * factor)); readings beyond the 16-bit range become 0."""
    q = np.rint(np.asarray(depth_m, dtype=np.float64) * depth_factor)
    q[(q > UINT16_MAX) | ~np.isfinite(q)] = 0
    return q.astype(np.uint16)


def noisy_rgb(rgb: np.ndarray, cfg: RgbNoiseConfig, rng: np.random.Generator) -> np.ndarray:
    """Additive Gaussian noise on uint8 colour, clipped; the input is returned untouched when off."""
    if not cfg.enabled or cfg.sigma == 0.0:
        return rgb
    noisy = rgb.astype(np.float32) + rng.standard_normal(rgb.shape, dtype=np.float32) * np.float32(cfg.sigma)
    return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
