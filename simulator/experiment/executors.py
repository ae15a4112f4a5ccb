"""Run sweep points: in this process (`jobs=1`), on a local process pool (`jobs=N`), or on a Dask
distributed cluster (`cluster=ADDRESS`, or `"local"` for a `distributed.LocalCluster`).

Every point is a `PointTask` (a picklable mapping of the resolved scenario and its folder) run by
the top-level `execute_point`, which never raises: an exception becomes an `error.json` in the
point's folder and a `failed` outcome, so one bad point does not stop the sweep. Results do not
depend on the executor or the completion order (each run is seeded by its own config). With more
than one worker the first point runs alone first, to fill the caches the others share.
"""

import logging
import multiprocessing
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from simulator.errors import SlamsimError
from simulator.experiment.store import write_json_atomically
from simulator.output_paths import Replace

log = logging.getLogger(__name__)

LOCAL_CLUSTER = "local"
CONNECT_TIMEOUT_S = 20.0  # how long to wait for a remote scheduler


@dataclass(frozen=True)
class PointTask:
    index: int
    raw: dict[str, Any]  # the resolved scenario mapping
    scenario_file: str  # relative trace paths resolve against its folder
    run_dir: str


@dataclass(frozen=True)
class PointOutcome:
    index: int
    status: str  # completed | crashed (run.json written) | failed (error.json written)
    failure_cause: str | None = None
    error: str | None = None
    wall_time_s: float = 0.0


def execute_point(task: PointTask) -> PointOutcome:
    """Run one point and write its folder; never raises (errors go to error.json)."""
    from simulator.experiment.runner import run_scenario
    from simulator.experiment.scenario import scenario_from_dict

    started = time.perf_counter()
    run_dir = Path(task.run_dir)
    try:
        scenario = scenario_from_dict(task.raw, task.scenario_file)
        # the point's folder is inside the sweep's own store (checked by run_sweep): replace what is there
        result = run_scenario(
            scenario, out_dir=run_dir, base_dir=Path(task.scenario_file).parent, replace=Replace.OWNED
        )
    except Exception as exc:  # a failing point is recorded and the sweep goes on
        message = str(exc) if isinstance(exc, SlamsimError) else f"{type(exc).__name__}: {exc}"
        log.warning("point %d failed: %s", task.index, message)
        write_json_atomically(run_dir / "error.json", {
            "status": "failed", "error": message, "traceback": traceback.format_exc(),
            "wall_time_s": time.perf_counter() - started,
        })
        return PointOutcome(task.index, "failed", error=message, wall_time_s=time.perf_counter() - started)
    return PointOutcome(
        task.index, result.status, failure_cause=result.failure_cause, wall_time_s=time.perf_counter() - started
    )


OnDone = Callable[[PointOutcome], None]


def _report(outcome: PointOutcome, outcomes: list[PointOutcome], on_done: OnDone | None) -> None:
    outcomes.append(outcome)
    if on_done is not None:
        on_done(outcome)


def run_serial(tasks: Iterable[PointTask], on_done: OnDone | None = None) -> list[PointOutcome]:
    outcomes: list[PointOutcome] = []
    for task in tasks:
        _report(execute_point(task), outcomes, on_done)
    return outcomes


def run_process_pool(tasks: list[PointTask], jobs: int, on_done: OnDone | None = None) -> list[PointOutcome]:
    """A local pool of `jobs` forkserver processes (no fork of a parent holding threads or SimPy state).
    A worker that dies (segfault, killed) marks its points failed; rerunning the sweep retries them."""
    outcomes: list[PointOutcome] = []
    context = multiprocessing.get_context("forkserver")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
        for batch in warm_first(tasks):
            futures: dict[Future[PointOutcome], PointTask] = {pool.submit(execute_point, t): t for t in batch}
            for future in as_completed(futures):
                task = futures[future]
                try:
                    outcome = future.result()
                except BrokenProcessPool as exc:
                    outcome = PointOutcome(task.index, "failed", error=f"worker process died: {exc}")
                _report(outcome, outcomes, on_done)
    return outcomes


def warm_first(tasks: list[PointTask]) -> list[list[PointTask]]:
    """The first point alone, then the rest: the first run fills the caches every point shares
    (rendered frames, the frontend's keyframe replay), so parallel workers do not all compute them."""
    return [tasks[:1], tasks[1:]] if len(tasks) > 1 else [tasks]


def run_dask(tasks: list[PointTask], address: str, jobs: int, on_done: OnDone | None = None) -> list[PointOutcome]:
    """Submit every point to a Dask cluster: `address` of a running scheduler, or "local" to start a
    `LocalCluster` of `jobs` single-threaded worker processes for the duration of the sweep."""
    from distributed import Client, LocalCluster
    from distributed import as_completed as dask_as_completed

    cluster = None
    if address == LOCAL_CLUSTER:
        cluster = LocalCluster(
            n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None,
            silence_logs=logging.WARNING,
        )
        client = Client(cluster)
    else:
        try:
            client = Client(address, timeout=CONNECT_TIMEOUT_S)
        except OSError as exc:
            raise SlamsimError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
    outcomes: list[PointOutcome] = []
    try:
        for batch in warm_first(tasks):
            futures = {client.submit(execute_point, t, pure=False, key=f"point-{t.index}-{Path(t.run_dir).name}"): t
                       for t in batch}
            for future in dask_as_completed(list(futures)):
                task = futures[future]
                try:
                    outcome = future.result()
                except Exception as exc:  # a worker died or the scheduler lost the task
                    outcome = PointOutcome(task.index, "failed", error=f"dask: {type(exc).__name__}: {exc}")
                _report(outcome, outcomes, on_done)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return outcomes


def run_tasks(
    tasks: list[PointTask], jobs: int = 1, cluster: str | None = None, on_done: OnDone | None = None
) -> list[PointOutcome]:
    if jobs < 1:
        raise SlamsimError(f"jobs must be >= 1, got {jobs}")
    if not tasks:
        return []
    if cluster is not None:
        return run_dask(tasks, cluster, jobs, on_done)
    if jobs == 1 or len(tasks) == 1:
        return run_serial(tasks, on_done)
    return run_process_pool(tasks, min(jobs, len(tasks)), on_done)
