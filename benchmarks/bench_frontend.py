"""Edge frontend speed: tracking time per 640x480 frame on fr1_rpy_100, keyframe encode/decode per codec.

Run: .venv/bin/pytest benchmarks/bench_frontend.py -m bench -s   (writes results/bench/frontend.json)

Frames are read from disk before timing; the timed part is `Frontend.track` only (ORB, matching, PnP,
refinement, keyframe creation). The sequence is tracked twice and the second pass is reported (warm
caches). Packets are built from the real keyframes of that run.
"""

import json
import os
import statistics
import time

import numpy as np
import pytest

from simulator.paths import results_dir, shared_data_dir
from simulator.slam.frontend_config import FrontendConfig
from simulator.slam.packet import decode_keyframe, encode_keyframe, raw_size
from simulator.system.sequence_vo import frontend_for_sequence
from simulator.world.tum import TumSequence

CODECS = [("zlib", 6), ("zlib", 1), ("zstd", 3), ("lz4", 0), ("none", 0)]
TARGET_MEDIAN_MS = 20.0


def _stats(ms: list[float]) -> dict[str, float]:
    return {
        "median_ms": statistics.median(ms),
        "mean_ms": statistics.fmean(ms),
        "p90_ms": float(np.percentile(ms, 90)),
        "n": len(ms),
    }


@pytest.mark.bench
def test_bench_frontend():
    seq = TumSequence(shared_data_dir() / "tum" / "fr1_rpy_100")
    frames = [seq[i] for i in range(len(seq))]
    config = FrontendConfig()
    keyframes: list = []
    wall: list[float] = []
    cpu: list[float] = []
    for _ in range(2):  # the second pass is reported
        frontend = frontend_for_sequence(seq, config)
        wall, cpu, keyframes = [], [], []
        for f in frames:
            w0, c0 = time.perf_counter(), time.process_time()
            res = frontend.track(f.rgb, f.depth_m, f.timestamp_s)
            wall.append((time.perf_counter() - w0) * 1e3)
            cpu.append((time.process_time() - c0) * 1e3)
            if res.keyframe is not None:
                keyframes.append(res.keyframe)
    packets = {}
    for codec, level in CODECS:
        depth_encodings = ["float32_m", "uint16_mm"] if codec == "zlib" and level == 6 else ["float32_m"]
        for depth_encoding in depth_encodings:
            enc_ms, dec_ms, sizes = [], [], []
            for kf in keyframes:
                t0 = time.perf_counter()
                data = encode_keyframe(kf, codec=codec, level=level, depth_encoding=depth_encoding)
                t1 = time.perf_counter()
                decode_keyframe(data)
                t2 = time.perf_counter()
                enc_ms.append((t1 - t0) * 1e3)
                dec_ms.append((t2 - t1) * 1e3)
                sizes.append(len(data))
            packets[f"{codec}-{level}-{depth_encoding}"] = {
                "raw_bytes_mean": statistics.fmean(raw_size(k, depth_encoding) for k in keyframes),
                "compressed_bytes_mean": statistics.fmean(sizes),
                "encode": _stats(enc_ms),
                "decode": _stats(dec_ms),
            }
    report = {
        "sequence": "fr1_rpy_100",
        "resolution": [640, 480],
        "n_features": config.n_features,
        "cpu_count": os.cpu_count(),
        "load_average_1min": os.getloadavg()[0],
        "track_wall": _stats(wall),
        "track_cpu": _stats(cpu),
        "target_median_ms": TARGET_MEDIAN_MS,
        "keyframes": len(keyframes),
        "packets": packets,
    }
    out = results_dir() / "bench" / "frontend.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"\nfrontend tracking on fr1_rpy_100 (640x480, {config.n_features} ORB), load {report['load_average_1min']:.1f}")
    print(f"  wall: median {report['track_wall']['median_ms']:.1f} ms, mean {report['track_wall']['mean_ms']:.1f} ms,"
          f" p90 {report['track_wall']['p90_ms']:.1f} ms (target median <= {TARGET_MEDIAN_MS} ms)")
    print(f"  cpu:  median {report['track_cpu']['median_ms']:.1f} ms (all threads)")
    print(f"  keyframes: {len(keyframes)}")
    for name, p in packets.items():
        print(f"  {name:22s} raw {p['raw_bytes_mean'] / 1e6:.3f} MB  packet {p['compressed_bytes_mean'] / 1e6:.3f} MB  "
              f"encode {p['encode']['median_ms']:.1f} ms  decode {p['decode']['median_ms']:.1f} ms")
    print(f"  written to {out}")
    assert len(wall) == len(frames)


@pytest.mark.bench
@pytest.mark.timeout(7200)  # renders the extended scene if it is not cached: beyond pyproject's 600 s when loaded
def test_bench_frontend_depth_masked_frames():
    """Tracking time on the extended scene's north agent (120 s, 1200 frames), split by whether ORB ran
    inside the valid-depth mask (views down corridors whose far end is beyond the sensor's range).
    Renders the sequence into the frame cache first if it is not there (about 2 minutes)."""
    from simulator.experiment.scenario import load_scenario
    from simulator.paths import PROJECT_ROOT
    from simulator.world.recording import record_world

    path = PROJECT_ROOT / "scenarios" / "extended_2agents.yaml"
    scenario = load_scenario(path)
    assert scenario.world is not None
    recorded = record_world(scenario.world, scenario.duration_s, scenario.seed, progress=False, scene_dir=path.parent)
    seq = TumSequence(recorded[1].path)
    frontend = frontend_for_sequence(seq, scenario.frontend)
    masked: list[float] = []
    unmasked: list[float] = []
    for i in range(len(seq)):
        f = seq[i]  # read before timing
        t0 = time.perf_counter()
        res = frontend.track(f.rgb, f.depth_m, f.timestamp_s)
        (masked if res.work.depth_masked_detections else unmasked).append((time.perf_counter() - t0) * 1e3)
    report = {
        "sequence": "extended_2agents agent 1 (north)",
        "frames": len(seq),
        "depth_masked_share": len(masked) / len(seq),
        "track_wall_depth_masked": _stats(masked) if masked else None,
        "track_wall_unmasked": _stats(unmasked) if unmasked else None,
        "load_average_1min": os.getloadavg()[0],
    }
    out = results_dir() / "bench" / "frontend_extended.json"
    out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"\nfrontend on the extended scene, {len(seq)} frames, {len(masked)} depth-masked, load "
          f"{report['load_average_1min']:.1f}")
    for name in ("depth_masked", "unmasked"):
        s = report[f"track_wall_{name}"]
        if s:
            print(f"  {name:13s} median {s['median_ms']:.1f} ms, mean {s['mean_ms']:.1f} ms, p90 {s['p90_ms']:.1f} ms")
    assert masked and unmasked
