from pathlib import Path

import pytest
import yaml

from simulator.cli.main import main


@pytest.fixture(autouse=True)
def _world_cache(tmp_path_factory, monkeypatch):
    """Frames and textures go to one temporary cache shared by the world tests (not .cache/)."""
    monkeypatch.setenv("SLAMSIM_CACHE", str(tmp_path_factory.getbasetemp() / "world-cache"))


SCENE = {"name": "cli_room", "size_m": [6.0, 6.0], "texture_px_per_m": 30, "floor_px_per_m": 10}


def _scenario(tmp_path: Path, robots: list) -> Path:
    (tmp_path / "cli_room.yaml").write_text(yaml.safe_dump(SCENE))
    path = tmp_path / "scenario.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "name": "cli",
                "duration_s": 0.3,
                "seed": 2,
                "world": {"scene": "cli_room.yaml", "camera": {"width": 64, "height": 48}, "robots": robots},
                "link": {"ignored": "by record"},  # sections owned by other layers are left alone
            }
        )
    )
    return path


def test_record_writes_and_links(tmp_path, capsys):
    scenario = _scenario(tmp_path, [{"waypoints_m": [[-1, -1], [1, -1]]}])
    out = tmp_path / "out"
    assert main(["record", str(scenario), "--out", str(out), "--no-progress", "--seed", "4"]) == 0
    assert "agent 0: 3 frames, rendered" in capsys.readouterr().out
    assert (out / "agent0" / "groundtruth.txt").is_file()
    assert main(["record", str(scenario), "--out", str(out), "--no-progress", "--seed", "4"]) == 0
    assert "agent 0: 3 frames, cached" in capsys.readouterr().out


def test_record_bad_config_is_one_line_exit_2(tmp_path, capsys):
    scenario = _scenario(tmp_path, [{"waypoints_m": [[-1, -1], [1, -1]], "speed_mps": -2}])
    assert main(["record", str(scenario)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "world.robots[0].speed_mps must be > 0.0, got -2" in err
