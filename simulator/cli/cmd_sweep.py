"""`slamsim sweep SWEEP.yaml [-j N] [--cluster ADDRESS|local] [--out DIR]`."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # imported where used: the CLI starts without pandas and Dask
    from rich.table import Table

    from simulator.experiment.executors import PointOutcome
    from simulator.experiment.sweep_runner import SweepResult


def register(sub: Any) -> None:
    parser = sub.add_parser("sweep", help="run every point of a sweep file (resumable) and write its summary")
    parser.add_argument("sweep", type=Path, help="sweep YAML file (scenarios/sweeps/*.yaml)")
    parser.add_argument("-j", "--jobs", type=int, default=1, help="parallel runs (local processes or Dask workers)")
    parser.add_argument("--cluster", default=None, metavar="ADDRESS",
                        help="Dask scheduler address (tcp://host:8786), or 'local' for a LocalCluster of -j workers")
    parser.add_argument("--out", type=Path, default=None, help="sweep folder (default results/runs/sweeps/<name>)")
    parser.add_argument("--allow-large", action="store_true",
                        help="run points whose pre-flight estimate is above its limits (8 GB, 1e9 events)")
    parser.set_defaults(handler=main)


def result_table(result: SweepResult, axis_columns: list[str], title: str) -> Table:
    from rich.table import Table

    frame = result.summary
    shown = [*axis_columns, "status", "keyframes_generated", "cloud_input_kf_ratio", "q_max"]
    shown += [c for c in ("ape_rmse_cloud_m",) if c in frame.columns]
    table = Table(title=title)
    for column in shown:
        table.add_column(column, justify="left" if column in ("status", *axis_columns) else "right")
    for _, row in frame.iterrows():
        cells = []
        for column in shown:
            value = row[column]
            cells.append(f"{value:.4g}" if isinstance(value, float) else ("-" if value is None else str(value)))
        if row["status"] == "failed":
            cells[len(axis_columns)] = f"failed: {row['error']}"
        table.add_row(*cells)
    return table


def main(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from simulator.experiment.sweep import load_sweep
    from simulator.experiment.sweep_runner import run_sweep

    sweep = load_sweep(args.sweep, allow_large=args.allow_large)
    console = Console()
    counts = {"done": 0, "failed": 0}
    with Progress(
        TextColumn(f"[bold]{sweep.name}"), BarColumn(), MofNCompleteColumn(),
        TextColumn("[green]{task.fields[done]} done [red]{task.fields[failed]} failed"),
        TimeElapsedColumn(), TextColumn("left"), TimeRemainingColumn(), console=console, transient=False,
    ) as progress:
        task_id = progress.add_task("runs", total=None, done=0, failed=0)

        def on_start(todo: int, skipped: int) -> None:
            progress.update(task_id, total=todo)
            if skipped:
                progress.console.print(f"{skipped} point(s) already done, skipped")

        def on_done(outcome: PointOutcome) -> None:
            counts["failed" if outcome.status == "failed" else "done"] += 1
            progress.update(task_id, advance=1, done=counts["done"], failed=counts["failed"])

        result = run_sweep(sweep, jobs=args.jobs, cluster=args.cluster, out_dir=args.out,
                           on_start=on_start, on_done=on_done)
    axes = [a.name for a in sweep.axes] + (["repeat"] if sweep.repeats > 1 else [])
    console.print(result_table(result, axes, f"{sweep.name}: {len(sweep.points)} points, {result.executed} run, "
                                       f"{result.skipped} skipped, {result.failed} failed"))
    console.print(f"summary: {result.summary_parquet} (and summary.csv)")
    return 1 if result.failed else 0
