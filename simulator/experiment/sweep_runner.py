"""`run_sweep(sweep, jobs, cluster) -> SweepResult`: skip the points already done, run the rest on
the chosen executor, and write summary.parquet / summary.csv of every point."""

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from simulator.experiment.executors import OnDone, PointOutcome, PointTask, run_tasks
from simulator.experiment.store import SweepStore, default_sweep_dir
from simulator.experiment.summary import build_summary, write_summary
from simulator.experiment.sweep import Sweep
from simulator.interrupts import Interrupted, signal_of
from simulator.output_paths import check_sweep_root

log = logging.getLogger(__name__)


@dataclass
class SweepResult:
    sweep_dir: Path
    summary: pd.DataFrame
    executed: int  # runs started in this call
    skipped: int  # points already done (resume)
    failed: int  # points that raised (error.json written)
    outcomes: list[PointOutcome]

    @property
    def summary_parquet(self) -> Path:
        return self.sweep_dir / "summary.parquet"


def pending_tasks(sweep: Sweep, store: SweepStore) -> tuple[list[PointTask], int]:
    """The points to run (one task per distinct config hash) and how many are already done."""
    tasks: list[PointTask] = []
    seen: set[str] = set()
    skipped = 0
    for point in sweep.points:
        if point.config_hash in seen:
            continue  # two axis values resolving to the same config share one folder
        seen.add(point.config_hash)
        if store.is_done(point):
            skipped += 1
            continue
        tasks.append(PointTask(point.index, point.raw, str(point.scenario_file), str(store.run_dir(point))))
    return tasks, skipped


def run_sweep(
    sweep: Sweep,
    jobs: int = 1,
    cluster: str | None = None,
    out_dir: Path | None = None,
    on_start: Callable[[int, int], None] | None = None,
    on_done: OnDone | None = None,
) -> SweepResult:
    """Run `sweep` into `out_dir` (default results/runs/sweeps/<name>/). `on_start(n_todo, n_skipped)`
    and `on_done(outcome)` feed a progress display."""
    store = SweepStore(out_dir if out_dir is not None else default_sweep_dir(sweep.name))
    check_sweep_root(store.root)
    store.root.mkdir(parents=True, exist_ok=True)
    with store.exclusive():
        store.write_description(sweep.describe())
        store.remove_leftovers()
        tasks, skipped = pending_tasks(sweep, store)
        log.info("sweep %s: %d points, %d to run, %d done", sweep.name, len(sweep.points), len(tasks), skipped)
        if on_start is not None:
            on_start(len(tasks), skipped)
        try:
            outcomes = sorted(run_tasks(tasks, jobs, cluster, on_done), key=lambda o: o.index)
        except KeyboardInterrupt as exc:
            raise Interrupted(interruption_report(sweep, store), signal_of(exc)) from None
        summary = build_summary(sweep, store)
        write_summary(summary, store.root)
    failed = sum(1 for o in outcomes if o.status == "failed")
    return SweepResult(store.root, summary, len(tasks), skipped, failed, outcomes)


def interruption_report(sweep: Sweep, store: SweepStore) -> str:
    """What a stopped sweep kept: the points whose folders are complete (the running ones were
    discarded with their partial folders), and how to go on."""
    distinct = {p.config_hash: p for p in sweep.points}.values()
    done = sum(1 for p in distinct if store.is_done(p))
    return (f"sweep {sweep.name} stopped: {done} of {len(distinct)} points are done and kept in {store.root} "
            "(the running points were discarded); run the same command to resume")
