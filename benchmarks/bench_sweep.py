"""The warm 11-point SLAM bandwidth sweep (`slamsim sweep scenarios/sweeps/bandwidth.yaml -j 2`), every
point run afresh on warm frame and replay caches. Nothing is skipped there, so every point must be
served by the whole-sequence replay (the frontend never runs). With SLAMSIM_BASELINE_TREE naming a
checkout of other code (e.g. `git worktree add /tmp/base main`), that code's sweep is timed in
interleaved turns with this one, so both see the same machine load; the ratio is reported."""

import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import pytest

from simulator.paths import PROJECT_ROOT

SWEEP = "scenarios/sweeps/bandwidth.yaml"


def _sweep_s(tree: Path, out: Path) -> float:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "simulator", "sweep", str(tree / SWEEP), "-j", "2", "--out", str(out)],
                   check=True, cwd=tree, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - started


@pytest.mark.bench
@pytest.mark.timeout(7200)  # 2 x 11 points, twice with a baseline tree
def test_warm_bandwidth_sweep(bench_report, tmp_path):
    baseline = os.environ.get("SLAMSIM_BASELINE_TREE")
    trees = {"this": PROJECT_ROOT} | ({"baseline": Path(baseline)} if baseline else {})
    for name, tree in trees.items():
        _sweep_s(tree, tmp_path / f"warmup-{name}")  # renders and replays, if missing
    walls: dict[str, list[float]] = {name: [] for name in trees}
    for turn in range(2):
        for name, tree in trees.items():
            walls[name].append(_sweep_s(tree, tmp_path / f"{name}-{turn}"))
    figures = {f"{name}_wall_s": statistics.median(w) for name, w in walls.items()}
    figures |= {"runs": walls, "loadavg": list(os.getloadavg()), "target_ratio": 1.2}
    if baseline:
        figures["ratio"] = figures["this_wall_s"] / figures["baseline_wall_s"]
    bench_report("bandwidth_sweep", figures)
