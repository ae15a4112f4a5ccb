"""ORB-SLAM3 in RGB-D mode as the accuracy benchmark's peer (the `pyorbslam3` wheel, GPL: an optional bench
dependency, never imported by `simulator`). Run as its own process, so a crash of the C++ code cannot take
the benchmark down and its threads do not share the interpreter:

    python benchmarks/orbslam3_peer.py SEQUENCE_DIR OUT.tum --vocab VOC.txt [--every N] [--max-frames N]

The real ORBvoc.txt cannot be downloaded here: the vocabulary is one trained with `slamsim vocab train ...
--out VOC.txt` (DBoW2 text). The settings follow ORB-SLAM3's Examples/RGB-D/TUM1.yaml (1000 ORB features,
8 levels, scale 1.2, FAST 20/7), with the sequence's own camera: intrinsics, distortion (fr1) and a depth in
metres (DepthMapFactor 1). ORB-SLAM3 has no rolling-shutter model. Writes the full-frame trajectory (TUM
format, lost frames left out by ORB-SLAM3 itself) and prints a JSON line with the frame count and the
median tracking time.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SETTINGS = """%YAML:1.0
File.version: "1.0"
Camera.type: "PinHole"
Camera1.fx: {fx}
Camera1.fy: {fy}
Camera1.cx: {cx}
Camera1.cy: {cy}
Camera1.k1: {k1}
Camera1.k2: {k2}
Camera1.p1: {p1}
Camera1.p2: {p2}
Camera1.k3: {k3}
Camera.width: {width}
Camera.height: {height}
Camera.fps: {fps}
Camera.RGB: 1
Stereo.ThDepth: 40.0
Stereo.b: 0.07732
RGBD.DepthMapFactor: 1.0
ORBextractor.nFeatures: 1000
ORBextractor.scaleFactor: 1.2
ORBextractor.nLevels: 8
ORBextractor.iniThFAST: 20
ORBextractor.minThFAST: 7
Viewer.KeyFrameSize: 0.05
Viewer.KeyFrameLineWidth: 1.0
Viewer.GraphLineWidth: 0.9
Viewer.PointSize: 2.0
Viewer.CameraSize: 0.08
Viewer.CameraLineWidth: 3.0
Viewer.ViewpointX: 0.0
Viewer.ViewpointY: -0.7
Viewer.ViewpointZ: -1.8
Viewer.ViewpointF: 500.0
"""


def settings_text(seq, fps: float) -> str:
    d = np.zeros(5) if seq.distortion is None else np.resize(np.asarray(seq.distortion, float), 5)
    i = seq.intrinsics
    return SETTINGS.format(
        fx=i.fx, fy=i.fy, cx=i.cx, cy=i.cy, k1=d[0], k2=d[1], p1=d[2], p2=d[3], k3=d[4],
        width=i.width, height=i.height, fps=round(fps),
    )


def main(argv: list[str] | None = None) -> int:
    import pyorbslam3

    from simulator.world.tum import TumSequence

    p = argparse.ArgumentParser()
    p.add_argument("sequence", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--vocab", type=Path, required=True)
    p.add_argument("--every", type=int, default=1)
    p.add_argument("--max-frames", type=int, default=None)
    args = p.parse_args(argv)
    seq = TumSequence(args.sequence)
    idx = list(range(0, len(seq), args.every))[: args.max_frames]
    stamps = seq.timestamps_s[idx]
    fps = 1.0 / float(np.median(np.diff(stamps))) if len(stamps) > 1 else 30.0
    with tempfile.TemporaryDirectory() as tmp:
        settings = Path(tmp) / "settings.yaml"
        settings.write_text(settings_text(seq, fps))
        slam = pyorbslam3.Slam(args.vocab, settings, pyorbslam3.Sensor.RGBD, use_viewer=False)
        track_ms = []
        for i in idx:
            f = seq[i]
            t0 = time.perf_counter()
            slam.track_rgbd(np.ascontiguousarray(f.rgb), np.ascontiguousarray(f.depth_m, np.float32), f.timestamp_s)
            track_ms.append((time.perf_counter() - t0) * 1e3)
        slam.shutdown()
        args.out.parent.mkdir(parents=True, exist_ok=True)
        slam.save_trajectory_tum(str(args.out))
    print(json.dumps({"frames": len(idx), "median_track_ms": float(np.median(track_ms))}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
