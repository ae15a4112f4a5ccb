"""The shipped scene scenarios make collaboration happen: the agents' views overlap early, every agent is
tied into the global frame and fused, the fused map covers what was observable, and three agents are not
two. (Fig. 12's claim, ghosting without loop closure, is `test_loop_closure_ghosting.py`.)

The scenarios run shortened (their first 40-60 s: their routes first overlap at 10-25 s) at 320 x 240
so that `make test` renders them in about a minute; `make figures` runs them at full length and size.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from simulator.experiment.runner import run_scenario
from simulator.experiment.scenario import load_scenario
from simulator.paths import PROJECT_ROOT
from simulator.slam.map_io import UNKNOWN, OccupancyMap, read_map

SCENARIOS = PROJECT_ROOT / "scenarios"
QVGA = {"world.camera.width": 320, "world.camera.height": 240}
BASIC_S = 60.0
EXTENDED_S = 40.0

pytestmark = pytest.mark.slow


def run(tmp_path_factory, name: str, duration_s: float, **overrides) -> tuple[dict, Path]:
    out = tmp_path_factory.mktemp(name) / "run"
    scenario = load_scenario(SCENARIOS / f"{name}.yaml", {**QVGA, "duration_s": duration_s, **overrides})
    result = run_scenario(scenario, out_dir=out)
    assert result.status == "completed"
    return json.loads((out / "run.json").read_text())["metrics"], out


def known_cells(grid: OccupancyMap) -> set[tuple[int, int]]:
    res = grid.info.resolution_m
    ox, oy = round(grid.info.origin[0] / res), round(grid.info.origin[1] / res)
    iy, ix = np.nonzero(grid.data != UNKNOWN)
    return set(zip((ix + ox).tolist(), (iy + oy).tolist(), strict=True))


def assert_every_agent_anchored_and_fused(metrics: dict, out: Path, n_agents: int) -> None:
    assert metrics["map"]["agents_fused"] == n_agents
    fused = known_cells(read_map(out / "map/fused.yaml"))
    for agent in range(n_agents):
        assert metrics["agents"][str(agent)]["anchored_in_global_frame"]
        own = known_cells(read_map(out / f"map/agent{agent}.yaml"))
        # The agent's cells are in the fused map (Algorithm 1 keeps every observed cell; a few where agents
        # disagree average out to "unknown" on the trinary map).
        assert len(own) > 2000 and len(own & fused) >= 0.95 * len(own)
    assert metrics["collab_agents"] == n_agents and metrics["ape_rmse_collab_m"] < 0.1


@pytest.fixture(scope="module")
def basic(tmp_path_factory):
    return run(tmp_path_factory, "basic_2agents", BASIC_S)


def test_basic_2agents_every_agent_anchored_fused_and_the_map_covers_what_was_seen(basic):
    metrics, out = basic
    assert_every_agent_anchored_and_fused(metrics, out, 2)
    m = metrics["map"]
    assert m["coverage"] >= 0.9  # of the free cells observable from the true poses
    # at 320 x 240 the odometry and the far depth are coarser than the full-size run's (0.92 / 0.99 / 0.0005)
    assert m["occupied_precision"] > 0.7 and m["occupied_recall"] > 0.85 and m["ghost_share"] < 0.05
    assert (out / "map/truth.pgm").exists()


@pytest.fixture(scope="module")
def extended(tmp_path_factory):
    return {n: run(tmp_path_factory, f"extended_{n}agents", EXTENDED_S) for n in (2, 3)}


def test_extended_3agents_every_agent_anchored_and_fused(extended):
    metrics, out = extended[3]
    assert_every_agent_anchored_and_fused(metrics, out, 3)


def test_extended_3agents_differs_from_extended_2agents(extended):
    (two, out2), (three, out3) = extended[2], extended[3]
    for agent in ("0", "1"):  # the same robots and frames: the third agent's loops change their estimates
        assert two["agents"][agent]["ape_rmse_cloud_m"] != three["agents"][agent]["ape_rmse_cloud_m"]
    assert len(known_cells(read_map(out3 / "map/fused.yaml"))) > 1.2 * len(known_cells(read_map(out2 / "map/fused.yaml")))
