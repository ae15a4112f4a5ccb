"""`make figures`: run every sweep file (resuming what is done), then draw every figure and table.

`run_all_sweeps` goes on past a sweep file that does not load (e.g. a key the system layer has not
added yet): it is reported with its error and the others run.
"""

import logging
from dataclasses import dataclass
from pathlib import Path

from simulator.errors import SlamsimError
from simulator.experiment.executors import OnDone
from simulator.experiment.sweep import load_sweep
from simulator.experiment.sweep_runner import SweepResult, run_sweep
from simulator.paths import PROJECT_ROOT

log = logging.getLogger(__name__)
SWEEPS_DIR = PROJECT_ROOT / "scenarios" / "sweeps"


@dataclass
class SweepRun:
    file: Path
    result: SweepResult | None
    error: str | None = None


def default_sweep_files(sweeps_dir: Path = SWEEPS_DIR) -> list[Path]:
    """Link-only sweeps first (seconds), then the SLAM sweeps."""
    files = sorted(Path(sweeps_dir).glob("*.yaml"))
    return sorted(files, key=lambda p: (not p.name.startswith("link_"), p.name))


def run_all_sweeps(
    files: list[Path], results_dir: Path, jobs: int = 1, cluster: str | None = None, on_done: OnDone | None = None
) -> list[SweepRun]:
    """Each sweep into results_dir/runs/sweeps/<name>/ (where `slamsim figures` finds it)."""
    runs = []
    for file in files:
        try:
            sweep = load_sweep(file)
            result = run_sweep(sweep, jobs=jobs, cluster=cluster, out_dir=Path(results_dir) / "runs" / "sweeps" /
                               sweep.name, on_done=on_done)
        except SlamsimError as exc:
            log.warning("sweep %s skipped: %s", file, exc)
            runs.append(SweepRun(file, None, str(exc)))
            continue
        runs.append(SweepRun(file, result))
    return runs
