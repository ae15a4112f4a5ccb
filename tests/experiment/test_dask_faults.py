"""Dask faults: addresses that are not a scheduler are one line within the connect timeout; a worker
killed mid-point is retried (identical metrics); a scheduler killed mid-sweep ends the sweep with
one line naming the points not run, and the next sweep resumes exactly."""

import http.server
import os
import signal
import socket
import socketserver
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from simulator.errors import SlamsimError
from simulator.experiment.dask_executor import SchedulerLostError
from simulator.experiment.sweep import load_sweep
from simulator.experiment.sweep_runner import run_sweep
from simulator.paths import PROJECT_ROOT
from tests.experiment.test_interruptions import _descendants, _wait_for, leftovers, point_metrics

BASELINE = PROJECT_ROOT / "scenarios/link/baseline_2agents.yaml"
DASK = Path(sys.executable).with_name("dask")


def one_point_sweep(tmp_path):
    path = tmp_path / "one.yaml"
    path.write_text(f"name: one\nbase: {BASELINE}\nset: {{duration_s: 1}}\n")
    return load_sweep(path)


def _serve(handler: type[socketserver.BaseRequestHandler]) -> tuple[socketserver.TCPServer, str]:
    server = socketserver.ThreadingTCPServer(("127.0.0.1", 0), handler)
    server.daemon_threads = True
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, f"tcp://127.0.0.1:{server.server_address[1]}"


class _Answers(socketserver.BaseRequestHandler):
    def handle(self) -> None:  # a proxy that talks first, in its own protocol
        self.request.sendall(b"HTTP/1.1 400 Bad Request\r\n\r\n")


@pytest.mark.parametrize("kind", ["garbage", "http", "proxy", "closed port"])
def test_a_non_scheduler_address_is_one_line_within_the_connect_timeout(tmp_path, monkeypatch, kind):
    monkeypatch.setattr("simulator.experiment.dask_executor.CONNECT_TIMEOUT_S", 2.0)
    server = None
    if kind == "http":
        server, address = _serve(http.server.SimpleHTTPRequestHandler)
        message = r"did not greet like a Dask scheduler within 2 s \(an HTTP server or a proxy\?\)"
    elif kind == "proxy":
        server, address = _serve(_Answers)
        message = r"is not a Dask scheduler: it answered b'HTTP/1.1'"
    elif kind == "garbage":
        address, message = "garbage://x", r"cannot use the Dask scheduler at garbage://x: ValueError: "
    else:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            address = f"tcp://127.0.0.1:{s.getsockname()[1]}"
        message = r"cannot reach the Dask scheduler at tcp://127\.0\.0\.1:\d+: Connection refused"
    started = time.monotonic()
    try:
        with pytest.raises(SlamsimError, match=message) as info:
            run_sweep(one_point_sweep(tmp_path), cluster=address, out_dir=tmp_path / "o")
    finally:
        if server is not None:
            server.shutdown()
    assert time.monotonic() - started < 2.0 + 3.0 and "\n" not in str(info.value)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Cluster:
    """A `dask scheduler` and one `dask worker` (nanny + one single-threaded process) of our own."""

    def __init__(self, tmp_path: Path) -> None:
        self.address = f"tcp://127.0.0.1:{_free_port()}"
        log = (tmp_path / "dask.log").open("a")
        self.scheduler = subprocess.Popen([str(DASK), "scheduler", "--port", self.address.rsplit(":", 1)[1],
                                           "--no-dashboard"], stdout=log, stderr=log)
        self.worker = subprocess.Popen([str(DASK), "worker", self.address, "--nthreads", "1", "--nworkers", "1",
                                        "--no-dashboard", "--death-timeout", "60"], stdout=log, stderr=log,
                                       env={**os.environ, "PYTHONPATH": str(PROJECT_ROOT)})
        from distributed import Client

        with Client(self.address, timeout=60) as client:  # up, with its worker
            client.wait_for_workers(1, timeout=60)

    def close(self) -> None:
        for process in (self.worker, self.scheduler):
            if process.poll() is None:
                process.terminate()
        for process in (self.worker, self.scheduler):
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()


@pytest.mark.slow
def test_lost_worker_is_retried_and_lost_scheduler_resumes_exactly(tmp_path, monkeypatch):
    monkeypatch.setattr("simulator.experiment.dask_executor.CONNECT_TIMEOUT_S", 5.0)
    path = tmp_path / "d.yaml"
    path.write_text(f"name: d\nbase: {BASELINE}\nset: {{duration_s: 300, drain_s: 2, agents: 10}}\n"
                    "axes: {link.uplink.bandwidth_mbps: [100, 50, 20, 10, 5]}\n")
    sweep = load_sweep(path)
    reference = point_metrics(run_sweep(sweep, out_dir=tmp_path / "serial").sweep_dir)
    out = tmp_path / "out"

    cluster = Cluster(tmp_path)
    try:
        # 1. a worker process killed mid-point: the nanny restarts it, the scheduler runs the point again
        killed: list[int] = []

        def kill_worker_when_running() -> None:
            runs = out / "runs"
            if _wait_for(lambda: runs.is_dir() and any(p.is_dir() and ".partial-" in p.name for p in runs.iterdir()),
                         120):
                for victim in sorted(_descendants(cluster.worker.pid)):  # the worker process, not its helpers
                    if "resource_tracker" not in Path(f"/proc/{victim}/cmdline").read_text(errors="replace"):
                        os.kill(victim, signal.SIGKILL)
                        killed.append(victim)
                        return

        threading.Thread(target=kill_worker_when_running, daemon=True).start()
        lost_scheduler: list[float] = []

        def kill_scheduler_after_two(outcome) -> None:  # on_done: after the second point
            if len(lost_scheduler) == 0 and outcome.index >= 1 and killed:
                cluster.scheduler.kill()
                lost_scheduler.append(time.monotonic())

        with pytest.raises(SchedulerLostError, match=r"lost the Dask scheduler at tcp://127.0.0.1:\d+.*: \d of 5 "
                                                     r"points were not run \(points [\d, ]+\); the points done are kept"):
            run_sweep(sweep, cluster=cluster.address, out_dir=out, on_done=kill_scheduler_after_two)
        assert killed and lost_scheduler
        assert time.monotonic() - lost_scheduler[0] < 5.0 + 10.0  # within the connect timeout (and a margin)
    finally:
        cluster.close()
    # 2. a new cluster: the next sweep runs exactly the points not run, to the serial metrics
    cluster = Cluster(tmp_path)
    try:
        result = run_sweep(sweep, cluster=cluster.address, out_dir=out)
    finally:
        cluster.close()
    assert result.skipped >= 2 and result.failed == 0
    assert point_metrics(out) == reference and leftovers(out) == []
