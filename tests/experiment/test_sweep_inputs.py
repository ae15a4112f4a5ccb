"""Hostile sweep files of issue 18: each a one-line error before anything runs, or a summary that
survives odd labels, and point folders that stay inside the sweep's store."""

import pandas as pd
import pytest

from simulator.errors import ConfigError
from simulator.experiment.sweep import load_sweep
from simulator.experiment.sweep_runner import run_sweep
from simulator.paths import PROJECT_ROOT
from tests.experiment.helpers import assert_one_line_error

BASELINE = PROJECT_ROOT / "scenarios/link/baseline_2agents.yaml"


def write(tmp_path, text, name="s.yaml"):
    path = tmp_path / name
    path.write_text(text.replace("BASELINE", str(BASELINE)))
    return path


@pytest.mark.parametrize(("text", "message"), [
    ("name: x\nbase: BASELINE\naxes: {link.uplink.bandwidth_mbps: []}\n",
     r"s.yaml: axes.link.uplink.bandwidth_mbps.values must have at least 1 item, got \[\]$"),
    ("name: x\nbase: BASELINE\naxes: {link.uplink.bandwidth_mbps: {values: []}}\n",
     r"axes.link.uplink.bandwidth_mbps.values must have at least 1 item"),
    ("name: x\nbase: BASELINE\naxes: {link.uplink.delay_ms: {name: q_max, values: [1]}}\n",
     r"s.yaml: axes.link.uplink.delay_ms: axis name 'q_max' is a summary column, give another 'name'$"),
    ("name: x\nbase: BASELINE\naxes: {a.keyframes_acked: [1]}\n", r"axis name 'keyframes_acked' is a summary column"),
    ("name: x\nbase: BASELINE\naxes: {x.agent3_q_max: [1]}\n", r"axis name 'agent3_q_max' is a summary column"),
    ("name: x\nbase: BASELINE\naxes: {x.upload_latency_p99_s: [1]}\n", r"'upload_latency_p99_s' is a summary column"),
    ("name: x\nbase: BASELINE\nrepeats: 1000000000000\n", r"s.yaml: repeats must be in \[1, 1000\], got 1000000000000$"),
    ("name: x\nbase: BASELINE\naxes: {a.b: [1,2,3,4,5,6,7,8,9,10], c.d: [1,2,3,4,5,6,7,8,9,10], "
     "e.f: [1,2,3,4,5,6,7,8,9,10], g.h: [1,2,3,4,5,6,7,8,9,10], i.j: [1,2,3,4,5,6,7,8,9,10]}\n",
     r"s.yaml: \(top level\): expands to 100,000 points \(axes x repeats\), more than the limit of 10,000$"),
    ("name: ../up\nbase: BASELINE\n", r"s.yaml: name must be a plain folder name"),
    ("name: \"a\\0b\"\nbase: BASELINE\n", r"s.yaml: name must be a plain folder name"),
    ("name: x\nbase: BASELINE\nset: {seed: true}\n", r"s.yaml \(point 0: base\): seed must be an integer, got True$"),
    ("name: x\nbase: BASELINE\nrepeats: 2\nset: {seed: abc}\n", r"s.yaml \(point 0: base\): seed must be an integer"),
    ("name: x\nbase: BASELINE\nset: {name.sub: 1}\n", r"s.yaml \(point 0: base\): cannot set name.sub: name is not"),
    ("name: x\nbase: BASELINE\nset: {duration_s: .inf}\n", r"s.yaml: set.duration_s must be a finite number, got inf$"),
    ("name: x\nbase: BASELINE\naxes: {a: {values: [1], labels: [.nan]}}\n", r"axes.a.labels\[0\] must be a finite number"),
])
def test_bad_sweep_files_are_one_line_errors(tmp_path, text, message):
    path = write(tmp_path, text)
    assert_one_line_error(lambda: load_sweep(path), message, error=ConfigError)


def test_list_and_mixed_labels_reach_the_summary(tmp_path):
    path = write(tmp_path, """
name: labels
base: BASELINE
set: {duration_s: 2, drain_s: 1}
axes:
  link.uplink.delay_ms: {values: [1, 2, 3], labels: [[1, 2], one, 3]}
  link.uplink.jitter_ms: {name: j, values: [0], labels: [{a: 1}]}
""")
    result = run_sweep(load_sweep(path), out_dir=tmp_path / "out")
    assert result.failed == 0
    frame = pd.read_parquet(tmp_path / "out/summary.parquet")
    assert frame["delay_ms"].tolist() == ["[1, 2]", "one", "3"]
    assert frame["j"].tolist() == ['{"a": 1}'] * 3


def test_a_point_name_cannot_leave_the_sweep_folder(tmp_path):
    path = write(tmp_path, "name: esc\nbase: BASELINE\nset: {name: ../.., duration_s: 1, drain_s: 0}\n")
    sweep = load_sweep(path)
    result = run_sweep(sweep, out_dir=tmp_path / "out")
    assert result.failed == 0
    (folder,) = (tmp_path / "out/runs").iterdir()
    assert folder.name == f"_..-{sweep.points[0].config_hash}" and (folder / "run.json").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "s.yaml"]


def test_large_seeds_are_whole_in_sweeps(tmp_path):
    path = write(tmp_path, "name: seeds\nbase: BASELINE\nset: {duration_s: 1}\naxes: {seed: {name: s, values: [1, 4294967297]}}\n")
    points = load_sweep(path).points
    assert [p.seed for p in points] == [1, 4294967297] and points[0].config_hash != points[1].config_hash
