"""`slamsim run SCENARIO.yaml [--out DIR] [--seed N] [--force] [--allow-large]`."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # imported where used: --help starts without the simulation's modules
    from rich.console import Console
    from rich.progress import Progress
    from rich.table import Table

PROGRESS_AFTER_S = 2.0  # a link-only run still going after this long gets a progress bar with ETA


def register(sub: Any) -> None:
    parser = sub.add_parser("run", help="run one scenario and write its run folder")
    parser.add_argument("scenario", type=Path, help="scenario YAML file")
    parser.add_argument("--out", type=Path, default=None, help="run folder (default results/runs/<name>-<hash>)")
    parser.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    parser.add_argument("--force", action="store_true", help="replace an existing run folder at --out")
    parser.add_argument("--allow-large", action="store_true",
                        help="run even when the pre-flight estimate is above its limits (8 GB, 1e9 events)")
    parser.set_defaults(handler=main)


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


SUMMARY_KEYS = (
    "keyframes_generated",
    "keyframes_inserted",
    "keyframes_acked",
    "keyframes_dropped",
    "keyframes_queued_at_end",
    "duplicates_inserted",
    "cloud_input_kf_ratio",
    "q_max",
    "q_p99",
    "m_edge_max_bytes",
    "retransmissions",
    "malformed_rejected",
    "ape_rmse_edge_m",
    "ape_rmse_cloud_m",
    "ape_rmse_collab_m",
    "rpe_rmse_edge_m",
    "rpe_rmse_cloud_m",
    "loops_intra",
    "loops_inter",
)

MAP_KEYS = ("coverage", "occupied_precision", "occupied_recall", "ghost_share")

MAX_AGENT_COLUMNS = 4  # more agents than this: their spread (min / median / max), not a column each


def _spread(values: list[Any], fmt: str | None = None) -> list[str]:
    """Min, median (the lower middle: a value some agent has) and max of the numbers among `values`."""
    numbers = sorted(v for v in values if isinstance(v, int | float) and not isinstance(v, bool))
    if not numbers:
        return ["", "", ""]
    picked = (numbers[0], numbers[(len(numbers) - 1) // 2], numbers[-1])
    return [fmt.format(v) if fmt else _fmt(v) for v in picked]


def summary_table(metrics: dict[str, Any], title: str) -> Table:
    """Overall metrics, and per agent: one column each, or for a fleet their spread over agents."""
    from rich.table import Table

    agents = list(metrics.get("agents", {}).values())
    spread = len(agents) > MAX_AGENT_COLUMNS
    table = Table(title=f"{title}, {len(agents)} agents" if spread else title)
    table.add_column("metric", no_wrap=True)
    table.add_column("overall", justify="right")
    headers = (
        ["agent min", "agent median", "agent max"] if spread else [f"agent {a}" for a in metrics.get("agents", {})]
    )
    for header in headers:
        table.add_column(header, justify="right")
    for key in SUMMARY_KEYS:
        if key not in metrics:
            continue
        values = [a.get(key, "") for a in agents]
        table.add_row(key, _fmt(metrics[key]), *(_spread(values) if spread else map(_fmt, values)))
    for key in MAP_KEYS:  # the maps against the scene's ground truth (rendered worlds)
        if metrics.get("map", {}).get(key) is None:
            continue
        values = [a.get("map", {}).get(key, "") for a in agents]
        table.add_row(f"map {key}", _fmt(metrics["map"][key]), *(_spread(values) if spread else map(_fmt, values)))
    for quantile in ("p50", "p99"):  # one row each, so a fleet's table fits 80 columns
        if metrics.get("upload_latency_s", {}).get(quantile) is None:
            continue
        values = [a["upload_latency_s"][quantile] for a in agents]
        cells = _spread(values, "{:.3f}") if spread else ["-" if v is None else f"{v:.3f}" for v in values]
        table.add_row(f"upload_latency_s {quantile}", f"{metrics['upload_latency_s'][quantile]:.3f}", *cells)
    return table


class SimTimeProgress:
    """The `progress(now_s, horizon_s)` hook of a link-only run: a bar of simulated time with the
    wall time left, shown once the run has lasted PROGRESS_AFTER_S (short runs stay quiet)."""

    def __init__(self, console: Console, name: str) -> None:
        self.console, self.name = console, name
        self.started = time.perf_counter()
        self.bar: Progress | None = None
        self.task: Any = None

    def __call__(self, now_s: float, horizon_s: float) -> None:
        if self.bar is None:
            if time.perf_counter() - self.started < PROGRESS_AFTER_S:
                return
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

            self.bar = Progress(
                TextColumn(f"[bold]{self.name}"), BarColumn(),
                TextColumn("{task.completed:,.0f} / {task.total:,.0f} simulated s"), TimeElapsedColumn(),
                TextColumn("left"), TimeRemainingColumn(), console=self.console, transient=True,
            )
            self.bar.start()
            self.task = self.bar.add_task("simulated", total=horizon_s)
        self.bar.update(self.task, completed=now_s)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


def main(args: argparse.Namespace) -> int:
    from rich.console import Console

    from simulator.experiment.preflight import check_run_size
    from simulator.experiment.runner import default_run_dir, run_scenario
    from simulator.experiment.scenario import SourceKind, load_scenario
    from simulator.interrupts import Interrupted, signal_of
    from simulator.output_paths import Replace

    scenario = load_scenario(args.scenario, seed=args.seed)
    check_run_size(scenario, args.scenario, allow_large=args.allow_large)
    console = Console()
    replace = Replace.RUN_FOLDER if args.force else Replace.NOTHING
    try:
        if scenario.source is SourceKind.SYNTHETIC:
            progress = SimTimeProgress(console, scenario.name)
            try:
                result = run_scenario(
                    scenario, out_dir=args.out, base_dir=args.scenario.parent, replace=replace, progress=progress
                )
            finally:
                progress.close()
        else:
            with console.status(f"running {scenario.name}"):
                result = run_scenario(scenario, out_dir=args.out, base_dir=args.scenario.parent, replace=replace)
    except KeyboardInterrupt as exc:  # the partial folder is gone; what was at --out is untouched
        out = args.out if args.out is not None else default_run_dir(scenario)
        raise Interrupted(f"run {scenario.name} stopped; nothing was written ({out} is as it was)",
                          signal_of(exc)) from None
    status = result.status if result.failure_cause is None else f"{result.status}: {result.failure_cause}"
    console.print(summary_table(result.metrics, f"{scenario.name} (seed {scenario.seed}) - {status}"))
    console.print(f"run folder: {result.run_dir}")
    for name in ("map/fused.png", "trajectories"):
        if (result.run_dir / name).exists():
            console.print(f"  {name}: {result.run_dir / name}")
    return 0
