"""The TCP figures: the paper's conditions over TCP beside the message-level rows, and the Mathis
trend (with the ns-3 validation table's points when it is in the results)."""

import pandas as pd

from simulator.experiment.figures import make_figures
from simulator.experiment.figures.tcp import mathis_mbps
from simulator.experiment.sweep import load_sweep
from simulator.experiment.sweep_runner import run_sweep
from simulator.paths import PROJECT_ROOT

BASELINE = PROJECT_ROOT / "scenarios/link/baseline_2agents.yaml"
SWEEPS = {
    "msg_loss": "experiment: loss\nset: {duration_s: 5, link.uplink.loss.model: bernoulli}\n"
                "axes: {link.uplink.loss.rate: {name: loss_pct, values: [0.0, 0.1], labels: [0, 10]}}\n",
    "tcp_loss": "experiment: tcp_loss\nset: {duration_s: 5, link.transport: tcp, link.uplink.loss.model: bernoulli}\n"
                "axes: {link.uplink.loss.rate: {name: loss_pct, values: [0.0, 0.1], labels: [0, 10]}}\n",
    "mathis": "experiment: tcp_mathis\nset: {agents: 1, duration_s: 10, drain_s: 0, link.transport: tcp,\n"
              "  synthetic: {rate_hz: 100.0, mean_size_mb: 0.1}, link.uplink.loss.model: bernoulli,\n"
              "  protocol: {window: 10000, ack_timeout_ms: 10000000, max_timeout_ms: 10000000, budget_mb: 100000}}\n"
              "axes: {link.uplink.delay_ms: [100], link.uplink.loss.rate: [0.01, 0.04]}\n",
}


def test_tcp_figures_are_drawn_from_tcp_sweeps_and_the_ns3_table(tmp_path):
    root = tmp_path / "results"
    for name, body in SWEEPS.items():
        path = tmp_path / f"{name}.yaml"
        path.write_text(f"name: {name}\nbase: {BASELINE}\n{body}")
        run_sweep(load_sweep(path), out_dir=root / "runs" / "sweeps" / name)
    table = root / "tcp_validation"
    table.mkdir(parents=True)
    pd.DataFrame({"rate_mbps": [20], "delay_ms": [100], "loss": [0.01], "ns3_goodput_mbps": [1.63],
                  "model_goodput_mbps": [1.41]}).to_csv(table / "ns3_comparison.csv", index=False)
    refs = {r.key: r for r in make_figures(root, out_dir=tmp_path / "out")}
    assert {"tcp_conditions", "tcp_mathis"} <= set(refs)
    for key in ("tcp_conditions", "tcp_mathis"):
        assert refs[key].path.stat().st_size > 20_000


def test_mathis_formula():
    """MSS 1448 B, RTT 100 ms, 1 % loss: 1448 x 8 / 0.1 x sqrt(1.5) / 0.1 = 1.419 Mbit/s."""
    assert abs(mathis_mbps(0.1, 0.01) - 1.4187) < 1e-3
