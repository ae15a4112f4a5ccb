"""`slamsim pgo` next to plain GTSAM Levenberg-Marquardt on the standard pose-graph benchmarks.

Run: .venv/bin/pytest benchmarks/bench_pgo.py -m bench -s   (writes results/bench/pgo.json)

For every file in the shared posegraphs/ folder, interleaved A/B, `REPEATS` times each:
- ours: what `slamsim pgo FILE` runs in process (read_g2o, build the PoseGraph, batch LM);
- GTSAM: gtsam.readG2o, the same prior (variance 1e-8 on the first node), LevenbergMarquardtOptimizer
  with the same caps (100 iterations, relative error decrease 1e-5).
Reported: chi² (2 x graph error) and iterations of each, and the median wall and CPU seconds of the whole
run (load + optimise) and of the optimisation alone, with ours / GTSAM ratios. CPU time is the figure to
trust on a shared machine; the 1-minute load average at the start is recorded beside it.

Also per file: the CPU seconds of the iSAM2 rebuild from the batch optimum, which the pose graph now pays
only when the caller continues incrementally (before, every batch paid it).
"""

import os
import statistics
import time

import gtsam
import numpy as np
import pytest

from simulator.paths import shared_data_dir
from simulator.slam.g2o_io import read_g2o
from simulator.slam.pgo import PRIOR_VARIANCE, build_pose_graph, optimize_g2o

FILES = ["intel.g2o", "manhattan.g2o", "city10000.g2o", "sphere2500.g2o", "parking-garage.g2o"]
REPEATS = 3


def _now() -> np.ndarray:
    return np.array([time.perf_counter(), time.process_time()])


def _ours(path) -> dict:
    t0 = _now()
    graph = read_g2o(path)
    result = optimize_g2o(graph)
    total = _now() - t0
    return {
        "chi2": result.chi2,
        "iterations": result.stats.iterations,
        "total": total,
        "optimize_wall_s": result.optimize_s,
    }


def _gtsam(path, is3d: bool) -> dict:
    t0 = _now()
    graph, initial = gtsam.readG2o(str(path), is3d)
    first = min(initial.keys())
    if is3d:
        prior = gtsam.PriorFactorPose3(
            first, initial.atPose3(first), gtsam.noiseModel.Diagonal.Variances(np.full(6, PRIOR_VARIANCE))
        )
    else:
        prior = gtsam.PriorFactorPose2(
            first, initial.atPose2(first), gtsam.noiseModel.Diagonal.Variances(np.full(3, PRIOR_VARIANCE))
        )
    graph.add(prior)
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(100)
    params.setRelativeErrorTol(1e-5)
    t1 = time.perf_counter()
    opt = gtsam.LevenbergMarquardtOptimizer(graph, initial, params)
    result = opt.optimize()
    t2 = time.perf_counter()
    return {
        "chi2": 2.0 * graph.error(result),
        "iterations": int(opt.iterations()),
        "total": _now() - t0,
        "optimize_wall_s": t2 - t1,
    }


def _rebuild_cpu_s(path) -> tuple[float, float]:
    """(batch CPU s, CPU s of the iSAM2 rebuild that a following incremental update pays)."""
    pg = build_pose_graph(read_g2o(path))
    t0 = time.process_time()
    pg.optimize_batch()
    t1 = time.process_time()
    stats = pg.update()
    t2 = time.process_time()
    assert stats.rebuilt
    return t1 - t0, t2 - t1


def _summary(runs: list[dict]) -> dict:
    return {
        "chi2": runs[0]["chi2"],
        "iterations": runs[0]["iterations"],
        "wall_s": statistics.median(float(r["total"][0]) for r in runs),
        "cpu_s": statistics.median(float(r["total"][1]) for r in runs),
        "optimize_wall_s": statistics.median(r["optimize_wall_s"] for r in runs),
    }


@pytest.mark.bench
def test_bench_pgo(bench_report):
    figures: dict[str, object] = {"load_average_1min_at_start": os.getloadavg()[0], "repeats": REPEATS}
    for name in FILES:
        path = shared_data_dir() / "posegraphs" / name
        is3d = read_g2o(path).dim == 3
        ours, theirs = [], []
        for _ in range(REPEATS):  # interleaved, so a change of machine load hits both alike
            ours.append(_ours(path))
            theirs.append(_gtsam(path, is3d))
        a, b = _summary(ours), _summary(theirs)
        assert a["chi2"] == pytest.approx(b["chi2"], rel=1e-6)
        batch_cpu_s, rebuild_cpu_s = _rebuild_cpu_s(path)
        figures[name] = {
            "batch_cpu_s": batch_cpu_s,
            "isam2_rebuild_cpu_s": rebuild_cpu_s,
            "slamsim": a,
            "gtsam": b,
            "ratio_wall": a["wall_s"] / b["wall_s"],
            "ratio_cpu": a["cpu_s"] / b["cpu_s"],
            "ratio_optimize_wall": a["optimize_wall_s"] / b["optimize_wall_s"],
        }
    figures["load_average_1min_at_end"] = os.getloadavg()[0]
    bench_report("pgo", figures)
