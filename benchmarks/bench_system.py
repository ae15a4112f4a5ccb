"""The full system with warm caches: wall time of the default 60 s 2-agent scenario and its real-time
factor (simulated seconds per wall second). Target: under 30 s wall on this 2-core machine."""

import statistics
import time

import pytest

from simulator.experiment.runner import run_scenario
from simulator.experiment.scenario import load_scenario
from simulator.paths import PROJECT_ROOT


@pytest.mark.bench
def test_warm_basic_2agents_wall_time(bench_report, tmp_path):
    scenario = load_scenario(PROJECT_ROOT / "scenarios/basic_2agents.yaml")
    run_scenario(scenario, out_dir=tmp_path / "warmup")  # fills the frame and replay caches
    walls = []
    for i in range(3):
        start = time.perf_counter()
        result = run_scenario(scenario, out_dir=tmp_path / f"run{i}")
        walls.append(time.perf_counter() - start)
    wall = statistics.median(walls)
    m = result.metrics
    bench_report(
        "system",
        {
            "scenario": scenario.name,
            "simulated_s": scenario.duration_s,
            "wall_s_median": wall,
            "wall_s_runs": walls,
            "real_time_factor": scenario.duration_s / wall,
            "keyframes": m["keyframes_generated"],
            "ape_rmse_cloud_m": m["ape_rmse_cloud_m"],
            "target_wall_s": 30.0,
        },
    )
