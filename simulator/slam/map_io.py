"""Occupancy maps as ROS map_server files (image + YAML) and a PNG coloured like the paper's figures.

Reading follows map_server / Nav2 `loadMapFromFile`: a pixel's shade is the mean of its colour channels
(and of 255 - alpha when the image has alpha, in trinary mode), p = (255 - mean) / 255 unless `negate`;
p > occupied_thresh -> 100, p < free_thresh -> 0, else -1 (trinary) or a scaled value (scale). Row 0 of
the decoded grid is the bottom image row. Writing follows map_saver's trinary output: 0 = occupied (black),
254 = free (white), 205 = unknown.
"""

import logging
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import yaml

from simulator.errors import DataError
from simulator.input_files import read_yaml

logger = logging.getLogger(__name__)

OCCUPIED, FREE, UNKNOWN = 100, 0, -1
PGM_OCCUPIED, PGM_FREE, PGM_UNKNOWN = 0, 254, 205
# Probability -> trinary when a map is saved: map_saver's thresholds (Nav2 free_thresh_default 0.25,
# occupied_thresh_default 0.65). The YAML keeps the loader's 0.196 / 0.65 (as ROS map_saver writes it),
# which decodes the saved 0 / 254 / 205 pixels back to the same trinary cells.
SAVE_OCCUPIED_ABOVE, SAVE_FREE_BELOW = 0.65, 0.25
# The paper's figures: white free, green unknown, black occupied (RGB).
PNG_FREE, PNG_UNKNOWN, PNG_OCCUPIED = (255, 255, 255), (0, 160, 0), (0, 0, 0)


@dataclass
class MapInfo:
    """The map_server YAML fields (origin = pose [x, y, yaw] of the lower-left pixel)."""

    resolution_m: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    occupied_thresh: float = 0.65
    free_thresh: float = 0.196
    negate: bool = False
    mode: str = "trinary"


@dataclass
class OccupancyMap:
    """A decoded map: int8 data (rows = y, row 0 = bottom) with 100 / 0 / -1 (or 0..100 in scale mode)."""

    data: np.ndarray
    info: MapInfo


def probability_to_trinary(
    prob: np.ndarray, occupied_above: float, free_below: float, p_unknown: float = -1.0
) -> np.ndarray:
    """Probabilities (with `p_unknown` sentinels) -> int8 100 / 0 / -1 by the given thresholds."""
    out = np.full(prob.shape, UNKNOWN, dtype=np.int8)
    known = prob != p_unknown
    out[known & (prob > occupied_above)] = OCCUPIED
    out[known & (prob < free_below)] = FREE
    return out


def _decode_pixels(img: np.ndarray, info: MapInfo) -> np.ndarray:
    """Image (rows top-down, grey or BGR[A]) -> int8 grid rows top-down."""
    if img.dtype != np.uint8:
        raise DataError(f"map image must be 8-bit, got {img.dtype}")
    if img.ndim == 2:
        channels = img[..., None].astype(np.float64)
        alpha = None
    else:
        channels = img[..., :3].astype(np.float64)
        alpha = img[..., 3].astype(np.float64) if img.shape[2] == 4 else None
        if alpha is not None and info.mode == "trinary":
            channels = np.concatenate([channels, (255.0 - alpha)[..., None]], axis=2)
    shade = channels.mean(axis=2) / 255.0
    occ = shade if info.negate else 1.0 - shade
    out = np.full(shade.shape, UNKNOWN, dtype=np.int8)
    occupied = occ > info.occupied_thresh
    free = occ < info.free_thresh
    out[occupied] = OCCUPIED
    out[free] = FREE
    if info.mode == "scale":
        mid = ~occupied & ~free
        if alpha is not None:
            mid &= alpha > 0
        scaled = 99.0 * (occ - info.free_thresh) / (info.occupied_thresh - info.free_thresh)
        out[mid] = np.rint(scaled[mid]).astype(np.int8)
    elif info.mode != "trinary":
        raise DataError(f"map mode {info.mode!r} not supported (trinary, scale)")
    return out


def read_map(yaml_path: str | Path) -> OccupancyMap:
    """Load a map_server map (YAML naming a PGM/PNG image relative to itself)."""
    yaml_path = Path(yaml_path)
    meta = read_yaml(yaml_path, error=DataError)  # bounded, UTF-8, finite numbers (simulator.input_files)
    if not isinstance(meta, dict):
        raise DataError(f"{yaml_path}: map YAML must be a mapping")
    for key in ("image", "resolution", "origin", "occupied_thresh", "free_thresh"):
        if key not in meta:
            raise DataError(f"{yaml_path}: missing key {key!r}")
    origin = meta["origin"]
    if not (isinstance(origin, list) and len(origin) == 3):
        raise DataError(f"{yaml_path}: origin must be [x, y, yaw], got {origin!r}")
    info = MapInfo(
        resolution_m=float(meta["resolution"]),
        origin=(float(origin[0]), float(origin[1]), float(origin[2])),
        occupied_thresh=float(meta["occupied_thresh"]),
        free_thresh=float(meta["free_thresh"]),
        negate=bool(int(meta.get("negate", 0))),
        mode=str(meta.get("mode", "trinary")),
    )
    image_path = Path(meta["image"])
    if not image_path.is_absolute():
        image_path = yaml_path.parent / image_path
    img = cv2.imread(str(image_path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DataError(f"{yaml_path}: cannot read map image {image_path}")
    grid = _decode_pixels(img, info)
    return OccupancyMap(data=np.ascontiguousarray(grid[::-1]), info=info)


def write_map(stem: str | Path, grid: OccupancyMap, png: bool = True) -> tuple[Path, Path]:
    """Write `stem.pgm` + `stem.yaml` (map_saver trinary) and, if `png`, `stem.png` in the paper's
    colours. Returns (pgm, yaml) paths. Reading them back gives the same trinary data."""
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    data = grid.data[::-1]  # image row 0 = top = highest y
    pgm = np.full(data.shape, PGM_UNKNOWN, dtype=np.uint8)
    pgm[data == OCCUPIED] = PGM_OCCUPIED
    pgm[data == FREE] = PGM_FREE
    pgm_path = stem.with_suffix(".pgm")
    yaml_path = stem.with_suffix(".yaml")
    if not cv2.imwrite(str(pgm_path), pgm):
        raise DataError(f"cannot write {pgm_path}")
    info = grid.info
    meta = {
        "image": pgm_path.name,
        "mode": "trinary",
        "resolution": float(info.resolution_m),
        "origin": [float(v) for v in info.origin],
        "negate": 0,
        "occupied_thresh": float(info.occupied_thresh),
        "free_thresh": float(info.free_thresh),
    }
    yaml_path.write_text(yaml.safe_dump(meta, sort_keys=False))
    if png:
        rgb = np.empty((*data.shape, 3), dtype=np.uint8)
        rgb[:] = PNG_UNKNOWN
        rgb[data == FREE] = PNG_FREE
        rgb[data == OCCUPIED] = PNG_OCCUPIED
        cv2.imwrite(str(stem.with_suffix(".png")), rgb[..., ::-1])
    logger.debug("wrote map %s (%d x %d)", pgm_path, data.shape[1], data.shape[0])
    return pgm_path, yaml_path


def map_from_probability(
    prob: np.ndarray,
    resolution_m: float,
    origin_xy: tuple[float, float],
    p_unknown: float = -1.0,
    occupied_above: float = SAVE_OCCUPIED_ABOVE,
    free_below: float = SAVE_FREE_BELOW,
) -> OccupancyMap:
    """A fused or per-agent probability grid (row 0 = lowest y) as a trinary map (map_saver's thresholds)."""
    info = MapInfo(resolution_m, (float(origin_xy[0]), float(origin_xy[1]), 0.0))
    return OccupancyMap(probability_to_trinary(prob, occupied_above, free_below, p_unknown), info)
