"""What `make figures` renders and replays through the frontend from empty caches, counted from the
sweep files (no rendering): per sweep, the recordings it needs and how many of their frames no earlier
sweep rendered; then the distinct recordings and the distinct frontend replays (frames x settings).

Run: .venv/bin/python benchmarks/figures_frames.py
"""

import json
from pathlib import Path

from simulator.experiment.pipeline import default_sweep_files
from simulator.experiment.scenario import scenario_from_dict
from simulator.experiment.sweep import load_sweep
from simulator.system.config import SourceKind
from simulator.system.slam_run import seeded_frontend_config
from simulator.world.recording import make_jobs
from simulator.world.scene_spec import load_scene


def main() -> None:
    frames: dict[str, tuple[int, str, str]] = {}  # recording key -> (frames, camera, scene)
    replays: dict[tuple[str, str], int] = {}
    rendered: set[str] = set()
    for file in default_sweep_files():
        sweep = load_sweep(file)
        keys: set[str] = set()
        for point in sweep.points:
            scenario = scenario_from_dict(point.raw, str(point.scenario_file))
            if scenario.source is not SourceKind.WORLD or scenario.world is None:
                continue
            scene = load_scene(scenario.world.scene, Path(point.scenario_file).parent)
            jobs = make_jobs(scenario.world, scene, scenario.duration_s, scenario.seed)
            frontend = json.dumps(seeded_frontend_config(scenario).model_dump(mode="json"), sort_keys=True)
            for agent in range(scenario.agents):
                job = jobs[agent % len(jobs)]
                camera = f"{job.camera.width}x{job.camera.height} {job.camera.type.value}"
                frames[job.key] = (job.n_frames, camera, scenario.world.scene)
                replays[(job.key, frontend)] = job.n_frames
                keys.add(job.key)
        if keys:
            new = keys - rendered
            rendered |= keys
            print(f"{sweep.name:18s} {len(keys)} recordings, {len(new)} new: {sum(frames[k][0] for k in new)} frames")
    print(f"{len(frames)} distinct recordings, {sum(n for n, _, _ in frames.values())} frames:")
    for n, camera, scene in sorted(frames.values()):
        print(f"  {n:5d} frames {camera} {scene}")
    print(f"{len(replays)} distinct frontend replays, {sum(replays.values())} frames")


if __name__ == "__main__":
    main()
