"""Golden summaries: one small scenario per link feature, its metrics checked in.

Regenerate after an intended behaviour change with `SLAMSIM_UPDATE_GOLDEN=1 make test`, and
review the diff of tests/golden/*.json like code.
"""

import json
import os
from pathlib import Path

import pytest

from simulator.experiment.metrics import run_metrics
from simulator.experiment.runner import simulate
from simulator.experiment.scenario import load_scenario
from simulator.paths import PROJECT_ROOT

GOLDEN = Path(__file__).parent / "golden"
KEYS = (
    "keyframes_generated",
    "keyframes_inserted",
    "keyframes_acked",
    "keyframes_dropped",
    "keyframes_queued_at_end",
    "duplicates_received",
    "duplicates_inserted",
    "malformed_rejected",
    "cloud_input_kf_ratio",
    "q_max",
    "q_p99",
    "m_edge_max_bytes",
    "retransmissions",
    "timeouts",
    "blocked_offers",
    "upload_latency_s",
    "drop_reasons",
    "sim_end_s",
    "links",
)


def _rounded(value):
    if isinstance(value, float):
        return round(value, 9)
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    return value


@pytest.mark.parametrize("path", sorted(GOLDEN.glob("*.yaml")), ids=lambda p: p.stem)
def test_golden_summary(path):
    scenario = load_scenario(path)
    metrics = run_metrics(simulate(scenario, base_dir=PROJECT_ROOT))
    summary = _rounded({key: metrics[key] for key in KEYS})
    expected_path = path.with_suffix(".json")
    if os.environ.get("SLAMSIM_UPDATE_GOLDEN") == "1" or not expected_path.exists():
        expected_path.write_text(json.dumps(summary, indent=2) + "\n")
        if os.environ.get("SLAMSIM_UPDATE_GOLDEN") != "1":
            pytest.fail(f"wrote missing golden file {expected_path}; review and commit it")
    assert summary == json.loads(expected_path.read_text())
