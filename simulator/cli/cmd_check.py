"""`slamsim check CHECKS.yaml [--out DIR]`: exit 1 on any violated bound or invariant."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # imported where used: the CLI starts without the simulation's modules
    from rich.table import Table

    from simulator.experiment.checks import CheckReport


def register(sub: Any) -> None:
    parser = sub.add_parser("check", help="run regression checks of the Q_t bound and the no-loss invariants")
    parser.add_argument("checks", type=Path, help="checks YAML file (scenarios/checks/*.yaml)")
    parser.add_argument("--out", type=Path, default=None, help="keep the run folders here (default: temporary)")
    parser.set_defaults(handler=main)


def report_table(report: CheckReport, title: str) -> Table:
    from rich.table import Table

    table = Table(title=title)
    for column in ("check", "result", "max Q_t", "bound", "bound from", "M_edge max / budget [MB]",
                   "gen / acked / dropped / queued", "dup. inserted"):
        table.add_column(column, justify="right" if column in ("max Q_t", "bound", "dup. inserted") else "left")
    for r in report.rows:
        budget = "-" if r.budget_mb is None else f"{r.budget_mb:g}"
        result = "[green]pass" if not r.violations else "[red]FAIL: " + "; ".join(r.violations)
        table.add_row(
            r.name, result, str(r.q_max), str(r.q_bound), r.bound_explanation, f"{r.m_edge_max_mb:.1f} / {budget}",
            f"{r.generated} / {r.acked} / {r.dropped} / {r.queued_at_end}", str(r.duplicates_inserted),
        )
    return table


def main(args: argparse.Namespace) -> int:
    from rich.console import Console

    from simulator.experiment.checks import load_checks, run_checks

    checks = load_checks(args.checks)
    console = Console(width=max(Console().width, 160))
    with console.status(f"running {len(checks)} checks"):
        report = run_checks(checks, out_dir=args.out)
    failed = sum(1 for r in report.rows if r.violations)
    console.print(report_table(report, f"{args.checks}: {len(report.rows) - failed} passed, {failed} failed"))
    return 1 if failed else 0
