"""ORB descriptor matching: guided (projection + radius) and brute force, both one-to-one."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass
class Matches:
    feature_idx: np.ndarray  # (K,) int64 index into the frame's features
    map_idx: np.ndarray  # (K,) int64 index into the local map points
    distance: np.ndarray  # (K,) int32 Hamming distance [bits]
    pairs_compared: int  # descriptor comparisons made (for the compute-time cost model)

    def __len__(self) -> int:
        return len(self.feature_idx)

    @staticmethod
    def empty(pairs_compared: int = 0) -> Matches:
        z = np.zeros(0, np.int64)
        return Matches(z, z.copy(), np.zeros(0, np.int32), pairs_compared)


def hamming(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise Hamming distance between (K, 32) uint8 descriptor arrays."""
    x = np.ascontiguousarray(a).view(np.uint64) ^ np.ascontiguousarray(b).view(np.uint64)
    return np.bitwise_count(x).sum(axis=1, dtype=np.int32)


def _one_to_one(feat: np.ndarray, mp: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Keep, for every feature, its closest map point (ties: lowest map index)."""
    order = np.lexsort((mp, dist, feat))
    feat, mp, dist = feat[order], mp[order], dist[order]
    first = np.ones(len(feat), bool)
    first[1:] = feat[1:] != feat[:-1]
    return feat[first], mp[first], dist[first]


def radius_pairs(query_uv: np.ndarray, points_uv: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """All (query i, point j) with |query_uv[i] - points_uv[j]| < radius, via a uniform cell grid."""
    if len(query_uv) == 0 or len(points_uv) == 0:
        z = np.zeros(0, np.int64)
        return z, z.copy()
    lo = np.minimum(query_uv.min(axis=0), points_uv.min(axis=0)) - 1.5 * radius  # every cell index >= 1
    pc = np.floor((points_uv - lo) / radius).astype(np.int64)
    qc = np.floor((query_uv - lo) / radius).astype(np.int64)
    ncols = int(max(pc[:, 0].max(), qc[:, 0].max())) + 3
    nrows = int(max(pc[:, 1].max(), qc[:, 1].max())) + 3
    pcell = pc[:, 1] * ncols + pc[:, 0]
    order = np.argsort(pcell, kind="stable")
    cell_start = np.zeros(ncols * nrows + 1, np.int64)
    np.cumsum(np.bincount(pcell, minlength=ncols * nrows), out=cell_start[1:])
    # the 3x3 block of cells around every query at once (the grid has a one-cell margin on every side)
    base = qc[:, 1] * ncols + qc[:, 0]
    offsets = np.array([dy * ncols + dx for dy in (-1, 0, 1) for dx in (-1, 0, 1)], np.int64)
    cells = (base[:, None] + offsets[None, :]).reshape(-1)
    start = cell_start[cells]
    count = cell_start[cells + 1] - start
    total = int(count.sum())
    if total == 0:
        z = np.zeros(0, np.int64)
        return z, z.copy()
    qi = np.repeat(np.repeat(np.arange(len(query_uv)), len(offsets)), count)
    within = np.arange(total) - np.repeat(np.cumsum(count) - count, count)
    pj = order[np.repeat(start, count) + within]
    d2 = np.sum((query_uv[qi] - points_uv[pj]) ** 2, axis=1)
    keep = d2 < radius * radius
    return qi[keep], pj[keep]


def guided_match(
    proj_uv: np.ndarray,
    map_idx: np.ndarray,
    map_desc: np.ndarray,
    feat_uv: np.ndarray,
    feat_desc: np.ndarray,
    radius_px: float,
    max_hamming: int,
    ratio: float,
) -> Matches:
    """Match projected map points (`proj_uv` of map points `map_idx`) to features within `radius_px`.

    A map point takes its closest feature if that distance is <= max_hamming and < ratio x the second
    closest; then every feature keeps only its closest map point.
    """
    qi, fj = radius_pairs(proj_uv, feat_uv.astype(np.float64), radius_px)
    if len(qi) == 0:
        return Matches.empty()
    mp = map_idx[qi]
    # gather descriptors as 4 x uint64 (8x fewer elements to index than 32 x uint8)
    map64 = np.ascontiguousarray(map_desc).view(np.uint64)
    feat64 = np.ascontiguousarray(feat_desc).view(np.uint64)
    dist = np.bitwise_count(map64[mp] ^ feat64[fj]).sum(axis=1, dtype=np.int32)
    # one sort by (query, distance, feature): a unique int64 key is faster than lexsort
    key = (qi * 512 + dist) * (len(feat_uv) + 1) + fj
    order = np.argsort(key)
    qi, fj, mp, dist = qi[order], fj[order], mp[order], dist[order]
    first = np.ones(len(qi), bool)
    first[1:] = qi[1:] != qi[:-1]
    best = np.flatnonzero(first)
    has_second = np.zeros(len(best), bool)
    nxt = best + 1
    in_range = nxt < len(qi)
    has_second[in_range] = qi[nxt[in_range]] == qi[best[in_range]]
    second = np.full(len(best), np.iinfo(np.int32).max, np.int64)
    second[has_second] = dist[nxt[has_second]]
    ok = (dist[best] <= max_hamming) & (dist[best] < ratio * second)
    sel = best[ok]
    f, m, d = _one_to_one(fj[sel], mp[sel], dist[sel])
    return Matches(f, m, d, len(order))


def brute_force_match(feat_desc: np.ndarray, map_desc: np.ndarray, max_hamming: int, ratio: float) -> Matches:
    """Exhaustive Hamming matching of every feature against every map point, Lowe ratio test."""
    n_pairs = len(feat_desc) * len(map_desc)
    if len(feat_desc) == 0 or len(map_desc) < 2:
        return Matches.empty(n_pairs)
    matcher = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=False)
    knn = matcher.knnMatch(feat_desc, map_desc, k=2)
    f, m, d = [], [], []
    for pair in knn:
        if len(pair) < 2:
            continue
        a, b = pair
        if a.distance <= max_hamming and a.distance < ratio * b.distance:
            f.append(a.queryIdx)
            m.append(a.trainIdx)
            d.append(int(a.distance))
    if not f:
        return Matches.empty(n_pairs)
    # one-to-one on the map side too: keep the closest feature per map point
    mp, fe, di = _one_to_one(np.array(m, np.int64), np.array(f, np.int64), np.array(d, np.int32))
    return Matches(fe, mp, di, n_pairs)
