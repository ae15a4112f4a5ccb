"""World speed: frames rendered per second at 640x480 and 320x240, and the wall time to record the basic
2-agent 120 s scenario at 10 Hz (2,400 frames), which must stay under 3 minutes on a 2-core machine.

Run: .venv/bin/pytest benchmarks/bench_world.py -m bench -s   (writes results/bench/world.json)

Rendering is timed on the first agent's real camera path through the basic scene (ideal RGB-D only,
`RgbdRenderer.render`); the recording is timed end to end (textures, rendering in two processes, depth
noise, PNG encoding, manifests) into an empty temporary cache, so nothing is reused. The machine's load
average is written beside the figures: other work on the same cores slows everything down.
"""

import json
import os
import resource
import shutil
import statistics
import time
from pathlib import Path

import pytest

from simulator.paths import PROJECT_ROOT, results_dir
from simulator.world.recording import camera_poses, record_world
from simulator.world.renderer import RgbdRenderer
from simulator.world.scenario_world import load_world_request
from simulator.world.scene_spec import load_scene

SCENARIO = PROJECT_ROOT / "scenarios" / "basic_2agents.yaml"
RECORD_LIMIT_S = 180.0
REPEATS = 5  # batches per resolution; the median batch is reported
BATCH = 20  # frames per batch


def _write(figures: dict) -> Path:
    path = results_dir() / "bench" / "world.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    data = json.loads(path.read_text()) if path.is_file() else {}
    data.update(figures)
    data["load_average_1m"] = os.getloadavg()[0]
    data["cpus"] = os.cpu_count()
    path.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    return path


@pytest.fixture
def temp_cache(tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv("SLAMSIM_CACHE", str(cache))
    yield cache
    shutil.rmtree(cache, ignore_errors=True)


@pytest.mark.bench
def test_bench_render_fps(temp_cache):
    request = load_world_request(SCENARIO)
    scene = load_scene(request.world.scene)
    figures = {}
    for width, height in ((640, 480), (320, 240)):
        camera = request.world.camera.model_copy(update={"width": width, "height": height})
        _, poses = camera_poses(request.world.robots[0], camera, 1200)
        path = poses[:: len(poses) // (REPEATS * BATCH)][: REPEATS * BATCH]
        with RgbdRenderer(scene, camera.intrinsics(), camera.near_m, camera.far_m) as renderer:
            renderer.render(path[0])  # warm up
            fps, cpu_ms = [], []
            for b in range(REPEATS):
                batch = path[b * BATCH : (b + 1) * BATCH]
                w0, c0 = time.perf_counter(), time.process_time()
                for pose in batch:
                    renderer.render(pose)
                wall, cpu = time.perf_counter() - w0, time.process_time() - c0
                fps.append(len(batch) / wall)
                cpu_ms.append(cpu / len(batch) * 1000.0)
        key = f"render_{width}x{height}"
        figures[f"{key}_fps"] = statistics.median(fps)
        figures[f"{key}_cpu_ms_per_frame"] = statistics.median(cpu_ms)
        print(
            f"\n{key}: {statistics.median(fps):.1f} frames/s (median of {REPEATS} x {BATCH}), "
            f"{statistics.median(cpu_ms):.1f} ms CPU per frame, triangles {renderer.scene.n_triangles}"
        )
    _write(figures)


@pytest.mark.bench
@pytest.mark.timeout(7200)  # always renders (a temporary cache): 177 s at load 4, past pyproject's 600 s when loaded
def test_bench_record_basic_2agents(temp_cache):
    request = load_world_request(SCENARIO)
    children0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    w0, c0 = time.perf_counter(), time.process_time()
    duration_s = 120.0  # the figure: 2 agents x 120 s at 10 Hz = 2,400 frames (the scenario runs 150 s)
    recorded = record_world(request.world, duration_s, request.seed, progress=True, processes=2)
    wall = time.perf_counter() - w0
    parent_cpu = time.process_time() - c0
    children1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    worker_cpu = (children1.ru_utime + children1.ru_stime) - (children0.ru_utime + children0.ru_stime)
    # what the wall time would be with both cores to ourselves: the busier of the two workers sets it
    idle_estimate = parent_cpu + worker_cpu / 2
    frames = sum(r.n_frames for r in recorded)
    size = sum(f.stat().st_size for r in recorded for f in r.path.rglob("*") if f.is_file())
    figures = {
        "record_basic_2agents_wall_s": wall,
        "record_basic_2agents_frames": frames,
        "record_basic_2agents_fps": frames / wall,
        "record_basic_2agents_parent_cpu_s": parent_cpu,
        "record_basic_2agents_worker_cpu_s": worker_cpu,
        "record_basic_2agents_cpu_ms_per_frame": (parent_cpu + worker_cpu) / frames * 1000.0,
        "record_basic_2agents_idle_estimate_s": idle_estimate,
        "record_basic_2agents_mb": size / 1e6,
        "record_basic_2agents_limit_s": RECORD_LIMIT_S,
    }
    path = _write(figures)
    print(
        f"\nrecord basic_2agents: {frames} frames in {wall:.1f} s ({frames / wall:.1f} frames/s, "
        f"{size / 1e6:.0f} MB, load average {os.getloadavg()[0]:.1f}); CPU {worker_cpu:.0f} s in the workers "
        f"+ {parent_cpu:.0f} s here, {idle_estimate:.0f} s expected on 2 idle cores -> {path}"
    )
    assert frames == 2400
    assert wall < RECORD_LIMIT_S, f"recording took {wall:.0f} s, limit {RECORD_LIMIT_S:.0f} s"
