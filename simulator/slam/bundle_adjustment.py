"""Bundle adjustment of keyframe poses and map points with RGB-D (virtual stereo) observations.

The residuals are ORB-SLAM's and GTSAM's `GenericStereoFactor3D`'s: an observation with a depth reading is
a stereo point (u_left, u_right, v) of a virtual rig with baseline b, u_right = u_left - bf / z, predicted
from the camera point X_c = R X_w + t as (fx x/z + cx, fx x/z + cx - bf/z, fy y/z + cy); one without depth
keeps (u_left, v) only (GTSAM's `GenericProjectionFactorCal3_S2`). Residuals are whitened by a pixel sigma
and weighted by a Huber kernel (threshold sqrt(chi2) of 3 or 2 dof), as ORB-SLAM's local BA does; after
each round the observations are re-classified by the chi-square test and outliers leave the next round.

Levenberg-Marquardt on the Schur complement: every map point's 3x3 block is eliminated first, which
leaves a 6N x 6N system in the free poses (N is a local window, about ten), so one iteration costs a
few vectorised passes over the observations. Poses are world-to-camera `T_cw` with the left perturbation
T <- Exp(xi) T, xi = [omega, v]; fixed poses (the window's older keyframes, which hold the gauge) take
part only through the points they observe. `tests/slam/test_bundle_adjustment.py` checks the optimum
against GTSAM's Levenberg-Marquardt on the same factors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from simulator.slam.pose import CHI2_MONO, CHI2_STEREO, se3_exp

_LAMBDA_START = 1e-4  # Marquardt damping, relative to the diagonal
_LAMBDA_MAX = 1e8


@dataclass
class BundleProblem:
    T_cw: np.ndarray  # (N, 4, 4) world-to-camera poses
    fixed: np.ndarray  # (N,) bool: poses held constant
    points_w: np.ndarray  # (M, 3) map points
    obs_pose: np.ndarray  # (K,) int: pose of each observation
    obs_point: np.ndarray  # (K,) int: point of each observation
    obs_uv: np.ndarray  # (K, 2) measured (u_left, v) [px]
    obs_u_right: np.ndarray  # (K,) measured u_left - bf / z [px], NaN without a depth reading
    fx: float
    fy: float
    cx: float
    cy: float
    bf: float  # baseline x fx [px m]
    sigma_px: float = 1.0  # keypoint sigma of every observation, unless obs_sigma_px is given
    obs_sigma_px: np.ndarray | None = None  # (K,) per observation [px] (the pyramid level's scale)


@dataclass
class BundleResult:
    T_cw: np.ndarray  # (N, 4, 4)
    points_w: np.ndarray  # (M, 3)
    inliers: np.ndarray  # (K,) bool: chi-square test at the solution
    iterations: int  # LM iterations (accepted and rejected steps) over all rounds
    cost_before: float  # robust cost at the start, all observations
    cost_after: float  # robust cost at the end, over the last round's inliers


class _Observations:
    """Per-observation constants, sorted by point so per-point sums are `np.add.reduceat` runs."""

    def __init__(self, p: BundleProblem, use: np.ndarray) -> None:
        idx = np.flatnonzero(use)
        order = idx[np.argsort(p.obs_point[idx], kind="stable")]
        self.order = order
        self.pose = p.obs_pose[order]
        self.point = p.obs_point[order]
        self.uv = p.obs_uv[order].astype(np.float64)
        self.stereo = np.isfinite(p.obs_u_right[order])
        self.u_right = np.where(self.stereo, p.obs_u_right[order], 0.0)
        self.huber = np.where(self.stereo, math.sqrt(CHI2_STEREO), math.sqrt(CHI2_MONO))
        sigma = p.obs_sigma_px[order] if p.obs_sigma_px is not None else np.full(len(order), p.sigma_px)
        self.inv_sigma = 1.0 / sigma.astype(np.float64)
        self.points_used, self.start = np.unique(self.point, return_index=True)
        self.problem = p
        n = len(p.T_cw)
        # observation pairs of the same point, for the Schur complement, grouped by (pose a, pose b)
        counts = np.diff(np.append(self.start, len(self.point)))
        c = np.repeat(counts, counts)  # size of each observation's group
        first = np.repeat(self.start, counts)  # start of each observation's group
        a = np.repeat(np.arange(len(self.point)), c)
        b = np.repeat(first, c) + np.arange(int(c.sum())) - np.repeat(np.cumsum(c) - c, c)
        block = self.pose[a] * n + self.pose[b]
        o = np.argsort(block, kind="stable")
        self.pair_a, self.pair_b, self.pair_block = a[o], b[o], block[o]
        self.pair_start = np.flatnonzero(np.concatenate(([True], self.pair_block[1:] != self.pair_block[:-1])))
        # dense index of each observation's point among the points used
        self.slot = np.searchsorted(self.points_used, self.point)

    def residuals(self, T_cw: np.ndarray, points_w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(camera points (K, 3), residuals (K, 3) [px], the third 0 for observations without depth)."""
        p = self.problem
        R = T_cw[self.pose, :3, :3]
        Xc = np.einsum("kij,kj->ki", R, points_w[self.point]) + T_cw[self.pose, :3, 3]
        zi = 1.0 / np.maximum(Xc[:, 2], 1e-6)
        u = p.fx * Xc[:, 0] * zi + p.cx
        r = np.empty_like(Xc)
        r[:, 0] = u - self.uv[:, 0]
        r[:, 1] = p.fy * Xc[:, 1] * zi + p.cy - self.uv[:, 1]
        r[:, 2] = np.where(self.stereo, u - p.bf * zi - self.u_right, 0.0)
        return Xc, r

    def whitened(self, r: np.ndarray) -> np.ndarray:
        return np.sqrt(np.einsum("ki,ki->k", r, r)) * self.inv_sigma

    def cost(self, T_cw: np.ndarray, points_w: np.ndarray) -> float:
        return float(huber_cost(self.whitened(self.residuals(T_cw, points_w)[1]), self.huber).sum())


def huber_cost(err: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Huber loss of whitened residual norms: err^2 / 2 inside delta, delta (err - delta / 2) beyond."""
    return np.where(err <= delta, 0.5 * err * err, delta * (err - 0.5 * delta))


def _jacobians(o: _Observations, T_cw: np.ndarray, Xc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """d residual / d pose twist (K, 3, 6) and d residual / d world point (K, 3, 3)."""
    p = o.problem
    x, y, z = Xc[:, 0], Xc[:, 1], np.maximum(Xc[:, 2], 1e-6)
    zi, zi2 = 1.0 / z, 1.0 / (z * z)
    D = np.zeros((len(z), 3, 3))  # d (u, v, u_right) / d X_c
    D[:, 0, 0] = p.fx * zi
    D[:, 0, 2] = -p.fx * x * zi2
    D[:, 1, 1] = p.fy * zi
    D[:, 1, 2] = -p.fy * y * zi2
    D[:, 2, 0] = np.where(o.stereo, p.fx * zi, 0.0)
    D[:, 2, 2] = np.where(o.stereo, -p.fx * x * zi2 + p.bf * zi2, 0.0)
    Jp = np.empty((len(z), 3, 6))
    # d X_c / d omega = -[X_c]x: columns (0, -z, y), (z, 0, -x), (-y, x, 0)
    Jp[:, :, 0] = D[:, :, 2] * Xc[:, 1:2] - D[:, :, 1] * Xc[:, 2:3]
    Jp[:, :, 1] = D[:, :, 0] * Xc[:, 2:3] - D[:, :, 2] * Xc[:, 0:1]
    Jp[:, :, 2] = D[:, :, 1] * Xc[:, 0:1] - D[:, :, 0] * Xc[:, 1:2]
    Jp[:, :, 3:] = D
    Jl = np.einsum("kij,kjl->kil", D, T_cw[o.pose, :3, :3])
    return Jp, Jl


def _step(
    o: _Observations, T_cw: np.ndarray, points_w: np.ndarray, free: np.ndarray, lam: float
) -> tuple[np.ndarray, np.ndarray] | None:
    """One damped Gauss-Newton step (pose twists (N, 6), point updates (M, 3)), or None if singular."""
    n = len(T_cw)
    Xc, r = o.residuals(T_cw, points_w)
    err = o.whitened(r)
    w = np.minimum(1.0, o.huber / np.maximum(err, 1e-12)) * o.inv_sigma * o.inv_sigma
    Jp, Jl = _jacobians(o, T_cw, Xc)
    WJp, WJl = Jp * w[:, None, None], Jl * w[:, None, None]
    Hpp_k = np.einsum("kri,krj->kij", WJp, Jp)
    Hpl_k = np.einsum("kri,krj->kij", WJp, Jl)  # (K, 6, 3)
    gp_k = np.einsum("kri,kr->ki", WJp, r)
    Hll = np.add.reduceat(np.einsum("kri,krj->kij", WJl, Jl), o.start, axis=0)  # (P, 3, 3)
    gl = np.add.reduceat(np.einsum("kri,kr->ki", WJl, r), o.start, axis=0)
    Hll = Hll + lam * Hll * np.eye(3) + 1e-9 * np.eye(3)
    try:
        Hll_inv = np.linalg.inv(Hll)
    except np.linalg.LinAlgError:
        return None
    Y = np.einsum("kij,kjl->kil", Hpl_k, Hll_inv[o.slot])  # (K, 6, 3): H_pl H_ll^-1
    S_flat = np.zeros((n * n, 6, 6))
    if len(o.pair_a):
        C = np.einsum("pij,pkj->pik", Y[o.pair_a], Hpl_k[o.pair_b])
        S_flat[o.pair_block[o.pair_start]] = -np.add.reduceat(C, o.pair_start, axis=0)
    S = S_flat.reshape(n, n, 6, 6)
    Hpp = np.zeros((n, 6, 6))
    np.add.at(Hpp, o.pose, Hpp_k)
    gp = np.zeros((n, 6))
    np.add.at(gp, o.pose, gp_k - np.einsum("kij,kj->ki", Y, gl[o.slot]))
    Hpp = Hpp + lam * Hpp * np.eye(6)
    idx = np.arange(n)
    S[idx, idx] += Hpp
    f = np.flatnonzero(free)
    dx = np.zeros((n, 6))
    if len(f):
        A = S[np.ix_(f, f)].transpose(0, 2, 1, 3).reshape(6 * len(f), 6 * len(f))
        try:
            dx[f] = np.linalg.solve(A + 1e-9 * np.eye(len(A)), -gp[f].reshape(-1)).reshape(-1, 6)
        except np.linalg.LinAlgError:
            return None
    # back-substitution: H_ll dl = -(g_l + H_lp dx)
    rhs = gl + np.add.reduceat(np.einsum("kij,ki->kj", Hpl_k, dx[o.pose]), o.start, axis=0)
    dl = np.zeros_like(points_w)
    dl[o.points_used] = -np.einsum("pij,pj->pi", Hll_inv, rhs)
    return dx, dl


def _apply(T_cw: np.ndarray, points_w: np.ndarray, dx: np.ndarray, dl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    T = T_cw.copy()
    for i in np.flatnonzero(np.abs(dx).sum(axis=1) > 0):
        T[i] = se3_exp(dx[i]) @ T_cw[i]
    return T, points_w + dl


def chi2_inliers(p: BundleProblem, T_cw: np.ndarray, points_w: np.ndarray) -> np.ndarray:
    """Chi-square test (3 dof with depth, 2 without) of every observation, in front of the camera."""
    o = _Observations(p, np.ones(len(p.obs_pose), bool))
    Xc, r = o.residuals(T_cw, points_w)
    chi2 = np.einsum("ki,ki->k", r, r) * o.inv_sigma * o.inv_sigma
    ok = (chi2 < np.where(o.stereo, CHI2_STEREO, CHI2_MONO)) & (Xc[:, 2] > 1e-3)
    out = np.zeros(len(p.obs_pose), bool)
    out[o.order] = ok
    return out


def bundle_adjust(
    problem: BundleProblem, rounds: int = 2, iterations: int = 10, cost_tolerance: float = 1e-6
) -> BundleResult:
    """Robust LM over the free poses and every observed point, `rounds` rounds of at most `iterations`; a round
    stops when an accepted step lowers the cost by less than `cost_tolerance` of it."""
    p = problem
    free = np.asarray(p.fixed, bool) == 0
    T, X = np.array(p.T_cw, np.float64), np.array(p.points_w, np.float64)
    use = np.ones(len(p.obs_pose), bool)
    cost_before = _Observations(p, use).cost(T, X) if len(p.obs_pose) else 0.0
    cost = cost_before
    total = 0
    for _ in range(rounds):
        if use.sum() == 0:
            break
        o = _Observations(p, use)
        cost = o.cost(T, X)
        lam = _LAMBDA_START
        for _ in range(iterations):
            total += 1
            step = _step(o, T, X, free, lam)
            if step is None:
                lam *= 10.0
            else:
                T_new, X_new = _apply(T, X, *step)
                new_cost = o.cost(T_new, X_new)
                if new_cost < cost:
                    done = cost - new_cost < cost_tolerance * cost
                    T, X, cost, lam = T_new, X_new, new_cost, max(lam / 10.0, 1e-12)
                    if done:
                        break
                    continue
                lam *= 10.0
            if lam > _LAMBDA_MAX:
                break
        new_use = chi2_inliers(p, T, X)
        if np.array_equal(new_use, use):
            break
        use = new_use
    return BundleResult(T, X, chi2_inliers(p, T, X), total, cost_before, cost)
