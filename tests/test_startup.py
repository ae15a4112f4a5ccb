"""The CLI and the link-only path start without the heavy libraries: they are imported where used
(`python -X importtime -m simulator --help` shows what a start-up costs)."""

import json
import subprocess
import sys

from simulator.paths import PROJECT_ROOT

HEAVY = ("cv2", "gtsam", "pybullet", "dask", "distributed", "matplotlib", "scipy", "evo")

PROBE = """
import json, sys
from simulator.cli.main import build_parser
build_parser()  # every command registered
import simulator.experiment.checks
from simulator.experiment.runner import simulate
from simulator.experiment.scenario import scenario_from_dict
outcome = simulate(scenario_from_dict({"name": "probe", "duration_s": 5, "agents": 2}))
assert outcome.agents[0].uploader.generated > 0
print(json.dumps(sorted(m for m in HEAVY if m in sys.modules)))
""".replace("HEAVY", repr(HEAVY))


def test_cli_and_a_link_only_run_import_no_heavy_library():
    result = subprocess.run(
        [sys.executable, "-c", PROBE], capture_output=True, text=True, check=True, cwd=PROJECT_ROOT
    )
    assert json.loads(result.stdout.splitlines()[-1]) == []


def test_help_lists_every_command():
    result = subprocess.run(
        [sys.executable, "-m", "simulator", "--help"], capture_output=True, text=True, check=True, cwd=PROJECT_ROOT
    )
    for name in ("run", "record", "vo", "vocab", "calibrate", "sweep", "figures", "check"):
        assert name in result.stdout
