"""ORB descriptor matching: guided (projection + radius) and brute force, both one-to-one."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

_NO_DISTANCE = np.iinfo(np.int32).max  # "second-best distance" of a query with one candidate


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
    return hamming_rows(a, np.arange(len(a)), b, np.arange(len(b)))


def hamming_rows(a: np.ndarray, ai: np.ndarray, b: np.ndarray, bi: np.ndarray) -> np.ndarray:
    """Hamming distances between rows a[ai] and b[bi] of (N, 32) uint8 descriptor arrays, as int32."""
    # as 4 x uint64 (8x fewer elements than 32 x uint8); np.take, since row fancy-indexing is slow
    x = np.take(np.ascontiguousarray(a).view(np.uint64), ai, axis=0)
    x ^= np.take(np.ascontiguousarray(b).view(np.uint64), bi, axis=0)
    bits = np.bitwise_count(x)  # (K, 4) uint8, each <= 64
    return bits[:, 0] + bits[:, 1].astype(np.int32) + bits[:, 2] + bits[:, 3]


def _one_to_one(feat: np.ndarray, mp: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Keep, for every feature, its closest map point (ties: lowest map index)."""
    order = np.lexsort((mp, dist, feat))
    feat, mp, dist = feat[order], mp[order], dist[order]
    first = np.ones(len(feat), bool)
    first[1:] = feat[1:] != feat[:-1]
    return feat[first], mp[first], dist[first]


def radius_pairs(query_uv: np.ndarray, points_uv: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """All (query i, point j) with |query_uv[i] - points_uv[j]| < radius, sorted by query, via a cell grid.

    Cells are `radius` wide, so the candidates of a query are the points in the 3x3 cells around it:
    three runs of points, since the cells of a grid row are consecutive in cell order.
    """
    if len(query_uv) == 0 or len(points_uv) == 0:
        z = np.zeros(0, np.int64)
        return z, z.copy()
    # 1-D columns throughout: reductions over and fancy indexing into (N, 2) arrays are several times slower
    qu, qv = np.ascontiguousarray(query_uv[:, 0]), np.ascontiguousarray(query_uv[:, 1])
    pu, pv = np.ascontiguousarray(points_uv[:, 0]), np.ascontiguousarray(points_uv[:, 1])
    u0 = min(qu.min(), pu.min()) - 1.5 * radius  # every cell index >= 1: a one-cell margin on every side
    v0 = min(qv.min(), pv.min()) - 1.5 * radius
    ncols = int((max(qu.max(), pu.max()) - u0) / radius) + 3
    nrows = int((max(qv.max(), pv.max()) - v0) / radius) + 3

    def cell(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.floor((v - v0) / radius).astype(np.int64) * ncols + np.floor((u - u0) / radius).astype(np.int64)

    pcell = cell(pu, pv)
    order = np.argsort(pcell, kind="stable")
    cell_start = np.zeros(ncols * nrows + 1, np.int64)
    np.cumsum(np.bincount(pcell, minlength=ncols * nrows), out=cell_start[1:])
    left = (cell(qu, qv)[:, None] + np.array([-ncols - 1, -1, ncols - 1])).reshape(-1)  # first cell of each row
    start = cell_start[left]
    count = cell_start[left + 3] - start
    total = int(count.sum())
    if total == 0:
        z = np.zeros(0, np.int64)
        return z, z.copy()
    qi = np.repeat(np.arange(len(query_uv)), count.reshape(-1, 3).sum(axis=1))
    # the k-th candidate of run b is order[start[b] + k]: shift every output slot by start - first slot of its run
    pj = np.take(order, np.arange(total) + np.repeat(start - (np.cumsum(count) - count), count))
    du = np.take(qu, qi) - np.take(pu, pj)
    dv = np.take(qv, qi) - np.take(pv, pj)
    keep = np.flatnonzero(du * du + dv * dv < radius * radius)
    return np.take(qi, keep), np.take(pj, keep)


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
    mp = np.take(map_idx, qi)
    dist = hamming_rows(map_desc, mp, feat_desc, fj)
    # per query (pairs are grouped by query): best distance, how often it occurs, second-best distance
    start = np.flatnonzero(np.concatenate(([True], qi[1:] != qi[:-1])))
    size = np.diff(np.append(start, len(qi)))
    best = np.minimum.reduceat(dist, start)
    is_best = dist == np.repeat(best, size)
    n_best = np.add.reduceat(is_best.astype(np.int32), start)
    second = np.minimum.reduceat(np.where(is_best, _NO_DISTANCE, dist), start)
    # a tie for the best fails the ratio test (ratio <= 1), so every accepted query has a unique best
    ok = (best <= max_hamming) & (n_best == 1) & (best < ratio * second)
    sel = np.flatnonzero(is_best & np.repeat(ok, size))
    f, m, d = _one_to_one(fj[sel], mp[sel], dist[sel])
    return Matches(f, m, d, len(qi))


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
