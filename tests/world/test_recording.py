"""Recording: TUM layout, groundtruth that evo reads, determinism, cache reuse and corruption handling."""

import hashlib
import json
import logging
import os
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from evo.tools import file_interface
from scipy.spatial.transform import Rotation

from simulator.world import cache
from simulator.world.config import WorldConfig
from simulator.world.geometry import mount_transform
from simulator.world.recording import camera_poses, record_world
from simulator.world.tum import TumSequence


@pytest.fixture(autouse=True)
def _world_cache(tmp_path_factory, monkeypatch):
    """Frames and textures go to one temporary cache shared by the world tests (not .cache/)."""
    monkeypatch.setenv("SLAMSIM_CACHE", str(tmp_path_factory.getbasetemp() / "world-cache"))


SCENE = {
    "name": "small_room",
    "size_m": [8.0, 8.0],
    "texture_seed": 4,
    "texture_px_per_m": 40,
    "floor_px_per_m": 20,
    "boxes": [{"center_m": [1.5, 1.5], "size_m": [0.8, 0.8, 0.8]}],
    "cylinders": [{"center_m": [-1.5, -1.0], "radius_m": 0.3, "height_m": 1.2}],
    "boards": [{"center_m": [3.2, -1.0], "yaw_deg": 0}],
}


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("scenes") / "small_room.yaml"
    path.write_text(yaml.safe_dump(SCENE))
    return path


def tiny_world(scene_file: Path, **camera) -> WorldConfig:
    return WorldConfig.model_validate(
        {
            "scene": str(scene_file),
            "camera": {"width": 96, "height": 72, "rate_hz": 10.0, **camera},
            "robots": [
                {"waypoints_m": [[-2.0, -2.5], [2.0, -2.5], [2.0, 0.0]], "speed_mps": 0.5},
                {"waypoints_m": [[2.5, 2.5], [-2.0, 2.5]], "speed_mps": 0.5, "turn_rate_dps": 60.0},
            ],
        }
    )


def digest(directory: Path) -> dict[str, str]:
    return {
        p.relative_to(directory).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(directory.rglob("*"))
        if p.is_file()
    }


def test_layout_reader_and_camera(scene_file):
    world = tiny_world(scene_file)
    seqs = record_world(world, duration_s=0.8, seed=3, progress=False, processes=1)
    assert [s.agent_id for s in seqs] == [0, 1] and all(s.n_frames == 8 for s in seqs)
    seq_dir = seqs[0].path
    lines = (seq_dir / "rgb.txt").read_text().splitlines()
    assert [line.startswith("#") for line in lines[:4]] == [True, True, True, False]
    assert lines[3] == "1000.000000 rgb/1000.000000.png" and lines[4] == "1000.100000 rgb/1000.100000.png"
    camera = yaml.safe_load((seq_dir / "camera.yaml").read_text())
    assert set(camera) == {"fx", "fy", "cx", "cy", "width", "height", "depth_factor", "base_T_cam"}
    assert camera["depth_factor"] == 5000.0
    depth = cv2.imread(str(seq_dir / "depth" / "1000.300000.png"), cv2.IMREAD_UNCHANGED)
    assert depth.dtype == np.uint16 and depth.shape == (72, 96) and depth.max() > 0
    sequence = TumSequence(seq_dir)
    assert len(sequence) == 8
    assert sequence.intrinsics == world.camera.intrinsics()
    assert np.allclose(sequence.base_T_cam, mount_transform(0.45, 0.05, 0.0))
    frame = sequence[2]
    assert frame.rgb.shape == (72, 96, 3) and frame.timestamp_s == pytest.approx(1000.2)
    assert frame.depth_m.max() < 8.0 + 0.1  # the sensor's range gate


def test_groundtruth_is_tum_as_evo_reads_it(scene_file):
    world = tiny_world(scene_file)
    seq = record_world(world, duration_s=0.8, seed=3, progress=False, processes=1)[1]
    traj = file_interface.read_tum_trajectory_file(str(seq.path / "groundtruth.txt"))
    _, poses = camera_poses(world.robots[1], world.camera, seq.n_frames)
    assert np.allclose(traj.timestamps, 1000.0 + np.arange(8) / 10.0)
    assert np.allclose(traj.positions_xyz, poses[:, :3, 3], atol=1e-6)
    for q_wxyz, pose in zip(traj.orientations_quat_wxyz, poses, strict=True):
        R = Rotation.from_quat(np.roll(q_wxyz, -1)).as_matrix()
        assert np.allclose(R, pose[:3, :3], atol=1e-6)
    # optical frame conventions: z forward along the robot heading (-x here), y down
    assert np.allclose(poses[0][:3, 2], [-1, 0, 0]) and np.allclose(poses[0][:3, 1], [0, 0, -1])


def test_same_seed_identical_different_seed_differs(scene_file):
    world = tiny_world(scene_file)
    first = record_world(world, duration_s=0.5, seed=21, progress=False, processes=1)
    before = [digest(s.path) for s in first]
    for s in first:
        cache.discard(s.path)
    again = record_world(world, duration_s=0.5, seed=21, progress=False, processes=1)
    assert [s.cache_key for s in again] == [s.cache_key for s in first]
    assert not any(s.reused for s in again)
    assert [digest(s.path) for s in again] == before
    other = record_world(world, duration_s=0.5, seed=22, progress=False, processes=1)
    assert other[0].cache_key != first[0].cache_key
    changed = digest(other[0].path)
    assert changed["depth/1000.200000.png"] != before[0]["depth/1000.200000.png"]  # new depth noise
    assert changed["rgb/1000.200000.png"] == before[0]["rgb/1000.200000.png"]  # same scene, same pose


def test_parallel_processes_match_in_process(scene_file, tmp_path, monkeypatch):
    world = tiny_world(scene_file)
    serial = record_world(world, duration_s=0.4, seed=5, progress=False, processes=1)
    expected = [digest(s.path) for s in serial]
    monkeypatch.setenv("SLAMSIM_CACHE", str(tmp_path / "other-cache"))
    parallel = record_world(world, duration_s=0.4, seed=5, progress=True, processes=2)
    assert [digest(s.path) for s in parallel] == expected


def _corrupt_png_bytes(entry: Path) -> None:
    png = entry / "rgb" / "1000.100000.png"
    data = bytearray(png.read_bytes())
    data[len(data) // 2] ^= 0xFF
    png.write_bytes(bytes(data))


def _truncate_manifest(entry: Path) -> None:
    manifest = entry / cache.MANIFEST
    manifest.write_bytes(manifest.read_bytes()[: manifest.stat().st_size // 2])


CORRUPTIONS = {
    "deleted png": lambda entry: (entry / "depth" / "1000.200000.png").unlink(),
    "altered png": _corrupt_png_bytes,
    "truncated manifest": _truncate_manifest,
    "no manifest (partial)": lambda entry: (entry / cache.MANIFEST).unlink(),
    "stray file": lambda entry: (entry / "rgb" / "extra.png").write_bytes(b"x"),
}


@pytest.mark.parametrize("corruption", sorted(CORRUPTIONS))
def test_corrupt_entry_is_detected_and_rerendered(scene_file, corruption, caplog):
    world = tiny_world(scene_file)
    seq = record_world(world, duration_s=0.3, seed=8, progress=False, processes=1)[0]
    good = digest(seq.path)
    assert record_world(world, duration_s=0.3, seed=8, progress=False, processes=1)[0].reused
    CORRUPTIONS[corruption](seq.path)
    with pytest.raises(cache.CacheError):
        cache.verify_entry(seq.path, seq.cache_key)
    with caplog.at_level(logging.WARNING, logger="simulator.world.recording"):
        redo = record_world(world, duration_s=0.3, seed=8, progress=False, processes=1)[0]
    assert not redo.reused
    assert any("discarding frame cache entry" in r.message for r in caplog.records)
    assert digest(redo.path) == good
    cache.verify_entry(redo.path, redo.cache_key)


def test_out_dir_gets_links(scene_file, tmp_path):
    world = tiny_world(scene_file)
    seqs = record_world(world, duration_s=0.3, seed=8, out_dir=tmp_path / "out", progress=False, processes=1)
    for s in seqs:
        link = tmp_path / "out" / f"agent{s.agent_id}"
        assert link.is_symlink() and link.resolve() == s.path.resolve()
    record_world(world, duration_s=0.3, seed=8, out_dir=tmp_path / "out", progress=False, processes=1)


def test_reuse_hashes_no_file_unless_its_time_changed(scene_file, monkeypatch):
    """Files are hashed when the entry is written; a reuse stats them. A file whose modification time
    changed is hashed (and caught if altered); bytes altered with the time set back need --verify."""
    world = tiny_world(scene_file)
    seq = record_world(world, duration_s=0.3, seed=8, progress=False, processes=1)[0]
    hashed = []
    real_sha256 = cache.file_sha256
    monkeypatch.setattr(cache, "file_sha256", lambda path: (hashed.append(path.name), real_sha256(path))[1])
    cache.verify_entry(seq.path, seq.cache_key)
    assert hashed == []
    png = seq.path / "rgb" / "1000.100000.png"
    os.utime(png, ns=(png.stat().st_atime_ns, png.stat().st_mtime_ns + 10**9))  # touched, bytes intact
    cache.verify_entry(seq.path, seq.cache_key)
    cache.verify_entry(seq.path, seq.cache_key)
    assert hashed == ["1000.100000.png"]  # once: its new time was recorded
    stat = png.stat()
    _corrupt_png_bytes(seq.path)
    os.utime(png, ns=(stat.st_atime_ns, stat.st_mtime_ns))  # altered in place, time set back
    cache.verify_entry(seq.path, seq.cache_key)  # same size and time: only the full check sees it
    with pytest.raises(cache.CacheError, match="checksum mismatch"):
        cache.verify_entry(seq.path, seq.cache_key, checksums=True)
    redo = record_world(world, duration_s=0.3, seed=8, progress=False, processes=1, verify_checksums=True)[0]
    assert not redo.reused  # `slamsim record --verify` finds it and renders it again
    cache.verify_entry(redo.path, redo.cache_key, checksums=True)


def test_an_entry_without_kept_times_is_hashed_once(scene_file, monkeypatch):
    """An entry written before times were kept (or copied elsewhere) is hashed in full once."""
    world = tiny_world(scene_file)
    seq = record_world(world, duration_s=0.3, seed=8, progress=False, processes=1)[0]
    manifest = json.loads((seq.path / cache.MANIFEST).read_text())
    cache.verified_path(seq.path).unlink()
    hashed = []
    real_sha256 = cache.file_sha256
    monkeypatch.setattr(cache, "file_sha256", lambda path: (hashed.append(path.name), real_sha256(path))[1])
    cache.verify_entry(seq.path, seq.cache_key)
    assert len(hashed) == len(manifest["files"])
    cache.verify_entry(seq.path, seq.cache_key)
    assert len(hashed) == len(manifest["files"])  # times recorded: not hashed again
    assert not [p for p in cache.verified_path(seq.path).parent.iterdir() if p.name.startswith(".")]  # no temp file


def test_missing_file_and_stale_staging(scene_file):
    world = tiny_world(scene_file)
    seq = record_world(world, duration_s=0.3, seed=8, progress=False, processes=1)[0]
    (seq.path / "rgb" / "1000.000000.png").unlink()
    with pytest.raises(cache.CacheError, match=r"missing rgb/1000\.000000\.png"):
        cache.verify_entry(seq.path, seq.cache_key)
    dead = cache.frames_root() / f".staging-{seq.cache_key}-999999999-abc"  # no such pid
    live = cache.staging_dir(seq.cache_key)  # ours: kept
    dead.mkdir()
    record_world(world, duration_s=0.3, seed=8, progress=False, processes=1)
    assert not dead.exists() and live.exists()
    live.rmdir()


def test_agents_split_into_chunks_match_in_process(scene_file, tmp_path, monkeypatch):
    """3 agents on 2 processes: every agent is rendered in 2 chunks, the files are the same."""
    base = tiny_world(scene_file)
    robots = [*base.robots, base.robots[0].model_copy(update={"waypoints_m": [(0.0, -3.0), (0.0, 3.0)]})]
    world = base.model_copy(update={"robots": robots})
    monkeypatch.setenv("SLAMSIM_CACHE", str(tmp_path / "serial"))
    expected = [digest(s.path) for s in record_world(world, duration_s=0.5, seed=6, progress=False, processes=1)]
    monkeypatch.setenv("SLAMSIM_CACHE", str(tmp_path / "chunked"))
    chunked = record_world(world, duration_s=0.5, seed=6, progress=True, processes=2)
    assert [digest(s.path) for s in chunked] == expected
    assert len(expected[2]) == 2 * 5 + 5  # 5 frames x (rgb, depth) + 4 index files + manifest
