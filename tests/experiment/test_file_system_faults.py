"""File systems that refuse (read-only, immutable, full, over-long paths) and caches that are broken
(a file where the cache folder should be, a lock path that is a folder, an entry replaced by a file,
a read-only cache needing a rebuild): one line naming the path, exit 2, no traceback, nothing lost.

The read-only and full file systems are real: a tmpfs mounted in a private mount namespace
(`unshare -m`), skipped where that is not allowed; the immutable folder is `chattr +i`."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from simulator.experiment.runner import run_scenario
from simulator.experiment.scenario import load_scenario
from simulator.paths import PROJECT_ROOT, shared_data_dir

BASELINE = PROJECT_ROOT / "scenarios/link/baseline_2agents.yaml"


def slamsim(*args: str, env: dict | None = None, wrap: str | None = None) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "simulator", *args]
    if wrap is not None:  # a shell prefix, e.g. mounting a tmpfs in a private namespace first
        command = ["unshare", "-m", "sh", "-c", wrap + " && exec " + " ".join(f"'{c}'" for c in command)]
    import os

    return subprocess.run(command, capture_output=True, text=True, timeout=120, check=False,
                          env={**os.environ, **(env or {})})


def assert_one_line(proc: subprocess.CompletedProcess, needle: str) -> None:
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert needle in proc.stderr, proc.stderr


def short_scenario(tmp_path: Path) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text("name: s\nduration_s: 60\nagents: 4\nlink: {uplink: {bandwidth_mbps: 50}}\n")
    return path


@pytest.fixture(scope="module")
def namespaces_allowed() -> bool:
    probe = subprocess.run(["unshare", "-m", "sh", "-c", "mount -t tmpfs -o size=1m tmpfs /mnt"],
                           capture_output=True, check=False)
    if shutil.which("unshare") is None or probe.returncode != 0:
        pytest.skip("no private mount namespaces here (unshare -m + mount needs root)")
    return True


def test_a_full_file_system_is_one_line_and_leaves_no_partial(tmp_path, namespaces_allowed):
    mount = tmp_path / "small"
    mount.mkdir()
    proc = slamsim("run", str(short_scenario(tmp_path)), "--out", str(mount / "run"),
                   wrap=f"mount -t tmpfs -o size=16k tmpfs {mount}")
    assert_one_line(proc, f"{mount / 'run'} was not written: ")
    assert "No space left on device" in proc.stderr


def test_a_read_only_file_system_is_one_line(tmp_path, namespaces_allowed):
    mount = tmp_path / "ro"
    mount.mkdir()
    scenario = short_scenario(tmp_path)
    proc = slamsim("run", str(scenario), "--out", str(mount / "run"), wrap=f"mount -t tmpfs -o ro tmpfs {mount}")
    assert_one_line(proc, "Read-only file system")
    sweep = tmp_path / "sw.yaml"
    sweep.write_text(f"name: sw\nbase: {BASELINE}\nset: {{duration_s: 5}}\n")
    proc = slamsim("sweep", str(sweep), "--out", str(mount / "sweep"), wrap=f"mount -t tmpfs -o ro tmpfs {mount}")
    assert_one_line(proc, "Read-only file system")


@pytest.fixture
def immutable(tmp_path):
    folder = tmp_path / "immutable"
    folder.mkdir()
    if subprocess.run(["chattr", "+i", str(folder)], capture_output=True, check=False).returncode != 0:
        pytest.skip("chattr +i is not available here")
    yield folder
    subprocess.run(["chattr", "-i", str(folder)], check=False)


def test_an_immutable_results_folder_is_one_line(tmp_path, immutable):
    proc = slamsim("run", str(short_scenario(tmp_path)), "--out", str(immutable / "run"))
    assert_one_line(proc, f"{immutable / 'run'} was not written: ")
    assert "Operation not permitted" in proc.stderr
    sweep = tmp_path / "sw.yaml"
    sweep.write_text(f"name: sw\nbase: {BASELINE}\nset: {{duration_s: 5}}\n")
    assert_one_line(slamsim("sweep", str(sweep), "--out", str(immutable / "sweep")), "Operation not permitted")


def test_an_over_long_output_path_is_one_line(tmp_path):
    proc = slamsim("run", str(short_scenario(tmp_path)), "--out", str(tmp_path / ("x" * 300)))
    assert_one_line(proc, "File name too long")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.yaml"]


def test_a_sweep_point_that_cannot_write_its_error_json_says_so(tmp_path, immutable, monkeypatch):
    from simulator.experiment.executors import PointTask, execute_point

    task = PointTask(0, {"name": "x", "duration_s": -1}, str(tmp_path / "s.yaml"), str(immutable / "runs" / "x"))
    outcome = execute_point(task)  # never raises, even when the folder refuses its error.json
    assert outcome.status == "failed" and "duration_s must be in" in (outcome.error or "")
    assert "its error.json could not be written" in (outcome.error or "")


TUM9 = """name: tum9
source: tum
tum: {{sequences: [{seq}]}}
duration_s: 1
drain_s: 5
backend:
  vocabulary: {{dbow2_path: {voc}}}
"""


@pytest.fixture
def tum9(tmp_path):
    data = shared_data_dir()
    path = tmp_path / "tum9.yaml"
    path.write_text(TUM9.format(seq=data / "tum/fr1_desk_9", voc=data / "vocabulary/small_voc.yml.gz"))
    return path


def test_a_cache_path_that_is_a_file_is_one_line(tmp_path, tum9):
    (tmp_path / "cachefile").write_text("not a folder")
    proc = slamsim("run", str(tum9), "--out", str(tmp_path / "o"), env={"SLAMSIM_CACHE": str(tmp_path / "cachefile")})
    assert_one_line(proc, str(tmp_path / "cachefile"))
    assert (tmp_path / "cachefile").read_text() == "not a folder"


@pytest.mark.slow
def test_broken_replay_cache_entries(tmp_path, tum9, monkeypatch):
    """An entry replaced by a regular file is detected and rebuilt; a lock path that is a folder and
    a read-only (immutable) cache that needs a rebuild are one-line errors."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("SLAMSIM_CACHE", str(cache))
    scenario = load_scenario(tum9)
    first = run_scenario(scenario, out_dir=tmp_path / "a")
    (entry,) = [p for p in (cache / "frontend").iterdir() if not p.name.startswith(".")]
    shutil.rmtree(entry)
    entry.write_text("I am not a cache entry")
    second = run_scenario(scenario, out_dir=tmp_path / "b")  # rebuilt, same results
    assert entry.is_dir() and (entry / "manifest.json").is_file()
    assert second.metrics["keyframes_inserted"] == first.metrics["keyframes_inserted"]
    assert second.metrics["ape_rmse_cloud_m"] == first.metrics["ape_rmse_cloud_m"]

    lock = cache / "frontend" / f".{entry.name}.lock"
    lock.unlink()
    lock.mkdir()
    proc = slamsim("run", str(tum9), "--out", str(tmp_path / "c"), env={"SLAMSIM_CACHE": str(cache)})
    assert_one_line(proc, f"{lock}: Is a directory")
    lock.rmdir()

    (entry / "frames.npz").write_bytes(b"corrupt")  # needs a rebuild ...
    if subprocess.run(["chattr", "+i", str(cache / "frontend")], capture_output=True, check=False).returncode:
        pytest.skip("chattr +i is not available here")
    try:  # ... in a cache that cannot be written
        proc = slamsim("run", str(tum9), "--out", str(tmp_path / "d"), env={"SLAMSIM_CACHE": str(cache)})
    finally:
        subprocess.run(["chattr", "-i", str(cache / "frontend")], check=False)
    assert_one_line(proc, "Operation not permitted")
