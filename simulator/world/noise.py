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
    z = np.asarray(depth_m, dtype=np.float32)
    valid = (z >= cfg.min_range_m) & (z <= cfg.max_range_m)  # inf (nothing hit) fails the test
    out = np.where(valid, z, np.float32(0.0))
    if cfg.enabled and cfg.k_per_m > 0.0:
        sigma = out * out
        sigma *= np.float32(cfg.k_per_m)
        sigma *= rng.standard_normal(out.shape, dtype=np.float32)
        out += sigma
        np.maximum(out, np.float32(0.0), out=out)
    return out


def quantize_depth(depth_m: np.ndarray, depth_factor: float) -> np.ndarray:
    """Metres -> 16-bit TUM depth (round(z * factor)); readings beyond the 16-bit range become 0."""
    q = np.asarray(depth_m, dtype=np.float32) * np.float32(depth_factor)
    np.rint(q, out=q)
    q[~(q <= UINT16_MAX)] = 0  # also NaN and inf
    return q.astype(np.uint16)


def noisy_rgb(rgb: np.ndarray, cfg: RgbNoiseConfig, rng: np.random.Generator) -> np.ndarray:
    """Additive Gaussian noise on uint8 colour, clipped; the input is returned untouched when off."""
    if not cfg.enabled or cfg.sigma == 0.0:
        return rgb
    noisy = rgb.astype(np.float32) + rng.standard_normal(rgb.shape, dtype=np.float32) * np.float32(cfg.sigma)
    return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
