"""Rendered stereo against RGB-D on the same route (issue 19: the stereo frontend's APE within 1.5x the
RGB-D frontend's), and what each part of the stereo depth contributes, measured on the rendered route and on
the real EuRoC V1_01 clip.

Run: .venv/bin/pytest benchmarks/bench_stereo.py -m bench -s   (writes results/bench/stereo.json; about 5 min of
CPU once the frames are cached). BENCH_STEREO_DURATION_S=60 runs the first 60 s of the route instead
(writes stereo_60s.json).

The route: scenarios/basic_stereo.yaml, one full lap of the basic scene's corridor ring (150 s at 10 Hz,
basic_2agents' lead route), agent 0 with the 640x480 RGB-D camera (the same frames as basic_2agents'
agent 0), agent 1 with EuRoC's stereo rig (752x480 grey, 0.110 m), both recorded into the frame cache if
missing (about 25 min of rendering on 2 cores for the stereo pairs; `slamsim record` shares them). Each
frontend runs alone over its frames (`run_vo`, the scenario's frontend settings) and is scored by evo
against the ground truth in its own frame (SE(3)-aligned APE). Variants of the stereo depth, one change at a
time from ORB-SLAM2's matching: the sub-pixel step (the SAD parabola or the interpolated least squares) and
the depth cut (40 baselines, ORB-SLAM2's close/far threshold, or the frontend's whole depth range).
"""

import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))  # benchmarks/ is not a package
from simulator.experiment.scenario import load_scenario
from simulator.paths import PROJECT_ROOT, shared_data_dir
from simulator.slam.stereo import StereoMatchConfig, Subpixel
from simulator.slam.trajectory_eval import ape_rmse, trajectory
from simulator.system.sequence_vo import run_vo
from simulator.world.recording import record_world
from simulator.world.sequences import open_sequence, sequence_groundtruth

TARGET_RATIO = 1.5  # issue 19: stereo APE at most 1.5x the RGB-D frontend's on the same route
VARIANTS = {  # the default first: the one the target is asserted on
    "default": StereoMatchConfig(),
    "orbslam2 (SAD parabola, 40 b)": StereoMatchConfig(subpixel=Subpixel.SAD_PARABOLA, max_depth_baselines=40.0),
    "SAD parabola, whole range": StereoMatchConfig(subpixel=Subpixel.SAD_PARABOLA),
    "interpolated SSD, 40 b": StereoMatchConfig(subpixel=Subpixel.INTERPOLATED_SSD, max_depth_baselines=40.0),
}


def scored(sequence_dir: Path, frontend_config, stereo_match: StereoMatchConfig | None = None) -> dict:
    vo = run_vo(sequence_dir, frontend_config, stereo_match=stereo_match)
    gt = sequence_groundtruth(open_sequence(sequence_dir))
    assert gt is not None
    ape = ape_rmse(trajectory(gt.timestamps_s, gt.poses), vo.timestamps_s, gt.estimate_in_frame(vo.poses))
    assert ape is not None
    return {"ape_m": round(ape, 5), **vo.summary()}


@pytest.mark.bench
@pytest.mark.timeout(7200)  # rendering the stereo pairs alone takes 20 min or more on a loaded machine
def test_rendered_stereo_against_rgbd_on_the_same_route(bench_report):
    path = PROJECT_ROOT / "scenarios" / "basic_stereo.yaml"
    scenario = load_scenario(path)
    assert scenario.world is not None
    duration_s = float(os.environ.get("BENCH_STEREO_DURATION_S", scenario.duration_s))
    rgbd_rec, stereo_rec = record_world(scenario.world, duration_s, scenario.seed, progress=False,
                                        scene_dir=path.parent)
    rgbd_dir, stereo_dir = rgbd_rec.path, stereo_rec.path
    frontend = scenario.frontend
    rgbd = scored(rgbd_dir, frontend)
    clip = shared_data_dir() / "euroc" / "V1_01_micro"
    figures: dict = {"route": "scenarios/basic_stereo.yaml", "duration_s": duration_s, "rgbd": rgbd, "stereo": {}, "euroc_v101_clip": {}}
    name = "stereo" if duration_s == scenario.duration_s else f"stereo_{duration_s:.0f}s"
    for variant, match in VARIANTS.items():
        stereo = scored(stereo_dir, frontend, match)
        stereo["vs_rgbd"] = round(stereo["ape_m"] / rgbd["ape_m"], 2)
        figures["stereo"][variant] = stereo
        figures["euroc_v101_clip"][variant] = scored(clip, frontend, match) if clip.is_dir() else None
        assert stereo["lost_frames"] == 0
        if variant == "default":  # the target is checked and reported, not asserted (as bench_accuracy)
            figures["target_met"] = stereo["vs_rgbd"] <= TARGET_RATIO
        bench_report(name, figures)  # after each variant: the figures so far
