"""`slamsim run` end to end on link-only scenarios: the folder, its files, the CLI's errors."""

import json
import subprocess
import sys

import pyarrow.parquet as pq
import pytest

from simulator.cli.main import main
from simulator.experiment.runner import run_scenario
from simulator.experiment.scenario import load_scenario
from simulator.paths import PROJECT_ROOT

BASELINE = PROJECT_ROOT / "scenarios/link/baseline_2agents.yaml"
REQUIRED = (
    "keyframes_generated",
    "keyframes_acked",
    "keyframes_dropped",
    "duplicates_inserted",
    "cloud_input_kf_ratio",
    "q_max",
    "m_edge_max_bytes",
)


def test_run_writes_run_json_and_parquet_tables(tmp_path):
    result = run_scenario(load_scenario(BASELINE), out_dir=tmp_path / "run")
    run = json.loads((tmp_path / "run/run.json").read_text())
    assert run["status"] == "completed" and run["seed"] == 1 and len(run["config_hash"]) == 16
    assert len(run["code_digest"]) == 16
    assert run["versions"]["simpy"] == "4.1.2" and run["wall_time_s"] > 0
    for key in REQUIRED:
        assert key in run["metrics"]
        for agent in ("0", "1"):
            assert key in run["metrics"]["agents"][agent]
    assert run["metrics"]["keyframes_generated"] == 228 == result.metrics["keyframes_acked"]
    messages = pq.read_table(tmp_path / "run/messages.parquet").to_pandas()
    assert len(messages) == 228 and set(messages["status"]) == {"acked"}
    assert messages["attempt_fates"].map(list).map(tuple).value_counts().to_dict() == {("delivered",): 228}
    series = pq.read_table(tmp_path / "run/timeseries.parquet").to_pandas()
    queue = series[series["kind"] == "queue"]
    assert queue["q_t"].max() == run["metrics"]["q_max"]
    assert (queue["m_edge_bytes"] >= queue["queue_bytes"]).all()
    assert set(series["kind"]) == {"queue", "link"}


def test_same_seed_gives_identical_run_json_metrics(tmp_path):
    scenario = load_scenario(BASELINE, overrides={"link.uplink.loss": {"model": "bernoulli", "rate": 0.1}})
    a = run_scenario(scenario, out_dir=tmp_path / "a")
    b = run_scenario(scenario, out_dir=tmp_path / "b")
    assert (
        json.loads((tmp_path / "a/run.json").read_text())["metrics"]
        == json.loads((tmp_path / "b/run.json").read_text())["metrics"]
    )
    other = run_scenario(
        load_scenario(BASELINE, overrides={"link.uplink.loss": {"model": "bernoulli", "rate": 0.1}}, seed=99),
        out_dir=tmp_path / "c",
    )
    assert a.metrics["retransmissions"] > 0
    assert other.metrics["retransmissions"] != a.metrics["retransmissions"] or other.metrics != a.metrics
    assert b.metrics == a.metrics


def test_cli_run_prints_a_table_and_exit_zero(tmp_path, capsys):
    assert main(["run", str(BASELINE), "--out", str(tmp_path / "r"), "--seed", "3"]) == 0
    out = capsys.readouterr().out
    assert "keyframes_generated" in out and "cloud_input_kf_ratio" in out
    assert json.loads((tmp_path / "r/run.json").read_text())["seed"] == 3


@pytest.mark.parametrize(
    "body,needle",
    [
        (None, "no such file"),
        ("name: t\nduration_s: -1\n", "duration_s must be in (0, 1e9] s, got -1"),
    ],
)
def test_cli_user_errors_are_one_line_with_exit_2(tmp_path, body, needle):
    path = tmp_path / "s.yaml"
    if body is not None:
        path.write_text(body)
    proc = subprocess.run(
        [sys.executable, "-m", "simulator", "run", str(path)], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in proc.stderr
