"""The full system with warm caches: the default 2-agent scenario, 150 s simulated (`make run` a second time).

Reported: the wall and CPU time of `slamsim run` as a user runs it (a fresh process: imports, checks
of the frame cache, replay, vocabulary, simulation, metrics and files), its real-time factor, and a
breakdown of one in-process run by phase (each phase timed by a wrapper around its function; what
the phases leave is the rest of the simulation: tracking replay, SimPy, the network, metrics, files),
and inside the backend phase the CPU seconds of each backend stage.
Target: 10 s wall on this 2-core machine (state the load: it moves wall time, not CPU time).
"""

import os
import resource
import statistics
import subprocess
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import pytest

import simulator.system.cloud_server as cloud_server
import simulator.system.slam_run as slam_run
from simulator.experiment.runner import run_scenario
from simulator.experiment.scenario import load_scenario
from simulator.paths import PROJECT_ROOT
from simulator.slam.backend import CloudBackend

SCENARIO = PROJECT_ROOT / "scenarios/basic_2agents.yaml"
IMPORTS = "import simulator.cli.main, simulator.experiment.runner, simulator.system.slam_run"

# phase -> (owner, attribute): the function whose calls make the phase
PHASES = {
    "frame_cache_check": (slam_run, "sequence_dirs"),
    "frontend_replays_load": (slam_run, "frontend_replays"),
    "vocabulary": (slam_run, "run_vocabulary"),
    "cloud_decode_packets": (cloud_server, "decode_keyframe"),
    "cloud_backend_process": (CloudBackend, "process"),  # loops, pose graph, maps (insert inside is a no-op)
    "trajectories_and_maps": (slam_run, "write_outputs"),
}


def _timed(function: Callable[..., Any], totals: dict[str, float], phase: str) -> Callable[..., Any]:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            totals[phase] += time.perf_counter() - start

    return wrapper


def _stage_cpu(totals: dict[str, float]) -> Callable[..., Any]:
    """A wrapper of CloudBackend.process that sums each backend stage's CPU seconds (its StageLog)."""
    process = CloudBackend.process

    def wrapper(self: CloudBackend, *args: Any, **kwargs: Any) -> Any:
        report = process(self, *args, **kwargs)
        for stage, run in report.stages.items():
            totals[str(stage)] += run.cpu_s
        return report

    return wrapper


def _cli_run(out: str) -> tuple[float, float]:
    """(wall, CPU) seconds of `python -m simulator run SCENARIO` in a fresh process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "simulator", "run", str(SCENARIO), "--out", out, "--force"],
        check=True,
        capture_output=True,
        cwd=PROJECT_ROOT,
    )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


@pytest.mark.bench
def test_warm_basic_2agents_wall_time(bench_report, tmp_path, monkeypatch):
    scenario = load_scenario(SCENARIO)
    run_scenario(scenario, out_dir=tmp_path / "warmup")  # fills the frame, replay and vocabulary caches
    cli = [_cli_run(str(tmp_path / f"cli{i}")) for i in range(3)]
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", IMPORTS], check=True, cwd=PROJECT_ROOT)
    imports_wall = time.perf_counter() - start

    totals: dict[str, float] = defaultdict(float)
    stages: dict[str, float] = defaultdict(float)
    monkeypatch.setattr(CloudBackend, "process", _stage_cpu(stages))  # wrapped again, as a phase, below
    for phase, (owner, name) in PHASES.items():
        monkeypatch.setattr(owner, name, _timed(getattr(owner, name), totals, phase))
    start, cpu = time.perf_counter(), time.process_time()
    result = run_scenario(scenario, out_dir=tmp_path / "phases")
    in_process_wall, in_process_cpu = time.perf_counter() - start, time.process_time() - cpu
    phases = {phase: round(totals[phase], 3) for phase in PHASES}
    phases["rest_of_run"] = round(in_process_wall - sum(totals.values()), 3)

    wall = statistics.median(w for w, _ in cli)
    m = result.metrics
    bench_report(
        "system",
        {
            "scenario": scenario.name,
            "simulated_s": scenario.duration_s,
            "cli_wall_s_median": wall,
            "cli_wall_s_runs": [round(w, 2) for w, _ in cli],
            "cli_cpu_s_runs": [round(c, 2) for _, c in cli],
            "real_time_factor": scenario.duration_s / wall,
            "imports_wall_s": round(imports_wall, 3),
            "in_process_wall_s": round(in_process_wall, 3),
            "in_process_cpu_s": round(in_process_cpu, 3),
            "phases_wall_s": phases,
            # inside cloud_backend_process: CPU seconds per backend stage (batch_optimization, covisibility, ...)
            "backend_stages_cpu_s": {stage: round(cpu, 3) for stage, cpu in sorted(stages.items())},
            "batch_optimizations": m["batch_optimizations"],
            "incremental_loop_updates": m["incremental_loop_updates"],
            "keyframes": m["keyframes_generated"],
            "ape_rmse_cloud_m": m["ape_rmse_cloud_m"],
            "load_1min": os.getloadavg()[0],
            "target_wall_s": 10.0,
        },
    )
