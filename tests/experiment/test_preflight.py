"""Pre-flight: huge runs are refused fast with their estimate and the stated limit (unless
--allow-large); the progress hook of link-only runs changes nothing in the results."""

import subprocess
import sys

import pytest

from simulator.errors import ConfigError
from simulator.experiment.columns import run_columns
from simulator.experiment.metrics import run_metrics
from simulator.experiment.preflight import MAX_MEMORY_BYTES, check_run_size, estimate
from simulator.experiment.run_folder import messages_table
from simulator.experiment.runner import simulate
from simulator.experiment.scenario import scenario_from_dict
from simulator.experiment.sweep import load_sweep
from simulator.paths import PROJECT_ROOT
from tests.experiment.helpers import assert_one_line_error

BASE = {"name": "big", "duration_s": 60}


@pytest.mark.parametrize(("changes", "message"), [
    ({"duration_s": 1e9}, r"big.yaml: too large to run: about 4,534 GB of memory \(limit 8 GB\) and 2.52e10 events "
                          r"\(limit 1e9\), from 3.8e9 keyframes of 2 agents over 1e9 s; shorten duration_s, lower the "
                          r"rate or agents, or pass --allow-large to run it anyway$"),
    ({"protocol": {"ack_timeout_ms": 1e-6, "max_timeout_ms": 1e-6}},
     r"about 7.2e11 events \(limit 1e9\), from 230 keyframes .*; raise protocol.ack_timeout_ms \(or set max_retries\)"),
    ({"synthetic": {"rate_hz": 1e6}}, r"about 136 GB of memory \(limit 8 GB\), from 1.2e8 keyframes of 2 agents"),
    ({"agents": 1_000_000}, r"about 210 GB of memory \(limit 8 GB\), from 1.15e8 keyframes of 1,000,000 agents"),
    ({"output": {"timeseries_interval_s": 0.001}, "duration_s": 1e6},
     r"events \(limit 1e9\).*; raise output.timeseries_interval_s or shorten the run"),
    ({"link": {"uplink": {"outages": {"random": {"mean_on_s": 1e-6, "mean_off_s": 1e-6}}}}, "duration_s": 1e5},
     r"events \(limit 1e9\).*; raise the random outages' mean_on_s / mean_off_s"),
    ({"link": {"transport": "tcp", "tcp": {"min_rto_ms": 1e-6, "initial_rto_ms": 1e-6, "max_rto_ms": 1e-6}}},
     r"about 3.6e11 events \(limit 1e9\).*; raise link.tcp.min_rto_ms, or pass --allow-large"),
    ({"source": "world", "duration_s": 20000, "world": {"scene": "basic", "robots": [{"waypoints_m": [[1, 1], [3, 1]]}]}},
     r"about 15 GB of memory \(limit 8 GB\) and 200,000 rendered frames \(limit 100,000; about 4.0 h to render "
     r"and 136 GB of frame cache\), from 40,000 keyframes of 1 agents"),
])
def test_huge_runs_are_refused_with_their_estimate(changes, message):
    scenario = scenario_from_dict({**BASE, **changes})
    assert_one_line_error(lambda: check_run_size(scenario, "big.yaml"), message, within_s=1.0, error=ConfigError)
    assert check_run_size(scenario, "big.yaml", allow_large=True) == estimate(scenario)  # --allow-large


def test_the_benchmark_fleet_is_not_refused():
    """The README's link-only fleet (100 agents x 1 h, 684,000 keyframes, ~1 GB) stays well inside."""
    fleet = scenario_from_dict({"name": "fleet", "duration_s": 3600, "agents": 100})
    assert estimate(fleet).memory_bytes < MAX_MEMORY_BYTES / 4
    check_run_size(fleet, "fleet.yaml")


def test_a_rendered_runs_memory_grows_with_its_keyframes_and_stays_inside_at_the_frame_limit():
    """The cloud keeps each keyframe (0.36 MB measured): memory grows with the run; at the frame limit
    (100,000 frames, 20,000 keyframes) it is still under the memory limit, so the frame limit refuses first."""
    world = {"scene": "basic", "robots": [{"waypoints_m": [[1, 1], [3, 1]]}]}
    short, limit = (scenario_from_dict({**BASE, "source": "world", "duration_s": d, "world": world}) for d in (60, 10_000))
    assert estimate(short).memory_bytes < estimate(limit).memory_bytes < MAX_MEMORY_BYTES
    assert estimate(limit).memory_bytes - estimate(short).memory_bytes == pytest.approx((20_000 - 120) * 0.36e6)
    check_run_size(limit, "limit.yaml")


def test_cli_refuses_before_doing_anything(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_text("name: big\nduration_s: 1e9\n")
    proc = subprocess.run([sys.executable, "-m", "simulator", "run", str(path), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "too large to run" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_a_sweep_point_too_large_is_named_at_load(tmp_path):
    base = PROJECT_ROOT / "scenarios/link/baseline_2agents.yaml"
    path = tmp_path / "s.yaml"
    path.write_text(f"name: s\nbase: {base}\naxes: {{agents: [2, 1000000]}}\n")
    with pytest.raises(ConfigError, match=r"s.yaml \(point 1: agents=1000000\): too large to run"):
        load_sweep(path)
    assert len(load_sweep(path, allow_large=True).points) == 2


def test_progress_hook_sees_time_pass_and_changes_no_result():
    scenario = scenario_from_dict({
        "name": "p", "duration_s": 50, "agents": 3, "synthetic": {"arrival": "poisson"},
        "link": {"uplink": {"bandwidth_mbps": 8, "jitter_ms": 20, "loss": {"model": "bernoulli", "rate": 0.1}}},
    })
    calls: list[tuple[float, float]] = []
    with_hook = simulate(scenario, progress=lambda now, horizon: calls.append((now, horizon)))
    without = simulate(scenario)
    assert calls[0] == (pytest.approx(80 / 200), 80) and all(b[0] > a[0] for a, b in zip(calls, calls[1:], strict=False))
    assert run_metrics(with_hook) == run_metrics(without)
    assert with_hook.end_s == without.end_s
    tables = [messages_table(run_columns(o).records) for o in (with_hook, without)]
    assert tables[0].equals(tables[1]) and tables[0].num_rows > 100  # every keyframe's every attempt
