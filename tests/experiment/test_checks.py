"""`slamsim check`: the CI checks pass (library and CLI), and a check fails when a bound is violated."""

import pytest

from simulator.cli.main import main
from simulator.errors import ConfigError
from simulator.experiment.checks import derived_bound, load_checks, longest_outage_s, run_checks
from simulator.experiment.scenario import load_scenario
from simulator.net.config import LinkConfig, OutageConfig
from simulator.paths import PROJECT_ROOT

CI = PROJECT_ROOT / "scenarios/checks/ci.yaml"
BASELINE = PROJECT_ROOT / "scenarios/link/baseline_2agents.yaml"


def test_ci_checks_pass_through_the_library():
    report = run_checks(load_checks(CI))
    assert report.ok, report.violations
    rows = {r.name: r for r in report.rows}
    assert len(rows) == 10
    assert (rows["baseline"].q_max, rows["baseline"].q_bound) == (1, 6)
    assert (rows["outage_60s"].q_max, rows["outage_60s"].q_bound) == (114, 134)  # 1.9 Hz x 60 s piles up
    assert rows["outage_60s"].generated == rows["outage_60s"].acked == 456
    assert rows["fleet_100agents"].bound_explanation == "stated"


def test_ci_checks_pass_through_the_cli(capsys):
    assert main(["check", str(CI)]) == 0
    out = capsys.readouterr().out
    assert "10 passed, 0 failed" in out and "outage_60s" in out


def write_checks(tmp_path, body):
    path = tmp_path / "checks.yaml"
    path.write_text(body.replace("BASELINE", str(BASELINE)))
    return path


def test_a_too_small_stated_bound_and_a_memory_budget_fail(tmp_path, capsys):
    path = write_checks(tmp_path, """
checks:
  - {name: tight, scenario: BASELINE, q_bound: 10, overrides: {duration_s: 40, link.uplink.outages.windows_s: [[10, 20]]}}
  - {name: budget, scenario: BASELINE, overrides: {duration_s: 40, memory.budget_mb: 125, link.uplink.outages.windows_s: [[10, 20]]}}
  - {name: fine, scenario: BASELINE, overrides: {duration_s: 20}}
""")
    report = run_checks(load_checks(path))
    assert not report.ok
    assert report.violations == ["tight: max Q_t 19 > bound 10", "budget: M_edge 129.9 MB > budget 125 MB"]
    assert main(["check", str(path)]) == 1
    out = capsys.readouterr().out
    assert "2 failed" in out and "FAIL" in out


def test_keyframes_left_in_the_queue_are_a_violation(tmp_path):
    path = write_checks(tmp_path, """
checks:
  - {name: no_drain, scenario: BASELINE, q_bound: 1000, overrides: {duration_s: 30, drain_s: 0, link.uplink.bandwidth_mbps: 2}}
""")
    (row,) = run_checks(load_checks(path)).rows
    assert row.queued_at_end > 0
    assert row.violations[0] == f"{row.queued_at_end} keyframes still queued at the end"


def test_derived_bound_terms():
    scenario = load_scenario(BASELINE, {"link.uplink.outages.windows_s": [[10, 20]], "link.downlink.delay_ms": 40})
    bound = derived_bound(scenario, {}, 500_000)
    # 1.9 Hz x (10 s outage + 8 s backed-off T_ack + 0.00025 + 0.04 + 0.04 + ack tx 0) + window 4
    assert bound.value == 39
    assert bound.explanation == "1.9 Hz (synthetic.rate_hz) x (10 + 8 + 0.0803) s + 4"
    up = LinkConfig(outages=OutageConfig(windows_s=[(10, 20), (30, 35)]))
    down = LinkConfig(outages=OutageConfig(windows_s=[(18, 31), (50, 51)]))
    assert longest_outage_s([up, down]) == 25.0  # 10..35 is covered by the union


def test_no_derived_bound_for_random_outages(tmp_path):
    path = write_checks(tmp_path, """
checks:
  - {scenario: BASELINE, overrides: {link.uplink.outages.random: {mean_on_s: 10, mean_off_s: 2}}}
""")
    with pytest.raises(ConfigError, match=r"checks.yaml: checks\[0\]: link.uplink.outages.random has no derived"):
        load_checks(path)
    with pytest.raises(ConfigError, match=r"checks.yaml: checks\[0\]: unknown key 'bound'"):
        load_checks(write_checks(tmp_path, "checks:\n  - {scenario: BASELINE, bound: 3}\n"))
