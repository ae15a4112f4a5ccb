"""A sweep fills the caches its points share ahead of them (`executors.warm_caches`): the frames,
frontend replays and vocabulary a point then reads are the entries filled, nothing is computed again;
link-only points have nothing to fill, and a point that cannot run is left to report it itself."""

import logging

import yaml

from simulator.experiment.executors import PointTask, execute_point, warm_caches
from simulator.paths import PROJECT_ROOT

TINY = PROJECT_ROOT / "tests/system/scenarios/tiny_world.yaml"


def entries(root):
    return sorted(p.name for p in root.iterdir() if not p.name.startswith(".")) if root.is_dir() else []


def test_the_first_points_caches_are_filled_ahead_and_the_point_computes_nothing_again(tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv("SLAMSIM_CACHE", str(cache))
    raw = yaml.safe_load(TINY.read_text()) | {"duration_s": 1.5, "drain_s": 5.0}
    task = PointTask(0, raw, str(TINY), str(tmp_path / "runs" / "p0"))
    warm_caches(task)
    frames, frontend = entries(cache / "frames"), entries(cache / "frontend")
    assert len(frames) == 2 and len(frontend) == 2  # both robots' frames and replays
    assert entries(cache / "vocabulary")
    assert not (tmp_path / "runs").exists()  # nothing run
    outcome = execute_point(task)
    assert outcome.status == "completed", outcome.error
    assert (entries(cache / "frames"), entries(cache / "frontend")) == (frames, frontend)
    run = yaml.safe_load((tmp_path / "runs" / "p0" / "run.json").read_text())
    assert [run["metrics"]["agents"][a]["frames_computed_live"] for a in ("0", "1")] == [0, 0]


def test_link_only_points_fill_nothing_and_bad_points_only_log(tmp_path, monkeypatch, caplog):
    monkeypatch.setenv("SLAMSIM_CACHE", str(tmp_path / "cache"))
    link = PointTask(0, {"name": "l", "duration_s": 5, "agents": 2}, str(tmp_path / "s.yaml"), str(tmp_path / "l"))
    warm_caches(link)
    assert not (tmp_path / "cache").exists()
    bad = PointTask(1, {"name": "x", "duration_s": -1}, str(tmp_path / "s.yaml"), str(tmp_path / "x"))
    with caplog.at_level(logging.WARNING, logger="simulator.experiment.executors"):
        warm_caches(bad)  # never raises: the point reports it in its error.json when it runs
    assert "point 1: caches not filled ahead" in caplog.text and "duration_s must be in" in caplog.text
