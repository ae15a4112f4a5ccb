"""Run sweep points: in this process (`jobs=1`), on a local process pool (`jobs=N`), or on a Dask
distributed cluster (`cluster=ADDRESS`, or `"local"` for a `distributed.LocalCluster`).

Every point is a `PointTask` (a picklable mapping of the resolved scenario and its folder) run by
the top-level `execute_point`, which never raises: an exception becomes an `error.json` in the
point's folder and a `failed` outcome, so one bad point does not stop the sweep. Results do not
depend on the executor or the completion order (each run is seeded by its own config). With more
than one local worker, the caches the first point reads (rendered frames, frontend replays, the
vocabulary) are filled first, by one worker with every core (renderer processes), and then every
point runs in parallel; they read the same content-addressed entries the first point would have
filled. (On Dask the first point runs alone first, as its workers cannot start renderer processes.)
"""

import logging
import multiprocessing
import os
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
from simulator.input_files import os_error_message
from simulator.interrupts import init_pool_worker, running_point
from simulator.output_paths import Replace

log = logging.getLogger(__name__)

WORKER_STOP_GRACE_S = 10.0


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
        message = point_error_message(exc)
        log.warning("point %d failed: %s", task.index, message)
        try:
            write_json_atomically(run_dir / "error.json", {
                "index": task.index, "status": "failed", "error": message, "traceback": traceback.format_exc(),
                "wall_time_s": time.perf_counter() - started,
            })
        except OSError as write_error:  # a read-only or full results folder: say so, do not raise
            message += f" (and its error.json could not be written: {os_error_message(write_error)})"
        return PointOutcome(task.index, "failed", error=message, wall_time_s=time.perf_counter() - started)
    return PointOutcome(
        task.index, result.status, failure_cause=result.failure_cause, wall_time_s=time.perf_counter() - started
    )


def point_error_message(exc: Exception) -> str:
    """One line: a known error as is, a file-system error with its path, anything else with its type."""
    if isinstance(exc, SlamsimError):
        return str(exc)
    if isinstance(exc, OSError):
        return os_error_message(exc)
    return f"{type(exc).__name__}: {exc}"


def warm_caches(task: PointTask) -> None:
    """Fill the caches `task`'s run reads, without running it (nothing for a link-only run). A failure is
    the point's to report when it runs (its error.json), so here it is only logged."""
    from simulator.experiment.scenario import SourceKind, scenario_from_dict

    try:
        scenario = scenario_from_dict(task.raw, task.scenario_file)
        if scenario.source is SourceKind.SYNTHETIC:
            return
        from simulator.system.slam_run import run_inputs  # here: it imports OpenCV and GTSAM

        run_inputs(scenario, Path(task.scenario_file).parent)
    except Exception as exc:  # the point itself fails with this error, or fills the caches as it runs
        log.warning("point %d: caches not filled ahead: %s", task.index, point_error_message(exc))


def warm_caches_in_worker(task: PointTask) -> None:
    with running_point():
        warm_caches(task)


def execute_point_in_worker(task: PointTask) -> PointOutcome:
    """`execute_point` in a pool process: stopped by SIGTERM, the process exits once the point has
    unwound (its partial folder removed) instead of waiting for the next point."""
    with running_point():
        return execute_point(task)


OnDone = Callable[[PointOutcome], None]


def report(outcome: PointOutcome, outcomes: list[PointOutcome], on_done: OnDone | None) -> None:
    outcomes.append(outcome)
    if on_done is not None:
        on_done(outcome)


def run_serial(tasks: Iterable[PointTask], on_done: OnDone | None = None) -> list[PointOutcome]:
    outcomes: list[PointOutcome] = []
    for task in tasks:
        report(execute_point(task), outcomes, on_done)
    return outcomes


def _worker_pool(jobs: int) -> ProcessPoolExecutor:
    context = multiprocessing.get_context("forkserver")
    return ProcessPoolExecutor(
        max_workers=jobs, mp_context=context, initializer=init_pool_worker, initargs=(os.getpid(),)
    )


def run_process_pool(tasks: list[PointTask], jobs: int, on_done: OnDone | None = None) -> list[PointOutcome]:
    """A local pool of `jobs` forkserver processes (no fork of a parent holding threads or SimPy state).
    A worker that dies (segfault, killed) marks its points failed; rerunning the sweep retries them."""
    outcomes: list[PointOutcome] = []
    pool = _worker_pool(jobs)
    try:
        try:
            pool.submit(warm_caches_in_worker, tasks[0]).result()  # in a worker: renderer processes, every core
        except BrokenProcessPool:  # its worker died (the point will say how): a fresh pool for the points
            pool.shutdown(wait=True)
            pool = _worker_pool(jobs)
        futures: dict[Future[PointOutcome], PointTask] = {pool.submit(execute_point_in_worker, t): t for t in tasks}
        for future in as_completed(futures):
            task = futures[future]
            try:
                outcome = future.result()
            except BrokenProcessPool as exc:
                outcome = PointOutcome(task.index, "failed", error=f"worker process died: {exc}")
            report(outcome, outcomes, on_done)
    except BaseException:  # SIGINT / SIGTERM (or a bug): stop now, not after every queued point
        stop_pool(pool)
        raise
    pool.shutdown(wait=True)
    return outcomes


def stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel the queued points and end the running ones: each worker gets SIGTERM, unwinds (its
    partial folder is removed) and exits; one that has not within the grace period is killed."""
    processes = list(getattr(pool, "_processes", {}).values())  # no public handle before Python 3.14
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    deadline = time.monotonic() + WORKER_STOP_GRACE_S
    for process in processes:
        process.join(max(0.0, deadline - time.monotonic()))
        if process.is_alive():
            process.kill()
            process.join(1.0)


def warm_first(tasks: list[PointTask]) -> list[list[PointTask]]:
    """The first point alone, then the rest (Dask): the first run fills the caches every point shares
    (rendered frames, the frontend's keyframe replay), so parallel workers do not all compute them."""
    return [tasks[:1], tasks[1:]] if len(tasks) > 1 else [tasks]


def run_tasks(
    tasks: list[PointTask], jobs: int = 1, cluster: str | None = None, on_done: OnDone | None = None
) -> list[PointOutcome]:
    if jobs < 1:
        raise SlamsimError(f"jobs must be >= 1, got {jobs}")
    if not tasks:
        return []
    if cluster is not None:
        from simulator.experiment.dask_executor import run_dask

        return run_dask(tasks, cluster, jobs, on_done)
    if jobs == 1 or len(tasks) == 1:
        return run_serial(tasks, on_done)
    return run_process_pool(tasks, min(jobs, len(tasks)), on_done)
