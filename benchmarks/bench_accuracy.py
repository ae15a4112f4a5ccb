"""Accuracy against two references, scored by evo in one run: the naive frame-to-frame PnP baseline
(benchmarks/naive_pnp.py) and ORB-SLAM3 RGB-D (benchmarks/orbslam3_peer.py, the optional GPL `pyorbslam3`
wheel; reported as blocked if it is not installed).

Run: .venv/bin/pytest benchmarks/bench_accuracy.py -m bench -s   (writes results/bench/accuracy.json)

Sequences: every real one here (../shared/data/tum/*: fr1_rpy_100 and fr1_desk_9, at 30 Hz and subsampled
to 15 and 10 Hz) and the rendered ones of the basic and extended scenes (each agent of
scenarios/basic_2agents.yaml and extended_2agents.yaml, recorded into the frame cache if missing, at their
10 Hz and subsampled to 5 Hz). Per sequence and rate: APE and per-frame RPE (translation, SE(3)-aligned)
of the edge VO, the naive baseline and ORB-SLAM3; the cloud's keyframe trajectory (one agent, every
keyframe delivered, loop closure on) with and without the covisibility edges; the edge's median tracking
time. The targets of issue 15 are checked and printed, not asserted: the benchmark reports.
"""

import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from evo.tools import file_interface

sys.path.insert(0, str(Path(__file__).resolve().parent))  # benchmarks/ is not a package
from naive_pnp import naive_pnp_odometry

from simulator.paths import PROJECT_ROOT, cache_dir, results_dir, shared_data_dir
from simulator.slam.backend import CloudBackend
from simulator.slam.backend_config import BackendConfig
from simulator.slam.frontend_config import FrontendConfig
from simulator.slam.trajectory_eval import ape_rmse, read_groundtruth, rpe_rmse
from simulator.slam.vocabulary import load_dbow2, train_from_images
from simulator.slam.vocabulary_text import write_dbow2_text
from simulator.system.sequence_vo import run_vo
from simulator.world.tum import TumSequence

RGBDSLAM_FR1_RPY_M = 0.0287  # Endres et al. 2012, whole fr1_rpy
ORBSLAM2_FR1_DESK_M = 0.016  # Mur-Artal & Tardos 2017, Table 3, whole fr1_desk (RGB-D)


def rendered_sequences(name: str) -> list[tuple[str, Path]]:
    """Each agent's sequence of scenarios/NAME.yaml, recorded into the frame cache if missing."""
    from simulator.experiment.scenario import load_scenario
    from simulator.world.recording import record_world

    path = PROJECT_ROOT / "scenarios" / f"{name}.yaml"
    scenario = load_scenario(path)
    assert scenario.world is not None
    recorded = record_world(scenario.world, scenario.duration_s, scenario.seed, progress=False, scene_dir=path.parent)
    return [(f"{name}/agent{i}", r.path) for i, r in enumerate(recorded)]


def peer_vocabulary(train_dirs: list[Path]) -> Path:
    """A vocabulary for ORB-SLAM3 trained as `slamsim vocab train` does (every 5th frame), as DBoW2 text."""
    import cv2

    images = []
    for d in train_dirs:
        seq = TumSequence(d)
        images += [cv2.cvtColor(seq[i].rgb, cv2.COLOR_RGB2GRAY) for i in range(0, len(seq), 5)]
    voc, npz, _ = train_from_images(images, k=10, depth=5)
    txt = npz.with_suffix(".txt")
    if not txt.is_file():
        write_dbow2_text(voc, txt)
    return txt


def orbslam3(seq_dir: Path, every: int, vocab: Path, out: Path) -> tuple[np.ndarray, np.ndarray, float] | str:
    """(timestamps, poses, median ms) of ORB-SLAM3 RGB-D, or why it could not run."""
    cmd = [sys.executable, str(Path(__file__).with_name("orbslam3_peer.py")), str(seq_dir), str(out),
           "--vocab", str(vocab), "--every", str(every)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1800, check=False)
    if proc.returncode != 0 or not out.is_file():
        return f"exit {proc.returncode}: {proc.stderr.strip().splitlines()[-1:] or proc.stdout[-200:]}"
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    traj = file_interface.read_tum_trajectory_file(str(out))
    return traj.timestamps, np.array(traj.poses_se3), float(info["median_track_ms"])


def cloud_ape(keyframes, voc, gt, covisibility: bool) -> float | None:
    backend = CloudBackend(BackendConfig(covisibility=covisibility, max_range_m=7.0), voc)
    for kf in keyframes:
        backend.process(kf)
    poses = backend.optimized_poses(keyframes[0].agent_id)
    seqs = sorted(poses)
    return ape_rmse(gt, np.array([poses[s][0] for s in seqs]), np.array([poses[s][1] for s in seqs]))


def rpe_max_on_keyframes(gt, vo) -> tuple[float, float]:
    """Largest per-frame RPE [m] on frames that became keyframes and on the others (the jumps of issue 15)."""
    from evo.core import metrics, sync

    from simulator.slam.trajectory_eval import trajectory

    ref, est = sync.associate_trajectories(gt, trajectory(vo.timestamps_s, vo.poses), max_diff=0.02)
    rpe = metrics.RPE(metrics.PoseRelation.translation_part, delta=1, delta_unit=metrics.Unit.frames)
    rpe.process_data((ref, est))
    errors = np.asarray(rpe.error)  # error i: frames i -> i + 1 of the associated list
    stamps = set(np.round(vo.timestamps_s[vo.keyframe_indices], 6))
    is_kf = np.array([round(t, 6) in stamps for t in est.timestamps[1:]])
    kf, other = errors[is_kf], errors[~is_kf]
    return (float(kf.max()) if len(kf) else 0.0), (float(other.max()) if len(other) else 0.0)


def _ratio(a: float | None, b: float | None) -> float | None:
    return None if a is None or not b else a / b


@pytest.mark.bench
@pytest.mark.timeout(7200)  # rendering the extended scene on a loaded machine alone can take 20 minutes
def test_bench_accuracy(tmp_path):
    try:
        import pyorbslam3  # noqa: F401

        peer_block = None
    except ImportError as exc:
        peer_block = f"blocked: pyorbslam3 not importable ({exc}); pip install -e '.[peer]'"
    real = [(p.name, p) for p in sorted((shared_data_dir() / "tum").iterdir()) if (p / "rgb.txt").is_file()]
    basic = rendered_sequences("basic_2agents")
    vocab = peer_vocabulary([p for _, p in basic]) if peer_block is None else None
    voc = load_dbow2(shared_data_dir() / "vocabulary" / "small_voc.yml.gz")
    rows = []
    for name, path in [*real, *basic]:
        rows += _evaluate(name, path, voc, vocab, peer_block, tmp_path)
    for name, path in rendered_sequences("extended_2agents"):  # rendered last, if not in the cache
        rows += _evaluate(name, path, voc, vocab, peer_block, tmp_path)
    _write(rows, vocab)


def _evaluate(name: str, path: Path, voc, vocab: Path | None, peer_block: str | None, tmp_path: Path) -> list[dict]:
    rows = []
    seq = TumSequence(path)
    gt = read_groundtruth(seq.groundtruth_path)
    native_hz = 1.0 / float(np.median(np.diff(seq.timestamps_s)))
    for every in ((1, 2, 3) if native_hz > 20 else (1, 2)):
        frames = list(range(0, len(seq), every))
        t0 = time.process_time()
        vo = run_vo(path, FrontendConfig(), frame_indices=frames, keep_keyframes=True)
        cpu_ms = (time.process_time() - t0) / len(frames) * 1e3
        naive = naive_pnp_odometry(seq, frames, initial_pose=vo.poses[0])
        row = {
            "sequence": name, "rate_hz": round(native_hz / every, 1), "every": every, "frames": len(frames),
            "edge_ape_m": ape_rmse(gt, vo.timestamps_s, vo.poses),
            "edge_rpe_m": rpe_rmse(gt, vo.timestamps_s, vo.poses),
            "naive_ape_m": ape_rmse(gt, naive.timestamps_s, naive.poses),
            "naive_rpe_m": rpe_rmse(gt, naive.timestamps_s, naive.poses),
            "edge_rpe_max_keyframes_m": rpe_max_on_keyframes(gt, vo)[0],
            "edge_rpe_max_other_frames_m": rpe_max_on_keyframes(gt, vo)[1],
            "edge_lost_frames": vo.n_lost, "keyframes": len(vo.keyframes),
            "edge_median_track_ms": float(np.median(vo.track_ms)),
            "edge_cpu_ms_per_frame_incl_png": cpu_ms,
            "cloud_ape_m": cloud_ape(vo.keyframes, voc, gt, True) if len(vo.keyframes) >= 3 else None,
            "cloud_no_covis_ape_m": cloud_ape(vo.keyframes, voc, gt, False) if len(vo.keyframes) >= 3 else None,
        }
        if peer_block is None:
            assert vocab is not None
            peer = orbslam3(path, every, vocab, tmp_path / f"{name.replace('/', '_')}_{every}.tum")
            if isinstance(peer, str):
                row["orbslam3"] = peer
            else:
                row["orbslam3_ape_m"] = ape_rmse(gt, peer[0], peer[1])
                row["orbslam3_rpe_m"] = rpe_rmse(gt, peer[0], peer[1])
                row["orbslam3_frames_tracked"] = len(peer[0])
                row["orbslam3_median_track_ms"] = peer[2]
        else:
            row["orbslam3"] = peer_block
        row["edge_over_naive_ape"] = _ratio(row["edge_ape_m"], row["naive_ape_m"])
        row["naive_target"] = 0.6 if every == 1 else 0.8
        row["edge_over_orbslam3_ape"] = _ratio(row["edge_ape_m"], row.get("orbslam3_ape_m"))
        row["cloud_over_orbslam3_ape"] = _ratio(row["cloud_ape_m"], row.get("orbslam3_ape_m"))
        rows.append(row)
        print(_line(row), flush=True)
    return rows


def _write(rows: list[dict], vocab: Path | None) -> None:
    report = {
        "cpu_count": os.cpu_count(), "load_average_1min": os.getloadavg()[0],
        "published": {"rgbdslam_fr1_rpy_m": RGBDSLAM_FR1_RPY_M, "orbslam2_fr1_desk_m": ORBSLAM2_FR1_DESK_M},
        "peer_vocabulary": str(vocab) if vocab else None, "rows": rows,
        "edge_median_track_ms_all": statistics.median(r["edge_median_track_ms"] for r in rows),
    }
    out = results_dir() / "bench" / "accuracy.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"load {report['load_average_1min']:.1f}; written to {out}; vocabulary cache {cache_dir()}")
    assert rows


def _fmt(v: object) -> str:
    return f"{v:.4f}" if isinstance(v, float) else "  -   "


def _line(r: dict) -> str:
    ok = r["edge_over_naive_ape"] is not None and r["edge_over_naive_ape"] <= r["naive_target"]
    rpe_ok = r["edge_rpe_m"] is not None and r["naive_rpe_m"] is not None and r["edge_rpe_m"] <= r["naive_rpe_m"]
    return (
        f"{r['sequence']:24s} {r['rate_hz']:5.1f} Hz  APE edge {_fmt(r['edge_ape_m'])} naive {_fmt(r['naive_ape_m'])} "
        f"orb3 {_fmt(r.get('orbslam3_ape_m'))} cloud {_fmt(r['cloud_ape_m'])} (no covis {_fmt(r['cloud_no_covis_ape_m'])})"
        f" | RPE edge {_fmt(r['edge_rpe_m'])} naive {_fmt(r['naive_rpe_m'])} orb3 {_fmt(r.get('orbslam3_rpe_m'))}"
        f" | edge/naive {_fmt(r['edge_over_naive_ape'])} <= {r['naive_target']}: {'ok' if ok else 'MISSED'}"
        f", RPE {'ok' if rpe_ok else 'MISSED'} | track {r['edge_median_track_ms']:.1f} ms"
    )
