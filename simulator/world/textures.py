"""Seeded procedural textures rich in corners (for ORB) and unique per surface (for bag-of-words).

A blank wall gives visual odometry nothing to track, and a repeated pattern makes every place look
alike, so each texture is drawn from its own generator: rectangles, blobs, polygons and text-like bar
rows on a mottled base colour. Textures are PNG files cached under `cache_dir()/textures/`, named by
a hash of what defines them, written atomically so parallel renderer processes may share them.
"""

from __future__ import annotations

import hashlib
import logging
import os
import tempfile
from enum import StrEnum
from pathlib import Path

import cv2
import numpy as np

from simulator.paths import cache_dir
from simulator.rng import component_rng

log = logging.getLogger(__name__)

TEXTURE_VERSION = 1  # bump when the drawing code changes: it is part of every texture's file name


class TextureStyle(StrEnum):
    WALL = "wall"  # mottled paint with posters, tiles and signs
    FLOOR = "floor"  # tiled floor with scuffs and marks
    POSTER = "poster"  # display-board face: white with bold shapes and text lines
    OBJECT = "object"  # obstacles: bold colour blocks and stripes


def texture_path(style: TextureStyle, width_px: int, height_px: int, seed: int, px_per_m: float) -> Path:
    """The cache file of a texture, generating it on first use."""
    ident = f"v{TEXTURE_VERSION}-{style.value}-{width_px}x{height_px}-{seed}-{px_per_m:.3f}"
    digest = hashlib.sha256(ident.encode()).hexdigest()[:20]
    path = cache_dir() / "textures" / f"{style.value}-{digest}.png"
    if not path.is_file():
        image = make_texture(style, width_px, height_px, seed, px_per_m)
        _write_atomic(path, image)
        log.debug("texture %s (%dx%d) generated", path.name, width_px, height_px)
    return path


def _write_atomic(path: Path, image: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    ok, buf = cv2.imencode(".png", image)
    if not ok:
        raise OSError(f"cannot encode texture {path}")
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(buf.tobytes())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def make_texture(style: TextureStyle, width_px: int, height_px: int, seed: int, px_per_m: float) -> np.ndarray:
    """A BGR uint8 image of the given size; same arguments, same pixels."""
    rng = component_rng(seed, "texture", style.value, width_px, height_px)
    h, w = height_px, width_px
    area_m2 = (w / px_per_m) * (h / px_per_m)
    if style is TextureStyle.FLOOR:
        img = _base(rng, h, w, px_per_m, lightness=(90, 150), mottle=18)
        _tiles(rng, img, px_per_m, tile_m=float(rng.choice([0.4, 0.5, 0.6])))
        _scatter(rng, img, px_per_m, count=int(area_m2 * 6), size_m=(0.03, 0.25), alpha_dark=True)
    elif style is TextureStyle.POSTER:
        img = np.full((h, w, 3), 235, np.uint8)
        _scatter(rng, img, px_per_m, count=max(4, int(area_m2 * 20)), size_m=(0.06, 0.35))
        _text_rows(rng, img, px_per_m, count=max(3, int(area_m2 * 12)))
        cv2.rectangle(img, (0, 0), (w - 1, h - 1), (20, 20, 20), max(2, int(0.03 * px_per_m)))
    elif style is TextureStyle.OBJECT:
        img = _base(rng, h, w, px_per_m, lightness=(60, 200), mottle=25)
        _stripes(rng, img, px_per_m)
        _scatter(rng, img, px_per_m, count=max(6, int(area_m2 * 40)), size_m=(0.04, 0.2))
    else:
        img = _base(rng, h, w, px_per_m, lightness=(120, 210), mottle=22)
        _scatter(rng, img, px_per_m, count=max(6, int(area_m2 * 18)), size_m=(0.05, 0.45))
        _text_rows(rng, img, px_per_m, count=max(2, int(area_m2 * 4)))
        _scatter(rng, img, px_per_m, count=max(6, int(area_m2 * 25)), size_m=(0.02, 0.08))
    return img


def _colour(rng: np.random.Generator, lo: int = 0, hi: int = 256) -> tuple[int, int, int]:
    c = rng.integers(lo, hi, 3)
    return (int(c[0]), int(c[1]), int(c[2]))


def _base(
    rng: np.random.Generator, h: int, w: int, px_per_m: float, lightness: tuple[int, int], mottle: float
) -> np.ndarray:
    """A paint colour with low-frequency brightness variation (bilinear-upsampled noise)."""
    base = rng.integers(lightness[0], lightness[1], 3).astype(np.float32)
    cell = max(2, int(0.5 * px_per_m))
    gh, gw = max(2, h // cell + 2), max(2, w // cell + 2)
    noise = rng.normal(0.0, mottle, (gh, gw)).astype(np.float32)
    field = cv2.resize(noise, (w, h), interpolation=cv2.INTER_LINEAR)
    img = base[None, None, :] + field[:, :, None]
    return np.clip(img, 0, 255).astype(np.uint8)


def _scatter(
    rng: np.random.Generator,
    img: np.ndarray,
    px_per_m: float,
    count: int,
    size_m: tuple[float, float],
    alpha_dark: bool = False,
) -> None:
    """Filled rectangles, ellipses and triangles of random colour, size and place."""
    h, w = img.shape[:2]
    for _ in range(count):
        kind = int(rng.integers(0, 3))
        cx, cy = int(rng.integers(0, w)), int(rng.integers(0, h))
        sx = max(2, int(rng.uniform(*size_m) * px_per_m))
        sy = max(2, int(rng.uniform(*size_m) * px_per_m))
        colour = _colour(rng, 0, 120) if alpha_dark else _colour(rng)
        if kind == 0:
            cv2.rectangle(img, (cx - sx // 2, cy - sy // 2), (cx + sx // 2, cy + sy // 2), colour, -1)
            if rng.random() < 0.4:  # a frame inside the rectangle: more corners
                inner = _colour(rng)
                cv2.rectangle(img, (cx - sx // 4, cy - sy // 4), (cx + sx // 4, cy + sy // 4), inner, -1)
        elif kind == 1:
            angle = float(rng.uniform(0, 180))
            cv2.ellipse(img, (cx, cy), (max(1, sx // 2), max(1, sy // 2)), angle, 0, 360, colour, -1)
        else:
            pts = np.array(
                [[cx + int(rng.integers(-sx, sx + 1)), cy + int(rng.integers(-sy, sy + 1))] for _ in range(3)],
                dtype=np.int32,
            )
            cv2.fillPoly(img, [pts], colour)


def _text_rows(rng: np.random.Generator, img: np.ndarray, px_per_m: float, count: int) -> None:
    """Blocks of short dark bars that read like lines of text on a sign."""
    h, w = img.shape[:2]
    for _ in range(count):
        x0, y0 = int(rng.integers(0, w)), int(rng.integers(0, h))
        line_h = max(2, int(rng.uniform(0.015, 0.05) * px_per_m))
        n_lines = int(rng.integers(2, 7))
        ink = _colour(rng, 0, 90)
        for line in range(n_lines):
            x = x0
            y = y0 + line * line_h * 2
            for _ in range(int(rng.integers(3, 12))):
                word = max(2, int(line_h * rng.uniform(1.0, 4.0)))
                cv2.rectangle(img, (x, y), (x + word, y + line_h), ink, -1)
                x += word + max(1, line_h // 2 + int(rng.integers(0, line_h + 1)))


def _tiles(rng: np.random.Generator, img: np.ndarray, px_per_m: float, tile_m: float) -> None:
    """Grout lines and a few tiles of another shade (a perfectly periodic grid alone would alias)."""
    h, w = img.shape[:2]
    step = max(4, int(tile_m * px_per_m))
    grout = _colour(rng, 30, 80)
    for x in range(0, w, step):
        cv2.line(img, (x, 0), (x, h - 1), grout, 1)
    for y in range(0, h, step):
        cv2.line(img, (0, y), (w - 1, y), grout, 1)
    n_tiles = (w // step + 1) * (h // step + 1)
    for _ in range(n_tiles // 6):
        tx, ty = int(rng.integers(0, w // step + 1)) * step, int(rng.integers(0, h // step + 1)) * step
        cv2.rectangle(img, (tx + 1, ty + 1), (tx + step - 1, ty + step - 1), _colour(rng, 60, 200), -1)


def _stripes(rng: np.random.Generator, img: np.ndarray, px_per_m: float) -> None:
    h, w = img.shape[:2]
    step = max(4, int(rng.uniform(0.08, 0.3) * px_per_m))
    colour = _colour(rng)
    horizontal = bool(rng.integers(0, 2))
    for k in range(0, h if horizontal else w, 2 * step):
        if horizontal:
            cv2.rectangle(img, (0, k), (w - 1, k + step - 1), colour, -1)
        else:
            cv2.rectangle(img, (k, 0), (k + step - 1, h - 1), colour, -1)
