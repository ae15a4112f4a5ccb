"""Sweep files: expansion (grid, zip, repeats, scenario axis), errors, resume, failure recording."""

import json
import shutil

import pandas as pd
import pytest

from simulator.cli.main import main
from simulator.code_digest import simulator_code_digest
from simulator.errors import ConfigError
from simulator.experiment.store import SweepStore
from simulator.experiment.sweep import load_sweep
from simulator.experiment.sweep_runner import run_sweep
from simulator.paths import PROJECT_ROOT
from simulator.rng import derived_seed

BASELINE = PROJECT_ROOT / "scenarios/link/baseline_2agents.yaml"
SWEEPS = PROJECT_ROOT / "scenarios/sweeps"


def write(tmp_path, text, name="sweep.yaml"):
    path = tmp_path / name
    path.write_text(text.replace("BASELINE", str(BASELINE)))
    return path


def test_grid_expansion_with_repeats_derives_seeds_and_distinct_hashes(tmp_path):
    path = write(tmp_path, """
name: g
base: BASELINE
set: {duration_s: 10}
axes:
  link.uplink.bandwidth_mbps: [10, 20]
  link.uplink.delay_ms: {name: d, values: [0, 50, 100]}
repeats: 2
""")
    sweep = load_sweep(path)
    assert len(sweep.points) == 12
    assert [p.axis_values for p in sweep.points[:4]] == [
        {"bandwidth_mbps": 10, "d": 0}, {"bandwidth_mbps": 10, "d": 0},
        {"bandwidth_mbps": 10, "d": 50}, {"bandwidth_mbps": 10, "d": 50},
    ]
    assert [p.seed for p in sweep.points[:2]] == [derived_seed(1, "repeat", 0), derived_seed(1, "repeat", 1)]
    assert len({p.config_hash for p in sweep.points}) == 12
    assert sweep.points[5].raw["link"]["uplink"] == {"bandwidth_mbps": 10, "delay_ms": 100}
    assert sweep.points[0].raw["duration_s"] == 10


def test_zip_mode_pairs_axes_and_rejects_unequal_lengths(tmp_path):
    path = write(tmp_path, """
name: z
base: BASELINE
mode: zip
axes: {link.uplink.bandwidth_mbps: [10, 20], link.uplink.delay_ms: [5, 6]}
""")
    sweep = load_sweep(path)
    assert [p.axis_values for p in sweep.points] == [
        {"bandwidth_mbps": 10, "delay_ms": 5}, {"bandwidth_mbps": 20, "delay_ms": 6}]
    assert sweep.points[0].seed == 1  # one repeat keeps the scenario's own seed
    bad = write(tmp_path, "name: z\nbase: BASELINE\nmode: zip\naxes: {a.b: [1, 2], c.d: [1]}\n", "bad.yaml")
    with pytest.raises(ConfigError, match=r"bad.yaml: \(top level\): mode zip needs axes of equal length"):
        load_sweep(bad)


@pytest.mark.parametrize(("text", "message"), [
    ("name: x\nbase: BASELINE\naxes: {link.uplink.bandwith_mbps: [1]}\n",
     r"s.yaml \(point 0: bandwith_mbps=1\): link.uplink: unknown key 'bandwith_mbps' \(did you mean 'bandwidth_mbps'\?\)"),
    ("name: x\nbase: BASELINE\naxes: {link.uplink.loss.rate: [1.5]}\n",
     r"link.uplink.loss.model must be one of|link.uplink.loss"),
    ("name: x\naxes: {link.uplink.delay_ms: [1]}\n", r"s.yaml: \(top level\): needs a base scenario or a 'scenario' axis"),
    ("name: x\nbase: BASELINE\nrepeat: 2\n", r"s.yaml: \(top level\): unknown key 'repeat' \(did you mean 'repeats'\?\)"),
    ("name: x\nbase: BASELINE\nrepeats: 0\n", r"s.yaml: repeats must be in \[1, 1000\], got 0"),
    ("name: x\nbase: nothere.yaml\n", r"nothere.yaml: no such file"),
    ("name: x\nbase: BASELINE\naxes: {link.uplink.delay_ms: {values: [1, 2], labels: [a]}}\n",
     r"s.yaml: axes.link.uplink.delay_ms.*has 1 labels for 2 values"),
    ("name: x\nbase: BASELINE\nexperiment: bandwith\n", r"s.yaml: experiment must be one of"),
    ("name: x\nbase: BASELINE\naxes: {a.seed: [1]}\n", r"s.yaml: axes.a.seed: axis name 'seed' is a summary column"),
])
def test_sweep_file_errors_name_the_file_and_key(tmp_path, text, message):
    with pytest.raises(ConfigError, match=message):
        load_sweep(write(tmp_path, text, "s.yaml"))


def test_scenario_axis_takes_base_files(tmp_path):
    other = tmp_path / "other.yaml"
    other.write_text(BASELINE.read_text().replace("name: link_baseline_2agents", "name: other") + "\n")
    path = write(tmp_path, "name: s\naxes: {scenario: [BASELINE, other.yaml]}\nset: {duration_s: 5}\n")
    sweep = load_sweep(path)
    assert [p.axis_values for p in sweep.points] == [{"scenario_file": "baseline_2agents"}, {"scenario_file": "other"}]
    assert [p.scenario_name for p in sweep.points] == ["link_baseline_2agents", "other"]


def test_every_shipped_sweep_expands_and_slam_sweeps_use_the_paper_grids():
    sources = {path.stem: {p.source for p in load_sweep(path).points} for path in sorted(SWEEPS.glob("*.yaml"))}
    assert all(v == {"synthetic"} for k, v in sources.items() if k.startswith("link_")), sources
    not_world = ("runtime", "edge_speed", "stereo")  # the real TUM frames; stereo: EuRoC and rendered
    assert all(v == {"world"} for k, v in sources.items() if not k.startswith("link_") and k not in not_world), sources
    assert sources["runtime"] == sources["edge_speed"] == {"tum"}
    assert sources["stereo"] == {"euroc", "world"}  # Table 4: the real EuRoC clip and a rendered stereo robot
    import yaml

    grids = {name: yaml.safe_load((SWEEPS / f"{name}.yaml").read_text())["axes"] for name in
             ("bandwidth", "delay", "jitter", "loss", "outage", "loop_closure", "stress", "agents_scene")}
    assert grids["bandwidth"]["link.uplink.bandwidth_mbps"] == [100, 50, 30, 20, 15, 10, 5, 2, 1, 0.5, 0.25]
    assert grids["delay"]["link.uplink.delay_ms"] == [100, 300, 600, 1000]
    assert grids["jitter"]["link.uplink.jitter_ms"] == [100, 200, 400, 600]
    assert grids["loss"]["link.uplink.loss.rate"]["labels"] == [0, 2, 5, 10, 20]
    assert grids["outage"]["link.uplink.outages.windows_s"]["labels"] == [0, 5, 10, 15, 30, 60]
    assert grids["loop_closure"] == {"backend.loop_closure": [False, True]}
    assert grids["stress"] == {"mode": ["local", "cloud_edge"]}
    assert [p.split("/")[-1] for p in grids["agents_scene"]["scenario"]] == [
        "basic_2agents.yaml", "basic_3agents.yaml", "extended_2agents.yaml", "extended_3agents.yaml"]


SMALL = """
name: small
base: BASELINE
set: {duration_s: 20, drain_s: 2, link.agents_per_cell: 2}
axes:
  link.uplink.bandwidth_mbps: [100, 10, 2]
"""


def test_run_sweep_writes_exact_summary_and_resumes(tmp_path):
    sweep = load_sweep(write(tmp_path, SMALL))
    result = run_sweep(sweep, out_dir=tmp_path / "out")
    assert (result.executed, result.skipped, result.failed) == (3, 0, 0)
    frame = pd.read_parquet(tmp_path / "out/summary.parquet")
    assert frame[["bandwidth_mbps", "status", "keyframes_generated", "keyframes_inserted", "q_max"]].to_dict(
        "records") == [
        {"bandwidth_mbps": 100, "status": "completed", "keyframes_generated": 76, "keyframes_inserted": 76, "q_max": 1},
        {"bandwidth_mbps": 10, "status": "completed", "keyframes_generated": 76, "keyframes_inserted": 53, "q_max": 16},
        {"bandwidth_mbps": 2, "status": "completed", "keyframes_generated": 76, "keyframes_inserted": 8, "q_max": 36},
    ]
    assert frame["offered_load_mbps"].round(6).tolist() == [15.2, 15.2, 15.2]
    assert pd.read_csv(tmp_path / "out/summary.csv")["config_hash"].tolist() == frame["config_hash"].tolist()
    assert json.loads((tmp_path / "out/sweep.json").read_text())["experiment"] == "other"
    again = run_sweep(sweep, out_dir=tmp_path / "out")
    assert (again.executed, again.skipped) == (0, 3)
    pd.testing.assert_frame_equal(again.summary.drop(columns="wall_time_s"), frame.drop(columns="wall_time_s"))
    shutil.rmtree(tmp_path / "out" / frame["run_dir"][1])
    (tmp_path / "out" / frame["run_dir"][2] / "run.json").unlink()  # an interrupted folder
    third = run_sweep(sweep, out_dir=tmp_path / "out")
    assert (third.executed, third.skipped) == (2, 1)
    assert sorted(o.index for o in third.outcomes) == [1, 2]
    run_json = tmp_path / "out" / frame["run_dir"][0] / "run.json"
    run_json.write_text(run_json.read_text().replace(simulator_code_digest(), "written-by-other"))
    fourth = run_sweep(sweep, out_dir=tmp_path / "out")  # a folder other code wrote is not reused
    assert (fourth.executed, fourth.skipped) == (1, 2) and [o.index for o in fourth.outcomes] == [0]


def test_a_failing_point_is_recorded_and_the_sweep_goes_on(tmp_path):
    path = write(tmp_path, """
name: failing
base: BASELINE
set: {duration_s: 5, link.uplink.bandwidth_mbps: null}
axes:
  link.uplink.trace: [null, {format: mahimahi, path: /nonexistent/trace}]
""")
    result = run_sweep(load_sweep(path), out_dir=tmp_path / "out")
    assert (result.executed, result.failed) == (2, 1)
    rows = result.summary[["point", "status", "error"]].to_dict("records")
    assert rows[0]["status"] == "completed" and pd.isna(rows[0]["error"])
    assert rows[1]["status"] == "failed" and "cannot read Mahimahi trace /nonexistent/trace" in rows[1]["error"]
    store = SweepStore(tmp_path / "out")
    sweep = load_sweep(path)
    assert store.error(sweep.points[1])["traceback"].startswith("Traceback")
    assert not (store.run_dir(sweep.points[1]) / "run.json").exists()
    again = run_sweep(sweep, out_dir=tmp_path / "out")
    assert (again.executed, again.skipped, again.failed) == (1, 1, 1)  # the failed point is retried


def test_process_pool_gives_the_same_summary_as_serial(tmp_path):
    sweep = load_sweep(write(tmp_path, SMALL))
    serial = run_sweep(sweep, out_dir=tmp_path / "a")
    pooled = run_sweep(sweep, jobs=2, out_dir=tmp_path / "b")
    assert pooled.executed == 3
    drop = ["wall_time_s"]
    pd.testing.assert_frame_equal(serial.summary.drop(columns=drop), pooled.summary.drop(columns=drop))


def test_cli_sweep_prints_the_table_and_exit_codes(tmp_path, capsys):
    path = write(tmp_path, SMALL)
    assert main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert "small: 3 points, 3 run, 0 skipped, 0 failed" in out and "bandwidth_mbps" in out
    assert main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 0
    assert "3 point(s) already done, skipped" in capsys.readouterr().out
    assert main(["sweep", str(tmp_path / "missing.yaml")]) == 2
    assert "missing.yaml: no such file" in capsys.readouterr().err
