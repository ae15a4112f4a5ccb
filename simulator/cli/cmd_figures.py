"""`slamsim figures [RESULTS_DIR] [--run-sweeps [-j N] [--cluster ADDRESS] [--sweeps FILE ...]]`."""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # imported where used: the CLI starts without matplotlib, pandas and Dask
    from rich.status import Status

    from simulator.experiment.executors import PointOutcome


def register(sub: Any) -> None:
    parser = sub.add_parser("figures", help="draw the paper's figures and tables from the results (and index them)")
    parser.add_argument("results", type=Path, nargs="?", default=None, help="results folder (default results/)")
    parser.add_argument("--run-sweeps", action="store_true",
                        help="first run (or resume) every sweep of scenarios/sweeps/ into RESULTS/runs/sweeps/")
    parser.add_argument("--sweeps", type=Path, nargs="+", default=None, help="with --run-sweeps: only these files")
    parser.add_argument("-j", "--jobs", type=int, default=os.cpu_count() or 1, help="parallel runs for --run-sweeps")
    parser.add_argument("--cluster", default=None, metavar="ADDRESS", help="Dask scheduler for --run-sweeps")
    parser.set_defaults(handler=main)


def _status_counter(status: Status, label: str) -> Callable[[PointOutcome], None]:
    finished = [0]

    def on_done(outcome: PointOutcome) -> None:
        finished[0] += 1
        status.update(f"{label}: {finished[0]} run(s) finished, last {outcome.status}")

    return on_done


def main(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.table import Table

    from simulator.experiment.figures import make_figures
    from simulator.experiment.pipeline import default_sweep_files, run_all_sweeps
    from simulator.output_paths import check_results_root
    from simulator.paths import results_dir

    console = Console()
    root = args.results if args.results is not None else results_dir()
    check_results_root(root)  # before any sweep runs: never write into a folder slamsim did not make
    failed = 0
    if args.run_sweeps:
        files = args.sweeps or default_sweep_files()
        table = Table(title=f"sweeps into {root / 'runs' / 'sweeps'}")
        for column in ("sweep file", "points", "run", "skipped", "failed", "note"):
            table.add_column(column)
        runs = []
        with console.status("running sweeps") as status:
            for i, file in enumerate(files):
                label = f"sweep {i + 1}/{len(files)} {file.name}"
                status.update(label)
                runs += run_all_sweeps([file], root, jobs=args.jobs, cluster=args.cluster,
                                       on_done=_status_counter(status, label))
                console.print(f"{file.name}: done" if runs[-1].result else f"{file.name}: not run")
        for run in runs:
            if run.result is None:
                table.add_row(run.file.name, "-", "-", "-", "-", f"not run: {run.error}")
                continue
            r = run.result
            failed += r.failed
            table.add_row(run.file.name, str(len(r.summary)), str(r.executed), str(r.skipped), str(r.failed), "")
        console.print(table)
    refs = make_figures(root)
    for ref in refs:
        console.print(f"{ref.kind:6s} {ref.path}")
    console.print(f"index: {root / 'README.md'}")
    return 1 if failed else 0
