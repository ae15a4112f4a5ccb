"""A small sweep on a local Dask cluster (2 single-threaded worker processes) gives the serial summary."""

import pandas as pd
import pytest

from simulator.errors import SlamsimError
from simulator.experiment.sweep import load_sweep
from simulator.experiment.sweep_runner import run_sweep
from simulator.paths import PROJECT_ROOT

FLEET = PROJECT_ROOT / "scenarios/link/fleet_100agents.yaml"


def test_sweep_on_a_local_dask_cluster_matches_serial(tmp_path):
    path = tmp_path / "fleet.yaml"
    path.write_text(f"""
name: fleet_small
experiment: scale
base: {FLEET}
set: {{duration_s: 8, agents: 20}}
axes: {{link.agents_per_cell: [5, 10, 20]}}
""")
    sweep = load_sweep(path)
    done = []
    distributed = run_sweep(sweep, jobs=2, cluster="local", out_dir=tmp_path / "dask", on_done=done.append)
    assert (distributed.executed, distributed.failed) == (3, 0)
    assert sorted(o.index for o in done) == [0, 1, 2]
    serial = run_sweep(sweep, out_dir=tmp_path / "serial")
    columns = ["agents_per_cell", "status", "keyframes_generated", "keyframes_acked", "q_max", "config_hash"]
    pd.testing.assert_frame_equal(distributed.summary[columns], serial.summary[columns])
    assert distributed.summary["keyframes_generated"].nunique() == 1  # the same arrivals, other cells
    assert distributed.summary["agents_per_cell"].tolist() == [5, 10, 20]


def test_an_unreachable_scheduler_is_a_one_line_error(tmp_path, monkeypatch):
    monkeypatch.setattr("simulator.experiment.dask_executor.CONNECT_TIMEOUT_S", 1.0)
    path = tmp_path / "one.yaml"
    path.write_text(f"name: one\nbase: {FLEET}\nset: {{duration_s: 1, agents: 2, link.agents_per_cell: 2}}\n")
    with pytest.raises(SlamsimError, match=r"cannot reach the Dask scheduler at tcp://127\.0\.0\.1:1"):
        run_sweep(load_sweep(path), cluster="tcp://127.0.0.1:1", out_dir=tmp_path / "o")
