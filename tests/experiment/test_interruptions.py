"""Runs and sweeps stopped by the user (kill -9, SIGTERM, SIGINT) leave nothing half-written that a
later sweep could reuse, say what was kept, stop their pool workers, and resume to exactly the
metrics of an uninterrupted sweep."""

import json
import multiprocessing
import os
import random
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from simulator.errors import SlamsimError
from simulator.experiment.store import SweepStore
from simulator.experiment.sweep import load_sweep
from simulator.experiment.sweep_runner import run_sweep
from simulator.partial_folders import remove_stale_partials
from simulator.paths import PROJECT_ROOT

BASELINE = PROJECT_ROOT / "scenarios/link/baseline_2agents.yaml"
VOLATILE = ["wall_time_s"]


def write_sweep(tmp_path, points, duration_s, agents=2, name="k"):
    path = tmp_path / f"{name}.yaml"
    path.write_text(f"name: {name}\nbase: {BASELINE}\nset: {{duration_s: {duration_s}, drain_s: 2, agents: {agents}}}\n"
                    f"axes: {{link.uplink.bandwidth_mbps: {points}}}\n")
    return path


def point_metrics(root: Path) -> dict[str, dict]:
    return {d.name: json.loads((d / "run.json").read_text())["metrics"] for d in sorted((root / "runs").iterdir())}


def leftovers(root: Path) -> list[str]:
    """Temporary files and folders that a finished sweep must not leave behind."""
    names = [p.name for p in root.iterdir()] + [p.name for p in (root / "runs").iterdir()]
    return [n for n in names if ".partial-" in n or ".old-" in n or ".tmp-" in n or n.endswith(".claim")]


def _sweep_in_child(path: str, out: str) -> None:
    run_sweep(load_sweep(path), out_dir=Path(out))


def test_kill_9_at_random_points_resumes_exactly(tmp_path):
    """20 trials: the sweep process is killed with SIGKILL at a random moment (starting, mid-point,
    writing tables, writing the summary); the next sweep resumes, and every point's metrics and the
    summary equal those of a sweep never interrupted."""
    path = write_sweep(tmp_path, [100, 20, 5, 2], 30)
    sweep = load_sweep(path)
    started = time.perf_counter()
    reference = run_sweep(sweep, out_dir=tmp_path / "reference")
    span_s = (time.perf_counter() - started) * 1.2
    expected = point_metrics(tmp_path / "reference")
    rng = random.Random(18)
    fork = multiprocessing.get_context("fork")
    resumed_with_work = 0
    for trial in range(20):
        out = tmp_path / f"t{trial}"
        child = fork.Process(target=_sweep_in_child, args=(str(path), str(out)))
        child.start()
        if trial % 2:  # every other kill after a point is done, however slow the machine is today
            _wait_for(lambda out=out: any(not p.parent.name.startswith(".") for p in (out / "runs").glob("*/run.json")), 120)
            time.sleep(rng.uniform(0.0, span_s / 2))
        else:
            time.sleep(rng.uniform(0.0, span_s))
        os.kill(child.pid, signal.SIGKILL)
        child.join()
        result = run_sweep(sweep, out_dir=out)
        resumed_with_work += result.skipped > 0
        assert point_metrics(out) == expected, f"trial {trial}"
        pd.testing.assert_frame_equal(result.summary.drop(columns=VOLATILE), reference.summary.drop(columns=VOLATILE))
        assert leftovers(out) == [], f"trial {trial}"
    assert resumed_with_work >= 10  # the kills did land after some points were done


def _descendants(pid: int) -> set[int]:
    parents: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            parents[int(entry.name)] = int(fields[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {child for child, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def _alive(pids: set[int]) -> set[int]:
    alive = set()
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.add(pid)
    return alive


def _partial_folders(runs: Path) -> int:
    try:
        return sum(".partial-" in p.name and p.is_dir() for p in runs.iterdir())
    except OSError:  # one was renamed while we looked
        return 0


def _done_folders(runs: Path) -> int:
    return sum((p / "run.json").is_file() for p in runs.iterdir() if not p.name.startswith("."))


def _wait_for(condition, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.05)
    return condition()


@pytest.fixture(scope="module")
def pool_reference(tmp_path_factory):
    """The pool test's sweep, run without interruption: its folder and summary."""
    tmp = tmp_path_factory.mktemp("pool")
    path = write_sweep(tmp, POOL_POINTS, 600, agents=20)
    return path, point_metrics(run_sweep(load_sweep(path), out_dir=tmp / "reference").sweep_dir), tmp / "reference"


POOL_POINTS = [100, 50, 20, 10]


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL], ids=["INT", "TERM", "KILL"])
def test_stopping_a_pool_sweep_stops_its_workers_and_resumes_exactly(tmp_path, signum, pool_reference):
    """`slamsim sweep -j 2`, stopped while a worker runs a point of the second batch: SIGINT / SIGTERM to the main
    process alone end it within seconds (not after every remaining point) with one line saying what
    was kept; SIGKILL leaves no worker running (they watch the main process). Then the sweep resumes
    to the metrics of an uninterrupted one."""
    path, expected, reference_dir = pool_reference
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "simulator", "sweep", str(path), "-j", "2", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        runs = out / "runs"
        mid_point = _wait_for(lambda: runs.is_dir() and _done_folders(runs) >= 1 and _partial_folders(runs) >= 1, 240)
        assert mid_point, (proc.poll(), proc.stderr.read() if proc.poll() is not None and proc.stderr else "")
        workers = _descendants(proc.pid)
        os.kill(proc.pid, signum)
        stopped = time.monotonic()
        code = proc.wait(timeout=30)
        took_s = time.monotonic() - stopped
        assert _wait_for(lambda: not _alive(workers), 5.0), f"workers still running: {_alive(workers)}"
    finally:
        if proc.poll() is None:
            proc.kill()
    err = proc.stderr.read() if proc.stderr else ""
    if signum == signal.SIGKILL:
        assert code == -signal.SIGKILL
    else:
        assert code == 128 + signum and took_s < 10, (code, took_s, err)
        assert err.count("\n") == 1 and "Traceback" not in err, err
        assert "slamsim sweep: interrupted: sweep k stopped: " in err and f"points are done and kept in {out}" in err
        assert leftovers(out) == []  # the running points unwound and removed their partial folders
    result = run_sweep(load_sweep(path), out_dir=out)
    assert result.failed == 0 and leftovers(out) == []
    assert point_metrics(out) == expected
    reference = pd.read_parquet(reference_dir / "summary.parquet")
    pd.testing.assert_frame_equal(result.summary.drop(columns=VOLATILE), reference.drop(columns=VOLATILE))


def test_ctrl_c_during_start_up_prints_no_traceback(tmp_path):
    path = write_sweep(tmp_path, [100], 10)
    proc = subprocess.Popen([sys.executable, "-m", "simulator", "sweep", str(path), "--out", str(tmp_path / "o")],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    maps = Path(f"/proc/{proc.pid}/maps")
    # numpy is imported by the subcommands, inside main(): that is start-up, past the interpreter's own
    assert _wait_for(lambda: "numpy" in (maps.read_text() if maps.exists() else ""), 60)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=30) == 130
    err = proc.stderr.read() if proc.stderr else ""
    assert "Traceback" not in err and err.count("\n") == 1 and "interrupted" in err, err


def test_sigterm_of_a_run_removes_its_partial_folder_and_says_so(tmp_path):
    scenario = tmp_path / "long.yaml"
    scenario.write_text("name: long\nduration_s: 3600\nagents: 50\n")
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "simulator", "run", str(scenario), "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    assert _wait_for(lambda: any(".partial-" in p.name and p.is_dir() for p in tmp_path.iterdir()), 60)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 143
    err = proc.stderr.read() if proc.stderr else ""
    assert err == f"slamsim run: interrupted: run long stopped; nothing was written ({out} is as it was)\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.yaml"]


def _dead_pid() -> int:
    """The PID of a process that has exited and been reaped."""
    process = subprocess.Popen(["true"])
    process.wait()
    return process.pid


def test_stale_partial_folders_of_gone_processes_are_removed_and_nothing_else(tmp_path):
    dead_pid = _dead_pid()
    host = socket.gethostname().replace("-", "_").replace(".", "_")

    def folder(name: str, claimed: bool = True) -> Path:
        path = tmp_path / name
        path.mkdir()
        (path / "run.json").write_text("{}")
        if claimed:
            (tmp_path / f"{name}.claim").write_text("x\n")
        return path

    stale = folder(f".a-1.partial-{host}-{dead_pid}")
    stale_old = folder(f".b-2.old-{host}-{dead_pid}")
    unclaimed = folder(f".c-3.partial-{host}-{dead_pid}", claimed=False)  # not ours: never touched
    running = folder(f".d-4.partial-{host}-{os.getpid()}")  # this process: running
    live = folder(f".e-5.partial-{host}-{os.getppid()}")
    other_host = folder(f".f-6.partial-otherhost-{dead_pid}")
    user = folder("mine.partial-x-1", claimed=False)
    (tmp_path / f".g-7.partial-{host}-{dead_pid}.claim").write_text("x\n")  # killed after its rename
    kept = [unclaimed, running, live, other_host, user]
    assert sorted(remove_stale_partials(tmp_path)) == sorted([stale, stale_old])
    claims = [f"{p.name}.claim" for p in (running, live, other_host)]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([p.name for p in kept] + claims)


def test_a_sweep_removes_what_a_killed_sweep_left(tmp_path):
    path = write_sweep(tmp_path, [100], 5)
    out = tmp_path / "out"
    run_sweep(load_sweep(path), out_dir=out)
    dead_pid = _dead_pid()
    host = socket.gethostname().replace("-", "_").replace(".", "_")
    left = out / "runs" / f".link_baseline_2agents-0123.partial-{host}-{dead_pid}"
    left.mkdir()
    (left / "timeseries.parquet").write_bytes(b"half")
    (out / "runs" / f"{left.name}.claim").write_text("x\n")
    (out / f".summary.parquet.tmp-{host}-{dead_pid}").write_bytes(b"half")
    run_sweep(load_sweep(path), out_dir=out)
    assert leftovers(out) == []


def test_two_sweeps_into_one_folder_do_not_race(tmp_path):
    path = write_sweep(tmp_path, [100], 5)
    run_sweep(load_sweep(path), out_dir=tmp_path / "out")
    store = SweepStore(tmp_path / "out")
    with store.exclusive(), pytest.raises(SlamsimError, match=rf"out: another sweep \(pid {os.getpid()}\) is writing"):
        run_sweep(load_sweep(path), out_dir=tmp_path / "out")
    assert run_sweep(load_sweep(path), out_dir=tmp_path / "out").failed == 0  # released


def test_a_lock_path_that_is_a_folder_is_one_line(tmp_path):
    path = write_sweep(tmp_path, [100], 5)
    run_sweep(load_sweep(path), out_dir=tmp_path / "out")
    (tmp_path / "out" / "sweep.lock").unlink()
    (tmp_path / "out" / "sweep.lock").mkdir()
    with pytest.raises(SlamsimError, match=r"out/sweep.lock is a folder; a sweep needs that name for its lock file"):
        run_sweep(load_sweep(path), out_dir=tmp_path / "out")


def test_a_signal_inside_a_simpy_process_keeps_which_signal_it_was():
    """SimPy re-raises a process's exception as type(exc)(*exc.args): a SIGTERM that lands inside a
    process step must still exit 143, not Ctrl-C's 130 (seen under load in the test above)."""
    import simpy

    from simulator.interrupts import Interrupted

    def stopped(env):
        yield env.timeout(1)
        raise Interrupted("run x stopped", signal.SIGTERM)

    env = simpy.Environment()
    env.process(stopped(env))
    with pytest.raises(Interrupted, match=r"^run x stopped$") as caught:
        env.run()
    assert caught.value.exit_code == 143 and caught.value.report == "run x stopped"
