"""Sweep points on a Dask distributed cluster, and the faults a cluster has.

- A lost worker: the scheduler gives its point to another worker (Dask's own retry); a point whose
  workers keep dying is a failed point with the error, like any other.
- A lost scheduler, or an address that is not a scheduler (an HTTP server, a proxy, `garbage://x`):
  the sweep ends with one line (`SchedulerLostError` / `SlamsimError`) within CONNECT_TIMEOUT_S, naming
  the points not run; their folders were never written (a run writes its folder atomically), so
  the next `slamsim sweep` runs exactly those.

A `tcp://` address is probed before Dask sees it: a scheduler speaks first on a new connection (an
8-byte frame length, then its handshake), an HTTP server or a proxy does not (or says something
else), and Dask's own reader would take `HTTP/1.1` for a length of 3.07 EiB.
"""

from __future__ import annotations

import contextlib
import logging
import socket
import struct
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from simulator.errors import SlamsimError

if TYPE_CHECKING:
    from simulator.experiment.executors import OnDone, PointOutcome, PointTask

log = logging.getLogger(__name__)

LOCAL_CLUSTER = "local"
CONNECT_TIMEOUT_S = 20.0  # to reach a remote scheduler, and how long a lost one may take to come back
POLL_S = 0.1
MAX_HANDSHAKE_BYTES = 1 << 20


class SchedulerLostError(SlamsimError):
    """The scheduler went away during the sweep; the points named were not run."""


def probe_scheduler(address: str, timeout_s: float) -> None:
    """Refuse an address that cannot be a Dask scheduler, in at most `timeout_s` (tcp:// only;
    other schemes are left to Dask)."""
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        scheme, location = parse_address(address)
        if scheme != "tcp":
            return
        host, port = parse_host_port(location, 8786)
    except ValueError as exc:
        raise SlamsimError(f"{address} is not a Dask scheduler address: {exc}") from None
    deadline = time.monotonic() + timeout_s
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as sock:
            header = b""
            while len(header) < 8:
                sock.settimeout(max(0.01, deadline - time.monotonic()))
                chunk = sock.recv(8 - len(header))
                if not chunk:
                    break
                header += chunk
    except TimeoutError:
        raise SlamsimError(
            f"{address} did not greet like a Dask scheduler within {timeout_s:g} s (an HTTP server or a proxy?)"
        ) from None
    except OSError as exc:
        raise SlamsimError(f"cannot reach the Dask scheduler at {address}: {exc.strerror or exc}") from None
    if len(header) < 8:
        raise SlamsimError(f"{address} closed the connection without a Dask handshake")
    (length,) = struct.unpack("<Q", header)
    if length > MAX_HANDSHAKE_BYTES:
        raise SlamsimError(f"{address} is not a Dask scheduler: it answered {header!r}")


@contextlib.contextmanager
def _quiet_dask() -> Iterator[None]:
    """Dask logs each reconnection attempt with a traceback; the sweep reports the fault itself."""
    if log.isEnabledFor(logging.DEBUG):
        yield
        return
    import distributed  # noqa: F401  (its loggers exist, with their own levels, once it is imported)

    names = ["distributed", *(n for n in logging.root.manager.loggerDict if n.startswith("distributed."))]
    loggers = [logging.getLogger(n) for n in names]
    levels = [lg.level for lg in loggers]
    for logger in loggers:
        logger.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for logger, level in zip(loggers, levels, strict=True):
            logger.setLevel(level)


def _connect(address: str, jobs: int) -> tuple[Any, Any]:
    from distributed import Client, LocalCluster

    if address == LOCAL_CLUSTER:
        cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.WARNING)
        return Client(cluster), cluster
    probe_scheduler(address, CONNECT_TIMEOUT_S)
    try:
        return Client(address, timeout=CONNECT_TIMEOUT_S), None
    except Exception as exc:  # OSError, TimeoutError, ValueError (unknown scheme), CommClosedError ...
        raise SlamsimError(f"cannot use the Dask scheduler at {address}: {type(exc).__name__}: {exc}") from None


def _lost(address: str, tasks: list[PointTask], outcomes: list[PointOutcome], why: str = "") -> SchedulerLostError:
    finished = {o.index for o in outcomes}
    missing = [t.index for t in tasks if t.index not in finished]
    shown = ", ".join(str(i) for i in missing[:20]) + (", ..." if len(missing) > 20 else "")
    return SchedulerLostError(
        f"lost the Dask scheduler at {address}{why}: {len(missing)} of {len(tasks)} points were not run "
        f"(points {shown}); the points done are kept, run the same command to resume"
    )


def run_dask(tasks: list[PointTask], address: str, jobs: int, on_done: OnDone | None = None) -> list[PointOutcome]:
    """Submit every point to a Dask cluster: `address` of a running scheduler, or "local" to start a
    `LocalCluster` of `jobs` single-threaded worker processes for the duration of the sweep."""
    from simulator.experiment.executors import execute_point, warm_first

    outcomes: list[PointOutcome] = []
    with _quiet_dask():
        client, cluster = _connect(address, jobs)
        try:
            for batch in warm_first(tasks):
                futures = {client.submit(execute_point, t, pure=False, key=f"point-{t.index}-{Path(t.run_dir).name}"): t
                           for t in batch}
                _wait(client, futures, address, tasks, outcomes, on_done)
        finally:
            with contextlib.suppress(Exception):
                client.close(timeout=5)
            if cluster is not None:
                with contextlib.suppress(Exception):
                    cluster.close(timeout=5)
    return outcomes


def _wait(client: Any, futures: dict[Any, PointTask], address: str, tasks: list[PointTask],
          outcomes: list[PointOutcome], on_done: OnDone | None) -> None:
    """Collect the futures as they finish; raise SchedulerLostError when the scheduler drops them or
    stays away for CONNECT_TIMEOUT_S."""
    from simulator.experiment.executors import PointOutcome, report

    lost_since: float | None = None
    while futures:
        finished = [f for f in futures if f.done()]
        for future in finished:
            task = futures.pop(future)
            if future.status == "cancelled":  # we never cancel: the scheduler dropped it
                raise _lost(address, tasks, outcomes)
            try:
                outcome = future.result()
            except Exception as exc:  # its workers kept dying (KilledWorker), or the like
                outcome = PointOutcome(task.index, "failed", error=f"dask: {type(exc).__name__}: {exc}")
            report(outcome, outcomes, on_done)
        if finished:
            continue
        if client.status == "running":
            lost_since = None
        elif lost_since is None:
            lost_since = time.monotonic()
        elif time.monotonic() - lost_since > CONNECT_TIMEOUT_S:
            raise _lost(address, tasks, outcomes, f" (no answer for {CONNECT_TIMEOUT_S:g} s)")
        time.sleep(POLL_S)
