"""`slamsim vo SEQUENCE_DIR --out trajectory.tum`: the edge frontend alone on a TUM RGB-D or EuRoC ASL stereo
sequence."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # imported where used: the CLI starts without OpenCV
    from simulator.slam.frontend_config import FrontendConfig


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "vo",
        help="run the edge visual odometry on a TUM RGB-D or EuRoC ASL stereo sequence",
        description="Track every frame of SEQUENCE_DIR (real TUM or EuRoC, or rendered) and write the camera "
        "trajectory in TUM format (image timestamps) plus a keyframe list <stem>.keyframes.txt beside it. A folder "
        "with mav0/cam0 and mav0/cam1 is read as rectified stereo pairs (depth from epipolar ORB matching).",
    )
    p.add_argument("sequence_dir", type=Path, help="TUM: rgb.txt, depth.txt, rgb/, depth/; EuRoC: mav0/cam0, mav0/cam1")
    p.add_argument("--out", type=Path, default=Path("trajectory.tum"), help="trajectory file (TUM format)")
    p.add_argument("--max-frames", type=int, default=None, help="stop after this many frames")
    p.add_argument("--n-features", type=int, default=None, help="ORB features per frame")
    p.add_argument("--window", type=int, default=None, help="sliding-window keyframes W")
    p.add_argument("--kf-translation-m", type=float, default=None, help="keyframe translation threshold [m]")
    p.add_argument("--kf-rotation-deg", type=float, default=None, help="keyframe rotation threshold [deg]")
    p.add_argument("--tau-track", type=float, default=None, help="keyframe inlier-ratio threshold")
    p.set_defaults(handler=run)


def _config(args: argparse.Namespace) -> FrontendConfig:
    from pydantic import ValidationError

    from simulator.errors import ConfigError
    from simulator.slam.frontend_config import FrontendConfig

    overrides = {
        "n_features": args.n_features,
        "window_keyframes": args.window,
        "kf_translation_m": args.kf_translation_m,
        "kf_rotation_deg": args.kf_rotation_deg,
        "tau_track": args.tau_track,
    }
    try:
        return FrontendConfig(**{k: v for k, v in overrides.items() if v is not None})
    except ValidationError as exc:
        first = exc.errors()[0]
        raise ConfigError(f"frontend.{'.'.join(str(x) for x in first['loc'])}: {first['msg']}") from exc


def run(args: argparse.Namespace) -> int:
    from simulator.system.sequence_vo import run_vo

    result = run_vo(args.sequence_dir, _config(args), max_frames=args.max_frames)
    kf_path = result.write(args.out)
    s = result.summary()
    print(
        f"{s['frames']} frames, {s['keyframes']} keyframes, {s['lost_frames']} lost frames, "
        f"{s['segments']} segment(s), median {s['median_ms_per_frame']:.1f} ms/frame "
        f"(mean {s['mean_ms_per_frame']:.1f})"
    )
    print(f"trajectory: {args.out}\nkeyframes:  {kf_path}")
    return 0
