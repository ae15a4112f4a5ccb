"""`slamsim figures`: from sweep results only; link-only results draw the KF-ratio and Q_t panels and
say "n/a (link-only)" for APE; SLAM-shaped results (faked here) fill Table 5 and the map figures."""

import json

import numpy as np
import pandas as pd
import pytest

from simulator.cli.main import main
from simulator.experiment.figures import make_figures
from simulator.experiment.figures.common import find_sweeps, new_figure
from simulator.experiment.figures.maps import map_image
from simulator.experiment.figures.network import our_knee_mbps, plot_bandwidth_ape, plot_bandwidth_ratio
from simulator.experiment.sweep import load_sweep
from simulator.experiment.sweep_runner import run_sweep
from simulator.paths import PROJECT_ROOT
from simulator.slam.map_io import MapInfo, OccupancyMap, write_map

BASELINE = PROJECT_ROOT / "scenarios/link/baseline_2agents.yaml"
SWEEPS = {
    "bw": """name: bw
experiment: bandwidth
base: BASELINE
set: {duration_s: 20, drain_s: 2, link.agents_per_cell: 2}
axes: {link.uplink.bandwidth_mbps: [100, 20, 10, 2]}
""",
    "out": """name: out
experiment: outage
base: BASELINE
set: {duration_s: 30}
axes:
  link.uplink.outages.windows_s: {name: outage_s, values: [[], [[5, 15]]], labels: [0, 10]}
""",
    "st": """name: st
experiment: stress
base: BASELINE
set: {duration_s: 30, memory.budget_mb: 200}
axes: {link.uplink.delay_ms: [10]}
""",
}


@pytest.fixture(scope="module")
def link_results(tmp_path_factory):
    root = tmp_path_factory.mktemp("results")
    for name, text in SWEEPS.items():
        path = root / f"{name}.yaml"
        path.write_text(text.replace("BASELINE", str(BASELINE)))
        run_sweep(load_sweep(path), out_dir=root / "runs" / "sweeps" / name)
    return root


def test_link_only_results_draw_ratio_and_queue_panels_and_say_na_for_ape(link_results, tmp_path):
    refs = make_figures(link_results, out_dir=tmp_path)
    keys = [r.key for r in refs]
    assert keys == ["fig8", "fig11", "queue_outage", "queue_stress", "table1", "table2", "table3", "table4", "table5",
                    "table6"]
    for ref in refs:
        assert ref.path.exists() and ref.path.stat().st_size > (10_000 if ref.kind == "figure" else 100), ref
    readme = (tmp_path / "README.md").read_text()
    assert "- [figures/fig8_bandwidth.png](figures/fig8_bandwidth.png): Fig. 8:" in readme
    assert "ours: ratio < 0.95 bw: below 10 Mbit/s" in readme
    assert "| bw | bandwidth | 4 | 4 | 0 | 0 | yes |" in readme
    assert "- Fig. 9 (delay, jitter): no delay or jitter sweep results" in readme
    assert "- Table 5: no agents_scene results with collaborative APE; paper values only" in readme
    table6 = (tmp_path / "tables/table6_stress.md").read_text()
    assert "| st delay_ms=10 | cloud_edge (link-only) | 114 | completed | - | 1 | 120.9 |" in table6
    assert "| local | 1067 | crashed | out of memory |" in table6
    csv = pd.read_csv(tmp_path / "tables/table6_stress.csv")
    assert csv["source"].tolist() == ["ours", "paper", "paper"]


def test_bandwidth_panels(link_results):
    (bw,) = [s for s in find_sweeps(link_results) if s.name == "bw"]
    fig, axes = new_figure(1, 2)
    plot_bandwidth_ape(axes[0, 0], [bw])
    assert [t.get_text() for t in axes[0, 0].texts] == ["n/a (link-only)"]
    plot_bandwidth_ratio(axes[0, 1], [bw])
    labels = axes[0, 1].get_legend_handles_labels()[1]
    assert labels == ["paper knee: 15 Mbit/s", "offered load (ours): 15.2 Mbit/s", "bw (link-only)"]
    line = axes[0, 1].lines[0]
    assert np.asarray(line.get_xdata()).tolist() == [100, 20, 10, 2]
    assert np.round(line.get_ydata(), 3).tolist() == [1.0, 1.0, 0.697, 0.105]
    assert our_knee_mbps(bw) == 10


def fake_slam_sweep(root, name, experiment, axis, rows, maps=False):
    """A sweep folder shaped like the SLAM system's: summary with APE columns, run folders with maps (a
    fused map and the scene's truth, in the same frame) and run.json map metrics."""
    sweep_dir = root / "runs" / "sweeps" / name
    records = []
    for i, (label, extra) in enumerate(rows):
        run_dir = sweep_dir / "runs" / f"{name}-{i}"
        (run_dir / "map").mkdir(parents=True)
        metrics = {"agents": {"0": {}, "1": {}}, "map": {"coverage": 0.95 - 0.1 * i, "occupied_precision": 0.9,
                                                         "occupied_recall": 0.97, "ghost_share": 0.02 + 0.1 * i,
                                                         "agents_fused": 2}}
        (run_dir / "run.json").write_text(json.dumps({"status": "completed", "config": {}, "metrics": metrics}))
        if maps:
            grid = np.full((40, 60), -1, np.int8)
            grid[10:30, 10 + 10 * i : 20 + 10 * i] = 0
            grid[5, :] = 100
            write_map(run_dir / "map/fused", OccupancyMap(grid, MapInfo(0.05, (-1.0, -0.5, 0.0))))
            truth = np.zeros((50, 70), np.int8)
            truth[10, :] = 100
            write_map(run_dir / "map/truth", OccupancyMap(truth, MapInfo(0.05, (-1.25, -0.75, 0.0))))
        records.append({"sweep": name, "experiment": experiment, "point": i, "repeat": 0, axis: label,
                        "scenario": name, "source": "world", "status": "completed", "run_dir": f"runs/{name}-{i}",
                        "cloud_input_kf_ratio": 1.0, **extra})
    pd.DataFrame(records).to_parquet(sweep_dir / "summary.parquet")
    (sweep_dir / "sweep.json").write_text(json.dumps({"name": name, "experiment": experiment,
                                                      "axes": [{"name": axis, "path": axis}]}))


def test_map_image_draws_the_truth_faintly_under_the_fused_map():
    fused = OccupancyMap(np.array([[0, 100], [-1, -1]], np.int8), MapInfo(1.0, (1.0, 0.0, 0.0)))
    truth = OccupancyMap(np.array([[0, 0, 100], [0, 0, 100]], np.int8), MapInfo(1.0, (0.0, 0.0, 0.0)))
    img = map_image(fused, truth)  # over the truth's box: x in [0, 3), y in [0, 2); image rows top-down
    assert img.shape == (2, 3, 3)
    assert tuple(img[1, 1]) == (255, 255, 255)  # free where the truth is free
    assert tuple(img[1, 2]) == (0, 0, 0)  # occupied on a true wall: black
    assert img[0, 2, 0] > 50 and img[0, 2, 1] < 160  # a true wall the map does not know: green tinted red
    assert tuple(img[1, 0]) == (0, 160, 0)  # outside the fused map, no wall: unknown green


def test_slam_shaped_results_fill_table5_table1_and_the_map_figures(tmp_path):
    def ape(*v):
        return {f"agent{i}_ape_rmse_cloud_m": x for i, x in enumerate(v)} | {
            f"agent{i}_ape_rmse_collab_m": x + 0.01 for i, x in enumerate(v)} | {
            f"agent{i}_keyframes_generated": 100 for i in range(len(v))} | {
            "ape_rmse_collab_m": float(np.sqrt(np.mean(np.square(np.array(v) + 0.01)))), "collab_agents": len(v)}

    fake_slam_sweep(tmp_path, "scenes", "agents_scene", "scenario_file", [
        ("basic_2agents", ape(0.03, 0.04)), ("basic_3agents", ape(0.02, 0.03, 0.04)),
        ("extended_2agents", ape(0.05, 0.06))], maps=True)
    fake_slam_sweep(tmp_path, "lc", "loop_closure", "loop_closure", [(False, {}), (True, {})], maps=True)
    edge = lambda runtime, median, mean, skipped, status, ape: {  # noqa: E731
        "sequence": "fr1_rpy_100", "agent0_total_runtime_s": runtime, "agent0_tracking_time_median_s": median,
        "agent0_tracking_time_mean_s": mean, "agent0_frames_processed": 100 - skipped,
        "agent0_frames_skipped": skipped, "agent0_edge_status": status, "agent0_ape_rmse_cloud_m": ape,
        "agent0_ape_rmse_edge_m": ape, "agent0_rpe_rmse_cloud_m": ape / 10, "agent0_rpe_rmse_edge_m": ape / 10}
    fake_slam_sweep(tmp_path, "rt", "runtime", "mode", [
        ("local", {"frames": "block", **edge(12.5, 0.025, 0.026, 0, "ok", 0.02)}),
        ("cloud_edge", {"frames": "block", **edge(7.0, 0.015, 0.016, 0, "ok", 0.02)}),
        ("local", {"frames": "realtime", **edge(3.4, 0.025, 0.026, 40, "failed", 0.09)}),
        ("cloud_edge", {"frames": "realtime", **edge(3.4, 0.015, 0.016, 0, "ok", 0.015)})])
    refs = make_figures(tmp_path)
    assert [r.key for r in refs] == ["fig12", "fig4", "fig7", "table1", "table2", "table3", "table4", "table5",
                                     "table6"]
    table5 = (tmp_path / "tables/table5_ape.md").read_text()
    # collaborative per agent and overall (RMS of the agents), agents tied in, own-alignment overall, paper's
    assert "| basic | 2 | 0.040 | 0.050 | - | 0.045 | 2/2 | 0.035 | 0.025 |" in table5
    assert "| basic | 3 | 0.030 | 0.040 | 0.050 | 0.041 | 3/3 | 0.031 | 0.028 |" in table5
    assert "| extended | 2 | 0.060 | 0.070 | - | 0.065 | 2/2 | 0.055 | 0.044 |" in table5
    assert "| Proposed | basic | 2 | 0.019 | 0.032 | - | 0.025 |" in table5
    assert "| CCM-SLAM | extended | 3 | - | - | - | - |" in table5
    table1 = (tmp_path / "tables/table1_runtime.md").read_text()
    assert "| fr1_rpy_100 | local | 12.5000 | 0.0250 | 0.0260 | 100 |" in table1  # the block points only
    assert "| fr1_rpy_100 | cloud_edge | 7.0000 | 0.0150 | 0.0160 | 100 |" in table1
    assert "3.4000" not in table1
    assert "| freiburg1_desk | cloud | 23.9218 | 0.0163 | 0.0170 |" in table1
    table2 = (tmp_path / "tables/table2_ape.md").read_text()
    # the real-time points: local failed (its tracking was lost), cloud-edge kept up
    assert "| fr1_rpy_100 | 0.015 | 0.015 | 0 | Fail | Fail | 40 |" in table2.replace("0.0150", "0.015")
    assert "| freiburg2_rpy | 0.081 | Fail |" in table2
    assert "| freiburg1_desk | 0.027368 | 0.028778 |" in (tmp_path / "tables/table3_rpe.md").read_text()
    readme = (tmp_path / "README.md").read_text()
    assert ("Fig. 4: cloud-side fused occupancy map of the basic scene over the true obstacles (scenario_file = "
            "basic_2agents: coverage 95.0 %, occupied precision 0.90 / recall 0.97, ghost 2.0 %, 2/2 agents fused; "
            "scenario_file = basic_3agents: coverage 85.0 %") in readme
    assert "loop closure off: 2.0 %, loop closure on: 12.0 %" in readme
    assert (tmp_path / "figures/fig12_loop_closure_maps.png").stat().st_size > 5_000


def test_cli_figures_on_an_empty_results_folder_writes_the_index(tmp_path, capsys):
    assert main(["figures", str(tmp_path)]) == 0
    readme = (tmp_path / "README.md").read_text()
    assert f"- no sweep results under {tmp_path}" in readme
    assert "table  " in capsys.readouterr().out  # the paper-only tables are still written
    assert (tmp_path / "tables/table6_stress.csv").exists()


def test_cli_figures_run_sweeps_resumes_and_reports_unloadable_files(tmp_path, capsys):
    good = tmp_path / "good.yaml"
    good.write_text(SWEEPS["st"].replace("BASELINE", str(BASELINE)).replace("duration_s: 30", "duration_s: 10"))
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nbase: nothere.yaml\n")
    args = ["figures", str(tmp_path / "res"), "--run-sweeps", "-j", "1", "--sweeps", str(good), str(bad)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "good.yaml" in out and "not run:" in out
    assert (tmp_path / "res/runs/sweeps/st/summary.parquet").exists()
    assert (tmp_path / "res/figures/queue_stress.png").exists()
    assert main(args) == 0
    assert "│ 1      │ 0   │ 1       │ 0" in capsys.readouterr().out  # resumed: nothing run again


def test_stereo_results_fill_table4_beside_the_papers_rows(tmp_path):
    def agents(*rows):
        out = {}
        for i, (camera, lost, keyframes, edge, cloud) in enumerate(rows):
            out |= {f"agent{i}_camera_type": camera, f"agent{i}_frames_lost": lost,
                    f"agent{i}_keyframes_generated": keyframes, f"agent{i}_ape_rmse_edge_m": edge,
                    f"agent{i}_ape_rmse_cloud_m": cloud}
        return out

    fake_slam_sweep(tmp_path, "stereo", "stereo", "scenario_file", [
        ("v101_stereo_cloud", agents(("stereo", 0, 15, 0.0009, 0.0006))),
        ("basic_stereo", agents(("rgbd", 0, 110, 0.02, 0.03), ("stereo", 0, 105, 0.025, None)))])
    make_figures(tmp_path)
    table4 = (tmp_path / "tables/table4_stereo.md").read_text()
    assert "| v101_stereo_cloud | 0 | stereo | 0 | 15 | 0.0009 | 0.0006 | - |" in table4
    assert "| basic_stereo | 0 | rgbd | 0 | 110 | 0.0200 | 0.0300 | - |" in table4
    assert "| basic_stereo | 1 | stereo | 0 | 105 | 0.0250 | - | 1.2500 |" in table4
    assert "| Proposed | 0.037 | 0.045 | 0.039 | 0.041 |" in table4 and "| ORB-SLAM3 stereo | 0.035 |" in table4
    assert "MH_01-03; those sequences are not available here" in table4
