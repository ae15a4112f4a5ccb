"""`slamsim run`'s summary table: a column per agent for a few agents, their spread for a fleet."""

from rich.console import Console

from simulator.cli.cmd_run import MAX_AGENT_COLUMNS, summary_table


def metrics_for(n_agents):
    agents = {
        str(a): {"keyframes_generated": 10 + a, "q_max": a % 3, "upload_latency_s": {"p50": 0.1 * (a + 1), "p99": None}}
        for a in range(n_agents)
    }
    return {
        "keyframes_generated": sum(10 + a for a in range(n_agents)),
        "q_max": 2,
        "agents": agents,
        "upload_latency_s": {"p50": 0.2, "p99": None},
    }


def rendered(table):
    console = Console(width=80, record=True)
    console.print(table)
    return console.export_text()


def test_a_few_agents_get_a_column_each():
    text = rendered(summary_table(metrics_for(2), "t"))
    assert "agent 0" in text and "agent 1" in text and "agent min" not in text
    assert "upload_latency_s p50" in text and "p99" not in text  # no p99 known: no row


def test_a_fleet_gets_min_median_max_over_agents_and_fits_80_columns():
    n = MAX_AGENT_COLUMNS + 96
    table = summary_table(metrics_for(n), "fleet")
    text = rendered(table)
    assert "agent 5" not in text and f"fleet, {n} agents" in text
    assert max(len(line) for line in text.splitlines()) <= 80 and "…" not in text
    row = next(line for line in text.splitlines() if "keyframes_generated" in line)
    cells = [cell.strip() for cell in row.split("│")[1:-1]]
    assert cells == [
        "keyframes_generated",
        str(sum(10 + a for a in range(n))),
        "10",
        "59",
        "109",
    ]  # median: lower middle


def test_map_scores_get_a_row_each_overall_and_per_agent():
    metrics = metrics_for(2)
    metrics["map"] = {"coverage": 0.97, "ghost_share": 0.005, "agents_fused": 2}
    metrics["agents"]["0"]["map"] = {"coverage": 0.9, "ghost_share": 0.01}
    text = rendered(summary_table(metrics, "t"))
    row = next(line for line in text.splitlines() if "map coverage" in line)
    assert [c.strip() for c in row.split("│")[1:-1]] == ["map coverage", "0.97", "0.9", ""]
    assert "map ghost_share" in text and "map occupied_recall" not in text
