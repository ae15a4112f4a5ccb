"""Cloud backend speed at 2,500 keyframes: iSAM2 update, loop query, occupancy update, fused-map rebuild.

Run: .venv/bin/pytest benchmarks/bench_backend.py -m bench -s   (writes results/bench/backend.json)
Figures are medians of wall time and of process CPU time; the targets are checked on CPU time, which a
busy shared machine does not inflate by the time spent waiting for a core.

Input: the 100 real fr1_rpy frames (ORB 1000), re-used as 2,500 keyframes of 3 agents; every re-use flips
8 random bits of each descriptor (seeded) so copies are alike but not identical, as revisits are. The
occupancy update uses the real depth images with the camera mounted level at 0.5 m in a z-up frame.
"""

import json
import os
import statistics
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from simulator.paths import results_dir, shared_data_dir
from simulator.rng import component_rng
from simulator.slam.backend import CloudBackend
from simulator.slam.backend_config import BackendConfig
from simulator.slam.depth_scan import planar_scan
from simulator.slam.fusion import fuse_grids
from simulator.slam.keyframe import Keyframe
from simulator.slam.pose_graph import FactorSpec, PoseGraph, diagonal_information, pose_key
from simulator.slam.vocabulary import orb_descriptors, train_or_load_cached
from simulator.world.tum import TumSequence

N_KEYFRAMES = 2500
N_AGENTS = 3
# camera z forward, x right, y down -> base x forward, y left, z up; 0.5 m above the floor
R_BASE_CAM = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def _now() -> np.ndarray:
    """(wall, process CPU) seconds: CPU time does not count waiting for a core on a shared machine."""
    return np.array([time.perf_counter(), time.process_time()])


def _ms(pairs: list[np.ndarray]) -> dict[str, float]:
    cpu = [float(p[1]) for p in pairs]
    samples = [float(p[0]) for p in pairs]
    return {
        "median_ms": 1e3 * statistics.median(samples),
        "p90_ms": 1e3 * float(np.percentile(samples, 90)),
        "cpu_median_ms": 1e3 * statistics.median(cpu),
        "n": len(samples),
    }


def _perturb(desc: np.ndarray, rng: np.random.Generator, bits: int = 8) -> np.ndarray:
    out = desc.copy()
    rows = np.repeat(np.arange(len(desc)), bits)
    pos = rng.integers(0, 256, size=len(rows))
    out[rows, pos // 8] ^= (1 << (pos % 8)).astype(np.uint8)
    return out


def _planar_pose(x: float, y: float, yaw: float) -> np.ndarray:
    t = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    t[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ R_BASE_CAM
    t[:3, 3] = [x, y, 0.5]
    return t


@pytest.fixture(scope="module")
def source():
    return load_source()


def load_source():
    seq = TumSequence(shared_data_dir() / "tum/fr1_rpy_100")
    frames = []
    for i in range(len(seq)):
        fr = seq[i]
        uv, desc = orb_descriptors(cv2.cvtColor(fr.rgb, cv2.COLOR_RGB2GRAY), 1000)
        frames.append((fr, uv, desc))
    voc, _, _ = train_or_load_cached([f[2] for f in frames], k=10, depth=5, seed=0)
    return seq.intrinsics, frames, voc


def _keyframes(source, n: int, seed: int) -> list[Keyframe]:
    intr, frames, _ = source
    rng = component_rng(seed, "bench", "keyframes")
    out = []
    per_agent = -(-n // N_AGENTS)
    for j in range(n):
        agent, seq = j % N_AGENTS, j // N_AGENTS
        fr, uv, desc = frames[(seq * 7 + agent * 31) % len(frames)]
        a = 2 * np.pi * seq / per_agent
        pose = _planar_pose(4 * np.cos(a) + agent, 4 * np.sin(a), a + np.pi / 2)
        out.append(Keyframe(agent, seq, 0.5 * seq, intr, pose, fr.rgb, fr.depth_m, uv, _perturb(desc, rng)))
    return out


@pytest.mark.bench
def test_bench_backend(source):
    voc = source[2]
    results: dict[str, object] = {
        "keyframes": N_KEYFRAMES,
        "agents": N_AGENTS,
        "vocabulary_words": voc.n_words,
        "load_average_1min_at_start": os.getloadavg()[0],
        "cpus": os.cpu_count(),
    }

    # --- iSAM2: odometry chains of 3 agents plus a robust loop every 25 keyframes -----------------------
    pg = PoseGraph()
    rng = component_rng(0, "bench", "graph")
    per_agent = N_KEYFRAMES // N_AGENTS + 1
    isam_times = []
    for seq in range(per_agent):
        for agent in range(N_AGENTS):
            a = 2 * np.pi * seq / per_agent
            truth = _planar_pose(4 * np.cos(a) + agent, 4 * np.sin(a), a + np.pi / 2)
            key = pose_key(agent, seq)
            if seq == 0:
                pg.add_node(key, truth)
                pg.add_factor(FactorSpec("prior", (key,), truth, diagonal_information(1e-4, 1e-4)))
            else:
                prev = pose_key(agent, seq - 1)
                a0 = 2 * np.pi * (seq - 1) / per_agent
                z = np.linalg.inv(_planar_pose(4 * np.cos(a0) + agent, 4 * np.sin(a0), a0 + np.pi / 2)) @ truth
                z[:3, 3] += rng.normal(0, 0.01, 3)
                pg.add_node(key, pg.pose(prev) @ z)
                pg.add_factor(FactorSpec("odom", (prev, key), z, diagonal_information(0.01, 0.02)))
                if seq % 25 == 0 and seq > 50:
                    old = pose_key(agent, seq - 50)
                    pg.add_factor(
                        FactorSpec(
                            "loop",
                            (old, key),
                            np.linalg.inv(pg.pose(old)) @ pg.pose(prev) @ z,
                            diagonal_information(0.02, 0.05),
                            robust=True,
                        )
                    )
            t0 = _now()
            pg.update()
            isam_times.append(_now() - t0)
    results["isam2_update"] = {
        **_ms(isam_times[-500:]),
        "nodes": pg.n_nodes,
        "factors": pg.n_factors,
        "note": "last 500 updates (2,000-2,500 nodes)",
    }
    t0 = _now()
    batch = pg.optimize_batch()
    results["batch_lm_s"], results["batch_lm_cpu_s"] = (float(v) for v in _now() - t0)
    results["batch_lm_iterations"] = batch.iterations

    # --- loop query at 2,500 keyframes in the database ----------------------------------------------------
    cfg = BackendConfig(min_time_gap_s=10.0, min_keyframe_gap=20)
    be = CloudBackend(cfg, voc)
    kfs = _keyframes(source, N_KEYFRAMES, seed=1)
    t0 = _now()
    for k in kfs:
        be.insert(k)
        be.keyframes.mark_in_graph(be.keyframes.get(k.agent_id, k.seq))
    results["insert_ms_per_keyframe"] = 1e3 * float((_now() - t0)[0]) / len(kfs)
    scan_times = []
    for k in kfs[:300]:  # the planar scan alone (part of insert): every depth column, every 2nd row
        t0 = _now()
        planar_scan(k.depth_m, k.intrinsics, k.pose_world_cam, cfg.z_min_m, cfg.z_max_m, cfg.max_range_m,
                    cfg.min_depth_m, cfg.max_depth_m, cfg.scan_row_stride)
        scan_times.append(_now() - t0)
    results["planar_scan"] = _ms(scan_times)
    queries = _keyframes(source, 300, seed=2)[::3]
    q_times, r_times, verified, accepted = [], [], 0, 0
    for n, k in enumerate(queries):
        qk = Keyframe(
            k.agent_id,
            100000 + n,
            1e6 + n,
            k.intrinsics,
            k.pose_world_cam,
            k.rgb,
            k.depth_m,
            k.keypoints_uv,
            k.descriptors,
        )
        be.insert(qk)
        rec = be.keyframes.get(qk.agent_id, qk.seq)
        t0 = _now()
        mask = be.detector.candidate_mask(rec)
        be.bow_db.query(rec.bow, allowed=mask)
        r_times.append(_now() - t0)
        t0 = _now()
        out = be.detector.query(rec)
        q_times.append(_now() - t0)
        verified += out.work.candidates_verified
        accepted += sum(r.accepted for r in out.results)
    results["loop_query"] = {
        **_ms(q_times),
        "retrieval_only": _ms(r_times),
        "database": len(be.keyframes),
        "candidates_verified_per_query": verified / len(queries),
        "accepted_per_query": accepted / len(queries),
    }

    # --- occupancy update per keyframe (default config: a ray per depth column, band 0.05-1.5 m, range 4 m) -
    occ_times, cells = [], []
    recs = [be.keyframes.get(k.agent_id, k.seq) for k in kfs[:300]]
    for rec in recs:
        t0 = _now()
        cells.append(be._integrate(rec, rec.pose_odom_cam))
        occ_times.append(_now() - t0)
    results["occupancy_update"] = {
        **_ms(occ_times),
        "cells_per_keyframe": float(np.mean(cells)),
        "scan_rays_per_keyframe": float(np.mean([len(r.scan) for r in recs])),
    }

    # --- fused map for 3 agents: Algorithm 1, and a full loop-triggered reconstruction -------------------
    for agent in range(N_AGENTS):
        be.agent_grid(agent).reset()
    for rec in be.keyframes.records[:N_KEYFRAMES]:
        be._integrate(rec, rec.pose_odom_cam)
    grids = [be.agent_grid(a) for a in range(N_AGENTS)]
    t0 = _now()
    reps = 5
    for _ in range(reps):
        fused, _ = fuse_grids(grids, cfg.p_unknown)
    results["fused_map_rebuild"] = {
        "median_ms": 1e3 * float((_now() - t0)[0]) / reps,
        "cells": int(fused.size),
        "agents": N_AGENTS,
    }
    t0 = _now()
    n_re = 0
    for agent in range(N_AGENTS):
        grid = be.agent_grid(agent)
        grid.reset()
        for rec in be.keyframes.records[:N_KEYFRAMES]:
            if rec.agent_id == agent:
                be._integrate(rec, rec.pose_odom_cam)
                n_re += 1
    fuse_grids(grids, cfg.p_unknown)
    results["full_reconstruction_3_agents_s"], results["full_reconstruction_3_agents_cpu_s"] = (
        float(v) for v in _now() - t0
    )
    results["full_reconstruction_keyframes"] = n_re
    results["backend_memory_mb"] = be.memory_bytes() / 1e6

    out = results_dir() / "bench" / "backend.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2))
    print(json.dumps(results, indent=2))
    print(f"wrote {Path(out)}")
    results["load_average_1min_at_end"] = os.getloadavg()[0]
    out.write_text(json.dumps(results, indent=2))
    # Targets on process CPU time: on a shared machine wall time also counts waiting for a core.
    assert results["isam2_update"]["cpu_median_ms"] <= 5.0  # type: ignore[index]
    assert results["loop_query"]["cpu_median_ms"] <= 15.0  # type: ignore[index]
    assert results["occupancy_update"]["cpu_median_ms"] <= 25.0  # type: ignore[index]
