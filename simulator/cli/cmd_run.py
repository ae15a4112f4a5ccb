"""`slamsim run SCENARIO.yaml [--out DIR] [--seed N]`."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # imported where used: --help starts without the simulation's modules
    from rich.table import Table


def register(sub: Any) -> None:
    parser = sub.add_parser("run", help="run one scenario and write its run folder")
    parser.add_argument("scenario", type=Path, help="scenario YAML file")
    parser.add_argument("--out", type=Path, default=None, help="run folder (default results/runs/<name>-<hash>)")
    parser.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    parser.add_argument("--force", action="store_true", help="replace an existing run folder at --out")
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
    "rpe_rmse_edge_m",
    "rpe_rmse_cloud_m",
    "loops_intra",
    "loops_inter",
)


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
    for quantile in ("p50", "p99"):  # one row each, so a fleet's table fits 80 columns
        if metrics.get("upload_latency_s", {}).get(quantile) is None:
            continue
        values = [a["upload_latency_s"][quantile] for a in agents]
        cells = _spread(values, "{:.3f}") if spread else ["-" if v is None else f"{v:.3f}" for v in values]
        table.add_row(f"upload_latency_s {quantile}", f"{metrics['upload_latency_s'][quantile]:.3f}", *cells)
    return table


def main(args: argparse.Namespace) -> int:
    from rich.console import Console

    from simulator.experiment.runner import run_scenario
    from simulator.experiment.scenario import load_scenario
    from simulator.output_paths import Replace

    scenario = load_scenario(args.scenario, seed=args.seed)
    console = Console()
    with console.status(f"running {scenario.name}"):
        replace = Replace.RUN_FOLDER if args.force else Replace.NOTHING
        result = run_scenario(scenario, out_dir=args.out, base_dir=args.scenario.parent, replace=replace)
    status = result.status if result.failure_cause is None else f"{result.status}: {result.failure_cause}"
    console.print(summary_table(result.metrics, f"{scenario.name} (seed {scenario.seed}) - {status}"))
    console.print(f"run folder: {result.run_dir}")
    for name in ("map/fused.png", "trajectories"):
        if (result.run_dir / name).exists():
            console.print(f"  {name}: {result.run_dir / name}")
    return 0
