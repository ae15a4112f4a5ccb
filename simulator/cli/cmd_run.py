"""`slamsim run SCENARIO.yaml [--out DIR] [--seed N]`."""

import argparse
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from simulator.experiment.runner import run_scenario
from simulator.experiment.scenario import load_scenario


def register(sub: Any) -> None:
    parser = sub.add_parser("run", help="run one scenario and write its run folder")
    parser.add_argument("scenario", type=Path, help="scenario YAML file")
    parser.add_argument("--out", type=Path, default=None, help="run folder (default results/runs/<name>-<hash>)")
    parser.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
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


def summary_table(metrics: dict[str, Any], title: str) -> Table:
    agents = metrics.get("agents", {})
    table = Table(title=title)
    table.add_column("metric")
    table.add_column("overall", justify="right")
    for agent in agents:
        table.add_column(f"agent {agent}", justify="right")
    for key in SUMMARY_KEYS:
        if key not in metrics:
            continue
        table.add_row(key, _fmt(metrics[key]), *(_fmt(a.get(key, "")) for a in agents.values()))
    latency = metrics.get("upload_latency_s", {})
    if latency.get("p50") is not None:
        table.add_row(
            "upload_latency_s p50/p99",
            f"{latency['p50']:.3f}/{latency['p99']:.3f}",
            *(
                f"{a['upload_latency_s']['p50']:.3f}/{a['upload_latency_s']['p99']:.3f}"
                if a["upload_latency_s"]["p50"] is not None
                else "-"
                for a in agents.values()
            ),
        )
    return table


def main(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario, seed=args.seed)
    console = Console()
    with console.status(f"running {scenario.name}"):
        result = run_scenario(scenario, out_dir=args.out, base_dir=args.scenario.parent)
    status = result.status if result.failure_cause is None else f"{result.status}: {result.failure_cause}"
    console.print(summary_table(result.metrics, f"{scenario.name} (seed {scenario.seed}) - {status}"))
    console.print(f"run folder: {result.run_dir}")
    for name in ("map/fused.png", "trajectories"):
        if (result.run_dir / name).exists():
            console.print(f"  {name}: {result.run_dir / name}")
    return 0
