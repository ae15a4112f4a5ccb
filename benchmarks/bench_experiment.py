"""Sweep speed: the link-only bandwidth sweep (11 points) and the SLAM bandwidth sweep (11 points,
2 agents, the scenario's 150 s) with -j 2 into fresh folders, each after one warm-up pass (imports, OS
page cache, and for the SLAM sweep the rendered frames and the frontend replay cache).

Run: .venv/bin/pytest benchmarks/bench_experiment.py -m bench -s   (writes results/bench/experiment.json)
The SLAM benchmark is skipped when the world's frames are not cached yet unless SLAMSIM_BENCH_COLD=1
(a cold first pass renders 2 x 1,500 frames and takes minutes).
"""

import json
import os
import shutil
import time
from pathlib import Path

import pytest

from simulator.experiment.sweep import load_sweep
from simulator.experiment.sweep_runner import run_sweep
from simulator.paths import PROJECT_ROOT, cache_dir, results_dir

SWEEPS = PROJECT_ROOT / "scenarios" / "sweeps"
LIMITS_S = {"link_bandwidth": 60.0, "bandwidth": 360.0}  # warm, -j 2 (bandwidth: 150 s points, was 180 s at 60 s)


def _timed_warm_sweep(name: str, tmp: Path) -> dict[str, float]:
    sweep = load_sweep(SWEEPS / f"{name}.yaml")
    run_sweep(sweep, jobs=2, out_dir=tmp / "warmup")  # warms every cache
    shutil.rmtree(tmp / "warmup")
    start = time.perf_counter()
    result = run_sweep(sweep, jobs=2, out_dir=tmp / "timed")
    wall = time.perf_counter() - start
    assert result.executed == len(sweep.points) and result.failed == 0
    return {"points": len(sweep.points), "wall_s": wall, "mean_point_s": float(result.summary["wall_time_s"].mean())}


def _record(name: str, figures: dict[str, float]) -> None:
    out = results_dir() / "bench" / "experiment.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    data = json.loads(out.read_text()) if out.exists() else {}
    data[name] = figures
    out.write_text(json.dumps(data, indent=2) + "\n")
    print(f"\n{name}: {figures}")


@pytest.mark.bench
def test_warm_link_only_bandwidth_sweep_with_two_jobs(tmp_path):
    figures = _timed_warm_sweep("link_bandwidth", tmp_path)
    _record("link_bandwidth", figures)
    assert figures["wall_s"] < LIMITS_S["link_bandwidth"]


@pytest.mark.bench
@pytest.mark.timeout(1800)  # two passes of 11 points at 150 s (about 5 min each on a quiet machine)
def test_warm_slam_bandwidth_sweep_with_two_jobs(tmp_path):
    frames = cache_dir() / "frames"
    if not os.environ.get("SLAMSIM_BENCH_COLD") and not (frames.is_dir() and any(frames.iterdir())):
        pytest.skip("no rendered frames cached (set SLAMSIM_BENCH_COLD=1 to render them first)")
    figures = _timed_warm_sweep("bandwidth", tmp_path)
    _record("bandwidth", figures)
    assert figures["wall_s"] < LIMITS_S["bandwidth"]
